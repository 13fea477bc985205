"""Curves of orbit bifurcations born at codimension-two points of the Hopf curves.

The fold-of-cycles (or grazing) curve born at a degenerate Hopf point
(:func:`fold_curve_from_dh`) and the torus curves born at a double-Hopf point
(:func:`torus_curves_from_hh`), each started from the orbit branch born at a Hopf point
of the curve near the codimension-two point (:func:`local_orbit_branch`).
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

from shimmylab.analyses.one_param import mu_scale, orbit_branch
from shimmylab.analyses.simulation import default_model
from shimmylab.analyses.two_param.cycles import cycle_curve, torus_curve
from shimmylab.analyses.two_param.grazing import grazing_turn
from shimmylab.analyses.two_param.hopf import codim2_points, hopf_seed
from shimmylab.analyses.two_param.plane import curve_distance, curve_window
from shimmylab.errors import InputError
from shimmylab.model.params import Gear, default_gear
from shimmylab.progress import Progress
from shimmylab.results import Branch, SpecialPoint

if TYPE_CHECKING:
    from shimmylab.model.base import Model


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
    model = model or default_model()
    gear = gear or default_gear(model)
    if curve is None or curve.kind != "hopf":
        raise InputError("curve", type(curve).__name__, "a Hopf curve from hopf_curve()")
    dh = curve.special(label)
    p1, p2 = (str(x) for x in curve.attrs["params"])  # type: ignore[attr-defined]
    hopf = hopf_seed(curve, dh.index, offset)
    if hopf is None:
        raise InputError("offset", offset, "a distance along the curve that stays on its "
                         "subcritical part")
    window = curve_window((p1, p2), bounds)
    branch = local_orbit_branch(model, gear, curve, hopf, window, stop_at_fold=True)
    folds = branch.of_kind("SL")
    if not folds:
        raise InputError("label", label, "a DH point whose subcritical orbit branch folds "
                         f"near the Hopf curve (within the window of {p1})")
    sl = min(folds, key=lambda f: abs(f.values[p1] - hopf.values[p1]))
    condition = "grazing" if grazing_turn(model, branch, sl, p1) else "fold"
    # a grazing curve does not end at DH: its orbits keep the size of the surface's offset
    out = cycle_curve(model, gear, branch, sl.label, (p1, p2), condition=condition,
                      bounds=bounds, ends=[dh] if condition == "fold" else None,
                      on_progress=on_progress)
    out.attrs["from"] = label
    return out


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
    model = model or default_model()
    gear = gear or default_gear(model)
    if hh is None or hh.kind != "HH" or not curves:
        raise InputError("hh", getattr(hh, "label", hh), "a double-Hopf point of the curves")
    p1, p2 = (str(x) for x in curves[0].attrs["params"])  # type: ignore[attr-defined]
    window = curve_window((p1, p2), bounds)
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
            hopf = hopf_seed(curve, here[0].index, offset, side)
            if hopf is None:
                continue
            branch = local_orbit_branch(model, gear, curve, hopf, window, parameter=free)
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


def local_orbit_branch(model: Model, gear: Gear, curve: Branch, hopf: SpecialPoint,
                       window: dict[str, tuple[float, float]], reach: float = 0.1,
                       parameter: str | None = None, stop_at_fold: bool = False) -> Branch:
    """The orbit branch born at ``hopf`` in ``parameter`` (default the curve's first), within
    ``reach`` of the window's width around the Hopf point (up to its first fold of cycles
    if ``stop_at_fold``)."""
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
