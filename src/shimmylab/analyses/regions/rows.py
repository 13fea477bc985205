"""One-parameter rows of a map: diagrams in V at the force of a pixel row, and the stable
attractors they show at each speed.

Along a row, straight rolling is an attractor where the equilibrium branch is stable,
the shimmy of a mode group where an orbit branch of that mode is stable (any of the orbits
of a branch that folds back in V); an orbit branch that repeats another is left out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.regions.geometry import Grid
from shimmylab.analyses.regions.table import DEFAULT_TABLE, RegionTable
from shimmylab.errors import InputError
from shimmylab.model.params import Gear
from shimmylab.results import Branch

if TYPE_CHECKING:
    from shimmylab.model.base import Model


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
    diagram_force(branches)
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


def diagram_force(branches: Any) -> float:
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
class Row:
    """One row of a map.

    Attributes
    ----------
    Fz
        Vertical force of the diagram, N.
    j
        Index of its pixel row.
    bits
        Attractor bits at each pixel column (:func:`attractors_along`).
    source
        ``"given"`` or ``"computed"`` (for a face no given row crosses).
    reason
        Why a computed row was added (the face it was added for).
    notes
        Remarks on the diagram, e.g. repeated branches left out (:func:`row_notes`).
    frequencies
        Frequency range (Hz) of the stable orbits of each mode.
    """

    Fz: float
    j: int
    bits: np.ndarray
    source: str
    reason: str = ""
    notes: list[str] = field(default_factory=list)
    frequencies: dict[str, list[float]] = field(default_factory=dict)


def row_notes(branches: Sequence[Branch]) -> tuple[list[str], dict[str, list[float]]]:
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


def row_diagram(model: Model, gear: Gear, grid: Grid, Fz: float) -> list[Branch]:
    """The diagram in V of a row at ``Fz`` (N) across the grid's window."""
    from shimmylab.analyses.one_param import diagram

    return diagram(model, gear, "V", float(grid.V[0]), float(grid.V[-1]), Fz=Fz)


def row_job(spec: Any, gear: Gear, v0: float, v1: float, fz: float) -> list[Branch]:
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

