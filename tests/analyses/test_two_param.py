"""Hopf curves of straight rolling in the (V, Fz) plane against the paper's Fig. 3."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab.analyses.one_param import equilibrium_branch
from shimmylab.analyses.stability import linear_hopf_points, modes
from shimmylab.analyses.two_param import hopf_curve


@pytest.fixture(scope="module")
def ht():
    return hopf_curve(start=equilibrium_branch(Fz=150e3).special("Ht2"))


@pytest.fixture(scope="module")
def hl(thota, gear):
    lateral = [h for h in linear_hopf_points(thota, gear, 300e3) if h.mode == "lateral"]
    return hopf_curve(start=lateral[-1], bounds={"V": (0.5, 300.0), "Fz": (1e3, 1.2e6)})


def test_ht_is_a_closed_torsional_isola_below_650kN(ht, thota, gear):
    assert ht.attrs["closed"] and ht.attrs["mode"] == "torsional"
    assert ht.stop == "closed loop" and "closed on itself" in ht.message
    assert 500e3 < ht["Fz"].max() < 650e3
    # every point is a Hopf point: the critical eigenvalue sits on the imaginary axis
    for i in range(0, len(ht), 7):
        m = modes(thota, thota.param_vector(gear, ht["V"][i], ht["Fz"][i]))
        crit = np.abs(m.eigenvalues - 1j * ht["omega_rad_s"][i]).min()
        assert crit < 1e-7 * ht["omega_rad_s"][i]


def test_ht_keeps_one_name_round_the_isola(ht, thota, gear):
    """The critical eigenvalue is continuous along the curve; energy shares alone named
    points at its top (500–546 kN, where both modes are over 90 % torsional) lateral."""
    from shimmylab.analyses.stability import order_modes

    assert ht.attrs["modes"] == ["torsional"] and ht.attrs["mode_certain"]
    assert set(np.asarray(ht["mode_code"]).tolist()) == {0}
    assert all(sp.data["mode"] == "torsional" for sp in ht.special_points)
    top = np.nonzero(ht["Fz"] > 500e3)[0]
    local = []
    for i in top:
        p = thota.param_vector(gear, ht["V"][i], ht["Fz"][i])
        w, v = np.linalg.eig(thota.compiled().jac(np.zeros(thota.n_states), p))
        named = order_modes(thota, w, v, p)
        j = int(np.argmin(np.abs(named.eigenvalues - 1j * ht["omega_rad_s"][i])))
        local.append(named.labels[named.codes[j]])
    assert "lateral" in local and "torsional" in local


def test_modes_tracked_along_ht_name_its_critical_eigenvalue_torsional(ht, thota, gear):
    """Independently of the continuation's naming: the eigenpairs at the curve's points,
    matched from point to point (tracked_modes along a path), name the eigenvalue on the
    imaginary axis torsional at every point."""
    from shimmylab.analyses.stability import tracked_modes

    m, info = tracked_modes(thota, thota.param_vector(gear, ht["V"], ht["Fz"]))
    crit = np.argmin(np.abs(m.eigenvalues - 1j * ht["omega_rad_s"][:, None]), axis=1)
    assert set(m.names[np.arange(len(ht)), crit]) == {"torsional"}
    assert not info.unresolved.any() and info.disagreements == 0


def test_the_scan_at_540kN_agrees_with_the_continued_curve(ht, thota, gear):
    """Two independent routes to the Hopf points of the isola's top: the eigenvalue scan
    in V (Brent on Re λ), and the continued curve Ht crossing Fz = 540 kN (located between
    its two bracketing points and refined on the extended Hopf system at that force)."""
    from shimmylab.analyses.sensitivity import solve_hopf_point

    scan = linear_hopf_points(thota, gear, 540e3)
    fz = ht["Fz"]
    edges = np.nonzero((fz[:-1] - 540e3) * (fz[1:] - 540e3) < 0)[0]
    assert len(edges) == 2 == len(scan)
    on_curve = []
    for i in edges:
        t = (540e3 - fz[i]) / (fz[i + 1] - fz[i])
        sol = solve_hopf_point(thota, gear, 540e3, ht["V"][i] + t * (ht["V"][i + 1] - ht["V"][i]),
                               ht["omega_rad_s"][i])
        assert sol.converged
        on_curve.append(sol.V)
    assert sorted(on_curve) == pytest.approx([h.V for h in scan], abs=1e-6)
    assert {h.mode for h in scan} == {ht.attrs["mode"]} == {"torsional"}


def test_double_hopf_points_on_ht(ht):
    hh = sorted(ht.of_kind("HH"), key=lambda s: s.values["V"])
    assert len(hh) == 2
    assert hh[0].values["V"] == pytest.approx(3.8, abs=0.2)
    assert hh[0].values["Fz"] == pytest.approx(300.0e3, abs=3e3)
    assert hh[1].values["V"] == pytest.approx(154.9, abs=0.2)
    assert hh[1].values["Fz"] == pytest.approx(274.9e3, abs=3e3)
    for h in hh:  # the second pair's frequency is the lateral one (≈ 16 Hz)
        assert h.data["frequencies_Hz"][1] == pytest.approx(16.0, abs=0.3)


def test_degenerate_hopf_points_change_the_criticality(ht):
    dh = ht.of_kind("DH")
    assert len(dh) == 2
    for d in dh:
        i = d.index
        assert abs(d.data["l1"]) < 1e-12
        assert ht["l1"][i - 1] * ht["l1"][i + 1] < 0  # l1 changes sign across it
        left, right = d.data["l1_sides"]
        assert left * right < 0
        # second Lyapunov coefficient, against the value at the DH point located
        # independently (2-D solve of Re λ = 0, l1 = 0) in tests/numerics/test_normal_forms
        assert d.data["l2"] < 0  # the SL curve leaves on the subcritical side (l1 > 0)
    l2 = sorted(d.data["l2"] for d in dh)
    assert l2 == pytest.approx([-1.75113e-5, -3.40732e-6], rel=1e-3)
    # the subcritical part is the upper part of the isola
    assert ht["Fz"][ht["l1"] > 0].min() > 350e3


def test_extremes_of_the_isola_in_V(ht):
    vmin = [s for s in ht.of_kind("EX") if s.label.startswith("Vmin")]
    vmax = [s for s in ht.of_kind("EX") if s.label.startswith("Vmax")]
    assert len(vmin) == 1 and len(vmax) == 1
    assert vmin[0].values["V"] == pytest.approx(ht["V"].min(), abs=1e-3)
    assert vmax[0].values["V"] == pytest.approx(ht["V"].max(), abs=1e-3)


def test_the_top_of_the_isola_is_located_as_an_extreme_in_fz(ht):
    """The Fz extremum of Ht (dFz/ds = 0 on the curve, located like the V extremes): above
    every point of the curve and at the vertex of the parabola through the three highest
    points, and the only Fz extremum of the closed isola besides its bottom."""
    top = [s for s in ht.of_kind("EX") if s.label.startswith("Fzmax")]
    bottom = [s for s in ht.of_kind("EX") if s.label.startswith("Fzmin")]
    assert len(top) == 1 and len(bottom) == 1 and top[0].data["parameter"] == "Fz"
    fz_top = top[0].values["Fz"]
    assert fz_top >= ht["Fz"].max() - 1e-6
    others = np.delete(np.arange(len(ht)), top[0].index)
    k = others[np.argsort(ht["Fz"][others])[-3:]]
    a, b, c = np.polyfit(ht["V"][k], ht["Fz"][k], 2)
    assert fz_top == pytest.approx(c - b * b / (4 * a), rel=1e-5)
    assert bottom[0].values["Fz"] <= ht["Fz"].min() + 1e-6


def test_hl_crosses_and_meets_ht_at_the_same_double_hopf_points(ht, hl):
    assert hl.attrs["mode"] == "lateral" and not hl.attrs["closed"]
    assert hl["V"].min() < 5.0 and hl["V"].max() > 200.0
    for a in ht.of_kind("HH"):
        b = min(hl.of_kind("HH"), key=lambda s: abs(s.values["V"] - a.values["V"]))
        assert b.values["V"] == pytest.approx(a.values["V"], abs=1e-4)
        assert b.values["Fz"] == pytest.approx(a.values["Fz"], rel=1e-6)


@pytest.fixture(scope="module")
def rake(ht):
    from shimmylab.analyses.two_param import hopf_extremum_curve

    return {lab: hopf_extremum_curve(curve=ht, label=lab) for lab in ("Vmin1", "Vmax1")}


def test_rake_angle_study_fig6b(rake, ht):
    """Hmin_t and Hmax_t linear in φ on [0°, 10°]; Hmin_t nearly constant, Hmax_t falls."""
    lo, hi = rake["Vmin1"], rake["Vmax1"]
    for e in (lo, hi):
        assert e["phi"].min() == pytest.approx(0.0, abs=1e-12)
        assert e["phi"].max() == pytest.approx(np.radians(10.0), rel=1e-9)
        assert np.corrcoef(e["phi"], e["V"])[0, 1] ** 2 > 0.99
    slope_lo = np.polyfit(np.degrees(lo["phi"]), lo["V"], 1)[0]
    slope_hi = np.polyfit(np.degrees(hi["phi"]), hi["V"], 1)[0]
    assert slope_hi < 0 and abs(slope_lo) < 0.05 * abs(slope_hi)
    # at the Table 1 rake angle the continued extremes are those of the curve itself
    at9 = [float(np.interp(0.1571, e["phi"], e["V"])) for e in (lo, hi)]
    ex = {s.label[:4]: s.values["V"] for s in ht.of_kind("EX")}
    # (the continued curves start at the Table 1 angle, so this is one of their points)
    assert at9[0] == pytest.approx(ex["Vmin"], abs=1e-3)
    assert at9[1] == pytest.approx(ex["Vmax"], abs=1e-3)


def test_rake_extreme_at_zero_agrees_with_the_curve_at_zero(rake):
    """Independent check: the Ht curve computed at φ = 0 has its rightmost point where the
    continued extremum arrives."""
    from shimmylab.analyses.two_param import hopf_curves

    curves = hopf_curves(bounds={"V": (0.5, 320.0), "Fz": (1e3, 1000e3)},
                         fixed={"phi": 0.0})
    ht0 = [c for c in curves if c.attrs["mode"] == "torsional"][0]
    vmax = [s for s in ht0.of_kind("EX") if s.label.startswith("Vmax")][0]
    e = rake["Vmax1"]
    i = int(np.argmin(e["phi"]))
    assert vmax.values["V"] == pytest.approx(e["V"][i], abs=1e-3)
    assert vmax.values["Fz"] == pytest.approx(e["Fz"][i], rel=1e-3)


@pytest.fixture(scope="module")
def turn(ht):
    """Hmin_t on φ in [20°, 30°], up to its turning point: continued from the Table 1 rake
    angle (9°) onto 20° first."""
    from shimmylab.analyses.two_param import hopf_extremum_curve

    return hopf_extremum_curve(curve=ht, label="Vmin1", start=np.radians(20.0),
                               stop=np.radians(30.0), stop_at_turn=True)


def test_rake_extreme_turns_back_where_the_torsional_isola_vanishes(turn, thota, gear):
    """Hmin_t reaches φ* ≈ 22.69° and turns back (a fold in φ).  Independently, the linear
    Hopf points of straight rolling at the turning point's force: two torsional ones
    straddling its speed just below φ*, none just above (the isola shrinks to a point),
    and their distance grows like √(φ* − φ), as at a quadratic extremum."""
    (lp,) = turn.of_kind("LP")
    assert lp.data["turn"] == "max" and turn.stop == "turning point"
    phi_star, v_star, fz_star = lp.values["phi"], lp.values["V"], lp.values["Fz"]
    assert np.degrees(phi_star) == pytest.approx(22.69, abs=0.01)
    assert turn["phi"].max() == pytest.approx(phi_star, abs=1e-12)
    assert turn["phi"][0] == np.radians(20.0)  # the range's near end, landed on exactly
    assert turn.attrs["graph"] == [0, len(turn) - 1]
    assert np.all(np.diff(turn["phi"]) > 0)  # a graph over φ up to the turning point

    def torsional(dphi_deg):
        g = gear.replace(phi=phi_star + np.radians(dphi_deg))
        return [h.V for h in linear_hopf_points(thota, g, fz_star, v_star - 10.0, v_star + 10.0)
                if h.mode == "torsional"]

    assert torsional(+0.01) == []
    near = torsional(-0.01)
    assert len(near) == 2 and near[0] < v_star < near[1]
    wide = torsional(-0.05)
    assert (wide[1] - wide[0]) / (near[1] - near[0]) == pytest.approx(np.sqrt(5.0), rel=0.02)


def test_rake_fit_stops_at_the_turning_point_and_warns(turn):
    from shimmylab.analyses.two_param import R2_MIN, extremum_fit

    fit = extremum_fit(turn, "Hmin_t")
    (lp,) = turn.of_kind("LP")
    assert fit["fit_phi_range_rad"] == pytest.approx([turn["phi"][0], lp.values["phi"]])
    assert fit["fit_points"] == len(turn)
    assert [t["label"] for t in fit["turning_points"]] == ["LP1"]
    # V(φ) has a vertical tangent at the turning point: no straight line
    assert fit["r_squared"] < R2_MIN
    assert len(fit["warnings"]) == 2
    assert "turns back at phi = 22.69" in fit["warnings"][0]
    assert "poor linear fit" in fit["warnings"][1]



def test_torsion_only_model_has_a_single_open_torsional_curve(torsion, gear):
    """Without lateral bending there is no lateral curve, no double Hopf point, and the
    torsional Hopf curve does not close within the window: the lateral coupling closes
    the isola of the 5-state model."""
    from shimmylab.analyses.two_param import hopf_curves

    curves = hopf_curves(torsion, gear, bounds={"V": (0.5, 200.0), "Fz": (1e3, 700e3)})
    assert len(curves) == 1
    c = curves[0]
    assert c.attrs["mode"] == "torsional" and not c.attrs["closed"]
    assert not c.of_kind("HH")
    assert c["Fz"].max() == pytest.approx(700e3, rel=1e-6)  # it leaves through the top


def test_fold_of_cycles_curve_reaches_the_isola_of_fig4(thota, gear):
    """The SL point that ends stable torsional shimmy at 500 kN (SL2, ≈ 133 m/s), continued
    in (V, Fz) up to 650 kN, lands on the right-hand SL of the 650 kN isola — computed
    independently by orbit continuation in V at 650 kN."""
    from shimmylab.analyses.one_param import diagram, isolated_branches
    from shimmylab.analyses.two_param import fold_of_cycles_curve

    ob = diagram(thota, gear, Fz=500e3, isolated=False)[1]
    sl = fold_of_cycles_curve(thota, gear, ob, "SL2",
                              bounds={"V": (0.5, 180.0), "Fz": (450e3, 650e3)})
    end = int(np.argmax(sl["Fz"]))
    assert sl["Fz"][end] == pytest.approx(650e3, rel=1e-12)
    isola = isolated_branches(thota, gear, 650e3, "torsional")[0]
    right = max(isola.of_kind("SL"), key=lambda s: s.values["V"])
    assert sl["V"][end] == pytest.approx(right.values["V"], abs=1e-3)
    # at the other end, 450 kN, it meets the SL of the orbit branch computed there
    from shimmylab.analyses.one_param import equilibrium_branch, orbit_branch

    low = int(np.argmin(sl["Fz"]))
    assert sl["Fz"][low] == pytest.approx(450e3, rel=1e-12)
    b450 = orbit_branch(thota, gear, equilibrium_branch(Fz=450e3).of_kind("H")[0],
                        lower=0.5, upper=180.0, Fz=450e3)
    sl450 = [s for s in b450.of_kind("SL") if s.values["V"] > 100]
    assert len(sl450) == 1 and sl450[0].values["V"] == pytest.approx(sl["V"][low], abs=1e-3)
    # and it passes through the starting fold at 500 kN
    o = np.argsort(sl["Fz"])
    assert np.interp(500e3, sl["Fz"][o], sl["V"][o]) == pytest.approx(
        ob.special("SL2").values["V"], abs=0.05)


def test_a_turning_point_needs_a_multiplier_one_or_a_grazing():
    """A turning point with a second multiplier 1 (to 1e-4) is a fold of cycles; one
    without it, on a model with no switching surface to graze, is neither a fold nor a
    grazing and is refused in words instead of a Newton failure.  (The freeplay gear's
    grazing turns: tests/model/test_freeplay.py.)"""
    from shimmylab.analyses.two_param import grazing_turn
    from shimmylab.model import get_model
    from shimmylab.numerics.continuation.core import NewtonFailure
    from shimmylab.results import Branch, SpecialPoint

    pair = [-0.89949127 - 0.27368239j, -0.89949127 + 0.27368239j]
    branch = Branch("periodic", "thota2009", "t1", "V", {"V": np.array([20.0])}, [])
    smooth = SpecialPoint("SL", "SL1", 0, {"V": 20.0, "Fz": 500e3}, data={
        "multipliers": np.array([*pair, 0.2, 0.99995, 1.0])})
    assert not grazing_turn(get_model("thota2009"), branch, smooth, "V")
    jump = SpecialPoint("SL", "SL1", 0, {"V": 20.0, "Fz": 500e3}, data={
        "multipliers": np.array([*pair, 0.03896353, 0.95443018, 1.0])})
    with pytest.raises(NewtonFailure, match="nearest is 0.046.*neither a fold of cycles "
                                            "nor a grazing"):
        grazing_turn(get_model("torsion_only"), branch, jump, "V")


@pytest.fixture(scope="module")
def orbits500(thota, gear):
    """The torsional orbit branch at 500 kN: SL1 (4.111 m/s) next to the subcritical Hopf
    point Ht1 (4.152 m/s), and SL2 (132.9 m/s)."""
    from shimmylab.analyses.one_param import diagram

    d = diagram(thota, gear, "V", 0.5, 180.0, Fz=500e3, ntst=40, isolated=False)
    return next(b for b in d if b.kind == "periodic" and b.attrs["mode"] == "torsional")


def test_fold_of_cycles_curve_from_the_fold_next_to_a_hopf_point_ends_at_dh1(
        thota, gear, ht, orbits500):
    """SL1 at 500 kN lies 0.04 m/s from Ht1, where the fold system has a spurious zero (the
    vanishing orbit); started from the fold's own orbit, the curve runs down to DH1, which
    is its last point, and up to the window's edge at 700 kN."""
    from shimmylab.analyses.two_param import fold_of_cycles_curve

    sl1 = orbits500.special("SL1")
    dh = ht.of_kind("DH")
    sl = fold_of_cycles_curve(thota, gear, orbits500, "SL1", bounds={"Fz": (10e3, 700e3)},
                              ends=dh)
    dh1 = min(dh, key=lambda p: p.values["V"])  # DH1 of Fig. 3, at 3.96 m/s, 479 kN
    (end,) = sl.attrs["ends_at"]
    assert end["label"] == dh1.label and end["index"] == 0
    gap = np.hypot(sl["V"][0] - dh1.values["V"], (sl["Fz"][0] - dh1.values["Fz"]) / 1e3)
    assert gap <= 1e-3  # display units (m/s, kN): the end is the DH point
    assert sl["max_psi_deg"][0] == 0.0  # the vanishing orbit, of the Hopf period
    assert sl["period_s"][0] == pytest.approx(2 * np.pi / dh1.data["omega_rad_s"], rel=1e-12)
    # the last orbit computed is within 1e-3 units of DH1 and tiny beside SL1's
    gap1 = np.hypot(sl["V"][1] - dh1.values["V"], (sl["Fz"][1] - dh1.values["Fz"]) / 1e3)
    assert gap1 < 1e-3
    assert sl["max_psi_deg"][1] < 0.01 * orbits500["max_psi_deg"][sl1.index]
    at500 = np.flatnonzero(sl["Fz"] == 500e3)
    assert at500.size == 1 and sl["V"][at500[0]] == pytest.approx(sl1.values["V"], abs=1e-6)
    assert sl["Fz"][-1] == 700e3 and sl.stop == "boundary"


def test_both_parameters_land_on_the_edges_of_the_window(thota, gear, orbits500):
    """SL2 continued in (V, Fz) within V ≤ 140 m/s, Fz ≤ 700 kN: the curve leaves through
    V = 140 m/s (the first parameter) and through 700 kN (the continued one), each end on
    its edge, by collocation and by shooting alike."""
    from shimmylab.analyses.two_param import cycle_curve, fold_of_cycles_curve

    window = {"V": (0.5, 140.0), "Fz": (300e3, 700e3)}
    coll = fold_of_cycles_curve(thota, gear, orbits500, "SL2", bounds=window)
    shot = cycle_curve(thota, gear, orbits500, "SL2", condition="fold", bounds=window)
    for sl in (coll, shot):
        assert sl.message == "backward: boundary; forward: boundary"
        assert sl["V"][0] == 140.0 and sl["Fz"][-1] == 700e3
        assert window["Fz"][0] < sl["Fz"][0] < window["Fz"][1]
    assert shot["Fz"][0] == pytest.approx(coll["Fz"][0], abs=1.0)  # N
    assert shot["V"][-1] == pytest.approx(coll["V"][-1], abs=1e-6)
