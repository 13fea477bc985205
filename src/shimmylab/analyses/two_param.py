"""Two-parameter continuation: curves of Hopf points of straight rolling (paper Fig. 3).

:func:`hopf_curve` follows a Hopf point in two parameters (any pair, by default V and Fz)
with the extended system of :mod:`shimmylab.numerics.continuation.hopf_curve`, and labels
on it double-Hopf points (HH, with the second pair's frequency), degenerate (Bautin) Hopf
points where the first Lyapunov coefficient changes sign (DH), zero-Hopf (ZH) and
Bogdanov–Takens (BT) points, and the extremal points of the curve in the first parameter
(``Vmin``/``Vmax``: the leftmost and rightmost points of the Ht isola, Fig. 6b).  Closed
curves (isolas) are recognised and closed.
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.one_param import (
    check_parameter,
    check_range,
    join_branches,
    mu_scale,
    next_label,
)
from shimmylab.kinds import BranchKind, PointKind, point_label
from shimmylab.model.params import Gear, default_gear
from shimmylab.numerics.continuation.core import Point, Settings, Stop
from shimmylab.numerics.continuation.follow import Half, follow
from shimmylab.numerics.continuation.hopf_curve import HopfCurveProblem, remaining_tests
from shimmylab.numerics.continuation.problem import named_part
from shimmylab.progress import Progress
from shimmylab.results import Branch, SpecialPoint, mark_located

if TYPE_CHECKING:
    from shimmylab.model.base import Model

DEFAULT_WINDOW = {"V": (0.5, 300.0), "Fz": (1e3, 1.2e6)}


def hopf_curve(
    model: Model | None = None,
    gear: Gear | None = None,
    start: Any = None,
    params: tuple[str, str] = ("V", "Fz"),
    *,
    bounds: dict[str, tuple[float, float]] | None = None,
    settings: Settings | None = None,
    on_progress: Progress | None = None,
    counts: dict[str, int] | None = None,
    fixed: dict[str, float] | None = None,
) -> Branch:
    """Continue a Hopf point of straight rolling in two parameters.

    The equilibrium is part of the continued solution: the curve starts at the model's
    straight rolling x*(p) (:meth:`~shimmylab.model.base.Model.straight_rolling`) and
    follows its dependence on both parameters (e.g. the bent strut β₀(Fz) of a model with
    longitudinal bending).

    Parameters
    ----------
    start
        A Hopf :class:`~shimmylab.results.SpecialPoint` of an equilibrium branch, or a
        :class:`~shimmylab.analyses.stability.LinearHopf`.
    params
        The two free parameters (SI); the curve is followed in both directions unless it
        closes.
    bounds
        Window of each free parameter; default V in [0.5, 300] m/s, Fz in [1 kN, 1200 kN].
    fixed
        Other parameters to override, SI.

    Returns
    -------
    Branch
        ``kind="hopf"``, columns ``V``, ``Fz`` (and the free parameters), ``omega_rad_s``,
        ``frequency_Hz``, ``l1``, ``mode_code`` (index into ``attrs["modes"]``, one name for
        the whole curve: ``attrs["mode"]``, :func:`_curve_name`; ``attrs["mode_certain"]``
        False if no point of the curve names its mode unambiguously); special points HH,
        DH, ZH, BT and the extremes ``<p1>min``, ``<p1>max``.
    """
    from shimmylab.analyses.stability import LinearHopf

    model = model or _default_model()
    gear = gear or default_gear(model)
    p1, p2 = params
    for name in params:
        check_parameter(model, name)
    window = {**DEFAULT_WINDOW, **(bounds or {})}
    for name in params:
        window.setdefault(name, (-np.inf, np.inf))
        if np.all(np.isfinite(window[name])):
            check_range(name, *window[name])
    if isinstance(start, LinearHopf):
        values = {"V": start.V, "Fz": start.Fz}
        omega0 = start.omega
    elif isinstance(start, SpecialPoint) and start.kind == "H":
        values = dict(start.values)
        omega0 = float(start.data["omega_rad_s"])
    else:
        from shimmylab.errors import InputError

        raise InputError("start", type(start).__name__, "a Hopf SpecialPoint or LinearHopf")
    over = {k: v for k, v in (fixed or {}).items() if k not in ("V", "Fz")}
    over.update({k: v for k, v in values.items() if k not in ("V", "Fz")})
    p = model.param_vector(gear, values["V"], values["Fz"], **over)
    c = model.compiled()
    n = model.n_states
    i1, i2 = model.param_index(p1), model.param_index(p2)
    x0 = model.straight_rolling(p)  # the curve continues the equilibrium with (V, Fz)
    w, vecs = np.linalg.eig(c.jac(x0, p))
    k = int(np.argmin(np.abs(w - 1j * omega0)))
    prob = HopfCurveProblem(c.rhs, c.jac, c.jac_p, c.d2, c.jac_xp, p, (i1, i2), n,
                            (mu_scale(p1), mu_scale(p2)))
    u0 = prob.start(x0, float(w[k].imag), vecs[:, k], p[i1], p[i2])
    span = (window[p2][1] - window[p2][0]) / mu_scale(p2)
    base = settings or Settings(ds=span / 200, ds_max=span / 40, ds_min=span * 1e-10,
                                max_points=3000, newton_tol=1e-9)
    from dataclasses import replace

    run_settings = replace(base, mu_min=window[p2][0], mu_max=window[p2][1],
                           mu_scale=mu_scale(p2))
    def observe(u: np.ndarray, t: np.ndarray) -> dict[str, Any]:
        from shimmylab.analyses.stability import point_name
        from shimmylab.numerics.normal_forms import lyapunov_at

        x, _, _, om, m1, m2 = prob.split(u)
        pp = prob.params(m1, m2)
        lam_all, v = np.linalg.eig(c.jac(x, pp))
        jc = int(np.argmin(np.abs(lam_all - 1j * om)))
        clear, local = point_name(model, lam_all, v, pp, jc)
        nf = lyapunov_at(model, pp, x, om)
        tests = remaining_tests(lam_all, om)
        tests["gh"] = nf.l1
        tests["extreme"] = float(named_part(prob, t, "parameters")[0])
        return {"tests": tests, "p": pp, "omega": om, "mu": (m1, m2), "l1": nf.l1, "x": x.copy(),
                "name_here": (clear, local), "eigenvalues": lam_all}

    def until(point: Point) -> str | None:
        lo, hi = window[p1]
        m1 = point.data["mu"][0]
        return None if lo <= m1 <= hi else f"{p1} left its window [{lo:g}, {hi:g}]"

    counts = {} if counts is None else counts
    done = follow(prob, u0, run_settings, observe, until=until, closed_in_parameters=True,
                  on_progress=on_progress, what=p2)
    runs = [(half, half.points) for half in done.halves]
    name, certain = _curve_name([pt for _, pts in runs for pt in pts])
    for _, pts in runs:
        for pt in pts:
            pt.data["mode"] = name
    modes_seen = [name]
    branches = [_curve_result(model, gear, params, pts, run, modes_seen, counts)
                for run, pts in runs]
    curve = branches[0] if len(branches) == 1 else join_branches(branches[1], branches[0])
    curve.attrs["closed"] = done.closed
    curve.attrs["modes"] = modes_seen
    curve.attrs["mode"] = _dominant(curve, modes_seen)
    curve.attrs["mode_certain"] = certain
    return curve


def _curve_name(points: list[Point]) -> tuple[str, bool]:
    """The one name of a Hopf curve: its critical eigenvalue is continuous along it (it is
    part of the continued solution), so the curve is named once, by energy share at its
    points where the naming is unambiguous (:data:`~shimmylab.analyses.stability.
    SHARE_THRESHOLD`) — by the most frequent such name (all agree on the curves of the
    Thota model).  Certain (``True``) if there are such points and they agree; otherwise,
    with no unambiguous point, the most frequent energy-share name over the curve."""
    clear = [pt.data["name_here"][0] for pt in points if pt.data["name_here"][0]]
    names = clear or [pt.data["name_here"][1] for pt in points]
    if not names:
        return "", False
    values, counts = np.unique(names, return_counts=True)
    return str(values[int(np.argmax(counts))]), len(values) == 1 and bool(clear)


def _dominant(curve: Branch, modes: list[str]) -> str:
    codes = np.asarray(curve["mode_code"], dtype=int)
    return modes[int(np.bincount(codes, minlength=len(modes)).argmax())] if codes.size else ""


def _curve_result(model: Model, gear: Gear, params: tuple[str, str], pts: list[Point],
                  run: Half, modes: list[str], counts: dict[str, int]) -> Branch:
    p1, p2 = params
    specials: list[SpecialPoint] = []
    for i, pt in enumerate(pts):
        event = pt.data.get("event")
        if event is None:
            continue
        pp = pt.data["p"]
        values = {name: float(pp[model.param_index(name)]) for name in ("V", "Fz", p1, p2)}
        om = pt.data["omega"]
        common = {"omega_rad_s": om, "l1": pt.data["l1"], "mode": pt.data["mode"]}
        lam = list(pt.data["eigenvalues"])
        for z in (1j * om, -1j * om):
            lam.pop(int(np.argmin(np.abs(np.array(lam) - z))))
        rest = np.array(lam)
        if event == "hh":
            k = int(np.argmin(np.abs(rest.real) + np.where(rest.imag > 0, 0.0, np.inf)))
            if not (rest[k].imag > 0 and abs(rest[k].real) < 1e-6 * abs(rest[k])):
                continue  # a real pair ±λ: a neutral saddle, not a double Hopf
            specials.append(SpecialPoint(PointKind.HH, next_label("HH", None, counts), i, values,
                                         2 * np.pi / om, data={**common,
                                         "omega2_rad_s": float(rest[k].imag),
                                         "frequencies_Hz": [om / (2 * np.pi),
                                                            float(rest[k].imag) / (2 * np.pi)]}))
        elif event == "gh":
            from shimmylab.numerics.normal_forms import second_lyapunov_at

            nf2 = second_lyapunov_at(model, pp, pt.data["x"], om)
            sides = [float(pts[j].data["l1"]) for j in (i - 1, i + 1) if 0 <= j < len(pts)]
            specials.append(SpecialPoint(PointKind.DH, next_label("DH", None, counts), i, values,
                                         2 * np.pi / om, data={**common, "l2": nf2.l2,
                                                               "l1_sides": sides}))
        elif event == "zh":
            specials.append(SpecialPoint(PointKind.ZH, next_label("ZH", None, counts), i, values,
                                         2 * np.pi / om, data=common))
        elif event == "bt":
            specials.append(SpecialPoint(PointKind.BT, next_label("BT", None, counts), i, values,
                                         data=common))
        elif event == "extreme":
            m1 = pt.data["mu"][0]
            nb = [pts[j].data["mu"][0] for j in (i - 1, i + 1) if 0 <= j < len(pts)]
            kind = f"{p1}max" if all(m1 >= x for x in nb) else f"{p1}min"
            specials.append(SpecialPoint(PointKind.EX, next_label(kind, None, counts), i, values,
                                         2 * np.pi / om, data=common))
    cols = {
        p1: np.array([pt.data["mu"][0] for pt in pts]),
        p2: np.array([pt.data["mu"][1] for pt in pts]),
        "omega_rad_s": np.array([pt.data["omega"] for pt in pts]),
        "l1": np.array([pt.data["l1"] for pt in pts]),
        "mode_code": np.array([modes.index(pt.data["mode"]) for pt in pts]),
        "arclength": np.cumsum([pt.ds for pt in pts]),
    }
    cols["frequency_Hz"] = cols["omega_rad_s"] / (2 * np.pi)
    for name in ("V", "Fz"):
        cols[name] = np.array([pt.data["p"][model.param_index(name)] for pt in pts])
    assert run.stop is not None
    mark_located(specials, pts)
    return Branch(BranchKind.HOPF, model.name, gear.name, p2, cols, specials, run.stop.value,
                  run.reason or run.stop.message, {"params": list(params)})


def _default_model() -> Model:
    from shimmylab.model.thota2009 import Thota2009

    return Thota2009()


def hopf_curves(
    model: Model | None = None,
    gear: Gear | None = None,
    params: tuple[str, str] = ("V", "Fz"),
    *,
    bounds: dict[str, tuple[float, float]] | None = None,
    levels: int = 8,
    on_progress: Progress | None = None,
    fixed: dict[str, float] | None = None,
    known: list[Branch] | None = None,
) -> list[Branch]:
    """Every Hopf curve of straight rolling crossing the window of ``params``.

    Seeds are the Hopf points of equilibrium branches in the first parameter at ``levels``
    values of the second; each seed not already on a computed (or ``known``) curve starts a
    new curve.  Labels of the codimension-two points are numbered across all curves; the
    ``known`` curves come first in the result.
    """
    from shimmylab.analyses.one_param import equilibrium_branch

    model = model or _default_model()
    gear = gear or default_gear(model)
    p1, p2 = params
    window = {**DEFAULT_WINDOW, **(bounds or {})}
    lo1, hi1 = window[p1]
    lo2, hi2 = window[p2]
    counts: dict[str, int] = {}
    curves: list[Branch] = list(known or [])
    for c in curves:
        for sp in c.special_points:
            m = re.fullmatch(r"([A-Za-z]+?)(\d+)", sp.label)
            if m:
                counts[m[1]] = max(counts.get(m[1], 0), int(m[2]))
    s1, s2 = mu_scale(p1), mu_scale(p2)
    for level in np.linspace(lo2, hi2, levels + 2)[1:-1]:
        fx = dict(fixed or {})
        kw: dict[str, Any] = {k: fx.pop(k) for k in ("V", "Fz") if k in fx}  # operating
        if p2 in ("V", "Fz"):
            kw[p2] = float(level)
        else:
            fx[p2] = float(level)
        eq = equilibrium_branch(model, gear, p1, lo1, hi1, fixed=fx, **kw)
        for h in eq.of_kind("H"):
            if p2 not in h.values:  # a gear parameter held at this level
                h = dataclasses.replace(h, values={**h.values, p2: float(level)})
            a, b = h.values[p1] / s1, h.values[p2] / s2
            on_curve = any(
                np.min(np.hypot(c[p1] / s1 - a, c[p2] / s2 - b)) < 0.02 * (hi2 - lo2) / s2
                for c in curves)
            if on_curve:
                continue
            curves.append(hopf_curve(model, gear, h, params, bounds=window, counts=counts,
                                     on_progress=on_progress, fixed=fixed))
    return curves


def codim2_points(curves: list[Branch], tol: float = 1e-3) -> list[SpecialPoint]:
    """The codimension-two points of several curves, each double-Hopf point once (it lies
    on two Hopf curves)."""
    out: list[SpecialPoint] = []
    for c in curves:
        for sp in c.special_points:
            if sp.kind == "EX":
                continue
            dup = any(o.kind == sp.kind and abs(o.values["V"] - sp.values["V"]) < tol
                      and abs(o.values["Fz"] - sp.values["Fz"]) < tol * 1e3 for o in out)
            if not dup:
                out.append(sp)
    return out


def hopf_extremum_curve(
    model: Model | None = None,
    gear: Gear | None = None,
    curve: Branch | None = None,
    label: str = "Vmax1",
    parameter: str | None = None,
    start: float | None = None,
    stop: float | None = None,
    *,
    on_progress: Progress | None = None,
    stop_at_turn: bool = False,
) -> Branch:
    """Continue an extremal point of a Hopf curve (e.g. ``Vmin1``/``Vmax1`` of Ht, the
    paper's Hmin_t and Hmax_t) in a third parameter, from ``start`` to ``stop`` (default
    φ from 0° to 10°).  It starts at the curve's own value of the parameter (the gear's);
    from outside the range it is first continued to the range's near end, and a range it
    does not reach (it turns back before) is refused.

    The continued curve need not be a graph over the third parameter: where that
    parameter reaches an extremum along it and the curve turns back (a fold, located as
    the zero of the parameter's component of the tangent), a special point ``LP`` is
    labelled, with ``data["turn"]`` ``"max"`` or ``"min"`` (for Hmin_t and Hmax_t of the
    Table 1 gear at φ ≈ 22.7°, where the two extremes meet: the torsional Hopf isola
    shrinks to a point).  With ``stop_at_turn`` each direction of the run ends at its first
    turning point.

    Returns
    -------
    Branch
        ``kind="hopf_extremum"``, columns ``<parameter>``, ``V``, ``Fz``, ``omega_rad_s``;
        special points ``LP``; ``attrs["graph"]``: the first and last row of the part that
        is a graph over the parameter and holds the start (the curve's own extremum),
        bounded by the turning points next to it or the ends of the curve.
    """
    from dataclasses import replace

    from shimmylab.numerics.continuation.hopf_extremum import HopfExtremumProblem

    model = model or _default_model()
    gear = gear or default_gear(model)
    from shimmylab.errors import InputError

    if curve is None or curve.kind != "hopf":
        raise InputError("curve", type(curve).__name__, "a Hopf curve from hopf_curve()")
    if parameter is None:
        parameter = model.roles.get("rake")
        if parameter is None:
            raise InputError("parameter", None, f"model {model.label} declares no rake "
                             "angle (roles['rake']): name the parameter to continue in")
    check_parameter(model, parameter)
    sp = curve.special(label)
    p1, p2 = (str(x) for x in curve.attrs["params"])  # type: ignore[attr-defined]
    if start is None or stop is None:
        if parameter != model.roles.get("rake"):
            raise InputError("start, stop", (start, stop), f"a window of {parameter} is "
                             "required (the default 0–10° is for the rake angle)")
        lo, hi = 0.0, float(np.radians(10.0))
    else:
        lo, hi = start, stop
    check_range(parameter, lo, hi)
    lo, hi = min(lo, hi), max(lo, hi)
    p = model.param_vector(gear, sp.values["V"], sp.values["Fz"])
    here = float(p[model.param_index(parameter)])
    c = model.compiled()
    n = model.n_states
    i1, i2, i3 = (model.param_index(x) for x in (p1, p2, parameter))
    ab = HopfCurveProblem(c.rhs, c.jac, c.jac_p, c.d2, c.jac_xp, p, (i1, i2), n,
                          (mu_scale(p1), mu_scale(p2)))
    ac = HopfCurveProblem(c.rhs, c.jac, c.jac_p, c.d2, c.jac_xp, p, (i1, i3), n,
                          (mu_scale(p1), mu_scale(parameter)))
    x0 = model.straight_rolling(p)
    w, vecs = np.linalg.eig(c.jac(x0, p))
    k = int(np.argmin(np.abs(w - 1j * sp.data["omega_rad_s"])))
    u_curve = ab.start(x0, float(w[k].imag), vecs[:, k], p[i1], p[i2])
    prob = HopfExtremumProblem(ab, ac, i3, mu_scale(p2))
    u0 = prob.from_curve(u_curve, here)
    span = (hi - lo) / mu_scale(parameter)
    settings = replace(Settings(ds=span / 20, ds_max=span / 2, ds_min=span * 1e-9,
                                max_points=500, newton_tol=1e-9),
                       mu_min=lo, mu_max=hi, mu_scale=mu_scale(parameter))
    def observe(u: np.ndarray, t: np.ndarray) -> dict[str, Any]:
        # the tangent's component along the continued parameter vanishes where the curve
        # turns back in it
        a, b, c_here, om = (float(named_part(prob, u, key)[0])
                            for key in ("a", "b", "c", "omega"))
        return {"V": a, "Fz": b, "omega": om, "mu": c_here,
                "tests": {"turn": float(named_part(prob, t, "c")[0])}}

    def turned(point: Point) -> str | None:
        return "turning point" if point.data.get("event") == "turn" else None

    if not lo <= here <= hi:  # reach the range first, landing on its near end
        near = lo if here < lo else hi
        toward = np.zeros(u0.size)
        toward[-1] = np.sign(near - here)
        approach = follow(prob, u0, replace(settings, mu_min=min(here, near),
                                            mu_max=max(here, near)), observe,
                          direction=toward, both_sides=False, halt=turned,
                          on_progress=on_progress, what=parameter)
        got = approach.points
        last = got[-1] if got else None
        if last is None or approach.forward.stop is not Stop.BOUNDARY or last.data["mu"] != near:
            from shimmylab.analyses.one_param import describe
            from shimmylab.errors import InputError

            end = "it turns back at" if last is not None and last.data.get(
                "event") == "turn" else f"its continuation ({approach.forward.stop}) ended at"
            reached = float(last.data["mu"]) if last is not None else here
            ends = [describe(parameter, x).split(" = ", 1)[1] for x in (lo, hi)]
            raise InputError(parameter, ":".join(ends),
                             f"a range that the extremum {label} reaches from the gear's "
                             f"own {describe(parameter, here)}: {end} "
                             f"{describe(parameter, reached)}")
        # go on with the step the approach had reached (its last full step before landing)
        step = next((q.ds for q in reversed(got[:-1]) if q.ds > 0), settings.ds)
        u0, here = last.u.copy(), near
        u_curve = prob.curve_point(u0)
        settings = replace(settings, ds=min(settings.ds_max, max(step, settings.ds)))
        prob.from_curve(u_curve, here)

    # a start at an end of the range is that side's end
    sides = [sign for sign in (1, -1) if not ((here >= hi) if sign > 0 else (here <= lo))]
    halt = turned if stop_at_turn else None
    direction = np.zeros(u0.size)
    direction[-1] = sides[0] if sides else 1.0
    done = follow(prob, u0, settings, observe, direction=direction,
                  both_sides=len(sides) == 2, halt=halt, on_progress=on_progress,
                  what=parameter)
    if len(sides) == 2:
        back, fwd = done.backward.points, done.forward.points  # type: ignore[union-attr]
        runs = [done.forward.ended, done.backward.ended]  # type: ignore[union-attr]
    elif sides == [1]:
        fwd, back, runs = done.forward.points, done.forward.points[:1], [done.forward.ended,
                                                                         "boundary"]
    else:
        back, fwd, runs = done.forward.points, done.forward.points[:1], ["boundary",
                                                                         done.forward.ended]
    pts = back[::-1] + fwd[1:]
    cols = {parameter: np.array([q.data["mu"] for q in pts]),
            "V": np.array([q.data["V"] for q in pts]),
            "Fz": np.array([q.data["Fz"] for q in pts]),
            "omega_rad_s": np.array([q.data["omega"] for q in pts])}
    cols["arclength"] = np.concatenate([[0.0], np.cumsum(np.hypot(
        np.diff(cols[parameter]) / mu_scale(parameter), np.diff(cols["V"])))])
    counts: dict[str, int] = {}
    turns: list[SpecialPoint] = []
    for i, q in enumerate(pts):
        if q.data.get("event") != "turn":
            continue
        nb = [pts[j].data["mu"] for j in (i - 1, i + 1) if 0 <= j < len(pts)]
        values = {"V": q.data["V"], "Fz": q.data["Fz"], parameter: q.data["mu"]}
        turns.append(SpecialPoint(PointKind.LP, next_label("LP", None, counts), i, values,
                                  2 * np.pi / q.data["omega"],
                                  data={"omega_rad_s": q.data["omega"],
                                        "turn": "max" if all(q.data["mu"] >= x for x in nb)
                                        else "min"}))
    first = len(back) - 1  # the start: the curve's own extremum
    graph = [max([sp.index for sp in turns if sp.index <= first], default=0),
             min([sp.index for sp in turns if sp.index >= first], default=len(pts) - 1)]
    stops = runs
    message = f"backward: {stops[1]}; forward: {stops[0]}"
    mark_located(turns, pts)
    return Branch(BranchKind.HOPF_EXTREMUM, model.name, gear.name, parameter, cols, turns,
                  stops[0], message,
                  {"params": [p1, p2, parameter], "extremum": label, "graph": graph})


R2_MIN = 0.99
"""Smallest R² of a straight-line fit reported as a result: the line then explains 99 % of
the variance of the fitted quantity over the range, i.e. the rms deviation from it is at
most 10 % of the quantity's standard deviation there.  Below it the quantity is not linear
on that range and a slope is no summary of it."""


def extremum_fit(curve: Branch, name: str | None = None, r2_min: float = R2_MIN
                 ) -> dict[str, Any]:
    """A straight line V(parameter) through the part of an extremum curve (from
    :func:`hopf_extremum_curve`) that is a graph over its parameter, and how good it is.

    Only the rows of ``attrs["graph"]`` are fitted: beyond a turning point the curve gives
    two values of V at one parameter value, and a line through both is meaningless.

    Returns
    -------
    dict
        ``slope_m_s_per_<unit>`` (per display unit of the parameter, e.g. per degree),
        ``intercept_m_s``, ``r_squared``, ``fit_<parameter>_range_<suffix>`` (the fitted
        range, SI), ``fit_points``, ``turning_points`` (label, parameter, V, Fz of each),
        and ``warnings``: one sentence for each turning point (where the curve turns back,
        and that the fit stops there) and for a poor fit (R² below ``r_squared_min``).
    """
    from shimmylab.analyses.one_param import describe, parameter_spec, si_key

    par = curve.parameter
    graph: Any = curve.attrs.get("graph", [0, len(curve) - 1])
    a, b = int(graph[0]), int(graph[1])
    x = np.asarray(curve[par][a:b + 1], dtype=float) / mu_scale(par)
    y = np.asarray(curve["V"][a:b + 1], dtype=float)
    unit = getattr(parameter_spec(par), "display_unit", None) or "SI"
    who = name or f"the {curve.attrs.get('extremum', 'extremum')} curve"
    lo, hi = float(x.min() * mu_scale(par)), float(x.max() * mu_scale(par))
    span = f"{describe(par, lo)} to {describe(par, hi)}"
    warnings: list[str] = []
    turns = []
    for sp in curve.of_kind("LP"):
        turns.append({"label": sp.label, si_key(par): sp.values[par],
                      "V_m_s": sp.values["V"], "Fz_N": sp.values["Fz"]})
        warnings.append(f"{who} turns back at {describe(par, sp.values[par])} (V = "
                        f"{sp.values['V']:.4f} m/s, Fz = {sp.values['Fz'] / 1e3:.4g} kN): "
                        f"the fit uses only {span}, where it is a graph over {par}")
    out: dict[str, Any] = {f"fit_{par}_range_{si_key(par).split('_', 1)[1]}": [lo, hi],
                           "fit_points": int(x.size), "turning_points": turns,
                           "r_squared_min": r2_min}
    if x.size < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        out.update({f"slope_m_s_per_{unit}": None, "intercept_m_s": None, "r_squared": None})
        warnings.append(f"{who}: too few distinct points from {span} for a linear fit")
    else:
        slope, intercept = np.polyfit(x, y, 1)
        r2 = float(np.corrcoef(x, y)[0, 1] ** 2)
        out.update({f"slope_m_s_per_{unit}": float(slope), "intercept_m_s": float(intercept),
                    "r_squared": r2})
        if r2 < r2_min:
            warnings.append(f"{who}: poor linear fit from {span} (R² = {r2:.4f} < {r2_min}): "
                            f"V is not linear in {par} there, and the slope is no result")
    out["warnings"] = warnings
    return out


def fold_of_cycles_curve(
    model: Model | None = None,
    gear: Gear | None = None,
    branch: Branch | None = None,
    label: str = "SL1",
    params: tuple[str, str] = ("V", "Fz"),
    *,
    bounds: dict[str, tuple[float, float]] | None = None,
    ntst: int = 40,
    on_progress: Progress | None = None,
) -> Branch:
    """Continue a fold of cycles (an SL point of an orbit branch in ``params[0]``) in the
    two parameters, both ways, within ``bounds``.

    Returns
    -------
    Branch
        ``kind="sl"``, columns of both parameters, ``period_s``, ``max_abs`` and (where the
        model has them) ``max_psi_deg``, ``max_delta_star_mm``.
    """
    from dataclasses import replace

    from shimmylab.analyses.one_param import followed, orbit_start
    from shimmylab.numerics.periodic.fold_curve import FoldOfCyclesProblem

    model = model or _default_model()
    gear = gear or default_gear(model)
    branch = _orbit_branch_of(branch, params, "SL points")
    p1, p2 = params
    window = {**DEFAULT_WINDOW, **(bounds or {})}
    sp = branch.special(label)
    c = model.compiled()
    n = model.n_states
    i1, i2 = model.param_index(p1), model.param_index(p2)
    # an orbit a few points before the fold: at (and very near) the fold the orbit problem
    # at fixed a is singular; the augmented system's first correction reaches the fold
    near = max(sp.index - 3, 0)
    p, u_per, _, per, mode = orbit_start(model, gear, c, (branch, near), i1, n, p1, 40.0,
                                          150e3, {}, None, ntst, 4, 1e-3)
    prob = FoldOfCyclesProblem(per, i2, c.d2, c.jac_xp)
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

    def until(point: Point) -> str | None:
        lo, hi = window[p1]
        return None if lo <= point.data["a"] <= hi else f"{p1} left its window"

    done = followed(prob, u0, settings, observe, name="label", until=until,
                     on_progress=on_progress, what=p2)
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
    return Branch(BranchKind.SL, model.name, gear.name, p2, cols, [], done.forward.ended,
                  done.message,
                  {"params": [p1, p2], "from": label, "mode": mode or "",
                   "start": {"V_m_s": sp.values["V"], "Fz_N": sp.values["Fz"]}})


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

    A direction ends when the orbit shrinks onto the equilibrium (at a double-Hopf point;
    the nearest of ``ends`` is then recorded in ``attrs["ends_at"]``), leaves the window, or
    fails to continue.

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
    from dataclasses import replace

    from shimmylab.numerics.continuation.cycle_curve import CycleCurveProblem, nontrivial
    from shimmylab.numerics.shooting import orbit_states

    model = model or _default_model()
    gear = gear or default_gear(model)
    branch = _orbit_branch_of(branch, params, "TR or SL points")
    p1, p2 = params
    window = _window(params, bounds)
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
            from shimmylab.errors import InputError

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
        lo, hi = window[p1]
        if not lo <= point.data["a"] <= hi:
            return f"{p1} left its window"
        for end in ends or []:
            if point.ds > 0 and _distance(end, point, p1, p2) < END_RADIUS:
                return f"the curve reached {end.label}"
        if point.data["size"] < 2e-3 * amp0:
            return "the orbit shrank onto the equilibrium (a codimension-two Hopf point)"
        return None

    span = max((window[q][1] - window[q][0]) / mu_scale(q) for q in params)
    settings = replace(Settings(ds=span / 400, ds_max=span / 60, ds_min=span * 1e-9,
                                max_points=600, newton_tol=1e-9, newton_max_iter=8),
                       mu_min=window[p2][0], mu_max=window[p2][1], mu_scale=mu_scale(p2))
    done = follow(prob, u0, settings, observe, until=until, on_progress=on_progress, what=p2)
    closed, pts = done.closed, done.points
    counts: dict[str, int] = {}
    specials = []
    for k, q in enumerate(pts):
        event = q.data.get("event")
        if event == "lpns":
            specials.append(SpecialPoint(PointKind.LPNS, point_label("LPNS", counts), k,
                                         {"V": _value(model, prob, q, "V"),
                                          "Fz": _value(model, prob, q, "Fz"),
                                          p1: q.data["a"], p2: q.data["b"]},
                                         q.data["T"], data={"kappa": q.data["kappa"]}))
        if event in _RESONANCES:
            name = _RESONANCES[event][0]
            specials.append(SpecialPoint(PointKind(name), point_label(name, counts), k,
                                         {"V": _value(model, prob, q, "V"),
                                          "Fz": _value(model, prob, q, "Fz"),
                                          p1: q.data["a"], p2: q.data["b"]},
                                         q.data["T"], data={"kappa": q.data["kappa"]}))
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
    ends_at = []
    for end in (pts[0], pts[-1]):
        if not ends:
            continue
        near = min(ends, key=lambda h, end=end: _distance(h, end, p1, p2))  # type: ignore[misc]
        if _distance(near, end, p1, p2) < END_RADIUS:
            ends_at.append({"label": near.label, p1: near.values[p1], p2: near.values[p2]})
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


END_RADIUS = 1.0
"""A curve of orbit bifurcations ends at a codimension-two point of the Hopf curves (where
the orbit has shrunk to zero) once within this distance of it, in display units (m/s, kN);
the rest of the way, where the orbits are tiny and the shooting system nearly singular,
is a straight segment."""


def ends_of(curve: Branch) -> list[dict[str, Any]]:
    """The codimension-two points a curve ends at (``attrs["ends_at"]``: label and
    coordinates)."""
    ends = curve.attrs.get("ends_at", [])
    return list(ends) if isinstance(ends, list) else []


def curve_distance(curve: Branch, values: dict[str, float]) -> float:
    """Distance of a point (``values`` of at least the curve's two parameters) from the
    curve (its polyline, extended to the points of ``attrs["ends_at"]``), in display units."""
    p1, p2 = (str(x) for x in curve.attrs["params"])  # type: ignore[attr-defined]
    a, b = values[p1], values[p2]
    xs, ys = curve[p1] / mu_scale(p1), curve[p2] / mu_scale(p2)
    for end in ends_of(curve):
        e = np.array([end[p1] / mu_scale(p1), end[p2] / mu_scale(p2)])
        first = np.hypot(xs[0] - e[0], ys[0] - e[1])
        last = np.hypot(xs[-1] - e[0], ys[-1] - e[1])
        if first < last:
            xs, ys = np.concatenate([[e[0]], xs]), np.concatenate([[e[1]], ys])
        else:
            xs, ys = np.concatenate([xs, [e[0]]]), np.concatenate([ys, [e[1]]])
    pt = np.array([a / mu_scale(p1), b / mu_scale(p2)])
    if xs.size == 1:
        return float(np.hypot(*(pt - [xs[0], ys[0]])))
    start = np.stack([xs[:-1], ys[:-1]], axis=1)
    seg = np.stack([np.diff(xs), np.diff(ys)], axis=1)
    length2 = np.maximum(np.sum(seg * seg, axis=1), 1e-300)
    s = np.clip(np.sum((pt - start) * seg, axis=1) / length2, 0.0, 1.0)
    return float(np.min(np.hypot(*(start + s[:, None] * seg - pt).T)))


def _distance(end: SpecialPoint, point: Point, p1: str, p2: str) -> float:
    return float(np.hypot((end.values[p1] - point.data["a"]) / mu_scale(p1),
                          (end.values[p2] - point.data["b"]) / mu_scale(p2)))


def _window(params: tuple[str, str], bounds: dict[str, tuple[float, float]] | None
            ) -> dict[str, tuple[float, float]]:
    """The window of both parameters: V and Fz have defaults, others must be given."""
    window = {**DEFAULT_WINDOW, **(bounds or {})}
    for name in params:
        if name not in window:
            from shimmylab.errors import InputError

            raise InputError("bounds", sorted(bounds or {}), f"a window (start, stop) for "
                             f"{name}")
        check_range(name, *window[name])
    return window


def _value(model: Model, prob: Any, q: Point, name: str) -> float:
    return float(prob.params(q.u)[model.param_index(name)])


def _orbit_branch_of(branch: Branch | None, params: tuple[str, str], points: str) -> Branch:
    """``branch`` if it is an orbit branch in ``params[0]`` (the start of a curve of orbit
    bifurcations with ``points``); the one-line error otherwise."""
    from shimmylab.errors import InputError

    if branch is None or branch.kind != BranchKind.PERIODIC:
        raise InputError("branch", type(branch).__name__, f"an orbit branch with {points}")
    if branch.parameter != params[0]:
        raise InputError("params", params, f"({branch.parameter}, ...): the branch's own "
                         "parameter first")
    return branch


def _amplitude_columns(model: Model, p: np.ndarray, cols: dict[str, np.ndarray]) -> None:
    """The amplitude columns of :func:`~shimmylab.analyses.one_param.amplitude_columns`
    (e.g. ``max_psi_deg``, ``max_delta_star_mm``) from ``max_abs``."""
    from shimmylab.analyses.one_param import amplitude_columns

    cols.update(amplitude_columns(model, p, cols["max_abs"]))


def _hopf_seed(curve: Branch, index: int, offset: float, side: int | None = None
               ) -> SpecialPoint | None:
    """A Hopf point of ``curve`` about ``offset`` display units of arclength from the point
    ``index``: on the subcritical side (l1 > 0) when ``side`` is None, else towards lower
    (−1) or higher (+1) indices."""
    p1, p2 = (str(x) for x in curve.attrs["params"])  # type: ignore[attr-defined]
    a, b = curve[p1], curve[p2]
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(a) / mu_scale(p1),
                                                    np.diff(b) / mu_scale(p2)))])
    far = np.abs(arc - arc[index]) >= offset
    if side is None:
        far &= curve["l1"] > 0
    else:
        far &= np.sign(np.arange(arc.size) - index) == side
    cand = np.nonzero(far)[0]
    if cand.size == 0:
        return None
    k = int(cand[np.argmin(np.abs(arc[cand] - arc[index]))])
    values = {"V": float(curve["V"][k]), "Fz": float(curve["Fz"][k]), p1: float(a[k]),
              p2: float(b[k])}
    om = float(curve["omega_rad_s"][k])
    return SpecialPoint(PointKind.H, "H", k, values, 2 * np.pi / om,
                        data={"omega_rad_s": om, "mode": str(curve.attrs.get("mode", ""))})


def _local_orbit_branch(model: Model, gear: Gear, curve: Branch, hopf: SpecialPoint,
                        window: dict[str, tuple[float, float]], reach: float = 0.1,
                        parameter: str | None = None, stop_at_fold: bool = False) -> Branch:
    """The orbit branch born at ``hopf`` in ``parameter`` (default the curve's first), within
    ``reach`` of the window's width around the Hopf point (up to its first fold of cycles
    if ``stop_at_fold``)."""
    from shimmylab.analyses.one_param import orbit_branch

    p1, p2 = (str(x) for x in curve.attrs["params"])  # type: ignore[attr-defined]
    free = parameter or p1
    other = p2 if free == p1 else p1
    lo, hi = window[free]
    here = hopf.values[free]
    width = reach * (hi - lo)
    fixed = {other: hopf.values[other]} if other not in ("V", "Fz") else None
    return orbit_branch(model, gear, hopf, free, lower=max(lo, here - width),
                        upper=min(hi, here + width), V=hopf.values["V"],
                        Fz=hopf.values["Fz"], fixed=fixed,
                        mode=str(curve.attrs.get("mode", "")) or None,
                        stop_at_fold=stop_at_fold)


def fold_curve_from_dh(
    model: Model | None = None,
    gear: Gear | None = None,
    curve: Branch | None = None,
    label: str = "DH1",
    *,
    bounds: dict[str, tuple[float, float]] | None = None,
    offset: float = 20.0,
    on_progress: Progress | None = None,
) -> Branch:
    """The fold-of-cycles curve born at a degenerate Hopf point ``label`` of a Hopf curve.

    Near a DH point the SL curve runs beside the subcritical part of the Hopf curve (l1 > 0;
    Kuznetsov, Sect. 8.3).  The orbit branch in the curve's first parameter is started at
    the Hopf point ``offset`` display units (e.g. kN) of arclength away from DH on the
    subcritical side, up to its first fold, which is continued in two parameters
    (:func:`cycle_curve`), one direction ending at DH (``attrs["ends_at"]``).
    """
    from shimmylab.errors import InputError

    model = model or _default_model()
    gear = gear or default_gear(model)
    if curve is None or curve.kind != "hopf":
        raise InputError("curve", type(curve).__name__, "a Hopf curve from hopf_curve()")
    dh = curve.special(label)
    p1, p2 = (str(x) for x in curve.attrs["params"])  # type: ignore[attr-defined]
    hopf = _hopf_seed(curve, dh.index, offset)
    if hopf is None:
        raise InputError("offset", offset, "a distance along the curve that stays on its "
                         "subcritical part")
    window = _window((p1, p2), bounds)
    branch = _local_orbit_branch(model, gear, curve, hopf, window, stop_at_fold=True)
    folds = branch.of_kind("SL")
    if not folds:
        raise InputError("label", label, "a DH point whose subcritical orbit branch folds "
                         f"near the Hopf curve (within the window of {p1})")
    sl = min(folds, key=lambda f: abs(f.values[p1] - hopf.values[p1]))
    condition = "grazing" if _grazing_turn(model, branch, sl, p1) else "fold"
    # a grazing curve does not end at DH: its orbits keep the size of the surface's offset
    out = cycle_curve(model, gear, branch, sl.label, (p1, p2), condition=condition,
                      bounds=bounds, ends=[dh] if condition == "fold" else None,
                      on_progress=on_progress)
    out.attrs["from"] = label
    return out


GRAZING_TOL = 1e-3
"""An orbit grazes a switching surface h_k = 0 where the extremum of h_k nearest to zero is
within this fraction of h_k's range over the orbit."""


def grazed_surface(model: Model, p: np.ndarray, states: np.ndarray,
                   tol: float = GRAZING_TOL) -> tuple[int, int] | None:
    """(k, node) of the switching function h_k the orbit ``states`` (nodes, n) touches and
    the node of its extremum there, or None if no extremum of any h_k lies within ``tol``
    (a fraction of h_k's range over the orbit) of zero."""
    h = model.compiled().switching(states, p)
    span = np.ptp(h, axis=0)
    best: tuple[float, int, int] | None = None
    for k in np.nonzero(span > 0)[0]:
        for node in (int(np.argmax(h[:, k])), int(np.argmin(h[:, k]))):
            gap = abs(float(h[node, k])) / float(span[k])
            if gap < tol and (best is None or gap < best[0]):
                best = (gap, int(k), node)
    return None if best is None else best[1:]


def _grazing_turn(model: Model, branch: Branch, sl: SpecialPoint, parameter: str) -> bool:
    """True if the branch turns at ``sl`` as its orbit grazes a switching surface; False
    at a fold of cycles (a second Floquet multiplier 1).

    Where a branch of a nonsmooth model turns as its orbit touches a switching surface (the
    freeplay band's edge), the multipliers jump instead and the fold condition has no
    solution nearby: such a turning point is continued as a grazing curve.  A turning point
    with neither is refused in words rather than left to a failing Newton iteration."""
    from shimmylab.analyses.one_param import nontrivial_multipliers
    from shimmylab.numerics.continuation.core import NewtonFailure

    mult = sl.data.get("multipliers")
    if mult is None:
        return False
    gap = float(np.min(np.abs(nontrivial_multipliers(np.asarray(mult)) - 1.0)))
    if gap <= 1e-2:
        return False
    if not model.compiled().smooth and "profile_x" in branch.columns:
        tau = branch["profile_tau"][sl.index]
        p = np.array(branch.attrs["parameters"], dtype=float)
        for name in ("V", "Fz", branch.parameter):
            p[model.param_index(name)] = branch[name][sl.index]
        if grazed_surface(model, p, branch["profile_x"][sl.index][np.isfinite(tau)]):
            return True
    raise NewtonFailure(
        f"its orbit branch turns at {parameter} = {sl.values[parameter]:.6g} with no "
        f"Floquet multiplier at 1 (the nearest is {gap:.2g} away) and without touching a "
        "switching surface of the model: neither a fold of cycles nor a grazing, so there "
        "is no curve to continue from it")


def torus_curves_from_hh(
    model: Model | None = None,
    gear: Gear | None = None,
    curves: list[Branch] | None = None,
    hh: SpecialPoint | None = None,
    *,
    bounds: dict[str, tuple[float, float]] | None = None,
    offset: float = 3.0,
    known: list[Branch] | None = None,
    on_progress: Progress | None = None,
) -> list[Branch]:
    """The torus curves born at a double-Hopf point ``hh`` (Kuznetsov, Sect. 8.6).

    On each Hopf curve through ``hh`` and on both sides of it, the orbit branch born at the
    Hopf point ``offset`` display units of arclength away is computed near the curve; its
    torus points closest to the Hopf point are continued in two parameters
    (:func:`torus_curve`) unless they lie on a curve of ``known`` or found before.  Each
    curve's ends at double-Hopf points of ``curves`` are in ``attrs["ends_at"]``.
    """
    from shimmylab.errors import InputError

    model = model or _default_model()
    gear = gear or default_gear(model)
    if hh is None or hh.kind != "HH" or not curves:
        raise InputError("hh", getattr(hh, "label", hh), "a double-Hopf point of the curves")
    p1, p2 = (str(x) for x in curves[0].attrs["params"])  # type: ignore[attr-defined]
    window = _window((p1, p2), bounds)
    all_hh = [sp for sp in codim2_points(curves) if sp.kind == "HH"]
    found: list[Branch] = list(known or [])
    new: list[Branch] = []

    def on_known(sp: SpecialPoint, seed: SpecialPoint) -> bool:
        values = {**seed.values, **sp.values}  # with the parameter held along the branch
        return any(curve_distance(c, values) < 0.5 for c in found)

    for curve in curves:
        here = [sp for sp in curve.special_points if sp.kind == "HH"
                and abs(sp.values[p1] - hh.values[p1]) < 1e-3 * mu_scale(p1)
                and abs(sp.values[p2] - hh.values[p2]) < 1e-3 * mu_scale(p2)]
        if not here:
            continue
        for side, free in itertools.product((-1, 1), (p1, p2)):
            hopf = _hopf_seed(curve, here[0].index, offset, side)
            if hopf is None:
                continue
            branch = _local_orbit_branch(model, gear, curve, hopf, window, parameter=free)
            trs = [sp for sp in branch.of_kind("TR") if not on_known(sp, hopf)]
            if not trs:
                continue
            tr = min(trs, key=lambda t: abs(t.values[free] - hopf.values[free]))
            pair = (p1, p2) if free == p1 else (p2, p1)
            torus = torus_curve(model, gear, branch, tr.label, pair, bounds=bounds,
                                ends=all_hh, on_progress=on_progress)
            torus.attrs["from"] = hh.label
            found.append(torus)
            new.append(torus)
    return new


def torus_criticality(model: Model | None, gear: Gear | None, curve: Branch, *,
                      every: int = 1, resonance_gap: float = 0.05) -> Branch:
    """Criticality of the torus bifurcations along a torus curve (beyond the paper, which
    leaves it open): the coefficient d of :mod:`~shimmylab.numerics.neimark_sacker` at
    every ``every``-th point, in states scaled by the orbit's size (only its sign is
    intrinsic; d < 0 supercritical).  Points within ``resonance_gap`` of a strong resonance
    in κ = cos θ (where the normal form does not apply) or within two ``END_RADIUS`` of an
    end at a codimension-two point (orbits too small to difference) are skipped.  Where d
    changes sign between two evaluated points a special point ``CH`` is placed by linear
    interpolation — unless a third multiplier passes 1 between them (the torus curve
    crossing a fold of the same orbits, an LPNS point, where d has a pole; points with
    that multiplier within 1e-3 of 1 are skipped too).  Returns the curve with the column
    ``torus_d`` (NaN where skipped).
    """
    from shimmylab.numerics.neimark_sacker import torus_coefficient_at

    model = model or _default_model()
    gear = gear or default_gear(model)
    if curve.kind != "torus":
        from shimmylab.errors import InputError

        raise InputError("curve", curve.kind, "a torus curve from torus_curve()")
    p1, p2 = (str(x) for x in curve.attrs["params"])  # type: ignore[attr-defined]
    d = np.full(len(curve), np.nan)
    kappa = np.asarray(curve["kappa"])
    far = np.array([all(np.hypot((curve[p1][k] - e[p1]) / mu_scale(p1),
                                 (curve[p2][k] - e[p2]) / mu_scale(p2)) > 2 * END_RADIUS
                        for e in ends_of(curve)) for k in range(len(curve))])
    gap = np.min(np.abs(kappa[:, None] - np.array([1.0, -1.0, -0.5, 0.0])[None, :]), axis=1)
    fold = np.asarray(curve["fold_multiplier_minus_1"])
    for k in range(0, len(curve), max(1, every)):
        if not far[k] or gap[k] < resonance_gap or abs(fold[k]) < 1e-3:
            continue
        p = model.param_vector(gear, curve["V"][k], curve["Fz"][k],
                               **{q: float(curve[q][k]) for q in (p1, p2)
                                  if q not in ("V", "Fz")})
        try:
            d[k] = torus_coefficient_at(model, p, curve["x0"][k], curve["period_s"][k],
                                        curve["max_abs"][k]).d
        except (ValueError, RuntimeError):
            continue
    cols = dict(curve.columns)
    cols["torus_d"] = d
    specials = [sp for sp in curve.special_points if sp.kind != "CH"]
    done = np.nonzero(np.isfinite(d))[0]
    counts: dict[str, int] = {}
    for i, j in zip(done[:-1], done[1:], strict=False):
        # a sign change across a fold (another multiplier through 1, an LPNS point) is a
        # pole of d, not a change of criticality
        if d[i] * d[j] < 0 and fold[i] * fold[j] > 0:
            values, period, d0 = _locate_criticality_change(model, gear, curve, int(i),
                                                            int(j), d[i], d[j])
            specials.append(SpecialPoint(PointKind.CH, point_label("CH", counts), int(i),
                                         values, period, data={"d_before": float(d[i]),
                                                               "d_after": float(d[j]),
                                                               "d": d0}))
    specials.sort(key=lambda sp: sp.index)
    return dataclasses.replace(curve, columns=cols, special_points=specials)


def _locate_criticality_change(model: Model, gear: Gear, curve: Branch, i: int, j: int,
                               d_i: float, d_j: float) -> tuple[dict[str, float], float,
                                                                float]:
    """The point between curve points i and j where the torus coefficient d vanishes: Brent's
    method (scipy) on the chord parameter w ∈ [0, 1], each trial point corrected onto the
    curve by Newton's method on the shooting system normal to the chord.  Falls back to
    linear interpolation (with d = NaN) if a correction fails."""
    from scipy.optimize import brentq

    from shimmylab.numerics.continuation.core import NewtonFailure, correct
    from shimmylab.numerics.continuation.cycle_curve import CycleCurveProblem
    from shimmylab.numerics.neimark_sacker import torus_coefficient_at

    p1, p2 = (str(x) for x in curve.attrs["params"])  # type: ignore[attr-defined]
    n = model.n_states
    i1, i2 = model.param_index(p1), model.param_index(p2)
    p = model.param_vector(gear, curve["V"][i], curve["Fz"][i],
                           **{q: float(curve[q][i]) for q in (p1, p2)
                              if q not in ("V", "Fz")})
    prob = CycleCurveProblem(model, p, (i1, i2), curve["max_abs"][i], mu_scale(p1), "torus")

    def point(k: int) -> np.ndarray:
        return np.concatenate([curve["x0"][k], [curve["period_s"][k], curve[p1][k],
                                                 curve[p2][k]]])

    ui, uj = point(i), point(j)
    prob.start(ui[:n], float(ui[n]), float(ui[n + 1]), float(ui[n + 2]))
    settings = Settings(newton_tol=1e-10, mu_scale=mu_scale(p2))
    chord = uj - ui

    def d_at(w: float) -> tuple[float, np.ndarray]:
        u, _, _ = correct(prob, ui + w * chord, chord, settings)
        pp = prob.params(u)
        return torus_coefficient_at(model, pp, u[:n], float(u[n]),
                                    curve["max_abs"][i]).d, u

    # the ends are known (no correction there); scipy's Brent method on w, each value once
    memo: dict[float, tuple[float, np.ndarray]] = {0.0: (d_i, ui), 1.0: (d_j, uj)}

    def d_of(w: float) -> float:
        if w not in memo:
            memo[w] = d_at(w)
        return memo[w][0]

    try:
        w = float(brentq(d_of, 0.0, 1.0, xtol=1e-6))
        d0, u = memo[w] if w in memo else d_at(w)
    except (NewtonFailure, ValueError, RuntimeError):
        w = d_i / (d_i - d_j)
        u, d0 = ui + w * chord, np.nan
    values = {"V": float(prob.params(u)[model.param_index("V")]),
              "Fz": float(prob.params(u)[model.param_index("Fz")]),
              p1: float(u[n + 1]), p2: float(u[n + 2])}
    return values, float(u[n]), float(d0)
