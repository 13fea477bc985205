"""Extremal points of a Hopf curve continued in a third parameter, and their linear fits.

:func:`hopf_extremum_curve` continues e.g. the leftmost and rightmost points of the
torsional Hopf isola (the paper's Hmin_t and Hmax_t, Fig. 6b) in the rake angle, with its
turning points; :func:`extremum_fit` fits a straight line V(parameter) to the part that is
a graph over the parameter and says how good it is (:data:`R2_MIN`).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.one_param import (
    check_parameter,
    check_range,
    describe,
    mu_scale,
    next_label,
    parameter_spec,
    si_key,
)
from shimmylab.analyses.simulation import default_model
from shimmylab.errors import InputError
from shimmylab.kinds import BranchKind, PointKind
from shimmylab.model.params import Gear, default_gear
from shimmylab.numerics.continuation.core import Point, Settings, Stop
from shimmylab.numerics.continuation.follow import follow
from shimmylab.numerics.continuation.hopf_curve import HopfCurveProblem, compiled_system
from shimmylab.numerics.continuation.problem import named_part
from shimmylab.progress import Progress
from shimmylab.results import Branch, SpecialPoint, mark_located

if TYPE_CHECKING:
    from shimmylab.model.base import Model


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
    from shimmylab.numerics.continuation.hopf_extremum import HopfExtremumProblem

    model = model or default_model()
    gear = gear or default_gear(model)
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
    fast = c.fast  # the compiled kernels (single points)
    system = compiled_system(c.kernel_module)  # the Hopf system, compiled
    ab = HopfCurveProblem(fast.rhs, fast.jac, fast.jac_p, fast.d2, fast.jac_xp, p, (i1, i2), n,
                          (mu_scale(p1), mu_scale(p2)), system=system)
    ac = HopfCurveProblem(fast.rhs, fast.jac, fast.jac_p, fast.d2, fast.jac_xp, p, (i1, i3), n,
                          (mu_scale(p1), mu_scale(parameter)), system=system)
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
