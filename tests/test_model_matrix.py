"""Every model through every command (cheap settings): each command runs to its end.

The matrix covers the built-in models and the example user model of the guide.  Each run
must end with exit code 0 and its JSON must name the model, or, where a model lacks what
the command studies, with exit code 2 and one line saying why (listed in ``REFUSED``); a
traceback would end with exit code 70 (internal error).  The windows are small ones about
each model's upper torsional Hopf point, so that the continuation-based commands have a
branch to follow and still take seconds.  The commands that build whole folders (``demo``,
``report --quick``, ``paper``) and the diagram over its default window take minutes per
model: they are marked slow (``pytest -m slow``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from shimmylab.cli import main
from shimmylab.model import get_model
from shimmylab.model.params import default_gear

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "my_gear_model.py"
USER = f"{EXAMPLE}:LaggedDamperGear"
# model -> (force in kN, its upper torsional Hopf point at that force in m/s)
MODELS = {"thota2009": (150, 93.40), "thota2010": (60, 55.78),
          "thota2009_freeplay": (150, 101.19), "torsion_only": (150, 102.99),
          USER: (150, 106.83)}
REFUSED = {  # (model, command) -> words of the one-line refusal
    ("torsion_only", "rake"): "isola",
}


def _args(command: str, model: str, tmp: Path) -> list[str]:
    fz, vh = MODELS[model]
    F = f"{fz}kN"
    near = f"{vh - 1:g}:{vh + 1:g}"
    phi = math.degrees(default_gear(get_model(model)).phi)
    table = {
        "simulate": ["--V", "40", "--t-end", "0.2", "--Fz", F],
        "stability": ["--V", "40", "--Fz", F],
        "stability-map": ["--V", "1:150:8", "--Fz", f"{fz - 40}kN:{fz + 40}kN:4"],
        "hopf": ["--Fz", F],
        "continue": ["--V", near, "--Fz", F, "--ntst", "10", "--no-search"],
        "diagram": ["--V", f"{vh - 3:g}:{vh + 3:g}", "--Fz", f"{fz - 5}kN:{fz + 5}kN",
                    "--workers", "1", "--no-reuse"],
        "stress": ["--V", "40", "--Fz", F],
        "stress-map": ["--V", "40:60:2", "--Fz", f"{fz}kN:{fz + 10}kN:2", "--no-curves",
                       "--workers", "1"],
        "rake": ["--phi", f"{phi:.4f}deg:{phi + 0.5:.4f}deg", "--Fz", F],
        "damper": ["--V", "40:60", "--Fz", f"{fz - 10}kN:{fz + 10}kN"],
        "sensitivity": ["--V", f"{vh - 5:g}:{vh + 5:g}", "--Fz", F, "--top", "3"],
        "scenario": ["taxi", "--t-end", "2", "--no-regions"],
        "basin": ["--V", "40", "--Fz", F, "--amplitude", "1:2:2", "--direction",
                  "0deg:90deg:2", "--workers", "1", "--out", str(tmp / "basin.nc")],
        "sweep": [str(tmp / "sweep.toml"), "--workers", "1", "--out", str(tmp / "sweep.nc")],
    }
    named = [] if command == "sweep" else ["--model", model]  # a sweep file names its own
    return [command, *table[command], *named, "--json"]


@pytest.fixture(scope="module", autouse=True)
def _private_example():
    EXAMPLE.chmod(EXAMPLE.stat().st_mode & ~0o022)  # a checkout may leave it group-writable


def _run(capsys, args: list[str]) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def _check(model: str, command: str, code: int, out: str, err: str) -> None:
    refused = REFUSED.get((model, command))
    if refused is not None:
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and lines[0].startswith("error:"), err
        assert refused in lines[0]
        return
    assert code == 0, err
    data = json.loads(out)
    assert data["model"] == get_model(model).label, data


@pytest.mark.parametrize("command", ["simulate", "stability", "stability-map", "hopf",
                                     "continue", "diagram", "stress", "stress-map", "rake",
                                     "damper", "sensitivity", "scenario", "basin", "sweep"])
@pytest.mark.parametrize("model", list(MODELS))
def test_command_runs_on_every_model(model, command, capsys, tmp_path):
    if command == "sweep":  # the model named by the sweep file, as a user writes it
        (tmp_path / "sweep.toml").write_text(
            f'[sweep]\nanalysis = "stability"\nmodel = {json.dumps(model)}\n'
            f'[fixed]\nFz = "{MODELS[model][0]} kN"\n[grid]\nV = "20:60:2"\n',
            encoding="utf-8")
    _check(model, command, *_run(capsys, _args(command, model, tmp_path)))


@pytest.mark.parametrize("model", list(MODELS))
def test_models_describes_every_model(model, capsys):
    code, out, err = _run(capsys, ["models", model, "--json"])
    assert code == 0, err
    data = json.loads(out)
    assert data["label"] == get_model(model).label
    assert len(data["states"]) == get_model(model).n_states


@pytest.mark.slow  # minutes per model: whole folders and the diagram's default window
@pytest.mark.parametrize("command", ["demo", "report", "paper", "diagram"])
@pytest.mark.parametrize("model", list(MODELS))
def test_heavy_command_runs_on_every_model(model, command, capsys, tmp_path):
    F = f"{MODELS[model][0]}kN"
    args = {"demo": ["demo", "--out", str(tmp_path / "d")],
            "report": ["report", "--quick", "--out", str(tmp_path / "r"), "--Fz", F],
            "paper": ["paper", "--out", str(tmp_path / "p"), "--json"],
            "diagram": ["diagram", "--json"]}[command]
    code, out, err = _run(capsys, [*args, "--model", model])
    assert code == 0, err
    if command in ("paper", "diagram"):
        assert json.loads(out)["model"] == get_model(model).label
    # the file of each folder that names the model and the gear
    named = {"demo": "d/summary.json", "report": "r/index.html",
             "paper": "p/validation.md"}.get(command)
    if named is not None:
        folder = (tmp_path / named).parent
        assert (folder / ".shimmylab-output").exists()
        assert get_model(model).label in (tmp_path / named).read_text(encoding="utf-8")
