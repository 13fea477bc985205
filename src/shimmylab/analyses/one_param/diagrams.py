"""Whole one-parameter diagrams (paper Figs. 2, 4).

:func:`diagram` returns the equilibrium branch and every orbit branch that passes through
the window, each once: those born at the Hopf points of the window, those born at Hopf
points outside it (:mod:`~shimmylab.analyses.one_param.windows`), and those that no Hopf
point reaches (:mod:`~shimmylab.analyses.one_param.search`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.one_param.equilibria import equilibrium_branch
from shimmylab.analyses.one_param.inputs import check_mesh, describe, si_key
from shimmylab.analyses.one_param.orbits import orbit_branch
from shimmylab.analyses.one_param.search import attractor_branches, isolated_branches
from shimmylab.analyses.one_param.windows import search_range, window_parts
from shimmylab.analyses.simulation import default_model
from shimmylab.errors import InputError
from shimmylab.model.params import Gear, default_gear
from shimmylab.progress import Progress
from shimmylab.results import Branch, SpecialPoint

if TYPE_CHECKING:
    from shimmylab.model.base import Model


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
    model = model or default_model()
    gear = gear or default_gear(model)
    check_mesh(ntst, ncol)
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
                parts = (window_parts(model, gear, f, lo, hi, branches[1:], counts, kw,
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
        born = f"the {mode} Hopf point at {describe(parameter, h.values[parameter])}"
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
                         f"{describe(parameter, end)}: {full.message}; any part of it in "
                         f"the window beyond that point is missing")
        for part in window_parts(model, gear, full, lo, hi, branches[1:] + out, counts, kw,
                                 notes):
            part.attrs["born_outside"] = {"parameter": parameter,
                                          si_key(parameter): float(h.values[parameter]),
                                          "mode": mode or "",
                                          "frequency_Hz": float(h.frequency_Hz)}
            part.attrs["notes"] = [f"part of the orbit branch born at {born}, outside the "
                                   f"window (followed over [{scan[0]:.6g}, {scan[1]:.6g}])"]
            out.append(part)
    return out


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
