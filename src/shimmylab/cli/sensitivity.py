"""``shimmylab sensitivity``: dV_c/dp of every Hopf boundary at fixed Fz."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Annotated, Any

import typer

from shimmylab._netcdf import write_netcdf
from shimmylab.cli.options import (
    PLOT_SUFFIXES,
    GearOpt,
    JsonOpt,
    ModelOpt,
    gear_of,
    model_of,
    out_file,
    quantity,
)
from shimmylab.cli.output import console, emit
from shimmylab.errors import InputError


def _write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    from shimmylab.results import atomic_write

    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            fields = list(rows[0]) if rows else ["boundary"]
            w = csv.DictWriter(fh, fieldnames=fields)
            w.writeheader()
            w.writerows(rows)

    atomic_write(path, write)


def command(
    Fz: Annotated[str, typer.Option("--Fz", help="Vertical force, e.g. 150kN.")],
    V: Annotated[str, typer.Option(
        "--V", help="Velocity window start:stop in m/s.")] = "0.5:300",
    top: Annotated[int, typer.Option(
        "--top", help="Rows per table (gear parameters).")] = 16,
    gear: GearOpt = None,
    model: ModelOpt = "thota2009",
    out: Annotated[Path | None, typer.Option(
        "--out", help="Write all derivatives: .csv or .nc (netCDF).")] = None,
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Tornado plot of the elasticities (.png, .svg, .pdf).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Sensitivity of each Hopf boundary V_c of straight rolling to every gear parameter
    (and Fz): dV_c/dp and the elasticity (p/V_c) dV_c/dp, ranked."""
    from shimmylab.analyses.sensitivity import hopf_sensitivity, parameter_spec
    from shimmylab.units import format_number, parse_range

    m = model_of(model)
    fz = quantity(Fz, "N", "Fz")
    lo, hi, _ = parse_range(V, "m/s", "V")
    quantity(str(lo), "m/s", "V")
    if top < 1:
        raise InputError("top", top, "an integer >= 1")
    out_file(out, "out", (".csv", ".nc"))
    out_file(plot, "plot", PLOT_SUFFIXES)
    g = gear_of(gear)
    result = hopf_sensitivity(m, g, fz, lo, hi)
    if out is not None:
        if out.suffix.lower() == ".csv":
            _write_csv(result.rows(), out)
        else:
            from shimmylab.results import atomic_write

            ds = result.to_dataset()
            atomic_write(out, lambda tmp: write_netcdf(ds, tmp))
    if plot is not None:
        from shimmylab import plot as plots
        from shimmylab.plot.sensitivity import tornado

        plots.save(tornado(result), plot)

    def show(_: Any) -> None:
        from rich.table import Table

        con = console()
        if not result.boundaries:
            con.print(f"no Hopf point of straight rolling at Fz = {fz / 1e3:g} kN for V in "
                      f"[{lo:g}, {hi:g}] m/s")
        for i, b in enumerate(result.boundaries, 1):
            title = (f"boundary {i} at Fz = {fz / 1e3:g} kN: V_c = {b.V:.6f} m/s, {b.mode} "
                     f"({b.frequency_Hz:.4f} Hz), "
                     f"{'destabilising' if b.crossing > 0 else 'stabilising'}")
            table = Table("#", "parameter", "value", "dV_c/dp", "(m/s per)", "elasticity",
                          title=title)
            shown = [s for s in b.ranked() if s.rank is not None][:top]
            shown += [s for s in b.ranked() if s.rank is None]
            for s in shown:
                table.add_row("" if s.rank is None else str(s.rank),
                              s.name if s.symbol == s.name else f"{s.name} ({s.symbol})",
                              parameter_spec(s.name, m).format(s.value),
                              format_number(s.dV_dp, 5), s.dV_dp_unit.removeprefix("m/s per "),
                              format_number(s.elasticity, 4))
            con.print(table)
            for note in b.notes:
                con.print(f"note: {note}")
        if out is not None:
            con.print(f"written to {out}")

    emit(result.as_dict(), as_json, show)
