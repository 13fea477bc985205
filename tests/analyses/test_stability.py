"""Linear stability of straight rolling against the paper's numbers (Thota et al. 2009)."""

from __future__ import annotations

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
