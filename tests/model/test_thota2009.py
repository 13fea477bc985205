"""The 5-state model: equations against a hand calculation, derivatives against finite
differences, vectorisation, and the scalar kernels against the numpy functions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from finite_differences import central_differences  # tests/finite_differences.py

# a state with |α| < αm (smooth part) and one with |α| > αm (aligning moment zero)
STATE_IN = np.array([0.05, -1.3, 2e-3, 0.04, 0.02])
STATE_OUT = np.array([-0.2, 2.0, -1e-3, 0.1, -0.07])


def hand_rhs(x, g, V, Fz):
    """Eqs. (1)-(13) of Thota et al. (2009), written out independently of the model file."""
    psi, psi_d, delta, delta_d, lam = x
    e_eff = g.e * math.cos(g.phi) + (g.R + g.e * math.sin(g.phi)) * math.tan(g.phi)
    theta = psi * math.cos(g.phi)
    alpha = math.atan(lam / g.L)
    m_ka = (g.k_alpha * g.alpha_m / math.pi * math.sin(alpha * math.pi / g.alpha_m) * Fz
            if abs(alpha) <= g.alpha_m else 0.0)
    f_kl = g.k_lambda * math.atan(7 * math.tan(alpha)) * math.cos(
        0.95 * math.atan(7 * math.tan(alpha))) * Fz
    m_dl = g.c_lambda * psi_d * math.cos(g.phi) / V
    m_f1 = m_ka + e_eff * f_kl
    m_ld = g.lg * f_kl * math.cos(theta) * math.cos(g.phi)
    psi_dd = -(g.k_psi * psi + g.c_psi * psi_d + m_f1 + m_dl
               - Fz * math.sin(g.phi) * e_eff * math.sin(theta)) / g.Iz
    delta_dd = -(g.k_delta * delta + g.c_delta * delta_d + m_ld
                 - Fz * e_eff * math.sin(theta)) / g.Ix
    lam_d = (-V / g.L * lam + V * math.sin(theta) + g.lg * delta_d * math.cos(delta)
             + (e_eff - g.h) * math.cos(theta) * psi_d * math.cos(g.phi))
    return np.array([psi_d, psi_dd, delta_d, delta_dd, lam_d])


@pytest.mark.parametrize("x", [STATE_IN, STATE_OUT])
def test_rhs_matches_hand_calculation(thota, gear, x):
    p = thota.param_vector(gear, 40.0, 150e3)
    got = thota.compiled().rhs(x, p)
    np.testing.assert_allclose(got, hand_rhs(x, gear, 40.0, 150e3), rtol=1e-13, atol=1e-12)


def test_effective_caster_and_equilibrium(thota, gear):
    # e_eff for Table 1: 0.12 cos φ + (0.362 + 0.12 sin φ) tan φ
    # = 0.118523 + 0.380774 * 0.158376 = 0.178839 m (hand calculation)
    e_eff = 0.178839
    # at x = 0 the only ψ-term of the δ equation is Fz e_eff sin(ψ cos φ) / Ix
    jac = thota.compiled().jac(np.zeros(5), thota.param_vector(gear, 40.0, 150e3))
    assert jac[3, 0] == pytest.approx(150e3 * e_eff * math.cos(0.1571) / 600.0, rel=2e-6)
    p = thota.param_vector(gear, np.array([1.0, 100.0]), np.array([[0.0], [7e5]]))
    np.testing.assert_array_equal(thota.compiled().rhs(np.zeros(5), p), 0.0)



@pytest.mark.parametrize("x", [STATE_IN, STATE_OUT])
def test_state_derivatives_against_finite_differences(thota, gear, x):
    c = thota.compiled()
    p = thota.param_vector(gear, 40.0, 150e3)
    h = 1e-6
    np.testing.assert_allclose(c.jac(x, p), central_differences(lambda z: c.rhs(z, p), x, h),
                               rtol=1e-6, atol=1e-6 * np.abs(c.jac(x, p)).max())
    np.testing.assert_allclose(c.d2(x, p), central_differences(lambda z: c.jac(z, p), x, h),
                               rtol=1e-5, atol=1e-6 * np.abs(c.d2(x, p)).max())
    np.testing.assert_allclose(c.d3(x, p), central_differences(lambda z: c.d2(z, p), x, h),
                               rtol=1e-5, atol=1e-6 * np.abs(c.d3(x, p)).max())
    # symmetry of the higher derivatives
    d2, d3 = c.d2(x, p), c.d3(x, p)
    np.testing.assert_allclose(d2, d2.transpose(0, 2, 1), rtol=1e-12, atol=0)
    np.testing.assert_allclose(d3, d3.transpose(0, 2, 3, 1), rtol=1e-12, atol=1e-300)


@pytest.mark.parametrize("x", [STATE_IN, STATE_OUT, np.zeros(5)])
def test_parameter_derivatives_against_finite_differences(thota, gear, x):
    c = thota.compiled()
    p = thota.param_vector(gear, 40.0, 150e3)
    h = 1e-6
    jp = c.jac_p(x, p)
    assert jp.shape == (5, thota.n_params)
    np.testing.assert_allclose(jp, central_differences(lambda q: c.rhs(x, q), p, h), rtol=1e-6,
                               atol=1e-7 * max(np.abs(jp).max(), 1.0))
    jxp = c.jac_xp(x, p)
    np.testing.assert_allclose(jxp, central_differences(lambda q: c.jac(x, q), p, h), rtol=1e-5,
                               atol=1e-7 * np.abs(jxp).max())


def test_derivative_of_aligning_moment_jumps_at_the_limit(thota, gear):
    """Across |α| = αm the aligning moment is continuous but its slope jumps."""
    c = thota.compiled()
    p = thota.param_vector(gear, 40.0, 150e3)
    lam_m = gear.L * math.tan(gear.alpha_m)
    below, above = np.zeros(5), np.zeros(5)
    below[4], above[4] = lam_m * (1 - 1e-9), lam_m * (1 + 1e-9)
    np.testing.assert_allclose(c.rhs(below, p), c.rhs(above, p), atol=1e-4)
    jump = c.jac(below, p)[1, 4] - c.jac(above, p)[1, 4]
    # d/dλ of kα αm/π sin(απ/αm) Fz at α = αm, divided by -Iz
    dalpha = 1 / (gear.L * (1 + math.tan(gear.alpha_m) ** 2))
    expected = -gear.k_alpha * math.cos(math.pi) * 150e3 * dalpha / gear.Iz
    assert jump == pytest.approx(expected, rel=1e-6)


def test_vectorised_over_states_and_parameters(thota, gear):
    c = thota.compiled()
    rng = np.random.default_rng(1)
    x = rng.normal(scale=[0.1, 1.0, 1e-3, 0.05, 0.02], size=(7, 1, 5))
    V = np.array([5.0, 40.0, 150.0])
    p = thota.param_vector(gear, V, 3e5)  # (3, m)
    for fn in ("rhs", "jac", "jac_p", "d2", "d3", "jac_xp", "outputs"):
        batch = getattr(c, fn)(x, p)
        for i in range(7):
            for j in range(3):
                single = getattr(c, fn)(x[i, 0], p[j])
                if fn == "outputs":
                    for key in single:
                        assert batch[key][i, j] == pytest.approx(single[key], rel=1e-14)
                else:
                    np.testing.assert_array_equal(batch[i, j], single)


@pytest.mark.parametrize("fn", ["rhs", "jac", "jac_p", "d2", "d3", "jac_xp"])
def test_scalar_kernels_equal_numpy_functions(thota, gear, fn):
    c = thota.compiled()
    p = thota.param_vector(gear, 40.0, 150e3)
    for x in (STATE_IN, STATE_OUT):
        ref = getattr(c, fn)(x, p)
        out = np.full(ref.shape, np.nan)
        getattr(c.kernels, f"{fn}_k")(0.0, x, p, out)
        np.testing.assert_allclose(out, ref, rtol=1e-13, atol=1e-13 * np.abs(ref).max())


def test_outputs(thota, gear):
    c = thota.compiled()
    p = thota.param_vector(gear, 40.0, 150e3)
    out = c.outputs(STATE_IN, p)
    psi, psi_d, delta, delta_d, lam = STATE_IN
    assert out["delta_star"] == pytest.approx(2.5 * math.sin(delta), rel=1e-14)
    assert out["theta"] == pytest.approx(psi * math.cos(0.1571), rel=1e-14)
    assert out["gamma"] == pytest.approx(psi * math.sin(0.1571), rel=1e-14)
    assert out["alpha"] == pytest.approx(math.atan(lam / 0.3), rel=1e-14)
    assert out["M_torsion"] == pytest.approx(3.8e5 * psi + 300 * psi_d, rel=1e-14)
    assert out["M_bending"] == pytest.approx(6.1e6 * delta + 300 * delta_d, rel=1e-14)
    # F_Kλ is about 1e-3 Fz at these slip angles: the tyre side force is small
    assert abs(out["F_K_lambda"]) < 2e-3 * 150e3


def test_param_vector_rejects_unknown_override(thota, gear):
    from shimmylab.errors import InputError

    with pytest.raises(InputError, match="not a parameter"):
        thota.param_vector(gear, 40.0, 150e3, k_oleo=1.0)
    p = thota.param_vector(gear, 40.0, 150e3, phi=np.array([0.0, 0.1]))
    assert p.shape == (2, thota.n_params)
    assert p[1, thota.param_index("phi")] == 0.1


def test_integrator_kernel_with_hoisted_parameters(thota, gear):
    """rhs_fast_k reads parameter-only sub-expressions precomputed by rhs_extend."""
    c = thota.compiled()
    p = thota.param_vector(gear, 40.0, 150e3)
    q = c.module.rhs_extend(p)
    np.testing.assert_array_equal(q[: p.size], p)
    for x in (STATE_IN, STATE_OUT):
        out = np.empty(5)
        c.kernels.rhs_fast_k(0.0, x, q, out)
        np.testing.assert_allclose(out, c.rhs(x, p), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["rhs", "jac", "jac_p", "d2", "d3", "jac_xp", "switching"])
def test_the_kernel_functions_equal_the_numpy_functions(thota, gear, name: str) -> None:
    """CompiledModel.fast (numba kernels looped over rows) against the broadcasting numpy
    functions, on single points and on a batch, inside and outside the sliding limit."""
    c = thota.compiled()
    p = thota.param_vector(gear, 35.0, 400e3)
    x = np.random.default_rng(5).normal(scale=[0.05, 1.0, 0.01, 0.5, 0.2], size=(64, 5))
    numpy_f, kernel_f = getattr(c, name), getattr(c.fast, name)
    expected = numpy_f(x, p)
    scale = np.abs(expected).max()
    np.testing.assert_allclose(kernel_f(x, p), expected, rtol=1e-13, atol=1e-14 * scale)
    np.testing.assert_allclose(kernel_f(x[7], p), expected[7], rtol=1e-13, atol=1e-14 * scale)
    assert kernel_f(x[:0], p).shape == expected[:0].shape
