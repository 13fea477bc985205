"""Curves of Hopf points of straight rolling in two parameters (paper Fig. 3).

:func:`hopf_curve` follows a Hopf point in two parameters (any pair, by default V and Fz)
with the extended system of :mod:`shimmylab.numerics.continuation.hopf_curve`, names the
curve once by its mode, and labels on it double-Hopf points (HH, with the second pair's
frequency), degenerate (Bautin) Hopf points where the first Lyapunov coefficient changes
sign (DH), zero-Hopf (ZH) and Bogdanov–Takens (BT) points, and the extremal points of the
curve in the first parameter (``Vmin``/``Vmax``: the leftmost and rightmost points of the
Ht isola, Fig. 6b).  Closed curves (isolas) are recognised and closed.
:func:`hopf_curves` finds every curve crossing a window, :func:`codim2_points` their
codimension-two points, and :func:`hopf_seed` a Hopf point on a curve to start orbits from.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.linalg.lapack import dgeev

from shimmylab.analyses.one_param import (
    check_parameter,
    check_range,
    equilibrium_branch,
    join_branches,
    mu_scale,
    next_label,
)
from shimmylab.analyses.simulation import default_model
from shimmylab.analyses.two_param.plane import DEFAULT_WINDOW, is_maximum
from shimmylab.errors import InputError
from shimmylab.kinds import BranchKind, PointKind
from shimmylab.model.params import Gear, default_gear
from shimmylab.numerics.continuation.core import Point, Settings
from shimmylab.numerics.continuation.follow import Half, follow
from shimmylab.numerics.continuation.hopf_curve import HopfCurveProblem, compiled_system
from shimmylab.progress import Progress
from shimmylab.results import Branch, SpecialPoint, mark_located

if TYPE_CHECKING:
    from shimmylab.model.base import Model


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
        DH, ZH, BT and the extremes in either parameter, ``<p1>min``, ``<p1>max``,
        ``<p2>min``, ``<p2>max`` (e.g. ``Vmin1``, ``Fzmax1``).
    """
    from shimmylab.analyses.stability import LinearHopf

    model = model or default_model()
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
    fast = c.fast  # the compiled kernels (single points)
    system = compiled_system(c.kernel_module)  # the extended system, compiled
    prob = HopfCurveProblem(fast.rhs, fast.jac, fast.jac_p, fast.d2, fast.jac_xp, p, (i1, i2), n,
                            (mu_scale(p1), mu_scale(p2)), system=system)
    u0 = prob.start(x0, float(w[k].imag), vecs[:, k], p[i1], p[i2])
    span = (window[p2][1] - window[p2][0]) / mu_scale(p2)
    base = settings or Settings(ds=span / 200, ds_max=span / 40, ds_min=span * 1e-10,
                                max_points=3000, newton_tol=1e-9)
    run_settings = replace(base, mu_min=window[p2][0], mu_max=window[p2][1],
                           mu_scale=mu_scale(p2))
    part = prob.layout()["parameters"]

    jac = np.empty((n, n))

    def observe(u: np.ndarray, t: np.ndarray) -> dict[str, Any]:
        x, _, _, om, m1, m2 = prob.split(u)
        pp = prob.params(m1, m2)
        system.state_jacobian(x, pp, jac)
        wr, wi, _, vr, info = dgeev(jac, compute_vl=0)  # (numpy.linalg.eig's LAPACK call)
        if info != 0:
            raise np.linalg.LinAlgError("eigenvalues did not converge")
        lam_all, v = np.empty(n, dtype=complex), np.empty((n, n), dtype=complex)
        # the eigenvalue nearest iω, l1 there (lyapunov_at's) and the tests of remaining_tests
        jc, l1, hh, zh = system.point(x, pp, om, wr, wi, vr, lam_all, v)
        rates = t[part]  # d(p1, p2)/ds: zero at an extremum
        tests = {"hh": hh, "zh": zh, "bt": om, "gh": l1, "extreme": float(rates[0]),
                 "extreme2": float(rates[1])}
        return {"tests": tests, "p": pp, "omega": om, "mu": (m1, m2), "l1": l1, "x": x.copy(),
                "eigenvalues": lam_all, "vectors": v, "critical": jc}

    def until(point: Point) -> str | None:
        lo, hi = window[p1]
        m1 = point.data["mu"][0]
        return None if lo <= m1 <= hi else f"{p1} left its window [{lo:g}, {hi:g}]"

    counts = {} if counts is None else counts
    done = follow(prob, u0, run_settings, observe, until=until, closed_in_parameters=True,
                  on_progress=on_progress, what=p2)
    runs = [(half, half.points) for half in done.halves]
    _name_points(model, [pt for _, pts in runs for pt in pts])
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


def _name_points(model: Model, points: list[Point]) -> None:
    """``data["name_here"]`` of each point: :func:`~shimmylab.analyses.stability.point_name`
    of its critical eigenvalue (all points at once)."""
    from shimmylab.analyses.stability import point_names

    todo = list({id(pt): pt for pt in points if "name_here" not in pt.data}.values())
    names = point_names(model, [pt.data["eigenvalues"] for pt in todo],
                        [pt.data.pop("vectors") for pt in todo],
                        [pt.data["p"] for pt in todo], [pt.data["critical"] for pt in todo])
    for pt, name in zip(todo, names, strict=True):
        pt.data["name_here"] = name
        del pt.data["critical"]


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
        elif event in ("extreme", "extreme2"):
            which = 0 if event == "extreme" else 1
            along = [float(q.data["mu"][which]) for q in pts]
            kind = f"{params[which]}{'max' if is_maximum(along, i) else 'min'}"
            specials.append(SpecialPoint(PointKind.EX, next_label(kind, None, counts), i, values,
                                         2 * np.pi / om,
                                         data={**common, "parameter": params[which]}))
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
    model = model or default_model()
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


def hopf_seed(curve: Branch, index: int, offset: float, side: int | None = None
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
