"""Periodic orbits by orthogonal collocation: tables, accuracy, Jacobian, Floquet multipliers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from shimmylab.errors import InputError
from shimmylab.model.params import preset
from shimmylab.numerics.periodic import PeriodicProblem, collocation_tables, lagrange_basis
from shimmylab.numerics.periodic.collocation import MIN_INTERVAL_FRACTION

VDP_PERIOD = 6.663286859323130  # van der Pol, μ = 1 (literature value)


# --------------------------------------------------------------------------- test systems
def hopf_f(x, p):
    """ẋ = μx − y − x r², ẏ = x + μy − y r² (supercritical Hopf normal form)."""
    mu = np.asarray(p)[..., 0]
    X, Y = x[..., 0], x[..., 1]
    r2 = X * X + Y * Y
    return np.stack([mu * X - Y - X * r2, X + mu * Y - Y * r2], axis=-1)


def hopf_fx(x, p):
    mu = np.asarray(p)[..., 0]
    X, Y = x[..., 0], x[..., 1]
    r2 = X * X + Y * Y
    return np.stack([np.stack([mu - r2 - 2 * X * X, -1 - 2 * X * Y], -1),
                     np.stack([1 - 2 * X * Y, mu - r2 - 2 * Y * Y], -1)], -2)


def hopf_fp(x, p):
    return x[..., :, None].copy()


def hopf_problem(mu=0.3, **kw):
    return PeriodicProblem(hopf_f, hopf_fx, hopf_fp, np.array([mu]), 0, 2, **kw)


KINK_A, KINK_K = 1.0, 3.0


def vdp_f(x, p, kink=False):
    """van der Pol ẍ − e(1 − x²)ẋ + x = 0; with ``kink`` a spring 3·(|x| − 1) is added
    beyond |x| = 1 (f continuous, f_x jumps there)."""
    e = np.asarray(p)[..., 0]
    X, Y = x[..., 0], x[..., 1]
    spring = X + (KINK_K * np.sign(X) * np.maximum(np.abs(X) - KINK_A, 0.0) if kink else 0.0)
    return np.stack([Y, e * (1 - X * X) * Y - spring], axis=-1)


def vdp_fx(x, p, kink=False):
    X, Y = x[..., 0], x[..., 1]
    e = np.asarray(p)[..., 0] * np.ones(X.shape)
    stiff = 1.0 + (KINK_K * (np.abs(X) > KINK_A) if kink else 0.0)
    return np.stack([np.stack([np.zeros(X.shape), np.ones(X.shape)], -1),
                     np.stack([-2 * e * X * Y - stiff, e * (1 - X * X)], -1)], -2)


def vdp_fp(x, p, kink=False):
    X, Y = x[..., 0], x[..., 1]
    return np.stack([np.zeros(X.shape), (1 - X * X) * Y], -1)[..., None]


def vdp_problem(ntst, ncol=4, kink=False, **kw):
    return PeriodicProblem(lambda x, p: vdp_f(x, p, kink), lambda x, p: vdp_fx(x, p, kink),
                           lambda x, p: vdp_fp(x, p, kink), np.array([1.0]), 0, 2,
                           ntst=ntst, ncol=ncol, **kw)


@pytest.fixture(scope="module")
def vdp_samples():
    """One period of the van der Pol limit cycle (settled simulation), 300 samples."""
    def run(kink, period):
        sol = solve_ivp(lambda t, x: vdp_f(x, np.array([1.0]), kink), (0, 30), [2.0, 0.0],
                        rtol=1e-10, atol=1e-12, dense_output=True)
        t = np.linspace(30 - period, 30, 300)
        return t, sol.sol(t).T
    return {False: run(False, VDP_PERIOD), True: run(True, 4.4544)}


def solve_vdp(samples, ntst, ncol=4, adapt=0, kink=False, **kw):
    t, x = samples[kink]
    prob = vdp_problem(ntst, ncol, kink, **kw)
    u = prob.solve_fixed_parameter(prob.from_orbit(t, x, (t[-1] - t[0]) * 1.001, 1.0))
    for _ in range(adapt):
        u, _ = prob.adapt_mesh(u)
        prob.set_reference(u)
        u = prob.solve_fixed_parameter(u)
    return prob, u


# --------------------------------------------------------------------------- tables
@pytest.mark.parametrize("ncol", range(1, 8))
def test_tables_identities(ncol):
    tab = collocation_tables(ncol)
    assert tab.values.shape == (ncol, ncol + 1) and tab.derivatives.shape == (ncol, ncol + 1)
    np.testing.assert_allclose(tab.values.sum(axis=1), 1.0, atol=1e-13)  # partition of unity
    np.testing.assert_allclose(tab.derivatives.sum(axis=1), 0.0, atol=1e-11)
    for d in range(ncol + 1):  # exact on polynomials of degree ≤ ncol
        np.testing.assert_allclose(tab.values @ tab.nodes ** d, tab.gauss ** d, atol=1e-12)
        deriv = d * tab.gauss ** (d - 1) if d else np.zeros(ncol)
        np.testing.assert_allclose(tab.derivatives @ tab.nodes ** d, deriv, atol=1e-10)
    # the Gauss rule on [0, 1] is exact to degree 2·ncol − 1
    for d in range(2 * ncol):
        assert tab.gauss_weights @ tab.gauss ** d == pytest.approx(1 / (d + 1), rel=1e-13)
    vals, _ = lagrange_basis(tab.nodes, tab.nodes)
    np.testing.assert_allclose(vals, np.eye(ncol + 1), atol=1e-14)


# --------------------------------------------------------------------------- Hopf normal form
def perturbed_circle(prob, mu, period=6.0):
    t = np.linspace(0, period, 150, endpoint=False)
    ang = 2 * np.pi * t / period
    r = np.sqrt(mu) * (1 + 0.1 * np.cos(2 * ang))
    return prob.from_orbit(t, np.stack([r * np.cos(ang), r * np.sin(ang)], 1), period, mu)


def test_hopf_normal_form_circle_period_and_multipliers():
    mu = 0.3
    prob = hopf_problem(mu, ntst=20, ncol=4)
    u = prob.solve_fixed_parameter(perturbed_circle(prob, mu))
    tau, x, period, mu_out = prob.orbit(u)
    assert mu_out == mu and tau.shape == (81,) and x.shape == (81, 2)
    assert np.abs(np.hypot(x[:, 0], x[:, 1]) - np.sqrt(mu)).max() < 1e-8
    assert abs(period - 2 * np.pi) < 1e-10
    assert prob.norm_max(u, 0) == pytest.approx(np.sqrt(mu), abs=1e-8)
    mult = prob.multipliers(u)
    assert mult.dtype.kind == "c" and mult.shape == (2,)
    assert abs(mult[0] - 1) < 1e-10
    assert abs(mult[1] - np.exp(-2 * mu * 2 * np.pi)) < 1e-8
    # the weights integrate |x|² = μ over the period; T and μ weigh 1
    w = prob.weights()
    assert w.shape == (u.size,) and np.all(w > 0) and w[-2] == w[-1] == 1.0
    assert np.sum(w[:-2]) == pytest.approx(2.0)  # Σ over both components of ∫ 1 dτ
    assert np.sum(w[:-2] * u[:-2] ** 2) == pytest.approx(mu, rel=1e-8)


def test_multipliers_with_widely_spread_moduli():
    """Two extra decoupled linear directions: multipliers e^(2π·1.5) ≈ 1.2e4 and
    e^(−2π·4) ≈ 1.2e-11 next to the trivial one."""
    rates = np.array([1.5, -4.0])

    def f(x, p):
        return np.concatenate([hopf_f(x[..., :2], p), rates * x[..., 2:]], axis=-1)

    def fx(x, p):
        out = np.zeros(x.shape + (4,))
        out[..., :2, :2] = hopf_fx(x[..., :2], p)
        out[..., 2, 2], out[..., 3, 3] = rates
        return out

    def fp(x, p):
        return np.concatenate([x[..., :2], np.zeros(x[..., 2:].shape)], -1)[..., None]

    mu = 0.3
    prob = PeriodicProblem(f, fx, fp, np.array([mu]), 0, 4, ntst=20, ncol=4)
    t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    x = np.stack([np.sqrt(mu) * np.cos(t), np.sqrt(mu) * np.sin(t), 0 * t, 0 * t], 1)
    u = prob.solve_fixed_parameter(prob.from_orbit(t, x, 2 * np.pi, mu))
    mult = prob.multipliers(u)
    expected = np.exp(2 * np.pi * np.array([1.5, 0.0, -2 * mu, -4.0]))
    np.testing.assert_allclose(mult.real[:3], expected[:3], rtol=1e-9)
    # the smallest is limited by the discretisation of e^(−8π) (Gauss–Legendre collocation
    # acts as the (4,4) Padé approximant per interval), not by rounding
    assert mult.real[3] == pytest.approx(expected[3], rel=1e-5)
    assert abs(mult[1] - 1) < 1e-10 and np.abs(mult.imag).max() == 0.0


def test_from_hopf_builds_the_equilibrium_orbit_and_its_tangent():
    prob = hopf_problem(0.3, ntst=20)
    # q for −iω is conjugated automatically; any scaling
    u0, t0 = prob.from_hopf(np.zeros(2), 1.0, 3.0 * np.array([1.0, 1j]))
    assert u0.shape == t0.shape == (prob.n_unknowns,)
    assert u0[-2] == pytest.approx(2 * np.pi) and u0[-1] == 0.3
    np.testing.assert_array_equal(u0[:-2], 0.0)
    assert t0[-2] == t0[-1] == 0.0
    assert np.sum(prob.weights() * t0 ** 2) == pytest.approx(1.0)
    # the tangent is Re(q e^{2πiτ}) with q ∝ (1, −i): x = cos 2πτ, y = sin 2πτ (scaled)
    tau, _, _, _ = prob.orbit(u0)
    shape = t0[:-2].reshape(-1, 2)
    np.testing.assert_allclose(shape, np.stack([np.cos(2 * np.pi * tau),
                                                np.sin(2 * np.pi * tau)], 1), atol=1e-12)
    np.testing.assert_allclose(prob.residual(u0), 0.0, atol=1e-15)
    # with μ fixed at 0.3 and a finite amplitude, Newton lands on the circle r = √0.3
    u1, _ = prob.from_hopf(np.zeros(2), 1.0, np.array([1.0, -1j]), amplitude=0.4, mu=0.3)
    u = prob.solve_fixed_parameter(u1)
    assert u[-2] == pytest.approx(2 * np.pi, abs=1e-10)
    assert prob.norm_max(u, 1) == pytest.approx(np.sqrt(0.3), abs=1e-8)


# --------------------------------------------------------------------------- Jacobian
def test_jacobian_matches_finite_differences():
    prob = vdp_problem(6, ncol=3)
    tau = prob.node_times()
    rng = np.random.default_rng(1)
    x = np.stack([2 * np.cos(2 * np.pi * tau), -2 * np.sin(2 * np.pi * tau)], 1)
    x += 0.05 * rng.normal(size=x.shape)
    u = np.concatenate([x.ravel(), [6.5, 1.3]])
    prob.set_reference(u + 0.01 * rng.normal(size=u.size))
    jac = prob.jacobian(u)
    assert jac.format == "csr" and jac.shape == (prob.n_equations, prob.n_unknowns)
    dense = jac.toarray()
    fd = np.empty_like(dense)
    eps = 1e-6
    for i in range(u.size):
        du = np.zeros(u.size)
        du[i] = eps
        fd[:, i] = (prob.residual(u + du) - prob.residual(u - du)) / (2 * eps)
    np.testing.assert_allclose(dense, fd, atol=1e-8 * np.abs(dense).max())
    assert np.abs(dense[:, -1]).max() > 0.1 and np.abs(dense[:, -2]).max() > 0.1


# --------------------------------------------------------------------------- accuracy
@pytest.mark.parametrize(("ncol", "ntsts"), [(2, [30, 40, 54, 72]), (3, [24, 32, 44, 60]),
                                             (4, [20, 26, 34, 44])])
def test_period_superconverges_like_h_to_the_2ncol(vdp_samples, ncol, ntsts):
    _, fine = solve_vdp(vdp_samples, 150, 4)
    assert fine[-2] == pytest.approx(VDP_PERIOD, abs=1e-12)
    errors = [abs(solve_vdp(vdp_samples, k, ncol)[1][-2] - fine[-2]) for k in ntsts]
    slope = -np.polyfit(np.log(ntsts), np.log(errors), 1)[0]
    assert slope >= 2 * ncol - 1


def test_van_der_pol_period_with_mesh_adaptation(vdp_samples):
    prob, u = solve_vdp(vdp_samples, 30, adapt=2)
    assert abs(u[-2] - VDP_PERIOD) < 1e-8
    h = np.diff(prob.mesh)
    assert h.max() / h.min() > 1.5  # the mesh did change
    _, uniform = solve_vdp(vdp_samples, 20)
    _, adapted = solve_vdp(vdp_samples, 20, adapt=2)
    assert abs(adapted[-2] - VDP_PERIOD) < 0.5 * abs(uniform[-2] - VDP_PERIOD)
    assert abs(prob.multipliers(u)[0] - 1) < 1e-6


# --------------------------------------------------------------------------- a kink
@pytest.fixture(scope="module")
def kink_period():
    """Period of the kinked oscillator by simulation, integrating each smooth region
    separately (terminal events at |x| = 1) at tolerance 1e-12, over ten periods."""
    a = KINK_A

    def region(side):
        def rhs(t, x):
            return [x[1], (1 - x[0] ** 2) * x[1] - x[0] - KINK_K * (x[0] - side * a) * side ** 2]

        def leave_up(t, x):
            return x[0] - a

        def leave_down(t, x):
            return x[0] + a

        leave_up.terminal = leave_down.terminal = True  # type: ignore[attr-defined]
        if side == 0:
            leave_up.direction, leave_down.direction = 1, -1  # type: ignore[attr-defined]
            events = [leave_up, leave_down]
        else:
            ev = leave_up if side == 1 else leave_down
            ev.direction = -side  # type: ignore[attr-defined]
            events = [ev]

        def section(t, x):
            return x[1]

        section.direction = -1  # type: ignore[attr-defined]
        return rhs, events + [section]

    t, x, side, crossings = 0.0, np.array([2.0, 0.0]), 1, []
    while True:
        rhs, events = region(side)
        sol = solve_ivp(rhs, (t, 45.0), x, method="DOP853", rtol=1e-12, atol=1e-12,
                        events=events)
        crossings += [tc for tc, xc in zip(sol.t_events[-1], sol.y_events[-1], strict=True)
                      if xc[0] > 0]
        if sol.status != 1:
            break
        hit = next(i for i in range(len(events) - 1) if sol.t_events[i].size)
        t, x = sol.t_events[hit][0], sol.y_events[hit][0]
        side = 0 if side else (1 if hit == 0 else -1)
    periods = np.diff(crossings)
    assert abs(periods[-1] - periods[-2]) < 1e-12
    return periods[-1]


def test_kinked_orbit_converges_and_the_mesh_concentrates_at_the_switch(vdp_samples,
                                                                        kink_period):
    errors, kink_intervals = [], []
    for ntst in (20, 160):
        prob, u = solve_vdp(vdp_samples, ntst, kink=True, adapt=3)
        errors.append(abs(u[-2] - kink_period))
        tau = np.linspace(0, 1, 20001)
        x = prob.evaluate(u, tau)[:, 0]
        cross = tau[np.flatnonzero(np.diff(np.sign(np.abs(x) - KINK_A)))]
        assert cross.size == 4
        j = np.searchsorted(prob.mesh, cross) - 1
        kink_intervals.append(np.diff(prob.mesh)[j].max() * ntst)
        assert np.diff(prob.mesh).min() >= MIN_INTERVAL_FRACTION / ntst * (1 - 1e-12)
    # without the switching surface the order drops (an interval contains the kink) but the
    # error still falls by more than 100 from 20 to 160 intervals
    assert errors[1] < 3e-6 and errors[1] < 1e-2 * errors[0]
    assert kink_intervals[1] < 0.3  # the intervals at the switch shrank below 0.3/ntst
    # with the switching surface known, the crossings become mesh points: full accuracy
    prob, u = solve_vdp(vdp_samples, 40, kink=True, adapt=3,
                        switching=lambda x, p: np.abs(x[..., 0]) - KINK_A)
    cross = prob.crossings(u)
    assert cross.size == 4
    assert np.abs(cross[:, None] - prob.mesh[None, :]).min(axis=1).max() < 1e-8
    assert abs(u[-2] - kink_period) < 1e-9
    assert abs(prob.multipliers(u)[0] - 1) < 1e-6


# --------------------------------------------------------------------------- mesh handling
def test_accept_adapts_every_few_points_and_keeps_lengths(vdp_samples):
    prob, u = solve_vdp(vdp_samples, 16, adapt_every=2)
    t = np.zeros(u.size)
    t[:-2] = u[:-2] / np.sqrt(np.sum(prob.weights() * u ** 2))
    t[-2] = 0.3
    norm = np.sqrt(np.sum(prob.weights() * t ** 2))
    mesh0 = prob.mesh
    u1, t1 = prob.accept(u, t)
    np.testing.assert_array_equal(prob.mesh, mesh0)
    assert u1 is u and t1 is t
    tau = np.linspace(0, 1, 501)
    before = prob.evaluate(u, tau)
    u2, t2 = prob.accept(u, t)  # second point: the mesh is redistributed
    assert not np.allclose(prob.mesh, mesh0)
    assert u2.shape == t2.shape == u.shape
    assert u2[-2] == u[-2] and u2[-1] == u[-1]
    assert t2[-2] == pytest.approx(0.3, rel=1e-2) and t2[-1] == 0.0
    assert np.sqrt(np.sum(prob.weights() * t2 ** 2)) == pytest.approx(norm)
    # the interpolated orbit is the same curve, and it nearly solves the new equations
    np.testing.assert_allclose(prob.evaluate(u2, tau), before, atol=1e-3)
    assert np.abs(prob.residual(u2)).max() < 0.05
    u3 = prob.solve_fixed_parameter(u2)
    assert abs(u3[-2] - VDP_PERIOD) < abs(u[-2] - VDP_PERIOD)


def test_remesh_doubles_the_intervals(vdp_samples):
    prob, u = solve_vdp(vdp_samples, 12, adapt=1)
    mesh = prob.mesh
    tau = np.linspace(0, 1, 301)
    before = prob.evaluate(u, tau)
    u2 = prob.remesh(u, 24)
    assert prob.ntst == 24 and u2.size == prob.n_unknowns == (24 * 4 + 1) * 2 + 2
    np.testing.assert_allclose(prob.mesh[::2], mesh, atol=1e-15)
    np.testing.assert_allclose(prob.evaluate(u2, tau), before, atol=1e-12)
    u2 = prob.solve_fixed_parameter(u2)
    assert abs(u2[-2] - VDP_PERIOD) < abs(u[-2] - VDP_PERIOD) / 10


def test_evaluate_and_norm_max_of_the_piecewise_polynomial(vdp_samples):
    prob, u = solve_vdp(vdp_samples, 40, adapt=1)
    tau, x, _, _ = prob.orbit(u)
    np.testing.assert_allclose(prob.evaluate(u, tau), x, atol=1e-14)
    np.testing.assert_allclose(prob.evaluate(u, tau + 1.0), x, atol=1e-12)  # periodic
    fine = prob.evaluate(u, np.linspace(0, 1, 200001))
    for i in range(2):
        top = prob.norm_max(u, i)
        assert np.abs(fine[:, i]).max() <= top < np.abs(fine[:, i]).max() + 1e-9
    assert prob.norm_max(u, 0) == pytest.approx(2.00861986, abs=1e-7)  # van der Pol amplitude


def test_from_orbit_with_uneven_samples():
    mu = 0.3
    prob = hopf_problem(mu, ntst=20)
    rng = np.random.default_rng(3)
    t = np.sort(np.concatenate([[0.0, 2 * np.pi], rng.uniform(0, 2 * np.pi, 120)]))
    x = np.sqrt(mu) * np.stack([np.cos(t), np.sin(t)], 1)
    u = prob.from_orbit(t + 5.0, x, 2 * np.pi, mu)
    assert np.abs(prob.residual(u)).max() < 1e-3
    u = prob.solve_fixed_parameter(u)
    assert u[-2] == pytest.approx(2 * np.pi, abs=1e-10)
    with pytest.raises(InputError):
        prob.from_orbit(t[t < 3.0], x[t < 3.0], 2 * np.pi, mu)  # half a period only


def test_bad_input_is_rejected():
    with pytest.raises(InputError):
        hopf_problem(ntst=1)
    with pytest.raises(InputError):
        hopf_problem(ncol=8)
    with pytest.raises(InputError):
        PeriodicProblem(hopf_f, hopf_fx, hopf_fp, np.array([0.3]), 1, 2)
    prob = hopf_problem()
    with pytest.raises(InputError):
        prob.residual(np.zeros(10))
    with pytest.raises(InputError):
        prob.from_hopf(np.zeros(2), -1.0, np.array([1.0, 1j]))
    with pytest.raises(InputError):
        prob.norm_max(np.zeros(prob.n_unknowns), 2)


# --------------------------------------------------------------------------- the gear model
def test_thota_torsional_shimmy_orbit_from_simulation(thota):
    compiled = thota.compiled()
    p = thota.param_vector(preset("thota2009"), 40.0, 150e3)

    def rhs(t, x):
        return compiled.rhs(x, p)

    settle = solve_ivp(rhs, (0.0, 20.0), [0.05, 0, 0, 0, 0], method="DOP853",
                       rtol=1e-6, atol=1e-9)

    def up(t, x):
        return x[0]

    up.direction = 1  # type: ignore[attr-defined]
    sim = solve_ivp(rhs, (0.0, 0.3), settle.y[:, -1], method="DOP853", rtol=1e-11,
                    atol=1e-13, dense_output=True, events=up)
    t0, t1 = sim.t_events[0][-2:]
    period = t1 - t0
    t = np.linspace(t0, t1, 400)
    x = sim.sol(t).T
    amp = np.abs(x[:, 0]).max()
    assert period == pytest.approx(0.0945, rel=1e-3) and amp == pytest.approx(0.135, rel=1e-2)

    prob = PeriodicProblem(compiled.rhs, compiled.jac, compiled.jac_p, p,
                           thota.param_index("V"), 5, ntst=40, ncol=4)
    u = prob.solve_fixed_parameter(prob.from_orbit(t, x, period, 40.0))
    assert u[-1] == 40.0
    assert u[-2] == pytest.approx(period, rel=1e-4)
    assert prob.norm_max(u, 0) == pytest.approx(amp, rel=1e-3)
    mult = prob.multipliers(u)
    assert abs(mult[0] - 1) < 1e-6
    assert np.all(np.abs(mult[1:]) < 1)  # a stable orbit


def test_thota_jacobian_matches_finite_differences(thota):
    compiled = thota.compiled()
    p = thota.param_vector(preset("thota2009"), 40.0, 150e3)
    prob = PeriodicProblem(compiled.rhs, compiled.jac, compiled.jac_p, p,
                           thota.param_index("V"), 5, ntst=4, ncol=3)
    tau = prob.node_times()
    amp = np.array([0.13, 9.0, 0.001, 0.06, 0.03])
    x = amp * np.cos(2 * np.pi * tau[:, None] + np.arange(5))
    u = np.concatenate([x.ravel(), [0.095, 40.0]])
    prob.set_reference(u)
    dense = prob.jacobian(u).toarray()
    fd = np.empty_like(dense)
    for i in range(u.size):
        du = np.zeros(u.size)
        du[i] = 1e-6 * max(abs(u[i]), 1e-2)
        fd[:, i] = (prob.residual(u + du) - prob.residual(u - du)) / (2 * du[i])
    scale = np.abs(dense).max(axis=0)  # per column
    assert np.all(np.abs(dense - fd) <= 1e-6 * scale + 1e-9)
