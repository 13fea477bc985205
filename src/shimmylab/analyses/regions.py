"""Regions of the (V, Fz) plane by the attractors they hold, and their check by simulation.

Two-parameter bifurcation curves — Hopf curves of straight rolling, folds of cycles (SL),
torus curves — divide the operating plane into regions in which the set of stable
attractors does not change.  :func:`region_map` finds these regions on a pixel grid and
names each by its attractors:

1. every curve is drawn into a *barrier* mask (segments sampled at most half a pixel apart,
   diagonal steps filled, so that each curve is a 4-connected chain of pixels);
2. the *faces* are the 4-connected components of the remaining pixels
   (:func:`scipy.ndimage.label`): a face cannot leak through a curve;
3. each face is classified from one-parameter diagrams in V (*rows*): along a row, straight
   rolling is an attractor where the equilibrium branch is stable, torsional or lateral
   shimmy where an orbit branch of that mode is stable (any of the orbits of a branch that
   folds back in V).  A face takes the attractor set its row pixels show (majority vote,
   pixels next to a curve ignored); a face no row crosses gets a row of its own; a face
   whose row pixels disagree is flagged as a *conflict* — a bifurcation curve that should
   bound it is missing — and is split pixel by pixel by the nearest row pixel.

:func:`check_by_simulation` compares the map with what long simulations from several
initial conditions settle into at random operating points.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.simulation import STRAIGHT_ROLLING, UNSETTLED
from shimmylab.errors import InputError
from shimmylab.model.params import OPERATING_SPECS, Gear, default_gear
from shimmylab.results import Branch

if TYPE_CHECKING:
    import xarray as xr

    from shimmylab.model.base import Model

UNRESOLVED = "unresolved"

DEFAULT_WINDOW: Mapping[str, tuple[float, float]] = MappingProxyType(
    {"V": (0.5, 200.0), "Fz": (10e3, 700e3)})
"""The map's default window: V in m/s, Fz in N."""

DISTANCE_SCALE = MappingProxyType({"V": 1.0, "Fz": 10e3})
"""Units of :func:`distance_to_curves`: 1 m/s of V and 10 kN of Fz count as one."""


@dataclass(frozen=True)
class Region:
    """One region code of a map.

    Attributes
    ----------
    code
        Integer stored in the map's ``region`` variable.
    label
        Human-readable name.
    attractors
        The stable attractors, as the labels :func:`summarize` gives the motions that
        settle there (``"quasiperiodic or not settled"`` where no equilibrium or orbit is
        stable; ``{"unresolved"}`` for code 0).
    bits
        The attractors as a bit mask: 1 straight rolling, 2 << k shimmy of the model's k-th
        oscillatory group (-1 unresolved).
    """

    code: int
    label: str
    attractors: frozenset[str]
    bits: int


def shimmy_label(group: str) -> str:
    """The attractor label of a stable orbit of a mode group, e.g. ``"<group> shimmy"``."""
    return f"{group} shimmy"


_HOW_MANY = {2: "bistable", 3: "tristable"}


@dataclass(frozen=True)
class RegionTable:
    """The region codes of the maps of a model with the oscillatory ``groups``.

    Codes: 0 unresolved, 1 straight rolling, then each group's shimmy alone, the sets of
    two or more shimmies (by size, in group order), straight rolling with one shimmy, no
    stable attractor (quasiperiodic), straight rolling with two or more shimmies.  For two
    groups these are codes 0-8 in the order of the 2009 paper's maps.
    """

    groups: tuple[str, ...]
    regions: tuple[Region, ...]

    @classmethod
    def of(cls, groups: Sequence[str]) -> RegionTable:
        groups = tuple(groups)
        bit = {g: 2 << k for k, g in enumerate(groups)}
        sets = [c for size in range(1, len(groups) + 1)
                for c in itertools.combinations(groups, size)]

        def make(code: int, with_rest: bool, modes: tuple[str, ...]) -> Region:
            attractors = ({STRAIGHT_ROLLING} if with_rest else set()) | {
                shimmy_label(g) for g in modes}
            bits = (1 if with_rest else 0) + sum(bit[g] for g in modes)
            if not attractors:
                return Region(code, "no stable equilibrium or orbit (quasiperiodic)",
                              frozenset({UNSETTLED}), 0)
            if len(attractors) == 1:
                return Region(code, next(iter(attractors)), frozenset(attractors), bits)
            names = ([STRAIGHT_ROLLING] if with_rest else []) + list(modes)
            how = _HOW_MANY.get(len(names), f"{len(names)} attractors")
            return Region(code, f"{how}: {' + '.join(names)}", frozenset(attractors), bits)

        order = ([(True, ())] + [(False, c) for c in sets]
                 + [(True, c) for c in sets if len(c) == 1] + [(False, ())]
                 + [(True, c) for c in sets if len(c) > 1])
        regions = (Region(0, UNRESOLVED, frozenset({UNRESOLVED}), -1),) + tuple(
            make(k + 1, rest, modes) for k, (rest, modes) in enumerate(order))
        return cls(groups, regions)

    @property
    def mode_bit(self) -> dict[str, int]:
        return {g: 2 << k for k, g in enumerate(self.groups)}

    @property
    def labels(self) -> dict[int, str]:
        return {r.code: r.label for r in self.regions}

    @property
    def code_of_bits(self) -> np.ndarray:
        """Region code by bit mask + 1 (bits = -1 → unresolved)."""
        out = np.zeros((2 << len(self.groups)) + 1, dtype=np.int8)
        for r in self.regions:
            out[r.bits + 1] = r.code
        return out

    def region(self, code: int) -> Region:
        return self.regions[int(code)]

    def of_bits(self, bits: int) -> Region:
        return self.region(int(self.code_of_bits[int(bits) + 1]))


def _default_groups() -> tuple[str, ...]:
    """The oscillatory groups of the default model (the 2009 gear), read from its class."""
    from shimmylab.model.thota2009 import Thota2009

    groups = [s.group for s in Thota2009.states]
    return tuple(g for g in dict.fromkeys(groups) if groups.count(g) >= 2)


DEFAULT_TABLE = RegionTable.of(_default_groups())
"""The region codes of maps of the default model (two oscillatory groups)."""

REGIONS: tuple[Region, ...] = DEFAULT_TABLE.regions
"""Every region code of the default model's maps (see :class:`RegionTable`; a map of any
model lists its own in the attributes of its ``region`` variable and in ``attrs
["groups"]``).  The last code (all three attractors) is not expected for the Thota model
but keeps every attractor set representable."""

TORSIONAL, LATERAL = (shimmy_label(g) for g in DEFAULT_TABLE.groups)
"""The shimmy labels of the default model's two groups."""

REGION_LABELS: Mapping[int, str] = MappingProxyType(DEFAULT_TABLE.labels)


def table_of(ds: xr.Dataset) -> RegionTable:
    """The region table of a map (its ``attrs["groups"]``; the default model's if absent)."""
    groups = ds.attrs.get("groups")
    return RegionTable.of(json.loads(groups)) if groups else DEFAULT_TABLE


def attractor_set(bits: int, table: RegionTable = DEFAULT_TABLE) -> frozenset[str]:
    """The attractor labels of a bit mask (1 straight rolling, 2 << k shimmy of the k-th
    group of ``table``; -1 unresolved)."""
    return table.of_bits(bits).attractors


# --------------------------------------------------------------------------- geometry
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
    pairing is shorter in the units of :data:`DISTANCE_SCALE`).  Non-finite points split a
    curve.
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


# --------------------------------------------------------------------------- rows
def _margin(branch: Branch) -> np.ndarray:
    """Stability margin at each point of a branch, negative where it is stable: the largest
    real part of the eigenvalues (1/s) or largest modulus of the non-trivial multipliers
    minus one; ±1 from the ``stable`` column where those are not stored."""
    cols = branch.columns
    if branch.kind == "equilibrium" and "eigenvalues" in cols:
        return np.max(np.asarray(cols["eigenvalues"]).real, axis=1)
    if branch.kind == "periodic" and "multipliers" in cols:
        mu = np.asarray(cols["multipliers"])
        trivial = np.argmin(np.abs(mu - 1.0), axis=1)
        mod = np.abs(mu)
        mod[np.arange(mu.shape[0]), trivial] = -np.inf
        return mod.max(axis=1) - 1.0
    return np.where(np.asarray(cols["stable"], dtype=bool), -1.0, 1.0)


def _closed(branch: Branch) -> bool:
    """The branch closed on itself (an isola): its last point joins its first."""
    return bool(branch.attrs.get("closed")) or branch.stop == "closed loop" or (
        "closed on itself" in branch.message)


def _stable_on(branch: Branch, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the branch reaches each V of the (increasing) grid, and whether one of its
    points there is stable, interpolating the stability margin linearly in V between
    consecutive points (and from the last point to the first of a closed branch)."""
    v = np.asarray(branch["V"], dtype=float)
    m = _margin(branch)
    if _closed(branch) and v.size > 2:
        v, m = np.append(v, v[0]), np.append(m, m[0])
    reached = np.zeros(V.size, dtype=bool)
    stable = np.zeros(V.size, dtype=bool)
    if v.size == 1:
        k = np.isclose(V, v[0], rtol=0, atol=1e-12)
        reached |= k
        stable |= k & (m[0] < 0)
        return reached, stable
    for k in range(v.size - 1):
        a, b = v[k], v[k + 1]
        if not (np.isfinite(a) and np.isfinite(b)):
            continue
        lo, hi = (a, b) if a <= b else (b, a)
        i0 = int(np.searchsorted(V, lo, side="left"))
        i1 = int(np.searchsorted(V, hi, side="right"))
        if i1 <= i0:
            continue
        if b == a:
            s = np.full(i1 - i0, min(m[k], m[k + 1]))
        else:
            t = (V[i0:i1] - a) / (b - a)
            s = m[k] + t * (m[k + 1] - m[k])
        reached[i0:i1] = True
        stable[i0:i1] |= s < 0
    return reached, stable


def attractors_along(branches: Sequence[Branch], V: Any,
                     groups: Sequence[str] | None = None) -> np.ndarray:
    """The stable attractors of a one-parameter diagram in V at each of the speeds ``V``.

    Parameters
    ----------
    branches
        A diagram: one ``"equilibrium"`` branch (straight rolling) and any number of
        ``"periodic"`` branches with ``attrs["mode"]`` one of ``groups``, all continued in
        V (as returned by :func:`~shimmylab.analyses.one_param.diagram`).
    V
        Increasing speeds, m/s.
    groups
        The model's oscillatory groups (bits 2, 4, 8, ... in this order); default those of
        the default model.

    Returns
    -------
    numpy.ndarray of int8
        Bit mask per speed: 1 straight rolling, 2 << k shimmy of the k-th group
        (see :func:`attractor_set`); -1 where the equilibrium branch does not reach.
        An orbit branch that repeats an earlier one (:func:`duplicate_branches`) is left
        out.
    """
    Vg = np.asarray(V, dtype=float)
    mode_bit = RegionTable.of(groups).mode_bit if groups is not None else \
        DEFAULT_TABLE.mode_bit
    _row_force(branches)
    known = np.zeros(Vg.size, dtype=bool)
    bits: np.ndarray = np.zeros(Vg.size, dtype=np.int8 if len(mode_bit) < 6 else np.int64)
    twins = {k for k, _ in duplicate_branches(branches)}
    for n, b in enumerate(branches):
        if n in twins:
            continue
        if b.kind == "equilibrium":
            reached, st = _stable_on(b, Vg)
            known |= reached
            bits |= np.where(st, 1, 0).astype(np.int8)
        elif b.kind == "periodic":
            mode = str(b.attrs.get("mode", ""))
            if mode not in mode_bit:
                raise InputError("rows", mode or "(no mode)", "orbit branches with attrs "
                                 f"['mode'] one of {', '.join(map(repr, mode_bit))}")
            _, st = _stable_on(b, Vg)
            bits |= np.where(st, mode_bit[mode], 0).astype(bits.dtype)
    return np.where(known, bits, -1).astype(bits.dtype)


def _along(branch: Branch, name: str, V: float) -> np.ndarray:
    """Column ``name`` of a branch interpolated linearly in V at every segment that
    covers ``V`` (several where the branch folds back)."""
    v = np.asarray(branch["V"], dtype=float)
    y = np.asarray(branch[name], dtype=float)
    if _closed(branch) and v.size > 2:
        v, y = np.append(v, v[0]), np.append(y, y[0])
    a, b = v[:-1], v[1:]
    hit = np.nonzero((np.minimum(a, b) <= V) & (V <= np.maximum(a, b)))[0]
    t = np.where(b[hit] != a[hit], (V - a[hit]) / np.where(b[hit] != a[hit],
                                                             b[hit] - a[hit], 1.0), 0.0)
    return y[hit] + t * (y[hit + 1] - y[hit])


def duplicate_branches(branches: Sequence[Branch], rtol: float = 1e-3) -> list[tuple[int, int]]:
    """Orbit branches of a diagram that repeat an earlier one: pairs (index of the repeat,
    index of the original).

    A branch repeats another if at nine in ten of its points the other passes through the
    same speed with a period equal to within ``rtol`` (relative) — the same orbits, whatever the
    ``mode`` labels say (e.g. an isolated branch reached from a Hopf point whose mode
    name had passed to the other eigenvalue).  Branches without periods never repeat.
    """
    orbits = [k for k, b in enumerate(branches)
              if b.kind == "periodic" and "period_s" in b.columns and len(b) >= 2]
    out: list[tuple[int, int]] = []
    for pos, k in enumerate(orbits):
        b = branches[k]
        for j in orbits[:pos]:
            if any(j == d for d, _ in out):
                continue
            a = branches[j]
            same = [np.any(np.abs(_along(a, "period_s", float(v)) - T) <= rtol * T)
                    for v, T in zip(b["V"], b["period_s"], strict=True)]
            if np.mean(same) >= 0.9:
                out.append((k, j))
                break
    return out


def _row_force(branches: Any) -> float:
    """The vertical force (N) of a diagram in V, checking what a row must be."""
    if (not isinstance(branches, Sequence) or not branches
            or not all(isinstance(b, Branch) for b in branches)):
        raise InputError("rows", type(branches).__name__, "each row a vertical force (N) or "
                         "a diagram in V (a list of Branch, as from one_param.diagram)")
    eq = [b for b in branches if b.kind == "equilibrium"]
    if len(eq) != 1:
        raise InputError("rows", f"{len(eq)} equilibrium branches", "exactly one per diagram")
    for b in branches:
        if b.kind in ("equilibrium", "periodic") and b.parameter != "V":
            raise InputError("rows", f"a branch continued in {b.parameter}", "diagrams in V")
    fz = np.asarray(eq[0]["Fz"], dtype=float)
    if fz.size == 0 or np.ptp(fz) > 1e-9 * max(abs(fz[0]), 1.0):
        raise InputError("rows", "a diagram", "branches at one vertical force")
    return float(fz[0])


@dataclass
class _Row:
    Fz: float
    j: int
    bits: np.ndarray
    source: str
    reason: str = ""
    notes: list[str] = field(default_factory=list)
    frequencies: dict[str, list[float]] = field(default_factory=dict)


def _row_notes(branches: Sequence[Branch]) -> tuple[list[str], dict[str, list[float]]]:
    """Repeated branches of a row, and the frequencies (Hz) of its stable orbits by mode."""
    twins = duplicate_branches(branches)
    notes = [f"orbit branch {k} (mode {branches[k].attrs.get('mode')!r}) repeats branch "
             f"{j} (mode {branches[j].attrs.get('mode')!r}): left out" for k, j in twins]
    freq: dict[str, list[float]] = {}
    for n, b in enumerate(branches):
        if b.kind != "periodic" or n in {k for k, _ in twins} or "frequency_Hz" not in b.columns:
            continue
        st = np.asarray(b["stable"], dtype=bool)
        f = np.asarray(b["frequency_Hz"], dtype=float)[st]
        f = f[np.isfinite(f)]
        if f.size:
            lo, hi = freq.get(str(b.attrs.get("mode")), [np.inf, -np.inf])
            freq[str(b.attrs.get("mode"))] = [min(lo, float(f.min())), max(hi, float(f.max()))]
    return notes, freq


def _row_diagram(model: Model, gear: Gear, grid: Grid, Fz: float) -> list[Branch]:
    from shimmylab.analyses.one_param import diagram

    return diagram(model, gear, "V", float(grid.V[0]), float(grid.V[-1]), Fz=Fz)


def _row_job(spec: Any, gear: Gear, v0: float, v1: float, fz: float) -> list[Branch]:
    """One row's diagram in a worker process (the model built from its
    :data:`~shimmylab.model.ModelSpec`)."""
    from shimmylab.analyses.one_param import diagram
    from shimmylab.model import from_spec

    return diagram(from_spec(spec), gear, "V", v0, v1, Fz=fz)


def row_force(grid: Grid, Fz: float) -> float:
    """The pixel-row centre nearest ``Fz`` (N): where a row computed for the map is put."""
    _, y = grid.to_pixel(0.0, Fz)
    j = int(np.clip(np.floor(float(y) + 0.5), 0, grid.Fz.size - 1))
    return float(grid.Fz[j])


# --------------------------------------------------------------------------- the map
def region_map(
    model: Model | None,
    gear: Gear | None,
    curves: Sequence[Any],
    rows: Sequence[Any],
    *,
    window: Mapping[str, tuple[float, float]] = DEFAULT_WINDOW,
    resolution: tuple[int, int] = (400, 350),
    margin: int = 2,
    min_face_pixels: int = 50,
    conflict_pixels: int = 3,
    max_extra_rows: int = 12,
    snap: float = 1.5,
    row_cache: dict[float, list[Branch]] | None = None,
    workers: int = 1,
) -> xr.Dataset:
    """The regions of the (V, Fz) plane bounded by ``curves``, named by their attractors.

    Parameters
    ----------
    model, gear
        Used to compute rows (default the Thota (2009) model, Table 1 gear).
    curves
        Bifurcation curves: objects with columns ``"V"`` (m/s) and ``"Fz"`` (N), e.g. the
        Branches of ``hopf_curves``, ``fold_of_cycles_curve`` or torus curves; optional
        ``attrs["closed"]`` and ``attrs["ends_at"]`` (see :func:`curve_polylines`).
    rows
        One-parameter diagrams in V that classify the faces: each a vertical force (N, or a
        string with a unit), computed here by :func:`~shimmylab.analyses.one_param.diagram`
        on the nearest pixel row, or a diagram already computed (a list of Branch at one
        Fz, assigned to the nearest pixel row).
    window
        ``{"V": (lo, hi), "Fz": (lo, hi)}``, m/s and N.
    resolution
        Pixels (nV, nFz); the default is 0.5 m/s by 1.98 kN.
    margin
        Row pixels within this many pixels (chessboard distance) of a curve do not vote.
    min_face_pixels
        A face no row crosses gets a row of its own through its pixel farthest from the
        curves, unless it has fewer pixels than this: it is then unresolved (code 0).
    conflict_pixels
        A face is a conflict if at least this many of its voting row pixels show another
        attractor set than the majority.
    max_extra_rows
        At most this many rows are added for faces no row crosses.
    snap
        Open curve ends this close to the window's edge (pixels) are extended to it.
    row_cache
        Diagrams by vertical force (N): rows found in it are not recomputed, rows computed
        here are added to it.
    workers
        Processes for the given rows that must be computed (the rows added for uncovered
        faces depend on the others and are computed one by one).

    Returns
    -------
    xarray.Dataset
        Coordinates ``V`` (m/s) and ``Fz`` (N); variables on (Fz, V): ``region`` (int8,
        codes of the model's :class:`RegionTable`, listed in its attributes ``flag_values``
        / ``flag_meanings`` / ``labels``), booleans ``straight_rolling`` and one per
        oscillatory group of the model (each attractor present), ``face`` (face number, 0 on
        a curve), ``barrier`` (on a curve; these pixels carry the region of the nearest face
        pixel) and ``conflict`` (in a conflicting face). Attributes (JSON text): ``rows``
        (force, whether given or computed, notes such as repeated branches left out),
        ``faces`` (:func:`face_table`), ``conflicts`` (:func:`conflicts`, with each row's
        votes and the V ranges of each attractor set along it), ``orbit_frequencies_Hz``
        (range of the stable orbits of each mode, used to name simulated shimmy),
        ``row_errors``; the oscillatory ``groups`` (JSON list: the map's
        :class:`RegionTable`); and the settings.
    """
    import xarray as xr
    from scipy import ndimage

    model = model or _default_model()
    gear = gear or default_gear(model)
    table = RegionTable.of(model.oscillatory_groups)
    for name, value, low in (("margin", margin, 0), ("min_face_pixels", min_face_pixels, 1),
                             ("conflict_pixels", conflict_pixels, 1),
                             ("max_extra_rows", max_extra_rows, 0)):
        if not isinstance(value, int | np.integer) or value < low:
            raise InputError(name, value, f"an integer >= {low}")
    if isinstance(rows, str | bytes) or not isinstance(rows, Sequence):
        raise InputError("rows", rows, "a list of vertical forces (N) or diagrams in V")
    curves = list(curves)
    fc = faces(curves, window=window, resolution=resolution, snap=snap)
    grid = fc.grid
    labels = fc.labels
    cache = {} if row_cache is None else row_cache
    if fc.barrier.any():
        dist = ndimage.distance_transform_cdt(~fc.barrier, metric="chessboard")
    else:
        dist = np.full(labels.shape, np.iinfo(np.int32).max)

    def make_row(item: Any, source: str, reason: str = "") -> _Row:
        if isinstance(item, Sequence) and not isinstance(item, str | bytes):
            fz = _row_force(item)
            branches = list(item)
        else:
            fz = row_force(grid, OPERATING_SPECS["Fz"].check(item))
            if fz not in cache:
                cache[fz] = _row_diagram(model, gear, grid, fz)
            branches = cache[fz]
        _, y = grid.to_pixel(0.0, fz)
        j = int(np.floor(float(y) + 0.5))
        if not 0 <= j < grid.Fz.size:
            raise InputError("rows", f"a diagram at Fz = {fz:g} N", "inside the window "
                             f"[{grid.Fz[0]:g}, {grid.Fz[-1]:g}] N")
        notes, freq = _row_notes(branches)
        return _Row(fz, j, attractors_along(branches, grid.V, table.groups), source, reason,
                    notes, freq)

    todo = sorted({row_force(grid, OPERATING_SPECS["Fz"].check(r)) for r in rows
                   if not (isinstance(r, Sequence) and not isinstance(r, str | bytes))}
                  - set(cache))
    if workers > 1 and len(todo) > 1:
        from shimmylab.analyses.bifurcation_set import parallel_map
        from shimmylab.model import model_spec

        found = parallel_map(_row_job, [(model_spec(model), gear, float(grid.V[0]),
                                         float(grid.V[-1]), fz) for fz in todo], workers)
        cache.update(zip(todo, found, strict=True))
    row_list = [make_row(r, "given") for r in rows]
    row_errors: list[dict[str, object]] = []
    sizes = fc.sizes()
    attempted: set[int] = set()  # faces that got a row of their own (it may not vote)
    while True:
        votes = _votes(row_list, labels, dist, margin)
        uncovered = [f for f in range(1, fc.count + 1) if f not in votes
                     and f not in attempted and sizes[f] >= min_face_pixels]
        if not uncovered or len(attempted) >= max_extra_rows:
            break
        f = max(uncovered, key=lambda k: sizes[k])
        attempted.add(f)
        inside = np.where(labels == f, dist, -1)
        j, _ = np.unravel_index(int(np.argmax(inside)), inside.shape)
        try:
            row_list.append(make_row(float(grid.Fz[j]), "computed", f"face {f}"))
        except Exception as err:  # a failed extra row leaves its face unresolved
            row_errors.append({"face": f, "Fz_N": float(grid.Fz[j]), "error": str(err)})

    bits = np.full(labels.shape, -1, dtype=np.int8)
    conflict = np.zeros(labels.shape, dtype=bool)
    face_info: list[dict[str, object]] = []
    conflict_info: list[dict[str, object]] = []
    for f in range(1, fc.count + 1):
        here = labels == f
        rr, cc = np.nonzero(here)
        info: dict[str, object] = {
            "face": f, "pixels": int(sizes[f]),
            "V_range_m_s": [float(grid.V[cc.min()]), float(grid.V[cc.max()])],
            "Fz_range_N": [float(grid.Fz[rr.min()]), float(grid.Fz[rr.max()])]}
        v = votes.get(f)
        if v is None:
            info.update(code=0, label=UNRESOLVED, rows_Fz_N=[])
            face_info.append(info)
            continue
        jj, ii, bb = v
        values, counts = np.unique(bb, return_counts=True)
        major = int(values[np.argmax(counts)])
        dissent = int(counts.sum() - counts.max())
        row_fz = sorted({float(grid.Fz[j]) for j in np.unique(jj)})
        info.update(rows_Fz_N=row_fz, votes=_tally(table, bb))
        if dissent >= conflict_pixels:  # which row says what, and where
            info["votes_by_row"] = [
                {"Fz_N": float(grid.Fz[j]), "votes": _tally(table, bb[jj == j]),
                 "V_ranges_m_s": _ranges(table, grid.V, ii[jj == j], bb[jj == j])}
                for j in np.unique(jj)]
        if dissent >= conflict_pixels:
            from scipy.spatial import cKDTree

            _, nearest = cKDTree(np.column_stack([jj, ii])).query(np.column_stack([rr, cc]))
            bits[rr, cc] = bb[nearest]
            conflict[here] = True
            info.update(code=-1, label="conflict")
            conflict_info.append(info)
        else:
            bits[here] = major
            region = table.of_bits(major)
            info.update(code=region.code, label=region.label)
        face_info.append(info)

    # pixels on a curve take the region of the nearest face pixel
    if fc.barrier.any() and not fc.barrier.all():
        _, (ny, nx) = ndimage.distance_transform_edt(fc.barrier, return_indices=True)
        bits = bits[ny, nx]
        conflict = conflict[ny, nx]
    codes = table.code_of_bits[bits.astype(int) + 1]
    present = bits >= 0
    dims = ("Fz", "V")
    region_attrs = {
        "long_name": "region of the operating plane by its stable attractors",
        "flag_values": np.array([r.code for r in table.regions], dtype=np.int8),
        "flag_meanings": " ".join(_flag_word(r.label) for r in table.regions),
        "labels": json.dumps({str(r.code): r.label for r in table.regions}),
    }
    groups = {g: (dims, present & (bits & table.mode_bit[g] > 0),
                  {"long_name": f"a {g} shimmy orbit is stable"}) for g in table.groups}
    ds = xr.Dataset(
        {
            "region": (dims, codes.astype(np.int8), region_attrs),
            "straight_rolling": (dims, present & (bits & 1 > 0),
                                 {"long_name": "straight rolling is stable"}),
            **groups,
            "face": (dims, labels, {"long_name": "face number (0 on a curve)"}),
            "barrier": (dims, fc.barrier, {"long_name": "pixel on a bifurcation curve"}),
            "conflict": (dims, conflict,
                         {"long_name": "in a face whose rows disagree (a curve is missing)"}),
        },
        coords={"V": ("V", grid.V, {"units": "m/s", "long_name": "forward velocity"}),
                "Fz": ("Fz", grid.Fz, {"units": "N", "long_name": "vertical force"})},
        attrs={
            "model": model.name, "gear": gear.name, "groups": json.dumps(list(table.groups)),
            "n_curves": len(curves), "n_faces": fc.count,
            "curves": json.dumps([_describe_curve(c) for c in curves]),
            "rows": json.dumps([{"Fz_N": r.Fz, "source": r.source, "reason": r.reason,
                                 "notes": r.notes} for r in row_list]),
            "orbit_frequencies_Hz": json.dumps(_frequency_ranges(row_list)),
            "row_errors": json.dumps(row_errors),
            "faces": json.dumps(face_info),
            "conflicts": json.dumps(conflict_info),
            "margin_px": margin, "min_face_pixels": min_face_pixels,
            "conflict_pixels": conflict_pixels,
        })
    return ds


def _tally(table: RegionTable, bits: np.ndarray) -> dict[str, int]:
    values, counts = np.unique(bits, return_counts=True)
    return {table.of_bits(x).label: int(c) for x, c in zip(values, counts, strict=True)}


def _ranges(table: RegionTable, V: np.ndarray, cols: np.ndarray, bits: np.ndarray
            ) -> list[list[object]]:
    """Runs of one attractor set along a row: [V from, V to, label]."""
    order = np.argsort(cols)
    cols, bits = cols[order], bits[order]
    out: list[list[object]] = []
    start = 0
    for k in range(1, cols.size + 1):
        if k == cols.size or bits[k] != bits[start] or cols[k] != cols[k - 1] + 1:
            out.append([float(V[cols[start]]), float(V[cols[k - 1]]),
                        table.of_bits(bits[start]).label])
            start = k
    return out


def _flag_word(label: str) -> str:
    """A label as one CF flag word: runs of other characters become one underscore."""
    import re

    return re.sub(r"[^0-9A-Za-z]+", "_", label).strip("_")


def _frequency_ranges(rows: list[_Row]) -> dict[str, list[float]]:
    """The frequency range (Hz) of the stable orbits of each mode over all rows."""
    out: dict[str, list[float]] = {}
    for r in rows:
        for mode, (lo, hi) in r.frequencies.items():
            a, b = out.get(mode, [np.inf, -np.inf])
            out[mode] = [min(a, lo), max(b, hi)]
    return out


def _describe_curve(c: Any) -> dict[str, object]:
    attrs = getattr(c, "attrs", None) or {}
    return {"kind": str(getattr(c, "kind", "")), "mode": str(attrs.get("mode", "")),
            "points": int(np.asarray(c["V"]).size), "closed": bool(attrs.get("closed", False)),
            "ends_at": [list(p) for p in _ends_at(attrs)]}


def _votes(rows: list[_Row], labels: np.ndarray, dist: np.ndarray,
           margin: int) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Voting row pixels of each face: (pixel rows, pixel columns, attractor bits).  Pixels
    within ``margin`` of a curve do not vote, unless no pixel of the face is farther."""
    strict: dict[int, list[tuple[int, np.ndarray, np.ndarray]]] = {}
    loose: dict[int, list[tuple[int, np.ndarray, np.ndarray]]] = {}
    for r in rows:
        lab = labels[r.j]
        known = (lab > 0) & (r.bits >= 0)
        for target, ok in ((strict, known & (dist[r.j] > margin)), (loose, known)):
            for f in np.unique(lab[ok]):
                cols = np.nonzero(ok & (lab == f))[0]
                target.setdefault(int(f), []).append((r.j, cols, r.bits[cols]))
    out = {}
    for f in set(strict) | set(loose):
        parts = strict.get(f) or loose[f]
        jj = np.concatenate([np.full(c.size, j) for j, c, _ in parts])
        ii = np.concatenate([c for _, c, _ in parts])
        bb = np.concatenate([b for _, _, b in parts])
        out[f] = (jj, ii, bb)
    return out


def conflicts(ds: xr.Dataset) -> list[dict[str, Any]]:
    """The conflicting faces of a map: face number, pixels, V and Fz ranges, the rows
    that cross it and how many of their pixels show each attractor set."""
    return list(json.loads(ds.attrs["conflicts"]))


def face_table(ds: xr.Dataset) -> list[dict[str, Any]]:
    """Every face of a map with its region (``code`` -1 for a conflict)."""
    return list(json.loads(ds.attrs["faces"]))


def classify(ds: xr.Dataset, V: float, Fz: float) -> frozenset[str]:
    """The stable attractors the map predicts at (V, Fz).

    The nearest pixel decides; a point on a curve takes the region of the nearest pixel off
    the curves (the map stores it so).  Labels are those :func:`summarize` gives the
    settled motion: ``"straight rolling"``, ``"torsional shimmy"``, ``"lateral shimmy"``,
    ``"quasiperiodic or not settled"`` where no equilibrium or orbit is stable, and
    ``{"unresolved"}`` in a face too small to classify.

    Parameters
    ----------
    ds
        A map from :func:`region_map`.
    V, Fz
        Operating point, m/s and N, inside the map's window (half a pixel of slack).
    """
    Vc, Fc = ds["V"].values, ds["Fz"].values
    dV, dF = Vc[1] - Vc[0], Fc[1] - Fc[0]
    for name, x, c, d in (("V", V, Vc, dV), ("Fz", Fz, Fc, dF)):
        if not (np.isfinite(x) and c[0] - d / 2 <= x <= c[-1] + d / 2):
            raise InputError(name, x, f"inside the map's window [{c[0]:g}, {c[-1]:g}]")
    i = int(np.clip(np.floor((V - Vc[0]) / dV + 0.5), 0, Vc.size - 1))
    j = int(np.clip(np.floor((Fz - Fc[0]) / dF + 0.5), 0, Fc.size - 1))
    return table_of(ds).region(int(ds["region"].values[j, i])).attractors


# --------------------------------------------------------------------------- simulation
KICK_FRACTION = 0.1
"""Size of the large start of a mode group when the model declares no initial conditions:
this fraction of the bound of the group's coordinate (:attr:`Quantity.bound`), or 0.1 in
its unit if unbounded."""


def initial_conditions(model: Model) -> Mapping[str, Mapping[str, float]]:
    """The initial conditions of :func:`check_by_simulation` for ``model``: name → state
    name → displacement from straight rolling (SI).

    The model's own ``initial_conditions`` where it declares them (the 2009 model: starts
    measured to reach each of its attractors).  Otherwise, from its groups: ``"small"``
    (1e-3 in the coordinate, the first state, of every oscillatory group), one large start
    per group (:data:`KICK_FRACTION` of its coordinate's bound) and ``"mixed"`` (every
    group's large start at half size).
    """
    declared = getattr(model, "initial_conditions", None)
    if declared:
        return MappingProxyType({k: MappingProxyType(dict(v)) for k, v in declared.items()})
    coords = [model.states[model.groups[g][0]] for g in model.oscillatory_groups]
    big = {s.name: KICK_FRACTION * s.bound if np.isfinite(s.bound) else KICK_FRACTION
           for s in coords}
    out: dict[str, Mapping[str, float]] = {"small": {s.name: 1e-3 for s in coords}}
    for g, s in zip(model.oscillatory_groups, coords, strict=True):
        out.setdefault(g, {s.name: big[s.name]})
    if len(coords) > 1:
        out.setdefault("mixed", {n: v / 2 for n, v in big.items()})
    return MappingProxyType({k: MappingProxyType(dict(v)) for k, v in out.items()})


NAMINGS = ("map", "energy", "summary")
"""How :func:`check_by_simulation` names a settled shimmy (see :func:`shimmy_name`)."""


@dataclass(frozen=True)
class Settled:
    """What one simulation settled into.

    Attributes
    ----------
    motion
        The label :func:`summarize` gives the last window (``"straight rolling"``,
        ``"<mode> shimmy"``, ``"quasiperiodic or not settled"``).
    frequency_Hz
        Dominant frequency of the leading coordinate in that window, Hz (0 if at rest).
    energy_share
        Share of each oscillatory group in the strain and kinetic energy of the window,
        Σ w_i var(x_i) over the group's states.
    t_s
        Simulated time, s.
    """

    motion: str
    frequency_Hz: float
    energy_share: dict[str, float]
    t_s: float


def shimmy_name(run: Settled, naming: str = "map",
                frequencies: Mapping[str, Sequence[float]] | None = None) -> str:
    """The label of a settled motion; a shimmy is named by ``naming``:

    ``"map"``
        the mode whose stable orbits on the map's rows have frequencies nearest the
        simulated one (distance of log f to each mode's range ``frequencies``, Hz): the
        simulated orbit is named after the branch family it belongs to.  On the Thota model
        the stable torsional orbits lie at 10.2–13.4 Hz and the lateral ones at
        15.85–16.04 Hz over the whole window.  Without ``frequencies`` as ``"summary"``.
    ``"energy"``
        the oscillatory group with the larger share of the energy.  Lateral shimmy at low
        speed (below about 5 m/s, above 300 kN) carries up to 70 % torsional energy, so this
        names it torsional.
    ``"summary"``
        as :func:`summarize` (the mode whose linear eigenfrequency is nearest, the modes
        named at that point by energy share).  Above about 500 kN the two modes' shares
        are nearly equal and that naming swaps them (at 650 kN its "torsional" mode is at
        16.3 Hz, its "lateral" at 15.0 Hz), so this swaps the names of the large torsional
        orbit (10.9 Hz) and of lateral shimmy (16.0 Hz) there.  Names that follow the modes
        (:func:`~shimmylab.analyses.stability.tracked_modes`) do not cure it: around the
        exceptional points (5–30 m/s, 494–556 kN) the lateral mode is the lower-frequency
        one by up to 2.3 Hz, while the orbits keep to their families' frequencies.
    """
    if naming not in NAMINGS:
        raise InputError("naming", naming, f"one of {', '.join(NAMINGS)}")
    if not run.motion.endswith(" shimmy"):
        return run.motion
    if naming == "energy" and run.energy_share:
        return f"{max(run.energy_share, key=lambda g: run.energy_share[g])} shimmy"
    if naming == "map" and frequencies and run.frequency_Hz > 0:
        f = np.log(run.frequency_Hz)

        def gap(mode: str) -> float:
            lo, hi = (np.log(x) for x in frequencies[mode])
            return float(max(lo - f, f - hi, 0.0))

        return f"{min(frequencies, key=gap)} shimmy"
    return run.motion


def settled_motion(
    model: Model,
    gear: Gear,
    V: float,
    Fz: float,
    x0: Mapping[str, float] | np.ndarray,
    *,
    t_end: float = 60.0,
    t_max: float = 180.0,
    window_s: float = 20.0,
    chunk_s: float = 10.0,
    rtol: float = 1e-6,
    dt_out: float = 5e-3,
    decay: float = 1e-6,
) -> Settled:
    """What a simulation from ``x0`` settles into.

    The motion is integrated in chunks of ``chunk_s``.  It is straight rolling as soon as
    its energy-like size sqrt(Σ w_i x_i²) has fallen below ``decay`` times its largest value
    (where straight rolling is linearly stable).  From ``t_end`` on, the last ``window_s``
    seconds are classified by :func:`summarize` after each chunk; the first settled answer
    is taken, and at ``t_max`` whatever the last window shows (possibly quasiperiodic or
    not settled).

    Parameters
    ----------
    model, gear
        The model and gear.
    V, Fz
        Operating point, m/s and N.
    x0
        Initial state: state name → displacement from straight rolling (the other states
        at straight rolling, :meth:`~shimmylab.model.base.Model.straight_rolling`) or a full
        state array, SI.
    t_end, t_max, window_s, chunk_s, dt_out
        Times, s.
    rtol
        Relative tolerance of the integrator; 1e-6 gives the same outcomes as 1e-8 at a
        dozen test points in the window (two-thirds of the cost).
    decay
        Relative size at which a decaying motion is straight rolling.
    """
    from shimmylab.analyses.simulation import initial_state, simulate
    from shimmylab.analyses.stability import modes

    for name, value in (("t_end", t_end), ("t_max", t_max), ("window_s", window_s),
                        ("chunk_s", chunk_s)):
        if not (np.isfinite(value) and value > 0):
            raise InputError(name, value, "a time > 0 s")
    if not (window_s <= t_end <= t_max):
        raise InputError("t_end", t_end, f"window_s ({window_s} s) <= t_end <= t_max "
                         f"({t_max} s)")
    p = model.param_vector(gear, V, Fz)
    x_eq = model.straight_rolling(p)
    x = initial_state(model, dict(x0) if isinstance(x0, Mapping) else x0)
    if isinstance(x0, Mapping):
        x = x + x_eq
        model.check_state(x, "x0")
    w = model.energy_weights(p)
    lin_stable = bool(modes(model, p).stable)
    keep = int(round(window_s / dt_out)) + 1
    t_win = np.zeros(0)
    x_win = np.zeros((0, model.n_states))
    t0 = 0.0
    peak = float(np.sqrt(np.sum(w * (x - x_eq) ** 2)))
    while t0 < t_max - 1e-9:
        seg = simulate(V, Fz, gear=gear, model=model, x0=x, t_end=min(chunk_s, t_max - t0),
                       dt_out=dt_out, rtol=rtol)
        first = 1 if t_win.size else 0
        t_win = np.concatenate([t_win, seg.t[first:] + t0])[-keep:]
        x_win = np.concatenate([x_win, seg.x[first:]])[-keep:]
        t0 += float(seg.t[-1])
        x = seg.x[-1]
        size = np.sqrt(np.sum(w * (seg.x - x_eq) ** 2, axis=1))
        peak = max(peak, float(size.max()))
        if not seg.success:
            break
        if lin_stable and size[-1] <= decay * peak:
            return Settled(STRAIGHT_ROLLING, 0.0, {}, t0)
        if t0 >= t_end - 1e-9:
            run = _window(model, gear, V, Fz, p, t_win, x_win, t0)
            if run.motion != UNSETTLED:
                return run
    if t_win.size < 16:
        return Settled(UNSETTLED, 0.0, {}, t0)
    return _window(model, gear, V, Fz, p, t_win, x_win, t0)


def _window(model: Model, gear: Gear, V: float, Fz: float, p: np.ndarray, t: np.ndarray,
            x: np.ndarray, t0: float) -> Settled:
    from shimmylab.analyses.simulation import summarize
    from shimmylab.results import Trajectory

    s = summarize(Trajectory(model=model, gear=gear, V=V, Fz=Fz, p=p, t=t, x=x),
                  settle_fraction=1.0)
    w = model.energy_weights(p)
    energy = {g: float(np.sum(w[list(idx)] * np.var(x[:, list(idx)], axis=0)))
              for g, idx in model.groups.items() if g in model.oscillatory_groups}
    total = sum(energy.values())
    share = {g: e / total for g, e in energy.items()} if total > 0 else {}
    lead = max(share, key=lambda g: share[g]) if share else None
    f = s.frequency_Hz[model.states[model.groups[lead][0]].name] if lead else 0.0
    return Settled(s.motion, float(f), share, t0)


@dataclass(frozen=True)
class PointCheck:
    """The map's prediction and the simulations at one operating point.

    Attributes
    ----------
    V, Fz
        Operating point, m/s and N.
    predicted
        Attractors of the map (:func:`classify`).
    observed
        What the simulations settled into (one label per distinct outcome, shimmy named
        as the check's ``naming`` says).
    distance
        Distance to the nearest curve (:func:`distance_to_curves`, scaled units).
    runs
        Each initial condition's :class:`Settled` outcome.
    """

    V: float
    Fz: float
    predicted: frozenset[str]
    observed: frozenset[str]
    distance: float
    runs: dict[str, Settled]

    @property
    def agree(self) -> bool:
        return self.predicted == self.observed

    def as_dict(self) -> dict[str, object]:
        return {"V_m_s": self.V, "Fz_N": self.Fz, "predicted": sorted(self.predicted),
                "observed": sorted(self.observed), "agree": self.agree,
                "distance": self.distance,
                "runs": {k: {"motion": r.motion, "frequency_Hz": r.frequency_Hz,
                             "energy_share": r.energy_share, "t_s": r.t_s}
                         for k, r in self.runs.items()}}


@dataclass(frozen=True)
class SimulationCheck:
    """A map checked by simulation at random operating points.

    Attributes
    ----------
    points
        One :class:`PointCheck` per operating point.
    runtime_s
        Wall-clock time of the simulations, s.
    naming
        How each shimmy was named (:func:`shimmy_name`).
    frequencies
        The map's frequency range (Hz) of the stable orbits of each mode.
    settings
        ``t_end``, ``t_max``, ``window_s``, ``rtol``, ``dt_out``, seed and the initial
        conditions.
    """

    points: tuple[PointCheck, ...]
    runtime_s: float
    naming: str = "map"
    frequencies: dict[str, list[float]] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def agreement(self) -> float:
        """Fraction of points where the simulated attractors equal the predicted ones."""
        return float(np.mean([p.agree for p in self.points])) if self.points else float("nan")

    def agreement_beyond(self, distance: float) -> float:
        """Agreement among the points farther than ``distance`` (scaled units) from every
        curve."""
        far = [p.agree for p in self.points if p.distance > distance]
        return float(np.mean(far)) if far else float("nan")

    def disagreements(self) -> list[PointCheck]:
        return [p for p in self.points if not p.agree]

    def renamed(self, naming: str) -> SimulationCheck:
        """The same simulations with shimmy named another way (no new simulation)."""
        pts = tuple(replace(p, observed=frozenset(
            shimmy_name(r, naming, self.frequencies) for r in p.runs.values()))
            for p in self.points)
        return replace(self, points=pts, naming=naming)

    def as_records(self) -> list[dict[str, object]]:
        return [p.as_dict() for p in self.points]


def check_by_simulation(
    model: Model | None,
    gear: Gear | None,
    dataset: xr.Dataset,
    curves: Sequence[Any],
    n_points: int = 100,
    seed: int = 0,
    *,
    t_end: float = 60.0,
    t_max: float = 180.0,
    window_s: float = 20.0,
    initial_conditions: Mapping[str, Mapping[str, float]] | None = None,
    naming: str = "map",
    rtol: float = 1e-6,
    dt_out: float = 5e-3,
) -> SimulationCheck:
    """Compare a region map with simulations at random operating points.

    At ``n_points`` points drawn uniformly from the map's window (``numpy`` generator
    seeded with ``seed``) every initial condition is simulated until it settles
    (:func:`settled_motion`, classified by :func:`summarize`); the set of outcomes, each
    shimmy named by ``naming`` (:func:`shimmy_name`), is compared with :func:`classify`.

    Parameters
    ----------
    model, gear
        Default the Thota (2009) model with the Table 1 gear.
    dataset
        A map from :func:`region_map`.
    curves
        The curves of the map (for the distance of each point to the nearest one).
    n_points, seed
        Number of random points and the seed of their generator.
    t_end, t_max, window_s
        Every run lasts at least ``t_end`` (unless it has decayed) and at most ``t_max``;
        the last ``window_s`` are classified, s.  The defaults cover the slowest
        transients measured on the Thota model: from ψ = 10° at (155 m/s, 350 kN) the
        motion looks quasiperiodic for about 55 s before it settles into lateral shimmy,
        and near weakly unstable orbits (10 m/s, 320 kN) it lingers for 50 s.
    initial_conditions
        Name → initial state (state name → displacement from straight rolling, SI);
        default :func:`initial_conditions` of the model.
    naming
        ``"map"``, ``"energy"`` or ``"summary"`` (see :func:`shimmy_name`);
        :meth:`SimulationCheck.renamed` gives the others without simulating again.
    rtol, dt_out
        Integrator tolerance and output step (s); 5 ms resolves the 10–16 Hz shimmy and its
        harmonics to the sixth, so none is aliased into a false second frequency.
    """
    model = model or _default_model()
    gear = gear or default_gear(model)
    if not isinstance(n_points, int | np.integer) or n_points < 1:
        raise InputError("n_points", n_points, "an integer >= 1")
    if naming not in NAMINGS:
        raise InputError("naming", naming, f"one of {', '.join(NAMINGS)}")
    ics = _initial_conditions(model) if initial_conditions is None else initial_conditions
    if not isinstance(ics, Mapping) or not ics:
        raise InputError("initial_conditions", ics, "a non-empty mapping name -> "
                         "{state: value}")
    from shimmylab.analyses.simulation import initial_state

    for x0 in ics.values():
        initial_state(model, dict(x0) if isinstance(x0, Mapping) else x0)
    frequencies = json.loads(dataset.attrs.get("orbit_frequencies_Hz", "{}"))
    started = time.perf_counter()
    rng = np.random.default_rng(seed)
    Vc, Fc = dataset["V"].values, dataset["Fz"].values
    Vs = rng.uniform(Vc[0], Vc[-1], int(n_points))
    Fs = rng.uniform(Fc[0], Fc[-1], int(n_points))
    dists = distance_to_curves(curves, Vs, Fs)
    out = []
    for V, Fz, d in zip(Vs, Fs, dists, strict=True):
        runs = {name: settled_motion(model, gear, float(V), float(Fz), x0, t_end=t_end,
                                     t_max=t_max, window_s=window_s, rtol=rtol,
                                     dt_out=dt_out)
                for name, x0 in ics.items()}
        observed = frozenset(shimmy_name(r, naming, frequencies) for r in runs.values())
        out.append(PointCheck(float(V), float(Fz), classify(dataset, float(V), float(Fz)),
                              observed, float(d), runs))
    settings = {"t_end": t_end, "t_max": t_max, "window_s": window_s, "rtol": rtol,
                "dt_out": dt_out, "seed": seed,
                "initial_conditions": {k: dict(v) for k, v in ics.items()}}
    return SimulationCheck(tuple(out), time.perf_counter() - started, naming, frequencies,
                           settings)


def _default_model() -> Model:
    from shimmylab.model.thota2009 import Thota2009

    return Thota2009()


_initial_conditions = initial_conditions  # (a parameter of check_by_simulation has its name)
