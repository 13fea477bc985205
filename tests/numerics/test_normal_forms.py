"""Tests of the first and second Lyapunov coefficients (Kuznetsov 2004, eq. (5.39),
Sect. 8.7.2).

Convention under test: q is normalised to <q, q> = 1, so that for the planar normal form
dx/dt = −ω y + a x r², dy/dt = ω x + a y r² (r² = x² + y²) the coefficient is exactly
l1 = 2a/ω (z = (x + iy)/√2 gives dz/dt = iω z + 2a z|z|², and l1 = Re(c1)/ω).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve
from sympy.polys.domains import QQ
from sympy.polys.rings import ring

from shimmylab.analyses.simulation import simulate
from shimmylab.analyses.stability import linear_hopf_points, precise_eigenvalue
from shimmylab.errors import InputError
from shimmylab.numerics.normal_forms import (
    DEGENERATE_RTOL,
    FD_STEP,
    BautinNormalForm,
    HopfNormalForm,
    bilinear,
    fd_multilinear_forms,
    first_lyapunov,
    lyapunov_at,
    second_lyapunov,
    second_lyapunov_at,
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
    mu = precise_eigenvalue(model, p, hopf.mode).real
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
    mu = precise_eigenvalue(thota, p, hopf.mode).real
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


# =========================================================================== second coefficient
# Convention under test: with <q, q> = 1 the planar normal form dx/dt = −ωy + (a r² + b r⁴) x,
# dy/dt = ωx + (a r² + b r⁴) y has z = (x + iy)/√2, r² = 2|z|², hence c1 = 2a, c2 = 4b and
# l2 = Re(c2)/ω = 4b/ω.
R3, x, y, z = ring("x,y,z", QQ)
GENS = (x, y, z)


def taylor_tensors(field: list, order: int = 5) -> list[np.ndarray]:
    """Derivative tensors of orders 1..order at the origin of a field of sympy polynomials
    (ring elements or expressions in X, Y, Z): the monomial c x^α gives c α! at every
    ordering of the multi-index α."""
    n = len(field)
    out = [np.zeros((n,) * (k + 1)) for k in range(1, order + 1)]
    for i, fi in enumerate(field):
        terms = (fi.items() if hasattr(fi, "items")
                 else sp.Poly(sp.expand(fi), *[X, Y, Z][:n]).terms())
        for alpha, coeff in terms:
            k = sum(alpha)
            if 0 < k <= order:
                idx = [j for j, a in enumerate(alpha) for _ in range(a)]
                value = float(coeff) * math.prod(math.factorial(a) for a in alpha)
                for perm in set(itertools.permutations(idx)):
                    out[k - 1][(i, *perm)] = value
    return out


def planar_bautin(omega: float, a: float, b: float, a_rot: float = 0.0, b_rot: float = 0.0,
                  extra: tuple[sp.Expr, sp.Expr] = (0, 0)) -> list[sp.Expr]:
    r2 = X**2 + Y**2
    grow, turn = a * r2 + b * r2**2, a_rot * r2 + b_rot * r2**2
    return [-omega * Y + grow * X - turn * Y + extra[0], omega * X + grow * Y + turn * X + extra[1]]


def non_contributing_terms(seed: int) -> tuple[sp.Expr, sp.Expr]:
    """Arbitrary quartic terms and the non-resonant quintic ones (every z^j z̄^k with
    j + k = 5 except z³ z̄²): without quadratic terms neither reaches the z|z|⁴ coefficient."""
    rng = np.random.default_rng(seed)
    zc = X + sp.I * Y
    quartic = [sum(sp.Rational(int(c), 5) * X**j * Y**(4 - j)
                   for j, c in enumerate(rng.integers(-6, 7, size=5))) for _ in range(2)]
    quintic = sp.expand(sum(sp.Rational(int(c), 4) * zc**j * sp.conjugate(zc)**(5 - j)
                            for j, c in zip((5, 4, 2, 1, 0), rng.integers(-5, 6, size=5),
                                            strict=True)))
    return quartic[0] + sp.re(quintic), quartic[1] + sp.im(quintic)


@pytest.mark.parametrize(("omega", "a", "b", "extra"),
                         [(1.0, 0.0, -0.5, False), (2.5, 0.0, 1.3, True),
                          (0.7, 0.0, -2.0, True), (1.6, 0.4, 0.9, True)])
def test_second_planar_normal_form_exact(omega, a, b, extra):
    """l2 = 4b/ω, whatever the rotation terms (Im c1, Im c2), quartic terms and non-resonant
    quintic terms; also for a ≠ 0 (l1 = 2a/ω), where c2 is the exact normal-form term."""
    terms = non_contributing_terms(int(10 * omega)) if extra else (0, 0)
    field = planar_bautin(omega, a, b, a_rot=0.3 * extra, b_rot=-0.8 * extra, extra=terms)
    nf = second_lyapunov(*taylor_tensors(field))
    assert isinstance(nf, BautinNormalForm) and nf.step is None
    assert nf.omega == pytest.approx(omega, rel=1e-14)
    assert nf.l1 == pytest.approx(2 * a / omega, abs=1e-14)
    assert nf.l2 == pytest.approx(4 * b / omega, rel=1e-13)
    assert nf.c2.real == pytest.approx(4 * b, rel=1e-13)
    assert nf.c1 == pytest.approx(2 * a + 2j * 0.3 * extra, abs=1e-13)


def kuznetsov_planar_l2(f: sp.Expr, g: sp.Expr, omega: float) -> float:
    """l2 of dx/dt = −ωy + f, dy/dt = ωx + g at l1 = 0 by the planar formula for l2(0) in
    the Taylor coefficients g_kl of dz/dt = iωz + Σ g_kl z^k z̄^l / (k! l!), z = x + iy
    (Kuznetsov 2004, Sect. 8.3) — a derivation independent of the n-dimensional one.  With
    z = x + iy the eigenvector is (1, −i)/2, |q|² = 1/2, so l2 of <q, q> = 1 is 4× this."""
    zs, zb = sp.symbols("zs zb")
    G = sp.Poly(sp.expand((f + sp.I * g).subs({X: (zs + zb) / 2, Y: (zs - zb) / (2 * sp.I)},
                                                simultaneous=True)), zs, zb)

    def gk(k: int, m: int) -> complex:
        return complex(G.coeff_monomial(zs**k * zb**m)) * math.factorial(k) * math.factorial(m)

    g20, g11, g02, g30, g21, g12, g03 = (gk(2, 0), gk(1, 1), gk(0, 2), gk(3, 0), gk(2, 1),
                                         gk(1, 2), gk(0, 3))
    g40, g31, g22, g13, g32 = gk(4, 0), gk(3, 1), gk(2, 2), gk(1, 3), gk(3, 2)
    c = np.conj
    w = omega
    t1 = g32.real / w
    t2 = (g20 * c(g31) - g11 * (4 * g31 + 3 * c(g22)) - g02 * (g40 + c(g13)) / 3
          - g30 * g12).imag / w**2
    t3 = ((g20 * (c(g11) * (3 * g12 - c(g30)) + g02 * (c(g12) - g30 / 3) + c(g02) * g03 / 3)
           + g11 * (c(g02) * (5 * c(g30) / 3 + 3 * g12) + g02 * c(g03) / 3 - 4 * g11 * g30)).real
          + 3 * (g20 * g11).imag * g21.imag) / w**3
    t4 = ((g11 * c(g02) * (c(g20)**2 - 3 * c(g20) * g11 - 4 * g11**2)).imag
          + (g20 * g11).imag * (3 * (g20 * g11).real - 2 * abs(g02)**2)) / w**4
    return (t1 + t2 + t3 + t4) / 12


@pytest.mark.parametrize("seed", [5, 11])
def test_second_generic_planar_against_the_planar_formula(seed):
    """Random quadratic to quintic terms, the coefficient of x³ in dx/dt chosen so that
    l1 = 0 (l1 is affine in it): (N1)-(N8) agree with the planar formula."""
    omega = 1.7
    rng = np.random.default_rng(seed)
    monomials = [X**j * Y**(k - j) for k in range(2, 6) for j in range(k + 1)]
    f0, g0 = (sum(sp.Rational(int(c), 7) * m
                  for c, m in zip(rng.integers(-9, 9, size=len(monomials)), monomials,
                                  strict=True)) for _ in range(2))

    def l1_of(s: float) -> float:
        field = [-omega * Y + f0 + s * X**3, omega * X + g0]
        return first_lyapunov(*taylor_tensors(field, order=3))[0]

    s0 = -l1_of(0.0) / (l1_of(1.0) - l1_of(0.0))
    f, g = f0 + sp.Float(s0, 30) * X**3, g0
    nf = second_lyapunov(*taylor_tensors([-omega * Y + f, omega * X + g]))
    assert abs(nf.l1) < 1e-14
    assert nf.l2 == pytest.approx(4 * kuznetsov_planar_l2(f, g, omega), rel=1e-12)


def coupled5(a, b, lam, omega, e):
    """:func:`coupled` with a quintic term e x r⁴, as polynomials with rational coefficients."""
    r2 = x**2 + y**2
    return [-omega * y + a * x * r2 + b * x * z + e * x * r2**2, omega * x + a * y * r2,
            -lam * z + x**2]


def coupled_a0(b, lam, omega):
    """The a of :func:`coupled` at which l1 = 0 (from :func:`coupled_l1`)."""
    return -b * (8 * omega**2 + 3 * lam**2) / (8 * lam * (4 * omega**2 + lam**2))


def _tmul(p, q, deg: int = 5):
    """Product of two ring elements truncated at total degree ``deg``."""
    out: dict = {}
    for mp, cp in p.items():
        dp = sum(mp)
        for mq, cq in q.items():
            if dp + sum(mq) <= deg:
                m = tuple(i + j for i, j in zip(mp, mq, strict=True))
                out[m] = out.get(m, 0) + cp * cq
    return R3(out)


def _compose(p, args, deg: int = 5):
    """p(args) truncated at degree ``deg`` (args without constant terms)."""
    powers = []
    for arg in args:
        pw = [R3.one]
        for _ in range(deg):
            pw.append(_tmul(pw[-1], arg, deg))
        powers.append(pw)
    out = R3.zero
    for m, c in p.items():
        term = R3(c)
        for i, k in enumerate(m):
            if k:
                term = _tmul(term, powers[i][k], deg)
        out += term
    return out


def nonlinear_change(field, Q, deg: int = 5):
    """The field in coordinates y with x = y + Q(y), Q quadratic, to degree ``deg``:
    dy/dt = (I + DQ(y))⁻¹ f(y + Q(y)), the inverse as the series Σ (−DQ)^k (DQ is linear)."""
    fx = [_compose(fi, [g + qi for g, qi in zip(GENS, Q, strict=True)], deg) for fi in field]
    DQ = [[qi.diff(g) for g in GENS] for qi in Q]
    out, term = list(fx), list(fx)
    for _ in range(deg - 1):
        term = [-sum((_tmul(DQ[i][j], term[j], deg) for j in range(3)), R3.zero)
                for i in range(3)]
        out = [o + t for o, t in zip(out, term, strict=True)]
    return out


def transform5(S: np.ndarray, tens: list[np.ndarray]) -> list[np.ndarray]:
    """Tensors (orders 1..5) of dy/dt = S⁻¹ f(S y), the field in the coordinates x = S y."""
    Si = np.linalg.inv(S)
    out = []
    for k, t in enumerate(tens, start=1):
        inner, outer = "BCDEF"[:k], "jklmn"[:k]
        spec = (f"ia,a{inner}," + ",".join(f"{u}{v}" for u, v in zip(inner, outer, strict=True))
                + f"->i{outer}")
        out.append(np.einsum(spec, Si, t, *([S] * k)))
    return out


B_LAM_OMEGA_E = (QQ(4, 5), QQ(9, 10), QQ(13, 10), QQ(-3, 5))
A0 = coupled_a0(*B_LAM_OMEGA_E[:3])


def test_second_invariant_under_linear_change_of_coordinates():
    """Orthogonal changes leave l2 unchanged; x = S y divides it by |S⁻¹ q|⁴."""
    tens = taylor_tensors(coupled5(A0, *B_LAM_OMEGA_E))
    nf = second_lyapunov(*tens)
    assert abs(nf.l1) < 1e-15 and nf.l2 < 0
    rng = np.random.default_rng(8)
    for _ in range(3):
        Q, _r = np.linalg.qr(rng.normal(size=(3, 3)))
        assert second_lyapunov(*transform5(Q, tens)).l2 == pytest.approx(nf.l2, rel=1e-11)
        S = rng.normal(size=(3, 3)) + 2 * np.eye(3)
        l2_y = second_lyapunov(*transform5(S, tens)).l2
        assert l2_y * np.linalg.norm(np.linalg.solve(S, nf.q)) ** 4 == pytest.approx(nf.l2,
                                                                                      rel=1e-10)


@pytest.mark.parametrize("a", [A0, A0 + QQ(3, 10)])
def test_second_invariant_under_nonlinear_change_of_coordinates(a):
    """x = y + Q(y) with a quadratic Q mixing all three variables, the new field written out
    exactly (sympy polynomials over the rationals, truncated at degree 5): the centre
    manifold and the normal form change, l1 and l2 do not — at l1 = 0 and also at l1 ≠ 0,
    which checks the c1-terms kept in (N5), (N6).  Im c2 changes (it depends on the free
    component <p, h21> of the centre manifold), as it should."""
    field = coupled5(a, *B_LAM_OMEGA_E)
    Q = [QQ(3, 10) * x * y - QQ(1, 5) * z**2 + QQ(1, 2) * x * z,
         QQ(2, 5) * x**2 - QQ(1, 3) * y * z + QQ(1, 6) * z**2,
         QQ(1, 4) * x * y + QQ(1, 2) * y**2 - QQ(1, 7) * x * z]
    before = second_lyapunov(*taylor_tensors(field))
    after = second_lyapunov(*taylor_tensors(nonlinear_change(field, Q)))
    assert after.l1 == pytest.approx(before.l1, abs=1e-14)
    assert after.l2 == pytest.approx(before.l2, rel=1e-12)
    assert abs(after.c2.imag - before.c2.imag) > 1e-3


def test_second_coupled_against_simulation():
    """ż = −λz + x² fed back through b x z, a = a0 so that l1 = 0, plus e x r⁴: the decay of
    the amplitude per revolution on the centre manifold.  On the section y = 0, x = ξ > 0 the
    normal-form amplitude is |z| = ξ/√2 (1 + O(ξ²)) (q = (1, −i, 0)/√2; the field is odd in
    (x, y), so the correction is even), and |z| changes by 2π l2 |z|⁵ per revolution, so
    Δξ = (π/2) l2 ξ⁵ (1 + O(ξ²)); two amplitudes extrapolate the O(ξ²) away."""
    omega, lam, b, e = 1.0, 2.0, 1.0, -0.5
    a = coupled_a0(b, lam, omega)
    nf = second_lyapunov(*taylor_tensors(coupled5(QQ(-5, 32), QQ(1), QQ(2), QQ(1), QQ(-1, 2))))
    assert a == -5 / 32 and abs(nf.l1) < 1e-15
    assert nf.l2 == pytest.approx(-67 / 64, rel=1e-13)  # a rational number, as it happens
    alpha = (2 * omega**2 + lam**2) / (lam * (4 * omega**2 + lam**2))  # manifold z ≈ α x²

    def rhs(t, u):
        X_, Y_, Z_ = u
        r2 = X_ * X_ + Y_ * Y_
        return [-omega * Y_ + a * X_ * r2 + b * X_ * Z_ + e * X_ * r2 * r2,
                omega * X_ + a * Y_ * r2, -lam * Z_ + X_ * X_]

    def section(t, u):
        return u[1]

    section.direction = 1
    estimates = {}
    for xi in (0.1, 0.14):
        sol = solve_ivp(rhs, (0, 7 * 2 * np.pi / omega), [xi, 0.0, alpha * xi**2],
                        method="DOP853", rtol=1e-12, atol=1e-15, events=section)
        xs = sol.y_events[0][:, 0]
        xs = xs[xs > 0][2:]  # after two revolutions the off-manifold transient is < 1e-7
        estimates[xi] = np.mean(np.diff(xs) / (np.pi / 2 * xs[:-1] ** 5))
    l2_sim = (0.14**2 * estimates[0.1] - 0.1**2 * estimates[0.14]) / (0.14**2 - 0.1**2)
    assert estimates[0.1] == pytest.approx(nf.l2, rel=0.01)
    assert l2_sim == pytest.approx(nf.l2, rel=0.003)


# ------------------------------------------------------------- finite-difference D and E
X1, X2, X3 = SYM3 = sp.symbols("x1 x2 x3", real=True)
TRIG_FIELD = [sp.sin(X2) * sp.cos(X1) + sp.Rational(3, 10) * sp.sin(X1 * X3),
              -sp.sin(X1) + X2**2 / 5 + X2 * sp.atan(3 * X3) / 2 + X1 * X2 * X3,
              -2 * X3 + X2 * (sp.exp(X1 / 2) * sp.cos(X3) - 1) + X1**2]
"""A model-like field (trigonometric, exponential, atan): Jacobian at 0 with ±i and −2,
nonzero derivatives of every order, nonlinear scale ~ 1/3 (from atan(3 x3))."""


@pytest.fixture(scope="module")
def trig_derivatives():
    """Exact derivative tensors of :data:`TRIG_FIELD` as functions of the point (orders
    1..5), from sympy, one expression per sorted multi-index."""
    n = 3
    memo: dict = {}

    def d(i: int, idx: tuple[int, ...]) -> sp.Expr:
        if (i, idx) not in memo:
            memo[i, idx] = (TRIG_FIELD[i] if not idx
                            else sp.diff(d(i, idx[:-1]), SYM3[idx[-1]]))
        return memo[i, idx]

    def tensor_function(k: int):
        keys = [(i, *idx) for i in range(n)
                for idx in itertools.combinations_with_replacement(range(n), k)]
        fn = sp.lambdify([SYM3], [d(key[0], key[1:]) for key in keys], "numpy")

        def call(pt):
            vals = fn(list(pt))
            out = np.zeros((n,) * (k + 1))
            for key, v in zip(keys, vals, strict=True):
                for perm in set(itertools.permutations(key[1:])):
                    out[(key[0], *perm)] = v
            return out

        return call

    return {k: tensor_function(k) for k in range(1, 6)}


def test_fd_multilinear_forms_match_exact_derivatives(trig_derivatives):
    """At a generic point, D and E from differences of the exact d3 against the exact 4th and
    5th derivatives, for random complex arguments: relative errors ≈ 6e-10 (D) and 5e-10 (E)
    at the default step, ≈ 6e-6 and 5e-6 at ten times that step (the h⁴ truncation error)."""
    d3, d4, d5 = trig_derivatives[3], trig_derivatives[4], trig_derivatives[5]
    x0 = np.array([0.3, -0.2, 0.15])
    rng = np.random.default_rng(2)
    v = [rng.normal(size=3) + 1j * rng.normal(size=3) for _ in range(5)]
    exact_d = np.einsum("ijklm,j,k,l,m->i", d4(x0), *v[:4])
    exact_e = np.einsum("ijklmn,j,k,l,m,n->i", d5(x0), *v)
    for step, tol in ((None, 2e-9), (10 * FD_STEP, 2e-5)):
        D, E = fd_multilinear_forms(d3, x0, step)
        err_d = np.max(np.abs(D(*v[:4]) - exact_d)) / np.max(np.abs(exact_d))
        err_e = np.max(np.abs(E(*v) - exact_e)) / np.max(np.abs(exact_e))
        assert err_d < tol and err_e < tol
        # symmetric up to the FD error: the differentiated slot may be any
        err_sym = np.max(np.abs(D(v[3], v[1], v[2], v[0]) - exact_d)) / np.max(np.abs(exact_d))
        assert err_sym < tol


def test_second_lyapunov_with_fd_forms(trig_derivatives):
    """At the Hopf point 0 of :data:`TRIG_FIELD` (no symmetry: every term of (N1)-(N8) is
    present) l2 from FD forms agrees with l2 from the exact tensors, and the tensor and
    function forms of D, E give the same result."""
    zero = np.zeros(3)
    A, B, C, D, E = (trig_derivatives[k](zero) for k in range(1, 6))
    exact = second_lyapunov(A, B, C, D, E)
    assert exact.omega == pytest.approx(1.0, rel=1e-14) and abs(exact.l2) > 1e-2
    d4, d5 = fd_multilinear_forms(trig_derivatives[3], zero)
    fd = second_lyapunov(A, B, C, d4, d5)
    assert fd.l2 == pytest.approx(exact.l2, rel=1e-8)
    assert fd.l1 == exact.l1 == pytest.approx(first_lyapunov(A, B, C)[0], rel=1e-14)

    def d4_exact(a, b, c, d):
        return np.einsum("ijklm,j,k,l,m->i", D, a, b, c, d)

    def d5_exact(a, b, c, d, e):
        return np.einsum("ijklmn,j,k,l,m,n->i", E, a, b, c, d, e)

    assert second_lyapunov(A, B, C, d4_exact, d5_exact).l2 == pytest.approx(exact.l2,
                                                                             rel=1e-13)


def test_second_bad_input():
    A, B, C, D, E = taylor_tensors(planar_bautin(1.0, 0.0, 1.0))
    with pytest.raises(InputError, match="D"):
        second_lyapunov(A, B, C, D[:1], E)
    with pytest.raises(InputError, match="E"):
        second_lyapunov(A, B, C, D, lambda *v: np.zeros(3))
    with pytest.raises(InputError, match="complex pair"):
        second_lyapunov(np.diag([-1.0, -2.0]), B, C, D, E)
    # a second pair at ±2i: strong resonance 1:2
    A4 = np.zeros((4, 4))
    A4[:2, :2] = A
    A4[2:, 2:] = [[0.0, -2.0], [2.0, 0.0]]
    z4, z5, z6 = np.zeros((4,) * 3), np.zeros((4,) * 5), np.zeros((4,) * 6)
    with pytest.raises(InputError, match="resonance 1:2"):
        second_lyapunov(A4, z4, np.zeros((4,) * 4), z5, z6, omega=1.0)
    A3 = np.zeros((3, 3))
    A3[:2, :2] = A
    with pytest.raises(InputError, match="zero-Hopf"):
        second_lyapunov(A3, np.zeros((3,) * 3), np.zeros((3,) * 4), np.zeros((3,) * 5),
                        np.zeros((3,) * 6))
    with pytest.raises(InputError, match="step"):
        fd_multilinear_forms(lambda u: np.zeros((2,) * 4), np.zeros(2), step=0.0)
    D_fd, _ = fd_multilinear_forms(lambda u: np.zeros((2,) * 3), np.zeros(2))
    with pytest.raises(InputError, match="d3"):
        D_fd(*([np.ones(2)] * 4))


# --------------------------------------------------------------- the gear's Bautin points
def bautin_point(model, gear, V, Fz, omega):
    """The generalised Hopf point of straight rolling near (V, Fz): Re λ = 0 and l1 = 0 for
    the eigenvalue λ nearest iω, by a 2-D Newton-type solve."""
    cm = model.compiled()
    x0 = np.zeros(model.n_states)

    def critical(u):
        p = model.param_vector(gear, u[0], u[1] * 1e3)
        w = np.linalg.eigvals(cm.jac(x0, p))
        return p, w[np.argmin(np.abs(w - 1j * omega))]

    def residual(u):
        p, lam = critical(u)
        return [lam.real, 1e6 * lyapunov_at(model, p, x0, lam.imag).l1]

    u, _info, ier, msg = fsolve(residual, [V, Fz / 1e3], xtol=1e-13, full_output=True)
    assert ier == 1, msg
    p, lam = critical(u)
    return u[0], u[1] * 1e3, p, lam


@pytest.mark.parametrize(("V", "Fz", "omega", "l2_expected"),
                         [(3.957, 478.7e3, 79.14, -3.4073206e-6),
                          (162.00, 398.5e3, 87.14, -1.7511271e-5)])
def test_thota_second_lyapunov_at_bautin_points(thota, gear, V, Fz, omega, l2_expected):
    """The two DH points of the straight-rolling torsional Hopf curve: l1 = 0 there (to the
    rounding of its terms) and l2 is finite, nonzero and independent of the FD step (×10
    and ÷10 change it by < 1e-3 relative; in fact by < 3e-5 and < 1e-7).  Both l2 < 0: the fold
    of limit cycles starting at each point lies on the side where l1 > 0."""
    V_dh, Fz_dh, p, lam = bautin_point(thota, gear, V, Fz, omega)
    assert V_dh == pytest.approx(V, abs=1e-2) and Fz_dh == pytest.approx(Fz, rel=1e-3)
    assert abs(lam.real) < 1e-9 * abs(lam)
    x0 = np.zeros(thota.n_states)
    nf1 = lyapunov_at(thota, p, x0, lam.imag)
    assert nf1.criticality == "degenerate"
    nf = second_lyapunov_at(thota, p, x0, lam.imag)
    assert nf.step == FD_STEP and nf.omega == pytest.approx(lam.imag, rel=1e-12)
    assert nf.l1 == pytest.approx(nf1.l1, abs=1e-15)
    assert np.isfinite(nf.l2) and nf.l2 != 0
    for step in (FD_STEP / 10, FD_STEP * 10):
        other = second_lyapunov_at(thota, p, x0, lam.imag, step=step)
        assert abs(other.l2 / nf.l2 - 1) < 1e-3
    assert nf.l2 == pytest.approx(l2_expected, rel=1e-6)
    with pytest.raises(InputError, match="p"):
        second_lyapunov_at(thota, p[:-1])
