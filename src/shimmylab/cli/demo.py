"""``shimmylab demo``: the main job on one gear, written into a folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from shimmylab.cli.options import GearOpt, JsonOpt, ModelOpt, gear_of, model_of, out_folder
from shimmylab.cli.output import console, emit, parameter_key, unit_key


def summary_json(m: Any, summary: dict[str, Any]) -> dict[str, Any]:
    """The demo's summary with every dimensional number under a key with its unit."""
    from shimmylab.cli.simulate import amplitudes

    data = dict(summary)
    data["parameters"] = {parameter_key(m, k): v
                          for k, v in data.pop("parameters_SI", {}).items()}
    units = {s.name: s.unit for s in m.states}
    series = {}
    for name, s in data.get("time_series", {}).items():
        s = dict(s)
        s["x0"] = {unit_key(k, units.get(k, "SI")): v for k, v in s.get("x0", {}).items()}
        s["amplitude"] = amplitudes(m, s.pop("amplitude_SI", {}))
        series[name] = s
    data["time_series"] = series
    return data


def command(
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("shimmylab-demo"),
    gear: GearOpt = None,
    model: ModelOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Main job on a gear (default: the model's first preset, Table 1 for thota2009): time
    series, stability map, Hopf points, one-parameter diagrams."""
    from shimmylab.demo import run_demo

    m, g = model_of(model), gear_of(gear)
    out_folder(out)
    summary = run_demo(g, out, console(stderr=as_json), model=m)  # its table: stderr
    emit(summary_json(m, summary), as_json)
