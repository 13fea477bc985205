"""``shimmylab paper``: recompute the figures of Thota, Krauskopf & Lowenberg
(2009) and validate every number the paper states (:mod:`shimmylab.paper`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from shimmylab.cli.options import (
    GearOpt,
    JsonOpt,
    ModelOpt,
    gear_of,
    model_of,
    out_folder,
    workers_count,
)
from shimmylab.cli.output import console, emit


def command(
    out: Annotated[Path, typer.Option(
        "--out", help="Output folder (replaced when the run is complete).")]
    = Path("shimmylab-paper"),
    reuse: Annotated[bool, typer.Option(
        "--reuse/--no-reuse", help="Take curves and region maps stored by earlier runs "
        "(default: recompute every curve).")] = False,
    workers: Annotated[int | None, typer.Option(
        "--workers", help="Processes; default the number of CPU cores.")] = None,
    gear: GearOpt = None,
    model: ModelOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Recompute Figs. 2(a), 2(b), 3, 4, 5(a)-(c), 6(a) and 6(b) of the paper (PNG, SVG and
    netCDF each) and write validation.md / validation.json: every number the paper states
    against ours.  Exit code 0 when every check passes or is a documented deviation, 1
    otherwise.  Another model or gear gets the same figures and a comparison with the
    paper's statements (exit code 0)."""
    from shimmylab.paper import run_paper

    workers_count(workers)
    out_folder(out)
    con = console()
    summary = run_paper(out, model=model_of(model), gear=gear_of(gear), workers=workers,
                        reuse=reuse, console=None if as_json else con)
    emit(summary_json(summary), as_json, lambda _: _print_table(summary, con))
    if summary["status"] == "fail":
        raise typer.Exit(1)


def summary_json(summary: dict[str, Any]) -> dict[str, Any]:
    """The run's summary without the figures' data, durations under keys in seconds (the
    numbers of each row are in the row's ``unit``)."""
    data = {k: v for k, v in summary.items() if k != "results"}
    data["stage_runtime_s"] = data.pop("stage_seconds", {})
    data["runtime_s"] = data.pop("total_seconds", None)
    return data


def _print_table(summary: dict[str, Any], console: Any) -> None:
    from rich.table import Table
    from rich.text import Text

    from shimmylab.paper.validation import AGREES, DEVIATION, DIFFERS, FAIL, PASS

    table = Table(title=f"shimmylab paper: model {summary['model']}, gear "
                  f"{summary['gear']!r}, "
                  f"{'compared with' if summary['status'] == 'comparison' else 'validated against'}"
                  " Thota, Krauskopf & Lowenberg (2009); details in validation.md")
    table.add_column("figure", no_wrap=True, min_width=9)
    table.add_column("status", no_wrap=True, min_width=9)
    table.add_column("claim", overflow="ellipsis", no_wrap=True, max_width=40)
    table.add_column("paper", overflow="ellipsis", no_wrap=True, max_width=14)
    table.add_column("ours", overflow="ellipsis", no_wrap=True, max_width=44)
    style = {PASS: "green", DEVIATION: "yellow", FAIL: "bold red", AGREES: "green",
             DIFFERS: "yellow"}
    for r in summary["rows"]:
        s = r["status"]
        ours = (f"{r['ours_value']:.5g} {r['unit']} ({r['difference']:+.3g})"
                if r["difference"] is not None else r["ours"])
        table.add_row(r["figure"], Text("deviation" if s == DEVIATION else s,
                                        style=style.get(s, "dim")),
                      r["claim"], r["paper"], ours)
    print_ = console.print
    print_(table)
    times = ", ".join(f"{k} {v:.1f} s" for k, v in summary["stage_seconds"].items())
    print_(f"stages: {times}")
    for name, error in summary["errors"].items():
        print_(Text.assemble((f"stage {name} failed:", "bold red"), f" {error}"))
    print_(Text.assemble((summary["status"], "bold"), f" — total "
                         f"{summary['total_seconds']:.1f} s; written to {summary['out']}/"))
