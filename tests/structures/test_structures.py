"""Structural post-processing: materials, tube sections, stresses, loads, margins, gear files."""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from shimmylab.errors import InputError
from shimmylab.io.gearfile import load_gear, load_structure
from shimmylab.model.params import preset
from shimmylab.structures import (
    Material,
    TubeSection,
    default_section,
    internal_loads,
    margins,
    material,
    materials,
    stresses,
)
from shimmylab.structures.sections import DEFAULT_N_PLANES, plane_angles, plane_normal_stress

STEEL = material("AISI 4340")


def _tube(**kw: object) -> TubeSection:
    args: dict[str, object] = {"name": "test", "D_m": 0.1, "t_m": 0.01, "material": STEEL}
    args.update(kw)
    return TubeSection(**args)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- sections
def test_tube_properties_by_hand():
    # D = 100 mm, t = 10 mm, d = 80 mm
    # A = π/4 (0.1² − 0.08²) = π/4 × 0.0036       = 2.827433e-3 m²
    # I = π/64 (0.1⁴ − 0.08⁴) = π/64 × 5.904e-5   = 2.898119e-6 m⁴
    # J = 2 I                                     = 5.796238e-6 m⁴
    s = _tube()
    assert s.d_m == pytest.approx(0.08)
    assert s.A == pytest.approx(2.827433e-3, rel=1e-6)
    assert s.I == pytest.approx(2.898119e-6, rel=1e-6)
    assert s.J == pytest.approx(5.796238e-6, rel=1e-6)
    assert s.Kf_effective == 1.0
    assert _tube(Kt=2.0).Kf_effective == 2.0
    assert _tube(Kt=2.0, Kf=1.6).Kf_effective == 1.6


@pytest.mark.parametrize("kw, key", [({"t_m": 0.05}, "t"), ({"t_m": 0.06}, "t"),
                                     ({"t_m": 0.0}, "t"), ({"D_m": -0.1}, "D"),
                                     ({"D_m": math.nan}, "D"), ({"Kt": 0.9}, "Kt"),
                                     ({"Kf": 0.5}, "Kf"), ({"material": "AISI 4340"},
                                                           "material")])
def test_tube_rejects_bad_geometry(kw, key):
    with pytest.raises(InputError) as info:
        _tube(**kw)
    assert info.value.parameter == f"test: {key}"
    assert "\n" not in str(info.value)


def test_pure_bending_max_at_zero_angle():
    # σ_max = M D / (2 I) = 1e4 × 0.1 / (2 × 2.898119e-6) = 172.5257 MPa at θc = 0
    res = stresses(_tube(), 0.0, 1e4, 0.0)
    assert res.von_mises_max == pytest.approx(172.5257e6, rel=1e-6)
    assert res.theta_crit == 0.0
    assert res.sigma[0, 0] == pytest.approx(172.5257e6, rel=1e-6)
    assert res.sigma[0, 8] == pytest.approx(-172.5257e6, rel=1e-6)  # θc = π
    assert res.sigma[0, 4] == pytest.approx(0.0, abs=1e-3)  # θc = π/2: neutral axis
    assert res.sigma.shape == (1, 16) and res.tau.shape == (1,)


def test_pure_torsion():
    # τ = M_t D / (2 J) = 5e3 × 0.1 / (2 × 5.796238e-6) = 43.13142 MPa; von Mises √3 τ
    res = stresses(_tube(), 0.0, 0.0, 5e3)
    assert res.tau[0] == pytest.approx(43.13142e6, rel=1e-6)
    assert res.von_mises_max == pytest.approx(math.sqrt(3) * 43.13142e6, rel=1e-6)
    # normal stress on the planes β: σ_n = τ sin 2β, +τ at 45°, −τ at 135°, 0 at 0° and 90°
    beta = plane_angles()
    sn = plane_normal_stress(res, beta)
    assert sn.shape == (1, 16, 36)
    np.testing.assert_allclose(sn[0, 3], 43.13142e6 * np.sin(2 * beta), rtol=1e-6, atol=1e-3)
    assert sn[0, 3, 9] == pytest.approx(43.13142e6, rel=1e-6)  # β = 45°
    assert sn[0, 3, 27] == pytest.approx(-43.13142e6, rel=1e-6)  # β = 135°


def test_combined_von_mises_by_hand():
    # N = 100 kN compression: −N/A = −1e5 / 2.827433e-3 = −35.36777 MPa
    # at θc = π: σ = −35.36777 − 172.5257 = −207.8934 MPa; τ = 43.13142 MPa
    # von Mises = √(207.8934² + 3 × 43.13142²) = 220.9087 MPa
    res = stresses(_tube(), 1e5, 1e4, 5e3)
    assert res.theta_crit == pytest.approx(math.pi)
    assert res.von_mises_max == pytest.approx(220.9087e6, rel=1e-6)
    # on the plane β = 30° there: σ cos²30° + τ sin 60° = −207.8934 × 0.75 + 43.13142 × 0.8660254
    # = −155.9201 + 37.35290 = −118.5672 MPa; β = 0 is σ itself
    sn = plane_normal_stress(res, [0.0, math.radians(30.0)])
    assert sn[0, 8, 0] == res.sigma[0, 8]
    assert sn[0, 8, 1] == pytest.approx(-118.5672e6, rel=1e-6)
    assert res.sigma[0, 0] == pytest.approx(-35.36777e6 + 172.5257e6, rel=1e-6)


def test_stress_factors_and_time_arrays():
    s = _tube(Kt=2.0, Kf=1.5)
    Mx = np.array([0.0, 1e4, -2e4, 5e3])
    static = stresses(s, 1e5, Mx, 0.0)
    fatigue = stresses(s, 1e5, Mx, 0.0, kind="fatigue")
    plain = stresses(_tube(), 1e5, Mx, 0.0)
    assert static.sigma.shape == (4, 16)
    np.testing.assert_allclose(static.sigma, 2.0 * plain.sigma)
    np.testing.assert_allclose(fatigue.sigma, 1.5 * plain.sigma)
    # M_x = −20 kN m with compression: worst at θc = 0, σ = 2 (−35.37 − 345.05) MPa
    assert static.i_crit == 2 and static.theta_crit == 0.0
    with pytest.raises(InputError):
        stresses(s, 0.0, Mx, np.zeros(3))
    with pytest.raises(InputError):
        stresses(s, 0.0, Mx, 0.0, kind="ultimate")
    with pytest.raises(InputError):
        stresses(s, 0.0, Mx, 0.0, n_angles=0)


def test_plane_angles_and_bad_plane_input():
    beta = plane_angles()
    assert beta.size == DEFAULT_N_PLANES == 36
    np.testing.assert_allclose(np.degrees(beta), 5.0 * np.arange(36))  # 0°, 5°, …, 175°
    assert plane_angles(4).tolist() == pytest.approx([0.0, math.pi / 4, math.pi / 2,
                                                      3 * math.pi / 4])
    res = stresses(_tube(), 1e5, np.array([0.0, 1e4]), 5e3)
    assert plane_normal_stress(res).shape == (2, 16, 36)
    assert plane_normal_stress(res, 0.3).shape == (2, 16, 1)
    for bad in (0, -3, 2.5, True):
        with pytest.raises(InputError) as info:
            plane_angles(bad)  # type: ignore[arg-type]
        assert info.value.parameter == "n_planes"
    for bad_beta in ([math.nan], [[0.0, 1.0]], []):
        with pytest.raises(InputError) as info:
            plane_normal_stress(res, bad_beta)
        assert info.value.parameter == "beta"
    with pytest.raises(InputError):
        plane_normal_stress(res.sigma, beta)  # type: ignore[arg-type]


def test_default_section_is_derived_from_k_delta():
    # I = kδ lg / (3E) = 6.1e6 × 2.5 / (3 × 200e9) = 2.541667e-5 m⁴; D 177.3 mm, t 15 mm
    g = preset("thota2009")
    s = default_section()
    target = g.k_delta * g.lg / (3 * s.material.E_Pa)
    assert target == pytest.approx(2.541667e-5, rel=1e-6)
    assert s.t_m == 0.015 and s.D_m == pytest.approx(0.1773)
    assert s.I == pytest.approx(target, rel=1e-3)  # D rounded to 0.1 mm: −0.07 %
    assert s.material.name == "AISI 4340"


# ----------------------------------------------------------------------------- materials
def test_materials_table_values_and_sources():
    table = materials()
    assert set(table) == {"AISI 4340", "Ti-6Al-4V", "300M"}
    dowling = "Dowling, Mechanical Behavior of Materials, 4th ed., Table 9.1"
    m = table["AISI 4340"]
    assert (m.E_Pa, m.sigma_y_Pa, m.sigma_u_Pa, m.sigma_f_Pa, m.b) == (
        200e9, 1103e6, 1172e6, 1758e6, -0.0977)
    assert m.source == dowling
    m = table["Ti-6Al-4V"]
    assert (m.E_Pa, m.sigma_y_Pa, m.sigma_u_Pa, m.sigma_f_Pa, m.b) == (
        114e9, 1185e6, 1233e6, 2030e6, -0.104)
    assert m.source.startswith(dowling) and "114 GPa" in m.source
    m = table["300M"]
    assert (m.E_Pa, m.sigma_y_Pa, m.sigma_u_Pa, m.sigma_f_Pa, m.b) == (
        200e9, 1517e6, 1862e6, None, None)
    assert "AMS 6417 minimum strengths" in m.source
    assert material("ti6al4v") is table["Ti-6Al-4V"]
    assert resources.files("shimmylab.structures").joinpath("materials.toml").is_file()
    with pytest.raises(InputError, match="known: AISI 4340, Ti-6Al-4V, 300M"):
        material("unobtainium")


def test_require_fatigue():
    assert material("AISI 4340").require_fatigue() == (1758e6, -0.0977)
    with pytest.raises(InputError) as info:
        material("300M").require_fatigue()
    text = str(info.value)
    assert "'300M'" in text and "sigma_f and b" in text and "\n" not in text
    partial = Material("x", 1e11, 1e8, 2e8, 3e8, None, "test")
    with pytest.raises(InputError, match="fatigue constant b;"):
        partial.require_fatigue()


# ----------------------------------------------------------------------------- margins
def test_margins_by_hand():
    # σ_vm at limit = 220.9087 MPa (combined case above), AISI 4340:
    # MS_y = 1103 / 220.9087 − 1 = 3.99302;  MS_u = 1172 / (1.5 × 220.9087) − 1 = 2.53689
    lim = {"N_axial": 1e5, "M_x": 1e4, "M_t": 5e3}
    m = margins(_tube(), lim, {"N_axial": 1e5, "M_x": 5e3, "M_t": 1e3})
    assert m.sigma_vm_limit_Pa == pytest.approx(220.9087e6, rel=1e-6)
    assert m.MS_yield == pytest.approx(1103 / 220.9087 - 1, rel=1e-6)
    assert m.MS_ultimate == pytest.approx(1172 / (1.5 * 220.9087) - 1, rel=1e-6)
    assert m.exceeds_limit == {"N_axial": False, "M_x": False, "M_t": False}
    assert m.warning == ""
    over = margins(_tube(Kt=2.0), lim, {"N_axial": 1e5, "M_x": 5e3, "M_t": -6e3})
    assert over.sigma_vm_limit_Pa == pytest.approx(2 * 220.9087e6, rel=1e-6)
    assert over.exceeds_limit["M_t"] and not over.exceeds_limit["M_x"]
    assert "M_t" in over.warning
    assert "fatigue figures are meaningless beyond limit load" in over.warning
    with pytest.raises(InputError, match="M_t"):
        margins(_tube(), {"N_axial": 1e5, "M_x": 1e4}, lim)
    with pytest.raises(InputError, match="unknown load component"):
        margins(_tube(), dict(lim, Fz=1.0), lim)


# ----------------------------------------------------------------------------- gear files
def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


GOOD = """
name = "with stations"
[gear]
c_psi = "350 N m s/rad"

[[station]]
name = "root"
D = "177.3 mm"
t = "15 mm"
material = "my steel"
Kt = 1.8
Kf = 1.6

[[station]]
name = "axle"
D = 0.09
t = "12 mm"
material = "300M"

[material."my steel"]
E = "205 GPa"
sigma_y = "1400 MPa"
sigma_u = "1600 MPa"
sigma_f = "2200 MPa"
b = -0.09
source = "supplier certificate 1234"
"""


def test_gear_file_stations_and_materials_round_trip(tmp_path: Path):
    path = _write(tmp_path / "g.toml", GOOD)
    gear = load_gear(path)
    assert gear.name == "with stations" and gear.c_psi == 350.0
    stations, mats = load_structure(path)
    assert [s.name for s in stations] == ["root", "axle"]
    root, axle = stations
    assert root.D_m == pytest.approx(0.1773) and root.t_m == pytest.approx(0.015)
    assert (root.Kt, root.Kf) == (1.8, 1.6)
    assert root.material == mats["my steel"]
    assert mats["my steel"] == Material("my steel", 205e9, 1400e6, 1600e6, 2200e6, -0.09,
                                        "supplier certificate 1234")
    assert axle.material is material("300M") and axle.Kt == 1.0 and axle.Kf is None
    assert axle.t_m == pytest.approx(0.012)


def test_gear_file_without_stations_gives_default(tmp_path: Path):
    stations, mats = load_structure(_write(tmp_path / "g.toml", "[gear]\ne = 0.1\n"))
    assert stations == [default_section()] and mats == {}


def test_user_material_may_supply_fatigue_for_300m(tmp_path: Path):
    text = ('[material.300M]\nE = "200 GPa"\nsigma_y = "1517 MPa"\nsigma_u = "1862 MPa"\n'
            'sigma_f = "2500 MPa"\nb = -0.1\nsource = "own tests"\n'
            '[[station]]\nname = "s"\nD = "100 mm"\nt = "10 mm"\nmaterial = "300M"\n')
    (st,), _ = load_structure(_write(tmp_path / "g.toml", text))
    assert st.material.require_fatigue() == (2500e6, -0.1)


BAD = [
    ('[[station]]\nname = "s"\nD = "100 mm"\nt = "50 mm"\nmaterial = "300M"\n',
     "[[station]] 's' t", "must be < D/2"),
    ('[[station]]\nname = "s"\nD = "100 kg"\nt = "5 mm"\nmaterial = "300M"\n',
     "[[station]] 's' D", "length"),
    ('[[station]]\nname = "s"\nD = "100 mm"\nt = "5 mm"\nmaterial = "steel"\n',
     "[[station]] 's' material", "unknown material"),
    ('[[station]]\nname = "s"\nD = "100 mm"\nt = "5 mm"\nmaterial = "300M"\nKt = 0.5\n',
     "[[station]] 's' Kt", "must be in [1, 10]"),
    ('[[station]]\nname = "s"\nD = "100 mm"\nt = "5 mm"\nmaterial = "300M"\nfoo = 1\n',
     "[[station]] 1 foo", "unknown key"),
    ('[[station]]\nname = "s"\nD = "100 mm"\nmaterial = "300M"\n',
     "[[station]] 1 t", "is required"),
    ('[[station]]\nname = "s"\nD = "1 m"\nt = "5 mm"\nmaterial = "300M"\n'
     '[[station]]\nname = "s"\nD = "1 m"\nt = "5 mm"\nmaterial = "300M"\n',
     "[[station]] 2 name", "duplicate"),
    ("station = 3\n", "station", "array of tables"),
    ('[material.x]\nE = "200 kg"\nsigma_y = "1 MPa"\nsigma_u = "2 MPa"\nsource = "s"\n',
     "[material.x] E", "expected a stress"),
    ('[material.x]\nE = "200 GPa"\nsigma_y = "1100 MPa"\nsigma_u = "1000 MPa"\nsource = "s"\n',
     "[material.x] sigma_u", ">= sigma_y"),
    ('[material.x]\nE = "200 GPa"\nsigma_y = "1000 MPa"\nsigma_u = "1100 MPa"\nb = 0.1\n'
     'source = "s"\n', "[material.x] b", "[-0.3, -0.02]"),
    ('[material.x]\nE = "200 GPa"\nsigma_y = "1 MPa"\nsigma_u = "2 MPa"\n',
     "[material.x] source", "is required"),
    ('[material.x]\nE = "200 GPa"\nsigma_y = "1 MPa"\nsigma_u = "2 MPa"\nsource = "s"\n'
     'nu = 0.3\n', "[material.x] nu", "unknown key"),
    ("material = 1\n", "material", "[material.NAME]"),
]


@pytest.mark.parametrize("text, key, allowed", BAD)
@pytest.mark.parametrize("loader", [load_gear, load_structure])
def test_gear_file_bad_structure_entries(tmp_path: Path, loader, text, key, allowed):
    path = _write(tmp_path / "bad.toml", text)
    with pytest.raises(InputError) as info:
        loader(path)
    msg = str(info.value)
    assert info.value.parameter == f"{path}: {key}", msg
    assert allowed in msg and "\n" not in msg


# ----------------------------------------------------------------------------- loads
@pytest.fixture(scope="module")
def shimmy40():
    from shimmylab.analyses.simulation import simulate

    return simulate(40.0, 150e3, t_end=20.0, x0={"delta": 1e-3})


def test_internal_loads_torsional_amplitude_at_40_m_s(shimmy40):
    from shimmylab.analyses.simulation import dominant_frequency

    traj = shimmy40
    assert traj.success
    model = traj.model
    loads = internal_loads(model, traj, r_link_m=0.2)
    win = traj.t >= 10.0
    psi = traj["psi"][win]
    psi_amp = 0.5 * (psi.max() - psi.min())
    f = dominant_frequency(traj.t[win], psi)
    Mt = loads.M_t[win]
    amp = 0.5 * (Mt.max() - Mt.min())
    k_psi, c_psi = (traj.p[model.param_index(k)] for k in ("k_psi", "c_psi"))
    # measured: ψ_amp = 7.74 deg, f = 10.58 Hz, amp(M_t) = 51.39 kN m, kψ ψ_amp = 51.32 kN m
    assert math.degrees(psi_amp) == pytest.approx(7.74, abs=0.05)
    assert f == pytest.approx(10.6, abs=0.1)
    assert abs(amp - k_psi * psi_amp) <= c_psi * 2 * math.pi * f * psi_amp
    assert amp == pytest.approx(51e3, rel=0.05)
    np.testing.assert_allclose(loads.F_link, loads.M_t / 0.2)
    phi = traj.p[model.param_index("phi")]
    np.testing.assert_allclose(loads.N_axial, 150e3 * math.cos(phi))
    np.testing.assert_array_equal(loads.M_x, traj["M_bending"])
    # with kλ = 0.002 the tyre side force is tiny: about 1e-3 Fz
    assert np.abs(loads.F_K_lambda[win]).max() < 2e-3 * 150e3
    summ = loads.summary()
    assert set(summ) == {"M_t", "M_x", "F_link", "F_K_lambda", "M_K_alpha", "N_axial"}
    assert summ["N_axial"]["amplitude"] == 0.0
    assert summ["M_t"]["peak"] == pytest.approx(np.abs(loads.M_t).max())


def test_internal_loads_from_orbit_arrays(shimmy40):
    traj = shimmy40
    sl = slice(15000, 15095)  # about one period (94.5 ms at 1 ms)
    from_arrays = internal_loads(traj.model, (traj.t[sl], traj.x[sl], traj.p), r_link_m="150 mm")
    np.testing.assert_allclose(from_arrays.M_t, traj["M_torsion"][sl], rtol=1e-12)
    np.testing.assert_allclose(from_arrays.M_K_alpha, traj["M_K_alpha"][sl], rtol=1e-12)
    assert from_arrays.r_link_m == pytest.approx(0.15)
    peaks = from_arrays.peaks()
    assert set(peaks) == {"N_axial", "M_x", "M_t"}


@pytest.mark.parametrize("r", [0.0, -0.1, math.inf, "2 kg", True])
def test_internal_loads_rejects_bad_r_link(shimmy40, r):
    with pytest.raises(InputError) as info:
        internal_loads(shimmy40.model, shimmy40, r_link_m=r)
    assert info.value.parameter == "r_link_m"


def test_internal_loads_rejects_bad_source(shimmy40):
    traj = shimmy40
    with pytest.raises(InputError, match="source x"):
        internal_loads(traj.model, (traj.t[:5], traj.x[:4], traj.p), r_link_m=0.2)
    with pytest.raises(InputError, match="source p"):
        internal_loads(traj.model, (traj.t[:5], traj.x[:5], traj.p[:3]), r_link_m=0.2)
    with pytest.raises(InputError, match="Trajectory"):
        internal_loads(traj.model, traj.x, r_link_m=0.2)
