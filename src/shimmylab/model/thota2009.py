"""Nose landing gear with torsion and lateral bending coupled through the tyre.

Thota, Krauskopf & Lowenberg, "Interaction of torsion and lateral bending in aircraft nose
landing gear shimmy", Nonlinear Dynamics 57 (2009) 455-467, eqs. (1)-(15).  State
x = (ψ, ψ̇, δ, δ̇, λ).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from shimmylab.model.base import Model, Quantity

if TYPE_CHECKING:
    import sympy as sp

# Largest magnitudes of given states (initial states, kicks): see Quantity.bound.
_PSI_MAX = 0.5 * np.pi
_RATE_MAX = 1000.0
_RATE_REASON = "a 90° oscillation at 100 Hz, faster than any strut vibration"

# Table 1 of Thota, Krauskopf & Lowenberg (2009), exactly as printed.  The angles are the
# printed roundings 0.1571 rad and 0.1745 rad, not exactly 9 deg and 10 deg.
TABLE_1 = {
    "e": 0.12, "lg": 2.5, "k_psi": 3.8e5, "c_psi": 300.0, "Iz": 100.0, "k_delta": 6.1e6,
    "c_delta": 300.0, "Ix": 600.0, "phi": 0.1571, "R": 0.362, "h": 0.1, "c_lambda": 570.0,
    "k_alpha": 1.0, "k_lambda": 0.002, "L": 0.3, "alpha_m": 0.1745,
}

# sympy and the symbolic tyre terms are imported inside the methods: they are needed only
# when the generated code is (re)built, not when it is loaded from the cache.


class Thota2009(Model):
    """The 5-state torsion + lateral-bending nose-gear model (eqs. 2-4)."""

    name = "thota2009"
    description = "torsion and lateral bending coupled through a stretched-string tyre"
    states = (
        Quantity("psi", "ψ", "rad", "steering (torsion) angle of the strut", "torsional",
                 bound=_PSI_MAX, bound_reason="a wheel steered beyond 90° rolls backwards"),
        Quantity("psi_dot", "ψ̇", "rad/s", "torsional angular velocity", "torsional",
                 bound=_RATE_MAX, bound_reason=_RATE_REASON),
        Quantity("delta", "δ", "rad", "lateral bending angle about the X axis", "lateral",
                 bound=0.5, bound_reason="real struts bend elastically by a few degrees at "
                 "most; 0.5 rad is far beyond failure", scale=float(np.radians(0.1))),
        Quantity("delta_dot", "δ̇", "rad/s", "lateral bending angular velocity", "lateral",
                 bound=_RATE_MAX, bound_reason=_RATE_REASON),
        Quantity("lam", "λ", "m", "lateral deformation of the tyre at the contact patch", "tyre",
                 bound=0.5, bound_reason="more than half the width of the largest aircraft "
                 "tyres"),
    )
    parameters: tuple[str, ...] = (
        "V", "Fz", "e", "lg", "k_psi", "c_psi", "Iz", "k_delta", "c_delta", "Ix", "phi", "R",
        "h", "c_lambda", "k_alpha", "k_lambda", "L", "alpha_m")
    laws = {"tyre": "stretched_string", "restoring": "linear", "damper": "linear"}
    presets = {"thota2009": TABLE_1}
    group_colours = {"torsional": "tab:red", "lateral": "tab:blue"}
    roles = {"rake": "phi"}
    loads = {"torsion": "M_torsion", "bending_lateral": "M_bending", "axial": "N_axial"}
    initial_conditions = {
        "small": {"psi": 1e-3, "delta": 1e-3},
        "torsional": {"psi": float(np.radians(10.0))},
        "lateral": {"delta": 0.04},
        "mixed": {"psi": float(np.radians(5.0)), "delta": 0.02},
    }
    """Starts of simulations that check a map of attractors (displacements from straight
    rolling, SI): a small disturbance of both modes (ψ, δ of 1 mrad) that stays in the basin
    of straight rolling where it is stable; a large torsional one (ψ = 10°, above the
    torsional shimmy amplitude of about 8° at 150 kN); a large lateral one (δ = 0.04 rad,
    δ* ≈ 100 mm at lg = 2.5 m, the lateral shimmy amplitude of Fig. 5b); and both at half
    size.  Measured: the torsional start reaches the torsional orbit and the others the
    lateral orbit where both are stable (100 m/s, 400 kN; 60 m/s, 650 kN)."""
    outputs = (
        Quantity("delta_star", "δ*", "m", "lateral bending stroke at ground level, lg sin δ"),
        Quantity("alpha", "α", "rad", "tyre slip angle, atan(λ/L)"),
        Quantity("theta", "θ", "rad", "swivel angle of the wheel, ψ cos φ"),
        Quantity("gamma", "γ", "rad", "tilt of the wheel, ψ sin φ (its force is neglected)"),
        Quantity("F_K_lambda", "F_Kλ", "N", "tyre lateral restoring force (eq. 9)"),
        Quantity("M_K_alpha", "M_Kα", "N*m", "tyre self-aligning moment (eq. 8)"),
        Quantity("M_torsion", "M_t", "N*m", "strut torsional moment: restoring + damper laws "
                 "(kψ ψ + cψ ψ̇ when linear)"),
        Quantity("M_bending", "M_x", "N*m", "strut lateral bending moment kδ δ + cδ δ̇"),
        Quantity("N_axial", "N", "N", "strut axial force Fz cos φ (compression positive)"),
    )

    def _terms(self, x: Sequence[sp.Symbol], p: Mapping[str, sp.Symbol]) -> dict[str, sp.Expr]:
        import sympy as sp

        from shimmylab.model import tyre

        psi, psi_dot, delta, delta_dot, lam = x
        law = self.law("tyre")
        e_eff = tyre.effective_caster(p["e"], p["R"], p["phi"])
        theta = psi * sp.cos(p["phi"])
        alpha = law.slip_angle(lam, p)
        return {
            "e_eff": e_eff,
            "theta": theta,
            "alpha": alpha,
            "M_K_alpha": law.aligning_moment(alpha, p["Fz"], p),
            "F_K_lambda": law.lateral_force(alpha, p["Fz"], p),
            "M_D_lambda": law.damping_moment(psi_dot, sp.cos(p["phi"]), p["V"], p),
            "M_restoring": self.law("restoring").moment(psi, p),
            "M_damper": self.law("damper").moment(psi_dot, p),
            "L": law.relaxation_length(p),
        }

    def equations(self, x: Sequence[sp.Symbol], p: Mapping[str, sp.Symbol]) -> list[sp.Expr]:
        import sympy as sp

        psi, psi_dot, delta, delta_dot, lam = x
        t = self._terms(x, p)
        e_eff, theta, phi, Fz = t["e_eff"], t["theta"], p["phi"], p["Fz"]
        m_f1 = t["M_K_alpha"] + e_eff * t["F_K_lambda"]  # eq. (7)
        m_lambda_delta = p["lg"] * t["F_K_lambda"] * sp.cos(theta) * sp.cos(phi)  # eq. (13)
        psi_ddot = -(t["M_restoring"] + t["M_damper"] + m_f1 + t["M_D_lambda"]
                     - Fz * sp.sin(phi) * e_eff * sp.sin(theta)) / p["Iz"]  # eq. (2)
        delta_ddot = -(p["k_delta"] * delta + p["c_delta"] * delta_dot + m_lambda_delta
                       - Fz * e_eff * sp.sin(theta)) / p["Ix"]  # eq. (3)
        lam_dot = (-p["V"] / t["L"] * lam + p["V"] * sp.sin(theta)
                   + p["lg"] * delta_dot * sp.cos(delta)
                   + (e_eff - p["h"]) * sp.cos(theta) * psi_dot * sp.cos(phi))  # eq. (4)
        return [psi_dot, psi_ddot, delta_dot, delta_ddot, lam_dot]

    def output_expressions(
        self, x: Sequence[sp.Symbol], p: Mapping[str, sp.Symbol]
    ) -> dict[str, sp.Expr]:
        import sympy as sp

        psi, psi_dot, delta, delta_dot, lam = x
        t = self._terms(x, p)
        return {
            "delta_star": p["lg"] * sp.sin(delta),
            "alpha": t["alpha"],
            "theta": t["theta"],
            "gamma": psi * sp.sin(p["phi"]),
            "F_K_lambda": t["F_K_lambda"],
            "M_K_alpha": t["M_K_alpha"],
            "M_torsion": t["M_restoring"] + t["M_damper"],
            "M_bending": p["k_delta"] * delta + p["c_delta"] * delta_dot,
            "N_axial": p["Fz"] * sp.cos(p["phi"]),
        }

    def energy_weights(self, p: np.ndarray) -> np.ndarray:
        """Strain and kinetic energy weights: (kψ, Iz, kδ, Ix, 0) — the tyre state carries
        no energy of its own, so eigenmodes are named by the strut coordinates only."""
        p = np.asarray(p, dtype=float)
        col = self.param_index
        zero = np.zeros(p.shape[:-1])
        return np.stack([p[..., col("k_psi")], p[..., col("Iz")], p[..., col("k_delta")],
                         p[..., col("Ix")], zero], axis=-1)
