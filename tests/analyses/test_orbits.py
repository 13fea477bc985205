"""Periodic shimmy orbits continued in V against the paper's Figs. 2 and 4, and cross-checked
by independent methods (simulation, shooting, a finer mesh)."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab.analyses.one_param import (
    diagram,
    isolated_branches,
    nontrivial_multipliers,
    orbit_branch,
)
from shimmylab.analyses.simulation import simulate


@pytest.fixture(scope="module")
def d150():
    return diagram(Fz=150e3, isolated=False)


@pytest.fixture(scope="module")
def d500():
    return diagram(Fz=500e3, isolated=False)


@pytest.fixture(scope="module")
def isola650(thota, gear):
    found = isolated_branches(thota, gear, 650e3, "torsional")
    assert len(found) == 1
    return found[0]


def test_150kN_shimmy_branch_joins_the_two_hopf_points_and_is_stable(d150):
    eq, orbits = d150[0], d150[1:]
    assert len(orbits) == 1
    ob = orbits[0]
    assert ob.attrs["joins"] == ["Ht1", "Ht2"]
    assert ob["V"][0] == pytest.approx(eq.special("Ht1").values["V"], abs=1e-6)
    assert ob["V"][-1] == pytest.approx(93.3, abs=0.5)
    assert ob["stable"][1:].all()  # stable throughout (the first point is the Hopf point)
    assert not ob.special_points
    # max ψ grows quickly with V: above 10° within 3 m/s of the Hopf point
    assert ob["max_psi_deg"][ob["V"] < ob["V"][0] + 3.0].max() > 10.0
    # the trivial multiplier of every converged orbit lies within 1e-6 of 1
    trivial = np.abs(ob["multipliers"] - 1.0).min(axis=1)
    assert trivial[1:].max() < 1e-6


def test_500kN_diagram_matches_fig2b(d500):
    eq, orbits = d500[0], d500[1:]
    ht1 = eq.special("Ht1")
    assert ht1.values["V"] == pytest.approx(4.1, abs=0.3)
    assert ht1.data["criticality"] == "subcritical"
    assert len(orbits) == 1
    ob = orbits[0]
    labels = [sp.label for sp in ob.special_points]
    assert labels == ["SL1", "Tt1", "SL2", "Tt2"]
    sl1, tt1, sl2, tt2 = ob.special_points
    assert sl1.values["V"] == pytest.approx(4.3, abs=0.3)
    assert tt1.values["V"] == pytest.approx(4.3, abs=0.3)
    assert tt1.stability == "unstable→stable"  # stable torsional shimmy after Tt
    assert sl2.values["V"] == pytest.approx(133.0, abs=3.0)
    assert sl2.stability == "stable→unstable"
    assert tt2.values["V"] < sl2.values["V"]  # the branch turns back, then the torus point
    i1, i2 = tt1.index, sl2.index
    assert ob["stable"][i1 + 1:i2].all()
    assert 0 < tt1.data["rotation_number"] < 0.5
    # it ends on the second (subcritical) Hopf point of straight rolling
    assert "Hopf" in ob.message
    assert ob["V"][-1] == pytest.approx(eq.special("Ht2").values["V"], abs=0.5)


def test_650kN_isolated_branch_matches_fig4(isola650):
    b = isola650
    assert b.stop == "closed loop" and "closed on itself" in b.message  # code and message agree
    sls = b.of_kind("SL")
    trs = b.of_kind("TR")
    assert len(sls) == 2 and len(trs) == 2
    v_lo, v_hi = sorted(sp.values["V"] for sp in sls)
    assert all(v_lo < tr.values["V"] < v_hi for tr in trs)
    # the larger-ψ orbits are stable, the torus points lie on the unstable part
    stable, unstable = b["stable"], ~b["stable"]
    assert b["max_psi_deg"][stable].mean() > b["max_psi_deg"][unstable].mean()
    for tr in trs:
        assert not b["stable"][tr.index - 1] and not b["stable"][tr.index + 1]
    assert (b["Fz"] == 650e3).all()


def _simulated(model, gear, branch, i, periods=150):
    x = branch["profile_x"][i]
    T = branch["period_s"][i]
    traj = simulate(float(branch["V"][i]), float(branch["Fz"][i]), gear=gear, model=model,
                    x0=x[0], t_end=periods * T, dt_out=T / 200, rtol=1e-10, atol=1e-14)
    psi = traj["psi"]
    tail = traj.t > (periods - 10) * T
    amp = np.abs(psi[tail]).max()
    up = np.nonzero((psi[:-1] < 0) & (psi[1:] >= 0))[0]
    t_cross = traj.t[up] - psi[up] * (traj.t[up + 1] - traj.t[up]) / (psi[up + 1] - psi[up])
    period = np.mean(np.diff(t_cross[-10:]))
    return amp, period


@pytest.mark.parametrize(("which", "V"), [("d150", 20.0), ("d150", 60.0), ("d500", 40.0),
                                         ("d500", 110.0), ("isola", 60.0)])
def test_long_simulation_started_on_a_stable_orbit_stays_on_it(request, thota, gear, which, V):
    branch = (request.getfixturevalue("isola650") if which == "isola"
              else request.getfixturevalue(which)[1])
    idx = np.nonzero(branch["stable"])[0]
    i = int(idx[np.argmin(np.abs(branch["V"][idx] - V))])
    amp, period = _simulated(thota, gear, branch, i)
    assert amp == pytest.approx(np.radians(branch["max_psi_deg"][i]), rel=0.01)
    assert period == pytest.approx(branch["period_s"][i], rel=1e-3)


def test_multipliers_agree_with_shooting(thota, gear, d500, isola650):
    from shimmylab.numerics.shooting import shooting_multipliers

    for branch, V in ((d500[1], 40.0), (d500[1], 120.0), (isola650, 30.0)):
        i = int(np.argmin(np.abs(branch["V"] - V)))
        p = np.array(branch.attrs["parameters"])
        p[thota.param_index("V")] = branch["V"][i]
        ref = shooting_multipliers(thota, p, branch["profile_x"][i][0], branch["period_s"][i])
        ours = branch["multipliers"][i]
        for z in ours:  # each collocation multiplier has a shooting partner within 1e-4
            assert np.abs(ref - z).min() < 1e-4


def test_halving_the_mesh_moves_bifurcation_points_by_less_than_1e_3(thota, gear, d500):
    eq = d500[0]
    fine = orbit_branch(thota, gear, eq.special("Ht1"), lower=0.5, upper=180.0, Fz=500e3,
                        ntst=80)
    coarse = d500[1]
    assert [sp.label for sp in fine.special_points] == [sp.label for sp in
                                                        coarse.special_points]
    for a, b in zip(coarse.special_points, fine.special_points, strict=True):
        assert abs(a.values["V"] - b.values["V"]) < 1e-3, a.label


def test_start_from_a_simulated_orbit(thota, gear):
    traj = simulate(40.0, 150e3, t_end=20.0)
    b = orbit_branch(thota, gear, traj, "V", lower=30.0, upper=50.0)
    assert b.stop == "boundary" and b["V"][-1] == pytest.approx(50.0)
    assert b["period_s"][0] == pytest.approx(1 / traj.summary().frequency_Hz["psi"], rel=2e-3)
    rest = nontrivial_multipliers(b["multipliers"][0])
    assert np.all(np.abs(rest) < 1)


def test_a_start_that_is_no_periodic_orbit_is_refused(thota, gear):
    """Straight rolling is stable at (100 m/s, 150 kN): a decaying oscillation is no orbit."""
    from shimmylab.errors import InputError

    traj = simulate(100.0, 150e3, t_end=1.0, x0={"psi": 0.05})
    with pytest.raises(InputError, match="periodic orbit"):
        orbit_branch(thota, gear, traj, "V", lower=90.0, upper=110.0)


# ------------------------------------------------------------------ a window without Hopf points
# At 500 kN both oscillatory pairs of straight rolling are unstable for V in [13, 40] m/s and
# no Hopf point lies there; the stable torsional shimmy branch through the window is born at
# Ht1 ≈ 4.15 m/s (Fig. 2b).  The window's diagram must deliver it.
@pytest.fixture(scope="module")
def w500():
    return diagram(Fz=500e3, start=13.0, stop=40.0, isolated=False)


def _torsional(branches):
    found = [b for b in branches if b.kind == "periodic" and b.attrs["mode"] == "torsional"]
    assert len(found) == 1
    return found[0]


def _landed(model, gear, full, v):
    """The orbit of branch ``full`` at exactly V = v: continued from its nearest point below
    v (on a stretch where V grows along the branch) until it lands on v."""
    below = np.nonzero((full["V"][:-1] < v) & (full["V"][1:] > full["V"][:-1])
                       & (full["V"][1:] >= v))[0]
    i = int(below[0])
    b = orbit_branch(model, gear, (full, i), "V", lower=full["V"][i] - 1.0, upper=v)
    # (the orbit is polished on a mesh through its kinks after landing: V moves by ~1e-8)
    assert b.stop == "boundary" and b["V"][-1] == pytest.approx(v, abs=1e-6)
    return b["period_s"][-1], b["max_psi_deg"][-1]


def test_window_without_hopf_points_delivers_the_torsional_branch(thota, gear, w500, d500):
    eq = w500[0]
    assert not eq.of_kind("H") and (eq["n_unstable"] == 4).all()
    ob = _torsional(w500)
    born = ob.attrs["born_outside"]
    assert born["V_m_s"] == pytest.approx(d500[0].special("Ht1").values["V"], abs=1e-6)
    assert ob["V"].min() == pytest.approx(13.0, abs=1e-6)  # the whole window
    assert ob["V"].max() == pytest.approx(40.0, abs=1e-6)
    assert ob["stable"].all() and np.all(np.diff(ob["V"]) > 0)
    assert ob.attrs["notes"] and "outside the window" in ob.attrs["notes"][0]
    # the same orbits as the full-window branch (d500) at the same speed: that branch
    # continued from its own points onto V = 13, 40 and a speed inside the window
    mid = len(ob) // 2
    for row in (0, mid, len(ob) - 1):
        period, psi = _landed(thota, gear, d500[1], float(ob["V"][row]))
        assert ob["period_s"][row] == pytest.approx(period, rel=1e-6)
        assert ob["max_psi_deg"][row] == pytest.approx(psi, rel=1e-4)


def test_window_branch_agrees_with_a_long_simulation_from_straight_rolling(thota, gear, w500):
    """Straight rolling nudged (ψ = 0.01 rad) at V ≈ 26.5 m/s settles on torsional shimmy
    with the period of the delivered orbit there."""
    ob = _torsional(w500)
    i = int(np.argmin(np.abs(ob["V"] - 26.5)))
    traj = simulate(float(ob["V"][i]), 500e3, gear=gear, model=thota, t_end=30.0,
                    dt_out=1e-3, rtol=1e-10, atol=1e-14)
    psi = traj["psi"]
    up = np.nonzero((psi[:-1] < 0) & (psi[1:] >= 0))[0]
    t_cross = traj.t[up] - psi[up] * (traj.t[up + 1] - traj.t[up]) / (psi[up + 1] - psi[up])
    assert np.mean(np.diff(t_cross[-20:])) == pytest.approx(ob["period_s"][i], rel=1e-3)
    tail = traj.t > 25.0
    assert np.degrees(np.abs(psi[tail]).max()) == pytest.approx(ob["max_psi_deg"][i], rel=0.01)


def test_restart_from_a_stored_point_outside_the_window_spans_it(thota, gear, d500, w500,
                                                                  tmp_path, capsys):
    """``continue --from FILE:Tt1 --V 13:40``: Tt1 lies at 4.3 m/s; the branch is followed
    from it into the window, not stopped at once (it gave a 2-point branch)."""
    import json

    from shimmylab.cli import main
    from shimmylab.results import load_branches, save_branches

    path = save_branches(tmp_path / "b500.nc", d500)
    assert main(["continue", "--from", f"{path}:Tt1", "--Fz", "500kN", "--V", "13:40",
                 "--json", "--out", str(tmp_path / "w.nc")]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["branches"]) == 1
    assert data["branches"][0]["V_range_m_s"] == pytest.approx([13.0, 40.0], abs=1e-6)
    assert "followed from it into the window" in data["branches"][0]["notes"][0]
    (b,) = load_branches(tmp_path / "w.nc")
    ref = _torsional(w500)
    for row, v in ((0, 13.0), (-1, 40.0)):  # both land exactly on the window's bounds
        assert b["V"][row] == pytest.approx(v, abs=1e-6)
        assert ref["V"][row] == pytest.approx(v, abs=1e-6)
        assert b["period_s"][row] == pytest.approx(ref["period_s"][row], rel=1e-6)
        assert b["max_psi_deg"][row] == pytest.approx(ref["max_psi_deg"][row], rel=1e-4)


def test_a_step_over_a_narrow_window_is_not_lost(thota, gear, d500):
    """A window narrower than the full branch's steps (no point of it inside): approached in
    short steps, then continued within it."""
    from shimmylab.analyses.one_param import on_known, window_parts

    full = d500[1]
    v = full["V"]
    gaps = np.nonzero((np.diff(v) > 1.0) & (v[1:] < 40.0))[0]  # long steps on the stable part
    i = int(gaps[-1])
    lo, hi = v[i] + 0.3 * (v[i + 1] - v[i]), v[i] + 0.7 * (v[i + 1] - v[i])
    assert not np.any((v >= lo) & (v <= hi))
    parts = window_parts(thota, gear, full, lo, hi, [], {},
                         {"V": 40.0, "Fz": 500e3, "ntst": 40, "ncol": 4, "on_progress": None,
                          "fixed": None})
    assert len(parts) == 1  # (the unstable stretch of the branch lies above 53 m/s)
    (p,) = parts
    assert p["V"].min() == pytest.approx(lo, abs=1e-6) and len(p) >= 5
    assert p["V"].max() == pytest.approx(hi, abs=1e-6)
    assert on_known(p, list(range(len(p))), [full])


def test_attractor_of_a_simulation_is_continued_when_no_branch_is_known(thota, gear, w500):
    from shimmylab.analyses.one_param import attractor_branches

    ref = _torsional(w500)
    # a stable orbit is known at 26.5 m/s: nothing is simulated
    assert attractor_branches(thota, gear, "V", 13.0, 40.0, at=26.5, Fz=500e3,
                              known=[ref]) == ([], [])
    found, notes = attractor_branches(thota, gear, "V", 25.0, 28.0, at=26.5, Fz=500e3)
    assert not notes and len(found) == 1
    (b,) = found
    assert b.attrs["found_by"]["simulation"] == "torsional shimmy"
    assert b["V"].min() == pytest.approx(25.0, abs=1e-6)
    assert b["V"].max() == pytest.approx(28.0, abs=1e-6)
    # the delivered branch's orbits, interpolated between its points (steps ≤ 2 m/s)
    period = np.interp(b["V"], ref["V"], ref["period_s"])
    np.testing.assert_allclose(b["period_s"], period, rtol=1e-5)


def test_orbit_branch_refuses_a_start_outside_its_range(thota, gear, d500):
    """Tt1 lies at 4.3 m/s: a run bounded to 13–40 m/s would stop at once on the bound."""
    from shimmylab.errors import InputError

    with pytest.raises(InputError, match="window_orbits"):
        orbit_branch(thota, gear, (d500[1], "Tt1"), "V", lower=13.0, upper=40.0)
