"""Components of a gear model: tyre laws, torsional restoring laws and torsional damper laws.

A component is a small object with an interface of symbolic (sympy) terms and the names of
the parameters it reads.  A model composes one of each kind (see
:attr:`shimmylab.model.base.Model.laws`); a gear file picks them, e.g.::

    [tyre]
    model = "magic_formula"
    B = 10.0
    ...

Each law of a kind is registered by name in :data:`LAWS`; the first one listed for a kind is
the default of the 2009 paper.  Nonsmooth laws are written with ``sympy.Piecewise``: the
code generator turns every condition into a switching function, so the integrator and the
collocation meshes treat their crossings exactly (no smoothing).

Sign conventions are those of Thota et al. (2009): the lateral force and the aligning moment
are positive for a positive slip angle α = atan(λ/L); the restoring and damping moments are
positive for a positive ψ, ψ̇ and enter the torsional equation with a minus sign.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import TYPE_CHECKING, ClassVar

if TYPE_CHECKING:
    import sympy as sp

P = Mapping[str, "sp.Symbol"]

__all__ = ["LAWS", "MAGIC_FORMULA_TABLE_1", "DamperLaw", "Law", "RestoringLaw", "TyreLaw",
           "law"]


class Law(ABC):
    """A component of a model: a kind, a name, a description and the parameters it reads."""

    kind: ClassVar[str]
    name: ClassVar[str]
    description: ClassVar[str]
    parameters: ClassVar[tuple[str, ...]]


# --------------------------------------------------------------------------- tyre
class TyreLaw(Law):
    """Tyre: slip angle, lateral force, aligning moment, tread damping, relaxation length."""

    kind = "tyre"

    def slip_angle(self, lam: sp.Expr, p: P) -> sp.Expr:
        """Slip angle α = atan(λ/L), rad (eq. 10 of the 2009 paper)."""
        import sympy as sp

        return sp.atan(lam / self.relaxation_length(p))

    def relaxation_length(self, p: P) -> sp.Expr:
        """Relaxation length L, m: the deformation λ relaxes as dλ/dt = −(V/L) λ + ..."""
        return p["L"]

    @abstractmethod
    def lateral_force(self, alpha: sp.Expr, Fz: sp.Expr, p: P) -> sp.Expr:
        """Lateral restoring force F_Kλ, N."""

    @abstractmethod
    def aligning_moment(self, alpha: sp.Expr, Fz: sp.Expr, p: P) -> sp.Expr:
        """Self-aligning moment M_Kα, N m."""

    def damping_moment(self, psi_dot: sp.Expr, cos_phi: sp.Expr, V: sp.Expr, p: P) -> sp.Expr:
        """Tread damping moment M_Dλ = cλ ψ̇ cos φ / V, N m (eq. 10 of the 2009 paper)."""
        return p["c_lambda"] * psi_dot * cos_phi / V


class StretchedString(TyreLaw):
    """The 2009 paper's tyre: eqs. (8)-(10) (von Schlippe/Pacejka stretched string)."""

    name = "stretched_string"
    description = ("stretched string with the paper's force curves: kλ atan(7 tan α) "
                   "cos(0.95 atan(7 tan α)) Fz, and kα (αm/π) sin(απ/αm) Fz for |α| ≤ αm")
    parameters = ("L", "c_lambda", "k_alpha", "k_lambda", "alpha_m")

    def lateral_force(self, alpha: sp.Expr, Fz: sp.Expr, p: P) -> sp.Expr:
        from shimmylab.model import tyre

        return tyre.lateral_force(alpha, Fz, p["k_lambda"])

    def aligning_moment(self, alpha: sp.Expr, Fz: sp.Expr, p: P) -> sp.Expr:
        from shimmylab.model import tyre

        return tyre.aligning_moment(alpha, Fz, p["k_alpha"], p["alpha_m"])


class LinearTyre(TyreLaw):
    """Linear-elastic tyre: the tangents of the stretched-string curves at α = 0.

    F_Kλ = 7 kλ α Fz and M_Kα = kα α Fz, so the linear stability of straight rolling is that
    of the stretched-string tyre with the same parameters; no kink (αm is not used).
    """

    name = "linear"
    description = "linear elastic: F = 7 kλ α Fz, M = kα α Fz (tangents at α = 0, no kink)"
    parameters = ("L", "c_lambda", "k_alpha", "k_lambda")

    def lateral_force(self, alpha: sp.Expr, Fz: sp.Expr, p: P) -> sp.Expr:
        return 7 * p["k_lambda"] * alpha * Fz

    def aligning_moment(self, alpha: sp.Expr, Fz: sp.Expr, p: P) -> sp.Expr:
        return p["k_alpha"] * alpha * Fz


def _magic(x: sp.Expr, B: sp.Expr, C: sp.Expr, D: sp.Expr, E: sp.Expr) -> sp.Expr:
    """Pacejka's magic formula D sin(C atan(B x − E (B x − atan(B x))))."""
    import sympy as sp

    bx = B * x
    return D * sp.sin(C * sp.atan(bx - E * (bx - sp.atan(bx))))


class MagicFormula(TyreLaw):
    """Magic-formula tyre (Pacejka, *Tyre and Vehicle Dynamics*, 3rd ed., 2012, ch. 4).

    F_Kλ = μ Fz sin(C atan(B α − E (B α − atan B α))) and
    M_Kα = t Fz sin(Cm atan(Bm α − Em (Bm α − atan Bm α))): the peak values D of the formula
    scale with the load (D = μ Fz for the force, D = t Fz for the moment, t a pneumatic trail).
    """

    name = "magic_formula"
    description = ("Pacejka magic formula for the side force (B, C, μ, E) and the aligning "
                   "moment (Bm, Cm, t, Em), peaks proportional to Fz")
    parameters = ("L", "c_lambda", "mf_B", "mf_C", "mf_mu", "mf_E",
                  "mf_Bm", "mf_Cm", "mf_t", "mf_Em")

    def lateral_force(self, alpha: sp.Expr, Fz: sp.Expr, p: P) -> sp.Expr:
        return _magic(alpha, p["mf_B"], p["mf_C"], p["mf_mu"] * Fz, p["mf_E"])

    def aligning_moment(self, alpha: sp.Expr, Fz: sp.Expr, p: P) -> sp.Expr:
        return _magic(alpha, p["mf_Bm"], p["mf_Cm"], p["mf_t"] * Fz, p["mf_Em"])


_MF_C, _MF_MU, _MF_CM, _MF_T = 1.897312, 1.181267e-3, 3.0, 5.709925e-2
MAGIC_FORMULA_TABLE_1: Mapping[str, float] = {
    # B and Bm from the slopes at α = 0: B C μ = 7 kλ = 0.014, Bm Cm t = kα = 1 m/rad
    "mf_B": 7 * 0.002 / (_MF_C * _MF_MU), "mf_C": _MF_C, "mf_mu": _MF_MU, "mf_E": 0.1304246,
    "mf_Bm": 1.0 / (_MF_CM * _MF_T), "mf_Cm": _MF_CM, "mf_t": _MF_T, "mf_Em": -2.617444,
}
"""Magic-formula factors fitted to the stretched-string curves of Table 1 of the 2009 paper
(kλ = 0.002, kα = 1 m/rad, αm = 0.1745 rad), per unit Fz, with the slopes at α = 0 held at
the paper's (B C μ = 7 kλ, Bm Cm t = kα), so that straight rolling has the paper's linear
stability (the same Jacobian, hence the same Hopf points): least squares on 401 equally
spaced slip angles over 0 ≤ α ≤ 10° (both curves are odd), within the ranges of the
parameters.  The side force fits to an RMS residual of 1.2e-6 of its peak (max 4.7e-6).
The aligning moment, a half sine that is zero beyond αm, fits less well: RMS 3.1 % of its
peak (max 10 %, at α = αm), with the shape factor Cm at its upper bound 3; without the
slope held, the fit is RMS 2.4 % (max 7.9 %) but its slope is 0.923 m/rad and the Hopf
points move (93.4 → 85.5 m/s at 150 kN).  Use with ``[tyre] model = "magic_formula"`` and
Table 1's L and cλ (the fit is checked in ``tests/model/test_components.py``)."""


# --------------------------------------------------------------------------- restoring
class RestoringLaw(Law):
    """Torsional restoring moment of the strut (torque links), N m, as a function of ψ."""

    kind = "restoring"

    @abstractmethod
    def moment(self, psi: sp.Expr, p: P) -> sp.Expr:
        """The restoring moment M(ψ), N m (positive for positive ψ)."""


class LinearRestoring(RestoringLaw):
    name = "linear"
    description = "linear: kψ ψ"
    parameters = ("k_psi",)

    def moment(self, psi: sp.Expr, p: P) -> sp.Expr:
        return p["k_psi"] * psi


class Freeplay(RestoringLaw):
    """Dead band ±ψ_fp of worn torque links: zero moment inside, kψ (ψ ∓ ψ_fp) outside.

    Written as M = kψ (ψ − c(ψ)), c the clip of ψ to [−ψ_fp, ψ_fp] (the angle taken up in
    the play), so that with ψ_fp = 0 the moment is kψ ψ − kψ·0: the linear law to the last
    bit, derivatives included.  The switching functions are ψ − ψ_fp and ψ + ψ_fp (the
    edges of the dead band).
    """

    name = "freeplay"
    description = "freeplay: 0 for |ψ| < ψ_fp, kψ (ψ ∓ ψ_fp) outside"
    parameters = ("k_psi", "psi_fp")

    def moment(self, psi: sp.Expr, p: P) -> sp.Expr:
        import sympy as sp

        k, fp = p["k_psi"], p["psi_fp"]
        taken_up = sp.Piecewise((fp, sp.GreaterThan(psi - fp, 0, evaluate=False)),
                                (psi, sp.GreaterThan(psi + fp, 0, evaluate=False)),
                                (-fp, True))
        return k * psi - k * taken_up


# --------------------------------------------------------------------------- damper
class DamperLaw(Law):
    """Torsional damping moment of the strut (shimmy damper), N m, as a function of ψ̇."""

    kind = "damper"

    @abstractmethod
    def moment(self, psi_dot: sp.Expr, p: P) -> sp.Expr:
        """The damping moment M(ψ̇), N m (positive for positive ψ̇)."""


class LinearDamper(DamperLaw):
    name = "linear"
    description = "linear: cψ ψ̇"
    parameters = ("c_psi",)

    def moment(self, psi_dot: sp.Expr, p: P) -> sp.Expr:
        return p["c_psi"] * psi_dot


class QuadraticDamper(DamperLaw):
    """Hydraulic damper: cψ ψ̇ + c₂ ψ̇ |ψ̇| (orifice flow), the sign change at ψ̇ = 0 a
    switching function."""

    name = "quadratic"
    description = "hydraulic: cψ ψ̇ + c₂ ψ̇ |ψ̇|"
    parameters = ("c_psi", "c2_psi")

    def moment(self, psi_dot: sp.Expr, p: P) -> sp.Expr:
        import sympy as sp

        c, c2 = p["c_psi"], p["c2_psi"]
        return sp.Piecewise((c * psi_dot + c2 * psi_dot**2, psi_dot >= 0),
                            (c * psi_dot - c2 * psi_dot**2, True))


LAWS: dict[str, dict[str, type[Law]]] = {
    "tyre": {c.name: c for c in (StretchedString, LinearTyre, MagicFormula)},
    "restoring": {c.name: c for c in (LinearRestoring, Freeplay)},
    "damper": {c.name: c for c in (LinearDamper, QuadraticDamper)},
}
"""Kind → law name → class; the first of each kind is the 2009 paper's (the default)."""


def law(kind: str, name: str) -> Law:
    """An instance of the law ``name`` of ``kind``; one-line InputError otherwise."""
    from shimmylab.errors import InputError

    if kind not in LAWS:
        raise InputError("law", kind, f"one of {', '.join(LAWS)}")
    if name not in LAWS[kind]:
        raise InputError(f"{kind}.model", name, f"one of {', '.join(LAWS[kind])}")
    return LAWS[kind][name]()
