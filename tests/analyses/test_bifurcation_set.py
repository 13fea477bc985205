"""The whole (V, Fz) diagram of Fig. 3: torus and fold-of-cycles curves and their ends."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab.analyses.bifurcation_set import bifurcation_set
from shimmylab.analyses.one_param import diagram, isolated_branches
from shimmylab.analyses.two_param import END_RADIUS, cycle_curve, fold_curve_from_dh


@pytest.fixture(scope="module")
def fig3(fig3_set):
    """The Fig. 3 set computed afresh in this run (see ``conftest.fig3_set``) and its store."""
    return fig3_set[:2]


def _end_points(curve):
    return [(curve["V"][k], curve["Fz"][k]) for k in (0, -1)]


def test_double_hopf_points_of_the_paper(fig3):
    hh = sorted((p for p in fig3[0].points if p.kind == "HH"), key=lambda p: p.values["V"])
    assert len(hh) == 2
    for p, (v, fz) in zip(hh, [(3.8, 300.0e3), (154.9, 274.9e3)], strict=True):
        assert p.values["V"] == pytest.approx(v, abs=0.2)
        assert p.values["Fz"] == pytest.approx(fz, abs=3e3)


def test_torus_curves_tt_and_tl_each_join_the_two_double_hopf_points(fig3):
    result = fig3[0]
    hh = {p.label: p for p in result.points if p.kind == "HH"}
    assert sorted(c.attrs["mode"] for c in result.torus) == ["lateral", "torsional"]
    for curve in result.torus:
        ends = curve.attrs["ends_at"]
        assert sorted(e["label"] for e in ends) == sorted(hh)
        assert sorted(e["index"] for e in ends) == [0, len(curve) - 1]
        for (v, fz) in _end_points(curve):
            d = min(np.hypot(v - h.values["V"], (fz - h.values["Fz"]) / 1e3)
                    for h in hh.values())
            assert d <= 1e-3  # display units: each end is an HH point
        # the orbits computed next to the ends are well inside END_RADIUS of them
        for k in (1, -2):
            d = min(np.hypot(curve["V"][k] - h.values["V"],
                             (curve["Fz"][k] - h.values["Fz"]) / 1e3) for h in hh.values())
            assert d < 1e-2 * END_RADIUS
    tt = next(c for c in result.torus if c.attrs["mode"] == "torsional")
    tl = next(c for c in result.torus if c.attrs["mode"] == "lateral")
    assert tt["Fz"].max() > tl["Fz"].max() + 100e3  # Tl lower, Tt higher (paper, Fig. 3)
    for curve in (tt, tl):  # their tops are located (dFz/ds = 0), each maximum a real one
        tops = [sp for sp in curve.of_kind("EX") if sp.label.startswith("Fzmax")]
        assert all(sp.data["parameter"] == "Fz" for sp in tops)
        assert max(sp.values["Fz"] for sp in tops) >= curve["Fz"].max() - 1e-6
        for sp in tops:  # above both neighbours, not a stray point or a wiggle
            i = sp.index
            assert curve["Fz"][i - 1] < sp.values["Fz"] > curve["Fz"][i + 1]
    assert tl["Fz"].min() > 270e3  # Tl stays close above the HH points


def test_fold_curves_start_at_the_degenerate_hopf_points(fig3):
    result = fig3[0]
    dh = {p.label: p for p in result.points if p.kind == "DH"}
    assert len(result.sl) == 2 == len(dh)
    for curve in result.sl:
        (end,) = curve.attrs["ends_at"]
        p = dh[end["label"]]
        k = end["index"]
        assert k in (0, len(curve) - 1)
        v, fz = curve["V"][k], curve["Fz"][k]
        assert np.hypot(v - p.values["V"], (fz - p.values["Fz"]) / 1e3) <= 1e-3
        assert curve["max_psi_deg"][k] == 0.0  # the vanishing orbit at DH
        k1 = 1 if k == 0 else k - 1  # the last orbit computed: within 1e-2 units
        assert np.hypot(curve["V"][k1] - p.values["V"],
                        (curve["Fz"][k1] - p.values["Fz"]) / 1e3) < 1e-2
        # it leaves DH on the subcritical side of the Hopf curve (higher Fz)
        assert curve["Fz"].max() > p.values["Fz"] + 100e3


@pytest.mark.parametrize("fz, mode", [(500e3, "torsional"), (290e3, "lateral")])
def test_torus_curve_by_shooting_lands_on_the_collocation_torus_points(thota, gear, fz,
                                                                       mode):
    """Started at a torus point of the 320 kN orbit branch and continued to exactly ``fz``,
    the shooting torus curve meets the torus point found on the ``fz`` orbit branch by
    collocation multipliers."""
    start = next(b for b in diagram(thota, gear, Fz=320e3, stop=200.0)
                 if b.kind == "periodic" and b.attrs["mode"] == mode)
    label = "Tt1" if mode == "torsional" else "Tl1"
    lo, hi = (300e3, fz) if fz > 320e3 else (fz, 340e3)
    curve = cycle_curve(thota, gear, start, label, condition="torus",
                        bounds={"V": (0.5, 200.0), "Fz": (lo, hi)})
    k = int(np.argmin(np.abs(curve["Fz"] - fz)))
    assert curve["Fz"][k] == pytest.approx(fz, rel=1e-12)
    there = next(b for b in diagram(thota, gear, Fz=fz, stop=200.0, isolated=False)
                 if b.kind == "periodic" and b.attrs["mode"] == mode and b.of_kind("TR"))
    nearest = min(there.of_kind("TR"), key=lambda s: abs(s.values["V"] - curve["V"][k]))
    assert curve["V"][k] == pytest.approx(nearest.values["V"], abs=1e-3)


def test_fold_curves_by_shooting_land_on_the_folds_of_the_650kN_isola(fig3, thota, gear):
    """Each SL curve from a DH point, continued to exactly 650 kN, meets one of the two
    folds of the isolated orbit branch computed there by collocation (Fig. 4)."""
    hopf = next(c for c in fig3[0].hopf if c.attrs["mode"] == "torsional")
    isola = isolated_branches(thota, gear, 650e3, "torsional")[0]
    folds = sorted(s.values["V"] for s in isola.of_kind("SL"))
    found = []
    for label in ("DH1", "DH2"):
        sl = fold_curve_from_dh(thota, gear, hopf, label,
                                bounds={"V": (0.5, 200.0), "Fz": (10e3, 650e3)})
        k = int(np.argmax(sl["Fz"]))
        assert sl["Fz"][k] == pytest.approx(650e3, rel=1e-12)
        found.append(sl["V"][k])
    assert sorted(found) == pytest.approx(folds, abs=1e-3)


def test_rerun_with_a_wider_window_reuses_the_closed_curves(fig3, thota, gear):
    first, store = fig3
    again = bifurcation_set(thota, gear, bounds={"V": (0.5, 220.0)}, store=store)
    # the closed Ht isola and both torus curves (ending at HH points) are taken as stored
    assert again.reused >= 3
    for old, new in zip(first.torus, again.torus, strict=True):
        np.testing.assert_array_equal(old["V"], new["V"])
    assert again.window["V"] == (0.5, 220.0)


def test_fig6a_zero_rake_has_the_same_bifurcations_on_a_larger_scale(thota, gear, fig3):
    """φ = 0 (Fig. 6a, V to 300 m/s, Fz to 1000 kN): the same set of curves — a closed Ht
    isola, an open Hl, two SL curves from two DH points, Tt and Tl between two HH points —
    with the isola reaching higher loads and speeds than at φ = 9°."""
    wide = bifurcation_set(thota, gear, bounds={"V": (0.5, 300.0), "Fz": (10e3, 1000e3)},
                           fixed={"phi": 0.0}, workers=2, reuse=False, criticality=False)
    assert sorted(p.kind for p in wide.points) == ["DH", "DH", "HH", "HH"]
    assert sorted((c.kind, c.attrs["mode"]) for c in wide.curves) == sorted(
        (c.kind, c.attrs["mode"]) for c in fig3[0].curves)
    ht = next(c for c in wide.hopf if c.attrs["mode"] == "torsional")
    ht9 = next(c for c in fig3[0].hopf if c.attrs["mode"] == "torsional")
    assert ht.attrs["closed"]
    assert ht["Fz"].max() > ht9["Fz"].max() + 100e3 and ht["V"].max() > 250.0
    for curve in wide.torus:
        assert sorted(e["label"] for e in curve.attrs["ends_at"]) == ["HH1", "HH2"]


def test_region_map_of_fig3_agrees_with_simulation(fig3_set, thota, gear):
    """The regions derived from the curves and the stability of the branches of a few
    one-parameter diagrams (one more per face no row crosses) agree with direct simulation
    (four initial conditions per point, settled) at ≥ 95 % of 100 random points of the
    Fig. 3 window; each disagreement is listed with its distance to the nearest curve."""
    from shimmylab.analyses.regions import REGION_LABELS, check_by_simulation

    # the map with rows at 150.8, 320.5 and 448.6 kN, computed afresh in this run
    result, _, ds = fig3_set
    codes = set(int(c) for c in np.unique(ds["region"].values))
    labels = {REGION_LABELS[c] for c in codes}
    # the four kinds of region of the paper, and nothing unresolved over a visible area
    assert {"straight rolling", "torsional shimmy", "lateral shimmy"} <= labels
    assert "bistable: torsional + lateral" in labels
    assert not ds.attrs["conflicts"] or ds.attrs["conflicts"] == "[]"
    check = check_by_simulation(thota, gear, ds, result.curves, n_points=100, seed=0)
    assert check.agreement >= 0.95, [(r.V, r.Fz, r.predicted, r.observed, r.distance)
                                     for r in check.disagreements()]


def test_torus_curve_in_speed_and_rake_angle(thota, gear):
    """Any pair of parameters: the torus point Tt1 of the 500 kN branch continued in
    (V, φ) down to exactly φ = 8° is a torus point of the 500 kN orbit branch computed
    with a gear of rake 8° (collocation)."""
    phi8 = np.radians(8.0)
    branch = diagram(thota, gear, Fz=500e3, stop=200.0, isolated=False)[1]
    curve = cycle_curve(thota, gear, branch, "Tt1", ("V", "phi"), condition="torus",
                        bounds={"V": (0.5, 200.0), "phi": (phi8, np.radians(9.5))})
    k = int(np.argmin(curve["phi"]))
    assert curve["phi"][k] == pytest.approx(phi8, rel=1e-12)
    gear8 = type(gear)(**{**gear.model_dump(), "phi": phi8})
    other = diagram(thota, gear8, Fz=500e3, stop=200.0, isolated=False)[1]
    nearest = min(other.of_kind("TR"), key=lambda s: abs(s.values["V"] - curve["V"][k]))
    assert curve["V"][k] == pytest.approx(nearest.values["V"], abs=1e-3)


def test_torus_curve_meets_the_fold_curves_at_lpns_points(fig3):
    """Along Tt a third multiplier passes 1 twice (fold–Neimark–Sacker points): exactly
    where Tt crosses the two SL curves, which come from a different defining system."""
    from shimmylab.analyses.two_param import curve_distance

    tt = next(c for c in fig3[0].torus if c.attrs["mode"] == "torsional")
    lpns = tt.of_kind("LPNS")
    assert len(lpns) == 2
    for sp in lpns:
        assert min(curve_distance(sl, sp.values) for sl in fig3[0].sl) < 0.5


def test_criticality_of_the_torus_bifurcations(fig3, thota, gear):
    """Beyond the paper: d > 0 (subcritical) along Tl and most of Tt; Tt changes
    criticality at two points, each next to an LPNS point (d has a pole there) — short
    supercritical stretches at the top-left and on the right of the isola."""
    from shimmylab.numerics.neimark_sacker import torus_coefficient_at

    result = fig3[0]
    tt = next(c for c in result.torus if c.attrs["mode"] == "torsional")
    tl = next(c for c in result.torus if c.attrs["mode"] == "lateral")
    for curve in (tt, tl):
        d = curve["torus_d"][np.isfinite(curve["torus_d"])]
        assert d.size >= 30 and np.mean(d > 0) > 0.9  # evaluated away from the ends
    assert not tl.of_kind("CH")
    ch = tt.of_kind("CH")
    assert len(ch) == 2
    lpns = tt.of_kind("LPNS")
    for sp in ch:
        # located on the curve where d vanishes, between points of opposite sign
        assert sp.data["d_before"] * sp.data["d_after"] < 0
        assert abs(sp.data["d"]) < 1e-3 * max(abs(sp.data["d_before"]), abs(sp.data["d_after"]))
        near = min(lpns, key=lambda q: abs(q.values["V"] - sp.values["V"]))
        assert abs(near.values["V"] - sp.values["V"]) < 7.0
        assert abs(near.values["Fz"] - sp.values["Fz"]) < 40e3
    # the coefficient does not depend on the difference step (at a mid point of Tl)
    k = len(tl) // 2
    p = thota.param_vector(gear, tl["V"][k], tl["Fz"][k])
    args = (thota, p, tl["x0"][k], tl["period_s"][k], tl["max_abs"][k])
    assert torus_coefficient_at(*args, h=1e-3).d == pytest.approx(
        torus_coefficient_at(*args, h=3e-3).d, rel=1e-3)


def test_a_curve_the_solver_cannot_start_is_recorded_not_raised(monkeypatch, gear):
    """A fold-of-cycles curve whose start does not converge becomes a stated failure of the
    set (the diagram command warns and draws no region map), not an internal error."""
    from shimmylab.analyses import bifurcation_set as bset
    from shimmylab.model import model_spec
    from shimmylab.model.thota2009 import Thota2009
    from shimmylab.numerics.continuation.core import NewtonFailure

    def fails(*args, **kw):
        raise NewtonFailure("corrector did not converge")

    monkeypatch.setattr(bset.two_param, "fold_curve_from_dh", fails)
    out = bset._task("sl", model_spec(Thota2009()), gear, (None, "DH1"), {})
    assert out == ("the fold-of-cycles curve from DH1 could not be computed "
                   "(corrector did not converge)")


def test_curves_from_rows_find_a_torus_curve_born_at_no_codim2_point():
    """The freeplay gear's torsional shimmy loses stability at 156.133 m/s at 450.9 kN (a
    torus point of the orbit branch): a torus curve that no HH point of the Hopf curves
    reaches.  Continued by shooting from that point, it passes within 1e-3 (m/s, kN) of
    the torus point of the one-parameter diagram at 363.9 kN (160.681 m/s, collocation,
    computed separately: measured 6.6e-4)."""
    from shimmylab.analyses.bifurcation_set import curves_from_rows
    from shimmylab.analyses.one_param import orbit_branch
    from shimmylab.analyses.simulation import simulate
    from shimmylab.analyses.two_param import curve_distance
    from shimmylab.model import get_model
    from shimmylab.model.params import preset

    model, gear = get_model("thota2009_freeplay"), preset("thota2009_freeplay")
    Fz = 450888.2521489971
    settled = simulate(150.0, Fz, gear=gear, model=model, x0={"psi": np.radians(2.0)},
                       t_end=10.0, dt_out=1e-3)
    row = orbit_branch(model, gear, settled, "V", lower=150.0, upper=160.0, Fz=Fz)
    (tr,) = row.of_kind("TR")
    assert tr.values["V"] == pytest.approx(156.133, abs=1e-3)
    window = {"V": (140.0, 170.0), "Fz": (340e3, 470e3)}
    (curve,), failures = curves_from_rows(model, gear, [[row]], ("V", "Fz"), window, [], [])
    assert not failures and curve.kind == "torus"
    assert curve.attrs["from"] == f"{tr.label} at Fz = 450888"
    assert curve_distance(curve, {"V": 160.681, "Fz": 363896.8}) < 1e-3
    # a seed on a known curve gives no second curve
    again, _ = curves_from_rows(model, gear, [[row]], ("V", "Fz"), window, [curve], [])
    assert again == []


def test_a_region_map_with_a_conflict_is_completed_and_stored_with_its_curves(
        monkeypatch, thota, gear, tmp_path):
    """A map whose rows disagree in a face gets the curves through the rows' special
    points and is drawn again; map and added curves are stored together and taken back
    together."""
    import xarray as xr

    from shimmylab.analyses import bifurcation_set as bs_mod
    from shimmylab.analyses import regions
    from shimmylab.results import Branch

    maps = []

    def fake_map(model, gear, curves, rows, *, window, workers, row_cache):
        row_cache.setdefault(150e3, [])
        maps.append(len(curves))
        conflicts = "[]" if len(curves) > 1 else '[{"face": 1}]'
        return xr.Dataset({"region": (("Fz", "V"), np.ones((2, 2), dtype="int8"))},
                          attrs={"conflicts": conflicts})

    extra = Branch("torus", "thota2009", "t1", "Fz", {"V": np.array([1.0, 2.0]),
                   "Fz": np.array([3e5, 4e5])}, [], attrs={"from": "TR1 at Fz = 150000"})
    calls = []

    def fake_seeds(model, gear, rows, params, window, known, ends):
        calls.append(len(known))
        return [extra], []

    monkeypatch.setattr(regions, "region_map", fake_map)
    monkeypatch.setattr(bs_mod, "curves_from_rows", fake_seeds)
    monkeypatch.setattr(bs_mod, "store_path", lambda *a, **k: tmp_path / "set.nc")
    hopf = Branch("hopf", "thota2009", "t1", "Fz", {"V": np.array([5.0, 6.0]),
                  "Fz": np.array([1e5, 2e5])}, [])
    window = {"V": (0.5, 200.0), "Fz": (10e3, 700e3)}
    ds, added = bs_mod.stored_region_map(thota, gear, [hopf], window)
    assert maps == [1, 2] and calls == [1] and [c.attrs["from"] for c in added] == [
        "TR1 at Fz = 150000"]
    assert ds.attrs["curves_from_rows"] == '["TR1 at Fz = 150000"]'
    ds2, added2 = bs_mod.stored_region_map(thota, gear, [hopf], window)
    assert maps == [1, 2]  # taken from the store
    assert len(added2) == 1 and np.array_equal(added2[0]["V"], extra["V"])
