"""``shimmylab simulate``: one time series at fixed V and Fz, and the motion it settles to."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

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
from shimmylab.cli.output import console, emit, unit_key
from shimmylab.errors import InputError


def amplitudes(m: Any, amplitude: dict[str, float]) -> dict[str, float]:
    """The amplitude of each state and output of ``m`` under a key with its SI unit
    (``psi_rad``, ``lam_m``, ``M_K_alpha_N_m``)."""
    units = {q.name: q.unit for q in m.outputs}
    units.update({s.name: s.unit for s in m.states})
    return {unit_key(k, units.get(k, "SI")): v for k, v in amplitude.items()}


def summary_json(m: Any, summary: Any) -> dict[str, Any]:
    """The settled-motion summary of a trajectory, amplitudes with their units."""
    data = dict(summary.as_dict())
    data.pop("amplitude_SI", None)
    data["amplitude"] = amplitudes(m, summary.amplitude)
    return data


def command(
    V: Annotated[str, typer.Option("--V", help="Forward velocity, e.g. 40 or '144 km/h'.")],
    Fz: Annotated[str, typer.Option("--Fz", help="Vertical force, e.g. 150kN.")],
    t_end: Annotated[str, typer.Option("--t-end", help="Simulated time (s).")] = "20",
    x0: Annotated[str | None, typer.Option(
        "--x0", help="Initial state NAME=VALUE,... with the model's state names (see "
        "`shimmylab models NAME`), values with units allowed (others zero). Default: the "
        "first state 0.01 in its unit.", show_default=False)] = None,
    rtol: Annotated[float, typer.Option("--rtol", help="Relative tolerance.")] = 1e-8,
    dt_out: Annotated[str, typer.Option("--dt-out", help="Output interval (s).")] = "1e-3",
    gear: GearOpt = None,
    model: ModelOpt = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Write the time series: .nc (netCDF) or .csv.")] = None,
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Write a Fig. 5-style plot (.png, .svg, .pdf).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Simulate at fixed V and Fz; print the settled motion (frequency, amplitudes, type)."""
    from shimmylab.analyses.simulation import simulate as run
    from shimmylab.units import parse_assignments, parse_quantity

    m = model_of(model)
    values = (parse_assignments(x0, "x0") if x0 is not None
              else {m.states[0].name: "0.01"})
    units = {s.name: s.unit for s in m.states}
    init = {}
    for name, text in values.items():
        if name not in units:
            raise InputError("x0", name, f"a state of {m.label}: {', '.join(units)}")
        init[name] = parse_quantity(text, units[name], f"x0 {name}")
    out_file(out, "out", (".nc", ".csv"))
    out_file(plot, "plot", PLOT_SUFFIXES)
    traj = run(quantity(V, "m/s", "V"), quantity(Fz, "N", "Fz"), gear=gear_of(gear), model=m,
               x0=init, t_end=parse_quantity(t_end, "s", "t_end"), rtol=rtol,
               dt_out=parse_quantity(dt_out, "s", "dt_out"))
    summary = traj.summary()
    if out is not None:
        traj.save(out, "out")
    if plot is not None:
        from shimmylab import plot as plots

        plots.save(plots.time_series(traj), plot, parameter="plot")

    def show(_: Any) -> None:
        from rich.table import Table

        con = console()
        con.print(f"{m.label}, gear {traj.gear.name} at V = {traj.V:g} m/s, Fz = "
                  f"{traj.Fz / 1e3:g} kN, t = 0…{traj.t[-1]:g} s ({traj.nfev} evaluations): "
                  f"{summary.motion}", style="bold")
        table = Table("coordinate", "frequency (Hz)", "amplitude")
        for s in m.states:
            table.add_row(s.symbol, f"{summary.frequency_Hz[s.name]:.3f}",
                          f"{summary.amplitude[s.name]:.4g} {s.unit}")
        for q in m.outputs:  # derived outputs of the model: amplitudes only
            if q.name in summary.amplitude and q.name not in units:
                table.add_row(q.symbol, "", f"{summary.amplitude[q.name]:.4g} {q.unit}")
        con.print(table)
        for note in summary.notes:
            con.print(f"note: {note}")

    emit({"V_m_s": traj.V, "Fz_N": traj.Fz, "t_end_s": float(traj.t[-1]), "model": m.label,
          "gear": traj.gear.name, "status": traj.status, "nfev": traj.nfev,
          **summary_json(m, summary)}, as_json, show)
