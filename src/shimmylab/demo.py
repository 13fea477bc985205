"""The main job: simulate, map the linear stability, locate the Hopf points and continue
the shimmy orbits of a gear, for any model.

Writes into one folder: one time series per oscillatory mode group of the model, at the
operating points of the paper's Fig. 5(a) and 5(b) and started from a small deflection of
the group's first state (netCDF + plot), the (V, Fz) stability map (netCDF + plot), the
one-parameter diagrams of Figs. 2(a) and 2(b) (netCDF + plot), and ``summary.json`` with
the model and gear, the settled motions, the linear Hopf points at several vertical forces,
the double-Hopf points (models with two oscillatory groups or more) and the special points
of the diagrams.  Every file is written atomically, so an interrupted run leaves no partial
file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from shimmylab._json import dumps
from shimmylab._netcdf import write_netcdf
from shimmylab.model.base import Model
from shimmylab.model.params import Gear
from shimmylab.results import atomic_write

# (name, V m/s, Fz N, t_end s, kick): the k-th case starts from the first state of the
# model's k-th oscillatory group deflected by kick (in that state's unit); for the 2009
# model the operating points and starts of Fig. 5(a) (torsional) and 5(b) (lateral shimmy)
CASES = (
    ("fig5a", 40.0, 150e3, 20.0, 1e-2),
    ("fig5b", 175.0, 350e3, 60.0, 1e-3),
)
HOPF_FORCES_N = (150e3, 300e3, 500e3, 650e3)
DIAGRAM_FORCES_N = {"fig2a": 150e3, "fig2b": 500e3}


def run_demo(gear: Gear, out: Path, console: Any, model: Model | None = None
             ) -> dict[str, Any]:
    """Run the demo for ``gear`` into folder ``out`` (built beside it and moved into place
    when complete; see :func:`shimmylab.results.atomic_folder`); returns the summary.

    ``model`` defaults to the gear's model (:meth:`~shimmylab.model.params.Gear.for_model`).
    """
    from shimmylab.results import atomic_folder

    model = model if model is not None else gear.for_model()
    with atomic_folder(out, "out") as folder:
        summary = _run(model, gear, folder, console)
    _print(model, gear, summary, console, out)
    return summary


def cases(model: Model) -> list[tuple[str, float, float, float, dict[str, float]]]:
    """The demo's simulations for ``model``: (name, V, Fz, t_end, x0) per oscillatory
    group (at most :data:`CASES` of them)."""
    groups = model.groups
    out = []
    for (name, V, Fz, t_end, kick), group in zip(CASES, model.oscillatory_groups,
                                                 strict=False):
        first = model.states[groups[group][0]].name
        out.append((name, V, Fz, t_end, {first: kick}))
    return out


def _run(model: Model, gear: Gear, out: Path, console: Any) -> dict[str, Any]:
    from rich.progress import Progress

    from shimmylab import plot
    from shimmylab.analyses import stability
    from shimmylab.analyses.one_param import diagram
    from shimmylab.analyses.simulation import simulate
    from shimmylab.results import save_branches

    runs = cases(model)
    summary: dict[str, Any] = {"gear": gear.name, "model": model.label,
                               "parameters_SI": gear.as_dict(), "time_series": {}}
    with Progress(console=console, transient=False) as progress:
        task = progress.add_task("compiling / simulating", total=len(runs))
        for name, V, Fz, t_end, x0 in runs:
            traj = simulate(V, Fz, gear=gear, model=model, x0=x0, t_end=t_end)
            traj.to_netcdf(out / f"{name}.nc")
            plot.save(plot.time_series(traj), out / f"{name}.png")
            summary["time_series"][name] = {"V_m_s": V, "Fz_N": Fz, "t_end_s": t_end,
                                            "x0": x0, **traj.summary().as_dict()}
            progress.advance(task)

        task = progress.add_task("stability map 400 × 400", total=1)
        ds = stability.stability_map(model, gear, np.linspace(1.0, 250.0, 400),
                                     np.linspace(10e3, 700e3, 400))
        atomic_write(out / "stability_map.nc", lambda tmp: write_netcdf(ds, tmp, engine="netcdf4"))
        progress.advance(task)

        task = progress.add_task("Hopf and double-Hopf points", total=len(HOPF_FORCES_N) + 1)
        hopf = []
        for f in HOPF_FORCES_N:
            hopf += stability.linear_hopf_points(model, gear, f, 0.5, 300.0)
            progress.advance(task)
        hh = (stability.double_hopf_points(model, gear, np.linspace(0.5, 250.0, 250),
                                           np.linspace(10e3, 700e3, 140))
              if len(model.oscillatory_groups) >= 2 else [])
        progress.advance(task)
        plot.save(plot.stability_map(ds, hopf, hh), out / "stability_map.png")

        task = progress.add_task("continuation in V (Figs. 2a, 2b)",
                                 total=len(DIAGRAM_FORCES_N))
        summary["continuation"] = {}
        for name, f in DIAGRAM_FORCES_N.items():
            branches = diagram(model, gear, "V", 0.5, 180.0, Fz=f, isolated=False)
            save_branches(out / f"{name}.nc", branches)
            plot.save(plot.bifurcation_diagram(branches, title=f"Fz = {f / 1e3:g} kN"),
                      out / f"{name}.png")
            summary["continuation"][name] = [sp.as_dict() | {"branch": i}
                                             for i, b in enumerate(branches)
                                             for sp in b.special_points]
            progress.advance(task)

    summary["hopf_points"] = [h.as_dict() for h in hopf]
    summary["double_hopf_points"] = [d.as_dict() for d in hh]
    text = dumps(summary)
    atomic_write(out / "summary.json", lambda tmp: tmp.write_text(text, encoding="utf-8"))
    return summary


def _print(model: Model, gear: Gear, summary: dict[str, Any], console: Any, out: Path
           ) -> None:
    from rich.table import Table

    table = Table("result", "value", title=f"shimmylab demo: model {model.label}, gear "
                  f"{gear.name!r}")
    for name, s in summary["time_series"].items():
        f = max(s["frequency_Hz"].values())
        table.add_row(f"{name}: V={s['V_m_s']:g} m/s, Fz={s['Fz_N'] / 1e3:g} kN",
                      f"{s['motion']} at {f:.2f} Hz")
    for h in summary["hopf_points"]:
        table.add_row(f"Hopf ({h['mode']}) at Fz={h['Fz_N'] / 1e3:g} kN",
                      f"V = {h['V_m_s']:.3f} m/s, {h['frequency_Hz']:.2f} Hz")
    for d in summary["double_hopf_points"]:
        table.add_row("double Hopf", f"V = {d['V_m_s']:.2f} m/s, Fz = {d['Fz_N'] / 1e3:.1f} kN")
    for name, points in summary["continuation"].items():
        for sp in points:
            if sp["type"] != "H":
                table.add_row(f"{name}: {sp['label']}", f"V = {sp['V_m_s']:.3f} m/s "
                              f"{sp['stability_change']}".rstrip())
    console.print(table)
    console.print(f"written to {out}/")
