"""``shimmylab diagram``: the two-parameter bifurcation set (Fig. 3) and its region map."""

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
    model_of,
    out_file,
    range_or_value,
    workers_count,
)
from shimmylab.cli.output import console, emit, parameter_key
from shimmylab.errors import InputError


def _extent(c: Any, seg: Any, name: str) -> list[float]:
    return [float(c[name][seg].min()), float(c[name][seg].max())]


def _parts(m: Any, c: Any) -> list[dict[str, Any]]:
    """Sub- and supercritical parts of a Hopf curve (sign of l1)."""
    import numpy as np

    p1, p2 = c.attrs["params"]
    sub = np.asarray(c["l1"]) > 0
    parts = []
    start = 0
    for i in range(1, len(c) + 1):
        if i == len(c) or sub[i] != sub[start]:
            seg = slice(start, i)
            parts.append({"criticality": "subcritical" if sub[start] else "supercritical",
                          parameter_key(m, p1, f"{p1}_range"): _extent(c, seg, p1),
                          parameter_key(m, p2, f"{p2}_range"): _extent(c, seg, p2)})
            start = i
    return parts


def _curve_summary(m: Any, c: Any, names: tuple[str, str]) -> dict[str, Any]:
    ends = [e["label"] for e in c.attrs.get("ends_at", [])]
    whole = slice(None)
    out: dict[str, Any] = {
        "type": c.kind, "mode": c.attrs.get("mode", ""), "points": len(c),
        "closed": bool(c.attrs.get("closed", False)),
        **{parameter_key(m, q, f"{q}_extent"): _extent(c, whole, q) for q in names},
        "ends_at": ends, "stop": c.message}
    if c.kind == "hopf":
        out["parts"] = _parts(m, c)
    else:
        out["from"] = c.attrs.get("from")
        out["special_points"] = [{"type": sp.kind, "label": sp.label,
                                  **{parameter_key(m, q): sp.values[q] for q in names}}
                                 for sp in c.special_points]
    return out


def _point_summary(m: Any, sp: Any, names: tuple[str, str]) -> dict[str, Any]:
    if sp.kind == "HH":
        coefficient = {"l1_on_Hopf_curve": sp.data.get("l1"),
                       "frequencies_Hz": sp.data.get("frequencies_Hz")}
    else:
        coefficient = {k: sp.data[k] for k in ("l1", "l1_sides", "l2") if k in sp.data}
    return {"type": sp.kind, "label": sp.label, "V_m_s": sp.values["V"],
            "Fz_N": sp.values["Fz"], **{parameter_key(m, q): sp.values[q] for q in names},
            "coefficient": coefficient, "mode": sp.data.get("mode")}


def command(
    params: Annotated[str, typer.Option(
        "--params", help="The two parameters, e.g. V,Fz.")] = "V,Fz",
    V: Annotated[str, typer.Option("--V", help="Window start:stop (m/s).")] = "0.5:200",
    Fz: Annotated[str, typer.Option(
        "--Fz", help="Window start:stop, e.g. 0kN:700kN.")] = "10kN:700kN",
    gear: GearOpt = None,
    model: ModelOpt = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Write the curves (netCDF).")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Fig. 3-style plot.")] = None,
    ranges: Annotated[list[str] | None, typer.Option(
        "--range", help="Window of a gear parameter of --params, NAME=start:stop, e.g. "
        "phi=0deg:10deg (repeatable).")] = None,
    workers: Annotated[int, typer.Option(
        "--workers", help="Processes for the SL and torus curves.")] = 2,
    reuse: Annotated[bool, typer.Option(
        "--reuse/--no-reuse", help="Take stored curves that ended inside the window.")]
    = True,
    regions: Annotated[bool, typer.Option(
        "--regions", help="Also the region map (from the curves and one-parameter "
        "diagrams; slower).")] = False,
    as_json: JsonOpt = False,
) -> None:
    """The two-parameter bifurcation set (Fig. 3): Hopf curves of straight rolling with
    their double-Hopf (HH) and degenerate-Hopf (DH) points, the fold-of-cycles (SL) curves
    born at DH and the torus curves born at HH."""
    from shimmylab.analyses.bifurcation_set import bifurcation_set
    from shimmylab.results import save_branches
    from shimmylab.units import parse_range

    m = model_of(model)
    names = tuple(x.strip() for x in params.split(","))
    if len(names) != 2 or names[0] == names[1]:
        raise InputError("params", params, "two different parameter names, e.g. V,Fz")
    for name in names:
        if name not in m.parameters:
            raise InputError("params", params, f"names of parameters of the model "
                             f"{m.label}: {', '.join(m.parameters)}")
    window: dict[str, tuple[float, float]] = {}
    operating: dict[str, float] = {}
    for name, text, unit in (("V", V, "m/s"), ("Fz", Fz, "N")):
        value = range_or_value(text, unit, name)  # V >= 0.1 m/s, Fz >= 0 as everywhere
        if name in names:
            if not isinstance(value, tuple):
                raise InputError(name, text, "a window start:stop")
            window[name] = value
        elif isinstance(value, tuple):
            raise InputError(name, text, f"one value ({name} is not one of --params)")
        else:
            operating[name] = value
    for item in ranges or []:
        name, _, text = item.partition("=")
        name = name.strip()
        if name not in names or name in ("V", "Fz") or name not in m.param_specs:
            raise InputError("ranges", item, "NAME=start:stop for a gear parameter of "
                             "--params, e.g. phi=0deg:10deg")
        lo, hi, _ = parse_range(text, m.param_specs[name].unit, name)
        window[name] = (lo, hi)
    for name in names:
        if name not in window:
            raise InputError("ranges", ranges, f"a window {name}=start:stop")
    workers_count(workers)
    out_file(out, "out", (".nc",))
    out_file(plot, "plot", PLOT_SUFFIXES)
    g = gear_of(gear)  # every input is checked before the progress display starts
    if regions and names != ("V", "Fz"):
        raise InputError("regions", True, "--params V,Fz (the region map is drawn in the "
                         "(V, Fz) plane)")
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                  console=console(stderr=True), transient=True, disable=as_json) as bar:
        task = bar.add_task("Hopf curves")

        def report(done: int, total: int | None, what: str) -> None:
            bar.update(task, description=f"{what}; next: fold-of-cycles and torus curves")

        result = bifurcation_set(m, g, (names[0], names[1]), bounds=window,
                                 fixed=operating, workers=workers, reuse=reuse,
                                 on_progress=report)
    curves, points = result.curves, result.points
    for failure in result.failures:
        from shimmylab.errors import printable

        typer.echo(f"warning: {printable(failure)}; the diagram is incomplete", err=True)
    region_summary: dict[str, float] | None = None
    ds = None
    if regions and result.failures:
        typer.echo("warning: no region map: it needs every curve of the set", err=True)
    elif regions:
        import numpy as np

        from shimmylab.analyses.bifurcation_set import stored_region_map
        from shimmylab.analyses.regions import REGION_LABELS

        ds, added = stored_region_map(m, g, curves, window, workers=workers, reuse=reuse,
                                      ends=points)
        curves = [*curves, *added]
        codes, counts = np.unique(ds["region"].values, return_counts=True)
        region_summary = {REGION_LABELS[int(c)]: float(k / counts.sum())
                          for c, k in zip(codes, counts, strict=True)}
    if out is not None:
        save_branches(out, curves)
        if ds is not None:
            from shimmylab.results import atomic_write

            atomic_write(out.with_name(out.stem + "-regions.nc"),
                         lambda tmp: write_netcdf(ds, tmp))
    if plot is not None:
        from shimmylab import plot as plots

        fig = (plots.region_map(ds, curves, points=points) if ds is not None
               else plots.two_parameter_diagram(curves, points))
        plots.save(fig, plot)
    data = {"model": m.label, "gear": g.name, "parameters": list(names),
            "window": {parameter_key(m, name): list(window[name]) for name in names},
            "operating": {parameter_key(m, k): v for k, v in operating.items()},
            "codimension_two_points": [_point_summary(m, sp, names) for sp in points],
            "curves": [_curve_summary(m, c, names) for c in curves],
            "reused_curves": result.reused, "failures": list(result.failures)}
    if region_summary is not None:
        data["regions"] = region_summary

    def show(_: Any) -> None:
        from rich.table import Table

        from shimmylab.analyses.one_param import mu_scale
        from shimmylab.model.params import OPERATING_SPECS

        def shown(name: str) -> str:
            spec = OPERATING_SPECS.get(name) or m.param_specs[name]
            return str(getattr(spec, "display_unit", None) or spec.unit)

        key = {q: parameter_key(m, q) for q in names}
        table = Table("type", *(f"{q} ({shown(q)})" for q in names), "detail",
                      title="codimension-two points")
        for d in data["codimension_two_points"]:
            detail = (" and ".join(f"{f:.3f} Hz" for f in d["coefficient"]["frequencies_Hz"])
                      if d["type"] == "HH" else f"on the {d['mode']} curve")
            table.add_row(d["label"], *(f"{d[key[q]] / mu_scale(q):.4f}" for q in names),
                          detail)
        con = console()
        con.print(table)
        kinds = {"hopf": "Hopf curve", "sl": "fold-of-cycles curve", "torus": "torus curve",
                 "grazing": "grazing curve"}
        for c in data["curves"]:
            ends = f", ends at {' and '.join(c['ends_at'])}" if c["ends_at"] else ""
            extents = []
            for q in names:
                lo, hi = c[parameter_key(m, q, f"{q}_extent")]
                extents.append(f"{q} {lo / mu_scale(q):.2f}–{hi / mu_scale(q):.2f} {shown(q)}")
            con.print(f"{kinds.get(c['type'], c['type'])} ({c['mode']}): "
                      f"{'closed' if c['closed'] else 'open'}, {', '.join(extents)}{ends}")
        if result.reused:
            con.print(f"({result.reused} curves taken from the store of an earlier run)")
        for label, share in (region_summary or {}).items():
            con.print(f"region {label}: {100 * share:.1f} % of the window")

    emit(data, as_json, show)
