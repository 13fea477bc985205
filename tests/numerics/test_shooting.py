"""Tests of the monodromy matrix and of periodic orbits by single shooting."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from shimmylab.analyses.simulation import simulate
from shimmylab.errors import InputError
from shimmylab.model.base import Model, Quantity
from shimmylab.numerics.shooting import (
    ShootingError,
    flow_with_monodromy,
    monodromy,
    periodic_orbit_by_shooting,
    shooting_multipliers,
    variational_source,
)


class Planar(Model):
    """ẋ = M x − c x r², r² = x² + y²: linear for c = 0, the Hopf normal form for
    M = [[μ, −1], [1, μ]], c = 1 (orbit r = √μ, period 2π, multipliers 1, exp(−4πμ))."""

    name = "test_planar"
    description = "planar test system"
    states = (Quantity("x", "x", "1", "first coordinate", "osc"),
              Quantity("y", "y", "1", "second coordinate", "osc"))
    parameters = ("m00", "m01", "m10", "m11", "c")
    outputs = (Quantity("r2", "r²", "1", "squared radius"),)

    def equations(self, x: Sequence, p: Mapping) -> list:
        r2 = x[0] ** 2 + x[1] ** 2
        return [p["m00"] * x[0] + p["m01"] * x[1] - p["c"] * x[0] * r2,
                p["m10"] * x[0] + p["m11"] * x[1] - p["c"] * x[1] * r2]

    def output_expressions(self, x: Sequence, p: Mapping) -> dict:
        return {"r2": x[0] ** 2 + x[1] ** 2}

    def energy_weights(self, p: np.ndarray) -> np.ndarray:
        return np.ones(np.shape(p)[:-1] + (2,))


@pytest.fixture(scope="module")
def planar():
    return Planar()


def hopf_p(mu: float) -> np.ndarray:
    return np.array([mu, -1.0, 1.0, mu, 1.0])


def test_variational_source_is_valid_python():
    src = variational_source("some.kernels", 3)
    compile(src, "<generated>", "exec")
    assert "from some.kernels import jac_k" in src and "N_AUGMENTED = 12" in src


def test_linear_system_monodromy_is_expm(planar):
    M = np.array([[-0.3, 2.0], [-1.5, 0.1]])
    p = np.concatenate([M.ravel(), [0.0]])
    x0 = np.array([0.4, -1.1])
    T = 1.7
    xT, Phi = flow_with_monodromy(planar, p, x0, T)
    E = expm(M * T)
    np.testing.assert_allclose(Phi, E, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(xT, E @ x0, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(monodromy(planar, p, x0, T), Phi, rtol=0, atol=0)
    w = shooting_multipliers(planar, p, x0, T)
    np.testing.assert_allclose(np.sort_complex(w), np.sort_complex(np.linalg.eigvals(E)),
                               rtol=1e-9)
    assert np.all(np.diff(np.abs(w)) <= 0)


@pytest.mark.parametrize("mu", [0.05, 0.2])
def test_hopf_normal_form_orbit(planar, mu):
    p = hopf_p(mu)
    x, T, mult = periodic_orbit_by_shooting(planar, p, np.array([0.3, 0.1]), 6.0)
    assert np.hypot(*x) == pytest.approx(np.sqrt(mu), rel=1e-10)
    assert T == pytest.approx(2 * np.pi, rel=1e-10)
    np.testing.assert_allclose(mult, [1.0, np.exp(-4 * np.pi * mu)], rtol=1e-9, atol=1e-10)
    # the returned point lies on the phase hyperplane through the guess, normal to the flow
    f_ref = planar.compiled().rhs(np.array([0.3, 0.1]), p)
    assert f_ref @ (x - [0.3, 0.1]) == pytest.approx(0.0, abs=1e-14)


def test_shooting_errors(planar):
    p = hopf_p(0.05)
    with pytest.raises(ShootingError, match="equilibrium"):
        periodic_orbit_by_shooting(planar, p, np.zeros(2), 6.0)
    with pytest.raises(ShootingError, match="converge"):  # no orbit for mu < 0
        periodic_orbit_by_shooting(planar, hopf_p(-0.05), np.array([0.3, 0.1]), 6.0,
                                   max_iter=5)
    with pytest.raises(InputError):
        monodromy(planar, p, np.zeros(3), 1.0)
    with pytest.raises(InputError):
        monodromy(planar, p, np.zeros(2), -1.0)
    with pytest.raises(InputError):
        monodromy(planar, p[:-1], np.zeros(2), 1.0)


# --------------------------------------------------------------------------- the gear model
@pytest.fixture(scope="module")
def shimmy_orbit(thota, gear):
    """Torsional shimmy at V = 40 m/s, Fz = 150 kN: shoot from a settled simulation."""
    V, Fz = 40.0, 150e3
    traj = simulate(V, Fz, gear=gear, model=thota, t_end=10.0, rtol=1e-10)
    p = thota.param_vector(gear, V, Fz)
    x, T, mult = periodic_orbit_by_shooting(thota, p, traj.x[-1], 0.0945)
    return p, x, T, mult


def test_thota_shimmy_orbit_is_stable(thota, shimmy_orbit):
    p, x, T, mult = shimmy_orbit
    assert T == pytest.approx(0.0945, abs=2e-4)
    k = np.argmin(np.abs(mult - 1))
    assert abs(mult[k] - 1) < 1e-8
    others = np.delete(mult, k)
    assert np.all(np.abs(others) < 1)
    # the point is on the orbit: one period of the flow brings it back
    xT, _ = flow_with_monodromy(thota, p, x, T)
    assert np.max(np.abs(xT - x)) <= 1e-10 * np.max(np.abs(x))


def test_thota_monodromy_against_scipy(thota, shimmy_orbit):
    """The compiled augmented system against SciPy's DOP853 on the numpy rhs and Jacobian."""
    p, x, T, _ = shimmy_orbit
    cm = thota.compiled()
    n = thota.n_states

    def aug(t, y):
        J = cm.jac(y[:n], p)
        return np.concatenate([cm.rhs(y[:n], p), (J @ y[n:].reshape(n, n)).ravel()])

    sol = solve_ivp(aug, (0.0, T), np.concatenate([x, np.eye(n).ravel()]), method="DOP853",
                    rtol=1e-12, atol=1e-14)
    Phi_ref = sol.y[n:, -1].reshape(n, n)
    Phi = monodromy(thota, p, x, T)
    np.testing.assert_allclose(Phi, Phi_ref, rtol=0, atol=1e-8 * np.max(np.abs(Phi_ref)))


def test_thota_liouville(thota, shimmy_orbit):
    """det Φ(T) = exp(∫ tr f_x(x(t)) dt) (Liouville's formula), i.e. the product of the
    multipliers."""
    from scipy.integrate import simpson

    p, x, T, mult = shimmy_orbit
    t = np.linspace(0.0, T, 4001)
    sol = solve_ivp(lambda _t, y: thota.compiled().rhs(y, p), (0.0, T), x, method="DOP853",
                    t_eval=t, rtol=1e-12, atol=1e-14)
    trace = np.trace(thota.compiled().jac(sol.y.T, p), axis1=-2, axis2=-1)
    log_det = simpson(trace, x=t)
    assert np.log(abs(np.prod(mult))) == pytest.approx(log_det, rel=1e-6)
    assert np.linalg.det(monodromy(thota, p, x, T)) > 0


def test_thota_monodromy_is_fast(thota, shimmy_orbit):
    p, x, T, _ = shimmy_orbit
    monodromy(thota, p, x, T)
    t0 = time.perf_counter()
    for _ in range(10):
        monodromy(thota, p, x, T)
    assert (time.perf_counter() - t0) / 10 < 0.05
