"""Nose landing gear with torsion, lateral and longitudinal bending (7 states).

Thota, Krauskopf & Lowenberg, "Bifurcation analysis of nose-landing-gear shimmy with lateral
and longitudinal bending", J. Aircraft 47(1) (2010) 87-95, in the form of that group's
published continuation files.  State x = (ψ, ψ̇, δ, δ̇, β, β̇, λ): the 2009 model
(:mod:`shimmylab.model.thota2009`) plus the fore-aft bending angle β of the strut about the
Y axis, which adds to the rake angle: every φ of the 2009 equations becomes the effective
rake φ_β = φ + β.  Two further differences from eqs. (2)-(4) of the 2009 paper: a factor
cos δ on the tyre's moment in the lateral bending equation and a factor cos θ on the
relaxation term of the tyre equation.

Straight rolling is ψ = δ = λ = 0 with the strut bent back by β₀, the root of
kβ β₀ = Fz lg sin(φ + β₀) (:meth:`Thota2010.equilibrium_guess`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from shimmylab.model.base import Model, Quantity
from shimmylab.model.thota2009 import Thota2009

if TYPE_CHECKING:
    import sympy as sp

_RATE_MAX = 1000.0
_RATE_REASON = "a 90° oscillation at 100 Hz, faster than any strut vibration"

# The gear published with these equations (see the module docstring); Fz (typically
# 60 kN) is an operating parameter, not part of the gear.
THOTA_2010 = {
    "e": 0.16, "lg": 2.5, "k_psi": 3.0e5, "c_psi": 110.0, "Iz": 100.0, "k_delta": 3.24e6,
    "c_delta": 1.0, "Ix": 600.0, "k_beta": 3.0e6, "c_beta": 10.0, "Iy": 300.0,
    "phi": 0.2456, "R": 0.362, "h": 0.1, "c_lambda": 570.0, "k_alpha": 1.0,
    "k_lambda": 0.01, "L": 0.3, "alpha_m": float(np.radians(10.0)),
}

_NEWTON_STEPS = 8
"""Newton steps on the scalar equation of β₀ (quadratic convergence from β = 0: the
equation is nearly linear for any strut stiff enough to carry the gear)."""


class Thota2010(Model):
    """The 7-state torsion + lateral + longitudinal bending nose-gear model."""

    name = "thota2010"
    description = ("torsion, lateral and longitudinal bending coupled through a "
                   "stretched-string tyre (effective rake φ + β)")
    states = (
        *Thota2009.states[:4],
        Quantity("beta", "β", "rad", "longitudinal (fore-aft) bending angle about the Y axis",
                 "longitudinal", bound=0.5, bound_reason="real struts bend elastically by "
                 "a few degrees at most; 0.5 rad is far beyond failure",
                 scale=float(np.radians(0.1))),
        Quantity("beta_dot", "β̇", "rad/s", "longitudinal bending angular velocity",
                 "longitudinal", bound=_RATE_MAX, bound_reason=_RATE_REASON),
        Thota2009.states[4],
    )
    parameters = ("V", "Fz", "e", "lg", "k_psi", "c_psi", "Iz", "k_delta", "c_delta", "Ix",
                  "k_beta", "c_beta", "Iy", "phi", "R", "h", "c_lambda", "k_alpha",
                  "k_lambda", "L", "alpha_m")
    laws = {"tyre": "stretched_string", "restoring": "linear", "damper": "linear"}
    presets = {"thota2010": THOTA_2010}
    group_colours = {"torsional": "tab:red", "lateral": "tab:blue", "longitudinal": "tab:green"}
    roles = {"rake": "phi"}
    loads = {"torsion": "M_torsion", "bending_lateral": "M_bending",
             "bending_longitudinal": "M_bending_y", "axial": "N_axial"}
    outputs = (
        Quantity("delta_star", "δ*", "m", "lateral bending stroke at ground level, lg sin δ"),
        Quantity("beta_star", "β*", "m", "longitudinal bending stroke at ground level, "
                 "lg sin β"),
        Quantity("phi_beta", "φ_β", "rad", "effective rake angle φ + β"),
        Quantity("alpha", "α", "rad", "tyre slip angle, atan(λ/L)"),
        Quantity("theta", "θ", "rad", "swivel angle of the wheel, ψ cos φ_β"),
        Quantity("gamma", "γ", "rad", "tilt of the wheel, ψ sin φ_β (its force is neglected)"),
        Quantity("F_K_lambda", "F_Kλ", "N", "tyre lateral restoring force"),
        Quantity("M_K_alpha", "M_Kα", "N*m", "tyre self-aligning moment"),
        Quantity("M_torsion", "M_t", "N*m", "strut torsional moment: restoring + damper laws "
                 "(kψ ψ + cψ ψ̇ when linear)"),
        Quantity("M_bending", "M_x", "N*m", "strut lateral bending moment kδ δ + cδ δ̇"),
        Quantity("M_bending_y", "M_y", "N*m", "strut longitudinal bending moment kβ β + cβ β̇"),
        Quantity("N_axial", "N", "N", "strut axial force Fz cos(φ + β) (compression positive)"),
    )

    def _terms(self, x: Sequence[sp.Symbol], p: Mapping[str, sp.Symbol]) -> dict[str, sp.Expr]:
        import sympy as sp

        from shimmylab.model import tyre

        psi, psi_dot, delta, delta_dot, beta, beta_dot, lam = x
        law = self.law("tyre")
        phi_b = p["phi"] + beta
        theta = psi * sp.cos(phi_b)
        alpha = law.slip_angle(lam, p)
        return {
            "phi_b": phi_b,
            "e_eff": tyre.effective_caster(p["e"], p["R"], phi_b),
            "theta": theta,
            "alpha": alpha,
            "M_K_alpha": law.aligning_moment(alpha, p["Fz"], p),
            "F_K_lambda": law.lateral_force(alpha, p["Fz"], p),
            "M_D_lambda": law.damping_moment(psi_dot, sp.cos(phi_b), p["V"], p),
            "M_restoring": self.law("restoring").moment(psi, p),
            "M_damper": self.law("damper").moment(psi_dot, p),
            "L": law.relaxation_length(p),
        }

    def equations(self, x: Sequence[sp.Symbol], p: Mapping[str, sp.Symbol]) -> list[sp.Expr]:
        import sympy as sp

        psi, psi_dot, delta, delta_dot, beta, beta_dot, lam = x
        t = self._terms(x, p)
        e_eff, theta, phi_b, Fz, lg = t["e_eff"], t["theta"], t["phi_b"], p["Fz"], p["lg"]
        f_k = t["F_K_lambda"]
        psi_ddot = -(t["M_restoring"] + t["M_damper"] + t["M_K_alpha"] + e_eff * f_k
                     + t["M_D_lambda"] - Fz * sp.sin(phi_b) * e_eff * sp.sin(theta)) / p["Iz"]
        delta_ddot = -(p["k_delta"] * delta + p["c_delta"] * delta_dot
                       + lg * f_k * sp.cos(theta) * sp.cos(phi_b) * sp.cos(delta)
                       - Fz * e_eff * sp.sin(theta)) / p["Ix"]
        beta_ddot = -(p["k_beta"] * beta + p["c_beta"] * beta_dot
                      + lg * f_k * sp.sin(theta) * sp.cos(phi_b)
                      - Fz * lg * sp.sin(phi_b)) / p["Iy"]
        lam_dot = (p["V"] * sp.sin(theta)
                   + (e_eff - p["h"]) * psi_dot * sp.cos(theta) * sp.cos(phi_b)
                   - p["V"] / t["L"] * lam * sp.cos(theta)
                   + lg * delta_dot * sp.cos(delta))
        return [psi_dot, psi_ddot, delta_dot, delta_ddot, beta_dot, beta_ddot, lam_dot]

    def output_expressions(
        self, x: Sequence[sp.Symbol], p: Mapping[str, sp.Symbol]
    ) -> dict[str, sp.Expr]:
        import sympy as sp

        psi, psi_dot, delta, delta_dot, beta, beta_dot, lam = x
        t = self._terms(x, p)
        return {
            "delta_star": p["lg"] * sp.sin(delta),
            "beta_star": p["lg"] * sp.sin(beta),
            "phi_beta": t["phi_b"],
            "alpha": t["alpha"],
            "theta": t["theta"],
            "gamma": psi * sp.sin(t["phi_b"]),
            "F_K_lambda": t["F_K_lambda"],
            "M_K_alpha": t["M_K_alpha"],
            "M_torsion": t["M_restoring"] + t["M_damper"],
            "M_bending": p["k_delta"] * delta + p["c_delta"] * delta_dot,
            "M_bending_y": p["k_beta"] * beta + p["c_beta"] * beta_dot,
            "N_axial": p["Fz"] * sp.cos(t["phi_b"]),
        }

    def energy_weights(self, p: np.ndarray) -> np.ndarray:
        """Strain and kinetic energy weights (kψ, Iz, kδ, Ix, kβ, Iy, 0); the tyre state
        carries no energy of its own."""
        p = np.asarray(p, dtype=float)
        col = self.param_index
        zero = np.zeros(p.shape[:-1])
        return np.stack([p[..., col(n)] for n in ("k_psi", "Iz", "k_delta", "Ix", "k_beta",
                                                   "Iy")] + [zero], axis=-1)

    def equilibrium_guess(self, p: np.ndarray) -> np.ndarray:
        """Straight rolling: ψ = δ = λ = 0 and β = β₀, the root of
        g(β) = kβ β − Fz lg sin(φ + β) = 0 found by Newton steps from β = 0, vectorised.

        Returns
        -------
        numpy.ndarray
            Shape ``p.shape[:-1] + (7,)``; the rates are zero.
        """
        p = np.asarray(p, dtype=float)
        col = self.param_index
        k, load, phi = p[..., col("k_beta")], p[..., col("Fz")] * p[..., col("lg")], \
            p[..., col("phi")]
        beta = np.zeros(p.shape[:-1])
        for _ in range(_NEWTON_STEPS):
            g = k * beta - load * np.sin(phi + beta)
            beta = beta - g / (k - load * np.cos(phi + beta))
        x = np.zeros(p.shape[:-1] + (self.n_states,))
        x[..., self.index("beta")] = beta
        return x
