"""Region map of the (V, Fz) plane: faces of synthetic curves, classification from
synthetic rows, and the real model below the double-Hopf points checked by eigenvalues and
by simulation."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import ndimage

from shimmylab.analyses import regions as R
from shimmylab.analyses.simulation import STRAIGHT_ROLLING, UNSETTLED
from shimmylab.errors import InputError
from shimmylab.results import Branch

SR, T, L = STRAIGHT_ROLLING, R.TORSIONAL, R.LATERAL


def curve(V, Fz, kind="hopf", **attrs) -> Branch:
    V = np.asarray(V, dtype=float)
    return Branch(kind, "m", "g", "Fz", {"V": V, "Fz": np.asarray(Fz, dtype=float)}, [],
                  attrs=dict(attrs))


def circle(V0, F0, rV, rF, n=40) -> Branch:
    th = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return curve(V0 + rV * np.cos(th), F0 + rF * np.sin(th), closed=True)


def eq_branch(V, stable, Fz=200e3, eigen=None) -> Branch:
    V = np.asarray(V, dtype=float)
    cols = {"V": V, "Fz": np.full(V.size, Fz), "stable": np.asarray(stable, dtype=bool)}
    if eigen is not None:
        cols["eigenvalues"] = np.asarray(eigen, dtype=complex)
    return Branch("equilibrium", "m", "g", "V", cols, [])


def orbit(V, stable, mode, Fz=200e3) -> Branch:
    V = np.asarray(V, dtype=float)
    return Branch("periodic", "m", "g", "V", {"V": V, "Fz": np.full(V.size, Fz),
                                              "stable": np.asarray(stable, dtype=bool)},
                  [], attrs={"mode": mode})


# --------------------------------------------------------------------------- faces
def test_circle_inside_the_window_gives_two_faces():
    fc = R.faces([circle(100.0, 350e3, 50.0, 200e3)])
    assert fc.count == 2
    inner = fc.face_at(100.0, 350e3)
    assert inner != fc.face_at(190.0, 650e3) and inner > 0
    # the inner face is about the ellipse's area: π · 100 px · 101 px
    assert fc.sizes()[inner] == pytest.approx(np.pi * 100 * 101, rel=0.03)


def test_circle_inside_a_square_gives_three_faces():
    square = curve([20, 180, 180, 20], [50e3, 50e3, 650e3, 650e3], closed=True)
    assert R.faces([square, circle(100.0, 350e3, 50.0, 200e3)]).count == 3


def test_open_curve_ending_inside_gives_one_face():
    assert R.faces([curve([0.5, 100.0], [350e3, 350e3])]).count == 1


def test_ends_at_extends_a_curve_to_close_a_face():
    a = curve([0.5, 100.0], [350e3, 350e3])
    b = curve([60.0, 60.0], [10e3, 300e3])
    assert R.faces([a, b]).count == 1  # b stops 50 kN short of a
    for ends in ([(60.0, 350e3)], [{"label": "HH1", "V": 60.0, "Fz": 350e3}]):
        fc = R.faces([a, curve([60.0, 60.0], [10e3, 300e3], ends_at=ends)])
        assert fc.count == 2
        assert fc.face_at(30.0, 100e3) != fc.face_at(100.0, 100e3)


def test_two_ends_at_points_go_one_to_each_end():
    c = curve([50.0, 150.0], [300e3, 300e3], ends_at=[(160.0, 10e3), (40.0, 10e3)])
    lines = R.curve_polylines([c])
    assert len(lines) == 1
    assert tuple(lines[0][0]) == (40.0, 10e3) and tuple(lines[0][-1]) == (160.0, 10e3)
    assert R.faces([c]).count == 2  # a U standing on the bottom edge


def test_a_curve_computed_to_its_end_point_gets_no_segment_to_it():
    from shimmylab.analyses.two_param import curve_distance

    ends = [{"label": "DH1", "V": 60.0, "Fz": 350e3, "index": 2}]
    c = curve([60.0, 60.0, 60.0], [10e3, 300e3, 350e3], kind="sl", ends_at=ends,
              params=["V", "Fz"])
    (line,) = R.curve_polylines([c])
    assert line.shape == (3, 2) and tuple(line[-1]) == (60.0, 350e3)
    assert curve_distance(c, {"V": 60.0, "Fz": 360e3}) == pytest.approx(10.0)


@pytest.mark.parametrize("angle", np.linspace(0.02, np.pi - 0.02, 13))
def test_straight_curves_at_any_angle_are_4_connected_and_split_the_window(angle):
    V = 100.0 + 400.0 * np.cos(angle) * np.array([-1.0, 1.0])
    Fz = 355e3 + 1.4e6 * np.sin(angle) * np.array([-1.0, 1.0])
    fc = R.faces([curve(V, Fz)])
    assert fc.count == 2
    _, n = ndimage.label(fc.barrier, structure=ndimage.generate_binary_structure(2, 1))
    assert n == 1


def test_a_wiggly_curve_is_one_4_connected_chain():
    rng = np.random.default_rng(3)
    V = 100.0 + np.cumsum(rng.normal(0.0, 3.0, 300))
    Fz = 350e3 + np.cumsum(rng.normal(0.0, 8e3, 300))
    fc = R.faces([curve(np.clip(V, 5, 195), np.clip(Fz, 20e3, 690e3))])
    _, n = ndimage.label(fc.barrier, structure=ndimage.generate_binary_structure(2, 1))
    assert n == 1


def test_a_curve_leaving_the_window_is_clipped():
    fc = R.faces([circle(0.5, 350e3, 50.0, 200e3)])  # half of it is outside
    assert fc.count == 2
    assert fc.face_at(10.0, 350e3) != fc.face_at(150.0, 350e3)


def test_an_end_just_inside_the_edge_is_snapped_to_it():
    dF = 690e3 / 349
    c = curve([100.0, 100.0], [10e3 + 0.8 * dF, 700e3])  # stops 0.8 px above the bottom
    assert R.faces([c]).count == 2
    assert R.faces([c], snap=0.0).count == 1


def test_distance_in_scaled_units():
    line = curve([50.0, 150.0], [350e3, 350e3])
    assert R.distance_to_curves([line], 100.0, 360e3) == pytest.approx(1.0)  # 10 kN
    assert R.distance_to_curves([line], 155.0, 350e3) == pytest.approx(5.0)  # 5 m/s
    d = R.distance_to_curves([line], np.array([100.0, 45.0]), np.array([350e3, 320e3]))
    assert d == pytest.approx([0.0, np.hypot(5.0, 3.0)])
    ext = curve([50.0, 150.0], [350e3, 350e3], ends_at=[(150.0, 10e3)])
    assert R.distance_to_curves([ext], 152.0, 100e3) == pytest.approx(2.0)
    assert R.distance_to_curves([], 1.0, 1e3) == np.inf


# --------------------------------------------------------------------------- rows
def test_stability_is_interpolated_between_branch_points():
    eig = [[-1.0 + 5j, -3.0], [1.0 + 5j, -3.0], [2.0 + 5j, -3.0]]
    eq = eq_branch([10.0, 20.0, 30.0], [True, False, False], eigen=eig)
    bits = R.attractors_along([eq], np.array([5.0, 14.9, 15.1, 30.0, 31.0]))
    assert list(bits) == [-1, 1, 0, 0, -1]  # Re λ = 0 at 15 m/s; nothing known off the branch
    eq_bool = eq_branch([10.0, 20.0], [True, False])  # no eigenvalues: change at midpoint
    assert list(R.attractors_along([eq_bool], np.array([14.0, 16.0]))) == [1, 0]


def test_a_branch_folding_back_counts_any_stable_orbit():
    eq = eq_branch([0.5, 200.0], [True, True])
    # out from 50 to 160 m/s unstable, back from 160 to 120 m/s stable (a fold at 160)
    ob = orbit([50.0, 100.0, 160.0, 140.0, 120.0], [False, False, False, True, True],
               "torsional")
    V = np.array([40.0, 80.0, 130.0, 145.0, 170.0])
    assert [R.attractor_set(b) for b in R.attractors_along([eq, ob], V)] == [
        {SR}, {SR}, {SR, T}, {SR, T}, {SR}]


def test_a_closed_branch_covers_the_gap_from_its_last_point_to_its_first():
    eq = eq_branch([0.5, 200.0], [True, True])
    # an isola started at 62 m/s on its stable upper part, round through the folds at 140
    # and 55 m/s, back on the upper part to 60 m/s: above 61 m/s only the unstable lower
    # part and the closing segment 60 → 62 m/s pass
    loop = orbit([62.0, 100.0, 140.0, 100.0, 55.0, 58.0, 60.0],
                 [True, True, False, False, False, True, True], "torsional")
    loop.stop = "closed loop"
    assert R.attractor_set(R.attractors_along([eq, loop], np.array([61.0]))[0]) == {SR, T}
    loop.stop = "boundary"
    assert R.attractor_set(R.attractors_along([eq, loop], np.array([61.0]))[0]) == {SR}


def test_a_repeated_orbit_branch_under_another_mode_is_left_out():
    eq = eq_branch([0.5, 200.0], [False, False])
    a = orbit([10.0, 50.0, 100.0], [True, True, True], "torsional")
    a.columns["period_s"] = np.array([0.10, 0.09, 0.08])
    b = orbit([20.0, 60.0, 90.0], [True, True, True], "lateral")  # the same orbits
    b.columns["period_s"] = np.interp(b["V"], a["V"], a["period_s"])
    assert R.duplicate_branches([eq, a, b]) == [(2, 1)]
    assert R.attractor_set(R.attractors_along([eq, a, b], np.array([50.0]))[0]) == {T}
    c = orbit([20.0, 60.0, 90.0], [True, True, True], "lateral")  # other periods
    c.columns["period_s"] = np.full(3, 0.0625)
    assert R.duplicate_branches([eq, a, c]) == []
    ds = R.region_map(None, None, [], [[eq, a, b]])
    assert "repeats" in json.loads(ds.attrs["rows"])[0]["notes"][0]


def test_orbit_branch_of_unknown_mode_is_refused():
    eq = eq_branch([0.5, 200.0], [True, True])
    with pytest.raises(InputError, match="mode"):
        R.attractors_along([eq, orbit([1.0, 2.0], [True, True], "vertical")], np.ones(1))


def two_faces():
    """A vertical curve at V = 100 m/s from bottom to top: faces left and right."""
    return [curve([100.0, 100.0], [10e3, 700e3])]


def row(Fz, right_stable_until=200.0, lateral=False):
    """Straight rolling stable left of 100 m/s; a torsional orbit born there, stable up to
    ``right_stable_until``; optionally a lateral orbit stable everywhere."""
    branches = [eq_branch([0.5, 100.0, 200.0], [True, True, False], Fz=Fz,
                          eigen=[[-1.0 + 9j], [0j], [1.0 + 9j]]),
                orbit([100.0, right_stable_until, right_stable_until, 200.0],
                      [True, True, False, False], "torsional", Fz=Fz)]
    if lateral:
        branches.append(orbit([0.5, 200.0], [True, True], "lateral", Fz=Fz))
    return branches


def test_faces_are_classified_from_rows():
    ds = R.region_map(None, None, two_faces(), [row(200e3), row(500e3)])
    assert R.classify(ds, 50.0, 600e3) == {SR}
    assert R.classify(ds, 150.0, 20e3) == {T}
    assert R.conflicts(ds) == []
    assert ds["straight_rolling"].sel(V=50.0, Fz=600e3, method="nearest")
    assert not ds["torsional"].sel(V=50.0, Fz=600e3, method="nearest")
    assert set(np.unique(ds["region"].values)) == {1, 2}
    labels = {r.code: r.label for r in R.REGIONS}
    assert labels[4] == "bistable: torsional + lateral"
    assert ds["region"].attrs["flag_meanings"].split()[5] == (
        "bistable_straight_rolling_torsional")
    # a point on the curve takes the nearest face's attractors
    assert R.classify(ds, 100.0, 300e3) in ({SR}, {T})


def test_bistable_and_quasiperiodic_codes():
    ds = R.region_map(None, None, two_faces(), [row(300e3, right_stable_until=100.0,
                                                     lateral=True)])
    assert R.classify(ds, 50.0, 300e3) == {SR, L}
    ds = R.region_map(None, None, two_faces(), [row(300e3, right_stable_until=100.0)])
    assert R.classify(ds, 150.0, 300e3) == {UNSETTLED}
    assert int(ds["region"].sel(V=150.0, Fz=300e3, method="nearest")) == 7


def test_disagreeing_rows_flag_a_conflict_and_split_by_the_nearest_row():
    # at 500 kN the torsional orbit loses stability at 150 m/s: a curve (a torus curve,
    # say) should separate the right face, and none does
    ds = R.region_map(None, None, two_faces(), [row(200e3), row(500e3, 150.0)])
    bad = R.conflicts(ds)
    assert len(bad) == 1
    right = int(ds["face"].sel(V=170.0, Fz=400e3, method="nearest"))
    assert bad[0]["face"] == right
    assert set(bad[0]["votes"]) == {T, "no stable equilibrium or orbit (quasiperiodic)"}
    by_row = {round(r["Fz_N"] / 1e3): r for r in bad[0]["votes_by_row"]}
    assert set(by_row[200]["votes"]) == {T}
    lost = [r for r in by_row[500]["V_ranges_m_s"] if r[2] != T]
    assert lost[0][0] == pytest.approx(150.0, abs=0.5) and lost[0][1] == 200.0
    assert bool(ds["conflict"].sel(V=170.0, Fz=400e3, method="nearest"))
    assert not bool(ds["conflict"].sel(V=50.0, Fz=400e3, method="nearest"))
    assert R.classify(ds, 120.0, 600e3) == {T}  # nearest row pixel: 500 kN, V < 150
    assert R.classify(ds, 180.0, 600e3) == {UNSETTLED}  # nearest: 500 kN, V > 150
    assert R.classify(ds, 180.0, 150e3) == {T}  # nearest: 200 kN
    assert R.classify(ds, 50.0, 600e3) == {SR}  # the left face is not affected


class SyntheticRows(dict):
    """A row cache that has a synthetic diagram for every force."""

    def __contains__(self, key):
        return True

    def __missing__(self, key):
        return row(key)


def test_a_face_no_row_crosses_gets_a_row_of_its_own():
    ring = circle(100.0, 350e3, 40.0, 150e3)
    ds = R.region_map(None, None, [ring, *two_faces()], [row(600e3)],
                      row_cache=SyntheticRows())
    rows = json.loads(ds.attrs["rows"])
    # the inner half-faces: the row through the middle of one crosses the other too
    assert [r["source"] for r in rows] == ["given", "computed"]
    assert rows[1]["Fz_N"] == pytest.approx(350e3, abs=10e3)
    assert R.classify(ds, 80.0, 350e3) == {SR} and R.classify(ds, 120.0, 350e3) == {T}
    assert R.conflicts(ds) == []


def test_a_tiny_face_is_unresolved():
    speck = circle(150.0, 350e3, 2.0, 7e3, n=24)  # about 8 by 7 pixels
    ds = R.region_map(None, None, [speck, *two_faces()], [row(600e3)],
                      row_cache=SyntheticRows())
    inner = int(ds["face"].sel(V=150.0, Fz=350e3, method="nearest"))
    assert inner > 0 and 0 < int((ds["face"] == inner).sum()) < 50
    assert int(ds["region"].where(ds["face"] == inner).max()) == 0
    assert R.classify(ds, 150.0, 350e3) == {R.UNRESOLVED}
    assert len(json.loads(ds.attrs["rows"])) == 1  # no row computed for it


def test_map_round_trips_through_netcdf(tmp_path):
    import xarray as xr

    ds = R.region_map(None, None, two_faces(), [row(200e3)])
    ds.to_netcdf(tmp_path / "map.nc", engine="netcdf4")
    with xr.open_dataset(tmp_path / "map.nc", engine="netcdf4") as back:
        back.load()
    assert R.classify(back, 150.0, 20e3) == {T}
    assert R.face_table(back) == R.face_table(ds)


@pytest.mark.parametrize(("call", "name"), [
    (lambda: R.faces([], window={"V": (10.0, 5.0), "Fz": (0.0, 1e3)}), "window['V']"),
    (lambda: R.faces([], window={"V": (0.0, 5.0), "Fz": (0.0, 1e3)}), "V"),
    (lambda: R.faces([], resolution=(400,)), "resolution"),
    (lambda: R.faces([curve([1.0], [1e3], ends_at=[(1.0,)])]), "ends_at"),
    (lambda: R.faces([object()]), "curves"),
    (lambda: R.region_map(None, None, [], [[orbit([1.0, 2.0], [True, True], "lateral")]]),
     "rows"),
    (lambda: R.region_map(None, None, [], [row(900e3)]), "rows"),
    (lambda: R.region_map(None, None, [], [row(200e3)], margin=-1), "margin"),
    (lambda: R.classify(R.region_map(None, None, [], [row(200e3)]), 250.0, 1e5), "V"),
])
def test_bad_input(call, name):
    with pytest.raises(InputError) as err:
        call()
    assert err.value.parameter == name


# --------------------------------------------------------------------------- real model
SUB = {"V": (0.5, 200.0), "Fz": (20e3, 250e3)}


@pytest.fixture(scope="module")
def sub_curves(thota, gear):
    from shimmylab.analyses.two_param import hopf_curves

    return hopf_curves(thota, gear, bounds=SUB)


@pytest.fixture(scope="module")
def sub_map(thota, gear, sub_curves):
    return R.region_map(thota, gear, sub_curves, [100e3, 200e3], window=SUB)


def test_below_the_double_hopf_points_inside_ht_is_torsional_shimmy(thota, gear, sub_map):
    """Every face is straight rolling where straight rolling is linearly stable and
    torsional shimmy where it is not (inside Ht): checked by the eigenvalues at the pixel
    of each face farthest from the curves, independently of the rows."""
    from shimmylab.analyses.stability import modes

    assert R.conflicts(sub_map) == []
    faces = [f for f in R.face_table(sub_map) if f["pixels"] >= 50]
    assert len(faces) >= 2
    labels = sub_map["face"].values
    far = ndimage.distance_transform_cdt(labels > 0, metric="chessboard")
    for f in faces:
        j, i = np.unravel_index(int(np.argmax(np.where(labels == f["face"], far, -1))),
                                labels.shape)
        V, Fz = float(sub_map["V"][i]), float(sub_map["Fz"][j])
        stable = bool(modes(thota, thota.param_vector(gear, V, Fz)).stable)
        assert f["label"] == (SR if stable else T), (V, Fz)
    assert R.classify(sub_map, 40.0, 150e3) == {T}  # Fig. 5a
    for V, Fz in ((150.0, 50e3), (2.0, 200e3), (190.0, 240e3), (100.0, 30e3)):
        assert R.classify(sub_map, V, Fz) == {SR}


def test_below_the_double_hopf_points_the_map_agrees_with_simulation(thota, gear, sub_map,
                                                                    sub_curves):
    check = R.check_by_simulation(thota, gear, sub_map, sub_curves, n_points=30, seed=1)
    assert len(check.points) == 30
    assert check.agreement >= 0.95, [p.as_dict() for p in check.disagreements()]
    for naming in ("energy", "summary"):  # below 250 kN every naming agrees
        assert check.renamed(naming).agreement >= 0.95
    freq = check.frequencies  # stable torsional orbits 10–13 Hz (lateral only at V < 1 m/s)
    assert 10.0 < freq["torsional"][0] < freq["torsional"][1] < 13.0
    assert all(15.5 < f < 16.5 for f in freq.get("lateral", []))
    assert {SR, T} <= set().union(*(p.observed for p in check.points))
    for p in check.points:  # every start settles: nothing is left unsettled
        assert UNSETTLED not in p.observed


def test_settled_motion(thota, gear):
    run = R.settled_motion(thota, gear, 40.0, 150e3, {"psi": 0.05}, t_end=20.0, t_max=40.0)
    assert run.motion == T and 20.0 <= run.t_s <= 40.0
    assert run.frequency_Hz == pytest.approx(10.58, abs=0.3)  # Fig. 5a
    assert run.energy_share["torsional"] > 0.95
    run = R.settled_motion(thota, gear, 150.0, 30e3, {"psi": 0.05})
    assert run.motion == SR and run.t_s < 60.0  # decayed: stopped before t_end
    with pytest.raises(InputError):
        R.settled_motion(thota, gear, 40.0, 150e3, {"psi": 0.05}, t_end=300.0)


@pytest.mark.parametrize(("naming", "name"), [("map", L), ("energy", T), ("summary", T)])
def test_shimmy_names(naming, name):
    """A 16 Hz orbit with most of its energy in torsion, which summarize called torsional:
    the map's frequency ranges name it after the lateral family."""
    run = R.Settled(T, 15.9, {"torsional": 0.64, "lateral": 0.36}, 60.0)
    ranges = {"torsional": [10.2, 13.4], "lateral": [15.85, 16.04]}
    assert R.shimmy_name(run, naming, ranges) == name
    assert R.shimmy_name(R.Settled(SR, 0.0, {}, 10.0), naming, ranges) == SR
    with pytest.raises(InputError):
        R.shimmy_name(run, "frequency", ranges)


def test_region_plot(tmp_path, sub_map, sub_curves):
    from shimmylab import plot

    fig = plot.region_map(sub_map, sub_curves, title="below the double-Hopf points")
    out = plot.save(fig, tmp_path / "regions.png")
    assert out.stat().st_size > 10_000
