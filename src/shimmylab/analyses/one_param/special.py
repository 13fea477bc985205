"""Special points of one-parameter branches: their labels and values, and the change of
stability at them.

The eigenvalues or Floquet multipliers beside the critical ones (the trivial multiplier of
an autonomous orbit removed) decide whether stability changes at a special point, and a
located fold of cycles is kept only where the branch turns back in its parameter.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from shimmylab.kinds import point_label

if TYPE_CHECKING:
    from shimmylab.model.base import Model
    from shimmylab.numerics.continuation.core import Point


def operating_values(model: Model, p: np.ndarray) -> dict[str, float]:
    """The operating values ``{"V": ..., "Fz": ...}`` of the parameter vector ``p``
    (those the model has)."""
    return {name: float(p[model.param_index(name)]) for name in ("V", "Fz")
            if name in model.parameters}


def next_label(kind: str, mode: str | None, counts: dict[str, int]) -> str:
    """The next label of ``kind`` (with the mode's initial, e.g. ``Ht1``) on a result."""
    return point_label(kind if mode is None else f"{kind}{mode[0]}", counts)


def stability_change(before: bool, others_stable: bool) -> str:
    """The change of stability at a special point.

    ``before``: stability of the last regular point before it; ``others_stable``: whether
    every eigenvalue or multiplier other than the critical ones is stable at the point.
    Stability changes there only in that case, in the direction away from ``before``.
    """
    if not others_stable:
        return ""
    return "stable→unstable" if before else "unstable→stable"


def turns_back(points: list[Point], i: int, reach: int = 3) -> bool:
    """Whether the branch reverses in its parameter about the located fold ``i``: over the
    ``reach`` regular points on each side the parameter moves both ways.  A sign change of
    dμ/ds by round-off (e.g. next to a Hopf point, where dμ/ds ~ 0) leaves μ monotonic."""
    regular = [k for k, q in enumerate(points) if q.data.get("event") is None]
    near = [k for k in regular if k < i][-reach:] + [k for k in regular if k > i][:reach]
    if len(near) < 3:
        return True  # too short a branch to contradict the test function
    step = np.diff([points[k].data["mu"] for k in near])
    return bool(np.any(step > 0) and np.any(step < 0))


def previous_regular(points: list[Point], i: int, margin: float = 1e-3) -> Point:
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


def without_nearest(values: np.ndarray, targets: list[complex]) -> np.ndarray:
    """``values`` without the entry nearest to each target (one each)."""
    rest = list(values)
    for z in targets:
        if rest:
            rest.pop(int(np.argmin(np.abs(np.array(rest) - z))))
    return np.array(rest)


def nontrivial_multipliers(mult: np.ndarray) -> np.ndarray:
    """The multipliers without the one closest to 1 (the trivial one of autonomous orbits)."""
    k = int(np.argmin(np.abs(mult - 1.0)))
    return np.delete(mult, k)
