"""Linear stability of straight rolling against the paper's numbers (Thota et al. 2009)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shimmylab.analyses.stability import (
    double_hopf_points,
    linear_hopf_points,
    mode_eigenvalue,
    modes,
    stability_map,
)


def test_modes_named_by_participation(thota, gear):
    m = modes(thota, thota.param_vector(gear, 40.0, 150e3))
    assert list(m.names) == ["torsional", "torsional*", "lateral", "lateral*", "aperiodic"]
    # torsional mode near 11 Hz and unstable (inside the Ht isola); lateral near 16 Hz, stable
    assert m.frequency_Hz[0] == pytest.approx(11.28, abs=0.05)
    assert m.frequency_Hz[2] == pytest.approx(16.04, abs=0.05)
    assert m.growth_rate[0] > 0 > m.growth_rate[2]
    assert m.participation["torsional"][0] > 0.9 and m.participation["lateral"][2] > 0.5
    np.testing.assert_allclose(m.participation["torsional"] + m.participation["lateral"],
                               1.0, rtol=1e-12)
    # damping ratio consistent with the eigenvalue
    lam = m.eigenvalues[2]
    assert m.damping_ratio[2] == pytest.approx(-lam.real / abs(lam), rel=1e-12)


def test_upper_torsional_hopf_at_150kN(thota, gear):
    """Paper: Ht at V ≈ 93.3 m/s for Fz = 150 kN."""
    hopf = linear_hopf_points(thota, gear, 150e3)
    upper = [h for h in hopf if h.mode == "torsional" and h.crossing < 0]
    assert len(upper) == 1
    assert upper[0].V == pytest.approx(93.3, abs=0.5)


def test_lower_torsional_hopf_at_150kN_is_the_model_value_not_the_text(thota, gear):
    """With Table 1 as printed the lower Ht is near 5.6 m/s; the paper's text says 4.6 m/s.
    We keep Table 1 and test what the model gives (see the validation notes)."""
    hopf = linear_hopf_points(thota, gear, 150e3)
    lower = [h for h in hopf if h.mode == "torsional" and h.crossing > 0]
    assert len(lower) == 1
    assert lower[0].V == pytest.approx(5.61, abs=0.05)
    assert lower[0].frequency_Hz == pytest.approx(10.45, abs=0.05)


def test_hopf_points_are_located_to_1e_8(thota, gear):
    for h in linear_hopf_points(thota, gear, 150e3):
        lo = mode_eigenvalue(thota, thota.param_vector(gear, h.V - 1e-8, 150e3), h.mode).real
        hi = mode_eigenvalue(thota, thota.param_vector(gear, h.V + 1e-8, 150e3), h.mode).real
        assert lo * hi < 0, "the root is not bracketed within ±1e-8 m/s"


def test_double_hopf_points_of_fig3(thota, gear):
    """Paper: HH at (3.8 m/s, 300.0 kN) and (154.9 m/s, 274.9 kN)."""
    hh = double_hopf_points(thota, gear, np.linspace(0.5, 250.0, 250),
                            np.linspace(10e3, 700e3, 140))
    assert len(hh) == 2
    (v1, f1), (v2, f2) = [(d.V, d.Fz) for d in hh]
    assert v1 == pytest.approx(3.8, abs=0.2) and f1 == pytest.approx(300.0e3, abs=3e3)
    assert v2 == pytest.approx(154.9, abs=0.2) and f2 == pytest.approx(274.9e3, abs=3e3)
    for d in hh:  # both modes critical there
        p = thota.param_vector(gear, d.V, d.Fz)
        for g in ("torsional", "lateral"):
            assert abs(mode_eigenvalue(thota, p, g).real) < 1e-8


def test_stability_map_consistent_with_single_points(thota, gear):
    V = np.linspace(1.0, 250.0, 40)
    Fz = np.linspace(10e3, 700e3, 30)
    ds = stability_map(thota, gear, V, Fz)
    assert ds["max_real"].shape == (30, 40)
    assert ds["V"].attrs["units"] == "m/s" and ds["Fz"].attrs["units"] == "N"
    for i, j in [(0, 0), (5, 17), (29, 39), (12, 3)]:
        m = modes(thota, thota.param_vector(gear, V[j], Fz[i]))
        assert ds["max_real"].values[i, j] == pytest.approx(m.max_real, rel=1e-9, abs=1e-9)
        assert bool(ds["stable"].values[i, j]) == bool(m.stable)
    # low vertical force: straight rolling stable at every speed (white region of Fig. 3)
    assert ds["stable"].values[0].all()
    # the lower torsional boundary at 150 kN lies between the grid points around 5.6 m/s
    row = ds.sel(Fz=150e3, method="nearest")
    assert row["torsional_real"].sel(V=3.0, method="nearest") < 0
    assert row["torsional_real"].sel(V=40.0, method="nearest") > 0


# --------------------------------------------------------------------------- names follow
# the modes (the two oscillatory modes are strongly coupled above about 500 kN)
def test_both_hopf_points_of_the_isola_top_at_540kN_are_torsional(thota, gear):
    """Per-point naming by energy share called the second point lateral; the scan names each
    point by its Hopf curve (here Ht, torsional all round; agreement with the continued
    curve in tests/analyses/test_two_param.py)."""
    hopf = linear_hopf_points(thota, gear, 540e3)
    assert [(h.mode, h.crossing, h.mode_certain) for h in hopf] == [
        ("torsional", 1, True), ("torsional", -1, True)]
    assert [h.V for h in hopf] == pytest.approx([5.2309810, 9.6086703], abs=1e-6)
    # the critical eigenvalue at the second point is the one per-point naming calls lateral
    local = modes(thota, thota.param_vector(gear, hopf[1].V, 540e3))
    assert abs(local.of("lateral").real) < 1e-8 < abs(local.of("torsional").real)


def test_hopf_points_do_not_depend_on_the_window(thota, gear):
    """A 600-point linear grid over 0.5–1e6 m/s found nothing at 150 kN (a window V no
    longer allows: at most 1e4 m/s); the log-spaced scan gives the same points for any
    window up to the limit, also one that starts at the smallest V allowed."""
    runs = [linear_hopf_points(thota, gear, 150e3, lo, hi)
            for lo, hi in ((0.5, 300.0), (0.5, 1e3), (0.5, 1e4), (0.1, 1e4))]
    ref = runs[0]
    assert [h.V for h in ref] == pytest.approx([5.6117557, 93.4029151], abs=1e-6)
    for run in runs[1:]:
        assert [(h.mode, h.crossing) for h in run] == [(h.mode, h.crossing) for h in ref]
        assert [h.V for h in run] == pytest.approx([h.V for h in ref], abs=1e-8)


def test_a_pair_of_crossings_between_two_samples_is_found(thota, gear):
    """At 70 kN the torsional isola spans about 12.2–35.9 m/s; one sample per decade puts
    both crossings between the samples at 10 and 100 m/s, with no sign change at any sample:
    the extremum refinement finds the interior maximum above zero and then both crossings."""
    samples = [0.5, 1.0, 10.0, 100.0, 300.0]
    rates = [mode_eigenvalue(thota, thota.param_vector(gear, v, 70e3), "torsional").real
             for v in samples]
    assert max(rates) < 0  # nothing to see at the samples themselves
    coarse = linear_hopf_points(thota, gear, 70e3, 0.5, 300.0, per_decade=1)
    fine = linear_hopf_points(thota, gear, 70e3, 0.5, 300.0)
    assert len(fine) == 2 and 10.0 < fine[0].V < fine[1].V < 100.0
    assert [h.V for h in coarse] == pytest.approx([h.V for h in fine], abs=1e-8)
    assert [(h.mode, h.crossing) for h in coarse] == [("torsional", 1), ("torsional", -1)]


@pytest.fixture(scope="module")
def top_map(thota, gear):
    """The stability map around the top of Ht (0.5 m/s × 2.5 kN cells)."""
    return stability_map(thota, gear, np.linspace(2.0, 40.0, 77),
                         np.linspace(450e3, 600e3, 61))


def test_the_map_draws_the_top_of_the_isola_in_one_mode(thota, gear, top_map):
    ds = top_map
    V = ds["V"].values
    tors = ds["torsional_real"].values
    # at 540 kN the torsional growth rate changes sign at both Hopf points of Ht, each a
    # continuous crossing: the linear interpolation of the zero lies within 0.05 m/s
    row = int(np.argmin(np.abs(ds["Fz"].values - 540e3)))
    r = tors[row]
    edges = np.nonzero((r[:-1] > 0) != (r[1:] > 0))[0]
    zeros = V[edges] - r[edges] * (V[edges + 1] - V[edges]) / (r[edges + 1] - r[edges])
    assert zeros == pytest.approx([5.2309810, 9.6086703], abs=0.05)
    assert (ds["lateral_real"].values[row] > 0).all()  # lateral unstable all along
    # each column through the top crosses zero once, where Ht is, and nowhere else
    for v in (5.5, 6.5, 7.5, 8.5):
        col = tors[:, int(np.argmin(np.abs(V - v)))]
        assert np.count_nonzero((col[:-1] > 0) != (col[1:] > 0)) == 1, v
    # off the cut, each name stays on the nearer eigenvalue from point to point (the old
    # naming jumped at 18 edges of this window); the one exception is the cell holding the
    # exceptional point near (30 m/s, 494 kN), where the two eigenvalues nearly coincide
    lt = tors + 2j * np.pi * ds["torsional_frequency"].values
    ll = ds["lateral_real"].values + 2j * np.pi * ds["lateral_frequency"].values
    cut = ds["naming_cut"].values
    bad = []
    for axis in (0, 1):
        a = tuple(slice(None, -1) if k == axis else slice(None) for k in (0, 1))
        b = tuple(slice(1, None) if k == axis else slice(None) for k in (0, 1))
        jump = np.abs(lt[b] - lt[a]) > np.abs(ll[b] - lt[a])
        i, j = np.nonzero(jump & ~cut[a] & ~cut[b])
        bad += [(V[jj], ds["Fz"].values[ii]) for ii, jj in zip(i, j, strict=True)]
    eps = json.loads(ds.attrs["exceptional_points"])
    assert sorted((round(e["V_m_s"], 4), round(e["Fz_N"] / 1e3, 3)) for e in eps) == [
        (7.3102, 542.301), (29.9732, 493.763)]
    assert all(min(np.hypot(v - e["V_m_s"], (f - e["Fz_N"]) / 1e3) for e in eps) < 2.0
               for v, f in bad), bad
    assert ds.attrs["naming_residues"] == 2 and ds.attrs["naming_unresolved_points"] == 0


def test_the_naming_cut_joins_the_exceptional_points_where_both_modes_grow(top_map):
    """Round an exceptional point the two eigenvalues exchange, so the names must pass from
    one to the other somewhere: only across the cut, where both modes grow (no zero level
    of a growth rate is made or broken there)."""
    ds = top_map
    cut = ds["naming_cut"].values
    assert cut.any()
    assert (ds["torsional_real"].values[cut] > 0).all()
    assert (ds["lateral_real"].values[cut] > 0).all()
    i, j = np.nonzero(cut)
    V, Fz = ds["V"].values[j], ds["Fz"].values[i]
    assert 7.0 <= V.min() and V.max() <= 30.5 and 490e3 <= Fz.min() and Fz.max() <= 543e3


def test_a_window_without_unambiguous_points_takes_its_names_from_below(thota, gear,
                                                                        top_map):
    """Above 450 kN (V < 40 m/s) no point names the modes unambiguously; the names come
    from the grid extended down to Fz = 0, and agree with a map of the whole window."""
    whole = stability_map(thota, gear, np.linspace(2.0, 40.0, 77),
                          np.concatenate([np.linspace(10e3, 440e3, 44), top_map["Fz"]]))
    part = whole.sel(Fz=top_map["Fz"], method="nearest")
    assert np.allclose(part["Fz"], top_map["Fz"], rtol=1e-12)
    far = ~(top_map["naming_cut"].values | part["naming_cut"].values)
    for g in ("torsional", "lateral"):
        np.testing.assert_allclose(part[f"{g}_real"].values[far],
                                   top_map[f"{g}_real"].values[far], rtol=1e-9, atol=1e-9)


def test_hopf_mode_says_when_no_point_of_the_curve_was_reached(thota, gear):
    """Without room to follow Ht to a point of unambiguous naming, the second Hopf point of
    540 kN is named by its own energy shares — lateral — and flagged as not certain."""
    from shimmylab.analyses.stability import hopf_mode

    h = linear_hopf_points(thota, gear, 540e3)[1]
    p = thota.param_vector(gear, h.V, 540e3)
    assert hopf_mode(thota, p, h.omega) == ("torsional", True)
    assert hopf_mode(thota, p, h.omega, max_steps=0) == ("lateral", False)


def test_the_map_does_not_depend_on_the_order_of_its_axes(thota, gear):
    """Names are tracked between neighbours, so the grid is sorted first: a map given its
    axes reversed is the same map, reversed."""
    V, Fz = np.linspace(2.0, 40.0, 20), np.linspace(450e3, 600e3, 16)
    ahead = stability_map(thota, gear, V, Fz)
    back = stability_map(thota, gear, V[::-1], Fz[::-1])
    for name in ("torsional_real", "lateral_frequency", "naming_cut"):
        np.testing.assert_array_equal(back[name].values[::-1, ::-1], ahead[name].values)
    assert back.attrs["naming_unresolved_points"] == 0
    assert back.attrs["exceptional_points"] == ahead.attrs["exceptional_points"]
