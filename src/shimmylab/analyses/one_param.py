"""One-parameter continuation of equilibria and periodic orbits of a model (paper Figs. 2, 4).

:func:`equilibrium_branch` follows an equilibrium (straight rolling by default) in any
parameter and labels its Hopf points (with frequency, mode and first Lyapunov coefficient),
folds and branch points.  :func:`orbit_branch` follows the periodic orbits born at a Hopf
point, or through any given orbit, by orthogonal collocation, and labels folds of cycles
(SL), torus (TR) and period-doubling (PD) points from the Floquet multipliers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.model.params import OPERATING_SPECS, PARAM_SPECS, Gear, preset
from shimmylab.numerics.continuation.core import Continuation, Point, Settings
from shimmylab.numerics.continuation.equilibria import EquilibriumProblem, equilibrium_tests
from shimmylab.results import Branch, SpecialPoint

if TYPE_CHECKING:
    from shimmylab.model.base import Model

Progress = Callable[[Point], None]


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


_DISPLAY_SCALE = {"kN": 1e3, "MN": 1e6, "deg": np.pi / 180, "mm": 1e-3}


def mu_scale(name: str) -> float:
    """Size of one display unit of a parameter in SI (1 kN for Fz, 1° for angles, else 1):
    continuation steps are measured in display units."""
    spec = _spec(name)
    return _DISPLAY_SCALE.get(getattr(spec, "display_unit", None) or "", 1.0)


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
    base = kind if mode is None else f"{kind}{mode[0]}"
    counts[base] = counts.get(base, 0) + 1
    return f"{base}{counts[base]}"


def _stability_change(before: bool, others_stable: bool) -> str:
    """The change of stability at a special point.

    ``before``: stability of the last regular point before it; ``others_stable``: whether
    every eigenvalue or multiplier other than the critical ones is stable at the point.
    Stability changes there only in that case, in the direction away from ``before``.
    """
    if not others_stable:
        return ""
    return "stable→unstable" if before else "unstable→stable"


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
    progress: Progress | None = None,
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
        Equilibrium at the start; default x = 0 (straight rolling).
    fixed
        Other parameters to override, SI.
    """
    from shimmylab.analyses.stability import _order_modes, hopf_mode
    from shimmylab.numerics.normal_forms import lyapunov_at

    model = model or _default_model()
    gear = gear or preset("thota2009")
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
    u0 = np.concatenate([np.zeros(n) if x0 is None else np.asarray(x0, float), [start]])
    direction = np.zeros(n + 1)
    direction[-1] = np.sign(stop - start)

    def observe(u: np.ndarray, t: np.ndarray) -> dict[str, Any]:
        p = problem.params(u[-1])
        jx = c.jac(u[:-1], p)
        bordered = np.vstack([problem.jacobian(u), t[None, :]])
        lam = np.linalg.eigvals(jx)
        return {"tests": equilibrium_tests(jx, bordered), "eigenvalues": lam, "p": p,
                "stable": bool(np.all(lam.real < 0)), "n_unstable": int(np.sum(lam.real > 0))}

    run = Continuation(problem, u0, direction,
                       _default_settings(parameter, start, stop, settings), observe)
    points = _run(run, progress, "x0")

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
        values[parameter] = float(pt.u[-1])
        if event == "hopf":
            lam = pt.data["eigenvalues"]
            crit = int(np.argmin(np.abs(lam.real) + np.where(lam.imag > 0, 0.0, np.inf)))
            if not (lam[crit].imag > 0 and abs(lam[crit].real) < 1e-6 * abs(lam[crit])):
                continue  # a neutral saddle, not a Hopf point
            omega = float(lam[crit].imag)
            if not np.any(pt.u[:-1]):  # straight rolling: the name of the Hopf curve
                mode = hopf_mode(model, p, omega)[0]
            else:
                w_all, vecs = np.linalg.eig(c.jac(pt.u[:-1], p))
                named = _order_modes(model, w_all, vecs, p)
                j = int(np.argmin(np.abs(named.eigenvalues - lam[crit])))
                mode = named.labels[named.codes[j]].rstrip("*")
            nf = lyapunov_at(model, p, pt.u[:-1], omega)
            rest = _without(lam_all, [1j * omega, -1j * omega])
            specials.append(SpecialPoint(
                "H", _label("H", mode, counts), i, values, 2 * np.pi / omega,
                _stability_change(before, bool(np.all(rest.real < 0))),
                {"mode": mode, "l1": nf.l1, "criticality": nf.criticality,
                 "omega_rad_s": omega}))
        elif event == "fold":
            if any(p2.data.get("event") == "bp" and abs(p2.u[-1] - pt.u[-1])
                   < 1e-6 * mu_scale(parameter) for p2 in points):
                continue  # det f_x vanishes at a branch point too: that one is the BP
            rest = _without(lam_all, [0.0])
            specials.append(SpecialPoint("LP", _label("LP", None, counts), i, values,
                                         stability=_stability_change(
                                             before, bool(np.all(rest.real < 0)))))
        elif event == "bp":
            rest = _without(lam_all, [0.0])
            specials.append(SpecialPoint("BP", _label("BP", None, counts), i, values,
                                         stability=_stability_change(
                                             before, bool(np.all(rest.real < 0)))))
    cols = {
        parameter: np.array([pt.u[-1] for pt in points]),
        "x": np.array([pt.u[:-1] for pt in points]),
        "eigenvalues": np.array([pt.data["eigenvalues"] for pt in points]),
        "stable": np.array([pt.data["stable"] for pt in points]),
        "n_unstable": np.array([pt.data["n_unstable"] for pt in points]),
        "arclength": np.cumsum([pt.ds for pt in points]),
    }
    for name in ("V", "Fz"):
        cols[name] = np.array([pt.data["p"][model.param_index(name)] for pt in points])
    assert run.stop is not None
    return Branch("equilibrium", model.name, gear.name, parameter, cols, specials,
                  run.stop.value, run.stop.message)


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
    progress: Progress | None = None,
    counts: dict[str, int] | None = None,
    fixed: dict[str, float] | None = None,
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
    """
    model = model or _default_model()
    gear = gear or preset("thota2009")
    fixed = dict(fixed or {})
    _check_parameter(model, parameter)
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

    p, u0, heading, prob, mode = _orbit_start(model, gear, c, start, idx, n, parameter,
                                              V, Fz, fixed, mode, ntst, ncol, amplitude)
    if not isinstance(start, SpecialPoint):
        heading = heading * (1 if direction >= 0 else -1)
    base = settings or Settings(ds=0.02, ds_max=2.0, ds_min=1e-8, max_points=2000,
                                newton_tol=1e-8)
    run_settings = replace(base, mu_min=lo, mu_max=hi, mu_scale=mu_scale(parameter))
    ix = {name: model.index(name) for name in model.state_names}
    lg = p[model.param_index("lg")] if "lg" in model.parameters else None

    accepted: dict[str, float] = {}

    def observe(u: np.ndarray, t: np.ndarray) -> dict[str, Any]:
        from shimmylab.numerics.continuation.core import NewtonFailure

        fit, u = prob.polished(u, t)  # crossings of the kink on mesh points
        shape = fit.evaluate(u, _GRID)
        size = float(np.sqrt(np.mean(np.sum((shape - shape.mean(axis=0)) ** 2, axis=1))))
        # x ≡ const solves the collocation equations for every T and μ: a long step near a
        # fold can land there.  A collapse of a sizeable orbit in one step is refused, so
        # the core retries with a shorter step.
        if size < 0.3 * accepted.get("size", 0.0) and accepted["size"] > 0.1 * accepted[
                "largest"]:
            raise NewtonFailure("the orbit collapsed in one step (trivial solution)")
        mult = fit.multipliers(u)
        rest = nontrivial_multipliers(mult)
        max_abs = fit.norm_max(u)
        tau, x, T, mu = fit.orbit(u)
        return {"tests": _orbit_tests(rest, t[-1]), "multipliers": mult, "T": T, "mu": mu,
                "max_abs": max_abs, "stable": bool(np.all(np.abs(rest) < 1.0)),
                "n_unstable": int(np.sum(np.abs(rest) > 1.0)), "profile": (tau, x),
                "shape": shape, "size": size}

    last: dict[str, Any] = {}

    def until(point: Point) -> str | None:
        # a closed loop (isola): back at the first orbit after having gone round
        # (the parameter passes its first value again, with the first orbit's amplitude)
        d = point.data
        first = last.setdefault("first", d)
        mu_prev = last.get("mu", d["mu"])
        last["mu"] = d["mu"]
        last["travel"] = last.get("travel", 0.0) + point.ds
        if (last["travel"] > 3 * run_settings.ds_max and d is not first
                and (mu_prev - first["mu"]) * (d["mu"] - first["mu"]) <= 0):
            a0, a1 = first["max_abs"], d["max_abs"]
            if np.all(np.abs(a1 - a0) <= 0.05 * np.maximum(a0, 1e-12)):
                return "the branch closed on itself (an isola or a loop): complete"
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
        if "psi" in ix and point.data["max_abs"][ix["psi"]] > np.pi / 2:
            return "the torsion amplitude exceeded 90°, outside the model's validity"
        return None

    run = Continuation(prob, u0, heading, run_settings, observe, until=until)
    points = _run(run, progress, "start")
    return _orbit_branch_result(model, gear, parameter, p, idx, points, run, mode, lg, ix,
                                {} if counts is None else counts)


def _run(run: Continuation, progress: Progress | None, name: str) -> list[Point]:
    """All points of a run; a start that is no solution is bad input, not a crash."""
    from shimmylab.numerics.continuation.core import NewtonFailure

    points: list[Point] = []
    try:
        for point in run:
            points.append(point)
            if progress is not None:
                progress(point)
    except NewtonFailure as err:
        if points:
            raise
        raise InputError(name, "the start point", f"must be (near) a solution of the "
                         f"problem: the corrector did not converge there ({err})") from None
    return points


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
        x0 = np.zeros(n)
        w, vecs = np.linalg.eig(c.jac(x0, p))
        k = int(np.argmin(np.abs(w - 1j * omega)))
        prob = _periodic_problem(c, p, idx, n, ntst, ncol)
        u0, t0 = prob.from_hopf(x0, omega, vecs[:, k], amplitude)
        return p, u0 + amplitude * t0, t0, prob, mode or start.data.get("mode")
    if hasattr(start, "t") and hasattr(start, "x") and hasattr(start, "p"):  # a Trajectory
        p = np.array(start.p, dtype=float)
        t, x = _last_period(start.t, start.x, model)
        prob = _periodic_problem(c, p, idx, n, ntst, ncol)
        u0 = _solved(prob, prob.from_orbit(t - t[0], x, t[-1] - t[0], p[idx]))
        direction = np.zeros(u0.size)
        direction[-1] = 1.0
        return p, u0, direction, prob, mode or _dominant_group(model, x, p)
    if isinstance(start, tuple) and len(start) == 2:  # (orbit Branch, label or row)
        branch, key = start
        if branch.kind != "periodic":
            raise InputError("start", key, "a point of a periodic-orbit branch")
        i = branch.special(key).index if isinstance(key, str) else int(key)
        p = np.array(branch.attrs["parameters"], dtype=float)
        for name in ("V", "Fz"):
            p[model.param_index(name)] = branch[name][i]
        p[model.param_index(branch.parameter)] = branch[branch.parameter][i]
        tau = branch["profile_tau"][i]
        ok = np.isfinite(tau)
        T = float(branch["period_s"][i])
        prob = _periodic_problem(c, p, idx, n, ntst, ncol)
        u0 = _solved(prob, prob.from_orbit(tau[ok] * T, branch["profile_x"][i][ok], T, p[idx]))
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


def _periodic_problem(c: Any, p: np.ndarray, idx: int, n: int, ntst: int, ncol: int) -> Any:
    """The collocation problem; for a model with kinks the orbit's crossings of the
    switching surfaces are made mesh points at every step, which keeps the order of the
    method and the accuracy of the multipliers (the kink, issue of the tyre model)."""
    from shimmylab.numerics.periodic.collocation import PeriodicProblem

    if c.smooth:
        return PeriodicProblem(c.rhs, c.jac, c.jac_p, p, idx, n, ntst=ntst, ncol=ncol)
    return PeriodicProblem(c.rhs, c.jac, c.jac_p, p, idx, n, ntst=ntst, ncol=ncol,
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
                         points: list[Point], run: Continuation, mode: str | None,
                         lg: float | None, ix: dict[str, int],
                         counts: dict[str, int]) -> Branch:
    specials: list[SpecialPoint] = []
    stable = [pt.data["stable"] for pt in points]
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
            others = _without(rest, [1.0])
            change = _stability_change(before, bool(np.all(np.abs(others) < 1)))
            specials.append(SpecialPoint("SL", _label("SL", None, counts), i, values,
                                         pt.data["T"], change, common))
        elif event == "tr":
            k = int(np.argmin(np.abs(np.abs(rest) - 1.0) + np.where(rest.imag > 0, 0, np.inf)))
            if not (rest[k].imag > 1e-6 and abs(abs(rest[k]) - 1.0) < 1e-4):
                continue  # neutral saddle of cycles
            theta = float(np.angle(rest[k]))
            others = _without(rest, [rest[k], np.conj(rest[k])])
            change = _stability_change(before, bool(np.all(np.abs(others) < 1)))
            specials.append(SpecialPoint("TR", _label("T", mode, counts), i, values,
                                         pt.data["T"], change,
                                         {**common, "rotation_number": theta / (2 * np.pi)}))
        elif event == "one":
            if any(p2.data.get("event") == "fold" and abs(p2.data["mu"] - pt.data["mu"])
                   < 1e-4 * mu_scale(parameter) for p2 in points):
                continue  # the second multiplier 1 of a fold of cycles
            others = _without(rest, [1.0])
            change = _stability_change(before, bool(np.all(np.abs(others) < 1)))
            specials.append(SpecialPoint("BP", _label("BP", None, counts), i, values,
                                         pt.data["T"], change, common))
        elif event == "pd":
            others = _without(rest, [-1.0])
            change = _stability_change(before, bool(np.all(np.abs(others) < 1)))
            specials.append(SpecialPoint("PD", _label("PD", None, counts), i, values,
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
    if "psi" in ix:
        cols["max_psi_deg"] = np.degrees(cols["max_abs"][:, ix["psi"]])
    if "delta" in ix and lg is not None:
        cols["max_delta_star_mm"] = 1e3 * lg * np.sin(cols["max_abs"][:, ix["delta"]])
    if "lam" in ix:
        cols["max_lambda_m"] = cols["max_abs"][:, ix["lam"]]
    nodes = max(pt.data["profile"][0].size for pt in points)
    tau = np.full((len(points), nodes), np.nan)
    prof = np.full((len(points), nodes, model.n_states), np.nan)
    for i, pt in enumerate(points):
        t_i, x_i = pt.data["profile"]
        tau[i, :t_i.size], prof[i, :t_i.size] = t_i, x_i
    cols["profile_tau"], cols["profile_x"] = tau, prof
    assert run.stop is not None
    message = run.reason or run.stop.message
    return Branch("periodic", model.name, gear.name, parameter, cols, specials,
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
    progress: Progress | None = None,
    isolated: bool = True,
    fixed: dict[str, float] | None = None,
) -> list[Branch]:
    """The equilibrium branch and every orbit branch born at its Hopf points.

    An orbit branch that ends by shrinking onto another Hopf point of the window (as the
    torsional shimmy branch at 150 kN joins its two Hopf points) is not computed twice.
    With ``isolated`` (continuation in V only), each oscillatory mode that has no Hopf point
    in the window is looked for on orbit branches not connected to straight rolling, by
    :func:`isolated_branches` (the paper's Fig. 4 at 650 kN).
    """
    model = model or _default_model()
    gear = gear or preset("thota2009")
    counts: dict[str, int] = {}
    eq = equilibrium_branch(model, gear, parameter, start, stop, V=V, Fz=Fz,
                            progress=progress, counts=counts, fixed=fixed)
    branches = [eq]
    done: set[str] = set()
    lo, hi = min(start, stop), max(start, stop)
    hopfs = eq.of_kind("H")
    for h in hopfs:
        if h.label in done:
            continue
        done.add(h.label)
        ob = orbit_branch(model, gear, h, parameter, lower=lo, upper=hi, V=V, Fz=Fz,
                          ntst=ntst, ncol=ncol, progress=progress, counts=counts,
                          fixed=fixed)
        branches.append(ob)
        if ob.stop == "end condition" and "equilibrium" in ob.message:
            end = ob[parameter][-1]
            near = min((g for g in hopfs if g.label not in done),
                       key=lambda g: abs(g.values[parameter] - end), default=None)
            if near is not None and abs(near.values[parameter] - end) < 1e-3 * (hi - lo):
                done.add(near.label)
                ob.attrs["joins"] = [h.label, near.label]
    if isolated and parameter == "V":
        missing = [g for g in model.oscillatory_groups
                   if not any(h.data.get("mode") == g for h in hopfs)]
        for group in missing:
            branches += isolated_branches(model, gear, Fz, group, lower=lo, upper=hi,
                                          known=branches, ntst=ntst, ncol=ncol,
                                          progress=progress, counts=counts, fixed=fixed)
    return branches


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
    progress: Progress | None = None,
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

    for sign in (-1, 1):
        for k in range(1, 20):
            ref = Fz + sign * k * step
            if ref < 0 or ref > 2e6:
                break
            hopf = [h for h in linear_hopf_points(model, gear, ref, lower, upper)
                    if h.mode == mode]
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
                                 upper=upper, Fz=Fz, ntst=ntst, ncol=ncol, progress=progress,
                                 counts=counts, mode=mode, fixed=fixed)
            if found.stop != "closed loop" and "closed" not in found.message:
                back = orbit_branch(model, gear, (path, len(path) - 1), "V", lower=lower,
                                    upper=upper, Fz=Fz, ntst=ntst, ncol=ncol,
                                    progress=progress, counts=counts, mode=mode,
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
    probes = sorted({0, len(branch) // 2})
    for b in known:
        if b.kind != "periodic" or abs(b["Fz"][0] - branch["Fz"][0]) > 1e-6 * branch["Fz"][0]:
            continue
        if all(_passes_through(b, float(branch["V"][i]), float(branch["period_s"][i]),
                               float(np.max(branch["max_abs"][i])), rtol) for i in probes):
            return True
    return False


def _passes_through(b: Branch, v: float, period: float, size: float, rtol: float) -> bool:
    """Whether branch ``b`` has an orbit at speed ``v`` (linear interpolation between its
    points) with this period and largest state amplitude, to ``rtol``."""
    vs, ts = b["V"], b["period_s"]
    sizes = np.max(b["max_abs"], axis=1)
    for i in np.nonzero((vs[:-1] - v) * (vs[1:] - v) <= 0)[0]:
        dv = vs[i + 1] - vs[i]
        w = 0.0 if dv == 0 else (v - vs[i]) / dv
        t = ts[i] + w * (ts[i + 1] - ts[i])
        a = sizes[i] + w * (sizes[i + 1] - sizes[i])
        if abs(t - period) < rtol * period and abs(a - size) < 10 * rtol * max(size, 1e-12):
            return True
    return False
