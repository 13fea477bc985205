"""Curves of bifurcations of periodic orbits in two parameters.

A fold of cycles continued by collocation (:func:`fold_of_cycles_curve`), and torus, fold
and grazing curves continued by shooting (:func:`cycle_curve`, :func:`torus_curve`), with
the strong resonances and fold–Neimark–Sacker points of a torus curve and its ends at
codimension-two points of the Hopf curves.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.one_param import amplitude_columns, followed, mu_scale
from shimmylab.analyses.simulation import default_model
from shimmylab.analyses.two_param.grazing import grazed_surface
from shimmylab.analyses.two_param.plane import (
    DEFAULT_WINDOW,
    END_RADIUS,
    curve_window,
    is_maximum,
)
from shimmylab.errors import InputError
from shimmylab.kinds import BranchKind, PointKind, point_label
from shimmylab.model.params import Gear, default_gear
from shimmylab.numerics.continuation.core import (
    NewtonFailure,
    Point,
    Settings,
    correct,
    tangent,
    weights,
)
from shimmylab.numerics.continuation.follow import Half, follow
from shimmylab.numerics.continuation.problem import named_part
from shimmylab.progress import Progress
from shimmylab.results import Branch, SpecialPoint, mark_located

if TYPE_CHECKING:
    from shimmylab.model.base import Model


def fold_of_cycles_curve(
    model: Model | None = None,
    gear: Gear | None = None,
    branch: Branch | None = None,
    label: str = "SL1",
    params: tuple[str, str] = ("V", "Fz"),
    *,
    bounds: dict[str, tuple[float, float]] | None = None,
    ntst: int = 40,
    ends: list[SpecialPoint] | None = None,
    on_progress: Progress | None = None,
) -> Branch:
    """Continue a fold of cycles (an SL point of an orbit branch in ``params[0]``) in the
    two parameters, both ways, within ``bounds`` (a parameter leaving its window lands on
    the edge).  A direction that ends within :data:`END_RADIUS` of one of ``ends`` (DH
    points, where the orbits vanish and the collocation system turns singular) gets that
    point as its last (the vanishing orbit, of period 2π/ω), recorded with its row in
    ``attrs["ends_at"]``.

    Returns
    -------
    Branch
        ``kind="sl"``, columns of both parameters, ``period_s``, ``max_abs`` and (where the
        model has them) ``max_psi_deg``, ``max_delta_star_mm``.
    """
    from shimmylab.numerics.periodic.fold_curve import FoldOfCyclesProblem

    model = model or default_model()
    gear = gear or default_gear(model)
    branch = _orbit_branch_of(branch, params, "SL points")
    p1, p2 = params
    window = {**DEFAULT_WINDOW, **(bounds or {})}
    sp = branch.special(label)
    c = model.compiled()
    i1, i2 = model.param_index(p1), model.param_index(p2)
    # the fold's own orbit, as stored: the orbit problem at fixed a is singular there, the
    # augmented system is not (its corrector converges in one or two iterations); a start
    # some rows away may lie where the fold system has a second, spurious zero — the
    # vanishing orbit at a nearby Hopf point, whose collocation Jacobian is singular too
    p, per, u_per = _stored_orbit(model, c, branch, sp.index, i1, ntst)
    mode = str(branch.attrs.get("mode", "")) or None
    prob = FoldOfCyclesProblem(per, i2, c.fast.d2, c.fast.jac_xp)
    u0 = prob.start(u_per, float(p[i2]))
    span = (window[p2][1] - window[p2][0]) / mu_scale(p2)
    settings = replace(Settings(ds=span / 100, ds_max=span / 20, ds_min=span * 1e-9,
                                max_points=400, newton_tol=1e-8),
                       mu_min=window[p2][0], mu_max=window[p2][1], mu_scale=mu_scale(p2))

    def observe(u: np.ndarray, t: np.ndarray) -> dict[str, Any]:
        inner = named_part(prob, u, "orbit")
        _, _, T, a = per.orbit(inner)
        return {"a": a, "b": float(named_part(prob, u, "parameters")[1]), "T": T,
                "max_abs": per.norm_max(inner)}

    def finish(half: Half) -> list[Point]:
        if not ends or not half.points:
            return []
        q = half.points[-1]
        end = min(ends, key=lambda e: _distance(e, q, p1, p2))
        if q.ds == 0 or _distance(end, q, p1, p2) >= END_RADIUS:
            return []
        pe = p.copy()
        pe[i1], pe[i2] = end.values[p1], end.values[p2]
        omega = float(end.data["omega_rad_s"])
        return [Point(q.u, q.tangent, 0.0, 0, {
            "a": end.values[p1], "b": end.values[p2], "T": 2 * np.pi / omega,
            "max_abs": np.abs(model.straight_rolling(pe)), "end": end.label})]

    done = followed(prob, u0, settings, observe, name="label", window={"a": window[p1]},
                    finish=finish, on_progress=on_progress, what=p2)
    pts = done.points
    cols: dict[str, np.ndarray] = {
        p1: np.array([q.data["a"] for q in pts]),
        p2: np.array([q.data["b"] for q in pts]),
        "period_s": np.array([q.data["T"] for q in pts]),
        "max_abs": np.array([q.data["max_abs"] for q in pts]),
    }
    for name in ("V", "Fz"):
        if name not in cols:
            cols[name] = np.full(len(pts), p[model.param_index(name)])
    _amplitude_columns(model, p, cols)
    ends_at = [{"label": pts[k].data["end"], p1: pts[k].data["a"], p2: pts[k].data["b"],
                "index": k} for k in (0, len(pts) - 1) if "end" in pts[k].data]
    return Branch(BranchKind.SL, model.name, gear.name, p2, cols, [], done.forward.ended,
                  done.message,
                  {"params": [p1, p2], "from": label, "mode": mode or "",
                   "start": {"V_m_s": sp.values["V"], "Fz_N": sp.values["Fz"]},
                   "ends_at": ends_at})


_RESONANCES = {"r1": ("R1", 1.0), "r2": ("R2", -1.0), "r3": ("R3", -0.5), "r4": ("R4", 0.0)}
"""Test functions κ − κ_r of the strong resonances 1:1 … 1:4 on a torus curve (κ = cos θ)."""


def torus_curve(
    model: Model | None = None,
    gear: Gear | None = None,
    branch: Branch | None = None,
    label: str = "Tt1",
    params: tuple[str, str] = ("V", "Fz"),
    *,
    bounds: dict[str, tuple[float, float]] | None = None,
    ends: list[SpecialPoint] | None = None,
    on_progress: Progress | None = None,
) -> Branch:
    """Continue a torus bifurcation (a TR point of an orbit branch in ``params[0]``) in two
    parameters, both ways, by shooting (:mod:`~shimmylab.numerics.continuation.cycle_curve`).

    A direction ends at one of ``ends`` (double-Hopf points) that it comes within
    :data:`~shimmylab.analyses.two_param.plane.END_RADIUS` of: it is continued towards
    the point as far as the corrector converges and the point itself, the vanishing orbit,
    is its last point (label and row in ``attrs["ends_at"]``).  It also ends when the orbit
    shrinks onto the equilibrium elsewhere, on the window's edge (either parameter, landed
    exactly), or where it fails to continue.

    Returns
    -------
    Branch
        ``kind="torus"``, columns of both parameters, ``period_s``, ``theta_rad`` (argument of
        the critical multiplier pair, 0 … π), ``kappa`` (cos θ, outside [−1, 1] on neutral
        saddle parts), ``max_abs`` and (where the model has them) ``max_psi_deg``,
        ``max_delta_star_mm``, ``fold_multiplier_minus_1`` (the real multiplier nearest 1
        besides the trivial one, minus 1); special points R1–R4 (strong resonances 1:1 …
        1:4) and LPNS (where that multiplier passes 1: the curve meets a fold of cycles of
        the same orbits, a fold–Neimark–Sacker point).
    """
    return cycle_curve(model, gear, branch, label, params, condition="torus", bounds=bounds,
                       ends=ends, on_progress=on_progress)


def cycle_curve(
    model: Model | None,
    gear: Gear | None,
    branch: Branch | None,
    label: str | int,
    params: tuple[str, str] = ("V", "Fz"),
    *,
    condition: str = "torus",
    bounds: dict[str, tuple[float, float]] | None = None,
    ends: list[SpecialPoint] | None = None,
    on_progress: Progress | None = None,
) -> Branch:
    """A torus (``condition="torus"``, kind ``"torus"``), fold-of-cycles (``"fold"``, kind
    ``"sl"``) or grazing (``"grazing"``, kind ``"grazing"``) curve by shooting from the
    special point ``label`` (or the point of that index) of an orbit branch; see
    :func:`torus_curve` for the columns (a fold or grazing curve has no
    ``theta_rad``/``kappa`` and no resonances).  A grazing curve starts from the extremum of
    the switching function that comes nearest to zero on the start's orbit (within 5 % of
    its range) and records that function's index in ``attrs["switch"]``; ``x0`` is then the
    point where the orbit touches the surface."""
    from shimmylab.numerics.continuation.cycle_curve import CycleCurveProblem, nontrivial
    from shimmylab.numerics.shooting import orbit_states

    model = model or default_model()
    gear = gear or default_gear(model)
    branch = _orbit_branch_of(branch, params, "TR or SL points")
    p1, p2 = params
    window = curve_window(params, bounds)
    i = branch.special(label).index if isinstance(label, str) else int(label)
    p = np.array(branch.attrs["parameters"], dtype=float)
    for name in ("V", "Fz", branch.parameter):
        p[model.param_index(name)] = branch[name][i]
    i1, i2 = model.param_index(p1), model.param_index(p2)
    tau = branch["profile_tau"][i]
    prof = branch["profile_x"][i][np.isfinite(tau)]
    T0 = float(branch["period_s"][i])
    x_scale = np.max(np.abs(prof), axis=0)
    switch, node = 0, 0
    if condition == "grazing":
        touch = grazed_surface(model, p, prof, tol=0.05)
        if touch is None:
            raise InputError("label", label, "a point whose orbit nearly touches a "
                             "switching surface of the model (for condition='grazing')")
        switch, node = touch
    prob = CycleCurveProblem(model, p, (i1, i2), x_scale, mu_scale(p1), condition,
                             switch=switch)
    u0 = prob.start(prof[node], T0, p[i1], p[i2])
    grid = np.linspace(0.0, 1.0, 101)
    amp0 = float(np.max(x_scale / prob.x_scale))  # = 1: sizes relative to the start

    def observe(u: np.ndarray, t: np.ndarray) -> dict[str, Any]:
        pp = prob.params(u)
        T = float(named_part(prob, u, "period")[0])
        x0 = named_part(prob, u, "state").copy()
        xs = orbit_states(model, pp, x0, grid * T, rtol=1e-9)
        pair = prob.pair_of(u)
        kappa = float((pair[0] + pair[1]).real / 2)
        tests = ({key: kappa - value for key, (_, value) in _RESONANCES.items()}
                 if condition == "torus" else {})
        if condition == "torus":  # d(p1, p2)/ds: zero at an extremum of a parameter
            rates = named_part(prob, t, "parameters")
            tests["extreme"], tests["extreme2"] = float(rates[0]), float(rates[1])
        fold = np.nan
        if condition == "torus":  # another multiplier through 1: the curve meets a fold
            rest = [m for m in nontrivial(np.linalg.eigvals(prob.flow(u)[1]))
                    if np.min(np.abs(m - pair)) > 1e-9]
            if rest:
                fold = float(min(rest, key=lambda m: abs(m - 1.0)).real - 1.0)
                tests["lpns"] = fold
        size = float(np.max(np.ptp(xs, axis=0) / 2 / prob.x_scale))
        a, b = (float(v) for v in named_part(prob, u, "parameters"))
        return {"tests": tests, "a": a, "b": b, "T": T, "x0": x0, "fold": fold,
                "kappa": kappa, "theta": float(abs(np.angle(pair[0]))),
                "max_abs": np.max(np.abs(xs), axis=0), "size": size}

    def until(point: Point) -> str | None:
        for end in ends or []:
            if point.ds > 0 and _distance(end, point, p1, p2) < END_RADIUS:
                return f"{_REACHED} {end.label}"
        if point.data["size"] < _SHRUNK * amp0:
            return "the orbit shrank onto the equilibrium (a codimension-two Hopf point)"
        return None

    span = max((window[q][1] - window[q][0]) / mu_scale(q) for q in params)
    settings = replace(Settings(ds=span / 400, ds_max=span / 60, ds_min=span * 1e-9,
                                max_points=600, newton_tol=1e-9, newton_max_iter=8),
                       mu_min=window[p2][0], mu_max=window[p2][1], mu_scale=mu_scale(p2))

    def finish(half: Half) -> list[Point]:
        end = next((e for e in ends or [] if half.reason == f"{_REACHED} {e.label}"), None)
        if end is None:
            return []
        return _to_the_end(prob, half.points[-1], end, params, settings, observe,
                           _SHRUNK * amp0)

    done = follow(prob, u0, settings, observe, until=until, on_progress=on_progress, what=p2,
                  window={"a": window[p1]}, finish=finish)
    closed, pts = done.closed, done.points
    counts: dict[str, int] = {}
    specials = []
    extremes: list[tuple[int, str, str]] = []  # (row, kind, parameter)
    for k, q in enumerate(pts):
        event = q.data.get("event")
        if event == "lpns":
            specials.append(SpecialPoint(PointKind.LPNS, point_label("LPNS", counts), k,
                                         {"V": _value(model, prob, q, "V"),
                                          "Fz": _value(model, prob, q, "Fz"),
                                          p1: q.data["a"], p2: q.data["b"]},
                                         q.data["T"], data={"kappa": q.data["kappa"]}))
        if event in ("extreme", "extreme2"):
            name, key = (p1, "a") if event == "extreme" else (p2, "b")
            along = [float(r.data[key]) for r in pts]
            extremes.append((k, f"{name}{'max' if is_maximum(along, k) else 'min'}", name))
        if event in _RESONANCES:
            name = _RESONANCES[event][0]
            specials.append(SpecialPoint(PointKind(name), point_label(name, counts), k,
                                         {"V": _value(model, prob, q, "V"),
                                          "Fz": _value(model, prob, q, "Fz"),
                                          p1: q.data["a"], p2: q.data["b"]},
                                         q.data["T"], data={"kappa": q.data["kappa"]}))
    for k, kind, name in _real_extremes(extremes, pts, p1):
        q = pts[k]
        specials.append(SpecialPoint(PointKind.EX, point_label(kind, counts), k,
                                     {"V": _value(model, prob, q, "V"),
                                      "Fz": _value(model, prob, q, "Fz"),
                                      p1: q.data["a"], p2: q.data["b"]},
                                     q.data["T"], data={"parameter": name}))
    specials.sort(key=lambda sp: sp.index)
    cols: dict[str, np.ndarray] = {
        p1: np.array([q.data["a"] for q in pts]),
        p2: np.array([q.data["b"] for q in pts]),
        "period_s": np.array([q.data["T"] for q in pts]),
        "max_abs": np.array([q.data["max_abs"] for q in pts]),
        "x0": np.array([q.data["x0"] for q in pts]),
    }
    if condition == "torus":
        cols["fold_multiplier_minus_1"] = np.array([q.data["fold"] for q in pts])
        cols["theta_rad"] = np.array([q.data["theta"] for q in pts])
        cols["kappa"] = np.array([q.data["kappa"] for q in pts])
    for name in ("V", "Fz"):
        if name not in cols:
            cols[name] = np.full(len(pts), p[model.param_index(name)])
    _amplitude_columns(model, p, cols)
    ends_at: list[dict[str, Any]] = []
    for k in (0, len(pts) - 1):
        if not ends:
            continue
        near = min(ends, key=lambda h, k=k: _distance(h, pts[k], p1, p2))  # type: ignore[misc]
        if _distance(near, pts[k], p1, p2) < END_RADIUS:
            at = {"index": k} if pts[k].data.get("end") == near.label else {}
            ends_at.append({"label": near.label, p1: near.values[p1], p2: near.values[p2],
                            **at})
    message = done.message
    mark_located(specials, pts)
    mode = str(branch.attrs.get("mode", ""))
    kind = {"torus": BranchKind.TORUS, "fold": BranchKind.SL,
            "grazing": BranchKind.GRAZING}[condition]
    extra = {"switch": switch} if condition == "grazing" else {}
    return Branch(kind, model.name, gear.name, p2, cols, specials, done.forward.ended, message,
                  {"params": [p1, p2], "from": label if isinstance(label, str) else "",
                   "closed": closed,
                   "mode": mode,
                   "start": {"V_m_s": float(branch["V"][i]), "Fz_N": float(branch["Fz"][i])},
                   "ends_at": ends_at, "method": "shooting", **extra})


_REACHED = "the curve reached"
_SHRUNK = 2e-3
"""A curve of orbit bifurcations ends where its orbit's size (half the range of each state,
relative to the start's) falls below this: the shooting system is singular at zero
amplitude."""


def _to_the_end(prob: Any, last: Point, end: SpecialPoint, params: tuple[str, str],
                settings: Settings, observe: Any, smallest: float) -> list[Point]:
    """The way from ``last`` (within :data:`END_RADIUS` of the codimension-two point
    ``end``) to ``end``: steps of up to half the remaining distance in the parameter plane
    (halved after a failure of the corrector, doubled again after a fast convergence), each
    corrected onto the curve, while the corrector converges from steps above 1 % of the
    distance, the distance and the orbit's size fall and the size stays above ``smallest``;
    then ``end`` itself, the vanishing orbit
    (the equilibrium, with the period 2π/ω of the Hopf pair of the curve's orbits;
    ``data["end"]`` is its label).  Near ``end`` the orbits' size goes as the square root of
    the distance, so the distance of the last computed orbit is of the order
    ``smallest²`` (Kuznetsov 2004, Sects. 8.3 and 8.6)."""
    from shimmylab.numerics.shooting import ShootingError

    p1, p2 = params
    w = weights(prob, settings)
    part = prob.layout()["parameters"]
    out: list[Point] = []
    q, share = last, 0.5
    while len(out) < 80 and q.data["size"] > smallest and share > 0.01:
        d = _distance(end, q, p1, p2)
        speed = float(np.sqrt(np.sum(w[part] * q.tangent[part] ** 2)))  # per arclength
        ds = share * d / max(speed, 1e-6)
        try:
            u, its, solve = correct(prob, q.u + ds * q.tangent, q.tangent, settings)
            t = tangent(prob, u, q.tangent, settings, solve)
            new = Point(u, t, ds, its, observe(u, t))
        except (NewtonFailure, np.linalg.LinAlgError, ShootingError, ValueError):
            share /= 2  # a shorter step, nearer the last orbit
            continue
        if _distance(end, new, p1, p2) >= d or new.data["size"] >= q.data["size"]:
            break  # past the point or turned away, or the orbit no longer shrinks with it
        new.u, new.tangent = prob.accept(new.u, new.tangent)
        out.append(new)
        q = new
        if its <= settings.fast_iter:
            share = min(2 * share, 0.5)
    u = q.u.copy()
    u[part] = [end.values[p1], end.values[p2]]
    x_eq = prob.model.straight_rolling(prob.params(u))
    omegas = [float(end.data[k]) for k in ("omega_rad_s", "omega2_rad_s") if k in end.data]
    T = float(named_part(prob, q.u, "period")[0])
    omega = min(omegas, key=lambda om: abs(2 * np.pi / om - T))
    u[prob.layout()["state"]] = x_eq
    u[prob.layout()["period"]] = 2 * np.pi / omega
    at = Point(u, q.tangent, float(np.sqrt(np.sum(w * (u - q.u) ** 2))), 0,
               {**observe(u, q.tangent), "end": end.label})
    at.data.pop("tests", None)  # no special points are sought on the way to it
    return [*out, at]


EXTREMUM_NOISE = 1e-3
"""Display units (m/s, kN): a maximum and a minimum of one parameter next to each other on a
curve of orbit bifurcations that differ by less than this are a wiggle of the shooting
solutions at their accuracy (a flat top), not two extrema: both are dropped."""


def _real_extremes(found: list[tuple[int, str, str]], pts: list[Point], p1: str
                   ) -> list[tuple[int, str, str]]:
    """The extremes (row, kind, parameter) without neighbouring max/min pairs of one
    parameter closer than :data:`EXTREMUM_NOISE`."""
    def value(k: int, name: str) -> float:
        return float(pts[k].data["a" if name == p1 else "b"]) / mu_scale(name)

    kept: list[tuple[int, str, str]] = []
    for item in sorted(found):
        same = [j for j, e in enumerate(kept) if e[2] == item[2]]
        if same and kept[same[-1]][1] != item[1] and abs(
                value(kept[same[-1]][0], item[2]) - value(item[0], item[2])) < EXTREMUM_NOISE:
            kept.pop(same[-1])
            continue
        kept.append(item)
    return kept


def _distance(end: SpecialPoint, point: Point, p1: str, p2: str) -> float:
    return float(np.hypot((end.values[p1] - point.data["a"]) / mu_scale(p1),
                          (end.values[p2] - point.data["b"]) / mu_scale(p2)))


def _value(model: Model, prob: Any, q: Point, name: str) -> float:
    return float(prob.params(q.u)[model.param_index(name)])


def _stored_orbit(model: Model, c: Any, branch: Branch, row: int, index: int, ntst: int
                  ) -> tuple[np.ndarray, Any, np.ndarray]:
    """The parameters, the collocation problem (continued in the parameter of ``index``, on
    ``ntst`` intervals) and its unknowns for the orbit stored at ``row`` of an orbit branch,
    interpolated onto the mesh and not corrected."""
    from shimmylab.analyses.one_param import periodic_problem

    p = np.array(branch.attrs["parameters"], dtype=float)
    for name in ("V", "Fz", branch.parameter):
        p[model.param_index(name)] = branch[name][row]
    tau = branch["profile_tau"][row]
    ok = np.isfinite(tau)
    T = float(branch["period_s"][row])
    per = periodic_problem(c, p, index, model.n_states, ntst, 4, model.norm_weights())
    return p, per, per.from_orbit(tau[ok] * T, branch["profile_x"][row][ok], T, p[index])


def _orbit_branch_of(branch: Branch | None, params: tuple[str, str], points: str) -> Branch:
    """``branch`` if it is an orbit branch in ``params[0]`` (the start of a curve of orbit
    bifurcations with ``points``); the one-line error otherwise."""
    if branch is None or branch.kind != BranchKind.PERIODIC:
        raise InputError("branch", type(branch).__name__, f"an orbit branch with {points}")
    if branch.parameter != params[0]:
        raise InputError("params", params, f"({branch.parameter}, ...): the branch's own "
                         "parameter first")
    return branch


def _amplitude_columns(model: Model, p: np.ndarray, cols: dict[str, np.ndarray]) -> None:
    """The amplitude columns of :func:`~shimmylab.analyses.one_param.amplitude_columns`
    (e.g. ``max_psi_deg``, ``max_delta_star_mm``) from ``max_abs``."""
    cols.update(amplitude_columns(model, p, cols["max_abs"]))
