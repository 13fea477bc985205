"""The shimmy-damper study: the torsional damping cψ that keeps straight rolling stable over
an operating envelope V ∈ [V1, V2], Fz ∈ [F1, F2].

Let R(c) = max over the envelope E of the largest real part of the eigenvalues of straight
rolling at cψ = c.  The damping is acceptable where R(c) < 0.  R is continuous, so it can
change sign only at a value c* where an eigenvalue pair is on the imaginary axis at a point
of E at which its real part is largest over E.  For each pair the Hopf points form a surface
H = {(V, Fz, c): Re λ = 0}; a largest real part of zero at (V*, Fz*) at c* is one of

1. a *corner* of E: a Hopf point in c at fixed (V, Fz) (root of the largest real part in c,
   Brent's method on the LAPACK eigenvalues);
2. an *edge* extremum: a point where the Hopf curve of H in (c, s) along an edge of E (s the
   free operating parameter, the other one held at its bound) has an extremum in c; the
   curves are continued with the extended Hopf system of
   :mod:`shimmylab.numerics.continuation.hopf_curve` and the extrema located as zeros of
   the c component of the tangent (Brent's method to 1e-9 in arclength);
3. an *interior* critical point of c on H, ∂c/∂V = ∂c/∂Fz = 0: the folds in c of the Hopf
   curves in (c, V) at fixed Fz are continued in Fz with the minimally augmented system of
   :mod:`shimmylab.numerics.continuation.hopf_extremum` (Govaerts 2000, Sect. 4.3), and
   the critical points are the zeros of the c component of that curve's tangent.

Between two consecutive candidate values the sign of R is constant; it is tested once per
interval — the envelope on a grid plus the candidate points at the middle of the interval,
and each bounding candidate's own point just inside the interval — so the stable intervals
of c end exactly at candidate values.  No bisection over simulations and no refinement of
a grid in c is involved.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.model.params import OPERATING_SPECS, PARAM_SPECS, Gear
from shimmylab.numerics.continuation.core import Point, Settings
from shimmylab.numerics.continuation.follow import follow
from shimmylab.numerics.continuation.hopf_curve import HopfCurveProblem
from shimmylab.numerics.continuation.hopf_extremum import HopfExtremumProblem
from shimmylab.numerics.continuation.problem import named_part
from shimmylab.progress import Progress

if TYPE_CHECKING:
    from shimmylab.model.base import Model

__all__ = ["Candidate", "DamperStudy", "HopfBoundary", "StableInterval", "UnstableRegion",
           "damper_study", "envelope_max_real"]



# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Candidate:
    """A value of cψ at which a Hopf point of straight rolling touches the envelope at a
    maximum of its real part.

    Attributes
    ----------
    c_psi
        Torsional damping, N m s/rad.
    V, Fz
        The critical operating point, m/s and N.
    mode
        Name of the critical mode (``torsional``, ``lateral``).
    omega
        Angular frequency of the critical pair, rad/s.
    source
        ``"corner"``, ``"edge V=…"``/``"edge Fz=…"`` (extremum of a Hopf curve along that
        edge) or ``"interior"`` (critical point of cψ on the Hopf surface).
    """

    c_psi: float
    V: float
    Fz: float
    mode: str
    omega: float
    source: str

    def as_dict(self) -> dict[str, Any]:
        return {"c_psi_N_m_s_rad": self.c_psi, "V_m_s": self.V, "Fz_N": self.Fz,
                "mode": self.mode, "frequency_Hz": self.omega / (2 * math.pi),
                "source": self.source}


@dataclass(frozen=True)
class StableInterval:
    """An interval of cψ (N m s/rad) on which straight rolling is stable over the whole
    envelope; an end is a :class:`Candidate`, or ``None`` where it is the end of the search
    range (the interval may go on beyond it)."""

    lower: float
    upper: float
    lower_point: Candidate | None
    upper_point: Candidate | None

    def as_dict(self) -> dict[str, Any]:
        return {"c_psi_lower_N_m_s_rad": self.lower, "c_psi_upper_N_m_s_rad": self.upper,
                "lower": self.lower_point.as_dict() if self.lower_point else "search range",
                "upper": self.upper_point.as_dict() if self.upper_point else "search range"}


@dataclass(frozen=True)
class UnstableRegion:
    """Where a mode is unstable at the most favourable damping when no cψ in the range
    stabilises the whole envelope.

    Attributes
    ----------
    mode
        The mode.
    c_psi
        The damping of the smallest unstable region (largest stable share of the envelope
        among the damping values tested), N m s/rad.
    V_range, Fz_range
        Extent of the unstable region at that damping, m/s and N (grid resolution
        ``resolution``).
    share
        Share of the envelope (grid points) where the mode is unstable at ``c_psi``.
    persistent_V_range, persistent_Fz_range
        Extent of the grid points where the mode is unstable at *every* tested damping of
        the range (None if there are none).
    max_real
        Largest real part of the mode over the envelope at ``c_psi``, 1/s.
    always
        Whether the mode is unstable somewhere in the envelope at every damping tried (if
        not, other modes are unstable where this one is stabilised).
    resolution
        Grid spacing (ΔV m/s, ΔFz N) of the extents.
    """

    mode: str
    c_psi: float
    V_range: tuple[float, float]
    Fz_range: tuple[float, float]
    share: float
    persistent_V_range: tuple[float, float] | None
    persistent_Fz_range: tuple[float, float] | None
    max_real: float
    resolution: tuple[float, float]
    always: bool = True

    def describe(self, c_range: tuple[float, float], Fz_envelope: tuple[float, float]) -> str:
        """One line, e.g. ``lateral mode unstable for every c_psi in [0, 6000] N m s/rad; at
        best (c_psi = 6000) for Fz above 171 kN at V between 5 and 137 m/s …``."""
        lo, hi = self.Fz_range
        if hi >= Fz_envelope[1] and lo > Fz_envelope[0]:
            fz = f"Fz above {lo / 1e3:.4g} kN"
        elif lo <= Fz_envelope[0] and hi < Fz_envelope[1]:
            fz = f"Fz below {hi / 1e3:.4g} kN"
        else:
            fz = f"Fz between {lo / 1e3:.4g} and {hi / 1e3:.4g} kN"
        every = (f"for every c_psi in [{c_range[0]:g}, {c_range[1]:g}] N m s/rad"
                 if self.always else "at the most favourable c_psi")
        text = (f"{self.mode} mode unstable {every}; at best (c_psi = {self.c_psi:.6g}) for {fz} "
                f"at V between {self.V_range[0]:.4g} and {self.V_range[1]:.4g} m/s "
                f"({100 * self.share:.1f} % of the envelope, grid "
                f"{self.resolution[0]:.2g} m/s × {self.resolution[1] / 1e3:.2g} kN)")
        if self.persistent_Fz_range and self.persistent_V_range:
            text += (f"; unstable at every c_psi tried: Fz "
                     f"{self.persistent_Fz_range[0] / 1e3:.4g} to "
                     f"{self.persistent_Fz_range[1] / 1e3:.4g} kN, V "
                     f"{self.persistent_V_range[0]:.4g} to {self.persistent_V_range[1]:.4g} m/s")
        return text

    def as_dict(self) -> dict[str, Any]:
        return {"mode": self.mode, "c_psi_N_m_s_rad": self.c_psi,
                "V_range_m_s": list(self.V_range), "Fz_range_N": list(self.Fz_range),
                "share": self.share, "max_real_1_s": self.max_real, "always": self.always,
                "persistent_V_range_m_s": (list(self.persistent_V_range)
                                           if self.persistent_V_range else None),
                "persistent_Fz_range_N": (list(self.persistent_Fz_range)
                                          if self.persistent_Fz_range else None),
                "resolution": {"V_m_s": self.resolution[0], "Fz_N": self.resolution[1]}}


@dataclass(frozen=True)
class HopfBoundary:
    """A Hopf curve used by the study: in (cψ, s) at a fixed value of the other operating
    parameter (``kind="edge"`` on an edge of the envelope, ``"level"`` inside it), or a curve
    of extrema of cψ continued in Fz (``kind="extremum"``).  Arrays per point: ``c_psi``
    (N m s/rad), ``V`` (m/s), ``Fz`` (N), ``omega`` (rad/s)."""

    kind: str
    fixed: dict[str, float]
    mode: str
    c_psi: np.ndarray
    V: np.ndarray
    Fz: np.ndarray
    omega: np.ndarray
    stop: str

    def as_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "fixed": {f"{k}_{'m_s' if k == 'V' else 'N'}": v
                                             for k, v in self.fixed.items()},
                "mode": self.mode, "points": int(self.c_psi.size),
                "c_psi_extent_N_m_s_rad": [float(self.c_psi.min()), float(self.c_psi.max())],
                "V_extent_m_s": [float(self.V.min()), float(self.V.max())],
                "Fz_extent_N": [float(self.Fz.min()), float(self.Fz.max())],
                "stop": self.stop}


@dataclass(frozen=True)
class DamperStudy:
    """Result of :func:`damper_study`.

    Attributes
    ----------
    V_range, Fz_range
        The envelope, m/s and N.
    c_range
        The searched range of cψ, N m s/rad.
    intervals
        Stable intervals of cψ, increasing.
    candidates
        All candidate values found in the range (sorted).
    boundaries
        The Hopf curves continued.
    tests
        One entry per interval between consecutive candidates: ``c_psi`` tested, largest
        real part found (1/s), stable or not.
    scan
        Largest real part of each mode over a coarse envelope grid on a grid of cψ, for the
        plot: ``c_psi`` and one array per mode (1/s).
    unstable
        If no cψ in the range stabilises the whole envelope: the unstable regions at the
        most favourable damping, one per mode.
    """

    model: str
    gear: str
    V_range: tuple[float, float]
    Fz_range: tuple[float, float]
    c_range: tuple[float, float]
    intervals: list[StableInterval]
    candidates: list[Candidate]
    boundaries: list[HopfBoundary]
    tests: list[dict[str, Any]]
    scan: dict[str, np.ndarray]
    unstable: list[UnstableRegion] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def c_min(self) -> float | None:
        """The smallest stabilising cψ, N m s/rad (None if none in the range)."""
        return self.intervals[0].lower if self.intervals else None

    @property
    def c_max(self) -> float | None:
        """The largest cψ of the first stable interval, N m s/rad; None if that interval
        reaches the end of the search range (or there is none)."""
        if not self.intervals or self.intervals[0].upper_point is None:
            return None
        return self.intervals[0].upper

    @property
    def min_point(self) -> Candidate | None:
        return self.intervals[0].lower_point if self.intervals else None

    @property
    def max_point(self) -> Candidate | None:
        return self.intervals[0].upper_point if self.intervals else None

    def as_dict(self) -> dict[str, Any]:
        return {
            "model": self.model, "gear": self.gear,
            "V_range_m_s": list(self.V_range), "Fz_range_N": list(self.Fz_range),
            "c_psi_range_N_m_s_rad": list(self.c_range),
            "c_psi_min_N_m_s_rad": self.c_min, "c_psi_max_N_m_s_rad": self.c_max,
            "min_critical": self.min_point.as_dict() if self.min_point else None,
            "max_critical": self.max_point.as_dict() if self.max_point else None,
            "stable_intervals": [i.as_dict() for i in self.intervals],
            "unstable": [u.as_dict() | {"summary": u.describe(self.c_range, self.Fz_range)}
                         for u in self.unstable],
            "scan": {"c_psi_N_m_s_rad": self.scan["coefficient"],
                     **{f"{k}_max_real_1_s": v for k, v in self.scan.items()
                        if k != "coefficient" and not k.startswith("map")}},
            "candidates": [c.as_dict() for c in self.candidates],
            "interval_tests": self.tests,
            "hopf_boundaries": [b.as_dict() for b in self.boundaries],
            "seconds": self.seconds,
        }


# --------------------------------------------------------------------------- helpers
def damper_parameter(model: Model, parameter: str | None = None) -> str:
    """The parameter a damper study varies: ``parameter`` (checked against the model) or
    the linear coefficient of the model's damper law (its first parameter, the torsional
    damping cψ of the 2009 model).

    Raises
    ------
    InputError
        In one line, naming the model and the parameter it lacks (or its missing damper).
    """
    if parameter is not None:
        if parameter not in model.gear_parameters:
            raise InputError("parameter", parameter, f"a gear parameter of model "
                             f"{model.name}, which has no {parameter}: "
                             f"{', '.join(model.gear_parameters)}")
        return parameter
    if "damper" not in model.laws:
        raise InputError("model", model.name, "a model with a damper law (a damper "
                         "component) for the damper study")
    names = [n for n in model.law("damper").parameters if n in model.parameters]
    if not names:
        raise InputError("model", model.name, "a model whose damper law has a coefficient "
                         "among its parameters")
    return names[0]


def envelope_max_real(model: Model, gear: Gear, c_psi: float | np.ndarray,
                      V: np.ndarray, Fz: np.ndarray, by_mode: bool = False,
                      parameter: str | None = None) -> Any:
    """Largest real part (1/s) of straight rolling over the grid V × Fz (m/s × N, 1-D) at
    each damping ``c_psi`` (N m s/rad, scalar or 1-D; the damper parameter
    :func:`damper_parameter`); with ``by_mode`` a dict mode → largest real part of that
    named mode as well (key ``"all"`` for all eigenvalues)."""
    from shimmylab.analyses.simulation import equilibrium
    from shimmylab.analyses.stability import modes

    name = damper_parameter(model, parameter)
    c = np.atleast_1d(np.asarray(c_psi, dtype=float))
    p = model.param_vector(gear, np.asarray(V)[None, None, :], np.asarray(Fz)[None, :, None],
                           **{name: c[:, None, None]})
    m = modes(model, p, equilibrium(model, p))
    out = m.max_real.max(axis=(1, 2))
    if not by_mode:
        return out if np.ndim(c_psi) else float(out[0])
    res = {"all": out}
    for g in model.oscillatory_groups:
        res[g] = np.nanmax(m.of(g).real, axis=(1, 2))
    return res


def _modes(model: Model, p: np.ndarray) -> Any:
    """Eigenmodes of straight rolling x*(p) (computed) at parameter points ``p``."""
    from shimmylab.analyses.stability import modes

    return modes(model, p, model.straight_rolling(p))


def _point_eig(model: Model, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    jac = model.compiled().jac(model.straight_rolling(p), p)
    return np.linalg.eig(jac)


def _name_of(model: Model, p: np.ndarray, target: complex) -> tuple[str, complex]:
    """Name of the eigenvalue nearest ``target`` (Im > 0 side) and that eigenvalue."""
    from shimmylab.analyses.stability import order_modes

    w, v = _point_eig(model, p)
    named = order_modes(model, w, v, p)
    k = int(np.argmin(np.abs(named.eigenvalues - target)))
    return named.labels[named.codes[k]].rstrip("*"), complex(named.eigenvalues[k])


def _tracked(model: Model, p: np.ndarray, target: complex) -> tuple[complex, np.ndarray]:
    """The eigenvalue (Im >= 0) nearest ``target`` and its eigenvector, by LAPACK."""
    w, v = _point_eig(model, p)
    k = int(np.argmin(np.abs(w - target) + np.where(w.imag >= 0, 0.0, np.inf)))
    return complex(w[k]), v[:, k]


def _top(model: Model, p: np.ndarray) -> tuple[float, str, complex]:
    """Largest real part at one point (LAPACK), the name of its mode and the eigenvalue."""
    from shimmylab.analyses.stability import order_modes

    w, v = _point_eig(model, p)
    named = order_modes(model, w, v, p)
    k = int(np.argmax(named.eigenvalues.real))
    lam = complex(named.eigenvalues[k])
    return lam.real, named.labels[named.codes[k]].rstrip("*"), complex(lam.real, abs(lam.imag))


class _Scaled:
    """Coordinates measured in per cent of the window of each of (c, V, Fz)."""

    def __init__(self, c: tuple[float, float], V: tuple[float, float],
                 Fz: tuple[float, float]) -> None:
        self.s = {"c": (c[1] - c[0]) / 100, "V": (V[1] - V[0]) / 100,
                  "Fz": (Fz[1] - Fz[0]) / 100}

    def __getitem__(self, name: str) -> float:
        return self.s[name]


def _polyline_distance(points: np.ndarray, q: np.ndarray) -> float:
    """Distance of q from the polyline through ``points`` (k, d)."""
    if len(points) == 1:
        return float(np.linalg.norm(points[0] - q))
    a, b = points[:-1], points[1:]
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", q - a, d) / np.maximum(np.einsum("ij,ij->i", d, d),
                                                             1e-300), 0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * d - q, axis=1)))


# --------------------------------------------------------------------------- the study
STAGES = ("corners", "edges", "interior", "interval tests")
"""The stages of :func:`damper_study`, in order (its progress texts)."""


@dataclass
class _Work:
    model: Model
    gear: Gear
    V: tuple[float, float]
    Fz: tuple[float, float]
    c: tuple[float, float]
    scale: _Scaled
    on_progress: Progress | None
    n_seed: tuple[int, int] = (61, 121)
    param: str = ""
    """The damper parameter varied (:func:`damper_parameter`)."""
    candidates: list[Candidate] = field(default_factory=list)
    boundaries: list[HopfBoundary] = field(default_factory=list)
    extremum_seeds: list[tuple[np.ndarray, float, float, float, float]] = field(
        default_factory=list)

    def say(self, stage: int, text: str) -> None:
        if self.on_progress is not None:
            self.on_progress(stage, len(STAGES), text)

    def base(self, V: float, Fz: float, c: float) -> np.ndarray:
        return self.model.param_vector(self.gear, V, Fz, **{self.param: c})

    @property
    def c_wide(self) -> tuple[float, float]:
        """The window of cψ the curves may wander through (a quarter of the range beyond)."""
        span = self.c[1] - self.c[0]
        return self.c[0] - 0.25 * span, self.c[1] + 0.25 * span


def damper_study(
    model: Model | None = None,
    gear: Gear | None = None,
    V: tuple[float, float] = (5.0, 150.0),
    Fz: tuple[float, float] = (30e3, 700e3),
    c_psi: tuple[float, float] | None = None,
    *,
    n_seed: tuple[int, int] = (61, 121),
    levels: int = 3,
    n_test: int = 61,
    on_progress: Progress | None = None,
    parameter: str | None = None,
) -> DamperStudy:
    """The range of torsional damping cψ that keeps straight rolling stable over an envelope.

    Parameters
    ----------
    model, gear
        Default the Thota 2009 model and Table 1 gear (whose own cψ is replaced).
    V
        Velocity envelope (V1, V2), m/s, 0 < V1 < V2.
    Fz
        Vertical-force envelope (F1, F2), N, 0 <= F1 < F2.
    c_psi
        Search range of cψ, N m s/rad; default 0 to 20 times the gear's value (at least
        0 to 1000).
    n_seed
        Grid (edge parameter, cψ) on which the Hopf curves along each edge are seeded.
    levels
        Interior levels of Fz (besides F1 and F2) at which Hopf curves in (cψ, V) are
        computed to seed the curves of interior extrema.
    n_test
        Envelope grid (n_test × n_test) of the stability test of each interval.
    on_progress
        A :class:`~shimmylab.progress.Progress`, called as ``on_progress(k, 4, stage)``
        before each of the four stages (:data:`STAGES`).
    parameter
        The gear parameter varied; default the linear coefficient of the model's damper
        law (:func:`damper_parameter`: cψ of the 2009 model).  The ``c_psi`` names of the
        results and of the arguments stand for it.

    Returns
    -------
    DamperStudy
        The stable intervals, with the critical point and mode of each end.

    Raises
    ------
    InputError
        For a bad envelope or search range.
    """
    import time

    start = time.perf_counter()
    from shimmylab.analyses.simulation import default_model
    from shimmylab.model.params import default_gear

    model = model or default_model()
    name = damper_parameter(model, parameter)
    gear = gear or default_gear(model)
    V = _check_envelope("V", V)
    Fz = _check_envelope("Fz", Fz)
    from shimmylab.limits import check_count

    try:
        n_seed = (check_count("n_seed", n_seed[0], 3, 2000, "points"),
                  check_count("n_seed", n_seed[1], 3, 2000, "points"))
    except (TypeError, IndexError):
        raise InputError("n_seed", n_seed, "two integers (edge points, c_psi points)") from None
    levels = check_count("levels", levels, 0, 50, "levels")
    n_test = check_count("n_test", n_test, 3, 1000, "points per side")
    if c_psi is None:
        c_psi = (0.0, max(20.0 * float(gear.as_dict()[name]), 1000.0))
    c_psi = _check_c_range(c_psi, name, model)
    w = _Work(model, gear, V, Fz, c_psi, _Scaled(c_psi, V, Fz), on_progress, n_seed, name)

    w.say(0, STAGES[0])
    for v in V:
        for f in Fz:
            _corner_candidates(w, v, f)
    w.say(1, STAGES[1])
    for name, values in (("V", V), ("Fz", Fz)):
        for value in values:
            _edge_candidates(w, name, value, "edge")
    w.say(2, STAGES[2])
    for level in np.linspace(Fz[0], Fz[1], levels + 2)[1:-1]:
        _edge_candidates(w, "Fz", float(level), "level")
    _interior_candidates(w)

    cands = sorted((c for c in w.candidates if c_psi[0] < c.c_psi < c_psi[1]),
                   key=lambda c: c.c_psi)
    cands = _unique(cands)
    w.say(3, STAGES[3])
    intervals, tests = _classify(w, cands, n_test)
    unstable = [] if intervals else _unstable_regions(w, tests)
    scan = _scan(w, intervals[0].lower if intervals else unstable[0].c_psi if unstable
                 else w.c[1])
    return DamperStudy(model.name, gear.name, V, Fz, c_psi, intervals, cands, w.boundaries,
                       tests, scan, unstable, time.perf_counter() - start)


def _checked_range(name: str, rng: tuple[float, float], what: str,
                   model: Model | None = None) -> tuple[float, float]:
    """Both ends of a range of the parameter ``name`` valid (its spec), start below stop."""
    spec = OPERATING_SPECS.get(name) or (model.param_specs[name] if model is not None
                                         else PARAM_SPECS[name])
    try:
        lo, hi = (float(x) for x in rng)
    except (TypeError, ValueError):
        raise InputError(name, rng, "a range (start, stop)") from None
    spec.check(lo)
    spec.check(hi)
    if not lo < hi:
        raise InputError(name, rng, f"{what} with start below stop")
    return lo, hi


def _check_envelope(name: str, rng: tuple[float, float]) -> tuple[float, float]:
    return _checked_range(name, rng, "an envelope")


def _check_c_range(rng: tuple[float, float], name: str, model: Model) -> tuple[float, float]:
    return _checked_range(name, rng, "a search range", model)


def _unique(cands: list[Candidate]) -> list[Candidate]:
    """One candidate per value (within 1e-9 of the range); a corner or edge point is kept
    before an interior one of the same value."""
    out: list[Candidate] = []
    for c in cands:
        if out and abs(c.c_psi - out[-1].c_psi) <= 1e-9 * max(1.0, abs(c.c_psi)) and \
                abs(c.V - out[-1].V) < 1e-6 * max(1.0, c.V) and \
                abs(c.Fz - out[-1].Fz) < 1e-6 * max(1.0, c.Fz):
            continue
        out.append(c)
    return out


# --------------------------------------------------------------------------- (1) corners
def _corner_candidates(w: _Work, V: float, Fz: float, n: int = 801) -> None:
    """Roots in cψ of the largest real part at the corner (V, Fz)."""
    from scipy.optimize import brentq


    lo, hi = w.c
    cs = np.linspace(lo, hi, n)
    r = _modes(w.model, w.model.param_vector(w.gear, V, Fz, **{w.param: cs})).max_real

    def f(c: float) -> float:
        return _top(w.model, w.base(V, Fz, c))[0]

    for i in np.nonzero(np.sign(r[:-1]) * np.sign(r[1:]) < 0)[0]:
        a, b = cs[i], cs[i + 1]
        if f(a) * f(b) > 0:
            continue
        root = brentq(f, a, b, xtol=1e-12 * max(1.0, hi), rtol=4 * np.finfo(float).eps)
        re, mode, lam = _top(w.model, w.base(V, Fz, root))
        if abs(re) > 1e-6 * abs(lam) or lam.imag == 0:
            continue  # not a Hopf point (a real eigenvalue through zero is not expected)
        w.candidates.append(Candidate(float(root), V, Fz, mode, lam.imag, "corner"))


# --------------------------------------------------------------------------- (2) edges
def _source(name: str, value: float) -> str:
    return f"edge V={value:g} m/s" if name == "V" else f"edge Fz={value / 1e3:g} kN"


def _edge_candidates(w: _Work, fixed: str, value: float, kind: str) -> None:
    """Hopf curves in (cψ, s) at ``fixed`` = value, s the other operating parameter; their
    extrema in cψ inside the window of s are candidates (``kind="edge"``) and, at fixed Fz,
    seeds of the interior extremum curves."""
    from scipy.optimize import brentq


    s_name = "Fz" if fixed == "V" else "V"
    s_lo, s_hi = w.Fz if s_name == "Fz" else w.V
    n_s, n_c = w.n_seed
    s = np.linspace(s_lo, s_hi, n_s)
    cs = np.linspace(w.c[0], w.c[1], n_c)
    p = (w.model.param_vector(w.gear, value, s[None, :], **{w.param: cs[:, None]}) if fixed == "V"
         else w.model.param_vector(w.gear, s[None, :], value, **{w.param: cs[:, None]}))
    m = _modes(w.model, p)
    curves: list[np.ndarray] = []  # scaled (c, s) polylines of this edge
    sc, ss = w.scale["c"], w.scale[s_name]

    def at(x: float, cell: tuple[int, int, int, int]) -> np.ndarray:
        i, j, i2, j2 = cell
        cc = cs[i] + x * (cs[i2] - cs[i])
        sv = s[j] + x * (s[j2] - s[j])
        return w.base(value, sv, cc) if fixed == "V" else w.base(sv, value, cc)

    # each named mode, and the eigenvalue of largest real part (continuous where the names
    # jump between strongly coupled modes: its zeros are the edge's stability boundary)
    top = np.take_along_axis(m.eigenvalues, np.argmax(m.eigenvalues.real, -1)[..., None],
                             -1)[..., 0]
    tracks = [m.of(g) for g in w.model.oscillatory_groups] + [top]
    for lam in tracks:
        re = lam.real
        seeds = []
        for axis in (0, 1):
            lo_ = [slice(None), slice(None)]
            hi_ = [slice(None), slice(None)]
            lo_[axis], hi_[axis] = slice(None, -1), slice(1, None)
            ra, rb = re[tuple(lo_)], re[tuple(hi_)]
            for i, j in np.argwhere(ra * rb < 0):
                i2, j2 = (i + 1, j) if axis == 0 else (i, j + 1)
                seeds.append(((int(i), int(j), int(i2), int(j2)),
                              float(ra[i, j] / (ra[i, j] - rb[i, j]))))
        for cell, t in seeds:
            i, j, i2, j2 = cell
            q = np.array([(cs[i] + t * (cs[i2] - cs[i])) / sc,
                          (s[j] + t * (s[j2] - s[j])) / ss])
            if any(_polyline_distance(cv, q) < 1.5 for cv in curves):
                continue
            target = complex(lam[i, j].real, abs(lam[i, j].imag))

            def f(x: float, cell: tuple[int, int, int, int] = cell,
                  target: complex = target) -> float:
                return _tracked(w.model, at(x, cell), target)[0].real

            fa, fb = f(0.0), f(1.0)
            if not (np.isfinite(fa) and np.isfinite(fb)) or fa * fb > 0:
                continue
            x = brentq(f, 0.0, 1.0, xtol=1e-12)
            pp = at(x, cell)
            lam0, vec = _tracked(w.model, pp, target)
            if abs(lam0.real) > 1e-6 * abs(lam0) or lam0.imag <= 0:
                continue  # a jump to another eigenvalue, not a crossing
            curve = _continue_edge(w, fixed, value, s_name, pp, lam0.imag, vec, kind)
            curves.append(np.column_stack([curve.c_psi / sc,
                                           (curve.Fz if s_name == "Fz" else curve.V) / ss]))


def _continue_edge(w: _Work, fixed: str, value: float, s_name: str, p: np.ndarray,
                   omega: float, q: np.ndarray, kind: str) -> HopfBoundary:
    """Continue the Hopf point (p, iω, q) in (cψ, s) both ways within the windows."""
    model = w.model
    c = model.compiled()
    n = model.n_states
    ic, i_s = model.param_index(w.param), model.param_index(s_name)
    s_lo, s_hi = w.Fz if s_name == "Fz" else w.V
    sc, ss = w.scale["c"], w.scale[s_name]
    fast = c.fast  # the compiled kernels (single points)
    prob = HopfCurveProblem(fast.rhs, fast.jac, fast.jac_p, fast.d2, fast.jac_xp, p, (ic, i_s),
                            n, (sc, ss))
    x0 = model.straight_rolling(p)
    u0 = prob.start(x0, float(omega), q, float(p[ic]), float(p[i_s]))
    c_lo, c_hi = w.c_wide
    settings = Settings(ds=0.5, ds_min=1e-9, ds_max=3.0, max_points=2000, newton_tol=1e-10,
                        mu_min=s_lo, mu_max=s_hi, mu_scale=ss)

    def observe(u: np.ndarray, t: np.ndarray) -> dict[str, Any]:
        return {"tests": {"extreme": float(named_part(prob, t, "parameters")[0])}}

    def until(point: Point) -> str | None:
        cv = named_part(prob, point.u, "parameters")[0]
        return None if c_lo <= cv <= c_hi else "c_psi left its window"

    followed = follow(prob, u0, settings, observe, until=until)
    pts = followed.points
    cv, sv = np.array([named_part(prob, pt.u, "parameters") for pt in pts]).reshape(-1, 2).T
    om = np.array([named_part(prob, pt.u, "omega")[0] for pt in pts])
    V = sv if s_name == "V" else np.full(sv.size, value)
    Fz = sv if s_name == "Fz" else np.full(sv.size, value)
    mode = ""
    for pt in pts:
        if pt.data.get("event") != "extreme":
            continue
        cc, s_here = (float(x) for x in named_part(prob, pt.u, "parameters"))
        here = {s_name: s_here, fixed: value}
        if not (s_lo < here[s_name] < s_hi):
            continue
        pp = w.base(here["V"], here["Fz"], cc)
        om0 = float(named_part(prob, pt.u, "omega")[0])
        name, _ = _name_of(model, pp, 1j * om0)
        mode = mode or name
        if kind == "edge":
            w.candidates.append(Candidate(cc, here["V"], here["Fz"], name, om0,
                                          _source(fixed, value)))
        if fixed == "Fz":
            vr = named_part(prob, pt.u, "eigenvector_re")
            vi = named_part(prob, pt.u, "eigenvector_im")
            w.extremum_seeds.append((vr + 1j * vi, om0, cc, here["V"], here["Fz"]))
    if not mode:
        k = len(pts) // 2
        pp = w.base(float(V[k]), float(Fz[k]), float(cv[k]))
        mode, _ = _name_of(model, pp, 1j * om[k])
    stops = "; ".join(half.ended for half in followed.halves)
    b = HopfBoundary(kind, {fixed: value}, mode, cv, V, Fz, om, stops)
    w.boundaries.append(b)
    return b


# --------------------------------------------------------------------------- (3) interior
class _BatchedExtremum(HopfExtremumProblem):
    """:class:`HopfExtremumProblem` whose Jacobian row of g is formed from one batched
    evaluation of the model's derivatives at all 2 (3n + 3) perturbed points (the same
    central differences of ∂G/∂(y, b) as the parent, about twenty times faster)."""

    def __init__(self, curve_ab: HopfCurveProblem, curve_ac: HopfCurveProblem,
                 index_c: int, scale_b: float = 1.0) -> None:
        super().__init__(curve_ab, curve_ac, index_c, scale_b)
        self._fns = curve_ab.f_x, curve_ab.f_xx, curve_ab.f_xp, curve_ab.f_p

    def _a_batch(self, u: np.ndarray) -> np.ndarray:
        """∂G/∂(y, b) at each row of u (B, 3n + 4), shape (B, 3n + 2, 3n + 2)."""
        ab = self.ab
        n, m = ab.n, self.m
        i1, i2 = ab.indices
        x, vr, vi = u[:, :n], u[:, n:2 * n], u[:, 2 * n:3 * n]
        om = u[:, 3 * n]
        p = np.repeat(ab.p[None, :], u.shape[0], axis=0)
        p[:, self.ic] = u[:, m + 2]
        p[:, i1], p[:, i2] = u[:, m + 1], u[:, m]
        f_x, f_xx, f_xp, f_p = self._fns
        j, h, fxp, fp = f_x(x, p), f_xx(x, p), f_xp(x, p), f_p(x, p)
        eye = np.eye(n)
        out = np.zeros((u.shape[0], 3 * n + 2, 3 * n + 2))
        out[:, :n, :n] = j
        out[:, :n, m] = fp[:, :, i2]
        r = slice(n, 2 * n)
        out[:, r, :n] = np.einsum("bijk,bk->bij", h, vr)
        out[:, r, n:2 * n] = j
        out[:, r, 2 * n:3 * n] = om[:, None, None] * eye
        out[:, r, 3 * n] = vi
        out[:, r, m] = np.einsum("bij,bj->bi", fxp[..., i2], vr)
        r = slice(2 * n, 3 * n)
        out[:, r, :n] = np.einsum("bijk,bk->bij", h, vi)
        out[:, r, n:2 * n] = -om[:, None, None] * eye
        out[:, r, 2 * n:3 * n] = j
        out[:, r, 3 * n] = -vr
        out[:, r, m] = np.einsum("bij,bj->bi", fxp[..., i2], vi)
        out[:, 3 * n, n:2 * n] = ab.c
        out[:, 3 * n + 1, 2 * n:3 * n] = ab.c
        return out

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        cu = self._curve_u(u)
        self.ac.c = self.ab.c
        j_ab = self.ab.jacobian(cu)
        y, a = cu[:self.m], cu[self.m]
        j_ac = self.ac.jacobian(np.concatenate([y, [a, float(u[self.m + 2])]]))
        top = np.hstack([j_ab[:, :self.m], j_ab[:, self.m + 1:self.m + 2],
                         j_ab[:, self.m:self.m + 1], j_ac[:, -1:]])
        _, w, v = self._g(u)
        steps = 1e-6 * np.maximum(1.0, np.abs(u))
        shift = np.diag(steps)
        a_mats = self._a_batch(np.vstack([u + shift, u - shift]))
        d_a = (a_mats[:u.size] - a_mats[u.size:]) / (2 * steps[:, None, None])
        row = -np.einsum("i,kij,j->k", v, d_a, w)
        self._set_c(float(u[self.m + 2]))
        return np.vstack([top, row[None, :]])


def _interior_candidates(w: _Work) -> None:
    """Continue each extremum in cψ of a (cψ, V) Hopf curve in Fz; the extrema of cψ along
    these curves strictly inside the envelope are candidates."""
    model = w.model
    c = model.compiled()
    n = model.n_states
    ic, iv, iz = (model.param_index(x) for x in (w.param, "V", "Fz"))
    sc, sv, sz = w.scale["c"], w.scale["V"], w.scale["Fz"]
    done: list[np.ndarray] = []
    c_lo, c_hi = w.c_wide
    for qv, om0, cc, V0, Fz0 in w.extremum_seeds:
        here = np.array([cc / sc, V0 / sv, Fz0 / sz])
        if any(_polyline_distance(d, here) < 0.5 for d in done):
            continue
        p = w.base(V0, Fz0, cc)
        x_eq = model.straight_rolling(p)
        fast = c.fast  # the compiled kernels (single points)
        ab = HopfCurveProblem(fast.rhs, fast.jac, fast.jac_p, fast.d2, fast.jac_xp, p, (ic, iv),
                              n, (sc, sv))
        ac = HopfCurveProblem(fast.rhs, fast.jac, fast.jac_p, fast.d2, fast.jac_xp, p, (ic, iz),
                              n, (sc, sz))
        prob = _BatchedExtremum(ab, ac, iz, sv)
        settings = Settings(ds=1.0, ds_min=1e-9, ds_max=4.0, max_points=400, newton_tol=1e-10,
                            mu_min=w.Fz[0], mu_max=w.Fz[1], mu_scale=sz)

        def observe(u: np.ndarray, t: np.ndarray, prob: _BatchedExtremum = prob
                    ) -> dict[str, Any]:
            return {"tests": {"extreme": float(named_part(prob, t, "a")[0])}}

        def until(point: Point, prob: _BatchedExtremum = prob) -> str | None:
            if not w.V[0] <= named_part(prob, point.u, "b")[0] <= w.V[1]:
                return "V left the envelope"
            if not c_lo <= named_part(prob, point.u, "a")[0] <= c_hi:
                return "c_psi left its window"
            return None

        u0 = prob.from_curve(ab.start(x_eq, om0, qv, cc, V0), Fz0)
        try:
            followed = follow(prob, u0, settings, observe, until=until)
        except RuntimeError:  # no Hopf extremum at this seed (the corrector failed there)
            continue
        pts = followed.points
        # columns (c_psi, V, Fz, omega)
        arr = np.array([np.concatenate([named_part(prob, pt.u, key) for key in ("a", "b", "c",
                                                                          "omega")])
                        for pt in pts])
        done.append(arr[:, :3] / np.array([sc, sv, sz]))
        mode = ""
        for pt, row in zip(pts, arr, strict=True):
            if pt.data.get("event") != "extreme":
                continue
            cv, vv, fz, om = (float(x) for x in row)
            if not (w.V[0] < vv < w.V[1] and w.Fz[0] < fz < w.Fz[1]):
                continue
            name, _ = _name_of(model, w.base(vv, fz, cv), 1j * om)
            mode = mode or name
            w.candidates.append(Candidate(cv, vv, fz, name, om, "interior"))
        if not mode:
            k = len(pts) // 2
            mode, _ = _name_of(model, w.base(float(arr[k, 1]), float(arr[k, 2]),
                                             float(arr[k, 0])), 1j * arr[k, 3])
        stops = "; ".join(half.ended for half in followed.halves)
        w.boundaries.append(HopfBoundary("extremum", {}, mode, arr[:, 0], arr[:, 1],
                                         arr[:, 2], arr[:, 3], stops))


# --------------------------------------------------------------------------- intervals
def _grid(w: _Work, n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.linspace(w.V[0], w.V[1], n), np.linspace(w.Fz[0], w.Fz[1], n)


def _max_real_at(w: _Work, c: float, V: np.ndarray, Fz: np.ndarray,
                 extra: list[tuple[float, float]]) -> float:
    """Largest real part over the grid and the extra points (V, Fz) at damping c."""

    r = envelope_max_real(w.model, w.gear, c, V, Fz)
    if extra:
        pts = np.array(extra)
        p = w.model.param_vector(w.gear, pts[:, 0], pts[:, 1], **{w.param: c})
        r = max(r, float(_modes(w.model, p).max_real.max()))
    return float(r)


def _classify(w: _Work, cands: list[Candidate], n_test: int
              ) -> tuple[list[StableInterval], list[dict[str, Any]]]:
    """Test each interval between consecutive candidates once; merge the stable ones."""
    V, Fz = _grid(w, n_test)
    extra = [(c.V, c.Fz) for c in cands]
    edges: list[float] = [w.c[0], *(c.c_psi for c in cands), w.c[1]]
    owners: list[Candidate | None] = [None, *cands, None]
    tests: list[dict[str, Any]] = []
    stable: list[bool] = []
    for k in range(len(edges) - 1):
        a, b = edges[k], edges[k + 1]
        mid = 0.5 * (a + b)
        r_mid = _max_real_at(w, mid, V, Fz, extra)
        eps = min(1e-4 * (w.c[1] - w.c[0]), 0.25 * (b - a))
        r_end = -np.inf
        for owner, cc in ((owners[k], a + eps), (owners[k + 1], b - eps)):
            if owner is not None:
                r_end = max(r_end, _top(w.model, w.base(owner.V, owner.Fz, cc))[0])
        ok = bool(r_mid < 0 and r_end < 0)
        stable.append(ok)
        tests.append({"c_psi_lower_N_m_s_rad": a, "c_psi_upper_N_m_s_rad": b,
                      "c_psi_tested_N_m_s_rad": mid, "max_real_1_s": r_mid,
                      "max_real_near_ends_1_s": float(r_end) if np.isfinite(r_end) else None,
                      "stable": ok})
    intervals: list[StableInterval] = []
    k = 0
    while k < len(stable):
        if not stable[k]:
            k += 1
            continue
        j = k
        while j + 1 < len(stable) and stable[j + 1]:
            j += 1
        intervals.append(StableInterval(edges[k], edges[j + 1], owners[k], owners[j + 1]))
        k = j + 1
    return intervals, tests


def _scan(w: _Work, c_map: float, n_c: int = 81, n_env: int = 31,
          n_map: int = 81) -> dict[str, np.ndarray]:
    """Largest real part per mode over an ``n_env`` grid of the envelope on ``n_c`` values of
    cψ, and the map of the largest real part over the envelope at ``c_map``."""
    V, Fz = _grid(w, n_env)
    cs = np.linspace(w.c[0], w.c[1], n_c)
    res = envelope_max_real(w.model, w.gear, cs, V, Fz, by_mode=True)

    Vm, Fm = _grid(w, n_map)
    mm = _modes(w.model, w.model.param_vector(w.gear, Vm[None, :], Fm[:, None],
                                               **{w.param: c_map}))
    return {"coefficient": cs, **{k: np.asarray(v) for k, v in res.items()},
            "map_coefficient": np.array(c_map), "map_V": Vm, "map_Fz": Fm,
            "map_max_real": mm.max_real}


def _unstable_regions(w: _Work, tests: list[dict[str, Any]], n: int = 201,
                      n_try: int = 61) -> list[UnstableRegion]:
    """The unstable region of each mode at the damping (among the interval tests, the ends
    of the range and 21 values across it) with the smallest unstable share of the envelope
    (on an ``n_try`` grid), measured on an ``n`` × ``n`` grid; the persistent region is the
    part unstable at every damping tried (``n_try`` grid)."""

    tried = sorted({w.c[0], w.c[1], *(t["c_psi_tested_N_m_s_rad"] for t in tests),
                    *np.linspace(w.c[0], w.c[1], 21)})
    Vt, Ft = _grid(w, n_try)
    p = w.model.param_vector(w.gear, Vt[None, :], Ft[:, None])
    ic = w.model.param_index(w.param)
    best: tuple[float, float, float] | None = None
    persistent: dict[str, np.ndarray] = {}
    always = dict.fromkeys(w.model.oscillatory_groups, True)
    for c in tried:
        p[..., ic] = c
        m = _modes(w.model, p)
        share = float(np.mean(m.max_real >= 0))
        for g in w.model.oscillatory_groups:
            un = m.of(g).real >= 0
            persistent[g] = persistent.get(g, np.ones_like(un)) & un
            always[g] &= bool(un.any())
        key = (share, float(m.max_real.max()), c)
        if best is None or key[:2] < best[:2]:
            best = key
    assert best is not None
    c_best = best[2]
    V, Fz = _grid(w, n)
    m = _modes(w.model, w.model.param_vector(w.gear, V[None, :], Fz[:, None],
                                              **{w.param: c_best}))
    out = []
    res = (float(V[1] - V[0]), float(Fz[1] - Fz[0]))
    for g in w.model.oscillatory_groups:
        re = m.of(g).real
        un = re >= 0
        if not un.any():
            continue
        iz, iv = np.nonzero(un)
        per = persistent[g]
        pz, pv = np.nonzero(per)
        out.append(UnstableRegion(
            g, float(c_best), (float(V[iv.min()]), float(V[iv.max()])),
            (float(Fz[iz.min()]), float(Fz[iz.max()])), float(un.mean()),
            (float(Vt[pv.min()]), float(Vt[pv.max()])) if per.any() else None,
            (float(Ft[pz.min()]), float(Ft[pz.max()])) if per.any() else None,
            float(np.nanmax(re)), res, always[g]))
    out.sort(key=lambda r: not r.always)
    return out
