"""``shimmylab stress``: loads, stresses, margins and fatigue of the shimmy at one
operating point."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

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
    quantity,
    strut_station,
)
from shimmylab.cli.output import console, emit, unit_key
from shimmylab.errors import InputError


def load_units(m: Any) -> dict[str, str]:
    """The SI unit of every internal load of ``m``: the strut's and the model's outputs."""
    from shimmylab.structures.loads import STRUCTURAL

    return {**{q.name: q.unit for q in m.outputs}, **STRUCTURAL}


def report_json(m: Any, report: Any) -> dict[str, Any]:
    """The stress report as ``--json`` prints it: every dimensional number under a key
    with its unit (``V_m_s``, ``loads.M_t.amplitude_N_m``, ``safe_life_s``)."""
    data = dict(report.as_dict())
    units = load_units(m)
    head = {"V_m_s": data.pop("V"), "Fz_N": data.pop("Fz")}
    data["loads"] = {name: {unit_key(k, units.get(name, "SI")): v for k, v in d.items()}
                     for name, d in data["loads"].items()}
    data["safe_life_s"] = data.pop("seconds_to_failure")
    return {**head, **data}


def _kilo_unit(m: Any, load: str) -> str:
    """The unit of an internal load in kilo: ``"kN m"`` for a moment, ``"kN"`` for a force."""
    return "kN m" if "m" in load_units(m).get(load, "") else "kN"


def command(
    V: Annotated[str, typer.Option("--V", help="Forward speed (m/s), e.g. 40.")] = "40",
    Fz: Annotated[str, typer.Option("--Fz", help="Vertical force, e.g. 150kN.")] = "150kN",
    gear: GearOpt = None,
    model: ModelOpt = None,
    station: Annotated[str | None, typer.Option(
        "--station", help="Station of the gear file ([[station]] name); default the first, "
        "or the derived strut tube.")] = None,
    r_link: Annotated[str, typer.Option(
        "--r-link", help="Torque-link lever arm, e.g. 150mm.")] = "150mm",
    limit_axial: LimitAxial = None,
    limit_bending: LimitBending = None,
    limit_torsion: LimitTorsion = None,
    method: Annotated[str, typer.Option(
        "--method", help="Mean-stress correction: swt, walker or goodman.")] = "swt",
    gamma: Annotated[float | None, typer.Option("--gamma", help="Walker exponent.")] = None,
    scatter: Annotated[float, typer.Option("--scatter", help="Life scatter factor.")] = 3.0,
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Stresses over time at the critical angle.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Shimmy stress analysis at one operating point: the motion the gear settles to, its
    internal loads, the stresses round the strut station, margins against limit loads and
    the fatigue damage rate and safe life."""
    import numpy as np

    from shimmylab.analyses.stress import shimmy_stress

    m = model_of(model)
    g = gear_of(gear)
    v = quantity(V, "m/s", "V")
    fz = quantity(Fz, "N", "Fz")
    r = quantity(r_link, "m", "r_link")
    if not r > 0:
        raise InputError("r_link", r_link, "a lever arm > 0 m")
    section = strut_station(gear, station)
    limits = limit_loads(limit_axial, limit_bending, limit_torsion)
    out_file(plot, "plot", PLOT_SUFFIXES)
    from shimmylab.structures.fatigue import check_mean_stress

    note = check_mean_stress(method, gamma)  # refuses a bad --gamma whatever the method
    if note:
        typer.echo(f"warning: {note}", err=True)
    report = shimmy_stress(v, fz, model=m, gear=g, section=section, r_link_m=r,
                           limit_loads=limits, method=method, gamma=gamma,
                           scatter=scatter)
    if plot is not None:
        from shimmylab import plot as plots

        plots.save(plots.stress_history(report), plot)

    def show(_: Any) -> None:
        con = console()
        con.print(f"{report.motion} at V = {v:g} m/s, Fz = {fz / 1e3:g} kN"
                  + (f", {report.frequency_Hz:.3f} Hz" if report.frequency_Hz > 0 else ""))
        for name, d in report.loads.items():
            con.print(f"  {name:10s} amplitude {d['amplitude'] / 1e3:9.3f}  mean "
                      f"{d['mean'] / 1e3:9.3f}  peak {d['peak'] / 1e3:9.3f} "
                      f"{_kilo_unit(m, name)}")
        con.print(f"station {report.station} ({report.material}): von Mises max "
                  f"{report.von_mises_max_Pa / 1e6:.1f} MPa at θc = "
                  f"{np.degrees(report.critical_angle_rad):.1f}°, shear max "
                  f"{report.tau_max_Pa / 1e6:.1f} MPa")
        if report.margins:
            con.print(f"margins: yield at limit {report.margins['MS_yield']:+.3f}, ultimate "
                      f"at 1.5 × limit {report.margins['MS_ultimate']:+.3f}")
        life = report.seconds_to_failure
        where = ""
        if report.fatigue_angle_rad is not None and report.fatigue_plane_rad is not None:
            where = (f" at θc = {np.degrees(report.fatigue_angle_rad):.0f}°, plane "
                     f"β = {np.degrees(report.fatigue_plane_rad):.0f}° to the axis")
        con.print(f"fatigue ({report.route}, critical plane{where}): damage "
                  f"{report.damage_per_s:.3g} per s, safe life "
                  + ("unlimited" if life is None or not np.isfinite(life)
                     else f"{life:.3g} s ({life / 3600:.3g} h)"))
        for w in report.warnings:
            con.print(f"warning: {w}", style="bold red")

    emit({"model": m.label, "gear": g.name, **report_json(m, report)}, as_json, show)
