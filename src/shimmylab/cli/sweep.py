"""``shimmylab sweep``: an analysis over a grid or sample of parameters, on a dask cluster,
with checkpoints.  :func:`run_spec` and :func:`outcome_json` serve ``basin`` too."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from shimmylab.cli.options import (
    JsonOpt,
    ResumeOpt,
    SchedulerOpt,
    SweepWorkersOpt,
    out_file,
)
from shimmylab.cli.output import console, emit


def run_spec(spec: Any, out: Path, scheduler: str | None, workers: int | None, resume: bool,
             quiet: bool) -> Any:
    """Run with a progress bar (local) or the dashboard link (cluster); Ctrl-C or SIGTERM
    keeps the finished chunks and ends in one line (exit 130), as does a failure (exit 1)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    from shimmylab._processes import terminate_as_interrupt
    from shimmylab.sweep import run_sweep
    from shimmylab.sweep.run import SweepError, SweepInterrupted

    con = console()
    bar = Progress("[progress.description]{task.description}", BarColumn(),
                   MofNCompleteColumn(), TimeRemainingColumn(), console=con, transient=True,
                   disable=quiet)
    task = bar.add_task(f"{spec.analysis} sweep", total=spec.n_points)

    def progress(done: int, total: int | None, what: str) -> None:
        bar.update(task, completed=done, total=total)

    def started(n: int, address: str | None, dashboard: str | None) -> None:
        if quiet:
            return
        where = f"scheduler {address}" if address else "local cluster"
        con.print(f"{spec.n_points} points in {len(spec.chunks())} chunks on {where}, "
                  f"{n} workers" + (f"; dashboard {dashboard}" if dashboard else ""),
                  soft_wrap=True)

    try:
        with terminate_as_interrupt(), bar:
            return run_sweep(spec, out, scheduler=scheduler, workers=workers, resume=resume,
                             on_progress=progress, on_start=started)
    except SweepInterrupted as err:
        typer.echo(str(err), err=True)
        raise typer.Exit(130) from None
    except SweepError as err:
        typer.echo(f"error: {err}", err=True)
        raise typer.Exit(1) from None


def outcome_json(outcome: Any, spec: Any) -> dict[str, Any]:
    """What a sweep wrote, in ``--json`` form (durations in s, rates per s)."""
    from shimmylab.model import from_spec

    model = from_spec(spec.model_spec) if spec.model_spec[0] else None
    data = dict(outcome.as_dict())
    renamed = {"seconds": "runtime_s", "points_per_second": "points_per_s"}
    data = {renamed.get(k, k): v for k, v in data.items()}
    return {"model": model.label if model is not None else spec.model,
            "gear": spec.gear.name, **data}


def show_outcome(outcome: Any) -> None:
    """One line on what a sweep wrote."""
    console().print(
        f"wrote {outcome.path}: {outcome.n_points} points ({outcome.computed} computed, "
        f"{outcome.reused} from the checkpoint, {outcome.failed} failed) in "
        f"{outcome.seconds:.1f} s on {outcome.workers} workers", soft_wrap=True)


def command(
    spec_file: Annotated[Path, typer.Argument(metavar="SPEC.toml", help="Sweep definition.")],
    out: Annotated[Path, typer.Option("--out", help="Result: .nc (netCDF) or .zarr.")],
    scheduler: SchedulerOpt = None,
    workers: SweepWorkersOpt = None,
    resume: ResumeOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Run an analysis over a grid or Monte Carlo sample of any parameters, locally or on a
    dask cluster, with checkpoints.  The sweep is a TOML file with the tables sweep
    (analysis, model, gear, chunk, seed), fixed, grid, sample and options."""
    from shimmylab.sweep import load_spec

    spec = load_spec(spec_file)
    if out.suffix.lower() == ".nc":  # a .zarr result is a folder: checked by run_sweep
        out_file(out, "out", (".nc",))
    outcome = run_spec(spec, out, scheduler, workers, resume, as_json)
    emit(outcome_json(outcome, spec), as_json, lambda _: show_outcome(outcome))
