"""Operating scenarios: exactness against simulate and scipy, kicks, events, loads, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from shimmylab.analyses import scenario as sc
from shimmylab.analyses.simulation import simulate
from shimmylab.analyses.stability import modes
from shimmylab.cli import main
from shimmylab.errors import InputError


@pytest.fixture(scope="module")
def takeoff_run():
    return sc.run_scenario(sc.takeoff())


def test_constant_scenario_reproduces_simulate_bit_for_bit():
    res = sc.run_scenario(sc.taxi(40.0, 150e3, 5.0), x0={"psi": 0.01})
    ref = simulate(40.0, 150e3, t_end=5.0)
    assert np.array_equal(res.t, ref.t)
    assert np.array_equal(res.x, ref.x)
    assert res.nfev == ref.nfev


def test_step_in_V_is_seen_by_the_kernel(thota, gear):
    prof = sc.Profile("step", [0.0, 0.5, 0.51, 1.5], [20.0, 20.0, 60.0, 60.0],
                      [100e3, 100e3, 100e3, 150e3])
    res = sc.run_scenario(prof, x0={"psi": 0.01}, dt_out=1e-3)
    rhs = thota.compiled().rhs

    def f(t, x):
        V, Fz = prof.at(t)
        return rhs(x, thota.param_vector(gear, float(V), float(Fz)))

    ref = solve_ivp(f, (0.0, 1.5), res.x[0], method="DOP853", rtol=1e-11, atol=1e-13,
                    t_eval=res.t, max_step=5e-3)
    assert np.max(np.abs(ref.y.T - res.x)) < 1e-6
    # and the recorded V, Fz are the table's
    assert res.V[res.t >= 0.51].min() == 60.0
    assert res.Fz[-1] == 150e3


def test_torsion_impulse_jumps_psi_dot_by_J_over_Iz(gear):
    J = 5.0
    res = sc.run_scenario(sc.taxi(40.0, 150e3, 1.0), kicks=[sc.Kick(0.4, torsion_impulse=J)])
    t, before, after = res.kicks_applied[0]
    assert t == 0.4
    assert after[1] == before[1] + J / gear.Iz
    assert np.array_equal(np.delete(after, 1), np.delete(before, 1))
    k = sc.Kick(0.0, bending_impulse=2.0, lam=1e-3)
    p = res.model.param_vector(gear, 40.0, 150e3)
    assert np.array_equal(k.jump(res.model, p), [0, 0, 0, 2.0 / gear.Ix, 1e-3])
    # the output sample at the kick time is after the jump
    i = int(np.searchsorted(res.t, 0.4))
    assert res.t[i] == pytest.approx(0.4)
    assert res.x[i, 1] == after[1]


def test_takeoff_onset_lies_beyond_the_hopf_boundary(takeoff_run, thota, gear):
    res = takeoff_run
    assert res.success
    onsets = [e for e in res.events if e.kind == "onset"]
    assert onsets and onsets[0].mode == "torsional"
    e = onsets[0]
    assert e.linearly_unstable
    # first speed at the onset's force where straight rolling is unstable: the Hopf point
    V = np.linspace(0.5, e.V, 400)
    unstable = ~np.asarray(modes(thota, thota.param_vector(gear, V, e.Fz)).stable)
    assert unstable[-1]
    V_hopf = float(V[np.argmax(unstable)])
    assert V_hopf < e.V - 1.0  # with a lag: the amplitude needs time to grow
    assert res.damage > 0
    assert np.degrees(res.amplitude["torsional"].max()) > 3.0
    assert res.peak_loads["M_t"] > 1e4


def test_torsion_only_shimmy_does_fatigue_damage_as_torsion_on_compression(torsion):
    """The torsion-only model has no bending: σ = −N/A is constant and compressive, and the
    torque alternates.  The critical-plane damage is positive (the signed von Mises stress
    stayed negative and gave 0) and, in the settled shimmy, its growth over 20 s is the
    hand value: f / N of the cycle τ_a |sin 2β| on the mean σ_0 cos²β, worst of the 36
    planes (45° or 135°), to 2 %."""
    from shimmylab.structures import default_section
    from shimmylab.structures.fatigue import damage_rate_harmonic
    from shimmylab.structures.sections import plane_angles

    prof = sc.taxi(40.0, 150e3, 40.0)
    r40 = sc.run_scenario(prof, model=torsion, x0={"psi": 0.01})
    r20 = sc.run_scenario(prof, model=torsion, x0={"psi": 0.01}, t_end=20.0)
    assert r20.damage > 0 and r40.damage > r20.damage
    assert round(math.degrees(r40.damage_plane_rad)) in (45, 135)
    sec = default_section()
    last = r40.t >= 35.0
    m_t = r40.loads.M_t[last]
    psi = r40["psi"][last]
    up = np.flatnonzero((psi[:-1] < 0) & (psi[1:] >= 0))
    f = (up.size - 1) / (r40.t[last][up[-1]] - r40.t[last][up[0]])
    tau_a = np.ptp(m_t) / 2 * (sec.D_m / 2) / sec.J
    sigma_0 = -r40.loads.N_axial[-1] / sec.A
    sigma_f, b = sec.material.require_fatigue()
    by_hand = max(damage_rate_harmonic(tau_a * abs(math.sin(2 * x)),
                                       sigma_0 * math.cos(x) ** 2, f, sigma_f, b)
                  for x in plane_angles())
    assert (r40.damage - r20.damage) / 20.0 == pytest.approx(by_hand, rel=0.02)


def test_stable_taxi_has_no_events_and_no_damage():
    res = sc.run_scenario(sc.taxi(10.0, 50e3, 5.0))
    assert res.events == []
    assert res.damage < 1e-15
    assert res.amplitude["torsional"].max() < sc.DEFAULT_PSI_THRESHOLD


def test_landing_profile_and_runway_kicks():
    prof = sc.landing()
    V, Fz = prof.at([0.0, 1.5, 20.0, 30.0])
    assert V.tolist() == pytest.approx([70.0, 65.5, 10.0, 10.0])
    assert Fz.tolist() == pytest.approx([0.0, 210e3, 210e3, 150e3])
    kicks = sc.runway_kicks(0.0, 10.0, rate=2.0, seed=3)
    assert kicks == sc.runway_kicks(0.0, 10.0, rate=2.0, seed=3)
    assert all(0 <= k.t < 10 and k.lam != 0 for k in kicks)


def test_tables_from_csv_and_toml(tmp_path):
    csv = tmp_path / "s.csv"
    csv.write_text("t [s],V [m/s],Fz [kN]\n0,10,100\n2,20,120\n")
    prof, kicks = sc.read_table(csv)
    assert prof.Fz.tolist() == [100e3, 120e3] and kicks == []
    toml = tmp_path / "s.toml"
    toml.write_text('[scenario]\nt = [0, "2 s"]\nV = ["36 km/h", 20]\nFz = ["100 kN", 1.2e5]\n'
                    '[[scenario.kick]]\nt = "1 s"\nlam = "2 mm"\n')
    prof, kicks = sc.read_table(toml)
    assert prof.V.tolist() == pytest.approx([10.0, 20.0])
    assert kicks == [sc.Kick(1.0, lam=2e-3)]


@pytest.mark.parametrize(("t", "V", "Fz", "where"), [
    ([0, 1, 1], [1, 1, 1], [0, 0, 0], "scenario t[2]"),
    ([0, 1], [1, 0], [0, 0], "scenario V[1]"),
    ([0, 1], [1, 1], [0, -1], "scenario Fz[1]"),
    ([0, 1], [1, float("nan")], [0, 0], "scenario V[1]"),
])
def test_bad_tables_give_one_line(t, V, Fz, where):
    with pytest.raises(InputError) as err:
        sc.Profile("bad", t, V, Fz)
    assert str(err.value).startswith(where)
    assert "\n" not in str(err.value)


def test_cli_summary_json_and_out_folder(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["scenario", "taxi", "--set", "duration=3 s", "--set", "Fz=50kN",
                 "--kick", "t=1s,torsion_impulse=20", "--no-regions", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "peak loads" in text and "fatigue damage" in text
    assert sorted(p.name for p in out.iterdir()) == [".shimmylab-output", "history.nc",
                                                      "history.png", "history.svg",
                                                      "path.png", "path.svg", "scenario.json"]
    doc = json.loads((out / "scenario.json").read_text())
    assert doc["kicks"][0]["torsion_impulse"] == 20.0
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no temporary folder left
    assert main(["scenario", "takeoff", "--t-end", "8", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["events"][0]["kind"] == "onset"
    assert data["thresholds"]["torsional"] == {"value_SI": math.radians(0.1), "unit": "rad"}
    assert 0.0 <= data["damage_plane_rad"] < math.pi and data["damage"] >= 0.0


@pytest.mark.parametrize("argv", [
    ["scenario", "cruise"],
    ["scenario", "table"],
    ["scenario", "taxi", "--set", "V=-1"],
    ["scenario", "taxi", "--set", "speed=3"],
    ["scenario", "taxi", "--kick", "t=99s,lam=1e-3"],
    ["scenario", "taxi", "--kick", "lam=1e-3"],
])
def test_cli_bad_input_is_one_line(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err
