"""Grazing of a switching surface by a periodic orbit.

Where an orbit of a nonsmooth model touches a switching surface (:func:`grazed_surface`,
within :data:`GRAZING_TOL`), its branch may turn with no Floquet multiplier at 1: such a
turning point is a grazing, not a fold of cycles (:func:`grazing_turn`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from shimmylab.analyses.one_param import nontrivial_multipliers
from shimmylab.results import Branch, SpecialPoint

if TYPE_CHECKING:
    from shimmylab.model.base import Model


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


def grazing_turn(model: Model, branch: Branch, sl: SpecialPoint, parameter: str) -> bool:
    """True if the branch turns at ``sl`` as its orbit grazes a switching surface; False
    at a fold of cycles (a second Floquet multiplier 1).

    Where a branch of a nonsmooth model turns as its orbit touches a switching surface (the
    freeplay band's edge), the multipliers jump instead and the fold condition has no
    solution nearby: such a turning point is continued as a grazing curve.  A turning point
    with neither is refused in words rather than left to a failing Newton iteration."""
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
