"""A user's gear model: the 2009 nose gear with a lagging shimmy damper and its own tyre law.

Run it with any command of the CLI::

    shimmylab models examples/my_gear_model.py:LaggedDamperGear
    shimmylab hopf --Fz 150kN --model examples/my_gear_model.py:LaggedDamperGear

What it adds to the 5-state model of Thota, Krauskopf & Lowenberg (2009):

* **a state**: the moment ``M_d`` of the torsional (shimmy) damper is not the damper law's
  moment D(ψ̇) itself but follows it with a first-order lag, as a hydraulic damper does
  (oil compressibility and valve dynamics; see e.g. Besselink, *Shimmy of aircraft main
  landing gears*, PhD thesis, TU Eindhoven 2000, ch. 3)::

      τ_d dM_d/dt = D(ψ̇) − M_d

  With τ_d → 0 it is the 2009 model's instantaneous damper.
* **a component**: a tyre law of its own, :class:`CubicSoftening`, with a lateral force that
  is linear for small slip, softens as a cubic and saturates smoothly at C Fz α_s::

      F(α) = C Fz α_s tanh(α / α_s) = C Fz α (1 − α² / (3 α_s²) + ...)

  (the cubic softening of the brush model, Pacejka, *Tyre and Vehicle Dynamics*, 3rd ed.
  2012, §3.2, with a saturation that is smooth everywhere, so no switching function is
  needed); the aligning moment and the tread damping are the 2009 paper's.  With
  C = 7 kλ the law has the paper's cornering stiffness, so the linear stability of straight
  rolling differs from the 2009 model only through the damper lag.

The file declares everything the toolkit needs: states with their mode groups, parameters
(the new ones with units, ranges and reasons in ``own_specs``), a preset, outputs with the
structural loads, and energy weights that name the modes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from shimmylab.model.base import Model, Quantity
from shimmylab.model.components import LAWS, TyreLaw
from shimmylab.model.params import ParamSpec
from shimmylab.model.thota2009 import TABLE_1, Thota2009

if TYPE_CHECKING:
    import sympy as sp


class CubicSoftening(TyreLaw):
    """Tyre whose side force softens as a cubic at small slip and saturates at C Fz α_s."""

    name = "cubic_softening"
    description = ("side force C Fz α_s tanh(α/α_s): C Fz α (1 − α²/(3 α_s²)) at small "
                   "slip, saturating at C Fz α_s; the 2009 aligning moment")
    parameters = ("L", "c_lambda", "k_alpha", "alpha_m", "cs_C", "cs_alpha_s")

    def lateral_force(self, alpha: sp.Expr, Fz: sp.Expr, p: Mapping[str, sp.Symbol]
                      ) -> sp.Expr:
        import sympy as sp

        C, a_s = p["cs_C"], p["cs_alpha_s"]
        return C * Fz * a_s * sp.tanh(alpha / a_s)

    def aligning_moment(self, alpha: sp.Expr, Fz: sp.Expr, p: Mapping[str, sp.Symbol]
                        ) -> sp.Expr:
        from shimmylab.model import tyre

        return tyre.aligning_moment(alpha, Fz, p["k_alpha"], p["alpha_m"])


# make the law known by name (gear files may then pick it: [tyre] model = "cubic_softening")
LAWS["tyre"].setdefault(CubicSoftening.name, CubicSoftening)

SPECS = (
    ParamSpec("tau_d", "τ_d", "time constant of the shimmy damper's moment lag", "s",
              display_unit="ms", lower=0.0, lower_inclusive=False, upper=0.1,
              reason="a damper slower than 100 ms would not damp an oscillation of 10 Hz "
                     "at all; zero lag is the 2009 model (drop the state instead)"),
    ParamSpec("cs_C", "C", "cornering stiffness per unit load", "1/rad", lower=0.0,
              lower_inclusive=False, upper=1.0,
              reason="the side force per unit load and slip of aircraft tyres is of order "
                     "0.01-0.1 per rad"),
    ParamSpec("cs_alpha_s", "α_s", "slip-angle scale of the side force's saturation", "rad",
              display_unit="deg", lower=0.01, upper=0.5,
              reason="tyres saturate between about 1 and 30 degrees of slip"),
)

_PRESET = {k: v for k, v in TABLE_1.items() if k != "k_lambda"}
_PRESET.update(cs_C=7 * TABLE_1["k_lambda"], cs_alpha_s=0.15, tau_d=0.005)


class LaggedDamperGear(Model):
    """Torsion + lateral bending with a lagging damper moment and a cubic-softening tyre."""

    name = "lagged_damper_gear"
    description = ("the 2009 gear with a first-order lag of the shimmy damper's moment and "
                   "a cubic-softening tyre")
    states = (*Thota2009.states,
              Quantity("M_d", "M_d", "N*m", "moment of the shimmy damper (lagging)",
                       "damper", bound=1e6, bound_reason="1 MN m is far beyond any "
                       "damper of a nose gear"))
    parameters = ("V", "Fz", "e", "lg", "k_psi", "c_psi", "Iz", "k_delta", "c_delta", "Ix",
                  "phi", "R", "h", "c_lambda", "k_alpha", "alpha_m", "L", "cs_C",
                  "cs_alpha_s", "tau_d")
    laws = {"tyre": "cubic_softening", "restoring": "linear", "damper": "linear"}
    own_specs = SPECS
    presets = {"lagged_damper_gear": _PRESET}
    loads = {"torsion": "M_torsion", "bending_lateral": "M_bending"}
    outputs = (
        Quantity("delta_star", "δ*", "m", "lateral bending stroke at ground level, lg sin δ"),
        Quantity("alpha", "α", "rad", "tyre slip angle, atan(λ/L)"),
        Quantity("F_K_lambda", "F_Kλ", "N", "tyre lateral force"),
        Quantity("M_K_alpha", "M_Kα", "N*m", "tyre self-aligning moment"),
        Quantity("M_torsion", "M_t", "N*m", "strut torsional moment: restoring + damper"),
        Quantity("M_bending", "M_x", "N*m", "strut lateral bending moment kδ δ + cδ δ̇"),
    )

    def _tyre(self, x: Sequence[sp.Symbol], p: Mapping[str, sp.Symbol]
              ) -> dict[str, sp.Expr]:
        import sympy as sp

        from shimmylab.model import tyre

        psi, psi_dot, delta, delta_dot, lam, M_d = x
        law = self.law("tyre")
        alpha = law.slip_angle(lam, p)
        return {"e_eff": tyre.effective_caster(p["e"], p["R"], p["phi"]),
                "theta": psi * sp.cos(p["phi"]), "alpha": alpha,
                "F": law.lateral_force(alpha, p["Fz"], p),
                "M": law.aligning_moment(alpha, p["Fz"], p),
                "M_D": law.damping_moment(psi_dot, sp.cos(p["phi"]), p["V"], p),
                "L": law.relaxation_length(p)}

    def equations(self, x: Sequence[sp.Symbol], p: Mapping[str, sp.Symbol]) -> list[sp.Expr]:
        import sympy as sp

        psi, psi_dot, delta, delta_dot, lam, M_d = x
        t = self._tyre(x, p)
        e_eff, theta, phi, Fz = t["e_eff"], t["theta"], p["phi"], p["Fz"]
        restoring = self.law("restoring").moment(psi, p)
        # eq. (2) of the 2009 paper with the damper moment M_d in place of cψ ψ̇
        psi_ddot = -(restoring + M_d + t["M"] + e_eff * t["F"] + t["M_D"]
                     - Fz * sp.sin(phi) * e_eff * sp.sin(theta)) / p["Iz"]
        # eqs. (3) and (4) unchanged
        delta_ddot = -(p["k_delta"] * delta + p["c_delta"] * delta_dot
                       + p["lg"] * t["F"] * sp.cos(theta) * sp.cos(phi)
                       - Fz * e_eff * sp.sin(theta)) / p["Ix"]
        lam_dot = (-p["V"] / t["L"] * lam + p["V"] * sp.sin(theta)
                   + p["lg"] * delta_dot * sp.cos(delta)
                   + (e_eff - p["h"]) * sp.cos(theta) * psi_dot * sp.cos(phi))
        # the damper's moment lags its law's: tau_d dM_d/dt = D(psi_dot) - M_d
        M_d_dot = (self.law("damper").moment(psi_dot, p) - M_d) / p["tau_d"]
        return [psi_dot, psi_ddot, delta_dot, delta_ddot, lam_dot, M_d_dot]

    def output_expressions(self, x: Sequence[sp.Symbol], p: Mapping[str, sp.Symbol]
                           ) -> dict[str, sp.Expr]:
        import sympy as sp

        psi, psi_dot, delta, delta_dot, lam, M_d = x
        t = self._tyre(x, p)
        return {"delta_star": p["lg"] * sp.sin(delta), "alpha": t["alpha"],
                "F_K_lambda": t["F"], "M_K_alpha": t["M"],
                "M_torsion": self.law("restoring").moment(psi, p) + M_d,
                "M_bending": p["k_delta"] * delta + p["c_delta"] * delta_dot}

    def energy_weights(self, p: np.ndarray) -> np.ndarray:
        """(kψ, Iz, kδ, Ix, 0, 0): modes are named by the strut's strain and kinetic energy;
        the tyre and the damper states carry none of their own."""
        p = np.asarray(p, dtype=float)
        col = self.param_index
        zero = np.zeros(p.shape[:-1])
        return np.stack([p[..., col("k_psi")], p[..., col("Iz")], p[..., col("k_delta")],
                         p[..., col("Ix")], zero, zero], axis=-1)
