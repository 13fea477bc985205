"""Curves to planar faces: the pixel grid of a map, the polylines the stored curves stand
for, their rasterisation into a barrier mask, the faces it leaves and distances to the curves.

Every curve is drawn into a *barrier* mask (segments sampled at most half a pixel apart,
diagonal steps filled, so that each curve is a 4-connected chain of pixels); the *faces* are
the 4-connected components of the remaining pixels (:func:`scipy.ndimage.label`): a face
cannot leak through a curve.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.model.params import OPERATING_SPECS

DEFAULT_WINDOW: Mapping[str, tuple[float, float]] = MappingProxyType(
    {"V": (0.5, 200.0), "Fz": (10e3, 700e3)})
"""The map's default window: V in m/s, Fz in N."""

DISTANCE_SCALE = MappingProxyType({"V": 1.0, "Fz": 10e3})
"""Units of :func:`distance_to_curves`: 1 m/s of V and 10 kN of Fz count as one."""


@dataclass(frozen=True)
class Grid:
    """Pixel centres of a map.

    Attributes
    ----------
    V
        Pixel centres in V, m/s, increasing, shape (nV,).
    Fz
        Pixel centres in Fz, N, increasing, shape (nFz,).
    """

    V: np.ndarray
    Fz: np.ndarray

    @classmethod
    def of(cls, window: Mapping[str, tuple[float, float]],
           resolution: tuple[int, int]) -> Grid:
        """The grid of ``resolution = (nV, nFz)`` pixel centres spanning ``window``."""
        w = _checked_window(window)
        if (not isinstance(resolution, Sequence) or len(resolution) != 2
                or not all(isinstance(n, int | np.integer) and n >= 8 for n in resolution)):
            raise InputError("resolution", resolution, "two integers (nV, nFz), each >= 8")
        return cls(np.linspace(*w["V"], int(resolution[0])),
                   np.linspace(*w["Fz"], int(resolution[1])))

    @property
    def step(self) -> tuple[float, float]:
        """Pixel size (m/s, N)."""
        return float(self.V[1] - self.V[0]), float(self.Fz[1] - self.Fz[0])

    def to_pixel(self, V: Any, Fz: Any) -> tuple[np.ndarray, np.ndarray]:
        """Fractional pixel coordinates (column along V, row along Fz) of points."""
        dV, dF = self.step
        return ((np.asarray(V, float) - self.V[0]) / dV,
                (np.asarray(Fz, float) - self.Fz[0]) / dF)


def _checked_window(window: Mapping[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
    if not isinstance(window, Mapping) or set(window) != {"V", "Fz"}:
        raise InputError("window", window, "a mapping {'V': (lo, hi), 'Fz': (lo, hi)} in SI")
    out = {}
    for name in ("V", "Fz"):
        pair = window[name]
        if not isinstance(pair, Sequence) or len(pair) != 2:
            raise InputError(f"window[{name!r}]", pair, "a pair (lo, hi) in SI")
        lo, hi = (OPERATING_SPECS[name].check(x) for x in pair)
        if not hi > lo:
            raise InputError(f"window[{name!r}]", pair, "lo < hi")
        out[name] = (lo, hi)
    return out


def _curve_columns(curve: Any) -> tuple[np.ndarray, np.ndarray, Mapping[str, Any]]:
    try:
        V = np.asarray(curve["V"], dtype=float).ravel()
        Fz = np.asarray(curve["Fz"], dtype=float).ravel()
    except (KeyError, TypeError, ValueError):
        raise InputError("curves", type(curve).__name__, "curves with columns 'V' (m/s) and "
                         "'Fz' (N), e.g. Branch objects of hopf_curve()") from None
    if V.shape != Fz.shape:
        raise InputError("curves", f"{V.size} V and {Fz.size} Fz values", "equal lengths")
    attrs = getattr(curve, "attrs", None) or {}
    return V, Fz, attrs


def _ends_at(attrs: Mapping[str, Any]) -> list[tuple[float, float]]:
    """The points of ``attrs["ends_at"]``: (V, Fz) pairs, or mappings with keys ``V`` and
    ``Fz`` (or ``V_m_s`` and ``Fz_N``; other keys such as ``label`` are ignored), SI."""
    raw = attrs.get("ends_at")
    if raw is None:
        return []
    allowed = ("a list of (V m/s, Fz N) points or of mappings with keys 'V' and 'Fz'")
    if isinstance(raw, Mapping) or isinstance(raw, str | bytes) or not isinstance(
            raw, Iterable):
        raise InputError("ends_at", raw, allowed)
    out = []
    for item in raw:
        try:
            if isinstance(item, Mapping):
                v = item["V"] if "V" in item else item["V_m_s"]
                f = item["Fz"] if "Fz" in item else item["Fz_N"]
                pair = (float(v), float(f))
            else:
                a, b = item
                pair = (float(a), float(b))
        except (KeyError, TypeError, ValueError):
            raise InputError("ends_at", item, allowed) from None
        if not all(np.isfinite(pair)):
            raise InputError("ends_at", item, "finite (V m/s, Fz N) points")
        out.append(pair)
    return out


def _scaled_gap(a: np.ndarray, b: tuple[float, float]) -> float:
    """Distance of two (V, Fz) points in the units of :data:`DISTANCE_SCALE`."""
    return float(np.hypot((a[0] - b[0]) / DISTANCE_SCALE["V"],
                          (a[1] - b[1]) / DISTANCE_SCALE["Fz"]))


def curve_polylines(curves: Iterable[Any]) -> list[np.ndarray]:
    """The polylines (V m/s, Fz N) the curves stand for, as arrays of shape (K, 2).

    A curve with ``attrs["closed"]`` is closed by a segment from its last point to its
    first.  A curve with ``attrs["ends_at"]`` (a list of (V, Fz) points, or of mappings
    with keys ``V`` and ``Fz`` such as ``{"label": "HH1", "V": ..., "Fz": ...}``, e.g. the
    double-Hopf points where a torus curve is born) is extended by a straight segment from
    the nearer of its two ends to each point (two points: one to each end, whichever
    pairing is shorter in the units of :data:`DISTANCE_SCALE`) that it does not already
    end on.  Non-finite points split a curve.
    """
    out: list[np.ndarray] = []
    for curve in curves:
        V, Fz, attrs = _curve_columns(curve)
        pts = np.column_stack([V, Fz])
        finite = np.all(np.isfinite(pts), axis=1)
        if not finite.any():
            continue
        first, last = pts[finite][0], pts[finite][-1]
        ends = _ends_at(attrs)
        head: list[np.ndarray] = []
        tail: list[np.ndarray] = []
        if len(ends) == 2:
            straight = _scaled_gap(first, ends[0]) + _scaled_gap(last, ends[1])
            crossed = _scaled_gap(first, ends[1]) + _scaled_gap(last, ends[0])
            a, b = ends if straight <= crossed else ends[::-1]
            head, tail = [np.array(a)], [np.array(b)]
        else:
            for e in ends:
                near_first = _scaled_gap(first, e) <= _scaled_gap(last, e)
                (head if near_first else tail).append(np.array(e))
        # a curve computed to its end point needs no segment to it
        head = [e for e in head if _scaled_gap(first, (e[0], e[1])) > 0.0]
        tail = [e for e in tail if _scaled_gap(last, (e[0], e[1])) > 0.0]
        if attrs.get("closed"):
            tail.append(first)
        full = np.vstack(head[::-1] + [pts] + tail) if head or tail else pts
        ok = np.all(np.isfinite(full), axis=1)
        breaks = np.nonzero(~ok)[0]
        for piece in np.split(full, breaks):
            piece = piece[np.all(np.isfinite(piece), axis=1)]
            if piece.shape[0] >= 1:
                out.append(piece)
    return out


def _clip_segments(a: np.ndarray, b: np.ndarray, lo: np.ndarray,
                   hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Liang–Barsky clipping of segments a→b (S, 2) to the box [lo, hi]: clipped ends and
    a mask of the segments that meet the box."""
    d = b - a
    t0 = np.zeros(a.shape[0])
    t1 = np.ones(a.shape[0])
    keep = np.ones(a.shape[0], dtype=bool)
    for k in range(2):
        flat = d[:, k] == 0
        keep &= ~flat | ((a[:, k] >= lo[k]) & (a[:, k] <= hi[k]))
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (lo[k] - a[:, k]) / d[:, k]
            tb = (hi[k] - a[:, k]) / d[:, k]
        t0 = np.where(flat, t0, np.maximum(t0, np.minimum(ta, tb)))
        t1 = np.where(flat, t1, np.minimum(t1, np.maximum(ta, tb)))
    keep &= t0 <= t1
    return a + t0[:, None] * d, a + t1[:, None] * d, keep


def _snap_to_edges(p: np.ndarray, shape: tuple[int, int], snap: float) -> np.ndarray:
    """Extend an open polyline (pixel coordinates) whose end lies within ``snap`` pixels of
    the window's edge to that edge (a curve computed to a slightly smaller window)."""
    if snap <= 0 or p.shape[0] < 2 or np.allclose(p[0], p[-1]):
        return p
    nx, ny = shape[1], shape[0]
    ends = []
    for q in (p[0], p[-1]):
        gaps = np.array([q[0], nx - 1 - q[0], q[1], ny - 1 - q[1]])
        k = int(np.argmin(gaps))
        if 0 < gaps[k] < snap and np.all(gaps > -0.5):
            e = q.copy()
            e[k // 2] = 0.0 if k % 2 == 0 else (nx - 1 if k < 2 else ny - 1)
            ends.append(e)
        else:
            ends.append(None)
    parts = ([ends[0][None]] if ends[0] is not None else []) + [p] + (
        [ends[1][None]] if ends[1] is not None else [])
    return np.vstack(parts)


def rasterize(curves: Iterable[Any], grid: Grid, snap: float = 1.5) -> np.ndarray:
    """The barrier mask of the curves on ``grid``, shape (nFz, nV).

    Each segment of each polyline of :func:`curve_polylines`, clipped to the window, is
    sampled at most half a pixel apart in each direction, so consecutive samples fall on
    the same or neighbouring pixels; where two consecutive pixels touch only at a corner,
    of the two pixels that share a side with both the one nearer the midpoint of the two
    samples is added.  Each curve is thus a 4-connected
    chain of pixels, which no 4-connected path of other pixels can cross.  Open ends within
    ``snap`` pixels of the window's edge are extended to it.
    """
    shape = (grid.Fz.size, grid.V.size)
    barrier = np.zeros(shape, dtype=bool)
    lo = np.array([-0.5, -0.5])
    hi = np.array([shape[1] - 0.5, shape[0] - 0.5])
    for line in curve_polylines(curves):
        x, y = grid.to_pixel(line[:, 0], line[:, 1])
        p = _snap_to_edges(np.column_stack([x, y]), shape, snap)
        if p.shape[0] == 1:
            p = np.vstack([p, p])
        a, b, keep = _clip_segments(p[:-1], p[1:], lo, hi)
        a, b = a[keep], b[keep]
        if a.shape[0] == 0:
            continue
        d = b - a
        n = np.maximum(1, np.ceil(np.abs(d).max(axis=1) / 0.5)).astype(int) + 1
        seg = np.repeat(np.arange(a.shape[0]), n)
        start = np.repeat(np.cumsum(n) - n, n)
        t = (np.arange(n.sum()) - start) / np.repeat(n - 1, n)
        s = a[seg] + t[:, None] * d[seg]
        ij = np.floor(s + 0.5).astype(int)
        ij[:, 0] = np.clip(ij[:, 0], 0, shape[1] - 1)
        ij[:, 1] = np.clip(ij[:, 1], 0, shape[0] - 1)
        barrier[ij[:, 1], ij[:, 0]] = True
        # corner-only steps inside a segment: add a side neighbour of both
        same = seg[1:] == seg[:-1]
        step = ij[1:] - ij[:-1]
        diag = same & (np.abs(step[:, 0]) == 1) & (np.abs(step[:, 1]) == 1)
        if diag.any():
            k = np.nonzero(diag)[0]
            mid = 0.5 * (s[k] + s[k + 1])
            c1 = np.column_stack([ij[k + 1, 0], ij[k, 1]])
            c2 = np.column_stack([ij[k, 0], ij[k + 1, 1]])
            pick1 = np.sum((c1 - mid) ** 2, axis=1) <= np.sum((c2 - mid) ** 2, axis=1)
            c = np.where(pick1[:, None], c1, c2)
            barrier[c[:, 1], c[:, 0]] = True
    return barrier


@dataclass(frozen=True)
class Faces:
    """The faces of a set of curves on a grid.

    Attributes
    ----------
    grid
        The pixel centres.
    barrier
        Pixels on a curve, shape (nFz, nV).
    labels
        Face number of each pixel (1 … count), 0 on the barrier, shape (nFz, nV).
    count
        Number of faces.
    """

    grid: Grid
    barrier: np.ndarray
    labels: np.ndarray
    count: int

    def sizes(self) -> np.ndarray:
        """Pixels per face, index 0 the barrier."""
        return np.bincount(self.labels.ravel(), minlength=self.count + 1)

    def face_at(self, V: float, Fz: float) -> int:
        """The face of the pixel nearest (V, Fz) (0 on the barrier)."""
        x, y = self.grid.to_pixel(V, Fz)
        i = int(np.clip(np.floor(x + 0.5), 0, self.grid.V.size - 1))
        j = int(np.clip(np.floor(y + 0.5), 0, self.grid.Fz.size - 1))
        return int(self.labels[j, i])


def faces(curves: Iterable[Any], *, window: Mapping[str, tuple[float, float]] = DEFAULT_WINDOW,
          resolution: tuple[int, int] = (400, 350), snap: float = 1.5) -> Faces:
    """Rasterise ``curves`` (see :func:`rasterize`) and label the faces: the 4-connected
    components of the pixels off the curves.

    Parameters
    ----------
    curves
        Objects with columns ``"V"`` (m/s) and ``"Fz"`` (N) and optional ``attrs`` with
        ``closed`` and ``ends_at`` (see :func:`curve_polylines`), e.g. Branch objects.
    window
        ``{"V": (lo, hi), "Fz": (lo, hi)}``, m/s and N.
    resolution
        Pixels (nV, nFz).
    snap
        Open ends this close to the window's edge (pixels) are extended to it.
    """
    from scipy import ndimage

    grid = Grid.of(window, resolution)
    barrier = rasterize(curves, grid, snap)
    labels, count = ndimage.label(~barrier, structure=ndimage.generate_binary_structure(2, 1))
    return Faces(grid, barrier, labels.astype(np.int32), int(count))


def distance_to_curves(curves: Iterable[Any], V: Any, Fz: Any) -> Any:
    """Distance of points to the nearest curve, in scaled units.

    Euclidean distance in the plane of V / (1 m/s) and Fz / (10 kN) to the polylines of
    :func:`curve_polylines` (closing segments and ``ends_at`` extensions included).  Both
    units are about the resolution at which an operating point is known in practice —
    speeds are set and quoted to about 1 m/s (2 kn), and the load on the nose gear changes
    by about 10 kN (one tonne) with fuel, payload and centre of gravity — and they make the
    window of 0.5–200 m/s by 10–700 kN about 200 by 70 units, so a unit is 2 pixels in V
    and 5 in Fz on the default grid.  The choice is a convention for telling how close a
    point is to a boundary, not a physical metric.

    Parameters
    ----------
    curves
        As for :func:`faces`.
    V, Fz
        Points, m/s and N (scalars or arrays of one shape).

    Returns
    -------
    float or numpy.ndarray
        Distance (scaled units); ``inf`` if there are no curves.
    """
    Va = np.asarray(V, dtype=float)
    Fa = np.asarray(Fz, dtype=float)
    if Va.shape != Fa.shape or not (np.all(np.isfinite(Va)) and np.all(np.isfinite(Fa))):
        raise InputError("V, Fz", (V, Fz), "finite values of one shape (m/s, N)")
    scale = np.array([DISTANCE_SCALE["V"], DISTANCE_SCALE["Fz"]])
    pts = np.column_stack([Va.ravel(), Fa.ravel()]) / scale
    best = np.full(pts.shape[0], np.inf)
    for line in curve_polylines(curves):
        q = line / scale
        a, b = (q[:-1], q[1:]) if q.shape[0] > 1 else (q, q)
        d = b - a
        dd = np.maximum(np.sum(d * d, axis=1), 1e-300)
        for k in range(0, pts.shape[0], 256):
            x = pts[k:k + 256, None, :]
            t = np.clip(np.sum((x - a) * d, axis=2) / dd, 0.0, 1.0)
            r = np.sqrt(np.sum((a + t[..., None] * d - x) ** 2, axis=2)).min(axis=1)
            best[k:k + 256] = np.minimum(best[k:k + 256], r)
    return float(best[0]) if Va.ndim == 0 else best.reshape(Va.shape)



def describe_curve(c: Any) -> dict[str, object]:
    """What a map records of one of its curves: kind, mode, number of points, whether it is
    closed and the points it ends at (:func:`curve_polylines`)."""
    attrs = getattr(c, "attrs", None) or {}
    return {"kind": str(getattr(c, "kind", "")), "mode": str(attrs.get("mode", "")),
            "points": int(np.asarray(c["V"]).size), "closed": bool(attrs.get("closed", False)),
            "ends_at": [list(p) for p in _ends_at(attrs)]}
