"""The plane of the two continued parameters: the window of a curve and distances in it.

The default window of V and Fz and the check of a window of any pair
(:func:`curve_window`); the ends of curves of orbit bifurcations at codimension-two points
(:data:`END_RADIUS`, :func:`ends_of`), the distance of a point from a curve in display
units (:func:`curve_distance`), and whether a located extremum of a parameter along a curve
is its maximum (:func:`is_maximum`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shimmylab.analyses.one_param import check_range, mu_scale
from shimmylab.errors import InputError
from shimmylab.results import Branch

DEFAULT_WINDOW = {"V": (0.5, 300.0), "Fz": (1e3, 1.2e6)}


def curve_window(params: tuple[str, str], bounds: dict[str, tuple[float, float]] | None
                 ) -> dict[str, tuple[float, float]]:
    """The window of both parameters: V and Fz have defaults, others must be given."""
    window = {**DEFAULT_WINDOW, **(bounds or {})}
    for name in params:
        if name not in window:
            raise InputError("bounds", sorted(bounds or {}), f"a window (start, stop) for "
                             f"{name}")
        check_range(name, *window[name])
    return window


END_RADIUS = 1.0
"""A curve of orbit bifurcations that comes within this distance (display units: m/s, kN)
of a codimension-two point of the Hopf curves, where its orbit shrinks to zero, ends
there: it is continued towards the point with steps that shrink with the remaining
distance, as far as the corrector converges (the shooting system is singular at zero
amplitude), and the point itself is its last point (``attrs["ends_at"]`` gives its row as
``index``)."""


def ends_of(curve: Branch) -> list[dict[str, Any]]:
    """The codimension-two points a curve ends at (``attrs["ends_at"]``: label and
    coordinates)."""
    ends = curve.attrs.get("ends_at", [])
    return list(ends) if isinstance(ends, list) else []


def curve_distance(curve: Branch, values: dict[str, float]) -> float:
    """Distance of a point (``values`` of at least the curve's two parameters) from the
    curve (its polyline, extended to the points of ``attrs["ends_at"]`` it does not already
    end on), in display units."""
    p1, p2 = (str(x) for x in curve.attrs["params"])  # type: ignore[attr-defined]
    a, b = values[p1], values[p2]
    xs, ys = curve[p1] / mu_scale(p1), curve[p2] / mu_scale(p2)
    for end in ends_of(curve):
        e = np.array([end[p1] / mu_scale(p1), end[p2] / mu_scale(p2)])
        first = np.hypot(xs[0] - e[0], ys[0] - e[1])
        last = np.hypot(xs[-1] - e[0], ys[-1] - e[1])
        if min(first, last) == 0.0:  # the curve ends on the point
            continue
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


def is_maximum(values: list[float], i: int) -> bool:
    """Whether row ``i`` of a curve is a maximum of ``values`` (a parameter along the curve,
    located where its rate is zero): above the mean of its two neighbours.  (Not "above
    both": a regular point can lie within rounding of the located extremum.)"""
    nb = [values[j] for j in (i - 1, i + 1) if 0 <= j < len(values)]
    return not nb or values[i] >= sum(nb) / len(nb)
