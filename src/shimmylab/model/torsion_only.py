"""Torsion-only nose-gear model: the 3-state model of the paper's ref. [19].

Thota, Krauskopf & Lowenberg, "Shimmy in a nonlinear model of an aircraft nose landing gear
with non-zero rake angle", Proc. ENOC 2008.  Equations (2) and (14) of Thota et al. (2009)
with the lateral bending terms removed and the same tyre: state x = (ψ, ψ̇, λ).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from shimmylab.model.base import Model, Quantity
from shimmylab.model.thota2009 import TABLE_1

if TYPE_CHECKING:
    import sympy as sp

# Largest magnitudes of given states (initial states, kicks): see Quantity.bound.
_PSI_MAX = 0.5 * np.pi
_RATE_MAX = 1000.0
_RATE_REASON = "a 90° oscillation at 100 Hz, faster than any strut vibration"

# sympy and the symbolic tyre terms are imported inside the methods: they are needed only
# when the generated code is (re)built, not when it is loaded from the cache.


class TorsionOnly(Model):
    """3-state torsional model (no lateral bending)."""

    name = "torsion_only"
    description = "torsional mode and stretched-string tyre, no lateral bending"
    states = (
        Quantity("psi", "ψ", "rad", "steering (torsion) angle of the strut", "torsional",
                 bound=_PSI_MAX, bound_reason="a wheel steered beyond 90° rolls backwards"),
        Quantity("psi_dot", "ψ̇", "rad/s", "torsional angular velocity", "torsional",
                 bound=_RATE_MAX, bound_reason=_RATE_REASON),
        Quantity("lam", "λ", "m", "lateral deformation of the tyre at the contact patch", "tyre",
                 bound=0.5, bound_reason="more than half the width of the largest aircraft "
                 "tyres"),
    )
    parameters = ("V", "Fz", "e", "k_psi", "c_psi", "Iz", "phi", "R", "h", "c_lambda",
                  "k_alpha", "k_lambda", "L", "alpha_m")
    laws = {"tyre": "stretched_string", "restoring": "linear", "damper": "linear"}
    # the torsional and tyre parameters of Table 1 of the 2009 paper
    presets = {"torsion_only": {k: TABLE_1[k] for k in parameters[2:]}}
    group_colours = {"torsional": "tab:red"}
    roles = {"rake": "phi"}
    loads = {"torsion": "M_torsion", "axial": "N_axial"}
    outputs = (
        Quantity("alpha", "α", "rad", "tyre slip angle, atan(λ/L)"),
        Quantity("theta", "θ", "rad", "swivel angle of the wheel, ψ cos φ"),
        Quantity("F_K_lambda", "F_Kλ", "N", "tyre lateral restoring force (eq. 9)"),
        Quantity("M_K_alpha", "M_Kα", "N*m", "tyre self-aligning moment (eq. 8)"),
        Quantity("M_torsion", "M_t", "N*m", "strut torsional moment: restoring + damper laws"),
        Quantity("N_axial", "N", "N", "strut axial force Fz cos φ (compression positive)"),
    )

    def equations(self, x: Sequence[sp.Symbol], p: Mapping[str, sp.Symbol]) -> list[sp.Expr]:
        import sympy as sp

        from shimmylab.model import tyre

        psi, psi_dot, lam = x
        phi, Fz = p["phi"], p["Fz"]
        law = self.law("tyre")
        e_eff = tyre.effective_caster(p["e"], p["R"], phi)
        theta = psi * sp.cos(phi)
        alpha = law.slip_angle(lam, p)
        m_f1 = law.aligning_moment(alpha, Fz, p) + e_eff * law.lateral_force(alpha, Fz, p)
        psi_ddot = -(self.law("restoring").moment(psi, p) + self.law("damper").moment(psi_dot, p)
                     + m_f1 + law.damping_moment(psi_dot, sp.cos(phi), p["V"], p)
                     - Fz * sp.sin(phi) * e_eff * sp.sin(theta)) / p["Iz"]
        lam_dot = (-p["V"] / law.relaxation_length(p) * lam + p["V"] * sp.sin(theta)
                   + (e_eff - p["h"]) * sp.cos(theta) * psi_dot * sp.cos(phi))  # eq. (14)
        return [psi_dot, psi_ddot, lam_dot]

    def output_expressions(
        self, x: Sequence[sp.Symbol], p: Mapping[str, sp.Symbol]
    ) -> dict[str, sp.Expr]:
        import sympy as sp

        psi, psi_dot, lam = x
        law = self.law("tyre")
        alpha = law.slip_angle(lam, p)
        return {
            "alpha": alpha,
            "theta": psi * sp.cos(p["phi"]),
            "F_K_lambda": law.lateral_force(alpha, p["Fz"], p),
            "M_K_alpha": law.aligning_moment(alpha, p["Fz"], p),
            "M_torsion": (self.law("restoring").moment(psi, p)
                          + self.law("damper").moment(psi_dot, p)),
            "N_axial": p["Fz"] * sp.cos(p["phi"]),
        }

    def energy_weights(self, p: np.ndarray) -> np.ndarray:
        """(kψ, Iz, 0): one oscillatory group."""
        p = np.asarray(p, dtype=float)
        zero = np.zeros(p.shape[:-1])
        return np.stack([p[..., self.param_index("k_psi")], p[..., self.param_index("Iz")],
                         zero], axis=-1)
