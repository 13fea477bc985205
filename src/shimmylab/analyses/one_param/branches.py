"""Computed branches joined and compared: two runs from one point in opposite directions
joined into one branch (:func:`join_branches`), and an orbit branch recognised on known
ones, through the same orbits at the same parameter values (:func:`on_known`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from shimmylab.results import Branch


def join_branches(backward: Branch, forward: Branch) -> Branch:
    """One branch from two runs that start at the same point in opposite directions:
    ``backward`` reversed, then ``forward`` without its (shared) first point."""
    k = len(backward)
    cols = {}
    for name, a in backward.columns.items():
        b = forward.columns[name]
        if name == "arclength":
            cols[name] = np.concatenate([-a[::-1], b[1:]])
            continue
        width = max(a.shape[1] if a.ndim > 1 else 0, b.shape[1] if b.ndim > 1 else 0)
        if a.ndim > 1 and a.shape[1] != b.shape[1]:  # profiles of different lengths
            pad = [(0, 0), (0, width - a.shape[1])] + [(0, 0)] * (a.ndim - 2)
            a = np.pad(a, pad, constant_values=np.nan)
            pad = [(0, 0), (0, width - b.shape[1])] + [(0, 0)] * (b.ndim - 2)
            b = np.pad(b, pad, constant_values=np.nan)
        cols[name] = np.concatenate([a[::-1], b[1:]])
    specials = [replace(sp, index=k - 1 - sp.index)
                for sp in reversed(backward.special_points)]
    specials += [replace(sp, index=k - 1 + sp.index) for sp in forward.special_points]
    message = f"backward: {backward.message}; forward: {forward.message}"
    return Branch(forward.kind, forward.model_name, forward.gear_name, forward.parameter, cols,
                  specials, forward.stop, message, dict(forward.attrs))


def duplicate(branch: Branch, known: list[Branch], rtol: float = 2e-3) -> bool:
    """True if a known orbit branch at the same force passes through the orbits of
    ``branch`` at its first and middle points: at the same V (interpolated along the known
    branch) with the same period and size to ``rtol``."""
    return on_known(branch, sorted({0, len(branch) // 2}), known, rtol)


def on_known(branch: Branch, rows: list[int], known: list[Branch],
             rtol: float = 2e-3) -> bool:
    """True if one ``known`` orbit branch in the same parameter, at the same other
    operating values (V, Fz), passes through the orbits of ``branch`` at ``rows``."""
    par = branch.parameter
    for b in known:
        if b.kind != "periodic" or b.parameter != par or not len(b):
            continue
        if any(abs(b[q][0] - branch[q][0]) > 1e-6 * max(abs(branch[q][0]), 1.0)
               for q in ("V", "Fz") if q != par and q in b.columns and q in branch.columns):
            continue
        if all(_passes_through(b, float(branch[par][i]), float(branch["period_s"][i]),
                               float(np.max(branch["max_abs"][i])), rtol) for i in rows):
            return True
    return False


def _passes_through(b: Branch, v: float, period: float, size: float, rtol: float) -> bool:
    """Whether branch ``b`` has an orbit at ``b.parameter = v`` (linear interpolation
    between its points) with this period and largest state amplitude, to ``rtol``."""
    vs, ts = b[b.parameter], b["period_s"]
    sizes = np.max(b["max_abs"], axis=1)
    for i in np.nonzero((vs[:-1] - v) * (vs[1:] - v) <= 0)[0]:
        dv = vs[i + 1] - vs[i]
        w = 0.0 if dv == 0 else (v - vs[i]) / dv
        t = ts[i] + w * (ts[i + 1] - ts[i])
        a = sizes[i] + w * (sizes[i + 1] - sizes[i])
        if abs(t - period) < rtol * period and abs(a - size) < 10 * rtol * max(size, 1e-12):
            return True
    return False
