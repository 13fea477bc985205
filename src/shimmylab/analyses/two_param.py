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

from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.one_param import (
    Progress,
    _check_parameter,
    _check_range,
    _label,
    join_branches,
    mu_scale,
)
from shimmylab.model.params import Gear, preset
from shimmylab.numerics.continuation.core import Continuation, Point, Settings, Stop
from shimmylab.numerics.continuation.hopf_curve import HopfCurveProblem, remaining_tests
from shimmylab.results import Branch, SpecialPoint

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
    progress: Progress | None = None,
    counts: dict[str, int] | None = None,
    fixed: dict[str, float] | None = None,
) -> Branch:
    """Continue a Hopf point of straight rolling in two parameters.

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
        ``frequency_Hz``, ``l1``, ``mode_code`` (index into ``attrs["modes"]``); special
        points HH, DH, ZH, BT and the extremes ``<p1>min``, ``<p1>max``.
    """
    from shimmylab.analyses.stability import LinearHopf

    model = model or _default_model()
    gear = gear or preset("thota2009")
    p1, p2 = params
    for name in params:
        _check_parameter(model, name)
    window = {**DEFAULT_WINDOW, **(bounds or {})}
    for name in params:
        window.setdefault(name, (-np.inf, np.inf))
        if np.all(np.isfinite(window[name])):
            _check_range(name, *window[name])
    if isinstance(start, LinearHopf):
        values = {"V": start.V, "Fz": start.Fz}
        omega0 = start.omega
    elif isinstance(start, SpecialPoint) and start.kind == "H":
        values = dict(start.values)
        omega0 = float(start.data["omega_rad_s"])
    else:
        from shimmylab.errors import InputError

        raise InputError("start", type(start).__name__, "a Hopf SpecialPoint or LinearHopf")
    over = dict(fixed or {})
    over.update({k: v for k, v in values.items() if k not in ("V", "Fz")})
    p = model.param_vector(gear, values["V"], values["Fz"], **over)
    c = model.compiled()
    n = model.n_states
    i1, i2 = model.param_index(p1), model.param_index(p2)
    x0 = np.zeros(n)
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
    modes_seen: list[str] = []

    def observe(u: np.ndarray, t: np.ndarray) -> dict[str, Any]:
        from shimmylab.analyses.stability import _order_modes
        from shimmylab.numerics.normal_forms import lyapunov_at

        x, _, _, om, m1, m2 = prob.split(u)
        pp = prob.params(m1, m2)
        lam_all, v = np.linalg.eig(c.jac(x, pp))
        named = _order_modes(model, lam_all, v, pp)
        jc = int(np.argmin(np.abs(named.eigenvalues - 1j * om)))
        mode = named.labels[named.codes[jc]].rstrip("*")
        if mode not in modes_seen:
            modes_seen.append(mode)
        nf = lyapunov_at(model, pp, x, om)
        tests = remaining_tests(lam_all, om)
        tests["gh"] = nf.l1
        tests["extreme"] = float(t[3 * n + 1])
        return {"tests": tests, "p": pp, "omega": om, "mu": (m1, m2), "l1": nf.l1,
                "mode": mode, "eigenvalues": lam_all}

    def make_until() -> Any:
        state: dict[str, Any] = {}

        def until(point: Point) -> str | None:
            m1, m2 = point.data["mu"]
            lo, hi = window[p1]
            if not lo <= m1 <= hi:
                return f"{p1} left its window [{lo:g}, {hi:g}]"
            first = state.setdefault("first", point.data["mu"])
            prev = state.get("prev", point.data["mu"])
            state["prev"] = point.data["mu"]
            state["travel"] = state.get("travel", 0.0) + point.ds
            if state["travel"] > 5 * run_settings.ds_max:
                # back at the start: the segment from prev to here passes the first point
                a = np.array([(prev[0] - first[0]) / mu_scale(p1),
                              (prev[1] - first[1]) / mu_scale(p2)])
                b = np.array([(m1 - first[0]) / mu_scale(p1), (m2 - first[1]) / mu_scale(p2)])
                if a @ b < 0 and np.linalg.norm(a - b) < 2.5 * run_settings.ds_max:
                    return "the curve closed on itself (an isola)"
            return None

        return until

    counts = {} if counts is None else counts
    runs = []
    for sign in (1, -1):
        direction = np.zeros(u0.size)
        direction[-1] = sign
        run = Continuation(prob, u0.copy(), direction, run_settings, observe,
                           until=make_until())
        pts: list[Point] = []
        for point in run:
            pts.append(point)
            if progress is not None:
                progress(point)
        runs.append((run, pts))
        if "closed" in run.reason or run.stop is Stop.CLOSED_LOOP:
            break
        prob.start(x0, float(w[k].imag), vecs[:, k], p[i1], p[i2])  # reset normalisation
    branches = [_curve_result(model, gear, params, pts, run, modes_seen, counts)
                for run, pts in runs]
    curve = branches[0] if len(branches) == 1 else join_branches(branches[1], branches[0])
    curve.attrs["closed"] = "closed" in runs[0][0].reason or runs[0][0].stop is Stop.CLOSED_LOOP
    curve.attrs["modes"] = modes_seen
    curve.attrs["mode"] = _dominant(curve, modes_seen)
    return curve


def _dominant(curve: Branch, modes: list[str]) -> str:
    codes = np.asarray(curve["mode_code"], dtype=int)
    return modes[int(np.bincount(codes, minlength=len(modes)).argmax())] if codes.size else ""


def _curve_result(model: Model, gear: Gear, params: tuple[str, str], pts: list[Point],
                  run: Continuation, modes: list[str], counts: dict[str, int]) -> Branch:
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
            specials.append(SpecialPoint("HH", _label("HH", None, counts), i, values,
                                         2 * np.pi / om, data={**common,
                                         "omega2_rad_s": float(rest[k].imag),
                                         "frequencies_Hz": [om / (2 * np.pi),
                                                            float(rest[k].imag) / (2 * np.pi)]}))
        elif event == "gh":
            specials.append(SpecialPoint("DH", _label("DH", None, counts), i, values,
                                         2 * np.pi / om, data=common))
        elif event == "zh":
            specials.append(SpecialPoint("ZH", _label("ZH", None, counts), i, values,
                                         2 * np.pi / om, data=common))
        elif event == "bt":
            specials.append(SpecialPoint("BT", _label("BT", None, counts), i, values,
                                         data=common))
        elif event == "extreme":
            m1 = pt.data["mu"][0]
            nb = [pts[j].data["mu"][0] for j in (i - 1, i + 1) if 0 <= j < len(pts)]
            kind = f"{p1}max" if all(m1 >= x for x in nb) else f"{p1}min"
            specials.append(SpecialPoint("EX", _label(kind, None, counts), i, values,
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
    return Branch("hopf", model.name, gear.name, p2, cols, specials, run.stop.value,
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
    progress: Progress | None = None,
    fixed: dict[str, float] | None = None,
) -> list[Branch]:
    """Every Hopf curve of straight rolling crossing the window of ``params``.

    Seeds are the Hopf points of equilibrium branches in the first parameter at ``levels``
    values of the second; each seed not already on a computed curve starts a new curve.
    Labels of the codimension-two points are numbered across all curves.
    """
    from shimmylab.analyses.one_param import equilibrium_branch

    model = model or _default_model()
    gear = gear or preset("thota2009")
    p1, p2 = params
    window = {**DEFAULT_WINDOW, **(bounds or {})}
    lo1, hi1 = window[p1]
    lo2, hi2 = window[p2]
    counts: dict[str, int] = {}
    curves: list[Branch] = []
    s1, s2 = mu_scale(p1), mu_scale(p2)
    for level in np.linspace(lo2, hi2, levels + 2)[1:-1]:
        fx = dict(fixed or {})
        kw: dict[str, Any] = {}
        if p2 in ("V", "Fz"):
            kw[p2] = float(level)
        else:
            fx[p2] = float(level)
        eq = equilibrium_branch(model, gear, p1, lo1, hi1, fixed=fx, **kw)
        for h in eq.of_kind("H"):
            a, b = h.values[p1] / s1, h.values[p2] / s2
            on_curve = any(
                np.min(np.hypot(c[p1] / s1 - a, c[p2] / s2 - b)) < 0.02 * (hi2 - lo2) / s2
                for c in curves)
            if on_curve:
                continue
            curves.append(hopf_curve(model, gear, h, params, bounds=window, counts=counts,
                                     progress=progress, fixed=fixed))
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
    parameter: str = "phi",
    start: float | None = None,
    stop: float | None = None,
    *,
    progress: Progress | None = None,
) -> Branch:
    """Continue an extremal point of a Hopf curve (e.g. ``Vmin1``/``Vmax1`` of Ht, the
    paper's Hmin_t and Hmax_t) in a third parameter, from ``start`` to ``stop`` (default
    φ from 0° to 10°; the curve's own value must lie in the range).

    Returns
    -------
    Branch
        ``kind="hopf_extremum"``, columns ``<parameter>``, ``V``, ``Fz``, ``omega_rad_s``.
    """
    from dataclasses import replace

    from shimmylab.numerics.continuation.hopf_extremum import HopfExtremumProblem

    model = model or _default_model()
    gear = gear or preset("thota2009")
    if curve is None or curve.kind != "hopf":
        from shimmylab.errors import InputError

        raise InputError("curve", type(curve).__name__, "a Hopf curve from hopf_curve()")
    _check_parameter(model, parameter)
    sp = curve.special(label)
    p1, p2 = (str(x) for x in curve.attrs["params"])  # type: ignore[attr-defined]
    lo, hi = (0.0, np.radians(10.0)) if start is None or stop is None else (start, stop)
    _check_range(parameter, lo, hi)
    p = model.param_vector(gear, sp.values["V"], sp.values["Fz"])
    here = float(p[model.param_index(parameter)])
    c = model.compiled()
    n = model.n_states
    i1, i2, i3 = (model.param_index(x) for x in (p1, p2, parameter))
    ab = HopfCurveProblem(c.rhs, c.jac, c.jac_p, c.d2, c.jac_xp, p, (i1, i2), n,
                          (mu_scale(p1), mu_scale(p2)))
    ac = HopfCurveProblem(c.rhs, c.jac, c.jac_p, c.d2, c.jac_xp, p, (i1, i3), n,
                          (mu_scale(p1), mu_scale(parameter)))
    w, vecs = np.linalg.eig(c.jac(np.zeros(n), p))
    k = int(np.argmin(np.abs(w - 1j * sp.data["omega_rad_s"])))
    u_curve = ab.start(np.zeros(n), float(w[k].imag), vecs[:, k], p[i1], p[i2])
    prob = HopfExtremumProblem(ab, ac, i3, mu_scale(p2))
    u0 = prob.from_curve(u_curve, here)
    span = (hi - lo) / mu_scale(parameter)
    settings = replace(Settings(ds=span / 20, ds_max=span / 2, ds_min=span * 1e-9,
                                max_points=500, newton_tol=1e-9),
                       mu_min=lo, mu_max=hi, mu_scale=mu_scale(parameter))
    m = prob.m

    def observe(u: np.ndarray, t: np.ndarray) -> dict[str, Any]:
        return {"V": float(u[m + 1]), "Fz": float(u[m]), "omega": float(u[3 * n]),
                "mu": float(u[-1])}

    runs = []
    for sign in (1, -1):
        direction = np.zeros(u0.size)
        direction[-1] = sign
        prob.from_curve(u_curve, here)
        run = Continuation(prob, u0.copy(), direction, settings, observe)
        pts = []
        for point in run:
            pts.append(point)
            if progress is not None:
                progress(point)
        runs.append((run, pts))
    back, fwd = runs[1][1], runs[0][1]
    pts = back[::-1] + fwd[1:]
    cols = {parameter: np.array([q.data["mu"] for q in pts]),
            "V": np.array([q.data["V"] for q in pts]),
            "Fz": np.array([q.data["Fz"] for q in pts]),
            "omega_rad_s": np.array([q.data["omega"] for q in pts])}
    cols["arclength"] = np.concatenate([[0.0], np.cumsum(np.hypot(
        np.diff(cols[parameter]) / mu_scale(parameter), np.diff(cols["V"])))])
    stops = [r.stop.value if r.stop is not None else "" for r, _ in runs]
    message = f"backward: {stops[1]}; forward: {stops[0]}"
    return Branch("hopf_extremum", model.name, gear.name, parameter, cols, [],
                  stops[0], message,
                  {"params": [p1, p2, parameter], "extremum": label})


def fold_of_cycles_curve(
    model: Model | None = None,
    gear: Gear | None = None,
    branch: Branch | None = None,
    label: str = "SL1",
    params: tuple[str, str] = ("V", "Fz"),
    *,
    bounds: dict[str, tuple[float, float]] | None = None,
    ntst: int = 40,
    progress: Progress | None = None,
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

    from shimmylab.analyses.one_param import _orbit_start, _run
    from shimmylab.numerics.periodic.fold_curve import FoldOfCyclesProblem

    model = model or _default_model()
    gear = gear or preset("thota2009")
    if branch is None or branch.kind != "periodic":
        from shimmylab.errors import InputError

        raise InputError("branch", type(branch).__name__, "an orbit branch with SL points")
    p1, p2 = params
    if branch.parameter != p1:
        from shimmylab.errors import InputError

        raise InputError("params", params, f"({branch.parameter}, ...): the branch's own "
                         "parameter first")
    window = {**DEFAULT_WINDOW, **(bounds or {})}
    sp = branch.special(label)
    c = model.compiled()
    n = model.n_states
    i1, i2 = model.param_index(p1), model.param_index(p2)
    # an orbit a few points before the fold: at (and very near) the fold the orbit problem
    # at fixed a is singular; the augmented system's first correction reaches the fold
    near = max(sp.index - 3, 0)
    p, u_per, _, per, mode = _orbit_start(model, gear, c, (branch, near), i1, n, p1, 40.0,
                                          150e3, {}, None, ntst, 4, 1e-3)
    prob = FoldOfCyclesProblem(per, i2, c.d2, c.jac_xp)
    u0 = prob.start(u_per, float(p[i2]))
    span = (window[p2][1] - window[p2][0]) / mu_scale(p2)
    settings = replace(Settings(ds=span / 100, ds_max=span / 20, ds_min=span * 1e-9,
                                max_points=400, newton_tol=1e-8),
                       mu_min=window[p2][0], mu_max=window[p2][1], mu_scale=mu_scale(p2))
    ix = {name: model.index(name) for name in model.state_names}

    def observe(u: np.ndarray, t: np.ndarray) -> dict[str, Any]:
        inner = u[:-1]
        _, _, T, a = per.orbit(inner)
        return {"a": a, "b": float(u[-1]), "T": T, "max_abs": per.norm_max(inner)}

    def until(point: Point) -> str | None:
        lo, hi = window[p1]
        return None if lo <= point.data["a"] <= hi else f"{p1} left its window"

    runs = []
    for sign in (1, -1):
        direction = np.zeros(u0.size)
        direction[-1] = sign
        per_state = (per.mesh.copy(), per.p.copy())
        run = Continuation(prob, u0.copy(), direction, settings, observe, until=until)
        runs.append((run, _run(run, progress, "label")))
        # back to the starting mesh and bordering for the other direction
        per._set_mesh(per_state[0])
        per.p[:] = per_state[1]
        per.set_reference(u_per)
        prob.start(u_per, float(p[i2]))
    pts = runs[1][1][::-1] + runs[0][1][1:]
    cols: dict[str, np.ndarray] = {
        p1: np.array([q.data["a"] for q in pts]),
        p2: np.array([q.data["b"] for q in pts]),
        "period_s": np.array([q.data["T"] for q in pts]),
        "max_abs": np.array([q.data["max_abs"] for q in pts]),
    }
    for name in ("V", "Fz"):
        if name not in cols:
            cols[name] = np.full(len(pts), p[model.param_index(name)])
    if "psi" in ix:
        cols["max_psi_deg"] = np.degrees(cols["max_abs"][:, ix["psi"]])
    if "delta" in ix and "lg" in model.parameters:
        lg = p[model.param_index("lg")]
        cols["max_delta_star_mm"] = 1e3 * lg * np.sin(cols["max_abs"][:, ix["delta"]])
    stops = [r.reason or (r.stop.value if r.stop else "") for r, _ in runs]
    return Branch("sl", model.name, gear.name, p2, cols, [], stops[0],
                  f"backward: {stops[1]}; forward: {stops[0]}",
                  {"params": [p1, p2], "from": label, "mode": mode or "",
                   "start": {"V_m_s": sp.values["V"], "Fz_N": sp.values["Fz"]}})
