"""Models by name, by import path, from a file and from an installed plugin; model specs."""

from __future__ import annotations

import os
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

from shimmylab.errors import InputError
from shimmylab.model import from_spec, get_model, model_spec
from shimmylab.model.torsion_only import TorsionOnly

PLUGIN = EntryPoint("my_plugin_gear", "shimmylab.model.torsion_only:TorsionOnly",
                    "shimmylab.models")


def test_an_installed_plugin_is_found_by_its_name(monkeypatch):
    import importlib.metadata

    def entry_points(group=None):
        return [PLUGIN] if group == "shimmylab.models" else []

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
    model = get_model("my_plugin_gear")
    assert isinstance(model, TorsionOnly) and model_spec(model) == ("my_plugin_gear", ())
    with pytest.raises(InputError) as info:
        get_model("no_such_plugin")
    assert "\n" not in str(info.value) and "installed plugin" in str(info.value)


def test_module_path_and_spec_round_trip():
    model = get_model("shimmylab.model.torsion_only:TorsionOnly", tyre="linear")
    spec = model_spec(model)
    assert spec == ("shimmylab.model.torsion_only:TorsionOnly", (("tyre", "linear"),))
    again = from_spec(spec)
    assert again.label == model.label and again.parameters == model.parameters
    # a model built from its class directly gets its registered name
    assert model_spec(TorsionOnly()) == ("torsion_only", ())


@pytest.mark.parametrize("name, needle", [
    ("", "built-in model"),
    ("nope", "built-in model"),
    ("shimmylab.model.torsion_only:Nope", "subclass"),
    ("shimmylab.no_such_module:X", "cannot import"),
    ("os:path", "subclass"),
])
def test_bad_model_names_are_one_line(name, needle):
    with pytest.raises(InputError) as info:
        get_model(name)
    assert "\n" not in str(info.value) and needle in str(info.value)


def _model_file(folder: Path) -> Path:
    path = folder / "gear_model.py"
    path.write_text("from shimmylab.model.torsion_only import TorsionOnly\n\n\n"
                    "class Mine(TorsionOnly):\n    name = 'mine'\n", encoding="utf-8")
    return path


def test_a_model_file_is_loaded_only_if_nobody_else_can_change_it(tmp_path):
    folder = tmp_path / "models"
    folder.mkdir(mode=0o755)
    path = _model_file(folder)
    os.chmod(path, 0o644)
    model = get_model(f"{path}:Mine")
    assert model.name == "mine" and model_spec(model)[0] == f"{path}:Mine"
    for target in (path, folder):
        os.chmod(target, os.stat(target).st_mode | 0o020)  # group-writable
        with pytest.raises(InputError) as info:
            get_model(f"{path}:Mine")
        assert "can be written by others" in str(info.value) and "\n" not in str(info.value)
        os.chmod(target, os.stat(target).st_mode & ~0o020)


def test_a_failing_model_file_is_one_line(tmp_path):
    path = tmp_path / "broken.py"
    path.write_text("raise RuntimeError('no gear here')\n", encoding="utf-8")
    os.chmod(path, 0o644)
    os.chmod(tmp_path, 0o755)
    with pytest.raises(InputError) as info:
        get_model(f"{path}:Mine")
    assert "RuntimeError: no gear here" in str(info.value) and "\n" not in str(info.value)
