"""Sensitivity of the Hopf boundaries of straight rolling to the gear parameters.

A *boundary* is a Hopf point of straight rolling along V at fixed Fz: the critical speed
V_c at which a mode changes stability.  With y = (x, v_r, v_i, ω) the point solves the
standard extended system (Kuznetsov, *Elements of Applied Bifurcation Theory*, 3rd ed.,
Sect. 10.2.2; :class:`~shimmylab.numerics.continuation.hopf_curve.HopfCurveProblem`)

    G(y, V; p) = (f(x, p),  J v_r + ω v_i,  J v_i − ω v_r,  ⟨c, v_r⟩ − 1,  ⟨c, v_i⟩) = 0,

3n + 2 equations in the 3n + 2 unknowns (y, V).  Where G_(y,V) is regular (a simple pair
±iω crossing the axis transversally), the implicit function theorem gives

    G_(y,V) · d(y, V)/dp_k = −G_{p_k}     for every parameter p_k at once,

with G_{p_k} = (f_{p_k}, f_{x p_k} v_r, f_{x p_k} v_i, 0, 0), from the model's exact
derivatives (one LU factorisation, one solve with all right-hand sides).  The last
component is dV_c/dp_k.  The elasticity (p_k/V_c) dV_c/dp_k is the relative change of V_c
per relative change of p_k.

Exact zeros: the derivative is evaluated at straight rolling, x = 0, so it only sees the
linearisation.  The self-aligning moment kα (αm/π) sin(απ/αm) Fz has slope kα Fz at α = 0
whatever the limit αm, so dV_c/dαm = 0 exactly; the same holds for any parameter the
linearised equations do not contain.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.stability.hopf_point import HopfSolution, refine_hopf, square

if TYPE_CHECKING:
    import xarray as xr

    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear

__all__ = [
    "BoundarySensitivity",
    "HopfSolution",
    "ParameterSensitivity",
    "SensitivityResult",
    "boundary_sensitivity",
    "parameter_spec",
    "hopf_sensitivity",
    "solve_hopf_point",
]

#: Scaled condition number of G_(y,V) above which a boundary is reported as singular.
SINGULAR_CONDITION = 1e12
#: |Re λ| / |λ| of another oscillatory eigenvalue below which a boundary is noted as being
#: close to a double-Hopf point.
NEAR_DOUBLE_HOPF = 1e-3


def parameter_spec(name: str, model: Model | None = None) -> Any:
    """The :class:`~shimmylab.model.params.ParamSpec` of a gear parameter (of ``model``
    if given, its own specs included) or of V, Fz."""
    from shimmylab.model.params import OPERATING_SPECS, PARAM_SPECS

    if model is not None and name in model.gear_parameters:
        return model.param_specs[name]
    return PARAM_SPECS.get(name) or OPERATING_SPECS[name]


# --------------------------------------------------------------------------- Newton
def solve_hopf_point(model: Model, gear: Gear, Fz: float, V: float, omega: float,
                     tol: float = 1e-12, max_iter: int = 30,
                     **overrides: float) -> HopfSolution:
    """Refine a Hopf point of straight rolling in V by Newton's method on G(y, V) = 0
    (:func:`~shimmylab.analyses.stability.hopf_point.refine_hopf`, the compiled kernels).

    Parameters
    ----------
    model, gear
        Model and gear.
    Fz
        Vertical force, N.
    V, omega
        Starting guesses for the critical velocity (m/s) and the frequency (rad/s); the
        state starts from straight rolling x*(p) and the eigenvector from the eigenvalue
        of J(x*) closest to iω.
    tol
        Relative tolerance on the Newton step in V and ω.
    max_iter
        Newton steps at most.
    **overrides
        Gear parameters replaced by these values (SI), e.g. ``c_psi=310.0``.

    Returns
    -------
    HopfSolution
        ``converged`` is False if Newton did not meet ``tol``; nothing is raised.
    """
    c = model.compiled()
    p = model.param_vector(gear, V, Fz, **overrides)
    w, vecs = np.linalg.eig(c.jac(model.straight_rolling(p), p))
    k = int(np.argmin(np.abs(w - 1j * abs(omega))))
    return refine_hopf(model, p, vecs[:, k], abs(w[k].imag), c.fast, tol, max_iter)


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class ParameterSensitivity:
    """dV_c/dp of one boundary for one parameter.

    Attributes
    ----------
    name, symbol, unit
        Parameter identifier, printed symbol and SI unit (pint syntax).
    value
        Parameter value, SI.
    dV_dp
        dV_c/dp, m/s per SI unit of the parameter; NaN if the boundary is singular.
    elasticity
        (p / V_c) dV_c/dp, dimensionless.
    rank
        1 for the largest |elasticity| among the gear parameters; None for Fz (an
        operating parameter, reported but not ranked) and for NaN values.
    """

    name: str
    symbol: str
    unit: str
    value: float
    dV_dp: float
    elasticity: float
    rank: int | None

    @property
    def dV_dp_unit(self) -> str:
        """Unit of ``dV_dp`` as text, e.g. ``"m/s per N m s/rad"``."""
        from shimmylab.units import pretty_unit

        return f"m/s per {pretty_unit(self.unit)}" if self.unit not in ("", "1") else "m/s"

    def as_dict(self) -> dict[str, Any]:
        """SI values: ``value_SI`` in ``unit``, ``dV_dp_SI`` in ``dV_dp_unit``."""
        return {"parameter": self.name, "symbol": self.symbol, "unit": self.unit,
                "value_SI": self.value, "dV_dp_SI": _finite_or_none(self.dV_dp),
                "dV_dp_unit": self.dV_dp_unit,
                "elasticity": _finite_or_none(self.elasticity), "rank": self.rank}


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@dataclass(frozen=True)
class BoundarySensitivity:
    """One Hopf boundary and the derivatives of its critical speed.

    Attributes
    ----------
    V
        Critical velocity V_c, m/s (refined by Newton on the extended system).
    Fz
        Vertical force, N.
    omega
        Angular frequency at V_c, rad/s.
    mode
        Name of the critical mode (``"torsional"``, ``"lateral"``).
    crossing
        +1 if the mode becomes unstable as V increases, −1 if it becomes stable.
    growth_slope
        d Re λ / dV at V_c, 1/s per m/s (its sign is ``crossing``).
    parameters
        Gear parameters in model order, then Fz.
    condition
        Condition number of the row- and column-equilibrated G_(y,V).
    residual
        Relative residual of the refined point.
    notes
        Degeneracies and warnings, one line each; empty for a regular boundary.
    """

    V: float
    Fz: float
    omega: float
    mode: str
    crossing: int
    growth_slope: float
    parameters: tuple[ParameterSensitivity, ...]
    condition: float
    residual: float
    notes: tuple[str, ...] = field(default=())

    @property
    def frequency_Hz(self) -> float:
        """ω / 2π, Hz."""
        return self.omega / (2 * math.pi)

    def __getitem__(self, name: str) -> ParameterSensitivity:
        for s in self.parameters:
            if s.name == name:
                return s
        raise KeyError(name)

    def ranked(self) -> list[ParameterSensitivity]:
        """Gear parameters by rank (largest |elasticity| first), then unranked rows."""
        return sorted(self.parameters, key=lambda s: (s.rank is None, s.rank or 0))

    def as_dict(self) -> dict[str, Any]:
        """SI values with unit-suffixed keys; ``parameters`` in rank order."""
        return {"V_m_s": self.V, "Fz_N": self.Fz, "frequency_Hz": self.frequency_Hz,
                "omega_rad_s": self.omega, "mode": self.mode, "crossing": self.crossing,
                "growth_slope_1_s_per_m_s": self.growth_slope,
                "condition": self.condition, "residual": self.residual,
                "notes": list(self.notes),
                "parameters": [s.as_dict() for s in self.ranked()]}


@dataclass(frozen=True)
class SensitivityResult:
    """Sensitivities of all Hopf boundaries of straight rolling at one Fz.

    Attributes
    ----------
    model, gear
        Names.
    Fz
        Vertical force, N.
    V_window
        Velocity window searched, m/s.
    boundaries
        By increasing V_c.
    """

    model: str
    gear: str
    Fz: float
    V_window: tuple[float, float]
    boundaries: tuple[BoundarySensitivity, ...]

    def as_dict(self) -> dict[str, Any]:
        """Everything in SI with unit-suffixed keys."""
        return {"model": self.model, "gear": self.gear, "Fz_N": self.Fz,
                "V_window_m_s": list(self.V_window),
                "boundaries": [b.as_dict() for b in self.boundaries]}

    def rows(self) -> list[dict[str, Any]]:
        """One flat row per (boundary, parameter), SI, for tables and CSV."""
        out = []
        for i, b in enumerate(self.boundaries):
            for s in b.ranked():
                out.append({"boundary": i, "V_c_m_s": b.V, "mode": b.mode,
                            "crossing": b.crossing, "frequency_Hz": b.frequency_Hz,
                            "parameter": s.name, "unit": s.unit, "value_SI": s.value,
                            "dV_dp_SI": s.dV_dp, "dV_dp_unit": s.dV_dp_unit,
                            "elasticity": s.elasticity,
                            "rank": -1 if s.rank is None else s.rank})
        return out

    def to_dataset(self) -> xr.Dataset:
        """As an xarray Dataset with dimensions ``(boundary, parameter)``, SI units."""
        import xarray as xr

        names = [s.name for s in self.boundaries[0].parameters] if self.boundaries else []
        nb = len(self.boundaries)

        def grid(attr: str) -> np.ndarray:
            a = np.full((nb, len(names)), np.nan)
            for i, b in enumerate(self.boundaries):
                a[i] = [getattr(s, attr) for s in b.parameters]
            return a

        ranks = np.array([[-1 if s.rank is None else s.rank for s in b.parameters]
                          for b in self.boundaries], dtype=int).reshape(nb, len(names))
        units = [s.unit for s in self.boundaries[0].parameters] if self.boundaries else []
        return xr.Dataset(
            {"V_c": ("boundary", [b.V for b in self.boundaries],
                     {"units": "m/s", "long_name": "critical velocity"}),
             "frequency": ("boundary", [b.frequency_Hz for b in self.boundaries],
                           {"units": "Hz"}),
             "mode": ("boundary", [b.mode for b in self.boundaries]),
             "crossing": ("boundary", [b.crossing for b in self.boundaries]),
             "value": (("boundary", "parameter"), grid("value"),
                       {"long_name": "parameter value, SI (unit per parameter)"}),
             "dV_dp": (("boundary", "parameter"), grid("dV_dp"),
                       {"long_name": "dV_c/dp, m/s per SI unit of the parameter"}),
             "elasticity": (("boundary", "parameter"), grid("elasticity"),
                            {"units": "1", "long_name": "(p/V_c) dV_c/dp"}),
             "rank": (("boundary", "parameter"), ranks,
                      {"long_name": "rank by |elasticity|; -1 unranked"})},
            coords={"parameter": names, "unit": ("parameter", units)},
            attrs={"model": self.model, "gear": self.gear, "Fz_N": self.Fz})


# --------------------------------------------------------------------------- derivatives
def _equilibrated_condition(a: np.ndarray) -> float:
    r = np.abs(a).max(axis=1)
    b = a / np.where(r > 0, r, 1.0)[:, None]
    s = np.abs(b).max(axis=0)
    b = b / np.where(s > 0, s, 1.0)[None, :]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return float(np.linalg.cond(b))


def _parameter_columns(sol: HopfSolution, n: int) -> np.ndarray:
    """G_p for all parameters: rows as in G, one column per entry of p."""
    prob = sol.problem
    x, vr, vi, _, _, _ = prob.split(sol.u)
    fp = prob.f_p(x, sol.p)  # (n, m)
    fxp = prob.f_xp(x, sol.p)  # (n, n, m)
    m = sol.p.size
    out = np.zeros((3 * n + 2, m))
    out[:n] = fp
    out[n:2 * n] = np.einsum("ijk,j->ik", fxp, vr)
    out[2 * n:3 * n] = np.einsum("ijk,j->ik", fxp, vi)
    return out


def _growth_slope(model: Model, sol: HopfSolution) -> tuple[float, list[float]]:
    """d Re λ/dV by first-order perturbation (wᴴ J_V q)/(wᴴ q), and |Re μ|/|μ| of the other
    complex eigenvalues."""
    from shimmylab.numerics.continuation.problem import named_part

    c = model.compiled()
    x = named_part(sol.problem, sol.u, "state")
    j = c.jac(x, sol.p)
    jv = sol.problem.f_xp(x, sol.p)[:, :, model.param_index("V")]
    q = (named_part(sol.problem, sol.u, "eigenvector_re")
         + 1j * named_part(sol.problem, sol.u, "eigenvector_im"))
    wl, vl = np.linalg.eig(j.T)
    k = int(np.argmin(np.abs(wl - 1j * sol.omega)))
    wv = vl[:, k]  # wᴴ = vl[:, k].T here (left eigenvector of J for λ = iω)
    slope = complex(wv @ jv @ q / (wv @ q)).real
    others = [abs(z.real) / abs(z) for i, z in enumerate(wl)
              if i != k and z.imag > 0 and abs(z - 1j * sol.omega) > 1e-9 * sol.omega]
    return slope, others


def boundary_sensitivity(model: Model, gear: Gear, Fz: float, V: float, omega: float,
                         mode: str = "", crossing: int = 0) -> BoundarySensitivity:
    """Derivatives of one critical speed with respect to every parameter.

    Parameters
    ----------
    model, gear
        Model and gear.
    Fz
        Vertical force, N.
    V, omega
        A Hopf point of straight rolling (m/s, rad/s), e.g. from
        :func:`~shimmylab.analyses.stability.linear_hopf_points`; refined here by Newton to
        1e-12 relative.
    mode, crossing
        Name of the critical mode and the crossing direction (+1 destabilising in V); if
        ``crossing`` is 0 it is taken from the sign of d Re λ/dV.

    Returns
    -------
    BoundarySensitivity
        A singular or unconverged boundary carries a note and NaN derivatives.
    """
    n = model.n_states
    sol = solve_hopf_point(model, gear, Fz, V, omega)
    notes: list[str] = []
    if not sol.converged:
        notes.append(f"Newton on the extended Hopf system did not converge from V = {V:.6g} "
                     f"m/s (residual {sol.residual:.2g}); derivatives not computed")
    a = square(sol.problem.jacobian(sol.u), n)
    cond = _equilibrated_condition(a)
    slope, others = _growth_slope(model, sol)
    if crossing == 0:
        crossing = 1 if slope > 0 else -1
    if others and min(others) < NEAR_DOUBLE_HOPF:
        notes.append(f"another oscillatory mode is nearly critical (|Re μ|/|μ| = "
                     f"{min(others):.2g}): close to a double-Hopf point, where the critical "
                     "mode of the stability boundary changes")
    names = [nm for nm in model.parameters if nm != "V"]
    idx = [model.param_index(nm) for nm in names]
    d = np.full(len(names), np.nan)
    if sol.converged and cond < SINGULAR_CONDITION and math.isfinite(cond):
        import scipy.linalg as sla

        rhs = -_parameter_columns(sol, n)[:, idx]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lu = sla.lu_factor(a, check_finite=True)
            d = sla.lu_solve(lu, rhs)[-1] + 0.0  # the last unknown is V; no -0.0
    elif sol.converged:
        notes.append(f"G_(y,V) is singular (condition {cond:.2g}): the pair ±iω does not "
                     "cross the imaginary axis transversally in V (a fold of the Hopf curve, "
                     "a 1:1 resonance or ω → 0); dV_c/dp is undefined")
    Vc = sol.V if sol.converged else V
    el = np.asarray(sol.p[idx]) / Vc * d + 0.0
    gear_rows = [i for i, nm in enumerate(names) if nm != "Fz" and math.isfinite(el[i])]
    order = sorted(gear_rows, key=lambda i: -abs(el[i]))
    rank = {i: r + 1 for r, i in enumerate(order)}
    def row(i: int, nm: str) -> ParameterSensitivity:
        spec = parameter_spec(nm, model)
        return ParameterSensitivity(nm, spec.symbol, spec.unit, float(sol.p[idx[i]]),
                                    float(d[i]), float(el[i]), rank.get(i))

    rows = tuple(row(i, nm) for i, nm in enumerate(names) if nm != "Fz")
    rows += tuple(row(i, nm) for i, nm in enumerate(names) if nm == "Fz")
    return BoundarySensitivity(Vc, float(Fz), sol.omega if sol.converged else omega, mode,
                               int(crossing), slope, rows, cond, sol.residual, tuple(notes))


def hopf_sensitivity(model: Model, gear: Gear, Fz: float, V_min: float = 0.5,
                     V_max: float = 300.0) -> SensitivityResult:
    """Sensitivities dV_c/dp of every Hopf boundary of straight rolling at fixed Fz.

    Parameters
    ----------
    model, gear
        Model and gear.
    Fz
        Vertical force, N.
    V_min, V_max
        Velocity window searched for Hopf points, m/s (``0 < V_min < V_max``).

    Returns
    -------
    SensitivityResult
        One :class:`BoundarySensitivity` per Hopf point found by
        :func:`~shimmylab.analyses.stability.linear_hopf_points`, by increasing V_c.
    """
    from shimmylab.analyses.stability import linear_hopf_points

    points = linear_hopf_points(model, gear, Fz, V_min, V_max)
    out = tuple(boundary_sensitivity(model, gear, Fz, h.V, h.omega, h.mode, h.crossing)
                for h in points)
    return SensitivityResult(model.name, gear.name, float(Fz), (float(V_min), float(V_max)),
                             out)
