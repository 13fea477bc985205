"""The command line: JSON contracts, files written, and one-line errors with exit code 2."""

from __future__ import annotations

import json

import pytest

from shimmylab.cli import main


def run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_json(capsys, tmp_path):
    code, out, _ = run(capsys, "simulate", "--V", "40", "--Fz", "150kN", "--t-end", "20",
                       "--json", "--out", str(tmp_path / "ts.nc"), "--plot",
                       str(tmp_path / "ts.png"))
    assert code == 0
    data = json.loads(out)
    assert data["V_m_s"] == 40.0 and data["Fz_N"] == 150e3
    assert data["motion"] == "torsional shimmy"
    assert data["frequency_Hz"]["psi"] == pytest.approx(10.6, abs=0.3)
    assert (tmp_path / "ts.nc").stat().st_size > 0 and (tmp_path / "ts.png").stat().st_size > 0


def test_simulate_with_units_and_initial_state(capsys, tmp_path):
    code, out, _ = run(capsys, "simulate", "--V", "144 km/h", "--Fz", "150 kN", "--x0",
                       "psi=0.5deg,delta=1e-4", "--t-end", "2s", "--json",
                       "--out", str(tmp_path / "ts.csv"))
    assert code == 0
    assert json.loads(out)["V_m_s"] == pytest.approx(40.0)
    assert (tmp_path / "ts.csv").read_text().startswith("t [s]")


def test_stability_json(capsys):
    code, out, _ = run(capsys, "stability", "--V", "40", "--Fz", "150kN", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["straight_rolling_stable"] is False
    modes = {m["mode"]: m for m in data["modes"]}
    assert modes["torsional"]["frequency_Hz"] == pytest.approx(11.28, abs=0.05)
    assert modes["torsional"]["eigenvalue_real_1_s"] > 0
    assert set(modes["lateral"]) >= {"eigenvalue_real_1_s", "eigenvalue_imag_rad_s",
                                     "frequency_Hz", "damping_ratio", "stable", "participation"}


def test_hopf_json(capsys):
    code, out, _ = run(capsys, "hopf", "--Fz", "150kN", "--V", "0.5:300", "--json")
    assert code == 0
    points = json.loads(out)["hopf_points"]
    assert [p["mode"] for p in points] == ["torsional", "torsional"]
    assert points[1]["V_m_s"] == pytest.approx(93.3, abs=0.5)
    assert set(points[0]) == {"V_m_s", "Fz_N", "frequency_Hz", "omega_rad_s", "mode",
                              "crossing"}


def test_stability_map_files(capsys, tmp_path):
    import xarray as xr

    code, out, _ = run(capsys, "stability-map", "--V", "1:250:40", "--Fz", "10kN:700kN:30",
                       "--out", str(tmp_path / "map.nc"), "--plot", str(tmp_path / "map.png"),
                       "--json")
    assert code == 0
    assert json.loads(out)["n_V"] == 40
    with xr.open_dataset(tmp_path / "map.nc") as ds:
        assert ds["max_real"].shape == (30, 40)


def test_gear_file(capsys, tmp_path):
    gear = tmp_path / "gear.toml"
    gear.write_text('name = "stiffer"\n[gear]\nc_psi = "600 N m s/rad"\n')
    code, out, _ = run(capsys, "stability", "--V", "40", "--Fz", "150kN", "--gear", str(gear),
                       "--json")
    assert code == 0
    default = json.loads(run(capsys, "stability", "--V", "40", "--Fz", "150kN", "--json")[1])
    tors = [m for m in json.loads(out)["modes"] if m["mode"] == "torsional"][0]
    tors0 = [m for m in default["modes"] if m["mode"] == "torsional"][0]
    assert tors["damping_ratio"] > tors0["damping_ratio"]


@pytest.mark.parametrize(("args", "needle"), [
    (("simulate", "--V", "0", "--Fz", "150kN"), "V = 0"),
    (("simulate", "--V", "40", "--Fz", "150 kg"), "Fz"),
    (("simulate", "--V", "40", "--Fz", "-5kN"), "Fz"),
    (("simulate", "--V", "nan", "--Fz", "150kN"), "V"),
    (("simulate", "--V", "40", "--Fz", "150kN", "--x0", "omega=1"), "x0"),
    (("simulate", "--V", "40", "--Fz", "150kN", "--out", "ts.xlsx"), "--out"),
    (("stability-map", "--V", "1:250:x"), "V"),
    (("stability-map", "--V", "250:1"), "V"),
    (("hopf", "--Fz", "150kN", "--V", "0:300"), "V"),
    (("stability", "--V", "40", "--Fz", "150kN", "--gear", "missing.toml"), "gear"),
    (("stability", "--V", "40", "--Fz", "150kN", "--model", "oleo"), "model"),
    (("simulate", "--Fz", "150kN"), "--V"),
    (("frobnicate",), "frobnicate"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, args, needle):
    code, out, err = run(capsys, *args)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and needle in lines[0]
    assert "Traceback" not in err


def test_bad_gear_file_key(capsys, tmp_path):
    gear = tmp_path / "gear.toml"
    gear.write_text("[gear]\nk_oleo = 1.0\n")
    code, _, err = run(capsys, "stability", "--V", "40", "--Fz", "150kN", "--gear", str(gear))
    assert code == 2 and "k_oleo" in err and len(err.strip().splitlines()) == 1


def test_help_on_every_command(capsys):
    for cmd in ("simulate", "stability", "stability-map", "hopf", "demo"):
        code, out, _ = run(capsys, cmd, "--help")
        assert code == 0 and "--help" in out
