"""The shimmy-damper study: the stabilising range of cψ is exact at its ends, and where no
damping stabilises the envelope the unstable mode and region are those of the grid."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shimmylab.analyses.damper import damper_study, envelope_max_real
from shimmylab.analyses.stability import modes

FINE = 201


@pytest.fixture(scope="module")
def window(thota, gear):
    """V 5–150 m/s, Fz 30–180 kN: the torsional mode needs damping, the lateral mode (high
    Fz, low V) is destabilised by too much of it."""
    return damper_study(thota, gear, (5.0, 150.0), (30e3, 180e3), (0.0, 6000.0))


@pytest.fixture(scope="module")
def hopeless(thota, gear):
    """The issue's example V 5–150 m/s, Fz 30–700 kN: no cψ up to 6000 N m s/rad helps."""
    return damper_study(thota, gear, (5.0, 150.0), (30e3, 700e3))


def fine_grid(study):
    return (np.linspace(*study.V_range, FINE), np.linspace(*study.Fz_range, FINE))


def largest(thota, gear, study, c, point):
    """Largest real part over the fine grid and at the point (V, Fz) at damping c."""
    V, Fz = fine_grid(study)
    grid = envelope_max_real(thota, gear, c, V, Fz)
    at = float(modes(thota, thota.param_vector(gear, point.V, point.Fz, c_psi=c)).max_real)
    return grid, at


def test_window_has_a_minimum_and_a_maximum(thota, gear, window):
    assert window.c_min is not None and window.c_max is not None
    assert 700 < window.c_min < 900 and 2400 < window.c_max < 2700
    assert window.min_point.mode == "torsional" and window.max_point.mode == "lateral"
    assert len(window.intervals) == 1


@pytest.mark.parametrize("end", ["min", "max"])
def test_ends_are_exact(thota, gear, window, end):
    c = window.c_min if end == "min" else window.c_max
    point = window.min_point if end == "min" else window.max_point
    grid, at = largest(thota, gear, window, c, point)
    assert grid <= 1e-6
    assert abs(at) <= 1e-6
    outside = 0.95 * c if end == "min" else 1.05 * c
    grid_out, at_out = largest(thota, gear, window, outside, point)
    assert max(grid_out, at_out) > 0
    assert grid_out > 0  # the fine grid alone sees the instability


def test_inside_the_range_is_stable(thota, gear, window):
    V, Fz = fine_grid(window)
    cs = np.linspace(window.c_min, window.c_max, 5)[1:-1]
    assert np.all(envelope_max_real(thota, gear, cs, V, Fz) < 0)


def test_hopeless_envelope_names_the_lateral_mode(thota, gear, hopeless):
    assert hopeless.intervals == [] and hopeless.c_min is None and hopeless.c_max is None
    assert [u.mode for u in hopeless.unstable] == ["lateral"]
    region = hopeless.unstable[0]
    # the region against the grid at that damping
    V, Fz = fine_grid(hopeless)
    p = thota.param_vector(gear, V[None, :], Fz[:, None], c_psi=region.c_psi)
    lat = modes(thota, p).of("lateral").real >= 0
    iz, iv = np.nonzero(lat)
    assert region.Fz_range == (Fz[iz.min()], Fz[iz.max()])
    assert region.V_range == (V[iv.min()], V[iv.max()])
    assert region.share == pytest.approx(lat.mean())
    assert 150e3 < region.Fz_range[0] < 200e3 and region.Fz_range[1] == 700e3
    text = region.describe(hopeless.c_range, hopeless.Fz_range)
    assert text.startswith("lateral mode unstable for every c_psi in [0, 6000]")
    assert "Fz above" in text
    # every damping of the range leaves the lateral mode unstable somewhere
    cs = np.linspace(*hopeless.c_range, 13)
    lateral = envelope_max_real(thota, gear, cs, V[::4], Fz[::4], by_mode=True)["lateral"]
    assert np.all(lateral > 0)
    # and the torsional mode is stabilised by then
    assert region.c_psi == pytest.approx(6000.0)


def test_result_is_json_and_plots(window, hopeless, tmp_path):
    from shimmylab import plot as plots
    from shimmylab.plot.damper import damper_study as figure

    for study in (window, hopeless):
        data = json.loads(json.dumps(study.as_dict(), default=lambda o: o.tolist()))
        assert data["c_psi_range_N_m_s_rad"] == list(study.c_range)
        assert data["hopf_boundaries"]
    data = window.as_dict()
    assert data["min_critical"]["mode"] == "torsional"
    assert data["c_psi_max_N_m_s_rad"] == window.c_max
    out = plots.save(figure(window), tmp_path / "damper.png")
    assert out.stat().st_size > 0
    plots.save(figure(hopeless), tmp_path / "hopeless.png")


def test_cli_prints_the_study(capsys, monkeypatch, window):
    import shimmylab.analyses.damper as damper
    from shimmylab.cli import main

    monkeypatch.setattr(damper, "damper_study", lambda *a, **k: window)
    assert main(["damper", "--V", "5:150", "--Fz", "30kN:180kN", "--c-psi", "0:6000",
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["c_psi_min_N_m_s_rad"] == pytest.approx(window.c_min)
    assert main(["damper", "--Fz", "30kN:180kN"]) == 0
    assert "c_min = " in capsys.readouterr().out


@pytest.mark.parametrize("args", [["--V", "150:5"], ["--V", "0:150"], ["--Fz", "-1kN:100kN"],
                                  ["--c-psi", "-5:100"], ["--c-psi", "100"],
                                  ["--V", "5:150:20"], ["--plot", "x.txt"]])
def test_cli_bad_input(capsys, args):
    from shimmylab.cli import main

    assert main(["damper", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
