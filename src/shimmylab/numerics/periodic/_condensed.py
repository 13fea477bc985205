"""The bordered collocation system solved by condensation of parameters (numba kernels).

The Newton matrix of :class:`~shimmylab.numerics.periodic.collocation.PeriodicProblem`,
bordered by one row, has the structure AUTO exploits (Doedel, Keller & Kernévez 1991, Int.
J. Bifurcation and Chaos 1, §3; the AUTO-07p manual): per mesh interval j a block of m·n
collocation rows in the node values of that interval and in w = (T, μ); n periodicity rows
x(0) − x(1); and two dense rows (the phase condition and the bordering row).  It is solved
in three stages, all by Gaussian elimination with partial pivoting on rows:

1. *condensation*: in each interval the (m − 1)·n interior node values are eliminated with
   (m − 1)·n of its rows, leaving n rows in the mesh-point values v_j, v_(j+1) and w;
2. *the chain*: v_1, …, v_(ntst−1) are eliminated one after another from the pair of
   condensed blocks that share them (structured elimination as in AUTO's solver; Wright
   1992, "Stable parallel algorithms for two-point boundary value problems", SIAM J. Sci.
   Stat. Comput. 13), leaving n rows in (v_0, v_ntst, w);
3. the remaining (2n + 2)-square system: those rows, periodicity and the two dense rows,
   whose entries on every eliminated unknown are removed by the pivot rows of the stage
   that eliminates it.

The cost is linear in ntst with small dense blocks; the factors are kept so that a chord
step or a tangent costs one sweep over the stored blocks.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def _lu_rows(a: np.ndarray, ncols: int, piv: np.ndarray) -> bool:
    """Gaussian elimination with row pivoting of the first ``ncols`` columns of ``a``
    (r × c, r ≥ ncols), applied to all its columns; the multipliers of step k are kept
    below the diagonal of column k, at the positions the rows had at that step (so that
    :func:`_apply_rows` replays the steps in order).  False if a pivot column is exactly
    zero."""
    r, c = a.shape
    for k in range(ncols):
        p = k
        best = abs(a[k, k])
        for i in range(k + 1, r):
            v = abs(a[i, k])
            if v > best:
                best = v
                p = i
        piv[k] = p
        if best == 0.0:
            return False
        if p != k:  # (the multipliers of earlier columns stay with their positions)
            for q in range(k, c):
                t = a[k, q]
                a[k, q] = a[p, q]
                a[p, q] = t
        inv = 1.0 / a[k, k]
        for i in range(k + 1, r):
            lk = a[i, k] * inv
            a[i, k] = lk
            if lk != 0.0:
                for q in range(k + 1, c):
                    a[i, q] -= lk * a[k, q]
    return True


@nb.njit(cache=True)
def _apply_rows(a: np.ndarray, ncols: int, piv: np.ndarray, b: np.ndarray) -> None:
    """The row operations of :func:`_lu_rows` on a right-hand side ``b`` (in place)."""
    r = a.shape[0]
    for k in range(ncols):
        p = piv[k]
        if p != k:
            t = b[k]
            b[k] = b[p]
            b[p] = t
        bk = b[k]
        if bk != 0.0:
            for i in range(k + 1, r):
                b[i] -= a[i, k] * bk


@nb.njit(cache=True)
def _upper_solve(a: np.ndarray, k: int, b: np.ndarray) -> None:
    """b ← U⁻¹ b for the upper triangle U of the leading k × k block of ``a``."""
    for i in range(k - 1, -1, -1):
        s = b[i]
        for q in range(i + 1, k):
            s -= a[i, q] * b[q]
        b[i] = s / a[i, i]


@nb.njit(cache=True)
def _eliminate_dense(a: np.ndarray, k: int, g: np.ndarray, y: np.ndarray) -> None:
    """Remove from the dense rows ``g`` (2 × k) their entries on the k pivot columns of
    ``a``: y solves y U = g (U the leading upper triangle); the caller subtracts y times the
    pivot rows from the other columns.  ``g`` is overwritten by y."""
    for r in range(g.shape[0]):
        for i in range(k):
            s = g[r, i]
            for q in range(i):
                s -= y[r, q] * a[q, i]
            y[r, i] = s / a[i, i]


@nb.njit(cache=True)
def factor(blocks: np.ndarray, extra: np.ndarray, phase: np.ndarray, border: np.ndarray,
           n: int, m: int, local: np.ndarray, piv_local: np.ndarray, y_local: np.ndarray,
           chain: np.ndarray, piv_chain: np.ndarray, y_chain: np.ndarray, final: np.ndarray,
           piv_final: np.ndarray) -> bool:
    """Factorise; results in the preallocated arrays (see :class:`CondensedSolver`).

    ``blocks`` (ntst, m n, (m+1) n): ∂(collocation)/∂(node values) per interval;
    ``extra`` (ntst, m n, 2): their columns for T and μ; ``phase`` (nodes·n,): the phase
    row; ``border`` (nodes·n + 2,): the bordering row.  False if exactly singular.
    """
    ntst = blocks.shape[0]
    mi = (m - 1) * n  # interior unknowns per interval
    nodes = ntst * m + 1
    g = np.zeros((2, nodes * n + 2))
    g[0, :nodes * n] = phase
    g[1, :] = border
    w0 = nodes * n
    gi = np.empty((2, max(mi, n)))  # the dense rows' entries on the unknowns eliminated
    # 1. condensation: columns [interior | v_j | v_(j+1) | T, μ]
    for j in range(ntst):
        a = local[j]
        base = j * m * n
        for r in range(m * n):
            for q in range(mi):
                a[r, q] = blocks[j, r, n + q]
            for q in range(n):
                a[r, mi + q] = blocks[j, r, q]
                a[r, mi + n + q] = blocks[j, r, m * n + q]
            a[r, mi + 2 * n] = extra[j, r, 0]
            a[r, mi + 2 * n + 1] = extra[j, r, 1]
        if not _lu_rows(a, mi, piv_local[j]):
            return False
        if mi > 0:
            for r in range(2):
                for q in range(mi):
                    gi[r, q] = g[r, base + n + q]
            y = y_local[j]
            _eliminate_dense(a, mi, gi[:, :mi], y)
            for r in range(2):
                for q in range(mi):
                    g[r, base + n + q] = 0.0
                for q in range(mi):
                    yq = y[r, q]
                    if yq != 0.0:
                        for c in range(n):
                            g[r, base + c] -= yq * a[q, mi + c]
                            g[r, base + m * n + c] -= yq * a[q, mi + n + c]
                        g[r, w0] -= yq * a[q, mi + 2 * n]
                        g[r, w0 + 1] -= yq * a[q, mi + 2 * n + 1]
    # 2. the chain: s has columns [v_j | v_0 | v_(j+1) | T, μ]
    cur = np.empty((n, 2 * n + 2))  # rows in [v_0 | v_cur | T, μ]
    for r in range(n):
        for q in range(2 * n + 2):
            cur[r, q] = local[0, mi + r, mi + q]
    for j in range(1, ntst):
        s = chain[j]
        s[:, :] = 0.0
        for r in range(n):
            for q in range(n):
                s[r, q] = cur[r, n + q]
                s[r, n + q] = cur[r, q]
                s[n + r, q] = local[j, mi + r, mi + q]
                s[n + r, 2 * n + q] = local[j, mi + r, mi + n + q]
            for q in range(2):
                s[r, 3 * n + q] = cur[r, 2 * n + q]
                s[n + r, 3 * n + q] = local[j, mi + r, mi + 2 * n + q]
        if not _lu_rows(s, n, piv_chain[j]):
            return False
        for r in range(n):
            for q in range(n):
                cur[r, q] = s[n + r, n + q]
                cur[r, n + q] = s[n + r, 2 * n + q]
            for q in range(2):
                cur[r, 2 * n + q] = s[n + r, 3 * n + q]
        vj = j * m * n
        for r in range(2):
            for q in range(n):
                gi[r, q] = g[r, vj + q]
        y = y_chain[j]
        _eliminate_dense(s, n, gi[:, :n], y)
        for r in range(2):
            for q in range(n):
                g[r, vj + q] = 0.0
            for q in range(n):
                yq = y[r, q]
                if yq != 0.0:
                    for c in range(n):
                        g[r, c] -= yq * s[q, n + c]
                        g[r, vj + m * n + c] -= yq * s[q, 2 * n + c]
                    g[r, w0] -= yq * s[q, 3 * n]
                    g[r, w0 + 1] -= yq * s[q, 3 * n + 1]
    # 3. the final system in [v_0 | v_ntst | T, μ]
    last = (nodes - 1) * n
    final[:, :] = 0.0
    for r in range(n):
        for q in range(2 * n + 2):
            final[r, q] = cur[r, q]
        final[n + r, r] = 1.0
        final[n + r, n + r] = -1.0
    for r in range(2):
        for q in range(n):
            final[2 * n + r, q] = g[r, q]
            final[2 * n + r, n + q] = g[r, last + q]
        final[2 * n + r, 2 * n] = g[r, w0]
        final[2 * n + r, 2 * n + 1] = g[r, w0 + 1]
    if not _lu_rows(final, 2 * n + 2, piv_final):
        return False
    return True


@nb.njit(cache=True)
def solve(b: np.ndarray, n: int, m: int, local: np.ndarray, piv_local: np.ndarray,
          y_local: np.ndarray, chain: np.ndarray, piv_chain: np.ndarray,
          y_chain: np.ndarray, final: np.ndarray, piv_final: np.ndarray) -> np.ndarray:
    """x with A x = b for the factors of :func:`factor` (b: collocation rows, periodicity,
    phase, border; x: node values, T, μ)."""
    ntst = local.shape[0]
    mi = (m - 1) * n
    nodes = ntst * m + 1
    x = np.zeros(nodes * n + 2)
    r0 = ntst * m * n
    g = np.array([b[r0 + n], b[r0 + n + 1]])
    rhs = np.empty((ntst, m * n))
    for j in range(ntst):
        bj = rhs[j]
        for r in range(m * n):
            bj[r] = b[j * m * n + r]
        _apply_rows(local[j], mi, piv_local[j], bj)
        for r in range(2):
            for q in range(mi):
                g[r] -= y_local[j, r, q] * bj[q]
    cur = np.empty(n)
    for r in range(n):
        cur[r] = rhs[0, mi + r]
    pivots = np.empty((ntst, n))
    sb = np.empty(2 * n)
    for j in range(1, ntst):
        for r in range(n):
            sb[r] = cur[r]
            sb[n + r] = rhs[j, mi + r]
        _apply_rows(chain[j], n, piv_chain[j], sb)
        for r in range(n):
            pivots[j, r] = sb[r]
            cur[r] = sb[n + r]
        for r in range(2):
            for q in range(n):
                g[r] -= y_chain[j, r, q] * sb[q]
    fb = np.empty(2 * n + 2)
    for r in range(n):
        fb[r] = cur[r]
        fb[n + r] = b[r0 + r]
    fb[2 * n] = g[0]
    fb[2 * n + 1] = g[1]
    _apply_rows(final, 2 * n + 2, piv_final, fb)
    _upper_solve(final, 2 * n + 2, fb)
    last = (nodes - 1) * n
    w0 = nodes * n
    for q in range(n):
        x[q] = fb[q]
        x[last + q] = fb[n + q]
    x[w0] = fb[2 * n]
    x[w0 + 1] = fb[2 * n + 1]
    v = np.empty(max(mi, n))
    for j in range(ntst - 1, 0, -1):  # v_j from the pivot rows of the chain
        s = chain[j]
        vj = j * m * n
        for r in range(n):
            acc = pivots[j, r]
            for q in range(n):
                acc -= s[r, n + q] * x[q] + s[r, 2 * n + q] * x[vj + m * n + q]
            acc -= s[r, 3 * n] * x[w0] + s[r, 3 * n + 1] * x[w0 + 1]
            v[r] = acc
        _upper_solve(s, n, v[:n])
        for q in range(n):
            x[vj + q] = v[q]
    if mi > 0:
        for j in range(ntst):  # the interior from the pivot rows of the condensation
            a = local[j]
            base = j * m * n
            for r in range(mi):
                acc = rhs[j, r]
                for q in range(n):
                    acc -= a[r, mi + q] * x[base + q] + a[r, mi + n + q] * x[base + m * n + q]
                acc -= a[r, mi + 2 * n] * x[w0] + a[r, mi + 2 * n + 1] * x[w0 + 1]
                v[r] = acc
            _upper_solve(a, mi, v[:mi])
            for q in range(mi):
                x[base + n + q] = v[q]
    return x


class CondensedSolver:
    """x ↦ A⁻¹ x for one bordered collocation matrix (see the module docstring); raises
    ``numpy.linalg.LinAlgError`` on construction if it is exactly singular."""

    def __init__(self, blocks: np.ndarray, extra: np.ndarray, phase: np.ndarray,
                 border: np.ndarray, n: int, m: int) -> None:
        ntst = blocks.shape[0]
        mi = (m - 1) * n
        self._shape = (n, m)
        self._factors = (
            np.empty((ntst, m * n, mi + 2 * n + 2)), np.zeros((ntst, max(mi, 1)), np.int64),
            np.zeros((ntst, 2, max(mi, 1))),
            np.zeros((ntst, 2 * n, 3 * n + 2)), np.zeros((ntst, n), np.int64),
            np.zeros((ntst, 2, n)),
            np.empty((2 * n + 2, 2 * n + 2)), np.zeros(2 * n + 2, np.int64))
        ok = factor(np.ascontiguousarray(blocks, dtype=float),
                    np.ascontiguousarray(extra, dtype=float),
                    np.ascontiguousarray(phase, dtype=float),
                    np.ascontiguousarray(border, dtype=float), n, m, *self._factors)
        if not ok or not np.all(np.isfinite(self._factors[6])):
            raise np.linalg.LinAlgError("singular bordered collocation matrix")

    def __call__(self, b: np.ndarray) -> np.ndarray:
        return solve(np.ascontiguousarray(b, dtype=float), *self._shape, *self._factors)
