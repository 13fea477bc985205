"""One-parameter continuation of equilibria and periodic orbits of a model (paper Figs. 2, 4).

:func:`equilibrium_branch` follows an equilibrium (straight rolling by default) in any
parameter and labels its Hopf points (with frequency, mode and first Lyapunov coefficient),
folds and branch points.  :func:`orbit_branch` follows the periodic orbits born at a Hopf
point, or through any given orbit, by orthogonal collocation, and labels folds of cycles
(SL), torus (TR) and period-doubling (PD) points from the Floquet multipliers.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.kinds import BranchKind, PointKind, point_label
from shimmylab.model.params import OPERATING_SPECS, PARAM_SPECS, Gear, default_gear
from shimmylab.numerics.continuation.core import Point, Settings, Stop
from shimmylab.numerics.continuation.equilibria import EquilibriumProblem, equilibrium_tests
from shimmylab.numerics.continuation.follow import Followed, Half, StartFailure, follow
from shimmylab.numerics.continuation.problem import named_part
from shimmylab.progress import Progress
from shimmylab.results import Branch, SpecialPoint, mark_located

if TYPE_CHECKING:
    from shimmylab.model.base import Model



def _spec(name: str) -> Any:
    return OPERATING_SPECS.get(name) or PARAM_SPECS.get(name)


def _check_parameter(model: Model, name: str) -> None:
    if name not in model.parameters:
        raise InputError("param", name, f"a parameter of model {model.name!r}: "
                         f"{', '.join(model.parameters)}")


def _check_range(name: str, start: float, stop: float) -> tuple[float, float]:
    spec = _spec(name)
    for value in (start, stop):
        if spec is not None:
            spec.check(value)
        elif not np.isfinite(value):
            raise InputError(name, value, "a finite number")
    if start == stop:
        raise InputError(name, f"{start}:{stop}", "a range with start != stop")
    return float(start), float(stop)


def _check_mesh(ntst: int, ncol: int) -> None:
    """The collocation mesh: ntst in [2, MAX_NTST] (a work limit), ncol in [1, 7]."""
    from shimmylab.limits import MAX_NTST, check_count
    from shimmylab.numerics.periodic.collocation import MAX_NCOL

    check_count("ntst", ntst, 2, MAX_NTST, "mesh intervals")
    check_count("ncol", ncol, 1, MAX_NCOL, "collocation points per interval")


def mu_scale(name: str) -> float:
    """Size of one display unit of a parameter in SI (1 kN for Fz, 1° for angles, else 1):
    continuation steps are measured in display units."""
    from shimmylab.units import display_scale

    return display_scale(getattr(_spec(name), "display_unit", None))


def _default_settings(name: str, start: float, stop: float,
                      settings: Settings | None) -> Settings:
    span = abs(stop - start) / mu_scale(name)
    base = settings or Settings(ds=span / 100, ds_max=span / 25, ds_min=span * 1e-9)
    return replace(base, mu_min=min(start, stop), mu_max=max(start, stop),
                   mu_scale=mu_scale(name))


def _values(model: Model, p: np.ndarray) -> dict[str, float]:
    return {name: float(p[model.param_index(name)]) for name in ("V", "Fz")
            if name in model.parameters}


def _label(kind: str, mode: str | None, counts: dict[str, int]) -> str:
    """The next label of ``kind`` (with the mode's initial, e.g. ``Ht1``) on a result."""
    return point_label(kind if mode is None else f"{kind}{mode[0]}", counts)


def _stability_change(before: bool, others_stable: bool) -> str:
    """The change of stability at a special point.

    ``before``: stability of the last regular point before it; ``others_stable``: whether
    every eigenvalue or multiplier other than the critical ones is stable at the point.
    Stability changes there only in that case, in the direction away from ``before``.
    """
    if not others_stable:
        return ""
    return "stable→unstable" if before else "unstable→stable"


def _turns_back(points: list[Point], i: int, reach: int = 3) -> bool:
    """Whether the branch reverses in its parameter about the located fold ``i``: over the
    ``reach`` regular points on each side the parameter moves both ways.  A sign change of
    dμ/ds by round-off (e.g. next to a Hopf point, where dμ/ds ~ 0) leaves μ monotonic."""
    regular = [k for k, q in enumerate(points) if q.data.get("event") is None]
    near = [k for k in regular if k < i][-reach:] + [k for k in regular if k > i][:reach]
    if len(near) < 3:
        return True  # too short a branch to contradict the test function
    step = np.diff([points[k].data["mu"] for k in near])
    return bool(np.any(step > 0) and np.any(step < 0))


def _previous_regular(points: list[Point], i: int, margin: float = 1e-3) -> Point:
    """The last point before ``i`` that is no special point and whose stability is clear:
    every eigenvalue's real part (or multiplier's modulus minus one, the trivial multiplier
    excluded) at least ``margin`` (relative) away from zero."""
    fallback = None
    for j in range(i - 1, -1, -1):
        d = points[j].data
        if d.get("event") is not None:
            continue
        fallback = fallback or points[j]
        if "multipliers" in d:
            gap = np.abs(np.abs(nontrivial_multipliers(d["multipliers"])) - 1.0)
        else:
            lam = d["eigenvalues"]
            gap = np.abs(lam.real) / np.maximum(np.abs(lam), 1e-300)
        if np.all(gap > margin):
            return points[j]
    return fallback or points[i]


def _without(values: np.ndarray, targets: list[complex]) -> np.ndarray:
    """``values`` without the entry nearest to each target (one each)."""
    rest = list(values)
    for z in targets:
        if rest:
            rest.pop(int(np.argmin(np.abs(np.array(rest) - z))))
    return np.array(rest)


# --------------------------------------------------------------------------- equilibria
def equilibrium_branch(
    model: Model | None = None,
    gear: Gear | None = None,
    parameter: str = "V",
    start: float = 0.5,
    stop: float = 180.0,
    *,
    V: float = 40.0,
    Fz: float = 150e3,
    x0: np.ndarray | None = None,
    settings: Settings | None = None,
    on_progress: Progress | None = None,
    counts: dict[str, int] | None = None,
    fixed: dict[str, float] | None = None,
) -> Branch:
    """Continue an equilibrium in one parameter and label its special points.

    Parameters
    ----------
    model, gear
        Default: the Thota (2009) model with the Table 1 gear.
    parameter
        The continued parameter (any of ``model.parameters``), continued from ``start`` to
        ``stop`` (SI units).
    V, Fz
        Operating point, m/s and N (the continued one is overridden by ``start``).
    x0
        Equilibrium at the start; default straight rolling, solved for by the model
        (:meth:`~shimmylab.model.base.Model.straight_rolling`).
    fixed
        Other parameters to override, SI.
    """
    from shimmylab.analyses.stability import hopf_mode, order_modes
    from shimmylab.numerics.normal_forms import lyapunov_at

    model = model or _default_model()
    gear = gear or default_gear(model)
    _check_parameter(model, parameter)
    start, stop = _check_range(parameter, start, stop)
    ops = {"V": V, "Fz": Fz}
    ops[parameter] = start
    overrides = dict(fixed or {})
    if parameter not in ("V", "Fz"):
        overrides[parameter] = start
    for k, v in ops.items():
        if k != parameter:
            OPERATING_SPECS[k].check(v)
    p0 = model.param_vector(gear, ops["V"], ops["Fz"], **overrides)
    c = model.compiled()
    idx = model.param_index(parameter)
    n = model.n_states
    problem = EquilibriumProblem(c.rhs, c.jac, c.jac_p, p0, idx, n)
    x_start = model.straight_rolling(p0) if x0 is None else np.asarray(x0, float)
    u0 = np.concatenate([x_start, [start]])
    direction = np.zeros(n + 1)
    direction[-1] = np.sign(stop - start)

    def observe(u: np.ndarray, t: np.ndarray) -> dict[str, Any]:
        p = problem.params(named_part(problem, u, "parameters")[0])
        jx = c.jac(named_part(problem, u, "state"), p)
        bordered = np.vstack([problem.jacobian(u), t[None, :]])
        lam = np.linalg.eigvals(jx)
        return {"tests": equilibrium_tests(jx, bordered), "eigenvalues": lam, "p": p,
                "stable": bool(np.all(lam.real < 0)), "n_unstable": int(np.sum(lam.real > 0))}

    run = _followed(problem, u0, _default_settings(parameter, start, stop, settings), observe,
                    name="x0", direction=direction, both_sides=False, on_progress=on_progress,
                    what=parameter).forward
    points = run.points

    specials: list[SpecialPoint] = []
    counts = {} if counts is None else counts
    for i, pt in enumerate(points):
        event = pt.data.get("event")
        if event is None:
            continue
        p = pt.data["p"]
        before = bool(_previous_regular(points, i).data["stable"])
        lam_all = pt.data["eigenvalues"]
        values = _values(model, p)
        values[parameter] = float(named_part(problem, pt.u, "parameters")[0])
        if event == "hopf":
            lam = pt.data["eigenvalues"]
            crit = int(np.argmin(np.abs(lam.real) + np.where(lam.imag > 0, 0.0, np.inf)))
            if not (lam[crit].imag > 0 and abs(lam[crit].real) < 1e-6 * abs(lam[crit])):
                continue  # a neutral saddle, not a Hopf point
            omega = float(lam[crit].imag)
            x_here = named_part(problem, pt.u, "state")
            if _on_straight_rolling(model, x_here, p):  # the name of the Hopf curve
                mode = hopf_mode(model, p, omega)[0]
            else:
                w_all, vecs = np.linalg.eig(c.jac(named_part(problem, pt.u, "state"), p))
                named = order_modes(model, w_all, vecs, p)
                j = int(np.argmin(np.abs(named.eigenvalues - lam[crit])))
                mode = named.labels[named.codes[j]].rstrip("*")
            nf = lyapunov_at(model, p, named_part(problem, pt.u, "state"), omega)
            rest = _without(lam_all, [1j * omega, -1j * omega])
            specials.append(SpecialPoint(
                PointKind.H, _label("H", mode, counts), i, values, 2 * np.pi / omega,
                _stability_change(before, bool(np.all(rest.real < 0))),
                {"mode": mode, "l1": nf.l1, "criticality": nf.criticality,
                 "omega_rad_s": omega}))
        elif event == "fold":
            if any(p2.data.get("event") == "bp" and abs(values[parameter] - float(
                    named_part(problem, p2.u, "parameters")[0]))
                   < 1e-6 * mu_scale(parameter) for p2 in points):
                continue  # det f_x vanishes at a branch point too: that one is the BP
            rest = _without(lam_all, [0.0])
            specials.append(SpecialPoint(PointKind.LP, _label("LP", None, counts), i, values,
                                         stability=_stability_change(
                                             before, bool(np.all(rest.real < 0)))))
        elif event == "bp":
            rest = _without(lam_all, [0.0])
            specials.append(SpecialPoint(PointKind.BP, _label("BP", None, counts), i, values,
                                         stability=_stability_change(
                                             before, bool(np.all(rest.real < 0)))))
    cols = {
        parameter: np.array([named_part(problem, pt.u, "parameters")[0] for pt in points]),
        "x": np.array([named_part(problem, pt.u, "state") for pt in points]),
        "eigenvalues": np.array([pt.data["eigenvalues"] for pt in points]),
        "stable": np.array([pt.data["stable"] for pt in points]),
        "n_unstable": np.array([pt.data["n_unstable"] for pt in points]),
        "arclength": np.cumsum([pt.ds for pt in points]),
    }
    for name in ("V", "Fz"):
        cols[name] = np.array([pt.data["p"][model.param_index(name)] for pt in points])
    assert run.stop is not None
    mark_located(specials, points)
    return Branch(BranchKind.EQUILIBRIUM, model.name, gear.name, parameter, cols, specials,
                  run.stop.value, run.stop.message)


def _on_straight_rolling(model: Model, x: np.ndarray, p: np.ndarray) -> bool:
    """Whether the equilibrium ``x`` at ``p`` is the model's straight rolling x*(p)."""
    if not np.any(x):
        return True  # x = 0 (straight rolling of the 2009 model) needs no solve
    try:
        rest = model.straight_rolling(p)
    except RuntimeError:
        return False
    return bool(np.all(np.abs(x - rest) <= 1e-8 * (1.0 + np.abs(rest))))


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


def _beyond_bounds(model: Model, max_abs: np.ndarray) -> str | None:
    """The first oscillatory coordinate whose amplitude exceeds its declared bound, as a
    sentence, or None."""
    for g in model.oscillatory_groups:
        s = model.states[model.groups[g][0]]
        if max_abs[model.groups[g][0]] > s.bound:
            return (f"the {g} amplitude |{s.name}| exceeded {s.bound:.4g} {s.unit}, outside "
                    f"the model's validity ({s.bound_reason})" if s.bound_reason else
                    f"the {g} amplitude |{s.name}| exceeded {s.bound:.4g} {s.unit}, outside "
                    "the model's validity")
    return None


def _default_model() -> Model:
    from shimmylab.model.thota2009 import Thota2009

    return Thota2009()


# --------------------------------------------------------------------------- periodic orbits
def _orbit_tests(mult: np.ndarray, tangent_mu: float) -> dict[str, float]:
    """Test functions of cycles from the multipliers without the trivial one.

    ``fold``: dμ/ds (a fold of the branch in the parameter); ``pd``: Π (1 + μ_i);
    ``tr``: Π_{i<j} (μ_i μ_j − 1), zero when a complex pair lies on the unit circle (or two
    real multipliers are reciprocal, a neutral saddle, which is discarded afterwards);
    ``one``: Π (μ_i − 1), zero when a second multiplier reaches 1 — at a fold (then the
    point is the SL found by ``fold``) or at a branch point of cycles (e.g. a symmetry-
    breaking pitchfork of the odd-symmetric shimmy models), labelled BP.
    """
    i, j = np.triu_indices(mult.size, 1)
    return {"fold": float(tangent_mu),
            "one": float(np.prod(mult - 1.0).real),
            "pd": float(np.prod(1.0 + mult).real),
            "tr": float(np.prod(mult[i] * mult[j] - 1.0).real)}


_GRID = np.linspace(0.0, 1.0, 64, endpoint=False)


def nontrivial_multipliers(mult: np.ndarray) -> np.ndarray:
    """The multipliers without the one closest to 1 (the trivial one of autonomous orbits)."""
    k = int(np.argmin(np.abs(mult - 1.0)))
    return np.delete(mult, k)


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
    model = model or _default_model()
    gear = gear or default_gear(model)
    fixed = dict(fixed or {})
    _check_parameter(model, parameter)
    _check_mesh(ntst, ncol)
    c = model.compiled()
    idx = model.param_index(parameter)
    n = model.n_states
    limits = {"V": (0.5, 180.0), "Fz": (1e3, 1e6)}.get(parameter, (-np.inf, np.inf))
    lo = limits[0] if lower is None else lower
    hi = limits[1] if upper is None else upper
    if stop is not None:  # one end of the window given as the target
        here = _start_value(start, model, parameter, V, Fz, fixed)
        lo, hi = (lo, stop) if stop > here else (stop, hi)
    _check_range(parameter, lo, hi)
    # a start outside the range would end the run at once, on the bound (2 points)
    known = not isinstance(start, SpecialPoint) or parameter in start.values
    here = _start_value(start, model, parameter, V, Fz, fixed) if known else float("nan")
    # (1e-6 of the range: an orbit landed on a bound is polished afterwards and may move
    # off it by ~1e-8)
    if np.isfinite(here) and not lo - 1e-6 * (hi - lo) <= here <= hi + 1e-6 * (hi - lo):
        raise InputError("start", _describe(parameter, here),
                         f"a start inside the range {parameter} in [{lo:.6g}, {hi:.6g}] "
                         f"(window_orbits follows a branch from outside into a window)")

    p, u0, heading, prob, mode = _orbit_start(model, gear, c, start, idx, n, parameter,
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
        beyond = _beyond_bounds(model, point.data["max_abs"])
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

    run = _followed(prob, u0, run_settings, observe, until=until, direction=heading,
                    both_sides=False, on_progress=on_progress, what=parameter).forward
    points = run.points
    return _orbit_branch_result(model, gear, parameter, p, idx, points, run, mode,
                                {} if counts is None else counts)


def _followed(problem: Any, u0: np.ndarray, settings: Settings, observe: Any, *,
              name: str = "start", **options: Any) -> Followed:
    """:func:`~shimmylab.numerics.continuation.follow.follow`, with a start that is no
    solution reported as bad input of the argument ``name``, not as a crash."""
    try:
        return follow(problem, u0, settings, observe, **options)
    except StartFailure as err:
        raise InputError(name, "the start point", f"must be (near) a solution of the "
                         f"problem: the corrector did not converge there ({err})") from None


def _start_value(start: Any, model: Model, parameter: str, V: float, Fz: float,
                 fixed: dict[str, float]) -> float:
    if isinstance(start, SpecialPoint):
        return float(start.values.get(parameter, {"V": V, "Fz": Fz}.get(parameter, 0.0)))
    if hasattr(start, "V") and hasattr(start, "Fz") and hasattr(start, "t"):
        return float({"V": start.V, "Fz": start.Fz}.get(parameter,
                     start.p[model.param_index(parameter)]))
    if isinstance(start, tuple):
        branch, key = start
        i = branch.special(key).index if isinstance(key, str) else int(key)
        return float(branch[parameter][i]) if parameter in branch.columns else float("nan")
    return {"V": V, "Fz": Fz}.get(parameter, fixed.get(parameter, float("nan")))


def _orbit_start(model: Model, gear: Gear, c: Any, start: Any, idx: int, n: int,
                 parameter: str, V: float, Fz: float, fixed: dict[str, float],
                 mode: str | None, ntst: int, ncol: int, amplitude: float) -> tuple:

    if isinstance(start, SpecialPoint):
        if start.kind != "H":
            raise InputError("start", start.label, "a Hopf point (kind 'H') of an "
                             "equilibrium branch")
        vals = {**{"V": V, "Fz": Fz}, **start.values}
        p = model.param_vector(gear, vals["V"], vals["Fz"],
                               **{k: v for k, v in {**fixed, **vals}.items()
                                  if k not in ("V", "Fz")})
        omega = float(start.data["omega_rad_s"])
        x0 = model.straight_rolling(p)  # the Hopf points are those of straight rolling
        w, vecs = np.linalg.eig(c.jac(x0, p))
        k = int(np.argmin(np.abs(w - 1j * omega)))
        prob = _periodic_problem(c, p, idx, n, ntst, ncol, model.norm_weights())
        u0, t0 = prob.from_hopf(x0, omega, vecs[:, k], amplitude)
        return p, u0 + amplitude * t0, t0, prob, mode or start.data.get("mode")
    if hasattr(start, "t") and hasattr(start, "x") and hasattr(start, "p"):  # a Trajectory
        p = np.array(start.p, dtype=float)
        t, x = _last_period(start.t, start.x, model)
        prob = _periodic_problem(c, p, idx, n, ntst, ncol, model.norm_weights())
        u0 = _solved(prob, prob.from_orbit(t - t[0], x, t[-1] - t[0], p[idx]))
        direction = np.zeros(u0.size)
        direction[-1] = 1.0
        return p, u0, direction, prob, mode or _dominant_group(model, x, p)
    if isinstance(start, tuple) and len(start) == 2:  # (orbit Branch, label or row)
        branch, key = start
        if branch.kind != "periodic":
            raise InputError("start", key, "a point of a periodic-orbit branch")
        i = branch.special(key).index if isinstance(key, str) else int(key)
        # at a fold of cycles (SL) the orbit is singular at fixed parameter: if Newton
        # fails there, start from a neighbouring point of the branch
        rows = [i] + [j for j in (i - 1, i + 1) if 0 <= j < len(branch)]
        for attempt, row in enumerate(rows):
            p = np.array(branch.attrs["parameters"], dtype=float)
            for name in ("V", "Fz"):
                p[model.param_index(name)] = branch[name][row]
            p[model.param_index(branch.parameter)] = branch[branch.parameter][row]
            tau = branch["profile_tau"][row]
            ok = np.isfinite(tau)
            T = float(branch["period_s"][row])
            prob = _periodic_problem(c, p, idx, n, ntst, ncol, model.norm_weights())
            try:
                u0 = _solved(prob, prob.from_orbit(tau[ok] * T, branch["profile_x"][row][ok],
                                                   T, p[idx]))
                break
            except InputError:
                if attempt == len(rows) - 1:
                    raise
        direction = np.zeros(u0.size)
        direction[-1] = 1.0
        return p, u0, direction, prob, mode or branch.attrs.get("mode") or None
    raise InputError("start", type(start).__name__, "a Hopf SpecialPoint, a Trajectory or a "
                     "(Branch, label) pair")


def _solved(prob: Any, u0: np.ndarray) -> np.ndarray:
    """The periodic orbit near ``u0`` at its parameter, or bad input if there is none."""
    from shimmylab.numerics.periodic.collocation import ConvergenceError

    try:
        return prob.solve_fixed_parameter(u0)
    except ConvergenceError as err:
        raise InputError("start", "the start orbit", "must be (near) a periodic orbit: "
                         f"Newton did not converge from it ({err})") from None


def _periodic_problem(c: Any, p: np.ndarray, idx: int, n: int, ntst: int, ncol: int,
                      weights: np.ndarray | None = None) -> Any:
    """The collocation problem; for a model with kinks the orbit's crossings of the
    switching surfaces are made mesh points at every step, which keeps the order of the
    method and the accuracy of the multipliers (the kink, issue of the tyre model).
    ``weights`` are the model's :meth:`~shimmylab.model.base.Model.norm_weights`."""
    from shimmylab.numerics.periodic.collocation import PeriodicProblem

    if c.smooth:
        return PeriodicProblem(c.rhs, c.jac, c.jac_p, p, idx, n, ntst=ntst, ncol=ncol,
                               state_weights=weights)
    return PeriodicProblem(c.rhs, c.jac, c.jac_p, p, idx, n, ntst=ntst, ncol=ncol,
                           state_weights=weights,
                           adapt_every=1, switching=c.switching)


def _last_period(t: np.ndarray, x: np.ndarray, model: Model) -> tuple[np.ndarray, np.ndarray]:
    """One period at the end of a trajectory, between upward zero crossings of the first
    coordinate (interpolated at both ends)."""
    y = x[:, 0] - x[len(x) // 2:, 0].mean()
    up = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    if up.size < 3:
        raise InputError("start", "trajectory", "a trajectory that oscillates: at least three "
                         "periods are needed to take one")
    i0, i1 = up[-2], up[-1]
    seg = slice(i0, i1 + 2)
    return t[seg], x[seg]


def _dominant_group(model: Model, x: np.ndarray, p: np.ndarray) -> str:
    w = model.energy_weights(p)
    energy = {g: float(np.sum(w[list(idx)] * x[:, list(idx)] ** 2))
              for g, idx in model.groups.items() if g in model.oscillatory_groups}
    return max(energy, key=lambda g: energy[g])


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
        values = _values(model, p)
        values[parameter] = float(pt.data["mu"])
        before = bool(_previous_regular(points, i).data["stable"])
        rest = nontrivial_multipliers(pt.data["multipliers"])
        common = {"multipliers": pt.data["multipliers"]}
        if event == "fold":
            if not _turns_back(points, i):
                continue  # dμ/ds ~ 0 changed sign by round-off (e.g. next to a Hopf point)
            others = _without(rest, [1.0])
            change = _stability_change(before, bool(np.all(np.abs(others) < 1)))
            specials.append(SpecialPoint(PointKind.SL, _label("SL", None, counts), i, values,
                                         pt.data["T"], change, common))
        elif event == "tr":
            k = int(np.argmin(np.abs(np.abs(rest) - 1.0) + np.where(rest.imag > 0, 0, np.inf)))
            if not (rest[k].imag > 1e-6 and abs(abs(rest[k]) - 1.0) < 1e-4):
                continue  # neutral saddle of cycles
            theta = float(np.angle(rest[k]))
            others = _without(rest, [rest[k], np.conj(rest[k])])
            change = _stability_change(before, bool(np.all(np.abs(others) < 1)))
            specials.append(SpecialPoint(PointKind.TR, _label("T", mode, counts), i, values,
                                         pt.data["T"], change,
                                         {**common, "rotation_number": theta / (2 * np.pi)}))
        elif event == "one":
            if any(p2.data.get("event") == "fold" and abs(p2.data["mu"] - pt.data["mu"])
                   < 1e-4 * mu_scale(parameter) for p2 in points):
                continue  # the second multiplier 1 of a fold of cycles
            if pt.data["size"] < 1e-2 * largest:
                continue  # the multiplier along the family of an orbit next to a Hopf point
            others = _without(rest, [1.0])
            change = _stability_change(before, bool(np.all(np.abs(others) < 1)))
            specials.append(SpecialPoint(PointKind.BP, _label("BP", None, counts), i, values,
                                         pt.data["T"], change, common))
        elif event == "pd":
            others = _without(rest, [-1.0])
            change = _stability_change(before, bool(np.all(np.abs(others) < 1)))
            specials.append(SpecialPoint(PointKind.PD, _label("PD", None, counts), i, values,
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


# --------------------------------------------------------------------------- whole diagrams
def diagram(
    model: Model | None = None,
    gear: Gear | None = None,
    parameter: str = "V",
    start: float = 0.5,
    stop: float = 180.0,
    *,
    V: float = 40.0,
    Fz: float = 150e3,
    ntst: int = 40,
    ncol: int = 4,
    on_progress: Progress | None = None,
    isolated: bool = True,
    fixed: dict[str, float] | None = None,
    beyond: bool = True,
    attractor: bool = True,
) -> list[Branch]:
    """The equilibrium branch and every orbit branch that passes through the window.

    Found in this order, each branch once (a branch met again is recognised by its orbits):

    1. the orbit branches born at the Hopf points of the window.  One that ends by
       shrinking onto another Hopf point of the window (as the torsional shimmy branch at
       150 kN joins its two Hopf points) is not computed twice;
    2. with ``beyond``, those born at Hopf points outside the window: straight rolling is
       continued over :func:`search_range` (the window joined with the paper's range),
       the orbit branch of each Hopf point found there is followed over that range, and
       each of its passages through the window is continued afresh within the window
       (``attrs["born_outside"]`` says where it was born);
    3. with ``isolated`` (continuation in V only), for each oscillatory mode that has no
       Hopf point in that range, orbit branches not connected to straight rolling, by
       :func:`isolated_branches` (the paper's Fig. 4 at 650 kN);
    4. with ``attractor``, where straight rolling is unstable in the window but no branch
       found so far has a stable orbit there (at the unstable point nearest the window's
       middle), a long simulation from straight rolling, and the orbit branch through the
       periodic motion it settles on (:func:`attractor_branches`).

    What could not be delivered is said in ``attrs["notes"]`` of the equilibrium branch
    (the first one returned), a list of sentences: e.g. orbit branches not sought (a gear
    parameter without a bounded range, isolated branches outside continuation in V), an
    outside branch that ended before it was complete, a simulation that settled on no
    periodic orbit.
    """
    model = model or _default_model()
    gear = gear or default_gear(model)
    _check_mesh(ntst, ncol)
    counts: dict[str, int] = {}
    eq = equilibrium_branch(model, gear, parameter, start, stop, V=V, Fz=Fz,
                            on_progress=on_progress, counts=counts, fixed=fixed)
    branches = [eq]
    done: set[str] = set()
    lo, hi = min(start, stop), max(start, stop)
    hopfs = eq.of_kind("H")
    for h in hopfs:
        if h.label in done:
            continue
        done.add(h.label)
        ob = orbit_branch(model, gear, h, parameter, lower=lo, upper=hi, V=V, Fz=Fz,
                          ntst=ntst, ncol=ncol, on_progress=on_progress, counts=counts,
                          fixed=fixed)
        branches.append(ob)
        if ob.stop == "end condition" and "equilibrium" in ob.message:
            end = ob[parameter][-1]
            near = min((g for g in hopfs if g.label not in done),
                       key=lambda g: abs(g.values[parameter] - end), default=None)
            if near is not None and abs(near.values[parameter] - end) < 1e-3 * (hi - lo):
                done.add(near.label)
                ob.attrs["joins"] = [h.label, near.label]
    notes: list[str] = []
    kw: dict[str, Any] = {"V": V, "Fz": Fz, "ntst": ntst, "ncol": ncol, "on_progress": on_progress,
                          "fixed": fixed}
    whole = list(branches[1:])  # complete branches, to recognise a branch met again
    scan = (lo, hi)
    sources = list(hopfs)
    wider = search_range(parameter, lo, hi) if beyond else None
    if not beyond:
        notes.append("orbit branches born at Hopf points outside the window were not "
                     "sought (beyond=False)")
    elif wider is None:
        notes.append(f"orbit branches born at Hopf points outside the window were not "
                     f"sought: {parameter} has no bounded range to search beyond it")
    elif wider != scan:
        scan = wider
        outside = _outside_hopf_points(model, gear, parameter, scan, lo, hi, V, Fz, fixed)
        sources += outside
        branches += _orbits_from_outside(model, gear, outside, parameter, scan, lo, hi,
                                         whole, branches, notes, counts, kw)
    if isolated and parameter == "V":
        missing = [g for g in model.oscillatory_groups
                   if not any(h.data.get("mode") == g for h in sources)]
        wide = scan != (lo, hi)
        for group in missing:
            found = isolated_branches(model, gear, Fz, group, lower=scan[0], upper=scan[1],
                                      known=whole, ntst=ntst, ncol=ncol, on_progress=on_progress,
                                      counts={} if wide else counts, fixed=fixed)
            if not found:
                notes.append(f"no {group} orbit branch: straight rolling has no {group} Hopf "
                             f"point for V in [{scan[0]:.6g}, {scan[1]:.6g}] m/s at this "
                             f"force, and no new branch was reached from Hopf points at other "
                             f"forces")
            for f in found:
                whole.append(f)
                parts = (_window_parts(model, gear, f, lo, hi, branches[1:], counts, kw,
                                       notes) if wide else [f])
                came: Any = f.attrs.get("reached_from") or {}
                for part in parts:
                    part.attrs["reached_from"] = came
                    part.attrs.setdefault("mode", group)
                    if came:
                        part.attrs["notes"] = [
                            f"not connected to straight rolling at this force: reached from "
                            f"the {group} orbits at Fz = {came['Fz_N'] / 1e3:.6g} kN, V = "
                            f"{came['V_m_s']:.6g} m/s (followed in Fz at fixed V, then in V)"]
                branches += parts
    elif isolated:
        notes.append("orbit branches not connected to a Hopf point of straight rolling "
                     "(isolas, as at 650 kN) are sought only in continuation in V")
    else:
        notes.append("orbit branches not connected to a Hopf point of straight rolling "
                     "were not sought (isolated=False)")
    if attractor:
        at = _unstable_point(eq, parameter, lo, hi)
        if at is not None:
            found, more = attractor_branches(model, gear, parameter, lo, hi, at=at[0],
                                             x_eq=at[1], known=branches[1:], counts=counts,
                                             **kw)
            branches += found
            notes += more
    eq.attrs["notes"] = notes
    return branches


def search_range(parameter: str, lower: float, upper: float) -> tuple[float, float] | None:
    """The range of ``parameter`` searched for the Hopf points whose orbit branches pass
    through the window ``[lower, upper]``: the window joined with the paper's range (V in
    [0.5, 180] m/s, Fz in [1, 1000] kN) or, for a gear parameter, with its allowed range
    where that is bounded (the rake angle: [0°, 45°)); None where it is not bounded."""
    base = _SEARCH.get(parameter)
    spec = _spec(parameter)
    if (base is None and spec is not None and np.isfinite(spec.lower)
            and np.isfinite(spec.upper)):
        inset = 1e-6 * (spec.upper - spec.lower)
        base = (spec.lower + (0.0 if spec.lower_inclusive else inset),
                spec.upper - (0.0 if spec.upper_inclusive else inset))
    if base is None:
        return None
    return min(lower, base[0]), max(upper, base[1])


_SEARCH = {"V": (0.5, 180.0), "Fz": (1e3, 1e6)}


def _si_key(parameter: str) -> str:
    """The JSON key of a value of ``parameter`` in SI units, e.g. ``V_m_s``."""
    from shimmylab.results import unit_suffix

    return f"{parameter}_{unit_suffix(parameter)}"


def _describe(parameter: str, value: float) -> str:
    spec = _spec(parameter)
    return f"{parameter} = " + (spec.format(value, digits=6) if spec is not None
                                else f"{value:.6g}")


def _outside_hopf_points(model: Model, gear: Gear, parameter: str,
                         scan: tuple[float, float], lo: float, hi: float, V: float,
                         Fz: float, fixed: dict[str, float] | None) -> list[SpecialPoint]:
    """The Hopf points of straight rolling in ``scan`` outside ``[lo, hi]`` (continued
    from the window's bounds outwards, so their own labels are not those of the window)."""
    counts: dict[str, int] = {}
    found: list[SpecialPoint] = []
    for a, b in ((lo, scan[0]), (hi, scan[1])):
        if a != b:
            piece = equilibrium_branch(model, gear, parameter, a, b, V=V, Fz=Fz,
                                       counts=counts, fixed=fixed)
            found += [h for h in piece.of_kind("H") if not lo <= h.values[parameter] <= hi]
    return found


def _orbits_from_outside(model: Model, gear: Gear, outside: list[SpecialPoint],
                         parameter: str, scan: tuple[float, float], lo: float, hi: float,
                         whole: list[Branch], branches: list[Branch], notes: list[str],
                         counts: dict[str, int], kw: dict[str, Any]) -> list[Branch]:
    """The parts in ``[lo, hi]`` of the orbit branches born at the ``outside`` Hopf points,
    each branch followed over ``scan`` (``whole`` gets the complete branches)."""
    out: list[Branch] = []
    done: set[str] = set()
    for h in outside:
        if h.label in done:
            continue
        done.add(h.label)
        mode = h.data.get("mode")
        born = f"the {mode} Hopf point at {_describe(parameter, h.values[parameter])}"
        try:
            full = orbit_branch(model, gear, h, parameter, lower=scan[0], upper=scan[1],
                                counts={}, **kw)
        except InputError as err:
            notes.append(f"the orbit branch born at {born} (outside the window) could not be "
                         f"started: {err}")
            continue
        whole.append(full)
        end = float(full[parameter][-1])
        if full.stop == "end condition" and "equilibrium" in full.message:
            near = min((g for g in outside if g.label not in done),
                       key=lambda g: abs(g.values[parameter] - end), default=None)
            if near is not None and abs(near.values[parameter] - end) < 1e-3 * (
                    scan[1] - scan[0]):
                done.add(near.label)
        elif full.stop in ("minimum step", "point limit"):
            notes.append(f"the orbit branch born at {born} (outside the window) ended at "
                         f"{_describe(parameter, end)}: {full.message}; any part of it in "
                         f"the window beyond that point is missing")
        for part in _window_parts(model, gear, full, lo, hi, branches[1:] + out, counts, kw,
                                  notes):
            part.attrs["born_outside"] = {"parameter": parameter,
                                          _si_key(parameter): float(h.values[parameter]),
                                          "mode": mode or "",
                                          "frequency_Hz": float(h.frequency_Hz)}
            part.attrs["notes"] = [f"part of the orbit branch born at {born}, outside the "
                                   f"window (followed over [{scan[0]:.6g}, {scan[1]:.6g}])"]
            out.append(part)
    return out


def _passages(mu: np.ndarray, lo: float, hi: float) -> list[tuple[int, int]]:
    """The passages of a branch through ``[lo, hi]``: index ranges ``(a, b)`` of
    consecutive points inside it, or ``(i, i + 1)``, both outside, for one step that
    jumps over the whole window."""
    inside = (mu >= lo) & (mu <= hi)
    out: list[tuple[int, int]] = []
    i = 0
    while i < mu.size:
        if inside[i]:
            j = i
            while j + 1 < mu.size and inside[j + 1]:
                j += 1
            out.append((i, j))
            i = j + 1
            continue
        if (i + 1 < mu.size and not inside[i + 1] and min(mu[i], mu[i + 1]) < lo
                and max(mu[i], mu[i + 1]) > hi):
            out.append((i, i + 1))
        i += 1
    return out


def _window_parts(model: Model, gear: Gear, full: Branch, lo: float, hi: float,
                  known: list[Branch], counts: dict[str, int],
                  kw: dict[str, Any], notes: list[str] | None = None) -> list[Branch]:
    """The parts of the orbit branch ``full`` inside ``[lo, hi]``, each continued afresh
    within the window from one of its orbits in both directions, so that it ends on the
    window's bounds (or where the branch ends inside it); parts that lie on a ``known``
    branch are left out, and a part that cannot be restarted is a sentence in ``notes``."""
    parameter = full.parameter
    mu = full[parameter]
    mode = str(full.attrs.get("mode") or "") or None
    parts: list[Branch] = []
    for a, b in _passages(mu, lo, hi):
        try:
            part = _window_part(model, gear, full, a, b, lo, hi, known + parts, counts, kw)
        except InputError as err:  # no orbit to restart from: say so, go on
            if notes is not None:
                notes.append(f"a passage of the {mode + ' ' if mode else ''}orbit branch "
                             f"through the window near {_describe(parameter, float(mu[a]))} "
                             f"was not continued: {err}")
            continue
        if part is not None:
            parts.append(part)
    return parts


def _window_part(model: Model, gear: Gear, full: Branch, a: int, b: int, lo: float,
                 hi: float, known: list[Branch], counts: dict[str, int],
                 kw: dict[str, Any]) -> Branch | None:
    """The passage ``(a, b)`` of ``full`` (see :func:`_passages`) continued within
    ``[lo, hi]``, or None if it is not there or lies on a ``known`` branch."""
    parameter = full.parameter
    mu = full[parameter]
    mode = str(full.attrs.get("mode") or "") or None
    src, rows = full, list(range(a, b + 1))
    if not lo <= mu[a] <= hi:  # one step over the whole window: approach it in short ones
        width = (hi - lo) / mu_scale(parameter)
        src = orbit_branch(model, gear, (full, a), parameter, lower=min(lo, mu[a]),
                           upper=max(hi, mu[a]), direction=int(np.sign(mu[b] - mu[a])),
                           settings=Settings(ds=width / 4, ds_max=width / 4,
                                             ds_min=1e-8, max_points=400,
                                             newton_tol=1e-8),
                           through=(lo, hi), counts={}, mode=mode, **kw)
        rows = [i for i in range(len(src)) if lo <= src[parameter][i] <= hi]
        if not rows:
            return None
    if _on_known(src, sorted({rows[0], rows[len(rows) // 2]}), known):
        return None
    j = _regular_row(src, rows)
    return _both_ways(model, gear, (src, j), parameter, lo, hi, counts=counts, mode=mode,
                      **kw)


def _regular_row(branch: Branch, rows: list[int]) -> int:
    """The row of ``rows`` nearest their middle that is no special point and no end of the
    branch (the first orbit of a branch from a Hopf point is tiny)."""
    special = {sp.index for sp in branch.special_points}
    mid = rows[len(rows) // 2]
    good = [r for r in rows if r not in special and 0 < r < len(branch) - 1] or rows
    return min(good, key=lambda r: abs(r - mid))


def _both_ways(model: Model, gear: Gear, start: Any, parameter: str, lo: float, hi: float,
               **kw: Any) -> Branch:
    """The orbit branch through ``start`` (an orbit) within ``[lo, hi]``, continued in both
    directions and joined (once, if it closes on itself).  The first step is larger than
    off a Hopf point (the orbit is no small one), the largest an eighth of the window at
    most (a narrow window still gets several points)."""
    width = (hi - lo) / mu_scale(parameter)
    kw.setdefault("settings", Settings(ds=min(0.5, width / 8), ds_max=min(2.0, width / 8),
                                       ds_min=1e-8, max_points=2000, newton_tol=1e-8))
    fwd = orbit_branch(model, gear, start, parameter, lower=lo, upper=hi, direction=1, **kw)
    if fwd.stop == "closed loop" or "closed" in fwd.message:
        return fwd
    back = orbit_branch(model, gear, start, parameter, lower=lo, upper=hi, direction=-1,
                        **kw)
    return join_branches(back, fwd)


def window_orbits(
    model: Model | None = None,
    gear: Gear | None = None,
    start: SpecialPoint | Any = None,
    parameter: str = "V",
    lower: float = 0.5,
    upper: float = 180.0,
    *,
    V: float = 40.0,
    Fz: float = 150e3,
    mode: str | None = None,
    ntst: int = 40,
    ncol: int = 4,
    on_progress: Progress | None = None,
    counts: dict[str, int] | None = None,
    fixed: dict[str, float] | None = None,
) -> tuple[list[Branch], list[str]]:
    """The orbit branch through ``start`` within the window ``[lower, upper]``.

    ``start`` is as for :func:`orbit_branch` (a Hopf point, a trajectory, or a point of a
    stored orbit branch).  From a start inside the window the branch is continued within
    it: away from a Hopf point, in both directions from an orbit.  From a start outside,
    the branch is first followed from it (away from a Hopf point; from an orbit towards the
    window, and the other way only if that does not reach it) over :func:`search_range` up
    to the window's near end, where it first arrives and lands; from there it is continued
    within the window until it leaves it again (or ends): one passage.

    Returns
    -------
    branches, notes
        The branch inside the window (none if the branch does not reach it) and, when there
        is none, a note that says why.
    """
    model = model or _default_model()
    gear = gear or default_gear(model)
    lo, hi = _check_range(parameter, lower, upper)
    lo, hi = min(lo, hi), max(lo, hi)
    kw: dict[str, Any] = {"V": V, "Fz": Fz, "ntst": ntst, "ncol": ncol, "on_progress": on_progress,
                          "fixed": fixed}
    counts = {} if counts is None else counts
    here = _start_value(start, model, parameter, V, Fz, dict(fixed or {}))
    hopf = isinstance(start, SpecialPoint)
    if lo <= here <= hi:
        if hopf:
            return [orbit_branch(model, gear, start, parameter, lower=lo, upper=hi,
                                 mode=mode, counts=counts, **kw)], []
        return [_both_ways(model, gear, start, parameter, lo, hi, mode=mode, counts=counts,
                           **kw)], []
    scan = search_range(parameter, lo, hi) or (lo, hi)
    scan = (min(scan[0], here), max(scan[1], here))
    # from an orbit (no small one, as off a Hopf point) the first step can be larger
    first = None if hopf else Settings(ds=0.2, ds_max=2.0, ds_min=1e-8, max_points=2000,
                                       newton_tol=1e-8)
    # towards the window first, the other way only if that does not reach it; the first
    # arrival is on the window's near end (the branch is continuous in the parameter), so
    # the run is bounded there and lands on it, and from there continued within the window
    near, toward = (lo, 1) if here < lo else (hi, -1)
    bounds = (scan[0], near) if here < lo else (near, scan[1])
    width = (hi - lo) / mu_scale(parameter)
    inside = Settings(ds=min(0.5, width / 8), ds_max=min(2.0, width / 8), ds_min=1e-8,
                      max_points=2000, newton_tol=1e-8)
    runs: list[Branch] = []
    parts: list[Branch] = []
    for d in ((1,) if hopf else (toward, -toward)):
        run = orbit_branch(model, gear, start, parameter, lower=bounds[0], upper=bounds[1],
                           mode=mode, direction=d, counts={}, settings=first, **kw)
        runs.append(run)
        if run.stop == "boundary" and abs(run[parameter][-1] - near) < 1e-6 * (hi - lo):
            parts.append(orbit_branch(model, gear, (run, len(run) - 1), parameter, lower=lo,
                                      upper=hi, direction=toward, counts=counts,
                                      mode=mode or str(run.attrs.get("mode") or "") or None,
                                      settings=inside, **kw))
            break
    for part in parts:
        part.attrs["notes"] = [f"the orbit branch through the start point "
                               f"({_describe(parameter, here)}, outside the window), followed "
                               f"from it into the window"]
    if parts:
        return parts, []
    reach = ", ".join(f"[{r[parameter].min():.6g}, {r[parameter].max():.6g}] ({r.message})"
                      for r in runs)
    return [], [f"the orbit branch through the start point ({_describe(parameter, here)}) "
                f"does not reach {parameter} in [{lo:.6g}, {hi:.6g}]: followed from it, it "
                f"spans {parameter} in {reach}"]


def _unstable_point(eq: Branch, parameter: str, lo: float, hi: float
                    ) -> tuple[float, np.ndarray] | None:
    """The point of the equilibrium branch nearest the window's middle where it is
    unstable (parameter value and state), or None if it is stable throughout."""
    mu = eq[parameter]
    rows = np.nonzero((eq["n_unstable"] > 0) & (mu >= lo) & (mu <= hi))[0]
    if rows.size == 0:
        return None
    i = int(rows[np.argmin(np.abs(mu[rows] - 0.5 * (lo + hi)))])
    return float(mu[i]), np.asarray(eq["x"][i], dtype=float)


def attractor_branches(
    model: Model | None = None,
    gear: Gear | None = None,
    parameter: str = "V",
    lower: float = 0.5,
    upper: float = 180.0,
    *,
    at: float,
    x_eq: np.ndarray | None = None,
    known: list[Branch] | None = None,
    V: float = 40.0,
    Fz: float = 150e3,
    ntst: int = 40,
    ncol: int = 4,
    on_progress: Progress | None = None,
    counts: dict[str, int] | None = None,
    fixed: dict[str, float] | None = None,
) -> tuple[list[Branch], list[str]]:
    """The orbit branch through the motion a long simulation settles on at ``parameter =
    at``, continued in both directions within ``[lower, upper]``.

    The simulation starts from the equilibrium ``x_eq`` (default straight rolling x*(p))
    displaced along its most unstable eigenvector by 10⁻³ in the largest position
    coordinate of an oscillatory group, and runs until that
    displacement has had time to grow a thousandfold twice over and 300 periods of the
    oscillation more (at most 300 s).  Nothing is simulated where the equilibrium is
    stable at ``at`` or a ``known`` branch has a stable orbit there.

    Returns
    -------
    branches, notes
        The branch found (none if the motion is a known orbit, or no periodic orbit) and
        notes on what was found instead of a periodic orbit.
    """
    from shimmylab.analyses.simulation import STRAIGHT_ROLLING, simulate, summarize

    model = model or _default_model()
    gear = gear or default_gear(model)
    lo, hi = _check_range(parameter, lower, upper)
    lo, hi = min(lo, hi), max(lo, hi)
    known = list(known or [])
    if any(_stable_at(b, parameter, at) for b in known):
        return [], []
    ops = {"V": V, "Fz": Fz}
    over = {k: v for k, v in (fixed or {}).items() if k not in ops}
    if parameter in ops:
        ops[parameter] = at
    else:
        over[parameter] = at
    p = model.param_vector(gear, ops["V"], ops["Fz"], **over)
    x_eq = model.straight_rolling(p) if x_eq is None else np.asarray(x_eq, dtype=float)
    lam, vecs = np.linalg.eig(model.compiled().jac(x_eq, p))
    k = int(np.argmax(lam.real))
    if lam[k].real <= 0:
        return [], []
    v = np.real(vecs[:, k]) if np.any(np.real(vecs[:, k])) else np.imag(vecs[:, k])
    # 10⁻³ in the largest position of an oscillatory group (its first state; velocities
    # are ω times larger and would make the displacement tiny)
    where_pos = [idx[0] for g, idx in model.groups.items() if g in model.oscillatory_groups]
    size = float(np.max(np.abs(v[where_pos]))) if where_pos else 0.0
    largest = float(np.max(np.abs(v)))
    # (a mode with next to no displacement, e.g. a real one in the rates: its largest part)
    x0 = x_eq + 1e-3 * v / (size if size > 1e-6 * largest else largest)
    period = 2 * np.pi / abs(lam[k].imag) if lam[k].imag != 0 else 1.0 / lam[k].real
    t_end = float(min(2 * np.log(1e3) / lam[k].real + 300 * period, 300.0))
    where = _describe(parameter, at)
    traj = simulate(ops["V"], ops["Fz"], gear=gear.replace(**over) if over else gear,
                    model=model, x0=x0, t_end=t_end, dt_out=period / 25)
    if traj.status != "success":
        return [], [f"a simulation at {where} from straight rolling (unstable there) did not "
                    f"finish ({traj.message}): no orbit branch was continued from it"]
    motion = summarize(traj).motion
    if motion == STRAIGHT_ROLLING or not motion.endswith("shimmy"):
        return [], [f"straight rolling is unstable at {where}, but a simulation of "
                    f"{t_end:.3g} s from it settles on no periodic orbit ({motion}): no orbit "
                    f"branch was continued from it"]
    try:
        found = _both_ways(model, gear, traj, parameter, lo, hi, counts=counts, ntst=ntst,
                           ncol=ncol, on_progress=on_progress, fixed=fixed, V=ops["V"],
                           Fz=ops["Fz"])
    except InputError as err:
        return [], [f"a simulation at {where} settles on {motion}, but no periodic orbit "
                    f"could be started from its last period: {err}"]
    if _on_known(found, sorted({0, len(found) // 2}), known):
        return [], []
    found.attrs["found_by"] = {"simulation": motion, "parameter": parameter,
                               _si_key(parameter): at, "t_end_s": t_end}
    found.attrs["notes"] = [f"found by a simulation at {where}, which settles on {motion} (no "
                            f"orbit branch found before passes there stable), and continued "
                            f"from it"]
    return [found], []


def _stable_at(b: Branch, parameter: str, at: float) -> bool:
    """Whether orbit branch ``b`` has a stable orbit at ``parameter = at`` (both points of
    a step across it stable)."""
    if b.kind != "periodic" or b.parameter != parameter:
        return False
    mu, st = b[parameter], np.asarray(b["stable"], dtype=bool)
    across = (mu[:-1] - at) * (mu[1:] - at) <= 0
    return bool(np.any(across & st[:-1] & st[1:]))


def isolated_branches(
    model: Model,
    gear: Gear,
    Fz: float,
    mode: str,
    *,
    lower: float = 0.5,
    upper: float = 180.0,
    known: list[Branch] | None = None,
    step: float = 50e3,
    ntst: int = 40,
    ncol: int = 4,
    on_progress: Progress | None = None,
    counts: dict[str, int] | None = None,
    fixed: dict[str, float] | None = None,
) -> list[Branch]:
    """Orbit branches of ``mode`` at force ``Fz`` that no Hopf point of this force reaches.

    Walks the vertical force away from ``Fz`` in steps of ``step`` (first down, then up)
    until straight rolling has a Hopf point of ``mode`` in the velocity window; follows the
    orbits born there; takes the largest stable orbit (the largest one if none is stable);
    continues it in Fz at fixed V back to ``Fz``; and from there continues it in V.  The
    result is dropped if it duplicates a branch in ``known`` (same V, same period).

    Returns
    -------
    list of Branch
        The V-branch found at ``Fz`` (empty if none).
    """
    from shimmylab.analyses.stability import linear_hopf_points
    from shimmylab.model.base import NoEquilibriumError

    _check_mesh(ntst, ncol)
    for sign in (-1, 1):
        for k in range(1, 20):
            ref = Fz + sign * k * step
            if ref < 0 or ref > 2e6:
                break
            try:
                hopf = [h for h in linear_hopf_points(model, gear, ref, lower, upper)
                        if h.mode == mode]
            except NoEquilibriumError:
                break  # no straight rolling at this force (nor, as a rule, further out)
            if not hopf:
                continue
            eq = equilibrium_branch(model, gear, "V", lower, upper, Fz=ref, fixed=fixed)
            hs = [h for h in eq.of_kind("H") if h.data.get("mode") == mode]
            if not hs:
                continue
            base = orbit_branch(model, gear, hs[0], "V", lower=lower, upper=upper, Fz=ref,
                                ntst=ntst, ncol=ncol, fixed=fixed)
            stable = np.nonzero(base["stable"])[0]
            pool = stable if stable.size else np.arange(len(base))
            i = int(pool[np.argsort(base["V"][pool])[pool.size // 2]])  # mid-window orbit
            v0 = float(base["V"][i])
            path = orbit_branch(model, gear, (base, i), "Fz", lower=min(ref, Fz),
                                upper=max(ref, Fz), V=v0, ntst=ntst, ncol=ncol, fixed=fixed)
            if path.stop != "boundary" or abs(path["Fz"][-1] - Fz) > 1e-6 * max(Fz, 1.0):
                continue  # lost on the way: try a force further away
            found = orbit_branch(model, gear, (path, len(path) - 1), "V", lower=lower,
                                 upper=upper, Fz=Fz, ntst=ntst, ncol=ncol, on_progress=on_progress,
                                 counts=counts, mode=mode, fixed=fixed)
            if found.stop != "closed loop" and "closed" not in found.message:
                back = orbit_branch(model, gear, (path, len(path) - 1), "V", lower=lower,
                                    upper=upper, Fz=Fz, ntst=ntst, ncol=ncol,
                                    on_progress=on_progress, counts=counts, mode=mode,
                                    direction=-1, fixed=fixed)
                found = join_branches(back, found)
            found.attrs["reached_from"] = {"Fz_N": ref, "V_m_s": v0, "mode": mode}
            if _duplicate(found, known or []):
                continue  # a branch already known (near the top of Ht the mode names
                # of the two pairs swap): look further away for the one asked for
            return [found]
    return []


def join_branches(backward: Branch, forward: Branch) -> Branch:
    """One branch from two runs that start at the same point in opposite directions:
    ``backward`` reversed, then ``forward`` without its (shared) first point."""
    k = len(backward)
    cols = {}
    for name, a in backward.columns.items():
        b = forward.columns[name]
        if name == "arclength":
            cols[name] = np.concatenate([-a[::-1], b[1:]])
            continue
        width = max(a.shape[1] if a.ndim > 1 else 0, b.shape[1] if b.ndim > 1 else 0)
        if a.ndim > 1 and a.shape[1] != b.shape[1]:  # profiles of different lengths
            pad = [(0, 0), (0, width - a.shape[1])] + [(0, 0)] * (a.ndim - 2)
            a = np.pad(a, pad, constant_values=np.nan)
            pad = [(0, 0), (0, width - b.shape[1])] + [(0, 0)] * (b.ndim - 2)
            b = np.pad(b, pad, constant_values=np.nan)
        cols[name] = np.concatenate([a[::-1], b[1:]])
    specials = [replace(sp, index=k - 1 - sp.index)
                for sp in reversed(backward.special_points)]
    specials += [replace(sp, index=k - 1 + sp.index) for sp in forward.special_points]
    message = f"backward: {backward.message}; forward: {forward.message}"
    return Branch(forward.kind, forward.model_name, forward.gear_name, forward.parameter, cols,
                  specials, forward.stop, message, dict(forward.attrs))


def _duplicate(branch: Branch, known: list[Branch], rtol: float = 2e-3) -> bool:
    """True if a known orbit branch at the same force passes through the orbits of
    ``branch`` at its first and middle points: at the same V (interpolated along the known
    branch) with the same period and size to ``rtol``."""
    return _on_known(branch, sorted({0, len(branch) // 2}), known, rtol)


def _on_known(branch: Branch, rows: list[int], known: list[Branch],
              rtol: float = 2e-3) -> bool:
    """True if one ``known`` orbit branch in the same parameter, at the same other
    operating values (V, Fz), passes through the orbits of ``branch`` at ``rows``."""
    par = branch.parameter
    for b in known:
        if b.kind != "periodic" or b.parameter != par or not len(b):
            continue
        if any(abs(b[q][0] - branch[q][0]) > 1e-6 * max(abs(branch[q][0]), 1.0)
               for q in ("V", "Fz") if q != par and q in b.columns and q in branch.columns):
            continue
        if all(_passes_through(b, float(branch[par][i]), float(branch["period_s"][i]),
                               float(np.max(branch["max_abs"][i])), rtol) for i in rows):
            return True
    return False


def _passes_through(b: Branch, v: float, period: float, size: float, rtol: float) -> bool:
    """Whether branch ``b`` has an orbit at ``b.parameter = v`` (linear interpolation
    between its points) with this period and largest state amplitude, to ``rtol``."""
    vs, ts = b[b.parameter], b["period_s"]
    sizes = np.max(b["max_abs"], axis=1)
    for i in np.nonzero((vs[:-1] - v) * (vs[1:] - v) <= 0)[0]:
        dv = vs[i + 1] - vs[i]
        w = 0.0 if dv == 0 else (v - vs[i]) / dv
        t = ts[i] + w * (ts[i + 1] - ts[i])
        a = sizes[i] + w * (sizes[i + 1] - sizes[i])
        if abs(t - period) < rtol * period and abs(a - size) < 10 * rtol * max(size, 1e-12):
            return True
    return False
