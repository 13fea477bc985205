"""``shimmylab basin``: which motion disturbances of each size and direction lead to, at one
operating point (a sweep of the basin analysis)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any

import typer

from shimmylab.cli.options import (
    PLOT_SUFFIXES,
    GearOpt,
    JsonOpt,
    ModelOpt,
    ResumeOpt,
    SchedulerOpt,
    SweepWorkersOpt,
    model_of,
    out_file,
    quantity,
)
from shimmylab.cli.output import console, emit
from shimmylab.cli.sweep import outcome_json, run_spec, show_outcome
from shimmylab.errors import InputError


def _toml_path(path: Path, name: str) -> str:
    """``path`` made absolute, as a TOML string."""
    text = str(path.absolute())
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise InputError(name, str(path), "a file name that is valid UTF-8") from None
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def _axis_text(text: str, unit: str, name: str, default_num: int) -> str:
    from shimmylab.units import parse_range

    start, stop, num = parse_range(text, unit, name, default_num=default_num)
    return f"{start!r}:{stop!r}:{num}"


def command(
    V: Annotated[str, typer.Option("--V", help="Forward speed, e.g. 100.")] = "100",
    Fz: Annotated[str, typer.Option("--Fz", help="Vertical force, e.g. 420kN.")] = "420kN",
    amplitude: Annotated[str, typer.Option(
        "--amplitude", help="Disturbance sizes, start:stop:num in units of the scales.")]
    = "0.5:20:16",
    direction: Annotated[str, typer.Option(
        "--direction", help="Directions, e.g. 0deg:360deg:24 (0: the first state).")]
    = "0deg:345deg:24",
    states: Annotated[str, typer.Option(
        "--states", help="The two disturbed states; default the leading coordinates of the "
        "model's first two oscillatory groups.")] = "",
    scales: Annotated[str, typer.Option(
        "--scales", help="One unit of amplitude in each state, e.g. '1deg,0.1deg'; default "
        "the model's typical disturbance of each state.")] = "",
    out: Annotated[Path, typer.Option("--out", help="Result .nc file.")] = Path("basin.nc"),
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Map of the outcomes (.png, .svg, .pdf).")] = None,
    gear: GearOpt = None,
    model: ModelOpt = "thota2009",
    scheduler: SchedulerOpt = None,
    workers: SweepWorkersOpt = None,
    resume: ResumeOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Basin map at one operating point: which motion (none or the shimmy of one of the
    model's modes) a disturbance of each size and direction away from straight rolling
    leads to.  A sweep of the basin analysis."""
    from shimmylab.sweep import parse_spec
    from shimmylab.sweep.analyses import basin_outcomes, basin_states
    from shimmylab.units import parse_quantity

    v = quantity(V, "m/s", "V")
    fz = quantity(Fz, "N", "Fz")
    m = model_of(model)
    names = ([s.strip() for s in states.split(",")] if states.strip() else
             basin_states(m, {}))
    if len(names) != 2 or any(n not in m.state_names for n in names) or \
            names[0] == names[1]:
        raise InputError("states", states, f"two different states of {m.name}: "
                         f"{', '.join(m.state_names)}")
    units = {s.name: s.unit for s in m.states}
    if scales.strip():
        parts = [s.strip() for s in scales.split(",")]
        if len(parts) != 2:
            raise InputError("scales", scales, "two values, e.g. '1deg,0.1deg'")
        scale = [parse_quantity(p, units[n], "scales")
                 for p, n in zip(parts, names, strict=True)]
    else:
        scale = [m.disturbance_scale(n) for n in names]
    if not all(s > 0 and math.isfinite(s) for s in scale):
        raise InputError("scales", scales, "values > 0")
    head = ["[sweep]", 'analysis = "basin"', "chunk = 8", f"model = {json.dumps(model)}"]
    if gear is not None:
        head.append(f"gear = {_toml_path(gear, 'gear')}")
    text = "\n".join([
        "# basin map written by the shimmylab basin command", *head,
        "[fixed]", f"V = {v!r}", f"Fz = {fz!r}",
        "[grid]", f'amplitude = "{_axis_text(amplitude, "", "amplitude", 16)}"',
        f'direction = "{_axis_text(direction, "rad", "direction", 24)}"',
        "[options]", f"states = {json.dumps(names)}", f"scales = {scale!r}", ""])
    spec = parse_spec(text, name="basin")
    out_file(out, "out", (".nc",))
    out_file(plot, "plot", PLOT_SUFFIXES)
    outcome = run_spec(spec, out, scheduler, workers, resume, as_json)
    ds = outcome.dataset
    shares = {k: float((ds["outcome"].values == k).mean()) for k in basin_outcomes(m)}
    if plot is not None:
        from shimmylab import plot as plots
        from shimmylab.plot.sweep import basin_map

        plots.save(basin_map(ds), plot)

    def show(_: Any) -> None:
        show_outcome(outcome)
        console().print("outcomes: " + ", ".join(f"{k} {100 * s:.0f} %"
                                                 for k, s in shares.items() if s > 0))

    emit({**outcome_json(outcome, spec), "V_m_s": v, "Fz_N": fz, "outcome_shares": shares},
         as_json, show)
