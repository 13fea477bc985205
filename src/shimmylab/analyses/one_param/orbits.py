"""Branches of periodic orbits in one parameter by orthogonal collocation (paper Figs. 2, 4).

:func:`orbit_branch` follows the periodic orbits born at a Hopf point, or through any given
orbit (:mod:`~shimmylab.analyses.one_param.starts`), observes each one (Floquet multipliers,
size, amplitudes), ends where the branch closes, shrinks onto an equilibrium or leaves the
model's validity, and labels folds of cycles (SL), torus (TR), period-doubling (PD) and
branch points (BP) from the multipliers.
"""

from __future__ import annotations

import functools
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.one_param.inputs import (
    check_mesh,
    check_parameter,
    check_range,
    describe,
    followed,
    mu_scale,
)
from shimmylab.analyses.one_param.special import (
    next_label,
    nontrivial_multipliers,
    operating_values,
    previous_regular,
    stability_change,
    turns_back,
    without_nearest,
)
from shimmylab.analyses.one_param.starts import orbit_start, start_value
from shimmylab.analyses.simulation import default_model
from shimmylab.errors import InputError
from shimmylab.kinds import BranchKind, PointKind
from shimmylab.model.params import Gear, default_gear
from shimmylab.numerics.continuation.core import Point, Settings, Stop
from shimmylab.numerics.continuation.follow import Half
from shimmylab.numerics.continuation.problem import named_part
from shimmylab.progress import Progress
from shimmylab.results import Branch, SpecialPoint, mark_located

if TYPE_CHECKING:
    from shimmylab.model.base import Model


def orbit_branch(
    model: Model | None = None,
    gear: Gear | None = None,
    start: SpecialPoint | Any = None,
    parameter: str = "V",
    stop: float | None = None,
    *,
    lower: float | None = None,
    upper: float | None = None,
    V: float = 40.0,
    Fz: float = 150e3,
    mode: str | None = None,
    ntst: int = 40,
    ncol: int = 4,
    amplitude: float = 1e-3,
    direction: int = 1,
    settings: Settings | None = None,
    on_progress: Progress | None = None,
    counts: dict[str, int] | None = None,
    fixed: dict[str, float] | None = None,
    through: tuple[float, float] | None = None,
    stop_at_fold: bool = False,
) -> Branch:
    """Continue periodic orbits in one parameter by orthogonal collocation.

    Parameters
    ----------
    start
        A Hopf :class:`SpecialPoint` of an equilibrium branch (the orbits are born there),
        or a :class:`~shimmylab.results.Trajectory` whose last period is taken as the first
        orbit (e.g. a simulated, settled shimmy), or a ``(Branch, label_or_index)`` pair of
        a stored orbit branch.
    parameter
        The continued parameter; ``lower``/``upper`` bound it (SI; default: the paper's
        window, V in [0.5, 180] m/s or Fz in [1 kN, 1000 kN]).
    V, Fz, fixed
        The other parameters (taken from ``start`` where it carries them).
    mode
        Name of the orbit family (``"torsional"``, ``"lateral"``), used for labels Tt / Tl;
        default the Hopf point's mode, or the dominant group of the start orbit.
    ntst, ncol
        Collocation mesh intervals and degree.
    amplitude
        Size of the first step off a Hopf point, in the weighted norm.
    direction
        From a stored or simulated orbit: +1 towards larger, −1 towards smaller values of
        the parameter (from a Hopf point the orbits always grow away from it).
    through
        A range ``(a, b)`` of the parameter: the run stops once the branch has entered it
        and left it again (used to follow a branch from outside into a window).
    stop_at_fold
        Stop one point past the first fold of cycles (SL), once the branch has turned back
        in the parameter there.
    """
    model = model or default_model()
    gear = gear or default_gear(model)
    fixed = dict(fixed or {})
    check_parameter(model, parameter)
    check_mesh(ntst, ncol)
    c = model.compiled()
    idx = model.param_index(parameter)
    n = model.n_states
    limits = {"V": (0.5, 180.0), "Fz": (1e3, 1e6)}.get(parameter, (-np.inf, np.inf))
    lo = limits[0] if lower is None else lower
    hi = limits[1] if upper is None else upper
    if stop is not None:  # one end of the window given as the target
        here = start_value(start, model, parameter, V, Fz, fixed)
        lo, hi = (lo, stop) if stop > here else (stop, hi)
    check_range(parameter, lo, hi)
    # a start outside the range would end the run at once, on the bound (2 points)
    known = not isinstance(start, SpecialPoint) or parameter in start.values
    here = start_value(start, model, parameter, V, Fz, fixed) if known else float("nan")
    # (1e-6 of the range: an orbit landed on a bound is polished afterwards and may move
    # off it by ~1e-8)
    if np.isfinite(here) and not lo - 1e-6 * (hi - lo) <= here <= hi + 1e-6 * (hi - lo):
        raise InputError("start", describe(parameter, here),
                         f"a start inside the range {parameter} in [{lo:.6g}, {hi:.6g}] "
                         f"(window_orbits follows a branch from outside into a window)")

    p, u0, heading, prob, mode = orbit_start(model, gear, c, start, idx, n, parameter,
                                             V, Fz, fixed, mode, ntst, ncol, amplitude)
    if not isinstance(start, SpecialPoint):
        heading = heading * (1 if direction >= 0 else -1)
    base = settings or Settings(ds=0.02, ds_max=2.0, ds_min=1e-8, max_points=2000,
                                newton_tol=1e-8)
    run_settings = replace(base, mu_min=lo, mu_max=hi, mu_scale=mu_scale(parameter))

    accepted: dict[str, float] = {}

    def observe(u: np.ndarray, t: np.ndarray) -> dict[str, Any]:
        from shimmylab.numerics.continuation.core import NewtonFailure

        fit, u = prob.polished(u, t)  # crossings of the kink on mesh points
        shape = fit.evaluate(u, _GRID)
        size = float(np.sqrt(np.mean(np.sum((shape - shape.mean(axis=0)) ** 2, axis=1))))
        # x ≡ const solves the collocation equations for every T and μ: a long step near a
        # fold, or near a band of a nonsmooth model where the equations are linear, can
        # land there.  A collapse of a sizeable orbit in one step, or of any orbit by three
        # orders of magnitude (an orbit shrinking onto a Hopf point does so gradually), is
        # refused, so the core retries with a shorter step.
        before = accepted.get("size", 0.0)
        if size < 0.3 * before and before > 0.1 * accepted["largest"] or size < 1e-3 * before:
            raise NewtonFailure("the orbit collapsed in one step (trivial solution)")
        mult = fit.multipliers(u)
        rest = nontrivial_multipliers(mult)
        max_abs = fit.norm_max(u)
        tau, x, T, mu = fit.orbit(u)
        dmu = float(named_part(prob, t, "parameters")[0])
        return {"tests": _orbit_tests(rest, dmu), "multipliers": mult, "T": T, "mu": mu,
                "max_abs": max_abs, "stable": bool(np.all(np.abs(rest) < 1.0)),
                "n_unstable": int(np.sum(np.abs(rest) > 1.0)), "profile": (tau, x),
                "shape": shape, "size": size}

    last: dict[str, Any] = {}
    bounded = _bounded_coordinates(model)

    def until(point: Point) -> str | tuple[Stop, str] | None:
        # a closed loop (isola): back at the first orbit after having gone round
        # (the parameter passes its first value again, with the first orbit's amplitude)
        d = point.data
        if stop_at_fold:  # (asked of regular points only: special points come after)
            # the parameter has moved against its first direction for three steps
            step = np.sign(d["mu"] - last.get("mu", d["mu"]))
            if step != 0:
                first_step = last.setdefault("first_step", step)
                last["back"] = last.get("back", 0) + 1 if step == -first_step else 0
                if last["back"] >= 3:
                    return "passed the first fold of cycles"
        first = last.setdefault("first", d)
        mu_prev = last.get("mu", d["mu"])
        last["mu"] = d["mu"]
        last["travel"] = last.get("travel", 0.0) + point.ds
        if (last["travel"] > 3 * run_settings.ds_max and d is not first
                and (mu_prev - first["mu"]) * (d["mu"] - first["mu"]) <= 0):
            a0, a1 = first["max_abs"], d["max_abs"]
            if np.all(np.abs(a1 - a0) <= 0.05 * np.maximum(a0, 1e-12)):
                return (Stop.CLOSED_LOOP,
                        "the branch closed on itself (an isola or a loop): complete")
        # through zero amplitude (a Hopf point) the continuation would come back along the
        # same family.  The orbit's size, independent of its phase (symmetric orbits of the
        # odd shimmy models may change phase by half a period), then has a minimum near 0.
        size = point.data["size"]
        accepted["size"] = size
        accepted["largest"] = max(accepted.get("largest", 0.0), size)
        sizes = last.setdefault("sizes", [])
        sizes.append(size)
        largest = max(sizes)
        if (len(sizes) >= 3 and sizes[-2] < sizes[-3] and sizes[-1] > sizes[-2]
                and sizes[-2] < 0.05 * largest):
            return "the orbits shrank onto an equilibrium (a Hopf point)"
        beyond = _beyond_bounds(model, bounded, point.data["max_abs"])
        if beyond is not None:
            return beyond
        if through is not None:
            inside = min(through) <= d["mu"] <= max(through)
            if inside:
                last["entered"] = True
            elif last.get("entered"):
                return (f"the branch passed through {parameter} in [{min(through):.6g}, "
                        f"{max(through):.6g}] and left it")
        return None

    run = followed(prob, u0, run_settings, observe, until=until, direction=heading,
                   both_sides=False, on_progress=on_progress, what=parameter).forward
    points = run.points
    return _orbit_branch_result(model, gear, parameter, p, idx, points, run, mode,
                                {} if counts is None else counts)


def _orbit_branch_result(model: Model, gear: Gear, parameter: str, p: np.ndarray, idx: int,
                         points: list[Point], run: Half, mode: str | None,
                         counts: dict[str, int]) -> Branch:
    specials: list[SpecialPoint] = []
    stable = [pt.data["stable"] for pt in points]
    largest = max(pt.data["size"] for pt in points)
    for i, pt in enumerate(points):
        event = pt.data.get("event")
        if event is None:
            continue
        values = operating_values(model, p)
        values[parameter] = float(pt.data["mu"])
        before = bool(previous_regular(points, i).data["stable"])
        rest = nontrivial_multipliers(pt.data["multipliers"])
        common = {"multipliers": pt.data["multipliers"]}
        if event == "fold":
            if not turns_back(points, i):
                continue  # dμ/ds ~ 0 changed sign by round-off (e.g. next to a Hopf point)
            others = without_nearest(rest, [1.0])
            change = stability_change(before, bool(np.all(np.abs(others) < 1)))
            specials.append(SpecialPoint(PointKind.SL, next_label("SL", None, counts), i, values,
                                         pt.data["T"], change, common))
        elif event == "tr":
            k = int(np.argmin(np.abs(np.abs(rest) - 1.0) + np.where(rest.imag > 0, 0, np.inf)))
            if not (rest[k].imag > 1e-6 and abs(abs(rest[k]) - 1.0) < 1e-4):
                continue  # neutral saddle of cycles
            theta = float(np.angle(rest[k]))
            others = without_nearest(rest, [rest[k], np.conj(rest[k])])
            change = stability_change(before, bool(np.all(np.abs(others) < 1)))
            specials.append(SpecialPoint(PointKind.TR, next_label("T", mode, counts), i, values,
                                         pt.data["T"], change,
                                         {**common, "rotation_number": theta / (2 * np.pi)}))
        elif event == "one":
            if any(p2.data.get("event") == "fold" and abs(p2.data["mu"] - pt.data["mu"])
                   < 1e-4 * mu_scale(parameter) for p2 in points):
                continue  # the second multiplier 1 of a fold of cycles
            if pt.data["size"] < 1e-2 * largest:
                continue  # the multiplier along the family of an orbit next to a Hopf point
            others = without_nearest(rest, [1.0])
            change = stability_change(before, bool(np.all(np.abs(others) < 1)))
            specials.append(SpecialPoint(PointKind.BP, next_label("BP", None, counts), i, values,
                                         pt.data["T"], change, common))
        elif event == "pd":
            others = without_nearest(rest, [-1.0])
            change = stability_change(before, bool(np.all(np.abs(others) < 1)))
            specials.append(SpecialPoint(PointKind.PD, next_label("PD", None, counts), i, values,
                                         pt.data["T"], change, common))
    cols: dict[str, np.ndarray] = {
        parameter: np.array([pt.data["mu"] for pt in points]),
        "period_s": np.array([pt.data["T"] for pt in points]),
        "max_abs": np.array([pt.data["max_abs"] for pt in points]),
        "multipliers": np.array([pt.data["multipliers"] for pt in points]),
        "stable": np.array(stable),
        "n_unstable": np.array([pt.data["n_unstable"] for pt in points]),
        "arclength": np.cumsum([pt.ds for pt in points]),
    }
    cols["frequency_Hz"] = 1.0 / cols["period_s"]
    for name in ("V", "Fz"):
        cols[name] = (cols[parameter] if name == parameter else
                      np.full(len(points), p[model.param_index(name)]))
    cols.update(amplitude_columns(model, p, cols["max_abs"]))
    nodes = max(pt.data["profile"][0].size for pt in points)
    tau = np.full((len(points), nodes), np.nan)
    prof = np.full((len(points), nodes, model.n_states), np.nan)
    for i, pt in enumerate(points):
        t_i, x_i = pt.data["profile"]
        tau[i, :t_i.size], prof[i, :t_i.size] = t_i, x_i
    cols["profile_tau"], cols["profile_x"] = tau, prof
    assert run.stop is not None
    message = run.reason or run.stop.message
    mark_located(specials, points)
    return Branch(BranchKind.PERIODIC, model.name, gear.name, parameter, cols, specials,
                  run.stop.value, message, {"mode": mode or "", "parameters": p.tolist()})


def _orbit_tests(mult: np.ndarray, tangent_mu: float) -> dict[str, float]:
    """Test functions of cycles from the multipliers without the trivial one.

    ``fold``: dμ/ds (a fold of the branch in the parameter); ``pd``: Π (1 + μ_i);
    ``tr``: Π_{i<j} (μ_i μ_j − 1), zero when a complex pair lies on the unit circle (or two
    real multipliers are reciprocal, a neutral saddle, which is discarded afterwards);
    ``one``: Π (μ_i − 1), zero when a second multiplier reaches 1 — at a fold (then the
    point is the SL found by ``fold``) or at a branch point of cycles (e.g. a symmetry-
    breaking pitchfork of the odd-symmetric shimmy models), labelled BP.
    """
    i, j = _pairs(mult.size)
    return {"fold": float(tangent_mu),
            "one": float(np.prod(mult - 1.0).real),
            "pd": float(np.prod(1.0 + mult).real),
            "tr": float(np.prod(mult[i] * mult[j] - 1.0).real)}


@functools.lru_cache(maxsize=16)
def _pairs(k: int) -> tuple[np.ndarray, np.ndarray]:
    """The index pairs i < j of k multipliers."""
    return np.triu_indices(k, 1)


_GRID = np.linspace(0.0, 1.0, 64, endpoint=False)


def amplitude_columns(model: Model, p: np.ndarray, max_abs: np.ndarray
                      ) -> dict[str, np.ndarray]:
    """Orbit amplitudes in display units from the largest |x_i| over each orbit
    (``max_abs``, shape ``(K, n)``), from what the model declares: ``max_<c>_deg`` for the
    coordinate ``c`` (first state) of each oscillatory group measured in rad;
    ``max_<c>_star_mm`` where the model has an output ``<c>_star`` in m (the stroke of that
    coordinate at ground level, evaluated at the coordinate's largest amplitude); and
    ``max_<s>_m`` for every other state ``s`` in m (e.g. a tyre deformation)."""
    cols: dict[str, np.ndarray] = {}
    coords = [model.groups[g][0] for g in model.oscillatory_groups]
    outputs = {q.name: q for q in model.outputs}
    for i in coords:
        s = model.states[i]
        if s.unit == "rad":
            cols[f"max_{s.name}_deg"] = np.degrees(max_abs[:, i])
    for i in coords:
        s = model.states[i]
        star = outputs.get(f"{s.name}_star")
        if star is not None and star.unit == "m" and len(max_abs):
            x = np.zeros((len(max_abs), model.n_states))
            x[:, i] = max_abs[:, i]
            out = model.compiled().outputs(x, np.broadcast_to(p, (len(x), p.size)))
            cols[f"max_{s.name}_star_mm"] = 1e3 * np.asarray(out[star.name])
    for i, s in enumerate(model.states):
        if i not in coords and s.unit == "m":
            cols[f"max_{s.name}_m"] = max_abs[:, i]
    return cols


def _bounded_coordinates(model: Model) -> list[tuple[str, int]]:
    """(group, index of its coordinate) of every oscillatory group, in the model's order."""
    groups = model.groups
    return [(g, groups[g][0]) for g in model.oscillatory_groups]


def _beyond_bounds(model: Model, coordinates: list[tuple[str, int]],
                   max_abs: np.ndarray) -> str | None:
    """The first oscillatory coordinate (of ``coordinates``, from
    :func:`_bounded_coordinates`) whose amplitude exceeds its declared bound, as a sentence,
    or None."""
    for g, i in coordinates:
        s = model.states[i]
        if max_abs[i] > s.bound:
            return (f"the {g} amplitude |{s.name}| exceeded {s.bound:.4g} {s.unit}, outside "
                    f"the model's validity ({s.bound_reason})" if s.bound_reason else
                    f"the {g} amplitude |{s.name}| exceeded {s.bound:.4g} {s.unit}, outside "
                    "the model's validity")
    return None
