"""``shimmylab report``: a self-contained HTML report of one gear."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from shimmylab.cli.options import JsonOpt, ModelOpt, envelope, quantity, workers_count
from shimmylab.cli.output import console, emit
from shimmylab.errors import InputError


def _forces(text: str) -> tuple[float, ...]:
    parts = [p.strip() for p in text.split(",") if p.strip()]
    if not parts:
        raise InputError("Fz", text, "one or more forces, e.g. 150kN,500kN")
    return tuple(quantity(p, "N", "Fz") for p in parts)


def command(
    gear: Annotated[str | None, typer.Argument(
        metavar="[GEAR.toml]", help="Gear file, or a preset name (thota2009 for Table 1, or a "
        "preset of --model); default the first preset of --model.", show_default=False)]
    = None,
    out: Annotated[Path, typer.Option("--out", help="Report folder (index.html, img/).")]
    = Path("shimmylab-report"),
    Fz: Annotated[str, typer.Option(
        "--Fz", help="Forces of the one-parameter diagrams, e.g. 150kN,500kN (the first also "
        "for the sensitivity).")] = "150kN,500kN",
    quick: Annotated[bool, typer.Option(
        "--quick", help="Coarse grids (stability map 80 × 80, stress map 12 × 12, shorter "
        "runs).")] = False,
    workers: Annotated[int, typer.Option(
        "--workers", help="Processes for the bifurcation set, region map and stress map.")]
    = 2,
    envelope_V: Annotated[str, typer.Option(
        "--envelope-V", help="Damper-study envelope start:stop (m/s).")] = "5:150",
    envelope_Fz: Annotated[str, typer.Option(
        "--envelope-Fz", help="Damper-study envelope start:stop, e.g. 30kN:180kN.")]
    = "30kN:180kN",
    model: ModelOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Self-contained HTML report of a gear and its model: parameters, stability map, two- and
    one-parameter diagrams, time series, stress and fatigue, damper and sensitivity
    studies, takeoff and landing scenarios.  Built beside the folder of --out and renamed
    into place."""
    from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from shimmylab.report.build import SECTIONS, ReportOptions, build_report, check_inputs

    workers_count(workers)
    options = ReportOptions(Fz_rows=_forces(Fz), quick=quick, workers=workers,
                            envelope_V=envelope(envelope_V, "m/s", "envelope_V", check=False),
                            envelope_Fz=envelope(envelope_Fz, "N", "envelope_Fz", check=False),
                            model=model)
    check_inputs(gear, out, options)  # one line and exit 2 before any progress display
    with Progress(SpinnerColumn(), TextColumn("{task.description:<24}"), BarColumn(),
                  TimeElapsedColumn(), console=console(stderr=True)) as bar:
        tasks = {title: bar.add_task(title, total=1, start=False) for _, title, _ in SECTIONS}

        started: set[str] = set()

        def progress(done: int, total: int | None, what: str) -> None:
            if what not in started:  # a section starts, then ends
                started.add(what)
                bar.start_task(tasks[what])
            else:
                bar.update(tasks[what], completed=1)
                bar.stop_task(tasks[what])

        folder = build_report(gear, out, options, on_progress=progress)
    index = folder / "index.html"
    emit({"report": index, "folder": folder, "sections": [title for _, title, _ in SECTIONS]},
         as_json, lambda _: console().print(f"report written: {index}"))
