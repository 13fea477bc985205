"""No module outside ``model/`` names a state, a parameter or a mode of a particular model.

The analyses, the CLI, the report and the sweeps work from what a model declares (states and
their groups, parameters and their specs, outputs and loads, straight rolling).  This test
reads every source file outside ``model/`` and refuses a string literal that is exactly the
name of a state, a gear parameter or a mode group of a built-in model.  The modules about the
2009 paper itself (``paper/figures.py``, ``paper/validation.py``, ``plot/paper.py``) are
exempt: they reproduce that paper's figures and table, whose axes are its states.  Names of
one letter (``e``, ``h``, ``L``, ``R``) are too common in code (format codes, loop
variables) for a text search and are left out.
"""

from __future__ import annotations

import ast
from pathlib import Path

from shimmylab.model import MODELS, get_model

SRC = Path(__file__).resolve().parents[1] / "src" / "shimmylab"
EXEMPT = {"paper/figures.py", "paper/validation.py", "plot/paper.py"}
GENERIC = {"V", "Fz", "tyre"}  # operating parameters; the tyre is a component kind
# (file, name): a literal that is not the model's name, with the reason
NOT_THE_MODEL = {
    ("structures/sections.py", "beta"): "the argument beta of critical-plane angles",
    ("cli/damper.py", "c_psi"): "the Python name of the --c-psi option (the search range of "
                                "whatever damper parameter the model declares)",
    ("cli/rake.py", "phi"): "the Python name of the --phi option (the range of whatever rake "
                            "parameter the model declares)",
}


def _names() -> set[str]:
    out: set[str] = set()
    for name in MODELS:
        model = get_model(name)
        out |= {s.name for s in model.states} | set(model.gear_parameters)
        out |= set(model.oscillatory_groups)
    return {n for n in out - GENERIC if len(n) > 1}


def test_no_model_specific_name_outside_the_models():
    names = _names()
    found = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        if rel.startswith("model/") or rel in EXEMPT:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) \
                    and node.value in names and (rel, node.value) not in NOT_THE_MODEL:
                found.append(f"{rel}:{node.lineno}: {node.value!r}")
    assert not found, "\n".join(found)
