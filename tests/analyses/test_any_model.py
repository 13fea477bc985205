"""The structural and time-domain analyses on any model: what they read from its declarations.

Two models besides the 2009 one: the built-in torsion-only model (one oscillatory group, no
bending), on which each study either works or refuses in one line, and a test model whose
straight rolling is not x = 0 (the 2009 model with a constant lateral preload moment M0 on
the strut, so that δ* = −M0/kδ exactly), on which the static loads and the initial states
must be those of the computed equilibrium.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shimmylab.errors import InputError
from shimmylab.model.thota2009 import Thota2009

M0 = 5.0e3
"""Lateral preload moment of the test model, N m (δ* = −M0/kδ = −8.2e-4 rad for Table 1)."""


class Preloaded(Thota2009):
    """Test model: eq. (3) of the 2009 model with a constant lateral moment M0 added."""

    name = "preloaded_test"
    description = "the 2009 model with a constant lateral preload moment (tests only)"
    presets = {"preloaded_test": Thota2009.presets["thota2009"]}

    def equations(self, x, p):
        f = super().equations(x, p)
        f[3] = f[3] - M0 / p["Ix"]
        return f


@pytest.fixture(scope="module")
def shifted():
    return Preloaded()


def _one_line(err: InputError, *needles: str) -> None:
    text = str(err)
    assert len(text.splitlines()) == 1, text
    for n in needles:
        assert n in text, (n, text)


# --------------------------------------------------------------- straight rolling not at 0
def test_preloaded_equilibrium_is_the_analytic_one(shifted, gear):
    p = shifted.param_vector(gear, 100.0, 150e3)
    x = shifted.straight_rolling(p)
    expected = np.zeros(5)
    expected[shifted.index("delta")] = -M0 / gear.k_delta
    assert np.allclose(x, expected, rtol=1e-12, atol=1e-15)
    assert x[shifted.index("delta")] != 0.0


def test_simulation_and_scenario_start_from_the_computed_equilibrium(shifted, gear):
    from shimmylab.analyses import scenario as sc
    from shimmylab.analyses.simulation import DISTURBANCE, simulate

    p = shifted.param_vector(gear, 100.0, 150e3)
    x_eq = shifted.straight_rolling(p)
    lead = shifted.index("psi")  # the first state of the first oscillatory group
    traj = simulate(100.0, 150e3, gear=gear, model=shifted, t_end=0.1)
    want = x_eq.copy()
    want[lead] += DISTURBANCE
    assert np.array_equal(traj.x[0], want)

    res = sc.run_scenario(sc.taxi(100.0, 150e3, 0.5), gear=gear, model=shifted)
    want = x_eq.copy()
    want[lead] += sc.DISTURBANCE
    assert np.array_equal(res.x[0], want)
    # a state given by name; the others at straight rolling
    res2 = sc.run_scenario(sc.taxi(100.0, 150e3, 0.2), gear=gear, model=shifted,
                           x0={"psi": 2e-3})
    assert res2.x[0, shifted.index("delta")] == x_eq[shifted.index("delta")]
    # the modal amplitudes measure the departure from x*: zero at x* itself
    amp = sc.mode_amplitudes(shifted, x_eq[None, :], p[None, :])
    assert all(a[0] < 1e-15 for a in amp.values())
    # while the offset itself, seen from x = 0, would be a lateral amplitude of |δ*|·(…)
    off = sc.mode_amplitudes(shifted, x_eq[None, :], p[None, :], np.zeros((1, 5)))
    assert off["lateral"][0] > 1e-4


def test_stress_of_straight_rolling_carries_the_static_preload(shifted, gear):
    """At 100 m/s, 150 kN straight rolling is stable: the loads are those of x*, the lateral
    bending moment kδ δ* = −M0 exactly and no fatigue."""
    from shimmylab.analyses.stress import shimmy_stress

    r = shimmy_stress(100.0, 150e3, model=shifted, gear=gear, t_settle=10.0)
    assert r.motion == "straight rolling"
    assert r.loads["M_x"]["mean"] == pytest.approx(-M0, rel=1e-9)
    assert r.loads["M_x"]["amplitude"] == 0.0
    assert r.loads["N_axial"]["mean"] == pytest.approx(150e3 * math.cos(gear.phi), rel=1e-12)
    assert r.damage_per_s == 0.0


def test_internal_loads_at_the_equilibrium_are_static(shifted, gear):
    from shimmylab.structures import internal_loads

    p = shifted.param_vector(gear, 100.0, 150e3)
    x = np.tile(shifted.straight_rolling(p), (3, 1))
    loads = internal_loads(shifted, (np.arange(3.0), x, p), r_link_m=0.15)
    assert np.allclose(loads.M_x, -M0, rtol=1e-12)
    assert np.all(loads.M_t == 0.0) and np.all(loads.M_y == 0.0)
    assert "M_y" not in loads.components  # the model declares no longitudinal bending
    assert set(loads.other) == {"F_K_lambda", "M_K_alpha"}  # its other force outputs


# --------------------------------------------------------------- torsion-only model
def test_scenario_on_torsion_only_thresholds_and_kicks(torsion, gear):
    from shimmylab.analyses import scenario as sc

    prof = sc.taxi(40.0, 150e3, 0.5)
    J = 2.0
    res = sc.run_scenario(prof, model=torsion, kicks=[sc.Kick(0.2, torsional_impulse=J)])
    assert set(res.thresholds) == {"torsional"}
    assert res.thresholds["torsional"] == sc.DEFAULT_THRESHOLD
    _, before, after = res.kicks_applied[0]
    jump = after - before
    assert jump[torsion.index("psi_dot")] == pytest.approx(J / gear.Iz, rel=1e-15)
    with pytest.raises(InputError) as info:
        sc.run_scenario(prof, model=torsion, thresholds={"lateral": 1e-3})
    _one_line(info.value, "lateral", "torsion_only")
    with pytest.raises(InputError) as info:
        sc.run_scenario(prof, model=torsion, kicks=[sc.Kick(0.1, delta_dot=1.0)])
    _one_line(info.value, "delta_dot", "torsion_only")
    # the earlier name of the second group's impulse: the model has no second group
    with pytest.raises(InputError) as info:
        sc.run_scenario(prof, model=torsion, kicks=[sc.Kick(0.1, bending_impulse=1.0)])
    _one_line(info.value, "bending_impulse", "torsion_only")


def test_thresholds_of_the_2009_model_are_the_strain_energy_equivalents(thota, gear):
    """Default thresholds: 0.1° of ψ and ψ_th √(kψ/kδ) of δ; a group given explicitly."""
    from shimmylab.analyses import scenario as sc

    prof = sc.taxi(10.0, 50e3, 0.1)
    res = sc.run_scenario(prof, model=thota)
    assert res.thresholds["torsional"] == math.radians(0.1)
    assert res.thresholds["lateral"] == math.radians(0.1) * math.sqrt(gear.k_psi
                                                                        / gear.k_delta)
    res = sc.run_scenario(prof, model=thota, thresholds={"lateral": 1e-3})
    assert res.thresholds == {"torsional": math.radians(0.1), "lateral": 1e-3}


def test_stress_on_torsion_only_works(torsion, gear):
    from shimmylab.analyses.stress import shimmy_stress

    r = shimmy_stress(40.0, 150e3, model=torsion, gear=gear, t_settle=20.0)
    assert r.motion == "torsional shimmy"
    assert r.loads["M_x"]["peak"] == 0.0 and r.loads["M_t"]["amplitude"] > 1e4
    assert r.damage_per_s > 0


def test_stress_map_on_torsion_only(torsion, gear):
    from shimmylab.analyses.stress_map import stress_map

    ds = stress_map(torsion, gear, V=(40.0, 100.0, 2), Fz=(150e3, 160e3, 2), settle_s=3.0,
                    first_settle_s=4.0, window_s=0.5)
    assert list(ds["family"].values) == ["torsional"]
    assert set(np.unique(ds["motion"].values)) <= {0, 1}
    assert not ds["bistable"].values.any()
    with pytest.raises(InputError) as info:
        stress_map(torsion, gear, V=(40.0, 100.0, 2), Fz=(150e3, 160e3, 2),
                   families=("torsional", "lateral"))
    _one_line(info.value, "lateral", "torsion_only")


def test_damper_study_names_the_missing_parameter(torsion, gear):
    from shimmylab.analyses.damper import damper_parameter, damper_study

    assert damper_parameter(torsion) == "c_psi"  # the damper law's coefficient
    with pytest.raises(InputError) as info:
        damper_study(torsion, gear, (20.0, 60.0), (50e3, 150e3), parameter="c_delta")
    _one_line(info.value, "c_delta", "torsion_only")


def test_damper_envelope_on_torsion_only_agrees_with_the_eigenvalues(torsion, gear):
    """envelope_max_real against the eigenvalues of the Jacobian at straight rolling."""
    from shimmylab.analyses.damper import envelope_max_real

    V, Fz = np.array([20.0, 60.0]), np.array([50e3, 150e3])
    got = envelope_max_real(torsion, gear, np.array([100.0, 3000.0]), V, Fz)
    for k, c in enumerate((100.0, 3000.0)):
        p = torsion.param_vector(gear, V[None, :], Fz[:, None], c_psi=c)
        jac = torsion.compiled().jac(np.zeros(3), p)
        assert got[k] == pytest.approx(np.linalg.eigvals(jac).real.max(), rel=1e-12)


def test_sensitivity_on_torsion_only(torsion, gear):
    """Each boundary refined by Newton is the linear Hopf point, and dV_c/dc_ψ agrees with a
    central difference of the critical speed."""
    from shimmylab.analyses.sensitivity import hopf_sensitivity, solve_hopf_point

    res = hopf_sensitivity(torsion, gear, 150e3, 5.0, 100.0)
    assert res.boundaries
    b = res.boundaries[0]
    h = 1e-3 * gear.c_psi
    up = solve_hopf_point(torsion, gear, 150e3, b.V, b.omega, c_psi=gear.c_psi + h)
    dn = solve_hopf_point(torsion, gear, 150e3, b.V, b.omega, c_psi=gear.c_psi - h)
    assert up.converged and dn.converged
    assert b["c_psi"].dV_dp == pytest.approx((up.V - dn.V) / (2 * h), rel=1e-5)
