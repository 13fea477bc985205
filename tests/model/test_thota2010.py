"""The 7-state model (torsion, lateral and longitudinal bending): equations against a hand
calculation, derivatives against finite differences, straight rolling against a bracketing
root finder, and the linearisation at straight rolling against the 5-state model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from finite_differences import central_differences  # tests/finite_differences.py
from shimmylab.model import get_model
from shimmylab.model.params import preset

STATE_IN = np.array([0.05, -1.3, 2e-3, 0.04, 0.015, -0.3, 0.02])  # |α| < αm
STATE_OUT = np.array([-0.2, 2.0, -1e-3, 0.1, -0.01, 0.5, -0.07])  # |α| > αm
FIVE = [0, 1, 2, 3, 6]  # the states shared with the 5-state model


@pytest.fixture(scope="module")
def m7():
    return get_model("thota2010")


@pytest.fixture(scope="module")
def m5():
    return get_model("thota2009")


@pytest.fixture(scope="module")
def g7():
    return preset("thota2010")


def hand_rhs(x, g, V, Fz):
    """The equations of the 2010 continuation files, written out independently."""
    psi, psi_d, delta, delta_d, beta, beta_d, lam = x
    pb = g.phi + beta
    e_eff = g.e * math.cos(pb) + (g.R + g.e * math.sin(pb)) * math.tan(pb)
    theta = psi * math.cos(pb)
    alpha = math.atan(lam / g.L)
    m_ka = (g.k_alpha * g.alpha_m / math.pi * math.sin(alpha * math.pi / g.alpha_m) * Fz
            if abs(alpha) <= g.alpha_m else 0.0)
    a7 = math.atan(7 * math.tan(alpha))
    f_kl = g.k_lambda * a7 * math.cos(0.95 * a7) * Fz
    m_dl = g.c_lambda * psi_d * math.cos(pb) / V
    psi_dd = (-g.k_psi * psi - g.c_psi * psi_d - m_ka - e_eff * f_kl - m_dl
              + Fz * math.sin(pb) * e_eff * math.sin(theta)) / g.Iz
    delta_dd = (-g.k_delta * delta - g.c_delta * delta_d
                - g.lg * f_kl * math.cos(theta) * math.cos(pb) * math.cos(delta)
                + Fz * e_eff * math.sin(theta)) / g.Ix
    beta_dd = (-g.k_beta * beta - g.c_beta * beta_d
               - g.lg * f_kl * math.sin(theta) * math.cos(pb) + Fz * g.lg * math.sin(pb)) / g.Iy
    lam_d = (V * math.sin(theta) + (e_eff - g.h) * psi_d * math.cos(theta) * math.cos(pb)
             - V / g.L * lam * math.cos(theta) + g.lg * delta_d * math.cos(delta))
    return np.array([psi_d, psi_dd, delta_d, delta_dd, beta_d, beta_dd, lam_d])


def _p5(m5, m7, p7, **over):
    """The 5-state parameter vector with the same gear (and overrides)."""
    values = {n: p7[m7.param_index(n)] for n in m5.parameters}
    values.update(over)
    return np.array([values[n] for n in m5.parameters])


def beta0_brentq(g, Fz):
    def f(b):
        return g.k_beta * b - Fz * g.lg * math.sin(g.phi + b)

    return brentq(f, -0.5, 0.5, xtol=1e-15, rtol=4 * np.finfo(float).eps)


@pytest.mark.parametrize("x", [STATE_IN, STATE_OUT])
def test_rhs_matches_hand_calculation(m7, g7, x):
    p = m7.param_vector(g7, 40.0, 60e3)
    np.testing.assert_allclose(m7.compiled().rhs(x, p), hand_rhs(x, g7, 40.0, 60e3),
                               rtol=1e-13, atol=1e-11)



@pytest.mark.parametrize("x", [STATE_IN, STATE_OUT])
def test_jacobians_against_central_differences(m7, g7, x):
    c = m7.compiled()
    p = m7.param_vector(g7, 40.0, 60e3)
    jac = c.jac(x, p)
    np.testing.assert_allclose(jac, central_differences(lambda z: c.rhs(z, p), x, 1e-6),
                               rtol=1e-6, atol=1e-7 * np.abs(jac).max())
    jp = c.jac_p(x, p)
    np.testing.assert_allclose(jp, central_differences(lambda q: c.rhs(x, q), p, 1e-6),
                               rtol=1e-5, atol=1e-7 * np.abs(jp).max())


@pytest.mark.parametrize("Fz", [1e3, 20e3, 60e3, 150e3, 400e3])
def test_beta0_against_brentq(m7, g7, Fz):
    p = m7.param_vector(g7, 30.0, Fz)
    x = m7.straight_rolling(p)
    b = beta0_brentq(g7, Fz)
    assert x[4] == pytest.approx(b, rel=1e-12, abs=1e-15)
    # the equation of β₀ itself to 1e-12 (relative to the stiffness moment)
    residual = g7.k_beta * x[4] - Fz * g7.lg * math.sin(g7.phi + x[4])
    assert abs(residual) <= 1e-12 * g7.k_beta * abs(x[4])
    np.testing.assert_array_equal(x[[0, 1, 2, 3, 5, 6]], 0.0)


def test_straight_rolling_vectorised_with_zero_residual(m7, g7):
    p = m7.param_vector(g7, np.array([1.0, 50.0, 150.0])[:, None],
                        np.array([20e3, 60e3, 200e3]))
    x = m7.straight_rolling(p)
    assert x.shape == (3, 3, 7)
    r = m7.compiled().rhs(x, p)
    assert np.abs(r).max() <= 1e-9  # β̈ residual in rad/s², of moments ~1e5 N m / 300 kg m²
    np.testing.assert_allclose(x[..., 4], np.broadcast_to(
        [beta0_brentq(g7, f) for f in (20e3, 60e3, 200e3)], (3, 3)), rtol=1e-12)
    # β₀ does not depend on V
    np.testing.assert_array_equal(x[0, :, 4], x[2, :, 4])


@pytest.mark.parametrize("V", [5.0, 40.0, 120.0])
def test_linearisation_is_the_5_state_one_at_the_bent_rake(m7, m5, g7, V):
    """At straight rolling the β rows and columns decouple, and the other five are the
    5-state Jacobian with φ replaced by φ + β₀ (both cos factors (*) are 1 there)."""
    p7 = m7.param_vector(g7, V, 60e3)
    x7 = m7.straight_rolling(p7)
    j7 = m7.compiled().jac(x7, p7)
    p5 = _p5(m5, m7, p7, phi=g7.phi + x7[4])
    j5 = m5.compiled().jac(np.zeros(5), p5)
    np.testing.assert_allclose(j7[np.ix_(FIVE, FIVE)], j5, rtol=1e-13, atol=1e-12)
    np.testing.assert_array_equal(j7[np.ix_(FIVE, [4, 5])], 0.0)
    np.testing.assert_array_equal(j7[np.ix_([4, 5], FIVE)], 0.0)


@pytest.mark.parametrize("V", [5.0, 40.0, 120.0])
def test_stiff_strut_limit_gives_5_state_eigenvalues(m7, m5, g7, V):
    """kβ → ∞: β₀ → 0, and the eigenvalues of the five non-β states are those of the
    5-state model with the same gear (kβ = 1e14: β₀ ≈ 4e-10 rad)."""
    p7 = m7.param_vector(g7, V, 60e3, k_beta=1e14)
    x7 = m7.straight_rolling(p7)
    assert abs(x7[4]) < 1e-9
    w7 = np.linalg.eigvals(m7.compiled().jac(x7, p7)[np.ix_(FIVE, FIVE)])
    w5 = np.linalg.eigvals(m5.compiled().jac(np.zeros(5), _p5(m5, m7, p7)))
    w7, w5 = np.sort_complex(w7), np.sort_complex(w5)
    np.testing.assert_allclose(w7, w5, rtol=1e-8, atol=1e-8 * np.abs(w5).max())


def test_outputs_and_loads(m7, g7):
    p = m7.param_vector(g7, 40.0, 60e3)
    out = m7.compiled().outputs(STATE_IN, p)
    assert out["M_bending_y"] == pytest.approx(g7.k_beta * 0.015 + g7.c_beta * -0.3)
    assert out["M_bending"] == pytest.approx(g7.k_delta * 2e-3 + g7.c_delta * 0.04)
    assert out["M_torsion"] == pytest.approx(g7.k_psi * 0.05 + g7.c_psi * -1.3)
    assert out["phi_beta"] == pytest.approx(g7.phi + 0.015)
    assert set(m7.loads) == {"torsion", "bending_lateral", "bending_longitudinal", "axial"}
    assert m7.oscillatory_groups == ("torsional", "lateral", "longitudinal")


def test_no_straight_rolling_is_its_own_error():
    """Beyond the fore-aft buckling load Fz lg cos φ ≈ kβ the Newton iteration from the
    model's guess finds no equilibrium: a NoEquilibriumError (which scans that step in Fz,
    e.g. the search for isolated branches, take as 'no straight rolling here')."""
    from shimmylab.model.base import NoEquilibriumError

    model = get_model("thota2010")
    gear = preset("thota2010")
    beta0 = model.straight_rolling(model.param_vector(gear, 50.0, 1.1e6))[model.index("beta")]
    assert 0.5 < beta0 < 1.0
    with pytest.raises(NoEquilibriumError, match="thota2010"):
        model.straight_rolling(model.param_vector(gear, 50.0, 1.5e6))
