"""``shimmylab stability-map``: linear stability of straight rolling over a (V, Fz) grid."""

from __future__ import annotations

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
    grid,
    model_of,
    out_file,
)
from shimmylab.cli.output import console, emit


def command(
    V: Annotated[str, typer.Option("--V", help="start:stop[:num] in m/s.")] = "1:250:400",
    Fz: Annotated[str, typer.Option(
        "--Fz", help="start:stop[:num], e.g. 10kN:700kN:400.")] = "10kN:700kN:400",
    gear: GearOpt = None,
    model: ModelOpt = None,
    out: Annotated[Path | None, typer.Option("--out", help="Write the map as netCDF.")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Write a plot.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Linear stability of straight rolling over a (V, Fz) grid."""
    from shimmylab.analyses.stability import stability_map as run

    m = model_of(model)
    g = gear_of(gear)
    out_file(out, "out", (".nc",))
    out_file(plot, "plot", PLOT_SUFFIXES)
    v = grid(V, "m/s", "V", 400)
    fz = grid(Fz, "N", "Fz", 400)
    ds = run(m, g, v, fz)
    if out is not None:
        from shimmylab.results import atomic_write

        atomic_write(out, lambda tmp: write_netcdf(ds, tmp, engine="netcdf4"))
    if plot is not None:
        from shimmylab import plot as plots

        plots.save(plots.stability_map(ds), plot)
    stable = ds["stable"].values
    info = {"model": m.label, "gear": g.name, "n_V": ds.sizes["V"], "n_Fz": ds.sizes["Fz"],
            "V_range_m_s": [float(v[0]), float(v[-1])],
            "Fz_range_N": [float(fz[0]), float(fz[-1])],
            "stable_fraction": float(stable.mean()),
            "max_real_1_s": float(ds["max_real"].max())}

    def show(_: Any) -> None:
        console().print(f"{info['n_Fz']} × {info['n_V']} points: straight rolling stable on "
                        f"{100 * info['stable_fraction']:.1f} % of the grid"
                        + (f"; written to {out}" if out else ""))

    emit(info, as_json, show)
