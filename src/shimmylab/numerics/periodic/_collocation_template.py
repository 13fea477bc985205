"""The model-dependent inner loops of :mod:`.collocation`, compiled with a model's kernels.

This module is a template: :func:`~shimmylab.numerics.periodic.collocation.compiled_collocation`
replaces the block between ``# <kernels>`` and ``# </kernels>`` by an import of a model's
scalar kernels (``rhs_k``, ``jac_k``, ``jac_p_k``, ``switching_k``, each ``(t, x, p, out)``),
writes the result to the cache folder and imports it, so that numba caches the machine code
on disk.  As it stands it is importable (a zero vector field).

Each function evaluates, in one compiled call, what :class:`.PeriodicProblem` otherwise
assembles from several numpy operations and calls of the model's batch kernels: the
residual, the collocation rows of the Jacobian and the crossings of the switching
surfaces.  The formulas are those of the module docstring of
:mod:`.collocation`; every array is laid out as there.  ``u`` is the unknown vector
(node values, T, μ), ``h`` the interval lengths, ``p`` the parameter vector with μ put at
``idx`` of a copy, ``values`` and ``derivs`` (m, m+1) the basis and its s-derivative at the
Gauss points.
"""

import numpy as np
from numba import njit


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
def _g(t, x, p, out):
    out[:] = 0.0
# </kernels>
# fmt: on


@njit(cache=True)
def _with_mu(u, n, ntst, m, p, idx):
    """(T, μ, the parameter vector with μ at idx)."""
    w0 = (ntst * m + 1) * n
    q = p.copy()
    q[idx] = u[w0 + 1]
    return u[w0], u[w0 + 1], q


@njit(cache=True)
def _gauss_point(u, n, m, j, k, values, derivs, xk, dk):
    """The orbit (xk) and its s-derivative (dk) at Gauss point k of interval j."""
    for a in range(n):
        xk[a] = 0.0
        dk[a] = 0.0
    for i in range(m + 1):
        base = (j * m + i) * n
        v = values[k, i]
        d = derivs[k, i]
        for a in range(n):
            xk[a] += v * u[base + a]
            dk[a] += d * u[base + a]


@njit(cache=True)
def residual(u, n, h, p, idx, values, derivs, phase_c, phase_offset):
    """F(u), (ntst m n + n + 1,): collocation, periodicity, phase."""
    ntst, m = h.size, values.shape[0]
    period, _, q = _with_mu(u, n, ntst, m, p, idx)
    nodes = ntst * m + 1
    res = np.empty(ntst * m * n + n + 1)
    xk, dk, fk = np.empty(n), np.empty(n), np.empty(n)
    for j in range(ntst):
        hp = h[j] * period
        for k in range(m):
            _gauss_point(u, n, m, j, k, values, derivs, xk, dk)
            _f(0.0, xk, q, fk)
            r = (j * m + k) * n
            for a in range(n):
                res[r + a] = dk[a] - hp * fk[a]
    r0 = ntst * m * n
    last = (nodes - 1) * n
    for a in range(n):
        res[r0 + a] = u[a] - u[last + a]
    s = 0.0
    for i in range(nodes * n):
        s += phase_c[i] * u[i]
    res[r0 + n] = s - phase_offset
    return res


@njit(cache=True)
def linear_parts(u, n, h, p, idx, values, derivs, columns):
    """The collocation rows of ∂F/∂u: blocks (ntst, m n, (m+1) n) on each interval's node
    values, ℓ_i'(z_k) δ_ab − h_j T f_x(z_jk)_ab ℓ_i(z_k), and their T and μ columns
    (ntst, m n, 2), −h_j f(z_jk) and −h_j T ∂f/∂μ(z_jk) (left unset unless ``columns``)."""
    ntst, m = h.size, values.shape[0]
    period, _, q = _with_mu(u, n, ntst, m, p, idx)
    blocks = np.zeros((ntst, m * n, (m + 1) * n))
    extra = np.empty((ntst, m * n, 2))
    xk, dk, fk = np.empty(n), np.empty(n), np.empty(n)
    ak = np.empty((n, n))
    pk = np.empty((n, p.size))
    for j in range(ntst):
        hp = h[j] * period
        for k in range(m):
            _gauss_point(u, n, m, j, k, values, derivs, xk, dk)
            _f_x(0.0, xk, q, ak)
            if columns:
                _f(0.0, xk, q, fk)
                _f_p(0.0, xk, q, pk)
            for i in range(m + 1):
                c = hp * values[k, i]
                d = derivs[k, i]
                for a in range(n):
                    row = k * n + a
                    for b in range(n):
                        blocks[j, row, i * n + b] = -c * ak[a, b]
                    blocks[j, row, i * n + a] += d
            if columns:
                for a in range(n):
                    extra[j, k * n + a, 0] = -h[j] * fk[a]
                    extra[j, k * n + a, 1] = -hp * pk[a, idx]
    return blocks, extra


@njit(cache=True)
def _switch_at(local, s, nodes, q, col, xk, gk):
    """Switching function ``col`` at local coordinate s of the interval with node values
    ``local`` (m + 1, n) (Lagrange form on the equally spaced ``nodes``)."""
    n = local.shape[1]
    for a in range(n):
        xk[a] = 0.0
    for i in range(nodes.size):
        v = 1.0
        for r in range(nodes.size):
            if r != i:
                v *= (s - nodes[r]) / (nodes[i] - nodes[r])
        for a in range(n):
            xk[a] += v * local[i, a]
    _g(0.0, xk, q, gk)
    return gk[col]


@njit(cache=True)
def crossings(u, n, mesh, p, idx, sub_values, nodes, n_switch, tol):
    """τ of the sign changes of the switching functions along the orbit (unsorted): a sign
    change between neighbouring ones of ``sub_values.shape[0]`` samples per interval
    (the basis at them, (sub, m+1)) brackets a root, which the Illinois variant of regula
    falsi refines inside the bracket (a superlinear, always bracketing iteration) until
    the bracket or the step is below ``tol`` in τ."""
    ntst, m, sub = mesh.size - 1, nodes.size - 1, sub_values.shape[0]
    _, _, q = _with_mu(u, n, ntst, m, p, idx)
    total = ntst * sub + 1
    val = np.empty((total, n_switch))
    xk, gk = np.empty(n), np.empty(n_switch)
    local = np.empty((m + 1, n))
    for j in range(ntst):
        for t in range(sub):
            for a in range(n):
                xk[a] = 0.0
            for i in range(m + 1):
                c = sub_values[t, i]
                for a in range(n):
                    xk[a] += c * u[(j * m + i) * n + a]
            _g(0.0, xk, q, gk)
            for r in range(n_switch):
                val[j * sub + t, r] = gk[r]
    for a in range(n):
        xk[a] = u[ntst * m * n + a]
    _g(0.0, xk, q, gk)
    for r in range(n_switch):
        val[total - 1, r] = gk[r]
    roots = np.empty((total - 1) * n_switch)
    found = 0
    for s in range(total - 1):
        for col in range(n_switch):
            ga, gb = val[s, col], val[s + 1, col]
            if not np.sign(ga) * np.sign(gb) < 0:
                continue
            j = s // sub
            for i in range(m + 1):
                for a in range(n):
                    local[i, a] = u[(j * m + i) * n + a]
            width = mesh[j + 1] - mesh[j]
            # the bracket in the local coordinate of interval j
            a_s, b_s = (s % sub) / sub, (s % sub + 1) / sub
            tol_s = tol / width
            c = a_s
            side = 0
            for _ in range(100):
                c_new = (ga * b_s - gb * a_s) / (ga - gb)
                if not a_s <= c_new <= b_s:
                    c_new = 0.5 * (a_s + b_s)
                step = abs(c_new - c)
                c = c_new
                gc = _switch_at(local, c, nodes, q, col, xk, gk)
                if gc == 0.0:
                    break
                if np.sign(gc) == np.sign(gb):
                    b_s, gb = c, gc
                    if side == -1:
                        ga *= 0.5
                    side = -1
                else:
                    a_s, ga = c, gc
                    if side == 1:
                        gb *= 0.5
                    side = 1
                if b_s - a_s <= tol_s or step <= 0.1 * tol_s:
                    break
            roots[found] = mesh[j] + width * c
            found += 1
    return roots[:found]
