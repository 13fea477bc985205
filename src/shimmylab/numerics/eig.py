"""Eigenvalues and eigenvectors of many small matrices at once.

LAPACK's ``geev`` (behind ``numpy.linalg.eig``) costs about 10 µs per 5 × 5 matrix, mostly
overhead, which makes a 400 × 400 stability map take two seconds.  For small matrices this
module computes

1. the characteristic polynomial by the Faddeev–LeVerrier recursion (batched matrix products),
2. its roots by the Aberth–Ehrlich simultaneous iteration (cubic convergence), started on a
   circle of the Cauchy-bound radius, then one Newton polish on the polynomial,
3. each eigenvector as the null vector of ``A − λI`` by Gaussian elimination with complete
   pivoting,

compiled with numba over the batch in parallel (:mod:`shimmylab.numerics._eig_kernels`,
loaded on first use).  Batches of fewer than :data:`COMPILED_FROM` matrices go to LAPACK
directly: there the call overhead is small, and a short command need not load numba.
Matrices whose roots do not converge, or whose eigen-residual ``|A v − λ v| / (|A| |v|)``
exceeds ``1e-8``, are recomputed by LAPACK, so the result is never worse than
``numpy.linalg.eig`` beyond that residual.  The
characteristic-polynomial route loses accuracy for clustered or widely spread eigenvalues —
hence the residual check — and is meant for matrices up to about 8 × 8.

References: Bini, "Numerical computation of polynomial zeros by means of Aberth's method",
Numer. Algorithms 13 (1996); Faddeev & Faddeeva, Computational Methods of Linear Algebra (1963).
"""

from __future__ import annotations

import numpy as np

COMPILED_FROM = 2048
"""Batches of at least this many matrices use the compiled kernels; smaller ones LAPACK."""

def charpoly(a: np.ndarray) -> np.ndarray:
    """Coefficients c (…, n+1) of det(λI − A) = Σ c_k λ^(n−k), c_0 = 1 (Faddeev–LeVerrier),
    by the same compiled kernel the batched solver uses."""
    from shimmylab.numerics._eig_kernels import _charpoly1

    a = np.asarray(a, dtype=float)
    n = a.shape[-1]
    flat = np.ascontiguousarray(a.reshape(-1, n, n))
    c = np.empty((flat.shape[0], n + 1))
    for b in range(flat.shape[0]):
        _charpoly1(flat[b], c[b])
    return c.reshape(a.shape[:-2] + (n + 1,))


def eig(a: np.ndarray, compiled: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues and unit eigenvectors of a stack of small real matrices.

    Parameters
    ----------
    a
        Real matrices, shape ``(..., n, n)``.
    compiled
        Use the compiled kernels (True) or LAPACK (False); default: the kernels from
        :data:`COMPILED_FROM` matrices on.

    Returns
    -------
    w, v
        Eigenvalues ``(..., n)`` and unit eigenvectors as columns ``(..., n, n)``, in no
        particular order, as ``numpy.linalg.eig``.

    Notes
    -----
    Along the last batch axis each matrix's roots start from its neighbour's, so ordering a
    parameter grid with the fastest-varying parameter last makes the iteration converge in a
    few steps.
    """
    a = np.asarray(a, dtype=float)
    shape, n = a.shape[:-2], a.shape[-1]
    cols = shape[-1] if shape else 1
    grid = np.ascontiguousarray(a.reshape(-1, cols, n, n))
    if not np.all(np.isfinite(grid)):
        raise ValueError("eig: matrix entries must be finite")
    if not (grid.shape[0] * grid.shape[1] >= COMPILED_FROM if compiled is None else compiled):
        w_l, v_l = np.linalg.eig(grid)
        return w_l.reshape(shape + (n,)), v_l.reshape(shape + (n, n))
    from shimmylab.numerics._eig_kernels import _batch

    w = np.empty(grid.shape[:3], np.complex128)
    v = np.empty(grid.shape, np.complex128)
    ok = np.empty(grid.shape[:2], np.bool_)
    if grid.size:
        _batch(grid, w, v, ok)
    bad = ~ok
    if bad.any():
        w[bad], v[bad] = np.linalg.eig(grid[bad])
    return w.reshape(shape + (n,)), v.reshape(shape + (n, n))
