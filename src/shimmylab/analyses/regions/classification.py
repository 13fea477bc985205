"""Classification of the faces of a map by its rows: each face's votes, its conflicts, the
region map as a dataset, and the reading of a map at a point.

A face takes the attractor set its row pixels show (majority vote, pixels next to a curve
ignored); a face no row crosses gets a row of its own; a face whose row pixels disagree is
flagged as a *conflict* — a bifurcation curve that should bound it is missing — and is split
pixel by pixel by the nearest row pixel.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab._json import dumps
from shimmylab.analyses.regions.geometry import DEFAULT_WINDOW, describe_curve, faces
from shimmylab.analyses.regions.rows import (
    Row,
    attractors_along,
    diagram_force,
    row_diagram,
    row_force,
    row_job,
    row_notes,
)
from shimmylab.analyses.regions.table import UNRESOLVED, RegionTable, table_of
from shimmylab.analyses.simulation import default_model
from shimmylab.errors import InputError
from shimmylab.model.params import OPERATING_SPECS, Gear, default_gear
from shimmylab.results import Branch

if TYPE_CHECKING:
    import xarray as xr

    from shimmylab.model.base import Model



def _attr(value: Any) -> str:
    """A netCDF attribute holding JSON (standard JSON, one line)."""
    return dumps(value, indent=None, annotate=False)

def _one_row(model: Model, gear: Gear, grid: Any, fz: float) -> list[Branch]:
    """The diagram of one row: here, or within a shared pool
    (:func:`~shimmylab.analyses.bifurcation_set.shared_pool`) on one of its processes."""
    from shimmylab.analyses.bifurcation_set import parallel_map, shared_pool_active

    if not shared_pool_active():
        return row_diagram(model, gear, grid, fz)
    from shimmylab.model import model_spec

    return list(parallel_map(row_job, [(model_spec(model), gear, float(grid.V[0]),
                                        float(grid.V[-1]), fz)], 1)[0])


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

    model = model or default_model()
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

    def make_row(item: Any, source: str, reason: str = "") -> Row:
        if isinstance(item, Sequence) and not isinstance(item, str | bytes):
            fz = diagram_force(item)
            branches = list(item)
        else:
            fz = row_force(grid, OPERATING_SPECS["Fz"].check(item))
            if fz not in cache:
                cache[fz] = _one_row(model, gear, grid, fz)
            branches = cache[fz]
        _, y = grid.to_pixel(0.0, fz)
        j = int(np.floor(float(y) + 0.5))
        if not 0 <= j < grid.Fz.size:
            raise InputError("rows", f"a diagram at Fz = {fz:g} N", "inside the window "
                             f"[{grid.Fz[0]:g}, {grid.Fz[-1]:g}] N")
        notes, freq = row_notes(branches)
        return Row(fz, j, attractors_along(branches, grid.V, table.groups), source, reason,
                    notes, freq)

    todo = sorted({row_force(grid, OPERATING_SPECS["Fz"].check(r)) for r in rows
                   if not (isinstance(r, Sequence) and not isinstance(r, str | bytes))}
                  - set(cache))
    if workers > 1 and len(todo) > 1:
        from shimmylab.analyses.bifurcation_set import parallel_map
        from shimmylab.model import model_spec

        found = parallel_map(row_job, [(model_spec(model), gear, float(grid.V[0]),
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
        "labels": _attr({str(r.code): r.label for r in table.regions}),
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
            "model": model.name, "gear": gear.name, "groups": _attr(list(table.groups)),
            "n_curves": len(curves), "n_faces": fc.count,
            "curves": _attr([describe_curve(c) for c in curves]),
            "rows": _attr([{"Fz_N": r.Fz, "source": r.source, "reason": r.reason,
                                 "notes": r.notes} for r in row_list]),
            "orbit_frequencies_Hz": _attr(_frequency_ranges(row_list)),
            "row_errors": _attr(row_errors),
            "faces": _attr(face_info),
            "conflicts": _attr(conflict_info),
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


def _frequency_ranges(rows: list[Row]) -> dict[str, list[float]]:
    """The frequency range (Hz) of the stable orbits of each mode over all rows."""
    out: dict[str, list[float]] = {}
    for r in rows:
        for mode, (lo, hi) in r.frequencies.items():
            a, b = out.get(mode, [np.inf, -np.inf])
            out[mode] = [min(a, lo), max(b, hi)]
    return out


def _votes(rows: list[Row], labels: np.ndarray, dist: np.ndarray,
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

