"""The first Lyapunov coefficient of :func:`shimmylab.numerics.normal_forms.first_lyapunov`
as a numba kernel, for the many points of a Hopf curve (a few µs instead of the ~0.5 ms of
the numpy route).  Same formula and normalisation; the adjoint eigenvector is the null vector
of Aᵀ − λ̄ I from a bordered solve instead of a second eigen-decomposition."""

from __future__ import annotations

import numba as nb
import numpy as np

from shimmylab.numerics.periodic._condensed import _apply_rows, _lu_rows, _upper_solve


@nb.njit(cache=True)
def solve_complex(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, bool]:
    """x with a x = b by Gaussian elimination with partial pivoting (the condensed solver's
    routines; ``a``, ``b`` kept); False if a pivot is zero or the result is not finite."""
    n = a.shape[0]
    m = a.copy()
    x = b.copy()
    piv = np.zeros(n, np.int64)
    if not _lu_rows(m, n, piv):
        return x, False
    _apply_rows(m, n, piv, x)
    _upper_solve(m, n, x)
    ok = True
    for k in range(n):
        if not (np.isfinite(x[k].real) and np.isfinite(x[k].imag)):
            ok = False
    return x, ok


@nb.njit(cache=True)
def _bilinear(b: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    n = b.shape[0]
    out = np.zeros(n, dtype=np.complex128)
    for i in range(n):
        s = 0j
        for j in range(n):
            r = 0j
            for k in range(n):
                r += b[i, j, k] * v[k]
            s += u[j] * r
        out[i] = s
    return out


@nb.njit(cache=True)
def _trilinear_vdot(p: np.ndarray, c: np.ndarray, u: np.ndarray, v: np.ndarray,
                    w: np.ndarray) -> complex:
    n = c.shape[0]
    total = 0j
    for i in range(n):
        s = 0j
        for j in range(n):
            r = 0j
            for k in range(n):
                t = 0j
                for m in range(n):
                    t += c[i, j, k, m] * w[m]
                r += v[k] * t
            s += u[j] * r
        total += np.conj(p[i]) * s
    return total


@nb.njit(cache=True)
def first_lyapunov_k(a: np.ndarray, b: np.ndarray, c: np.ndarray, q: np.ndarray,
                     lam: complex) -> tuple[float, float]:
    """(l1, scale) at a Hopf point: Jacobian ``a`` (n, n), second and third derivatives
    ``b`` (n, n, n), ``c`` (n, n, n, n), eigenvector ``q`` of the eigenvalue ``lam`` ≈ iω
    (any scaling); ``scale`` is the size of the terms.  NaN where a solve is singular (a
    zero or a double eigenvalue)."""
    n = a.shape[0]
    om = lam.imag
    norm = 0.0
    big = 0
    for i in range(n):
        norm += q[i].real ** 2 + q[i].imag ** 2
        if abs(q[i]) > abs(q[big]):
            big = i
    q = q / np.sqrt(norm)
    q = q * (np.conj(q[big]) / abs(q[big]))  # largest component real and positive
    qb = np.conj(q)
    m = np.zeros((n + 1, n + 1), dtype=np.complex128)  # adjoint: [Aᵀ − λ̄ I, q; qᴴ, 0]
    for i in range(n):
        for k in range(n):
            m[i, k] = a[k, i]
        m[i, i] -= np.conj(lam)
        m[i, n] = q[i]
        m[n, i] = qb[i]
    rhs = np.zeros(n + 1, dtype=np.complex128)
    rhs[n] = 1.0
    sol, ok1 = solve_complex(m, rhs)
    p = sol[:n].copy()
    pq = 0j
    for i in range(n):
        pq += np.conj(p[i]) * q[i]
    p = p / np.conj(pq)
    ac = a.astype(np.complex128)
    h11, ok2 = solve_complex(ac, _bilinear(b, q, qb))
    shifted = -ac
    for i in range(n):
        shifted[i, i] += 2j * om
    h20, ok3 = solve_complex(shifted, _bilinear(b, q, q))
    if not (ok1 and ok2 and ok3) or pq == 0:
        return np.nan, np.nan
    t1 = _trilinear_vdot(p, c, q, q, qb)
    t2 = 0j
    t3 = 0j
    b1 = _bilinear(b, q, h11)
    b2 = _bilinear(b, qb, h20)
    for i in range(n):
        t2 += np.conj(p[i]) * b1[i]
        t3 += np.conj(p[i]) * b2[i]
    l1 = (t1 - 2.0 * t2 + t3).real / (2.0 * om)
    scale = (abs(t1) + 2.0 * abs(t2) + abs(t3)) / (2.0 * om)
    return l1, scale
