"""``shimmylab damper``: the torsional damping that keeps straight rolling stable over an
operating envelope (:mod:`shimmylab.analyses.damper`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from shimmylab.cli.options import (
    PLOT_SUFFIXES,
    GearOpt,
    JsonOpt,
    ModelOpt,
    envelope,
    gear_of,
    model_of,
    out_file,
)
from shimmylab.cli.output import console, emit
from shimmylab.errors import InputError


def _c_range(text: str | None, m: Any) -> tuple[float, float] | None:
    from shimmylab.analyses.damper import damper_parameter

    spec = m.param_specs[damper_parameter(m)]  # a model without a damper: one line
    if text is None:
        return None
    from shimmylab.units import parse_range

    lo, hi, num = parse_range(text, spec.unit, "c_psi")
    if num is not None:
        raise InputError("c_psi", text, "a search range start:stop (no number of points)")
    for value in (lo, hi):
        spec.check(value)
    return lo, hi


def _end(point: Any) -> str:
    if point is None:
        return "end of the search range"
    return (f"{point.mode} Hopf point at V = {point.V:.4f} m/s, Fz = {point.Fz / 1e3:.4f} kN "
            f"({point.source}, {point.omega / (2 * math.pi):.3f} Hz)")


def command(
    V: Annotated[str, typer.Option(
        "--V", help="Velocity envelope start:stop (m/s), e.g. 5:150.")] = "5:150",
    Fz: Annotated[str, typer.Option(
        "--Fz", help="Vertical-force envelope start:stop, e.g. 30kN:700kN.")] = "30kN:700kN",
    c_psi: Annotated[str | None, typer.Option(
        "--c-psi", help="Search range of the torsional damping start:stop (N m s/rad); "
        "default 0 to 20 times the gear's.")] = None,
    gear: GearOpt = None,
    model: ModelOpt = "thota2009",
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Write a plot: largest Re λ against c_psi and the envelope map (.png, "
        ".svg, .pdf).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Range of torsional damping c_psi keeping straight rolling stable over an envelope
    V × Fz: its minimum and maximum, from the Hopf boundaries continued in c_psi."""
    from shimmylab.analyses.damper import damper_study

    m = model_of(model)
    g = gear_of(gear)
    v = envelope(V, "m/s", "V")
    fz = envelope(Fz, "N", "Fz")
    rng = _c_range(c_psi, m)
    out_file(plot, "plot", PLOT_SUFFIXES)
    status = console(stderr=True)
    with status.status("damper study", spinner="dots") as spin:
        def progress(done: int, total: int | None, what: str) -> None:
            if not as_json:
                spin.update(f"damper study: {what}")

        result = damper_study(m, g, v, fz, rng, on_progress=progress)
    if plot is not None:
        from shimmylab import plot as plots
        from shimmylab.plot.damper import damper_study as figure

        plots.save(figure(result), plot)
    data = dict(result.as_dict())
    if "seconds" in data:
        data["runtime_s"] = data.pop("seconds")

    def show(_: Any) -> None:
        from rich.text import Text

        con = console()
        lo, hi = result.c_range
        con.print(f"damper study ({m.name}, gear {g.name}): V {v[0]:g}–{v[1]:g} m/s, Fz "
                  f"{fz[0] / 1e3:g}–{fz[1] / 1e3:g} kN, c_psi searched in [{lo:g}, {hi:g}] "
                  "N m s/rad")
        if not result.intervals:
            con.print("no c_psi in the range keeps the whole envelope stable",
                      style="bold red")
            for region in result.unstable:
                con.print("  " + region.describe(result.c_range, result.Fz_range))
        for k, iv in enumerate(result.intervals):
            head = "stable" if k == 0 else "stable again"
            con.print(Text.assemble((head, "bold green"), f" for c_psi in [{iv.lower:.6g}, "
                                    f"{iv.upper:.6g}] N m s/rad"))
            con.print(f"  lower end: {_end(iv.lower_point)}")
            con.print(f"  upper end: {_end(iv.upper_point)}")
        if result.intervals:
            cmax = result.c_max
            con.print(f"c_min = {result.c_min:.6g} N m s/rad; c_max = "
                      + (f"{cmax:.6g} N m s/rad" if cmax is not None else
                         f"none up to {hi:g} N m s/rad"))
        kinds = [b.kind for b in result.boundaries]
        con.print(f"{len(result.candidates)} candidate values from {kinds.count('edge')} "
                  f"edge, {kinds.count('level')} level and {kinds.count('extremum')} "
                  f"extremum Hopf curves; {len(result.tests)} intervals tested; "
                  f"{result.seconds:.1f} s" + (f"; plot written to {plot}" if plot else ""))

    emit(data, as_json, show)
