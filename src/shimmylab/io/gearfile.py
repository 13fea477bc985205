"""Gear files: a preset plus overrides, in TOML.

A gear file looks like::

    model = "thota2009"       # optional, default "thota2009" (a name, file.py:Class, ...)
    preset = "thota2009"      # optional, default the model's first preset
    name = "my gear"          # optional
    [gear]                    # any subset of the model's gear parameters
    c_psi = "350 N m s/rad"   # strings with units ...
    phi = "9 deg"
    e = 0.12                  # ... or numbers in SI

    [tyre]                    # optional: another law for a component of the model
    model = "magic_formula"   # (also [restoring], [damper]; see shimmylab models)
    mf_B = 9.1                # ... with that law's parameters

    [[station]]               # optional strut stations (tubes), any number
    name = "root"
    D = "177.3 mm"
    t = "15 mm"
    material = "AISI 4340"    # a shipped material or one of this file's [material.NAME]
    Kt = 1.8                  # optional, default 1
    Kf = 1.6                  # optional, default Kt

    [material.my_steel]       # optional user materials
    E = "205 GPa"
    sigma_y = "1400 MPa"
    sigma_u = "1600 MPa"
    sigma_f = "2200 MPa"      # optional
    b = -0.09                 # optional
    source = "supplier certificate 1234"

:func:`load_gear` returns the gear and checks the structural sections too;
:func:`load_structure` returns the stations and the user materials.

The loader reads top-level entries through a table of handlers (:data:`_SECTIONS`), so a new
section is one more entry there.  Every problem raises :class:`shimmylab.errors.InputError`
naming the file.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

from shimmylab._files import atomic_write
from shimmylab._inputs import read_toml
from shimmylab.errors import InputError
from shimmylab.model.params import (
    DEFAULT_MODEL,
    PARAM_SPECS,
    Gear,
    default_gear,
    model_of,
    preset,
)
from shimmylab.structures.materials import Material, material, parse_material
from shimmylab.structures.sections import TubeSection, default_section
from shimmylab.units import parse_quantity, pretty_unit

__all__ = ["DEFAULT_PRESET", "dump_gear", "load_gear", "load_structure"]

DEFAULT_PRESET = "thota2009"


@dataclass
class _Draft:
    """What a gear file says, collected section by section before the gear is built."""

    source: str
    preset: str | None = None
    model: str | None = None
    name: str | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    where: dict[str, str] = field(default_factory=dict)  # parameter -> section it came from
    laws: dict[str, str] = field(default_factory=dict)
    stations: list[dict[str, Any]] = field(default_factory=list)
    materials: dict[str, Material] = field(default_factory=dict)

    def error(self, key: str, value: object, allowed: str) -> InputError:
        return InputError(f"{self.source}: {key}", value, allowed)


def _read_preset(draft: _Draft, value: Any) -> None:
    try:
        preset(value)
    except InputError as err:
        raise draft.error("preset", value, err.allowed) from None
    draft.preset = value


def _read_name(draft: _Draft, value: Any) -> None:
    if not isinstance(value, str):
        raise draft.error("name", value, "must be a string")
    draft.name = value


def _read_model(draft: _Draft, value: Any) -> None:
    if not isinstance(value, str):
        raise draft.error("model", value, "must be a string: a model name (see shimmylab "
                          "models), file.py:Class or package.module:Class")
    draft.model = value


def _read_parameters(draft: _Draft, section: str, value: dict[str, Any]) -> None:
    for key, item in value.items():
        if key in ("name", "model", "laws"):
            raise draft.error(f"[{section}] {key}", item, "not a gear parameter (name and "
                              "model are top-level keys); allowed: the model's parameters, "
                              "see shimmylab models")
        if key in draft.where:
            raise draft.error(f"[{section}] {key}", item,
                              f"given twice (also in [{draft.where[key]}])")
        if key in PARAM_SPECS:  # checked here; unknown names when the model is known
            try:
                PARAM_SPECS[key].check(item)
            except InputError as err:
                raise draft.error(f"[{section}] {key}", err.value, err.allowed) from None
        draft.where[key] = section
        draft.overrides[key] = item


def _read_gear(draft: _Draft, value: Any) -> None:
    if not isinstance(value, dict):
        raise draft.error("gear", value, "must be a table [gear] of gear parameters")
    _read_parameters(draft, "gear", value)


def _law_reader(kind: str) -> Callable[[_Draft, Any], None]:
    def read(draft: _Draft, value: Any) -> None:
        from shimmylab.model.components import LAWS

        allowed = ", ".join(LAWS[kind])
        if not isinstance(value, dict) or "model" not in value:
            raise draft.error(kind, value, f"must be a table [{kind}] with model = one of "
                              f"{allowed}, and that law's parameters")
        law = value["model"]
        if not isinstance(law, str) or law not in LAWS[kind]:
            raise draft.error(f"[{kind}] model", law, f"one of {allowed}")
        draft.laws[kind] = law
        own = LAWS[kind][law].parameters
        for key, item in value.items():
            if key != "model" and key not in own:
                raise draft.error(f"[{kind}] {key}", item, f"not a parameter of the {kind} "
                                  f"law {law!r}; allowed: model, {', '.join(own)}")
        _read_parameters(draft, kind, {k: v for k, v in value.items() if k != "model"})
    return read


def _read_material(draft: _Draft, value: Any) -> None:
    if not isinstance(value, dict) or not all(isinstance(v, dict) for v in value.values()):
        raise draft.error("material", value, "must be tables [material.NAME] with E, sigma_y, "
                          "sigma_u, sigma_f, b, source")
    for name, table in value.items():
        draft.materials[name] = parse_material(name, table,
                                               f"{draft.source}: [material.{name}]")


_STATION_KEYS = ("name", "D", "t", "material", "Kt", "Kf")


def _read_station(draft: _Draft, value: Any) -> None:
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise draft.error("station", value, "must be an array of tables [[station]] with "
                          f"{', '.join(_STATION_KEYS)}")
    for i, entry in enumerate(value, start=1):
        label = f"[[station]] {i}"
        for key in entry:
            if key not in _STATION_KEYS:
                raise draft.error(f"{label} {key}", entry[key],
                                  f"unknown key; allowed: {', '.join(_STATION_KEYS)}")
        for key in ("name", "D", "t", "material"):
            if key not in entry:
                raise draft.error(f"{label} {key}", None, "is required")
        name = entry["name"]
        if not isinstance(name, str) or not name.strip():
            raise draft.error(f"{label} name", name, "must be a non-empty string")
        if any(st["name"] == name for st in draft.stations):
            raise draft.error(f"{label} name", name, "duplicate station name")
        label = f"[[station]] {name!r}"
        out: dict[str, Any] = {"name": name, "label": label}
        for key, unit in (("D", "m"), ("t", "m"), ("Kt", "1"), ("Kf", "1")):
            if key in entry:
                try:
                    out[key] = parse_quantity(entry[key], unit, key)
                except InputError as err:
                    raise draft.error(f"{label} {key}", entry[key], err.allowed) from None
        if not isinstance(entry["material"], str):
            raise draft.error(f"{label} material", entry["material"], "must be a material name")
        out["material"] = entry["material"]
        draft.stations.append(out)


# Top-level key -> handler.  A new section is one entry here.
_SECTIONS: dict[str, Callable[[_Draft, Any], None]] = {
    "model": _read_model,
    "preset": _read_preset,
    "name": _read_name,
    "gear": _read_gear,
    "tyre": _law_reader("tyre"),
    "restoring": _law_reader("restoring"),
    "damper": _law_reader("damper"),
    "material": _read_material,
    "station": _read_station,
}

_SHOWN = {"gear": "[gear]", "tyre": "[tyre]", "restoring": "[restoring]", "damper": "[damper]",
          "material": "[material.NAME]", "station": "[[station]]"}


def _allowed_keys() -> str:
    return ", ".join(_SHOWN.get(k, k) for k in _SECTIONS)


def _build_stations(draft: _Draft) -> list[TubeSection]:
    """Resolve the stations' materials (this file's first, then the shipped ones)."""
    out = []
    for st in draft.stations:
        label = st["label"]
        mat = draft.materials.get(st["material"])
        if mat is None:
            try:
                mat = material(st["material"])
            except InputError as err:
                known = ", ".join(draft.materials)
                allowed = err.allowed + (f"; in this file: {known}" if known else "")
                raise draft.error(f"{label} material", st["material"], allowed) from None
        try:
            out.append(TubeSection(st["name"], st["D"], st["t"], mat, st.get("Kt", 1.0),
                                   st.get("Kf")))
        except InputError as err:
            key = err.parameter.rsplit(": ", 1)[-1]
            raise draft.error(f"{label} {key}", err.value, err.allowed) from None
    return out


def _read_file(path: str | PathLike[str]) -> tuple[_Draft, list[TubeSection]]:
    source = os.fspath(path)
    content = read_toml(source, "gear file", "a gear file")

    draft = _Draft(source=source)
    for key, value in content.items():
        handler = _SECTIONS.get(key)
        if handler is None:
            raise draft.error(key, value, f"unknown top-level key; allowed: {_allowed_keys()}")
        handler(draft, value)
    return draft, _build_stations(draft)


def load_structure(path: str | PathLike[str]) -> tuple[list[TubeSection], dict[str, Material]]:
    """Read the strut stations and user materials of a gear file.

    Parameters
    ----------
    path
        TOML gear file with optional ``[[station]]`` tables (``name``, ``D``, ``t``,
        ``material``, optional ``Kt``, ``Kf``; lengths as numbers in m or strings with units)
        and ``[material.NAME]`` tables (``E``, ``sigma_y``, ``sigma_u``, optional
        ``sigma_f``, ``b``, and ``source``).

    Returns
    -------
    (stations, materials)
        The stations in file order — ``[default_section()]`` when the file has none — and the
        file's own materials by name.  A station's material is looked up among the file's
        materials first, then the shipped ones.

    Raises
    ------
    InputError
        For every bad entry, naming the file and the key.
    """
    draft, stations = _read_file(path)
    return (stations or [default_section()]), dict(draft.materials)


def load_gear(path: str | PathLike[str]) -> Gear:
    """Read a gear file.

    Parameters
    ----------
    path
        TOML file: optional ``model`` (default the preset's model, else ``"thota2009"``),
        optional ``preset`` (default the model's first preset), optional ``name``, an
        optional ``[gear]`` table overriding any of the model's gear parameters (numbers in
        SI or strings with units) and optional ``[tyre]``, ``[restoring]``, ``[damper]``
        tables choosing another law (``model = "..."``) with its parameters;
        ``[[station]]`` and ``[material.NAME]`` tables are checked here and read by
        :func:`load_structure`.

    Returns
    -------
    Gear
        The preset's values (those the model has) with the overrides applied.  Its name is
        ``name`` if given, else the preset's name when nothing is overridden, else the
        file's stem.

    Raises
    ------
    InputError
        For a missing or unreadable file, invalid TOML (message with line and column), unknown
        keys (message lists the allowed ones) or bad values.
    """
    draft, _ = _read_file(path)
    source = draft.source
    base = preset(draft.preset) if draft.preset is not None else None
    model_name = draft.model or (base.model if base is not None else DEFAULT_MODEL)
    try:
        model = model_of(model_name, tuple(sorted(draft.laws.items())))
    except InputError as err:
        raise draft.error(err.parameter, err.value, err.allowed) from None
    if base is None:
        try:
            base = default_gear(model_of(model_name))
        except InputError:
            base = None
    if draft.name is not None:
        name = draft.name
    elif draft.overrides or draft.laws or base is None:
        name = Path(source).stem
    else:
        name = base.name
    values = {k: v for k, v in (base.as_dict() if base is not None else {}).items()
              if k in model.param_specs}
    try:
        return Gear(name=name, model=model_name, laws=tuple(draft.laws.items()),
                    **{**values, **draft.overrides})
    except InputError as err:
        # where the value came from, else the table of the chosen law that reads it
        section = draft.where.get(err.parameter) or next(
            (kind for kind in draft.laws if err.parameter in model.law(kind).parameters),
            "gear")
        raise draft.error(f"[{section}] {err.parameter}", err.value, err.allowed) from None


def _toml_string(text: str) -> str:
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif (ord(ch) < 0x20 and ch != "\t") or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_float(value: float) -> str:
    if not math.isfinite(value):  # a Gear never holds these; guard the file format anyway
        raise InputError("gear", value, "must be finite to be written")
    return repr(float(value))


def _new_file_mode(target: str) -> int:
    """Permissions for the written file: those of the file replaced, else 0o666 minus umask."""
    try:
        return os.stat(target).st_mode & 0o777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def dump_gear(gear: Gear, path: str | PathLike[str]) -> None:
    """Write a gear file that :func:`load_gear` reads back to an equal gear.

    All parameters are written as numbers in SI, each with a comment giving its unit.  The
    file is written to a temporary file in the same directory and then moved into place, so
    readers never see a partial file.

    Parameters
    ----------
    gear
        The gear to write.
    path
        Destination file (replaced if it exists).

    Raises
    ------
    InputError
        If the file cannot be written.
    """
    model = gear.for_model()
    specs = model.param_specs
    width = max(len(k) for k in specs)
    own = {n: kind for kind, law in gear.laws for n in model.law(kind).parameters}
    lines = ["# shimmylab gear file; numbers are in SI units", f"name = {_toml_string(gear.name)}"]
    if gear.model != DEFAULT_MODEL:
        lines.append(f"model = {_toml_string(gear.model)}")

    def rows(names: list[str]) -> None:
        for key in names:
            spec = specs[key]
            number = _toml_float(getattr(gear, key))
            lines.append(f"{key:<{width}} = {number:<12}  # {pretty_unit(spec.unit)}, "
                         f"{spec.description}")

    lines.extend(["", "[gear]"])
    rows([k for k in specs if k not in own])
    for kind, law in gear.laws:
        lines.extend(["", f"[{kind}]", f"model = {_toml_string(law)}"])
        rows([k for k in specs if own.get(k) == kind])
    text = "\n".join(lines) + "\n"
    try:
        data = text.encode("utf-8")
    except UnicodeEncodeError:
        raise InputError("name", gear.name, "cannot be written as UTF-8") from None
    target = os.fspath(path)
    try:
        atomic_write(target, lambda tmp: tmp.write_bytes(data), "gear file",
                     mode=_new_file_mode(target), parents=False)
    except OSError as exc:  # one atomic_write does not word as a failed write
        raise InputError("gear file", target, f"cannot write: {exc.strerror or exc}") from None
