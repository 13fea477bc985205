"""The ``shimmylab sweep`` and ``shimmylab basin`` commands."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from shimmylab.cli import (
    PLOT_SUFFIXES,
    GearOpt,
    JsonOpt,
    ModelOpt,
    _console,
    _model,
    _out_file,
    _print_json,
    _quantity,
    app,
)
from shimmylab.errors import InputError

SchedulerOpt = Annotated[str | None, typer.Option(
    "--scheduler", help="Address of a trusted dask scheduler, tcp://HOST:PORT or "
    "tls://HOST:PORT (default: DASK_SCHEDULER_ADDRESS, else a local cluster on all cores, "
    "listening on 127.0.0.1 only).")]
WorkersOpt = Annotated[int | None, typer.Option(
    "--workers", help="Worker processes of the local cluster (default: one per core).")]
ResumeOpt = Annotated[bool, typer.Option(
    "--resume", help="Continue an interrupted run from its checkpoint folder <out>.parts.")]


def _run(spec: Any, out: Path, scheduler: str | None, workers: int | None, resume: bool,
         quiet: bool) -> Any:
    """Run with a progress bar (local) or the dashboard link (cluster); Ctrl-C or SIGTERM
    keeps the finished chunks and ends in one line (exit 130), as does a failure (exit 1)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    from shimmylab._processes import terminate_as_interrupt
    from shimmylab.sweep import run_sweep
    from shimmylab.sweep.run import SweepError, SweepInterrupted

    con = _console()
    bar = Progress("[progress.description]{task.description}", BarColumn(),
                   MofNCompleteColumn(), TimeRemainingColumn(), console=con, transient=True,
                   disable=quiet)
    task = bar.add_task(f"{spec.analysis} sweep", total=spec.n_points)

    def progress(done: int, total: int) -> None:
        bar.update(task, completed=done, total=total)

    def started(n: int, address: str | None, dashboard: str | None) -> None:
        if quiet:
            return
        where = f"scheduler {address}" if address else "local cluster"
        con.print(f"{spec.n_points} points in {len(spec.chunks())} chunks on {where}, "
                  f"{n} workers" + (f"; dashboard {dashboard}" if dashboard else ""),
                  markup=False, highlight=False, soft_wrap=True)

    try:
        with terminate_as_interrupt(), bar:
            return run_sweep(spec, out, scheduler=scheduler, workers=workers, resume=resume,
                             progress=progress, on_start=started)
    except SweepInterrupted as err:
        typer.echo(str(err), err=True)
        raise typer.Exit(130) from None
    except SweepError as err:
        typer.echo(f"error: {err}", err=True)
        raise typer.Exit(1) from None


def _report(outcome: Any, spec: Any, as_json: bool, extra: dict[str, Any] | None = None
            ) -> None:
    from shimmylab.model import from_spec

    model = from_spec(spec.model_spec) if spec.model_spec[0] else None
    data = {"model": model.label if model is not None else spec.model,
            "gear": spec.gear.name, **outcome.as_dict(), **(extra or {})}
    if as_json:
        _print_json(data)
        return
    _console().print(
        f"wrote {outcome.path}: {outcome.n_points} points ({outcome.computed} computed, "
        f"{outcome.reused} from the checkpoint, {outcome.failed} failed) in "
        f"{outcome.seconds:.1f} s on {outcome.workers} workers",
        markup=False, highlight=False, soft_wrap=True)


@app.command()
def sweep(
    spec_file: Annotated[Path, typer.Argument(metavar="SPEC.toml", help="Sweep definition.")],
    out: Annotated[Path, typer.Option("--out", help="Result: .nc (netCDF) or .zarr.")],
    scheduler: SchedulerOpt = None,
    workers: WorkersOpt = None,
    resume: ResumeOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Run an analysis over a grid or Monte Carlo sample of any parameters (a TOML file:
    [sweep] analysis, model, gear, chunk, seed; [fixed]; [grid]; [sample]; [options]),
    locally or on a dask cluster, with checkpoints."""
    from shimmylab.sweep import load_spec

    spec = load_spec(spec_file)
    if out.suffix.lower() == ".nc":  # a .zarr result is a folder: checked by run_sweep
        _out_file(out, "--out", (".nc",))
    outcome = _run(spec, out, scheduler, workers, resume, as_json)
    _report(outcome, spec, as_json)


def _toml_path(path: Path, name: str) -> str:
    """``path`` made absolute, as a TOML string."""
    import json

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


@app.command()
def basin(
    V: Annotated[str, typer.Option("--V", help="Forward speed, e.g. 100.")] = "100",
    Fz: Annotated[str, typer.Option("--Fz", help="Vertical force, e.g. 420kN.")] = "420kN",
    amplitude: Annotated[str, typer.Option("--amplitude", help="Disturbance sizes, "
                                           "start:stop:num in units of the scales.")
                         ] = "0.5:20:16",
    direction: Annotated[str, typer.Option("--direction", help="Directions, e.g. "
                                           "0deg:360deg:24 (0: the first state).")
                         ] = "0deg:345deg:24",
    states: Annotated[str, typer.Option("--states", help="The two disturbed states; default "
                                        "the leading coordinates of the model's first two "
                                        "oscillatory groups.")] = "",
    scales: Annotated[str, typer.Option("--scales", help="One unit of amplitude in each "
                                        "state, e.g. '1deg,0.1deg'; default the model's "
                                        "typical disturbance of each state.")] = "",
    out: Annotated[Path, typer.Option("--out", help="Result .nc file.")] = Path("basin.nc"),
    plot: Annotated[Path | None, typer.Option("--plot", help="Map of the outcomes "
                                              "(.png, .svg, .pdf).")] = None,
    gear: GearOpt = None,
    model: ModelOpt = "thota2009",
    scheduler: SchedulerOpt = None,
    workers: WorkersOpt = None,
    resume: ResumeOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Basin map at one operating point: which motion (none or the shimmy of one of the
    model's modes) a disturbance of each size and direction away from straight rolling
    leads to.  A sweep of the basin analysis."""
    import json

    from shimmylab.sweep import parse_spec
    from shimmylab.sweep.analyses import basin_outcomes, basin_states
    from shimmylab.units import parse_quantity

    v = _quantity(V, "m/s", "V")
    fz = _quantity(Fz, "N", "Fz")
    m = _model(model)
    names = ([s.strip() for s in states.split(",")] if states.strip() else
             basin_states(m, {}))
    if len(names) != 2 or any(n not in m.state_names for n in names) or \
            names[0] == names[1]:
        raise InputError("--states", states, f"two different states of {m.name}: "
                         f"{', '.join(m.state_names)}")
    model_obj = m
    units = {s.name: s.unit for s in m.states}
    if scales.strip():
        parts = [s.strip() for s in scales.split(",")]
        if len(parts) != 2:
            raise InputError("--scales", scales, "two values, e.g. '1deg,0.1deg'")
        scale = [parse_quantity(p, units[n], "--scales")
                 for p, n in zip(parts, names, strict=True)]
    else:
        scale = [m.disturbance_scale(n) for n in names]
    if not all(s > 0 and math.isfinite(s) for s in scale):
        raise InputError("--scales", scales, "values > 0")
    head = ["[sweep]", 'analysis = "basin"', "chunk = 8", f"model = {json.dumps(model)}"]
    if gear is not None:
        head.append(f"gear = {_toml_path(gear, '--gear')}")
    text = "\n".join([
        "# basin map written by the shimmylab basin command", *head,
        "[fixed]", f"V = {v!r}", f"Fz = {fz!r}",
        "[grid]", f'amplitude = "{_axis_text(amplitude, "", "--amplitude", 16)}"',
        f'direction = "{_axis_text(direction, "rad", "--direction", 24)}"',
        "[options]", f"states = {json.dumps(names)}", f"scales = {scale!r}", ""])
    spec = parse_spec(text, name="basin")
    _out_file(out, "--out", (".nc",))
    _out_file(plot, "--plot", PLOT_SUFFIXES)
    outcome = _run(spec, out, scheduler, workers, resume, as_json)
    ds = outcome.dataset
    shares = {k: float((ds["outcome"].values == k).mean())
              for k in basin_outcomes(model_obj)}
    if plot is not None:
        from shimmylab import plot as plots
        from shimmylab.plot.sweep import basin_map

        plots.save(basin_map(ds), plot, parameter="--plot")
    _report(outcome, spec, as_json, {"V_m_s": v, "Fz_N": fz, "outcome_shares": shares})
    if not as_json:
        _console().print("outcomes: " + ", ".join(f"{k} {100 * s:.0f} %"
                                                 for k, s in shares.items() if s > 0))
