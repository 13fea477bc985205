"""The extended Hopf system of :mod:`.hopf_curve` compiled with a model's kernels (numba).

This module is a template: :func:`~shimmylab.numerics.continuation.hopf_curve.compiled_system`
replaces the block between ``# <kernels>`` and ``# </kernels>`` by an import of a model's
scalar kernels (``rhs_k``, ``jac_k``, ``jac_p_k``, ``d2_k``, ``d3_k``, ``jac_xp_k``, each
``(t, x, p, out)``), writes the result to the cache folder and imports it, so that numba
caches the machine code on disk.  As it stands it is importable (a zero vector field).

Every function takes u = (x, v_r, v_i, ω, μ₁, μ₂), the parameter vector ``p`` (μ₁, μ₂ are
put at ``i1``, ``i2`` of a copy) and the normalisation vector ``c``.
"""

import numpy as np
from numba import njit

from shimmylab.numerics._lyapunov_kernel import first_lyapunov_k
from shimmylab.numerics.periodic._condensed import _apply_rows, _lu_rows, _upper_solve


# fmt: off
# <kernels>
@njit(cache=True)
def _f(t, x, p, out):  # replaced by the kernel imports when generated
    out[:] = 0.0
@njit(cache=True)
def _f_x(t, x, p, out):
    out[:] = 0.0
@njit(cache=True)
def _f_p(t, x, p, out):
    out[:] = 0.0
@njit(cache=True)
def _f_xx(t, x, p, out):
    out[:] = 0.0
@njit(cache=True)
def _f_xxx(t, x, p, out):
    out[:] = 0.0
@njit(cache=True)
def _f_xp(t, x, p, out):
    out[:] = 0.0
# </kernels>
# fmt: on


@njit(cache=True)
def _point(u, p, i1, i2, n):
    q = p.copy()
    q[i1] = u[3 * n + 1]
    q[i2] = u[3 * n + 2]
    return u[:n].copy(), q


@njit(cache=True)
def residual(u, p, i1, i2, c, out):
    """F(u) into ``out`` (3n + 2)."""
    n = c.shape[0]
    x, q = _point(u, p, i1, i2, n)
    f = np.empty(n)
    j = np.empty((n, n))
    _f(0.0, x, q, f)
    _f_x(0.0, x, q, j)
    om = u[3 * n]
    for i in range(n):
        out[i] = f[i]
        a = 0.0
        b = 0.0
        for k in range(n):
            a += j[i, k] * u[n + k]
            b += j[i, k] * u[2 * n + k]
        out[n + i] = a + om * u[2 * n + i]
        out[2 * n + i] = b - om * u[n + i]
    s = 0.0
    t = 0.0
    for k in range(n):
        s += c[k] * u[n + k]
        t += c[k] * u[2 * n + k]
    out[3 * n] = s - 1.0
    out[3 * n + 1] = t


@njit(cache=True)
def jacobian(u, p, i1, i2, c, out):
    """∂F/∂u into the first 3n + 2 rows of ``out`` (3n + 3 columns)."""
    n = c.shape[0]
    m = p.shape[0]
    x, q = _point(u, p, i1, i2, n)
    j = np.empty((n, n))
    fp = np.empty((n, m))
    h = np.empty((n, n, n))
    fxp = np.empty((n, n, m))
    _f_x(0.0, x, q, j)
    _f_p(0.0, x, q, fp)
    _f_xx(0.0, x, q, h)
    _f_xp(0.0, x, q, fxp)
    om = u[3 * n]
    for r in range(3 * n + 2):
        for k in range(3 * n + 3):
            out[r, k] = 0.0
    for i in range(n):
        out[i, 3 * n + 1] = fp[i, i1]
        out[i, 3 * n + 2] = fp[i, i2]
        a1 = 0.0
        a2 = 0.0
        b1 = 0.0
        b2 = 0.0
        for k in range(n):
            out[i, k] = j[i, k]
            out[n + i, n + k] = j[i, k]
            out[2 * n + i, 2 * n + k] = j[i, k]
            hr = 0.0
            hi = 0.0
            for ell in range(n):
                hr += h[i, k, ell] * u[n + ell]
                hi += h[i, k, ell] * u[2 * n + ell]
            out[n + i, k] = hr
            out[2 * n + i, k] = hi
            a1 += fxp[i, k, i1] * u[n + k]
            a2 += fxp[i, k, i2] * u[n + k]
            b1 += fxp[i, k, i1] * u[2 * n + k]
            b2 += fxp[i, k, i2] * u[2 * n + k]
        out[n + i, 2 * n + i] = om
        out[n + i, 3 * n] = u[2 * n + i]
        out[n + i, 3 * n + 1] = a1
        out[n + i, 3 * n + 2] = a2
        out[2 * n + i, n + i] = -om
        out[2 * n + i, 3 * n] = -u[n + i]
        out[2 * n + i, 3 * n + 1] = b1
        out[2 * n + i, 3 * n + 2] = b2
    for k in range(n):
        out[3 * n, n + k] = c[k]
        out[3 * n + 1, 2 * n + k] = c[k]


@njit(cache=True)
def bordered(u, p, i1, i2, c, row, a, piv):
    """[∂F/∂u; rowᵀ] into ``a`` (3n + 3 square), LU-factorised in place with partial
    pivoting (the condensed solver's elimination; the steps in ``piv``); False if a pivot
    is zero or not finite."""
    jacobian(u, p, i1, i2, c, a)
    size = a.shape[0]
    for k in range(size):
        a[size - 1, k] = row[k]
    if not _lu_rows(a, size, piv):
        return False
    for k in range(size):
        if not np.isfinite(a[k, k]):
            return False
    return True


@njit(cache=True)
def lu_solve(a, piv, b, x):
    """x with A x = b from the factors of :func:`bordered` (into ``x``)."""
    for k in range(a.shape[0]):
        x[k] = b[k]
    _apply_rows(a, a.shape[0], piv, x)
    _upper_solve(a, a.shape[0], x)


@njit(cache=True)
def lyapunov(x, p, q, lam):
    """(l1, scale) of :func:`~shimmylab.numerics._lyapunov_kernel.first_lyapunov_k` at the
    equilibrium ``x`` of parameters ``p``, eigenvector ``q`` of the eigenvalue ``lam``."""
    n = x.shape[0]
    j = np.empty((n, n))
    h = np.empty((n, n, n))
    t = np.empty((n, n, n, n))
    _f_x(0.0, x, p, j)
    _f_xx(0.0, x, p, h)
    _f_xxx(0.0, x, p, t)
    return first_lyapunov_k(j, h, t, q, lam)


@njit(cache=True)
def state_jacobian(x, p, out):
    """∂f/∂x at (x, p) into ``out``."""
    _f_x(0.0, x, p, out)


@njit(cache=True)
def point(x, p, omega, wr, wi, vr, lam, vec):
    """The measurements of a point of the curve from LAPACK's real eigen-decomposition of
    ∂f/∂x (dgeev: ``wr``, ``wi``, ``vr``): the eigenvalues ``lam`` and eigenvectors ``vec``
    as numpy.linalg.eig gives them (filled in), the index of the eigenvalue nearest iω, l1
    there (:func:`lyapunov`) and the test functions hh, zh of ``remaining_tests``."""
    n = x.shape[0]
    for j in range(n):
        lam[j] = complex(wr[j], wi[j])
    j = 0
    while j < n:
        if wi[j] > 0.0 and j + 1 < n:  # a pair: vr[:, j] ± i vr[:, j + 1]
            for i in range(n):
                vec[i, j] = complex(vr[i, j], vr[i, j + 1])
                vec[i, j + 1] = complex(vr[i, j], -vr[i, j + 1])
            j += 2
        else:
            for i in range(n):
                vec[i, j] = vr[i, j]
            j += 1
    crit = 0
    for j in range(n):
        if abs(lam[j] - 1j * omega) < abs(lam[crit] - 1j * omega):
            crit = j
    l1 = lyapunov(x, p, vec[:, crit].copy(), lam[crit])[0]
    rest = lam.copy()
    size = n
    for z in (1j * omega, -1j * omega):
        k = 0
        for j in range(size):
            if abs(rest[j] - z) < abs(rest[k] - z):
                k = j
        for j in range(k, size - 1):
            rest[j] = rest[j + 1]
        size -= 1
    hh = 1.0 + 0j
    zh = 1.0 + 0j
    for i in range(size):
        zh *= rest[i]
        for j in range(i + 1, size):
            hh *= rest[i] + rest[j]
    return crit, l1, hh.real if size > 1 else 1.0, zh.real if size > 0 else 1.0
