"""The compiled collocation kernels against the numpy formulas they replace, on random
data of the shapes of one orbit (and odd ones: n = 1, m = 1 and 7)."""

import numpy as np
import pytest

from shimmylab.numerics.periodic import _kernels as k
from shimmylab.numerics.periodic.tables import collocation_tables, lagrange_values

SHAPES = [(40, 4, 5), (3, 1, 1), (7, 7, 2), (12, 3, 6)]  # (ntst, m, n)


def _mesh(rng: np.random.Generator, ntst: int) -> np.ndarray:
    h = rng.uniform(0.2, 1.0, ntst)
    return np.concatenate([[0.0], np.cumsum(h) / h.sum()])


@pytest.mark.parametrize(("ntst", "m", "n"), SHAPES)
def test_blocks_and_transfer_matrices(ntst: int, m: int, n: int) -> None:
    rng = np.random.default_rng(ntst * 100 + m * 10 + n)
    tab = collocation_tables(m)
    ac = rng.normal(size=(ntst, m, n, n))
    hp = rng.uniform(0.01, 0.2, ntst)
    blk = -(hp[:, None, None, None, None] * ac[:, :, :, None, :]
            * tab.values[None, :, None, :, None])
    blk += tab.derivatives[None, :, None, :, None] * np.eye(n)[None, None, :, None, :]
    blk = blk.reshape(ntst, m * n, (m + 1) * n)
    got = k.collocation_blocks(ac, hp, tab.values, tab.derivatives)
    np.testing.assert_allclose(got, blk, rtol=0, atol=1e-14 * np.abs(blk).max())
    phi = np.linalg.solve(blk[:, :, n:], -blk[:, :, :n])[:, -n:, :]
    np.testing.assert_allclose(k.transfer_matrices(blk, n), phi, rtol=1e-11,
                               atol=1e-12 * np.abs(phi).max())
    starts = np.array([0, ntst // 3, ntst]) if ntst >= 3 else np.array([0, ntst])
    prods = k.group_products(phi, starts)
    for g in range(starts.size - 1):
        ref = np.eye(n)
        for j in range(starts[g], starts[g + 1]):
            ref = phi[j] @ ref
        np.testing.assert_allclose(prods[g], ref, rtol=1e-12, atol=1e-13 * np.abs(ref).max())


def test_a_singular_block_gives_nan_transfer_matrix() -> None:
    n, m = 2, 3
    blk = np.random.default_rng(1).normal(size=(3, m * n, (m + 1) * n))
    blk[1, :, n:] = 0.0
    phi = k.transfer_matrices(blk, n)
    assert np.all(np.isnan(phi[1])) and np.all(np.isfinite(phi[[0, 2]]))


@pytest.mark.parametrize(("ntst", "m", "n"), SHAPES)
def test_interpolation_and_local_values(ntst: int, m: int, n: int) -> None:
    rng = np.random.default_rng(7 + ntst)
    tab = collocation_tables(m)
    mesh = _mesh(rng, ntst)
    x = rng.normal(size=(ntst * m + 1, n))
    nodes_tau = (mesh[:-1, None] + np.diff(mesh)[:, None] * tab.nodes[None, :m]).ravel()
    tau = np.concatenate([rng.uniform(-1.5, 2.5, 50), nodes_tau, [0.0, 1.0]])
    t = np.where((tau >= 0.0) & (tau <= 1.0), tau, np.mod(tau, 1.0))  # τ = 1: the end
    j = np.clip(np.searchsorted(mesh, t, side="right") - 1, 0, ntst - 1)
    s = (t - mesh[j]) / (mesh[j + 1] - mesh[j])
    vals = lagrange_values(s, tab.nodes)
    idx = j[:, None] * m + np.arange(m + 1)
    ref = np.einsum("ki,kia->ka", vals, x[idx])
    np.testing.assert_allclose(k.interpolate(mesh, tab.nodes, x, tau), ref, rtol=0,
                               atol=1e-13 * np.abs(x).max())
    # at the nodes, the node values (to the rounding of τ_j + h_j i/m)
    got = k.interpolate(mesh, tab.nodes, x, nodes_tau)
    np.testing.assert_allclose(got, x[:-1], rtol=0, atol=1e-13 * np.abs(x).max())
    local = np.ascontiguousarray(x[idx])
    np.testing.assert_allclose(k.local_values(local, s, tab.nodes), ref, rtol=0,
                               atol=1e-13 * np.abs(x).max())
    tables = np.vstack([tab.values, tab.derivatives])
    int_idx = np.arange(ntst)[:, None] * m + np.arange(m + 1)[None, :]
    np.testing.assert_allclose(k.at_gauss(x, tables, m), tables @ x[int_idx], rtol=0,
                               atol=1e-13 * np.abs(x).max())


@pytest.mark.parametrize(("ntst", "m", "n"), SHAPES)
def test_indicator_and_phase_coefficients(ntst: int, m: int, n: int) -> None:
    rng = np.random.default_rng(11 + m)
    tab = collocation_tables(m)
    mesh = _mesh(rng, ntst)
    h = np.diff(mesh)
    x = rng.normal(size=(ntst * m + 1, n))
    int_idx = np.arange(ntst)[:, None] * m + np.arange(m + 1)[None, :]
    xi = x[int_idx]
    dm = np.diff(xi, n=m, axis=1)[:, 0, :] * ((m / h) ** m)[:, None]
    jump = np.linalg.norm(dm - np.roll(dm, 1, axis=0), axis=1)
    theta = jump / (0.5 * (h + np.roll(h, 1)))
    dens = (0.5 * (theta + np.roll(theta, -1))) ** (1.0 / (m + 1))
    dens = 0.25 * np.roll(dens, 1) + 0.5 * dens + 0.25 * np.roll(dens, -1)
    np.testing.assert_allclose(k.indicator(x, h, m), dens, rtol=1e-11)
    dref = rng.normal(size=(ntst, m, n))
    local = np.einsum("k,ki,jka->jia", tab.gauss_weights, tab.values, dref)
    c = np.zeros((ntst * m + 1, n))
    np.add.at(c, int_idx, local)
    np.testing.assert_allclose(k.phase_coefficients(dref, tab.gauss_weights, tab.values), c,
                               rtol=0, atol=1e-14 * np.abs(c).max())


def test_interval_maxima() -> None:
    # 1 − 4 (s − 0.3)²: max 1 at s = 0.3, between the samples; (s − 0.5)³ at the end s = 1
    coef = np.array([[1 - 4 * 0.09, -0.125], [8 * 0.3, 0.75], [-4.0, -1.5], [0.0, 1.0]])
    got = k.interval_maxima(coef, np.linspace(0.0, 1.0, 25))
    np.testing.assert_allclose(got, [1.0, 0.125], rtol=0, atol=1e-15)
    rng = np.random.default_rng(3)
    coef = rng.normal(size=(5, 200))
    fine = np.linspace(0.0, 1.0, 200001)
    dense = np.abs(np.vander(fine, 5, increasing=True) @ coef).max(axis=0)
    got = k.interval_maxima(coef, np.linspace(0.0, 1.0, 33))
    assert np.all(got >= dense - 1e-14) and np.all(got <= dense + 1e-9 * np.abs(coef).sum(0))


@pytest.mark.parametrize(("ntst", "m", "n"), SHAPES)
def test_orbit_maxima_and_derivative_norm(ntst: int, m: int, n: int) -> None:
    rng = np.random.default_rng(ntst + 7 * m + 11 * n)
    tab = collocation_tables(m)
    mesh = _mesh(rng, ntst)
    h = np.diff(mesh)
    x = rng.normal(size=(ntst * m + 1, n))
    int_idx = np.arange(ntst)[:, None] * m + np.arange(m + 1)[None, :]
    # the maxima: at least those on a fine grid of every interval, and those of
    # interval_maxima (tested above) on the monomial coefficients of each interval
    fine = np.linspace(0.0, 1.0, 20001)
    dense = np.abs(lagrange_values(fine, tab.nodes) @ x[int_idx]).max(axis=(0, 1))
    power = np.linalg.inv(np.vander(tab.nodes, m + 1, increasing=True))
    samples = np.linspace(0.0, 1.0, 8 * m + 1)
    got = k.orbit_maxima(x, power, samples, m)
    coef = power @ x[int_idx].transpose(1, 0, 2).reshape(m + 1, -1)
    ref = k.interval_maxima(coef, samples).reshape(ntst, n).max(axis=0)
    assert np.all(got >= dense - 1e-12)
    # (the same sums in another order: the monomial basis of degree 7 amplifies rounding)
    np.testing.assert_allclose(got, ref, rtol=1e-11)
    # ‖x'‖: the s-derivatives at the Gauss points, the Gauss rule with 1/h_j
    dc = np.einsum("ki,jia->jka", tab.derivatives, x[int_idx])
    ref = np.sqrt(np.sum(tab.gauss_weights[None, :] * np.sum(dc ** 2, axis=2) / h[:, None]))
    assert k.derivative_norm(x, tab.derivatives, tab.gauss_weights, h) == pytest.approx(
        ref, rel=1e-13)


def _equidistributed_reference(mesh, dens, crossings, frac):  # type: ignore[no-untyped-def]
    """The numpy formula the kernel replaced."""
    ntst = mesh.size - 1
    cum = np.concatenate([[0.0], np.cumsum(dens * np.diff(mesh))])
    h_min = frac / ntst
    forced = [0.0]
    for c in crossings:
        if c - forced[-1] > 0.25 * h_min and 1.0 - c > 0.25 * h_min:
            forced.append(float(c))
    forced.append(1.0)
    if len(forced) - 1 > ntst // 2:
        forced = [0.0, 1.0]
    edges = np.array(forced)
    mass = np.diff(np.interp(edges, mesh, cum))
    share = mass / mass.sum() * ntst
    counts = np.maximum(np.floor(share).astype(int), 1)
    while counts.sum() > ntst:
        counts[np.argmax(np.where(counts > 1, counts - share, -np.inf))] -= 1
    while counts.sum() < ntst:
        counts[np.argmax(share - counts)] += 1
    pieces = []
    for a, b, count in zip(edges[:-1], edges[1:], counts, strict=True):
        xi = np.arange(count) / count
        c_a, c_b = np.interp([a, b], mesh, cum)
        eq = np.interp(c_a + xi * (c_b - c_a), cum, mesh)
        pieces.append((1.0 - frac) * eq + frac * (a + xi * (b - a)))
    new = np.append(np.concatenate(pieces), 1.0)
    new[0] = 0.0
    return new


@pytest.mark.parametrize("case", range(6))
def test_equidistributed_mesh(case: int) -> None:
    rng = np.random.default_rng(case)
    ntst = [40, 3, 12, 40, 9, 60][case]
    mesh = _mesh(rng, ntst)
    dens = rng.uniform(0.1, 5.0, ntst) ** 3
    n_cross = [0, 2, 3, 6, 8, 4][case]  # 2 > 3 // 2 and 8 > 9 // 2: ignored
    crossings = np.sort(rng.uniform(0.0, 1.0, n_cross))
    if case == 3:
        crossings = np.array([0.1, 0.2, 0.35, 0.5, 0.7, 0.9])
    if case == 5:  # one crossing next to 1 and two within a quarter interval: dropped
        crossings = np.array([0.3, 0.3 + 0.1 * 0.05 / ntst, 0.6, 1.0 - 0.001 / ntst])
    got = k.equidistributed_mesh(mesh, dens, crossings, 0.05)
    ref = _equidistributed_reference(mesh, dens, crossings, 0.05)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-15)
    assert got[0] == 0.0 and got[-1] == 1.0 and np.all(np.diff(got) > 0)
    kept = [c for c in crossings if np.min(np.abs(got - c)) < 1e-12]  # (round trip of interp)
    assert len(kept) == {0: 0, 1: 0, 2: 3, 3: 6, 4: 0, 5: 2}[case]


@pytest.mark.parametrize(("ntst", "m", "n"), SHAPES)
def test_node_weights(ntst: int, m: int, n: int) -> None:
    rng = np.random.default_rng(5 * ntst + m)
    h = np.diff(_mesh(rng, ntst))
    sw = rng.uniform(0.5, 2.0, n)
    wn, w = k.node_weights(h, m, sw)
    # the trapezoid rule on the sub-grid integrates 1 and the piecewise linear τ exactly
    tau = np.append((np.cumsum(h) - h)[:, None] + h[:, None] * np.arange(m)[None, :] / m, 1.0)
    assert wn.sum() == pytest.approx(1.0, rel=1e-14)
    assert wn @ tau == pytest.approx(0.5, rel=1e-14)
    assert np.all(wn > 0) and wn[0] == pytest.approx(0.5 * h[0] / m, rel=1e-15)
    np.testing.assert_allclose(w, np.append(np.outer(wn, sw).ravel(), [1.0, 1.0]), rtol=1e-15)
