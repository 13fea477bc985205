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
    data = _standard_json(out)
    assert data["model"] == get_model(model).label, data
    assert unitless_numbers(data) == [], "keys without a unit suffix"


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


# --------------------------------------------------------------------------- --json keys
UNIT_TOKENS = {"m", "m2", "s", "s2", "N", "Hz", "rad", "Pa", "kg", "J", "W", "1", "per"}
"""The words of a unit suffix (``_m_s``, ``_N_m_s_rad``, ``_kg_m2``, ``_1_s``, ``_per_s``)."""


def _has_unit(key: str) -> bool:
    words = key.split("_")
    n = 0
    while n < len(words) - 1 and words[-1 - n] in UNIT_TOKENS:
        n += 1
    return n > 0 and words[-1] != "per"


def _states_unit(record: dict, key: str) -> bool:
    """A record of a quantity of varying unit: ``value_SI`` beside ``unit``, ``dV_dp_SI``
    beside ``dV_dp_unit``, ``ours_value`` and ``difference`` beside ``unit``."""
    stem = key.removesuffix("_SI").removesuffix("_value")
    named = key.endswith(("_SI", "_value")) or key in ("value", "difference")
    return named and any(isinstance(record.get(k), str) for k in ("unit", f"{stem}_unit"))


def unitless_numbers(data, path="", key=None, scope=False, record=None) -> list[str]:
    """The paths of the numbers of ``--json`` output whose key names no unit, following
    the rules of :mod:`shimmylab.cli.output` (a suffix, a mapping of one unit, a record
    stating its unit, or a dimensionless name of ``DIMENSIONLESS``)."""
    from shimmylab.cli.output import DIMENSIONLESS

    if isinstance(data, dict):
        bad = []
        for k, v in data.items():
            inner = scope if not isinstance(v, dict) else (_has_unit(k) or k in DIMENSIONLESS)
            bad += unitless_numbers(v, f"{path}.{k}", k, inner, data)
        return bad
    if isinstance(data, list):
        return [p for item in data for p in unitless_numbers(
            item, f"{path}[]", key, scope if not isinstance(item, dict) else False, record)]
    if isinstance(data, bool) or not isinstance(data, int | float):
        return []
    ok = (scope or key is None or _has_unit(key) or key in DIMENSIONLESS
          or (record is not None and _states_unit(record, key)))
    return [] if ok else [path]


def _standard_json(text: str):
    def refuse(token):
        raise AssertionError(f"non-standard JSON token {token}")

    return json.loads(text, parse_constant=refuse)


HEAVY = {"demo", "report", "paper"}  # whole folders: minutes each


def _json_args(command: str, tmp: Path) -> list[str]:
    if command == "models":
        return ["models", "--json"]
    if command in HEAVY:
        extra = ["--quick"] if command == "report" else []
        return [command, *extra, "--out", str(tmp / command), "--json"]
    if command == "sweep":
        (tmp / "sweep.toml").write_text(
            '[sweep]\nanalysis = "stability"\n[fixed]\nFz = "150 kN"\n[grid]\nV = "20:60:2"\n',
            encoding="utf-8")
    return _args(command, "thota2009", tmp)


def _explore_json() -> tuple[int, str, str]:
    """``explore --json``: the first line it prints, then stopped by Ctrl-C."""
    import signal
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "shimmylab", "explore", "--no-browser",
                             "--port", "0", "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    first = proc.stdout.readline()
    url = json.loads(first)["url"] if first.startswith("{") else ""
    if url:  # (serving: its page answers)
        import urllib.request

        with urllib.request.urlopen(url + "_dash-layout", timeout=60) as r:
            r.read()
    proc.send_signal(signal.SIGINT)
    rest, err = proc.communicate(timeout=30)
    assert not rest.strip(), (first, rest, err[-2000:])  # one JSON document
    return proc.returncode, first, err


def _every_command():
    from shimmylab.cli import COMMANDS

    return [pytest.param(name, marks=pytest.mark.slow) if name in HEAVY else name
            for name, _ in COMMANDS]


@pytest.mark.parametrize("command", _every_command())
def test_json_is_standard_and_every_dimensional_number_has_its_unit(command, capsys,
                                                                    tmp_path):
    if command == "explore":  # a server: its address, then Ctrl-C
        code, out, err = _explore_json()
    else:
        code, out, err = _run(capsys, _json_args(command, tmp_path))
    assert code == 0, err
    data = _standard_json(out)
    assert isinstance(data, dict)
    assert unitless_numbers(data) == [], "keys without a unit suffix"
