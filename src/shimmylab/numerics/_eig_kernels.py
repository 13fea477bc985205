"""The compiled kernels of :mod:`shimmylab.numerics.eig` (numba), in a module of their own so
that numba is loaded only when a batch is large enough to need them."""

from __future__ import annotations

import numba as nb
import numpy as np

_MAX_ITER = 80
RESIDUAL_TOL = 1e-8
"""Matrices whose eigen-residual exceeds this (relative) are recomputed by LAPACK."""


@nb.njit(cache=True, inline="always")
def _abs2(z: complex) -> float:
    return z.real * z.real + z.imag * z.imag


@nb.njit(cache=True)
def _horner(c: np.ndarray, z: complex) -> tuple[complex, complex]:
    p = complex(c[0])
    dp = 0j
    for k in range(1, c.shape[0]):
        dp = dp * z + p
        p = p * z + c[k]
    return p, dp


@nb.njit(cache=True)
def _charpoly1(a: np.ndarray, c: np.ndarray) -> None:
    n = a.shape[0]
    m = np.zeros((n, n))
    am = np.empty((n, n))
    c[0] = 1.0
    for k in range(1, n + 1):
        for i in range(n):  # m <- a @ m + c[k-1] I
            for j in range(n):
                s = 0.0
                for q in range(n):
                    s += a[i, q] * m[q, j]
                am[i, j] = s
        for i in range(n):
            for j in range(n):
                m[i, j] = am[i, j]
            m[i, i] += c[k - 1]
        tr = 0.0
        for i in range(n):
            for q in range(n):
                tr += a[i, q] * m[q, i]
        c[k] = -tr / k


@nb.njit(cache=True)
def _aberth(c: np.ndarray, roots: np.ndarray, warm: bool) -> bool:
    n = c.shape[0] - 1
    if not warm:
        bound = 0.0
        for k in range(1, n + 1):
            bound = max(bound, abs(c[k]) ** (1.0 / k))
        radius = 2.0 * bound + 1e-300
        for k in range(n):
            angle = 2.0 * np.pi * k / n + 0.4
            roots[k] = radius * complex(np.cos(angle), np.sin(angle))
    for _ in range(_MAX_ITER):
        biggest = 0.0
        for k in range(n):
            p, dp = _horner(c, roots[k])
            if p == 0:
                continue
            ratio = p / dp if dp != 0 else p
            s = 0j
            for j in range(n):
                if j != k:
                    d = roots[k] - roots[j]
                    if d != 0:
                        s += 1.0 / d
            step = ratio / (1.0 - ratio * s)
            roots[k] -= step
            biggest = max(biggest, _abs2(step) / (_abs2(roots[k]) + 1e-300))
        if biggest < 1e-28:
            break
    else:
        return False
    for k in range(n):  # Newton polish; real roots of a real polynomial made real
        p, dp = _horner(c, roots[k])
        if dp != 0:
            roots[k] -= p / dp
        if abs(roots[k].imag) <= 1e-13 * abs(roots[k]):
            roots[k] = complex(roots[k].real, 0.0)
    return True


@nb.njit(cache=True)
def _null_vector(a: np.ndarray, lam: complex, v: np.ndarray) -> None:
    n = a.shape[0]
    m = np.empty((n, n), np.complex128)
    for i in range(n):
        for j in range(n):
            m[i, j] = a[i, j]
        m[i, i] -= lam
    cols = np.arange(n)
    for k in range(n - 1):  # elimination with complete pivoting
        pi, pj, best = k, k, -1.0
        for i in range(k, n):
            for j in range(k, n):
                if _abs2(m[i, j]) > best:
                    best, pi, pj = _abs2(m[i, j]), i, j
        for j in range(n):
            m[k, j], m[pi, j] = m[pi, j], m[k, j]
        for i in range(n):
            m[i, k], m[i, pj] = m[i, pj], m[i, k]
        cols[k], cols[pj] = cols[pj], cols[k]
        if m[k, k] == 0:
            continue
        for i in range(k + 1, n):
            f = m[i, k] / m[k, k]
            for j in range(k, n):
                m[i, j] -= f * m[k, j]
    y = np.zeros(n, np.complex128)  # back substitution with the last unknown set to 1
    y[n - 1] = 1.0
    for k in range(n - 2, -1, -1):
        s = 0j
        for j in range(k + 1, n):
            s += m[k, j] * y[j]
        y[k] = -s / m[k, k] if m[k, k] != 0 else 0.0
    norm = 0.0
    for k in range(n):
        norm += _abs2(y[k])
    norm = np.sqrt(norm)
    for k in range(n):
        v[cols[k]] = y[k] / norm


@nb.njit(cache=True, parallel=True)
def _batch(a: np.ndarray, w: np.ndarray, v: np.ndarray, ok: np.ndarray) -> None:
    """a: (rows, cols, n, n); along a row each matrix starts from its neighbour's roots."""
    n = a.shape[-1]
    for r in nb.prange(a.shape[0]):
        roots = np.empty(n, np.complex128)
        c = np.empty(n + 1)
        col = np.empty(n, np.complex128)
        warm = False
        for q in range(a.shape[1]):
            m = a[r, q]
            _charpoly1(m, c)
            good = _aberth(c, roots, warm)
            if not good and warm:
                good = _aberth(c, roots, False)
            warm = good
            scale = 0.0
            for i in range(n):
                for j in range(n):
                    scale = max(scale, abs(m[i, j]))
            for k in range(n):
                lam = roots[k]
                done = False
                if lam.imag < 0:  # conjugate of an earlier root: conjugate vector
                    for k2 in range(k):
                        if roots[k2] == lam.conjugate():
                            for i in range(n):
                                v[r, q, i, k] = v[r, q, i, k2].conjugate()
                            done = True
                            break
                if not done:
                    _null_vector(m, lam, col)
                    for i in range(n):
                        v[r, q, i, k] = col[i]
                res = 0.0
                for i in range(n):
                    s = -lam * v[r, q, i, k]
                    for j in range(n):
                        s += m[i, j] * v[r, q, j, k]
                    res = max(res, abs(s))
                if not res <= RESIDUAL_TOL * (scale + abs(lam) + 1e-300):
                    good = False
                w[r, q, k] = lam
            ok[r, q] = good
