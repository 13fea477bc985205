"""Stress analysis at an operating point: periodic route against rainflow, and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shimmylab.analyses.stress import shimmy_stress
from shimmylab.errors import InputError


@pytest.fixture(scope="module")
def at_40_150():
    return shimmy_stress(40.0, 150e3)


def test_torsional_shimmy_loads_and_life(at_40_150):
    r = at_40_150
    assert r.motion == "torsional shimmy"
    assert r.frequency_Hz == pytest.approx(10.58, abs=0.02)
    assert r.loads["M_t"]["amplitude"] == pytest.approx(51.4e3, rel=0.01)  # ≈ kψ ψ_amp
    assert r.loads["N_axial"]["mean"] == pytest.approx(150e3 * np.cos(0.1571), rel=1e-9)
    assert r.damage_per_s > 0 and r.seconds_to_failure == pytest.approx(
        1.0 / (3.0 * r.damage_per_s))


def test_periodic_route_agrees_with_rainflow_over_a_long_history(at_40_150, thota, gear):
    """SWT critical plane: f · Σ n/N over one period of the orbit against rainflow + Miner
    over 60 s of the simulated settled shimmy, on the same fibre angle and plane: within 2 %.
    Over all angles and planes the long history finds the same critical angle and plane,
    and one cycle per period of σ_n there (f / N of its amplitude and mean, no counting)
    gives the same rate."""
    from shimmylab.analyses.simulation import simulate
    from shimmylab.structures import default_section, internal_loads, stresses
    from shimmylab.structures.fatigue import damage_rate, damage_rate_harmonic
    from shimmylab.structures.sections import plane_angles, plane_normal_stress

    r = at_40_150
    section = default_section()
    traj = simulate(40.0, 150e3, x0={"delta": 1e-3}, t_end=100.0, dt_out=2e-4)
    keep = traj.t >= 40.0
    loads = internal_loads(thota, (traj.t[keep] - 40.0, traj.x[keep], traj.p),
                           r_link_m=0.15)
    s = stresses(section, loads.N_axial, loads.M_x, loads.M_t, 16, kind="fatigue")
    beta = plane_angles()
    k = int(np.argmin(np.abs(s.theta - r.fatigue_angle_rad)))
    j = int(np.argmin(np.abs(beta - r.fatigue_plane_rad)))
    sigma_f, b = section.material.require_fatigue()
    sn = plane_normal_stress(s, beta)
    rate = damage_rate(sn[:, k, j], 60.0, sigma_f, b, "swt", None, section.material.sigma_u_Pa)
    assert rate == pytest.approx(r.damage_per_s, rel=0.02)
    hi, lo = sn.max(axis=0), sn.min(axis=0)
    f = r.frequency_Hz
    harmonic = np.array([[damage_rate_harmonic((hi[a, p] - lo[a, p]) / 2,
                                               (hi[a, p] + lo[a, p]) / 2, f, sigma_f, b)
                          for p in range(beta.size)] for a in range(s.theta.size)])
    assert np.unravel_index(int(np.argmax(harmonic)), harmonic.shape) == (k, j)
    assert harmonic[k, j] == pytest.approx(r.damage_per_s, rel=0.02)


def test_critical_plane_at_40_m_s_150_kN(at_40_150):
    """The SWT critical plane of the torsional shimmy: at θc = 180° (bending compression
    adds to the axial one) the plane β = 135° carries the torsional shear as normal stress,
    amplitude 99.4 MPa on a mean of −9.7 MPa (≈ σ/2 of the compressive σ), so
    σ_ar = √(σ_max σ_a) = √(89.7 × 99.4) MPa = 94.4 MPa and, with AISI 4340 (σ'_f 1758 MPa,
    b −0.0977), f / N = 10.58 / (½ (94.4/1758)^(1/−0.0977)) = 2.13e-12 per s.  The
    rainflow check above confirms this rate to 2 %.  (The signed von Mises stress used
    before counted a spurious range of 315 MPa where σ just touched zero: 3.74e-10 per s.)"""
    r = at_40_150
    assert np.degrees(r.fatigue_angle_rad) == pytest.approx(180.0)
    assert np.degrees(r.fatigue_plane_rad) == pytest.approx(135.0)
    sar = np.sqrt((99.40e6 - 9.685e6) * 99.40e6)
    by_hand = r.frequency_Hz / (0.5 * (sar / 1758e6) ** (1 / -0.0977))
    assert r.damage_per_s == pytest.approx(by_hand, rel=2e-3)
    assert r.damage_per_s == pytest.approx(2.127e-12, rel=0.01)


def test_straight_rolling_carries_no_fatigue():
    r = shimmy_stress(100.0, 150e3)
    assert r.motion == "straight rolling"
    assert r.damage_per_s == 0.0 and r.seconds_to_failure == float("inf")


def test_material_without_fatigue_constants_is_one_clear_error():
    from dataclasses import replace

    from shimmylab.structures import default_section, material

    section = replace(default_section(), material=material("300M"))
    with pytest.raises(InputError) as info:
        shimmy_stress(40.0, 150e3, section=section)
    assert "300M" in str(info.value) and len(str(info.value).splitlines()) == 1


def test_stress_cli_json(capsys):
    from shimmylab.cli import main

    code = main(["stress", "--V", "40", "--Fz", "150kN", "--limit-axial", "400kN",
                 "--limit-bending", "80kN*m", "--limit-torsion", "40kN*m", "--json"])
    out = capsys.readouterr()
    assert code == 0
    data = json.loads(out.out)
    assert data["V_m_s"] == 40.0 and data["Fz_N"] == 150e3
    assert data["loads"]["M_t"]["amplitude_N_m"] == pytest.approx(51.4e3, rel=0.01)
    assert data["loads"]["F_link"]["peak_N"] > 0
    assert data["material"] == "AISI 4340" and "Dowling" in data["material_source"]
    for key in ("von_mises_max_Pa", "critical_angle_rad", "damage_per_s",
                "safe_life_s", "fatigue_angle_rad", "fatigue_plane_rad"):
        assert key in data
    # the torsional shimmy peak exceeds the 40 kN m limit: flagged, with a warning
    assert data["margins"]["exceeds_limit"]["M_t"] and data["warnings"]


def test_stress_cli_bad_limits(capsys):
    from shimmylab.cli import main

    code = main(["stress", "--limit-axial", "400kN"])
    err = capsys.readouterr().err
    assert code == 2 and "limit" in err and len(err.strip().splitlines()) == 1


def test_stress_map_follows_both_attractors(at_40_150):
    """A coarse map: at (40 m/s, 150 kN) the torsional sweep carries the moment of the
    orbit found by shooting (to 2 %); both kinds of shimmy coexist at 430 kN (bistable);
    straight rolling at 30 kN; lateral shimmy well above Hl and right of the isola."""
    from shimmylab.analyses.stress_map import stress_map

    ds = stress_map(V=(20.0, 180.0, 9), Fz=(30e3, 430e3, 21), workers=2)
    j40, j150 = int(np.argmin(np.abs(ds.V.values - 40))), int(np.argmin(np.abs(ds.Fz.values
                                                                               - 150e3)))
    assert ds.V.values[j40] == 40.0 and ds.Fz.values[j150] == 150e3
    assert ds["motion"].values[0, j150, j40] == 1
    assert ds["M_t_amplitude_Nm"].values[0, j150, j40] == pytest.approx(
        at_40_150.loads["M_t"]["amplitude"], rel=0.02)
    assert ds["damage_per_s"].values[0, j150, j40] == pytest.approx(at_40_150.damage_per_s,
                                                                    rel=0.1)
    assert not ds["motion"].values[:, 0, :].any()  # 30 kN: straight rolling everywhere
    assert ds["bistable"].values[-1].any()  # 430 kN
    assert ds["motion"].values[1, -1, -1] == 2  # (180 m/s, 430 kN): lateral shimmy


def test_stress_map_cli(capsys, tmp_path):
    from shimmylab.cli import main

    code = main(["stress-map", "--V", "20:180:5", "--Fz", "100kN:400kN:4", "--no-curves",
                 "--limit-axial", "400kN", "--limit-bending", "80kN*m", "--limit-torsion",
                 "60kN*m",
                 "--out", str(tmp_path / "m.nc"), "--plot", str(tmp_path / "m.png"),
                 "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["torsional_shimmy"]["points"] > 0
    assert np.isfinite(data["torsional_shimmy"]["smallest_MS_yield"])
    assert (tmp_path / "m.nc").stat().st_size > 0 and (tmp_path / "m.png").stat().st_size > 0
