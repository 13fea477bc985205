"""``shimmylab models``: the built-in and installed models, what each declares.

For each model: its states with their mode groups, its parameters with units, ranges and
the values of its first preset, its components (the law chosen by default and the laws a
gear file may pick instead, with their parameters), its presets, outputs and structural
loads.  ``shimmylab models NAME`` describes one model, which may also be a user's file
(``file.py:Class``) or module (``package.module:Class``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any

import typer

from shimmylab.cli.options import JsonOpt
from shimmylab.cli.output import console, emit, unit_key


def _spec_of(model: Any, name: str) -> Any:
    from shimmylab.model.params import OPERATING_SPECS, PARAM_SPECS

    own = {s.name: s for s in model.own_specs}
    return own.get(name) or PARAM_SPECS.get(name) or OPERATING_SPECS.get(name)


def _parameter(model: Any, name: str, default: float | None) -> dict[str, Any]:
    spec = _spec_of(model, name)
    if spec is None:
        return {"name": name, "symbol": name, "unit": "", "description": "", "allowed": "",
                "default_SI": default}
    return {"name": name, "symbol": spec.symbol, "unit": spec.unit,
            "display_unit": spec.shown_unit, "description": spec.description,
            "allowed": spec.allowed(), "default_SI": default,
            "default": spec.format(default) if default is not None else None}


def _with_units(model: Any, values: Mapping[str, float]) -> dict[str, float]:
    """A preset's values under keys with their SI units (``e_m``, ``c_psi_N_m_s_rad``)."""
    out = {}
    for name, value in values.items():
        spec = _spec_of(model, name)
        out[unit_key(name, spec.unit) if spec is not None else f"{name}_SI"] = value
    return out


def describe(model: Any, source: str = "") -> dict[str, Any]:
    """What ``model`` (an instance) declares, as a JSON-ready dict."""
    from shimmylab.model import model_spec
    from shimmylab.model.components import LAWS

    first: Mapping[str, float] = next(iter(model.presets.values()), {})
    laws = {}
    for kind, default in model.laws.items():
        choices = {}
        for law_name, cls in LAWS[kind].items():
            choices[law_name] = {
                "description": cls.description,
                "parameters": [_parameter(model, n, None) for n in cls.parameters]}
        chosen = model.law(kind).name
        if chosen not in choices:  # a law of the model's own, beyond the built-ins
            law = model.law(kind)
            choices[chosen] = {"description": getattr(law, "description", ""),
                               "parameters": [_parameter(model, n, None)
                                              for n in law.parameters]}
        laws[kind] = {"default": default, "chosen": chosen, "choices": choices}
    return {
        "name": model.name, "label": model.label, "import": model_spec(model)[0],
        "source": source, "description": getattr(model, "description", ""),
        "states": [{"name": s.name, "symbol": s.symbol, "unit": s.unit, "group": s.group,
                    "description": s.description} for s in model.states],
        "groups": {g: [model.states[i].name for i in idx] for g, idx in model.groups.items()},
        "oscillatory_groups": list(model.oscillatory_groups),
        "parameters": [_parameter(model, n, first.get(n)) for n in model.parameters],
        "laws": laws,
        "presets": {k: _with_units(model, v) for k, v in model.presets.items()},
        "outputs": [{"name": q.name, "symbol": q.symbol, "unit": q.unit,
                     "description": q.description} for q in model.outputs],
        "loads": dict(model.loads),
    }


def catalogue() -> list[dict[str, Any]]:
    """Every built-in model and installed plugin, described (a plugin that cannot be
    loaded is listed with its ``error``)."""
    from shimmylab.errors import InputError
    from shimmylab.model import MODELS, get_model, installed_plugins

    out = [describe(get_model(name), "built-in") for name in MODELS]
    for name, target in installed_plugins().items():
        if name in MODELS:
            continue
        try:
            out.append(describe(get_model(name), f"plugin {target}"))
        except InputError as err:
            out.append({"name": name, "import": target, "source": f"plugin {target}",
                        "error": str(err)})
    return out


def command(
    name: Annotated[str | None, typer.Argument(
        metavar="[NAME]", help="One model: a built-in name, an installed plugin, "
        "file.py:Class or package.module:Class.", show_default=False)] = None,
    as_json: JsonOpt = False,
) -> None:
    """List the models (built-in and installed plugins of the entry-point group
    shimmylab.models) with their states, parameters, component laws and presets; with
    NAME, describe that model in full."""
    if name is None:
        found = catalogue()
        emit({"models": found}, as_json, lambda data: _print_list(data["models"]))
        return
    from shimmylab.model import MODELS, get_model, installed_plugins

    source = ("built-in" if name in MODELS else
              f"plugin {installed_plugins()[name]}" if name in installed_plugins() else
              "user file" if ".py:" in name else "module")
    emit(describe(get_model(name), source), as_json, _print_one)


def _laws_text(d: dict[str, Any]) -> str:
    parts = []
    for kind, v in d.get("laws", {}).items():
        others = [n for n in v["choices"] if n != v["default"]]
        parts.append(f"{kind} = {v['default']}" + (f" (or {', '.join(others)})"
                                                    if others else ""))
    return "; ".join(parts) or "none"


def _states_text(d: dict[str, Any]) -> str:
    return "; ".join(f"{', '.join(names)} [{g or 'no group'}]"
                     for g, names in d["groups"].items())


def _print_list(found: list[dict[str, Any]]) -> None:
    from rich.markup import escape

    con = console()
    for d in found:
        if "error" in d:
            con.print(f"{d['name']} ({d['source']}): cannot be loaded: {d['error']}")
            continue
        con.print(f"{d['name']} ({d['source']}): {d['description']}", style="bold")
        con.print(f"  states: {_states_text(d)}")
        con.print("  parameters: " + ", ".join(
            f"{p['name']} [{p['unit']}]" if p["unit"] else p["name"] for p in d["parameters"]))
        con.print(escape(f"  laws: {_laws_text(d)}"))
        con.print(f"  presets: {', '.join(d['presets']) or 'none'}")
    con.print("details of one model: shimmylab models NAME (also file.py:Class)")


def _short(p: dict[str, Any]) -> str:
    """The allowed range without its reason."""
    text = str(p.get("allowed", ""))
    return text.split(" (", 1)[0]


def _print_one(d: dict[str, Any]) -> None:
    from rich.table import Table

    con = console()
    con.print(f"model {d['label']} ({d['source']}, import {d['import']}): "
              f"{d['description']}", style="bold")
    states = Table("state", "symbol", "unit", "group", "description", title="states")
    for s in d["states"]:
        states.add_row(s["name"], s["symbol"], s["unit"], s["group"], s["description"])
    con.print(states)
    first = next(iter(d["presets"]), None)
    params = Table("parameter", "symbol", "unit", f"preset {first}" if first else "default",
                   "description", "allowed", title="parameters")
    for p in d["parameters"]:
        params.add_row(p["name"], p["symbol"], p["unit"], p.get("default") or "—",
                       p["description"], _short(p))
    con.print(params)
    laws = Table("component", "law", "parameters", "description",
                 title="component laws (pick one in a gear file: [KIND] model = \"LAW\")")
    for kind, v in d["laws"].items():
        for law_name, c in v["choices"].items():
            mark = " (default)" if law_name == v["default"] else ""
            laws.add_row(kind, law_name + mark,
                         ", ".join(f"{p['name']} [{p['unit']}]" for p in c["parameters"]),
                         c["description"])
    if d["laws"]:
        con.print(laws)
    con.print("outputs: " + ", ".join(f"{q['name']} [{q['unit']}]" for q in d["outputs"]))
    con.print("structural loads: " + (", ".join(f"{k} = {v}" for k, v in d["loads"].items())
                                      or "none"))
    con.print("presets: " + (", ".join(d["presets"]) or "none (a gear file must give "
                                                        "every parameter)"))
