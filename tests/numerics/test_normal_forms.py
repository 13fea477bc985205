"""Tests of the first Lyapunov coefficient (Kuznetsov 2004, eq. (5.39)).

Convention under test: q is normalised to <q, q> = 1, so that for the planar normal form
dx/dt = −ω y + a x r², dy/dt = ω x + a y r² (r² = x² + y²) the coefficient is exactly
l1 = 2a/ω (z = (x + iy)/√2 gives dz/dt = iω z + 2a z|z|², and l1 = Re(c1)/ω).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from shimmylab.analyses.simulation import simulate
from shimmylab.analyses.stability import _precise_eigenvalue, linear_hopf_points
from shimmylab.errors import InputError
from shimmylab.numerics.normal_forms import (
    DEGENERATE_RTOL,
    HopfNormalForm,
    bilinear,
    first_lyapunov,
    lyapunov_at,
    trilinear,
)

X, Y, Z = sp.symbols("x y z", real=True)


def tensors(field: list[sp.Expr], variables: list[sp.Symbol]
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Jacobian, second and third derivative tensors of a polynomial field at the origin."""
    n = len(variables)
    at0 = dict.fromkeys(variables, 0)
    idx = range(n)

    def d(i: int, *v: int) -> float:
        return float(sp.diff(field[i], *(variables[k] for k in v)).subs(at0))

    A = np.array([[d(i, j) for j in idx] for i in idx])
    B = np.array([[[d(i, j, k) for k in idx] for j in idx] for i in idx])
    C = np.array([[[[d(i, j, k, m) for m in idx] for k in idx] for j in idx] for i in idx])
    return A, B, C


def planar(omega: float, a: float) -> list[sp.Expr]:
    r2 = X**2 + Y**2
    return [-omega * Y + a * X * r2, omega * X + a * Y * r2]


def coupled(omega: float, a: float, b: float, lam: float) -> list[sp.Expr]:
    r2 = X**2 + Y**2
    return [-omega * Y + a * X * r2 + b * X * Z, omega * X + a * Y * r2, -lam * Z + X**2]


def coupled_l1(omega: float, a: float, b: float, lam: float) -> float:
    """Closed form of l1 for :func:`coupled`, by the centre manifold.

    To second order the centre manifold is z = h(x, y) = α x² + β x y + γ y².  Invariance,
    h_x ẋ + h_y ẏ = −λ h + x² with ẋ = −ω y, ẏ = ω x, gives (coefficients of x², xy, y²)

        β ω = 1 − λ α,   2ω (γ − α) = −λ β,   −β ω = −λ γ,

    so β = 2ω / (4ω² + λ²), γ = 2ω² / (λ (4ω² + λ²)), α = (2ω² + λ²) / (λ (4ω² + λ²)).
    On the manifold ẋ = −ω y + a x r² + b (α x³ + β x² y + γ x y²) + O(4), ẏ = ω x + a y r²,
    a planar system without quadratic terms, whose coefficient (Guckenheimer & Holmes,
    eq. (3.4.11)) is Re c1 = (f_xxx + f_xyy + g_xxy + g_yyy) / 16 = a + b (3α + γ) / 8
    = a + b (8ω² + 3λ²) / (8λ (4ω² + λ²)).  With <q, q> = 1, l1 = 2 Re c1 / ω.
    """
    re_c1 = a + b * (8 * omega**2 + 3 * lam**2) / (8 * lam * (4 * omega**2 + lam**2))
    return 2 * re_c1 / omega


def transform(S: np.ndarray, A: np.ndarray, B: np.ndarray, C: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tensors of dy/dt = S⁻¹ f(S y), the field in the coordinates x = S y."""
    Si = np.linalg.inv(S)
    return (Si @ A @ S, np.einsum("ia,abc,bj,ck->ijk", Si, B, S, S),
            np.einsum("ia,abcd,bj,ck,dl->ijkl", Si, C, S, S, S))


@pytest.mark.parametrize(("omega", "a"), [(1.0, -0.7), (2.5, 0.3), (0.4, -1.9)])
def test_planar_normal_form_exact(omega, a):
    l1, om, q, p = first_lyapunov(*tensors(planar(omega, a), [X, Y]))
    assert om == pytest.approx(omega, rel=1e-14)
    assert l1 == pytest.approx(2 * a / omega, rel=1e-13)
    # q = (1, -i)/√2 up to a phase
    assert abs(np.vdot(np.array([1, -1j]) / np.sqrt(2), q)) == pytest.approx(1.0, abs=1e-15)


def test_eigenvector_normalisation():
    A, B, C = tensors(coupled(1.3, 0.2, 0.9, 0.7), [X, Y, Z])
    rng = np.random.default_rng(3)
    A, B, C = transform(rng.normal(size=(3, 3)), A, B, C)
    _, om, q, p = first_lyapunov(A, B, C)
    np.testing.assert_allclose(A @ q, 1j * om * q, atol=1e-13)
    np.testing.assert_allclose(A.T @ p, -1j * om * p, atol=1e-13)
    assert np.vdot(p, q) == pytest.approx(1.0, abs=1e-14)
    assert np.vdot(q, q).real == pytest.approx(1.0, abs=1e-14)
    j = np.argmax(np.abs(q))
    assert q[j].imag == 0 and q[j].real > 0


def test_multilinear_forms():
    rng = np.random.default_rng(0)
    d2 = rng.normal(size=(3, 3, 3))
    d3 = rng.normal(size=(3, 3, 3, 3))
    u, v, w = (rng.normal(size=3) + 1j * rng.normal(size=3) for _ in range(3))
    i = 1
    expected2 = sum(d2[i, j, k] * u[j] * v[k] for j in range(3) for k in range(3))
    expected3 = sum(d3[i, j, k, m] * u[j] * v[k] * w[m]
                    for j in range(3) for k in range(3) for m in range(3))
    assert bilinear(d2, u, v)[i] == pytest.approx(expected2, rel=1e-13)
    assert trilinear(d3, u, v, w)[i] == pytest.approx(expected3, rel=1e-13)


def test_quadratic_terms_against_guckenheimer_holmes():
    """A planar field with generic quadratic and cubic terms: l1 = 2 a_GH / ω, with a_GH of
    Guckenheimer & Holmes, eq. (3.4.11), a formula independent of (5.39)."""
    omega = 1.7
    rng = np.random.default_rng(1)
    c = rng.integers(-9, 9, size=14) / 7
    monomials = [X**2, X * Y, Y**2, X**3, X**2 * Y, X * Y**2, Y**3]
    f = sum(ci * mi for ci, mi in zip(c[:7], monomials, strict=True))
    g = sum(ci * mi for ci, mi in zip(c[7:], monomials, strict=True))
    l1, *_ = first_lyapunov(*tensors([-omega * Y + f, omega * X + g], [X, Y]))

    def d(e: sp.Expr, *v: sp.Symbol) -> float:
        return float(sp.diff(e, *v).subs({X: 0, Y: 0}))

    a_gh = ((d(f, X, X, X) + d(f, X, Y, Y) + d(g, X, X, Y) + d(g, Y, Y, Y)) / 16
            + (d(f, X, Y) * (d(f, X, X) + d(f, Y, Y)) - d(g, X, Y) * (d(g, X, X) + d(g, Y, Y))
               - d(f, X, X) * d(g, X, X) + d(f, Y, Y) * d(g, Y, Y)) / (16 * omega))
    assert l1 == pytest.approx(2 * a_gh / omega, rel=1e-12)


@pytest.mark.parametrize(("omega", "a", "b", "lam"),
                         [(1.0, 0.0, 1.0, 1.0), (1.7, 0.3, 0.8, 1.3), (0.6, -0.2, -2.0, 5.0)])
def test_coupled_stable_direction(omega, a, b, lam):
    """ż = −λz + x² fed back through b x z: the B-terms of (5.39) reproduce the centre
    manifold reduction of :func:`coupled_l1`."""
    l1, om, *_ = first_lyapunov(*tensors(coupled(omega, a, b, lam), [X, Y, Z]))
    assert om == pytest.approx(omega, rel=1e-14)
    assert l1 == pytest.approx(coupled_l1(omega, a, b, lam), rel=1e-12)


def test_invariance_under_linear_change_of_coordinates():
    """With <q, q> = 1 the coefficient is invariant under orthogonal changes of coordinates;
    under a general x = S y it is divided by |S⁻¹ q|² (the l1 of the unnormalised
    eigenvector S⁻¹ q is invariant)."""
    A, B, C = tensors(coupled(1.7, 0.3, 0.8, 1.3), [X, Y, Z])
    l1, _, q, _ = first_lyapunov(A, B, C)
    rng = np.random.default_rng(7)
    for _ in range(5):
        Q, _r = np.linalg.qr(rng.normal(size=(3, 3)))
        assert first_lyapunov(*transform(Q, A, B, C))[0] == pytest.approx(l1, rel=1e-10)
        S = rng.normal(size=(3, 3)) + 2 * np.eye(3)
        l1_y = first_lyapunov(*transform(S, A, B, C))[0]
        assert l1_y * np.linalg.norm(np.linalg.solve(S, q)) ** 2 == pytest.approx(l1, rel=1e-10)
        assert np.sign(l1_y) == np.sign(l1)


def test_omega_selects_the_pair():
    """Two pairs ±i and ±3i, each with its own cubic coefficient."""
    x1, y1, x2, y2 = sp.symbols("x1 y1 x2 y2", real=True)
    field = [-y1 + 0.5 * x1 * (x1**2 + y1**2), x1 + 0.5 * y1 * (x1**2 + y1**2),
             -3 * y2 - 0.2 * x2 * (x2**2 + y2**2), 3 * x2 - 0.2 * y2 * (x2**2 + y2**2)]
    tens = tensors(field, [x1, y1, x2, y2])
    l1, om, *_ = first_lyapunov(*tens, omega=2.9)
    assert om == pytest.approx(3.0) and l1 == pytest.approx(2 * -0.2 / 3.0, rel=1e-13)
    l1, om, *_ = first_lyapunov(*tens, omega=1.1)
    assert om == pytest.approx(1.0) and l1 == pytest.approx(2 * 0.5 / 1.0, rel=1e-13)


def test_default_pair_is_closest_to_the_axis():
    A, B, C = tensors(planar(2.0, -1.0), [X, Y])
    A2 = np.zeros((4, 4))
    A2[:2, :2] = A
    A2[2:, 2:] = [[-0.5, -5.0], [5.0, -0.5]]  # a damped pair further from the axis
    B2 = np.zeros((4, 4, 4))
    C2 = np.zeros((4, 4, 4, 4))
    C2[:2, :2, :2, :2] = C
    l1, om, *_ = first_lyapunov(A2, B2, C2)
    assert om == pytest.approx(2.0) and l1 == pytest.approx(-1.0, rel=1e-13)


def test_bad_input():
    A, B, C = tensors(planar(1.0, 1.0), [X, Y])
    with pytest.raises(InputError, match="complex pair"):
        first_lyapunov(np.diag([-1.0, -2.0]), B, C)
    with pytest.raises(InputError, match="shape"):
        first_lyapunov(A, B[:1], C)
    with pytest.raises(InputError, match="omega"):
        first_lyapunov(A, B, C, omega=-1.0)
    A3 = np.zeros((3, 3))
    A3[:2, :2] = A
    with pytest.raises(InputError, match="zero-Hopf"):
        first_lyapunov(A3, np.zeros((3, 3, 3)), np.zeros((3, 3, 3, 3)))


# --------------------------------------------------------------------------- the gear model
@pytest.fixture(scope="module")
def hopf_points(thota, gear):
    return {Fz: linear_hopf_points(thota, gear, Fz) for Fz in (150e3, 500e3)}


def test_finite_difference_tensors(thota, gear, hopf_points):
    """l1 from the exact d2, d3 agrees with l1 from tensors built by central differences of
    the exact Jacobian.  (At straight rolling B vanishes, the model being odd in x, so only
    the C-term contributes.)"""
    h0 = hopf_points[150e3][0]
    p = thota.param_vector(gear, h0.V, h0.Fz)
    cm = thota.compiled()
    n = thota.n_states
    x0 = np.zeros(n)
    A, B, C = cm.jac(x0, p), cm.d2(x0, p), cm.d3(x0, p)
    assert np.max(np.abs(B)) == 0.0
    h = 3e-5
    E = h * np.eye(n)
    B_fd = np.stack([(cm.jac(E[k], p) - cm.jac(-E[k], p)) / (2 * h) for k in range(n)], -1)
    C_fd = np.zeros((n, n, n, n))
    for k in range(n):
        for m in range(n):
            C_fd[:, :, k, m] = (cm.jac(E[k] + E[m], p) - cm.jac(E[k] - E[m], p)
                                - cm.jac(E[m] - E[k], p) + cm.jac(-E[k] - E[m], p)) / (4 * h * h)
    np.testing.assert_allclose(B_fd, 0.0, atol=1e-6 * np.max(np.abs(C)))
    l1 = first_lyapunov(A, B, C)[0]
    l1_fd = first_lyapunov(A, B_fd, C_fd)[0]
    assert l1_fd == pytest.approx(l1, rel=1e-5)


def test_thota_criticality_matches_the_paper(thota, gear, hopf_points):
    """Paper: both torsional Hopf points at 150 kN supercritical, the lower one at 500 kN
    subcritical."""
    lo150, hi150 = (h for h in hopf_points[150e3] if h.mode == "torsional")
    lo500 = hopf_points[500e3][0]
    assert lo500.mode == "torsional" and lo500.V == pytest.approx(4.15, abs=0.01)
    results = {}
    for name, h in (("150 kN low", lo150), ("150 kN high", hi150), ("500 kN low", lo500)):
        nf = lyapunov_at(thota, thota.param_vector(gear, h.V, h.Fz))
        assert isinstance(nf, HopfNormalForm)
        assert nf.omega == pytest.approx(h.omega, rel=1e-9)
        results[name] = nf
    assert results["150 kN low"].criticality == "supercritical"
    assert results["150 kN high"].criticality == "supercritical"
    assert results["500 kN low"].criticality == "subcritical"
    assert results["150 kN low"].l1 < 0 and results["150 kN high"].l1 < 0
    assert results["500 kN low"].l1 > 0


def _predicted_orbit(model, gear, hopf, nf, dV):
    """Normal-form prediction at V = V_H + dV: ż = (μ + iω) z + ω l1 z|z|², hence the orbit
    |z|² = −μ / (ω l1) and x(0) ≈ 2 Re(z q) (NaN when no orbit is predicted)."""
    p = model.param_vector(gear, hopf.V + dV, hopf.Fz)
    mu = _precise_eigenvalue(model, p, hopf.mode).real
    r2 = -mu / (nf.omega * nf.l1)
    return p, 2 * np.real(np.sqrt(abs(r2)) * nf.q), r2 > 0


@pytest.mark.parametrize(("Fz", "which", "dV"), [(150e3, 0, 0.004), (150e3, 1, -0.1),
                                                 (500e3, 0, -0.002)])
def test_thota_bifurcating_orbit_where_the_normal_form_says(thota, gear, hopf_points,
                                                            Fz, which, dV):
    """Independent check of sign and size of l1: shooting from the predicted orbit finds a
    periodic orbit with the predicted amplitude on the predicted side of the Hopf point
    (past it for a supercritical point, before it for the subcritical one at 500 kN, where
    straight rolling is torsionally stable but the lateral mode is already unstable, so that
    a simulation could not show the unstable cycle)."""
    from shimmylab.numerics.shooting import ShootingError, periodic_orbit_by_shooting

    hopf = hopf_points[Fz][which]
    nf = lyapunov_at(thota, thota.param_vector(gear, hopf.V, hopf.Fz))
    p, x0, exists = _predicted_orbit(thota, gear, hopf, nf, dV)
    assert exists
    x, T, mult = periodic_orbit_by_shooting(thota, p, x0, 2 * np.pi / nf.omega)
    assert T == pytest.approx(2 * np.pi / nf.omega, rel=1e-3)
    # amplitude of the torsion angle over one period of the orbit found
    traj = simulate(hopf.V + dV, Fz, gear=gear, model=thota, x0=x, t_end=T, dt_out=T / 400,
                    rtol=1e-12)
    amp = np.max(np.abs(traj.x[:, 0]))
    mu = _precise_eigenvalue(thota, p, hopf.mode).real
    predicted = 2 * abs(nf.q[0]) * np.sqrt(-mu / (nf.omega * nf.l1))
    assert amp == pytest.approx(predicted, rel=0.02)
    # the multiplier of the centre-manifold direction: < 1 supercritical, > 1 subcritical
    near_one = mult[np.argsort(np.abs(mult - 1))[:2]]
    other = near_one[np.argmax(np.abs(near_one - 1))]
    assert (abs(other) < 1) == (nf.criticality == "supercritical")
    # on the other side of the Hopf point no orbit of that size exists
    p_other, x0_other, exists_other = _predicted_orbit(thota, gear, hopf, nf, -dV)
    assert not exists_other
    with pytest.raises(ShootingError):
        periodic_orbit_by_shooting(thota, p_other, x0_other, 2 * np.pi / nf.omega,
                                   max_iter=15)


def test_torsion_only_and_degenerate_threshold(torsion, gear):
    h = linear_hopf_points(torsion, gear, 150e3)[0]
    p = torsion.param_vector(gear, h.V, h.Fz)
    nf = lyapunov_at(torsion, p)
    assert nf.criticality == "supercritical" and nf.l1 < 0
    assert nf.q.shape == (3,) and nf.p.shape == (3,)
    huge = lyapunov_at(torsion, p, rtol_degenerate=1.0)
    assert huge.criticality == "degenerate" and huge.l1 == nf.l1
    assert 0 < DEGENERATE_RTOL < 1e-6
    with pytest.raises(InputError):
        lyapunov_at(torsion, p[:-1])
