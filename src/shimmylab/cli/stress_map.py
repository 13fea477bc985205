"""``shimmylab stress-map``: stress and safe life of the shimmy over a (V, Fz) grid."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from shimmylab._netcdf import write_netcdf
from shimmylab.cli.options import (
    PLOT_SUFFIXES,
    GearOpt,
    JsonOpt,
    LimitAxial,
    LimitBending,
    LimitTorsion,
    ModelOpt,
    gear_of,
    limit_loads,
    model_of,
    out_file,
    strut_station,
    workers_count,
)
from shimmylab.cli.output import console, emit


def command(
    V: Annotated[str, typer.Option("--V", help="start:stop[:count] (m/s).")] = "5:200:50",
    Fz: Annotated[str, typer.Option(
        "--Fz", help="start:stop[:count], e.g. 20kN:700kN:50.")] = "20kN:700kN:50",
    gear: GearOpt = None,
    model: ModelOpt = None,
    station: Annotated[str | None, typer.Option(
        "--station", help="Station of the gear file.")] = None,
    scatter: Annotated[float, typer.Option("--scatter", help="Life scatter factor.")] = 3.0,
    limit_axial: LimitAxial = None,
    limit_bending: LimitBending = None,
    limit_torsion: LimitTorsion = None,
    workers: Annotated[int, typer.Option("--workers", help="Processes.")] = 2,
    out: Annotated[Path | None, typer.Option("--out", help="Write the map (netCDF).")]
    = None,
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Contour plot of the safe life over the bifurcation curves.")] = None,
    curves: Annotated[bool, typer.Option(
        "--curves/--no-curves", help="Draw the stored or computed bifurcation curves on the "
        "plot.")] = True,
    as_json: JsonOpt = False,
) -> None:
    """Stress amplitude, peak von Mises stress and safe life of the shimmy of each of the
    model's oscillatory modes over a (V, Fz) grid, every attractor in a multistable region."""
    import numpy as np

    from shimmylab.analyses.stress_map import stress_map
    from shimmylab.units import parse_range

    m = model_of(model)
    g = gear_of(gear)
    v_lo, v_hi, v_n = parse_range(V, "m/s", "V")
    f_lo, f_hi, f_n = parse_range(Fz, "N", "Fz")
    workers_count(workers)
    out_file(out, "out", (".nc",))
    out_file(plot, "plot", PLOT_SUFFIXES)
    section = strut_station(gear, station)
    limits = limit_loads(limit_axial, limit_bending, limit_torsion)
    ds = stress_map(m, g, V=(v_lo, v_hi, int(v_n or 50)), Fz=(f_lo, f_hi, int(f_n or 50)),
                    section=section, scatter=scatter, workers=workers, limit_loads=limits)
    if out is not None:
        from shimmylab.results import atomic_write

        atomic_write(out, lambda tmp: write_netcdf(ds, tmp))
    if plot is not None:
        from shimmylab import plot as plots

        drawn: list[Any] = []
        points: list[Any] = []
        if curves and len(m.oscillatory_groups) >= 2:  # curves of the (V, Fz) plane
            from shimmylab.analyses.bifurcation_set import bifurcation_set

            bs = bifurcation_set(m, g, bounds={"V": (v_lo, v_hi), "Fz": (f_lo, f_hi)},
                                 workers=workers, criticality=False)
            drawn, points = bs.curves, bs.points
        plots.save(plots.stress_map(ds, drawn, points), plot)
    life = ds["seconds_to_failure"].values
    mot = ds["motion"].values
    data: dict[str, Any] = {"model": m.label, "gear": g.name,
                            "grid": {"V_m_s": [v_lo, v_hi], "n_V": int(ds.sizes["V"]),
                                     "Fz_N": [f_lo, f_hi], "n_Fz": int(ds.sizes["Fz"])},
                            "station": section.name, "material": section.material.name,
                            "material_source": section.material.source,
                            "bistable_points": int(ds["bistable"].sum())}
    for k, family in enumerate(ds["family"].values):
        own = mot[k] == k + 1
        data[f"{family}_shimmy"] = {
            "points": int(own.sum()),
            "shortest_safe_life_s": float(np.min(life[k][own])) if own.any() else None,
            "largest_von_mises_Pa": (float(np.max(ds["von_mises_max_Pa"].values[k][own]))
                                     if own.any() else None)}
        if limits is not None and own.any():
            data[f"{family}_shimmy"]["smallest_MS_yield"] = float(
                np.min(ds["MS_yield"].values[k][own]))

    def show(_: Any) -> None:
        con = console()
        for family in ds["family"].values:
            d = data[f"{family}_shimmy"]
            if d["points"]:
                con.print(f"{family} shimmy at {d['points']} points: shortest safe life "
                          f"{d['shortest_safe_life_s']:.3g} s, largest von Mises "
                          f"{d['largest_von_mises_Pa'] / 1e6:.1f} MPa")
        families = " and ".join(str(f) for f in ds["family"].values)
        con.print(f"bistable ({families}): {data['bistable_points']} points")

    emit(data, as_json, show)
