"""The example user model (``examples/my_gear_model.py``) through the command line.

The model adds a state (a lagging damper moment) and a component (a cubic-softening tyre)
to the 2009 gear; every command loads it from its file with ``--model FILE:Class``.  The
checks are facts of the model, found by independent means: the Hopf points of ``hopf``
against the eigenvalues of the Jacobian (numpy) on either side and against the growth or
decay of simulations, and the limit of a vanishing lag against the 2009 model.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from shimmylab.cli import main

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "my_gear_model.py"
CLASS = "LaggedDamperGear"


@pytest.fixture(scope="module")
def spec(tmp_path_factory: pytest.TempPathFactory) -> str:
    """The example, copied to a private folder (a checkout may be group-writable)."""
    folder = tmp_path_factory.mktemp("user_model")
    folder.chmod(0o700)
    target = folder / EXAMPLE.name
    shutil.copyfile(EXAMPLE, target)
    target.chmod(0o600)
    return f"{target}:{CLASS}"


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _json(capsys: pytest.CaptureFixture[str], *args: str) -> dict:
    code, out, err = run(capsys, *args, "--json")
    assert code == 0, err
    return json.loads(out)


def test_models_describes_the_file(capsys, spec):
    data = _json(capsys, "models", spec)
    assert data["name"] == "lagged_damper_gear" and data["source"] == "user file"
    assert [s["name"] for s in data["states"]][-1] == "M_d"
    assert data["groups"]["damper"] == ["M_d"]
    assert data["oscillatory_groups"] == ["torsional", "lateral"]
    assert data["laws"]["tyre"]["default"] == "cubic_softening"
    params = {p["name"]: p for p in data["parameters"]}
    assert params["tau_d"]["unit"] == "s" and params["tau_d"]["default_SI"] == 0.005


def test_hopf_agrees_with_eigenvalues_and_simulation(capsys, spec):
    from shimmylab.model import get_model
    from shimmylab.model.params import default_gear

    data = _json(capsys, "hopf", "--Fz", "150kN", "--model", spec)
    assert data["model"] == "lagged_damper_gear"
    points = data["hopf_points"]
    assert len(points) == 2
    m = get_model(spec)
    g = default_gear(m)
    c = m.compiled()

    def growth(V: float) -> float:
        p = m.param_vector(g, V, 150e3)
        x = m.straight_rolling(p)
        return float(np.max(np.linalg.eigvals(c.jac(x, p)).real))

    for h in points:
        V = h["V_m_s"]
        assert abs(growth(V)) < 1e-6 * 100  # a pair on the imaginary axis (1/s)
        lo, hi = growth(V * (1 - 1e-3)), growth(V * (1 + 1e-3))
        assert (lo < 0 < hi) if h["crossing"] > 0 else (lo > 0 > hi)
        omega = np.abs(np.linalg.eigvals(c.jac(m.straight_rolling(m.param_vector(g, V, 150e3)),
                                                m.param_vector(g, V, 150e3))).imag)
        assert np.min(np.abs(omega - 2 * np.pi * h["frequency_Hz"])) < 1e-4
    # simulation: a small kick decays just below the first Hopf point, grows just above
    V1 = points[0]["V_m_s"]
    amplitudes = []
    for V in (V1 - 1.0, V1 + 1.0):
        sim = _json(capsys, "simulate", "--V", str(V), "--Fz", "150kN", "--t-end", "6",
                    "--x0", "psi=1e-4", "--model", spec)
        amplitudes.append(sim["amplitude"]["psi_rad"])
    assert amplitudes[0] < 1e-4 < amplitudes[1]


def test_vanishing_lag_is_the_2009_damper(capsys, spec, tmp_path):
    """With τ_d → 0 the lag disappears: the Hopf points tend to those of the 2009 model
    with the linear tyre of the same cornering stiffness (eigenvalues near straight rolling
    see only the tangent of the tyre law)."""
    gear = tmp_path / "fast_damper.toml"
    gear.write_text(f'model = "{spec}"\n[gear]\ntau_d = "1e-5 s"\n', encoding="utf-8")
    ours = _json(capsys, "hopf", "--Fz", "150kN", "--gear", str(gear))["hopf_points"]
    ref_gear = tmp_path / "linear_tyre.toml"
    ref_gear.write_text('model = "thota2009"\n[tyre]\nmodel = "linear"\n', encoding="utf-8")
    ref = _json(capsys, "hopf", "--Fz", "150kN", "--gear", str(ref_gear))["hopf_points"]
    assert len(ours) == len(ref) == 2
    for a, b in zip(ours, ref, strict=True):
        assert a["V_m_s"] == pytest.approx(b["V_m_s"], rel=2e-3)


def test_continue_and_stress(capsys, spec, tmp_path):
    data = _json(capsys, "continue", "--Fz", "150kN", "--V", "0.5:150", "--ntst", "20",
                 "--no-search", "--model", spec)
    hopf = [sp for sp in data["special_points"] if sp["type"] == "H"]
    linear = _json(capsys, "hopf", "--Fz", "150kN", "--model", spec)["hopf_points"]
    assert [h["V_m_s"] for h in hopf] == pytest.approx([h["V_m_s"] for h in linear],
                                                       rel=1e-6)
    assert any(b["kind"] == "periodic" for b in data["branches"])
    s = _json(capsys, "stress", "--V", "40", "--Fz", "150kN", "--model", spec)
    assert s["motion"] == "torsional shimmy"


@pytest.mark.slow  # about 2 minutes on two cores (the fold-of-cycles curves)
def test_diagram(capsys, spec):
    d = _json(capsys, "diagram", "--model", spec, "--V", "0.5:150", "--Fz", "100kN:200kN",
              "--workers", "1")
    tors = [c for c in d["curves"] if c["type"] == "hopf"]
    assert tors, d


@pytest.mark.slow  # about 5 minutes on two cores (the diagram section of the report)
def test_report_names_the_model(capsys, spec, tmp_path):
    out = tmp_path / "rep"
    code, _, err = run(capsys, "report", "--model", spec, "--out", str(out), "--quick",
                       "--Fz", "150kN")
    assert code == 0, err
    doc = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert doc["model"] == "lagged_damper_gear" and doc["gear"] == "lagged_damper_gear"
    assert doc["model_import"] == spec
    html = (out / "index.html").read_text(encoding="utf-8")
    assert "lagged_damper_gear" in html
    # the report's Hopf table at 150 kN is what `hopf` finds
    tables = {t["id"]: t for sec in doc["sections"] for t in sec["tables"]}
    rows = [r for r in tables["hopf-points"]["rows"] if float(r[0]) == 150.0]
    linear = _json(capsys, "hopf", "--Fz", "150kN", "--model", spec)["hopf_points"]
    assert [float(r[1]) for r in rows] == pytest.approx([h["V_m_s"] for h in linear],
                                                        rel=1e-6)
    assert [r[3] for r in rows] == [h["mode"] for h in linear]
    assert "time-series-table" in tables and "scenario-summary" in tables
    # the diagram section has its region map, or says in words why not
    diagram = next(sec for sec in doc["sections"] if sec["id"] == "diagram")
    assert ("region-shares" in tables) != ("could not be computed" in html), diagram


def test_a_file_others_can_write_is_refused(capsys, tmp_path):
    folder = tmp_path / "shared"
    folder.mkdir()
    folder.chmod(0o700)
    target = folder / "gear_model.py"
    shutil.copyfile(EXAMPLE, target)
    target.chmod(0o664)  # group-writable
    code, out, err = run(capsys, "hopf", "--Fz", "150kN", "--model", f"{target}:{CLASS}")
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "can be written by others" in lines[0], err


def test_gear_and_model_must_agree(capsys, spec, tmp_path):
    gear = tmp_path / "g.toml"
    gear.write_text('model = "torsion_only"\n', encoding="utf-8")
    code, _, err = run(capsys, "hopf", "--Fz", "150kN", "--gear", str(gear), "--model", spec)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "torsion_only" in lines[0] and "--model" in lines[0]
