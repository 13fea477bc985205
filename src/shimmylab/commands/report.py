"""The ``shimmylab report`` command: a self-contained HTML report of one gear."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from shimmylab.cli import ModelOpt, _console, _quantity, _workers, app
from shimmylab.errors import InputError


def _forces(text: str) -> tuple[float, ...]:
    parts = [p.strip() for p in text.split(",") if p.strip()]
    if not parts:
        raise InputError("--Fz", text, "one or more forces, e.g. 150kN,500kN")
    return tuple(_quantity(p, "N", "Fz") for p in parts)


def _envelope(text: str, unit: str, name: str) -> tuple[float, float]:
    from shimmylab.units import parse_range

    lo, hi, num = parse_range(text, unit, name)
    if num is not None:
        raise InputError(name, text, "an envelope start:stop (no number of points)")
    return lo, hi


@app.command()
def report(
    gear: Annotated[str | None, typer.Argument(
        metavar="[GEAR.toml]", help="Gear file, or a preset name (thota2009 for Table 1, "
        "or a preset of --model); default the first preset of --model.",
        show_default=False)] = None,
    out: Annotated[Path, typer.Option("--out", help="Report folder (index.html, img/).")]
    = Path("shimmylab-report"),
    Fz: Annotated[str, typer.Option("--Fz", help="Forces of the one-parameter diagrams, "
                                    "e.g. 150kN,500kN (the first also for the sensitivity).")]
    = "150kN,500kN",
    quick: Annotated[bool, typer.Option("--quick", help="Coarse grids (stability map 80 × "
                                        "80, stress map 12 × 12, shorter runs).")] = False,
    workers: Annotated[int, typer.Option("--workers", help="Processes for the bifurcation "
                                         "set, region map and stress map.")] = 2,
    envelope_V: Annotated[str, typer.Option("--envelope-V", help="Damper-study envelope "
                                            "start:stop (m/s).")] = "5:150",
    envelope_Fz: Annotated[str, typer.Option("--envelope-Fz", help="Damper-study envelope "
                                             "start:stop, e.g. 30kN:180kN.")] = "30kN:180kN",
    model: ModelOpt = None,
) -> None:
    """Self-contained HTML report of a gear and its model: parameters, stability map, two- and
    one-parameter diagrams, time series, stress and fatigue, damper and sensitivity
    studies, takeoff and landing scenarios.  Built beside DIR and renamed into place."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from shimmylab.report.build import SECTIONS, ReportOptions, build_report, check_inputs

    _workers(workers)
    options = ReportOptions(Fz_rows=_forces(Fz), quick=quick, workers=workers,
                            envelope_V=_envelope(envelope_V, "m/s", "--envelope-V"),
                            envelope_Fz=_envelope(envelope_Fz, "N", "--envelope-Fz"),
                            model=model)
    check_inputs(gear, out, options)  # one line and exit 2 before any progress display
    with Progress(SpinnerColumn(), TextColumn("{task.description:<24}"), BarColumn(),
                  TimeElapsedColumn(), console=Console(stderr=True)) as bar:
        tasks = {title: bar.add_task(title, total=1, start=False) for _, title, _ in SECTIONS}

        def progress(event: str, title: str) -> None:
            if event == "start":
                bar.start_task(tasks[title])
            else:
                bar.update(tasks[title], completed=1)
                bar.stop_task(tasks[title])

        folder = build_report(gear, out, options, progress=progress)
    _console().print(f"report written: {folder / 'index.html'}")
