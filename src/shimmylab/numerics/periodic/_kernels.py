"""Compiled inner loops of the collocation problem (numba): the Jacobian blocks, the transfer
matrices of the multipliers, interpolation between meshes, the adaptation indicator, the
phase coefficients and the orbit maxima.

Each kernel does what the numpy expression it replaces in
:mod:`~shimmylab.numerics.periodic.collocation` does (the formulas are documented there); on
the arrays of one orbit (ntst ≈ 40, m = 4, n ≈ 5) they take microseconds where the numpy
versions pay tens of microseconds of call overhead per operation.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from shimmylab.numerics.periodic._condensed import _lu_rows


@nb.njit(cache=True)
def collocation_blocks(ac: np.ndarray, hp: np.ndarray, values: np.ndarray,
                       derivs: np.ndarray) -> np.ndarray:
    """∂(collocation)/∂(node values) per interval, (ntst, m n, (m+1) n):
    ℓ_i'(z_k) δ_ab − h_j T f_x(z_jk)_ab ℓ_i(z_k) at row k n + a, column i n + b.

    ``ac`` (ntst, m, n, n): f_x at the Gauss points; ``hp`` (ntst,): h_j T; ``values`` and
    ``derivs`` (m, m+1): the basis and its s-derivative at the Gauss points."""
    ntst, m, n = ac.shape[0], ac.shape[1], ac.shape[2]
    out = np.zeros((ntst, m * n, (m + 1) * n))
    for j in range(ntst):
        for k in range(m):
            for i in range(m + 1):
                c = hp[j] * values[k, i]
                d = derivs[k, i]
                for a in range(n):
                    row = k * n + a
                    for b in range(n):
                        out[j, row, i * n + b] = -c * ac[j, k, a, b]
                    out[j, row, i * n + a] += d
    return out


@nb.njit(cache=True)
def transfer_matrices(blocks: np.ndarray, n: int) -> np.ndarray:
    """Φ_j (ntst, n, n) with x(τ_(j+1)) = Φ_j x(τ_j): the last n rows of −B_j⁻¹ A_j, where
    A_j is the first n columns of block j (the interval's initial node) and B_j the others.

    Gaussian elimination with row pivoting of B_j, applied to −A_j; the last n unknowns then
    need only the last n × n block of the triangle."""
    ntst, mn = blocks.shape[0], blocks.shape[1]
    work = np.empty((mn, mn + n))
    piv = np.zeros(mn, np.int64)
    out = np.empty((ntst, n, n))
    for j in range(ntst):
        for r in range(mn):
            for q in range(mn):
                work[r, q] = blocks[j, r, n + q]
            for q in range(n):
                work[r, mn + q] = -blocks[j, r, q]
        if not _lu_rows(work, mn, piv):
            out[j, :, :] = np.nan
            continue
        for q in range(n):  # back substitution in the last n unknowns only
            for i in range(mn - 1, mn - n - 1, -1):
                s = work[i, mn + q]
                for c in range(i + 1, mn):
                    s -= work[i, c] * out[j, c - (mn - n), q]
                out[j, i - (mn - n), q] = s / work[i, i]
    return out


@nb.njit(cache=True)
def group_products(phi: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Products Φ_(e−1) ⋯ Φ_s of the consecutive groups [starts[g], starts[g+1]),
    shape (len(starts) − 1, n, n)."""
    n = phi.shape[1]
    groups = starts.size - 1
    out = np.empty((groups, n, n))
    tmp = np.empty((n, n))
    for g in range(groups):
        out[g] = phi[starts[g]]
        for j in range(starts[g] + 1, starts[g + 1]):
            for a in range(n):
                for b in range(n):
                    s = 0.0
                    for c in range(n):
                        s += phi[j, a, c] * out[g, c, b]
                    tmp[a, b] = s
            out[g] = tmp
    return out


@nb.njit(cache=True)
def cyclic_pencil(phi: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pencil (A, B), each (g n, g n), whose finite eigenvalues are the eigenvalues of
    P_(g−1) ⋯ P_0 for the group products P of :func:`group_products`: block row 0 is
    P_(g−1) z_(g−1) = λ z_0, block row k is P_(k−1) z_(k−1) − z_k = 0 (one group: P_0, I)."""
    prods = group_products(phi, starts)
    g, n = prods.shape[0], prods.shape[1]
    a = np.zeros((g * n, g * n))
    b = np.zeros((g * n, g * n))
    if g == 1:
        a[:, :] = prods[0]
        for r in range(n):
            b[r, r] = 1.0
        return a, b
    for r in range(n):
        b[r, r] = 1.0
        for q in range(n):
            a[r, (g - 1) * n + q] = prods[g - 1, r, q]
    for k in range(1, g):
        for r in range(n):
            for q in range(n):
                a[k * n + r, (k - 1) * n + q] = prods[k - 1, r, q]
            a[k * n + r, k * n + r] = -1.0
    return a, b


@nb.njit(cache=True)
def interpolate(mesh: np.ndarray, nodes: np.ndarray, x: np.ndarray,
                tau: np.ndarray) -> np.ndarray:
    """The piecewise polynomial with node values ``x`` (ntst m + 1, n) on ``mesh`` at the
    times ``tau`` (taken modulo 1), shape (len(tau), n); Lagrange product form on the
    interval's equally spaced ``nodes`` (m + 1,), exact at the nodes."""
    ntst = mesh.size - 1
    q = nodes.size
    m = q - 1
    n = x.shape[1]
    denom = np.ones(q)
    for i in range(q):
        for r in range(q):
            if r != i:
                denom[i] *= nodes[i] - nodes[r]
    ell = np.empty(q)
    out = np.zeros((tau.size, n))
    for k in range(tau.size):
        t = tau[k]
        if t < 0.0 or t > 1.0:
            t = t - np.floor(t)
        j = np.searchsorted(mesh, t, side="right") - 1
        j = min(max(j, 0), ntst - 1)
        s = (t - mesh[j]) / (mesh[j + 1] - mesh[j])
        for i in range(q):
            v = 1.0
            for r in range(q):
                if r != i:
                    v *= s - nodes[r]
            ell[i] = v / denom[i]
        for i in range(q):
            row = j * m + i
            for a in range(n):
                out[k, a] += ell[i] * x[row, a]
    return out


@nb.njit(cache=True)
def indicator(x: np.ndarray, h: np.ndarray, m: int) -> np.ndarray:
    """AUTO's adaptation density per interval before its floor: the jumps of x^(m) between
    neighbouring intervals (periodically) over the mean width, averaged onto the interval,
    to the power 1/(m+1), then smoothed with weights (1/4, 1/2, 1/4)."""
    ntst, n = h.size, x.shape[1]
    binom = np.ones(m + 1)
    for i in range(1, m + 1):
        binom[i] = binom[i - 1] * (m - i + 1) / i
    dm = np.zeros((ntst, n))  # x^(m) on each interval: the m-th difference of its nodes
    for j in range(ntst):
        scale = (m / h[j]) ** m
        for i in range(m + 1):
            c = binom[i] * (-1.0) ** (m - i) * scale
            for a in range(n):
                dm[j, a] += c * x[j * m + i, a]
    theta = np.empty(ntst)
    for j in range(ntst):
        jp = j - 1 if j > 0 else ntst - 1
        s = 0.0
        for a in range(n):
            d = dm[j, a] - dm[jp, a]
            s += d * d
        theta[j] = np.sqrt(s) / (0.5 * (h[j] + h[jp]))
    dens = np.empty(ntst)
    for j in range(ntst):
        jn = j + 1 if j < ntst - 1 else 0
        dens[j] = (0.5 * (theta[j] + theta[jn])) ** (1.0 / (m + 1))
    out = np.empty(ntst)
    for j in range(ntst):
        jp = j - 1 if j > 0 else ntst - 1
        jn = j + 1 if j < ntst - 1 else 0
        out[j] = 0.25 * dens[jp] + 0.5 * dens[j] + 0.25 * dens[jn]
    return out


@nb.njit(cache=True)
def node_weights(h: np.ndarray, m: int, state_weights: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The composite trapezoid weights of the ntst m + 1 nodes on their sub-grid (a node
    inside interval j has h_j/m, a mesh point half of each neighbour's sub-step, the two
    ends half of their one), and the weights of u: those times ``state_weights`` for every
    node value, then 1 for T and 1 for μ."""
    ntst, n = h.size, state_weights.size
    wn = np.empty(ntst * m + 1)
    for j in range(ntst):
        sub = h[j] / m
        prev = h[j - 1] / m if j > 0 else h[ntst - 1] / m
        wn[j * m] = 0.5 * (sub + prev)
        for i in range(1, m):
            wn[j * m + i] = sub
    wn[0] = 0.5 * h[0] / m
    wn[ntst * m] = 0.5 * h[ntst - 1] / m
    w = np.empty(wn.size * n + 2)
    for i in range(wn.size):
        for a in range(n):
            w[i * n + a] = wn[i] * state_weights[a]
    w[wn.size * n] = 1.0
    w[wn.size * n + 1] = 1.0
    return wn, w


@nb.njit(cache=True)
def _allocate(mass: np.ndarray, total: int) -> np.ndarray:
    """Integers ≥ 1 summing to ``total``, proportional to ``mass`` (largest remainder)."""
    share = mass / mass.sum() * total
    counts = np.maximum(np.floor(share), 1.0).astype(np.int64)
    while counts.sum() > total:
        best, k = -np.inf, 0
        for i in range(counts.size):
            excess = counts[i] - share[i] if counts[i] > 1 else -np.inf
            if excess > best:
                best, k = excess, i
        counts[k] -= 1
    while counts.sum() < total:
        counts[np.argmax(share - counts)] += 1
    return counts


@nb.njit(cache=True)
def equidistributed_mesh(mesh: np.ndarray, density: np.ndarray, crossings: np.ndarray,
                         min_fraction: float) -> np.ndarray:
    """A mesh of as many intervals as ``mesh`` that equidistributes the piecewise constant
    ``density`` (one value per interval of ``mesh``) between forced mesh points: 0, the
    sorted ``crossings`` (each unless within a quarter of the smallest interval of the
    previous one or of 1) and 1 — or 0 and 1 alone if that would force more than half the
    intervals.  The forced pieces get interval counts in proportion to their mass; inside
    each, the equidistributing points are blended with uniform ones with weight
    ``min_fraction``, so that no interval is below ``min_fraction`` / ntst of its piece's
    share."""
    ntst = mesh.size - 1
    cum = np.zeros(ntst + 1)
    for j in range(ntst):
        cum[j + 1] = cum[j] + density[j] * (mesh[j + 1] - mesh[j])
    h_min = min_fraction / ntst
    forced = np.empty(crossings.size + 2)
    forced[0] = 0.0
    count = 1
    for c in crossings:
        if c - forced[count - 1] > 0.25 * h_min and 1.0 - c > 0.25 * h_min:
            forced[count] = c
            count += 1
    forced[count] = 1.0
    count += 1
    if count - 1 > ntst // 2:  # too many crossings to resolve: ignore them
        forced[1] = 1.0
        count = 2
    edges = forced[:count]
    at_edges = np.interp(edges, mesh, cum)
    counts = _allocate(np.diff(at_edges), ntst)
    new = np.empty(ntst + 1)
    pos = 0
    for e in range(count - 1):
        a, b, k = edges[e], edges[e + 1], counts[e]
        c_a, c_b = at_edges[e], at_edges[e + 1]
        xi = np.arange(k) / k
        eq = np.interp(c_a + xi * (c_b - c_a), cum, mesh)
        for i in range(k):
            new[pos + i] = (1.0 - min_fraction) * eq[i] + min_fraction * (a + xi[i] * (b - a))
        pos += k
    new[0] = 0.0
    new[ntst] = 1.0
    return new


@nb.njit(cache=True)
def phase_coefficients(dref: np.ndarray, weights: np.ndarray,
                       values: np.ndarray) -> np.ndarray:
    """c (ntst m + 1, n) with Σ c·X = Σ_j Σ_k w_k ⟨x(z_jk), dref_jk⟩ for the node values X:
    the Gauss rule of ∫⟨x, x_ref'⟩ dτ with ``dref`` = h_j x_ref'(z_jk) (ntst, m, n)."""
    ntst, m, n = dref.shape[0], dref.shape[1], dref.shape[2]
    c = np.zeros((ntst * m + 1, n))
    for j in range(ntst):
        for k in range(m):
            for i in range(m + 1):
                wv = weights[k] * values[k, i]
                for a in range(n):
                    c[j * m + i, a] += wv * dref[j, k, a]
    return c


@nb.njit(cache=True)
def derivative_norm(x: np.ndarray, derivs: np.ndarray, weights: np.ndarray,
                    h: np.ndarray) -> float:
    """‖x'‖ in L2(0, 1) of the piecewise polynomial with node values ``x`` (ntst m + 1, n)
    on intervals of lengths ``h``, by the Gauss rule (``weights`` (m,), ``derivs`` (m, m+1)
    the basis' s-derivative at the Gauss points): √(Σ_j Σ_k w_k |x_s(z_jk)|² / h_j)."""
    ntst, m, n = h.size, derivs.shape[0], x.shape[1]
    total = 0.0
    for j in range(ntst):
        part = 0.0
        for k in range(m):
            sq = 0.0
            for a in range(n):
                d = 0.0
                for i in range(m + 1):
                    d += derivs[k, i] * x[j * m + i, a]
                sq += d * d
            part += weights[k] * sq
        total += part / h[j]
    return np.sqrt(total)


@nb.njit(cache=True)
def _polynomial_abs_max(coef: np.ndarray, c: int, samples: np.ndarray) -> float:
    """max over s ∈ [0, 1] of |Σ_p coef[p, c] s^p|: the largest of the ``samples``
    (increasing, from 0 to 1), refined by Newton's method on the derivative from the best
    sample (at most 8 steps, kept in [0, 1])."""
    q = coef.shape[0]
    best, sk = -1.0, 0.0
    for t in range(samples.size):
        s = samples[t]
        v = 0.0
        for p in range(q - 1, -1, -1):
            v = v * s + coef[p, c]
        if abs(v) > best:
            best, sk = abs(v), s
    for _ in range(8):
        g1, g2 = 0.0, 0.0
        for p in range(q - 1, 0, -1):
            g1 = g1 * sk + p * coef[p, c]
        for p in range(q - 1, 1, -1):
            g2 = g2 * sk + p * (p - 1) * coef[p, c]
        step = g1 / g2 if g2 != 0.0 else 0.0
        new = min(max(sk - step, 0.0), 1.0)
        moved = abs(new - sk)
        sk = new
        if moved <= 1e-15:
            break
    v = 0.0
    for p in range(q - 1, -1, -1):
        v = v * sk + coef[p, c]
    return max(best, abs(v))


@nb.njit(cache=True)
def interval_maxima(coef: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """max over s ∈ [0, 1] of |Σ_p coef[p, c] s^p| for every column c (the monomial
    coefficients of one component on one interval), (columns,) (see
    :func:`_polynomial_abs_max`)."""
    cols = coef.shape[1]
    out = np.empty(cols)
    for c in range(cols):
        out[c] = _polynomial_abs_max(coef, c, samples)
    return out


@nb.njit(cache=True)
def orbit_maxima(x: np.ndarray, power_basis: np.ndarray, samples: np.ndarray,
                 m: int) -> np.ndarray:
    """max over the orbit of |x_a| for every component a, (n,): on each interval the
    monomial coefficients of the polynomial through its m + 1 node values of ``x``
    (ntst m + 1, n) are ``power_basis`` (m+1, m+1) times those values, and
    :func:`_polynomial_abs_max` finds their largest modulus."""
    ntst, n = (x.shape[0] - 1) // m, x.shape[1]
    coef = np.empty((m + 1, n))
    out = np.zeros(n)
    for j in range(ntst):
        for p in range(m + 1):
            for a in range(n):
                s = 0.0
                for i in range(m + 1):
                    s += power_basis[p, i] * x[j * m + i, a]
                coef[p, a] = s
        for a in range(n):
            out[a] = max(out[a], _polynomial_abs_max(coef, a, samples))
    return out


@nb.njit(cache=True)
def local_values(local: np.ndarray, s: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """The polynomial of interval k (node values ``local[k]``, (m + 1, n)) at its local
    coordinate ``s[k]``, for every k: shape (len(s), n)."""
    q, n = nodes.size, local.shape[2]
    out = np.zeros((s.size, n))
    for k in range(s.size):
        for i in range(q):
            v = 1.0
            for r in range(q):
                if r != i:
                    v *= (s[k] - nodes[r]) / (nodes[i] - nodes[r])
            for a in range(n):
                out[k, a] += v * local[k, i, a]
    return out


@nb.njit(cache=True)
def at_gauss(x: np.ndarray, tables: np.ndarray, m: int) -> np.ndarray:
    """``tables`` (r, m + 1) applied to the node values of every interval of ``x``
    (ntst m + 1, n): shape (ntst, r, n) (the values and s-derivatives at the Gauss points
    when ``tables`` stacks those of the basis)."""
    ntst, n, r = (x.shape[0] - 1) // m, x.shape[1], tables.shape[0]
    out = np.zeros((ntst, r, n))
    for j in range(ntst):
        for k in range(r):
            for i in range(m + 1):
                t = tables[k, i]
                for a in range(n):
                    out[j, k, a] += t * x[j * m + i, a]
    return out
