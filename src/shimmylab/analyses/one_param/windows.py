"""Orbit branches within a window of the continued parameter.

The range searched beyond a window for Hopf points whose branches pass through it
(:func:`search_range`); the passages of a longer branch through the window, each continued
afresh within it (:func:`window_parts`); and the branch through one start, followed into
the window from outside (:func:`window_orbits`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.one_param.branches import join_branches, on_known
from shimmylab.analyses.one_param.inputs import check_range, describe, mu_scale, parameter_spec
from shimmylab.analyses.one_param.orbits import orbit_branch
from shimmylab.analyses.one_param.starts import start_value
from shimmylab.analyses.simulation import default_model
from shimmylab.errors import InputError
from shimmylab.model.params import Gear, default_gear
from shimmylab.numerics.continuation.core import Settings
from shimmylab.progress import Progress
from shimmylab.results import Branch, SpecialPoint

if TYPE_CHECKING:
    from shimmylab.model.base import Model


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
    model = model or default_model()
    gear = gear or default_gear(model)
    lo, hi = check_range(parameter, lower, upper)
    lo, hi = min(lo, hi), max(lo, hi)
    kw: dict[str, Any] = {"V": V, "Fz": Fz, "ntst": ntst, "ncol": ncol, "on_progress": on_progress,
                          "fixed": fixed}
    counts = {} if counts is None else counts
    here = start_value(start, model, parameter, V, Fz, dict(fixed or {}))
    hopf = isinstance(start, SpecialPoint)
    if lo <= here <= hi:
        if hopf:
            return [orbit_branch(model, gear, start, parameter, lower=lo, upper=hi,
                                 mode=mode, counts=counts, **kw)], []
        return [both_ways(model, gear, start, parameter, lo, hi, mode=mode, counts=counts,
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
                               f"({describe(parameter, here)}, outside the window), followed "
                               f"from it into the window"]
    if parts:
        return parts, []
    reach = ", ".join(f"[{r[parameter].min():.6g}, {r[parameter].max():.6g}] ({r.message})"
                      for r in runs)
    return [], [f"the orbit branch through the start point ({describe(parameter, here)}) "
                f"does not reach {parameter} in [{lo:.6g}, {hi:.6g}]: followed from it, it "
                f"spans {parameter} in {reach}"]


def search_range(parameter: str, lower: float, upper: float) -> tuple[float, float] | None:
    """The range of ``parameter`` searched for the Hopf points whose orbit branches pass
    through the window ``[lower, upper]``: the window joined with the paper's range (V in
    [0.5, 180] m/s, Fz in [1, 1000] kN) or, for a gear parameter, with its allowed range
    where that is bounded (the rake angle: [0°, 45°)); None where it is not bounded."""
    base = _SEARCH.get(parameter)
    spec = parameter_spec(parameter)
    if (base is None and spec is not None and np.isfinite(spec.lower)
            and np.isfinite(spec.upper)):
        inset = 1e-6 * (spec.upper - spec.lower)
        base = (spec.lower + (0.0 if spec.lower_inclusive else inset),
                spec.upper - (0.0 if spec.upper_inclusive else inset))
    if base is None:
        return None
    return min(lower, base[0]), max(upper, base[1])


_SEARCH = {"V": (0.5, 180.0), "Fz": (1e3, 1e6)}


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


def window_parts(model: Model, gear: Gear, full: Branch, lo: float, hi: float,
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
                             f"through the window near {describe(parameter, float(mu[a]))} "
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
    if on_known(src, sorted({rows[0], rows[len(rows) // 2]}), known):
        return None
    j = _regular_row(src, rows)
    return both_ways(model, gear, (src, j), parameter, lo, hi, counts=counts, mode=mode,
                     **kw)


def _regular_row(branch: Branch, rows: list[int]) -> int:
    """The row of ``rows`` nearest their middle that is no special point and no end of the
    branch (the first orbit of a branch from a Hopf point is tiny)."""
    special = {sp.index for sp in branch.special_points}
    mid = rows[len(rows) // 2]
    good = [r for r in rows if r not in special and 0 < r < len(branch) - 1] or rows
    return min(good, key=lambda r: abs(r - mid))


def both_ways(model: Model, gear: Gear, start: Any, parameter: str, lo: float, hi: float,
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
