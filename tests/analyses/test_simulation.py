"""Simulation against the paper's Fig. 5, against scipy, and against linear theory."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab.analyses.simulation import dominant_frequency, simulate
from shimmylab.analyses.stability import mode_eigenvalue
from shimmylab.errors import InputError


@pytest.fixture(scope="module")
def fig5a():
    return simulate(40.0, 150e3, t_end=20.0)


def test_fig5a_settles_into_torsional_shimmy_at_10_6_Hz(fig5a):
    s = fig5a.summary()
    assert fig5a.success
    assert s.motion == "torsional shimmy"
    assert s.frequency_Hz["psi"] == pytest.approx(10.6, abs=0.3)
    # the lateral stroke follows at the same frequency with a small amplitude (mm, not cm)
    assert s.frequency_Hz["delta"] == pytest.approx(s.frequency_Hz["psi"], rel=1e-3)
    assert np.degrees(s.amplitude["psi"]) > 3.0
    assert s.amplitude["delta_star"] < 5e-3


def test_fig5b_settles_into_lateral_shimmy_at_16_1_Hz():
    traj = simulate(175.0, 350e3, t_end=60.0, x0={"delta": 1e-3})
    s = traj.summary()
    assert s.motion == "lateral shimmy"
    assert s.frequency_Hz["delta"] == pytest.approx(16.1, abs=0.3)
    # ψ follows λ: considerably smaller torsion amplitude than in torsional shimmy
    assert np.degrees(s.amplitude["psi"]) < 3.0
    assert s.amplitude["delta_star"] > 0.05


def test_straight_rolling_decays_at_the_linear_rate(thota, gear):
    """Above the upper Hopf point (93.4 m/s at 150 kN) a small disturbance decays at the rate
    of the least damped eigenvalue: two independent computations of the same number."""
    V, Fz = 100.0, 150e3
    traj = simulate(V, Fz, x0={"psi": 1e-6}, t_end=20.0, rtol=1e-10, atol=1e-20)
    assert traj.summary().motion == "straight rolling"
    rate = mode_eigenvalue(thota, thota.param_vector(gear, V, Fz), "torsional").real
    psi = np.abs(traj["psi"])
    # envelope: maxima over 1 s windows between 5 s and 20 s, fitted by a straight line
    t_w = np.arange(5.0, 20.0, 1.0)
    env = [psi[(traj.t >= a) & (traj.t < a + 1)].max() for a in t_w]
    slope = np.polyfit(t_w, np.log(env), 1)[0]
    assert slope == pytest.approx(rate, rel=0.02)


def test_agrees_with_scipy_dop853(thota, gear):
    from scipy.integrate import solve_ivp

    c = thota.compiled()
    p = thota.param_vector(gear, 40.0, 150e3)
    x0 = np.array([0.01, 0.0, 0.0, 0.0, 0.0])
    ours = simulate(40.0, 150e3, x0=x0, t_end=2.0, rtol=1e-10, atol=1e-14)
    ref = solve_ivp(lambda t, x: c.rhs(x, p), (0, 2.0), x0, method="DOP853", rtol=1e-12,
                    atol=1e-16, t_eval=ours.t, dense_output=False)
    scale = np.abs(ref.y.T).max(axis=0)
    err = np.abs(ours.x - ref.y.T).max(axis=0) / scale
    assert err.max() < 1e-7


def test_error_decreases_with_tolerance():
    ref = simulate(40.0, 150e3, t_end=2.0, rtol=1e-12, atol=1e-16, dt_out=0.01)
    errors = []
    for rtol in (1e-6, 1e-8, 1e-10):
        tr = simulate(40.0, 150e3, t_end=2.0, rtol=rtol, atol=rtol * 1e-4, dt_out=0.01)
        errors.append(np.abs(tr["psi"] - ref["psi"]).max() / np.abs(ref["psi"]).max())
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-8


def test_dominant_frequency_of_a_sine():
    t = np.linspace(0, 10, 10001)
    assert dominant_frequency(t, np.sin(2 * np.pi * 10.37 * t)) == pytest.approx(10.37, abs=5e-3)


def test_outputs_and_exports(tmp_path, fig5a):
    import xarray as xr

    traj = fig5a
    assert traj["M_torsion"] == pytest.approx(3.8e5 * traj["psi"] + 300 * traj["psi_dot"])
    nc = traj.save(tmp_path / "ts.nc")
    ds = xr.open_dataset(nc)
    assert ds["psi"].attrs["units"] == "rad" and ds["delta_star"].attrs["units"] == "m"
    assert ds["t"].attrs["units"] == "s" and ds.attrs["V_m_s"] == 40.0
    np.testing.assert_array_equal(ds["psi"].values, traj["psi"])
    ds.close()
    csv = traj.save(tmp_path / "ts.csv")
    header = csv.read_text().splitlines()[0]
    assert header.startswith("t [s],psi [rad],psi_dot [rad/s]")
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[:, 1], traj["psi"], rtol=1e-9, atol=1e-15)
    with pytest.raises(InputError, match="out"):
        traj.save(tmp_path / "ts.xlsx")


def test_torsion_only_model_simulates(torsion):
    traj = simulate(40.0, 150e3, model=torsion, t_end=10.0)
    assert traj.x.shape[1] == 3
    assert traj.summary().motion == "torsional shimmy"


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"V": 0.0, "Fz": 1e5}, "V"),
    ({"V": 10.0, "Fz": -1.0}, "Fz"),
    ({"V": float("nan"), "Fz": 1e5}, "V"),
    ({"V": 10.0, "Fz": 1e5, "t_end": -1.0}, "t_end"),
    ({"V": 10.0, "Fz": 1e5, "x0": {"omega": 1.0}}, "x0"),
    ({"V": 10.0, "Fz": 1e5, "rtol": 1.0}, "rtol"),
])
def test_bad_arguments(kwargs, name):
    with pytest.raises(InputError) as err:
        simulate(**kwargs)
    assert str(err.value).startswith(name) and "\n" not in str(err.value)


def test_growing_transient_is_not_called_shimmy():
    """At (175 m/s, 350 kN) the lateral oscillation is still growing after 20 s."""
    s = simulate(175.0, 350e3, t_end=20.0).summary()
    assert s.motion == "quasiperiodic or not settled"
    assert s.envelope_change > 0.5


def test_two_frequencies_are_quasiperiodic(thota, gear):
    """A synthetic beat of the two modes' frequencies is neither shimmy nor decay."""
    from shimmylab.results import Trajectory

    t = np.linspace(0.0, 20.0, 20001)
    x = np.zeros((t.size, 5))
    x[:, 0] = 0.05 * np.sin(2 * np.pi * 11.0 * t) + 0.03 * np.sin(2 * np.pi * 16.0 * t)
    x[:, 1] = np.gradient(x[:, 0], t)
    traj = Trajectory(thota, gear, 40.0, 150e3, thota.param_vector(gear, 40.0, 150e3), t, x)
    assert traj.summary().motion == "quasiperiodic or not settled"
    # the same with one frequency is torsional shimmy at that frequency
    x[:, 0] = 0.05 * np.sin(2 * np.pi * 11.0 * t)
    x[:, 1] = np.gradient(x[:, 0], t)
    s = Trajectory(thota, gear, 40.0, 150e3, thota.param_vector(gear, 40.0, 150e3), t,
                   x).summary()
    assert s.motion == "torsional shimmy"
    assert s.frequency_Hz["psi"] == pytest.approx(11.0, abs=1e-3)
