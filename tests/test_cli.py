"""The command line: JSON contracts, files written, and one-line errors with exit code 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shimmylab.cli import main
from shimmylab.results import load_branches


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
                              "crossing", "mode_certain"}
    assert all(p["mode_certain"] is True for p in points)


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
    from shimmylab.cli import COMMANDS

    for cmd, _ in COMMANDS:
        code, out, _ = run(capsys, cmd, "--help")
        assert code == 0 and "--help" in out


def _wide_help(name: str | None) -> str:
    """The help of a command (None: the top level) on a terminal too wide to wrap it."""
    import typer

    from shimmylab.cli import app

    group = typer.main.get_command(app)
    root = group.context_class(group, info_name="shimmylab", terminal_width=10_000,
                               max_content_width=10_000)
    if name is None:
        return group.get_help(root)
    command = group.commands[name]  # type: ignore[attr-defined]
    return command.get_help(command.context_class(command, info_name=name, parent=root))


def test_help_is_sentences_not_lines_of_source():
    """On a wide terminal every paragraph and every option's help is one line: a line that
    goes on with a small letter was broken mid-sentence (a line break of the source)."""
    import re

    from shimmylab.cli import COMMANDS

    for name in [None, *(c for c, _ in COMMANDS)]:
        text = _wide_help(name)
        broken = [ln for ln in text.splitlines() if re.match(r"\s+[a-z(]", ln)
                  and not re.match(r"\s+[a-z][a-z-]*\s{2,}[A-Z]", ln)]  # not a command row
        assert not broken, (name, broken)
        assert "; ;" not in text and "( " not in text, name
    top = _wide_help(None)
    for topic in ("simulation", "linear stability", "continuation", "torus", "grazing",
                  "region maps", "fatigue", "scenarios", "sweeps", "reports", "figures"):
        assert topic in top, topic
    assert "[sweep]" not in _wide_help("sweep") and "fixed, grid, sample" in _wide_help("sweep")


def test_python_m_shimmylab_help_and_version():
    import subprocess
    import sys
    from importlib.metadata import version

    help_ = subprocess.run([sys.executable, "-m", "shimmylab", "--help"], capture_output=True,
                           text=True, timeout=120)
    assert help_.returncode == 0 and "Usage:" in help_.stdout and "simulate" in help_.stdout
    assert "--install-completion" in help_.stdout  # shell completion is on
    shown = subprocess.run([sys.executable, "-m", "shimmylab", "--version"],
                           capture_output=True, text=True, timeout=120)
    assert shown.returncode == 0 and shown.stdout.strip() == f"shimmylab {version('shimmylab')}"


@pytest.mark.parametrize(("args", "needle"), [
    (("simulate", "--V", "40", "--Fz", "150kN", "--t-end", "-1"), "--t-end = "),
    (("simulate", "--V", "40", "--Fz", "150kN", "--x0", "psi=abc"), "--x0 psi"),
    (("stability-map", "--plot", "map.txt"), "--plot = 'map.txt'"),
    (("sweep", "nothing.toml", "--out", "s.txt"), "SPEC"),
    (("report", "--envelope-V", "0:10"), "--envelope-V = "),
    (("basin", "--out", "b.txt"), "--out = 'b.txt'"),
])
def test_library_errors_are_printed_with_the_flag(capsys, args, needle):
    """The library names Python parameters (t_end, plot); the CLI prints the flag."""
    code, out, err = run(capsys, *args)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1, err
    assert needle in err, err


def test_continue_json_and_restart(capsys, tmp_path):
    out = tmp_path / "b150.nc"
    code, text, _ = run(capsys, "continue", "--Fz", "150kN", "--V", "0.5:180", "--json",
                        "--out", str(out), "--plot", str(tmp_path / "fig2a.png"))
    assert code == 0
    data = json.loads(text)
    hopf = [sp for sp in data["special_points"] if sp["type"] == "H"]
    assert [h["label"] for h in hopf] == ["Ht1", "Ht2"]
    assert hopf[1]["V_m_s"] == pytest.approx(93.3, abs=0.5)
    assert all(h["l1"] < 0 and h["criticality"] == "supercritical" for h in hopf)
    assert set(hopf[0]) >= {"type", "V_m_s", "Fz_N", "period_s", "frequency_Hz",
                            "stability_change", "l1"}
    assert data["branches"][1]["kind"] == "periodic"
    assert (tmp_path / "fig2a.png").stat().st_size > 0
    assert json.loads(out.with_suffix(".json").read_text()) == data["special_points"]
    from shimmylab.results import load_branches

    stored = load_branches(out)
    assert [b.kind for b in stored][:2] == ["equilibrium", "periodic"]
    # restart: the orbits from the stored Hopf point Ht2, in V towards smaller speeds
    code, text, _ = run(capsys, "continue", "--from", f"{out}:Ht2", "--V", "60:100",
                        "--Fz", "150kN", "--json")
    assert code == 0
    assert json.loads(text)["branches"][0]["kind"] == "periodic"


def test_continue_in_another_parameter(capsys):
    code, text, _ = run(capsys, "continue", "--param", "Fz", "--Fz", "10kN:700kN", "--V",
                        "60", "--json")
    assert code == 0
    hopf = [sp for sp in json.loads(text)["special_points"] if sp["type"] == "H"]
    assert hopf and all(h["V_m_s"] == 60.0 for h in hopf)


def test_continue_window_without_hopf_point_delivers_or_says_why(capsys):
    """In c_psi at (100 m/s, 150 kN), 200–220 N m s/rad holds no Hopf point (the torsional
    one is near 282) while straight rolling is unstable: the shimmy orbits through the
    window are delivered, their origin given, and every note is printed and in --json."""
    args = ("continue", "--param", "c_psi", "--range", "200:220", "--V", "100",
            "--Fz", "150kN")
    code, text, _ = run(capsys, *args, "--json")
    assert code == 0
    data = json.loads(text)
    assert not [sp for sp in data["special_points"] if sp["type"] == "H"]
    (orbits,) = [b for b in data["branches"] if b["kind"] == "periodic"]
    assert orbits["c_psi_range_N_m_s_rad"] == pytest.approx([200.0, 220.0], abs=1e-6)
    assert orbits["mode"] == "torsional"
    assert "born_outside" in orbits or "found_by" in orbits
    assert data["notes"] and all(isinstance(n, str) for n in data["notes"])
    code, text, _ = run(capsys, *args)
    flat = " ".join(text.split())
    for note in data["notes"] + orbits["notes"]:
        assert " ".join(note.split()) in flat


@pytest.mark.parametrize(("args", "needle"), [
    (("continue", "--V", "180:180"), "V"),
    (("continue", "--V", "40"), "--V"),
    (("continue", "--param", "k_oleo"), "--param"),
    (("continue", "--param", "c_psi"), "--range"),
    (("continue", "--from", "nothing.nc:Ht1"), "--from"),
    (("continue", "--Fz", "150kN", "--out", "b.txt"), "--out"),
])
def test_continue_bad_input(capsys, args, needle):
    code, out, err = run(capsys, *args)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and needle in err


def test_continue_from_a_label_that_is_not_there(capsys, tmp_path):
    from shimmylab.analyses.one_param import equilibrium_branch
    from shimmylab.results import save_branches

    path = save_branches(tmp_path / "eq.nc", [equilibrium_branch(Fz=150e3)])
    code, _, err = run(capsys, "continue", "--from", f"{path}:SL7")
    assert code == 2 and "SL7" in err and "Ht1" in err


def test_demo_writes_every_file(capsys, tmp_path):
    code, _, _ = run(capsys, "demo", "--out", str(tmp_path))
    assert code == 0
    for name in ("fig5a", "fig5b", "stability_map", "fig2a", "fig2b"):
        assert (tmp_path / f"{name}.nc").stat().st_size > 0
        assert (tmp_path / f"{name}.png").stat().st_size > 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["time_series"]["fig5a"]["motion"] == "torsional shimmy"
    assert summary["time_series"]["fig5b"]["motion"] == "lateral shimmy"
    assert len(summary["double_hopf_points"]) == 2
    labels = [sp["label"] for sp in summary["continuation"]["fig2b"]]
    assert labels == ["Ht1", "Ht2", "SL1", "Tt1", "SL2", "Tt2"]


def test_diagram_json(capsys, tmp_path, fig3_set):
    # takes the curves and region map stored in this run (conftest.fig3_set)
    code, text, _ = run(capsys, "diagram", "--json", "--regions", "--out",
                        str(tmp_path / "fig3.nc"), "--plot", str(tmp_path / "fig3.png"))
    assert code == 0
    data = json.loads(text)
    kinds = sorted(d["type"] for d in data["codimension_two_points"])
    assert kinds == ["DH", "DH", "HH", "HH"]
    hopf = {c["mode"]: c for c in data["curves"] if c["type"] == "hopf"}
    assert hopf["torsional"]["closed"] and not hopf["lateral"]["closed"]
    assert hopf["torsional"]["Fz_extent_N"][1] < 650e3
    assert {p["criticality"] for p in hopf["torsional"]["parts"]} == {"subcritical",
                                                                     "supercritical"}
    torus = [c for c in data["curves"] if c["type"] == "torus"]
    assert sorted(c["mode"] for c in torus) == ["lateral", "torsional"]
    assert all(sorted(c["ends_at"]) == ["HH1", "HH2"] for c in torus)
    sl = [c for c in data["curves"] if c["type"] == "sl"]
    assert sorted(c["ends_at"][0] for c in sl) == ["DH1", "DH2"]
    assert len(load_branches(tmp_path / "fig3.nc")) == len(data["curves"])
    regions = data["regions"]  # shares of the window (Fig. 3)
    for label in ("straight rolling", "torsional shimmy", "lateral shimmy",
                  "bistable: torsional + lateral"):
        assert regions[label] > 0.05
    assert regions.get("unresolved", 0.0) < 0.01
    assert (tmp_path / "fig3-regions.nc").stat().st_size > 0
    assert (tmp_path / "fig3.png").stat().st_size > 0


def test_diagram_in_speed_and_rake_angle(capsys):
    """Any pair of parameters: (V, φ) at 300 kN has the double-Hopf point HH1 of Fig. 3
    (3.869 m/s, 299.5 kN at φ = 9°) near φ = 9°."""
    code, text, _ = run(capsys, "diagram", "--params", "V,phi", "--Fz", "300kN",
                        "--range", "phi=0deg:10deg", "--no-reuse", "--json")
    assert code == 0
    data = json.loads(text)
    assert data["operating"] == {"Fz_N": 300e3}
    assert data["window"]["phi_rad"] == pytest.approx([0.0, np.radians(10.0)])
    hh = [p for p in data["codimension_two_points"] if p["type"] == "HH"]
    low = min(hh, key=lambda p: p["V_m_s"])
    assert low["V_m_s"] == pytest.approx(3.86, abs=0.05)
    assert np.degrees(low["phi_rad"]) == pytest.approx(9.0, abs=0.2)
    assert {c["type"] for c in data["curves"]} >= {"hopf", "torus"}


@pytest.mark.parametrize(("args", "needle"), [
    (("diagram", "--params", "V"), "--params"),
    (("diagram", "--params", "V,nope"), "--params"),
    (("diagram", "--params", "V,phi", "--Fz", "300kN"), "--range"),
    (("diagram", "--params", "V,phi", "--Fz", "300kN", "--range", "k_psi=1:2"), "--range"),
    (("diagram", "--params", "V,phi", "--range", "phi=0deg:10deg"), "--Fz"),
    (("diagram", "--V", "40"), "--V"),
    (("diagram", "--Fz", "700kN:1kN"), "Fz"),
    (("diagram", "--V", "0:200"), "--V"),
    (("diagram", "--workers", "0"), "--workers"),
])
def test_diagram_bad_input(capsys, args, needle):
    code, out, err = run(capsys, *args)
    assert code == 2 and out == "" and needle in err and len(err.strip().splitlines()) == 1


def test_rake_json(capsys, tmp_path):
    code, text, _ = run(capsys, "rake", "--phi", "0deg:10deg", "--json", "--plot",
                        str(tmp_path / "fig6b.png"))
    assert code == 0
    data = json.loads(text)
    assert data["Hmax_t"]["slope_m_s_per_rad"] < 0
    assert abs(np.radians(data["Hmin_t"]["slope_m_s_per_rad"])) < 1.0  # m/s per degree
    assert data["Hmax_t"]["r_squared"] > 0.99 and data["Hmin_t"]["r_squared"] > 0.99
    # on 0°–10° both are graphs over φ: fitted on the whole range, nothing to warn about
    assert data["warnings"] == []
    for d in (data["Hmin_t"], data["Hmax_t"]):
        assert d["turning_points"] == [] and d["fit_points"] == len(d["phi_rad"])
        assert d["fit_phi_range_rad"] == pytest.approx([0.0, np.radians(10.0)])
    assert (tmp_path / "fig6b.png").stat().st_size > 0
    code, _, err = run(capsys, "rake", "--phi", "0deg:60deg")
    assert code == 2 and "phi" in err


def test_models_lists_every_built_in_model(capsys):
    from shimmylab.model import MODELS
    from shimmylab.model.components import LAWS

    code, out, _ = run(capsys, "models", "--json")
    assert code == 0
    found = {d["name"]: d for d in json.loads(out)["models"]}
    assert set(MODELS) <= set(found)
    for name, d in found.items():
        assert d["source"] == "built-in" or d["source"].startswith("plugin"), name
        assert d["presets"], name
        for kind, law in d["laws"].items():
            assert set(LAWS[kind]) <= set(law["choices"]), (name, kind)
            assert law["default"] in law["choices"]
    t = found["thota2009"]
    assert t["groups"] == {"torsional": ["psi", "psi_dot"], "lateral": ["delta", "delta_dot"],
                           "tyre": ["lam"]}
    k = next(p for p in t["parameters"] if p["name"] == "k_psi")
    assert k["unit"] == "N*m/rad" and k["default_SI"] == 3.8e5
    assert found["thota2009_freeplay"]["laws"]["restoring"]["default"] == "freeplay"
    assert found["torsion_only"]["oscillatory_groups"] == ["torsional"]
    code, text, _ = run(capsys, "models")
    assert code == 0 and all(name in text for name in MODELS)


def test_models_one_model_and_a_bad_name(capsys):
    code, out, _ = run(capsys, "models", "torsion_only", "--json")
    assert code == 0
    d = json.loads(out)
    assert [s["name"] for s in d["states"]] == ["psi", "psi_dot", "lam"]
    assert d["loads"] == {"torsion": "M_torsion", "axial": "N_axial"}
    code, out, err = run(capsys, "models", "oleo")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and "oleo" in err


def test_the_gear_file_names_the_model(capsys, tmp_path):
    """Only --gear: the file's model; only --model: its first preset; both: they agree or
    the command stops in one line."""
    gear = tmp_path / "torsion.toml"
    gear.write_text('model = "torsion_only"\n[gear]\nc_psi = "400 N m s/rad"\n')
    code, out, _ = run(capsys, "stability", "--V", "40", "--Fz", "150kN", "--gear", str(gear),
                       "--json")
    assert code == 0
    data = json.loads(out)
    assert data["model"] == "torsion_only" and data["gear"] == "torsion"
    code, out, _ = run(capsys, "stability", "--V", "40", "--Fz", "150kN", "--model",
                       "torsion_only", "--json")
    assert json.loads(out)["gear"] == "torsion_only"
    code, out, err = run(capsys, "stability", "--V", "40", "--Fz", "150kN", "--gear", str(gear),
                         "--model", "thota2009")
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "torsion_only" in lines[0] and "--model" in lines[0]
    code, _, _ = run(capsys, "stability", "--V", "40", "--Fz", "150kN", "--gear", str(gear),
                     "--model", "torsion_only")
    assert code == 0


def test_demo_cases_follow_the_model():
    from shimmylab.demo import cases
    from shimmylab.model import get_model

    assert [c[4] for c in cases(get_model("thota2009"))] == [{"psi": 1e-2}, {"delta": 1e-3}]
    assert [c[0] for c in cases(get_model("torsion_only"))] == ["fig5a"]


def test_a_short_command_loads_neither_numba_nor_the_model_kernels(tmp_path):
    """``shimmylab hopf`` works from the numpy functions of the generated model: numba and
    the scalar kernels are loaded only by what integrates (simulation, shooting)."""
    import os
    import subprocess
    import sys

    code = ("import sys; from shimmylab.cli import main; "
            "main(['hopf', '--Fz', '150kN', '--json']); "
            "print('numba' in sys.modules, any(m.startswith('_shimmylab_model_') and "
            "'_k_' in m for m in sys.modules))")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "False False"
