"""Every model through the everyday commands (cheap settings): each command runs to its end.

The matrix covers the built-in models and the example user model of the guide.  Each run
must end with exit code 0 and its JSON must name the model; a traceback would end with
exit code 70 (internal error).  The heavier commands (continue, diagram, report) run on the
user model in ``tests/test_user_model.py`` and on thota2009 in the command tests.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from shimmylab.cli import main
from shimmylab.model import get_model

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "my_gear_model.py"
MODELS = {  # model -> a force at which its preset has Hopf points in 0.5–180 m/s
    "thota2009": "150kN", "thota2010": "60kN", "thota2009_freeplay": "150kN",
    "torsion_only": "150kN", f"{EXAMPLE}:LaggedDamperGear": "150kN",
}
COMMANDS = {
    "simulate": ["simulate", "--V", "40", "--t-end", "0.2", "--json"],
    "stability": ["stability", "--V", "40", "--json"],
    "hopf": ["hopf", "--json"],
    "stress": ["stress", "--V", "40", "--json"],
    "models": ["models", "--json"],
}


@pytest.fixture(scope="module", autouse=True)
def _private_example():
    EXAMPLE.chmod(EXAMPLE.stat().st_mode & ~0o022)  # a checkout may leave it group-writable


@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.parametrize("model", list(MODELS))
def test_command_runs_on_every_model(model, command, capsys):
    args = list(COMMANDS[command])
    if command == "models":
        args.insert(1, model)
    else:
        args += ["--model", model, "--Fz", MODELS[model]]
    code = main(args)
    out, err = capsys.readouterr()
    assert code == 0, err
    data = json.loads(out)
    name = get_model(model).label
    if command == "models":
        assert data["label"] == name and len(data["states"]) == get_model(model).n_states
    else:
        assert data["model"] == name
