"""``shimmylab continue``: one-parameter continuation of straight rolling and of the shimmy
orbits born at its Hopf points."""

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
    range_or_value,
)
from shimmylab.cli.output import console, emit, parameter_key
from shimmylab.errors import InputError


def command(
    V: Annotated[str, typer.Option(
        "--V", help="Range start:stop (m/s) when continuing in V, else the fixed value.")]
    = "0.5:180",
    Fz: Annotated[str, typer.Option(
        "--Fz", help="Fixed value (e.g. 150kN), or the range when continuing in Fz.")]
    = "150kN",
    param: Annotated[str, typer.Option(
        "--param", help="Continued parameter: V, Fz or any gear parameter (then give "
        "--range).")] = "V",
    range_: Annotated[str | None, typer.Option(
        "--range", help="start:stop of a gear parameter, e.g. 0deg:10deg.")] = None,
    start_from: Annotated[str | None, typer.Option(
        "--from", help="Restart from a stored point: FILE.nc:LABEL.")] = None,
    ntst: Annotated[int, typer.Option("--ntst", help="Collocation mesh intervals.")] = 40,
    search: Annotated[bool, typer.Option(
        "--search/--no-search", help="Also seek the orbit branches no Hopf point of the "
        "window reaches: from Hopf points outside it, at other forces, and by simulation "
        "where straight rolling is unstable.")] = True,
    gear: GearOpt = None,
    model: ModelOpt = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Write the branches (netCDF, one group per branch).")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Fig. 2-style plot.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Continue straight rolling and the shimmy orbits born at its Hopf points in one
    parameter; label Hopf (with l1), SL, torus and period-doubling points."""
    from rich.progress import BarColumn, Progress, TextColumn

    from shimmylab.analyses import one_param
    from shimmylab.results import find_special, load_branches, save_branches

    m = model_of(model)
    g = gear_of(gear)
    if param not in m.parameters:
        raise InputError("param", param, f"a parameter of {m.label}: "
                         f"{', '.join(m.parameters)}")
    out_file(out, "out", (".nc",))
    out_file(plot, "plot", PLOT_SUFFIXES)
    v = range_or_value(V, "m/s", "V")
    fz = range_or_value(Fz, "N", "Fz")
    if param in ("V", "Fz") and range_ is not None:
        raise InputError("range_", range_, f"only with a gear parameter as --param (the "
                         f"range of {param} is given by --{param})")
    if param == "V":
        if not isinstance(v, tuple):
            raise InputError("V", V, "a range start:stop when continuing in V")
        lo, hi = v
    elif param == "Fz":
        if not isinstance(fz, tuple):
            raise InputError("Fz", Fz, "a range start:stop when continuing in Fz")
        lo, hi = fz
    else:
        if range_ is None:
            raise InputError("range_", None, f"start:stop of {param} when continuing in it")
        from shimmylab.units import parse_range

        lo, hi, _ = parse_range(range_, m.param_specs[param].unit, param)
    fixed_v = v if not isinstance(v, tuple) else v[0]
    fixed_fz = fz if not isinstance(fz, tuple) else fz[0]
    if param != "V" and isinstance(v, tuple):
        raise InputError("V", V, f"a single value when continuing in {param}")
    if param != "Fz" and isinstance(fz, tuple):
        raise InputError("Fz", Fz, f"a single value when continuing in {param}")

    stored = None
    if start_from is not None:
        path, _, label = start_from.rpartition(":")
        if not path or not label:
            raise InputError("start_from", start_from, "FILE.nc:LABEL")
        if not Path(path).exists():
            raise InputError("start_from", start_from, f"an existing file ({path} not found)")
        try:
            stored = find_special(load_branches(path, "start_from"), label)
        except InputError as err:  # the label is the part of --from after the colon
            raise InputError("start_from", start_from, err.allowed) from None

    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.fields[n]}"
                  " points, {task.fields[where]}"), console=console(stderr=True),
                  transient=True, disable=as_json) as bar:
        task = bar.add_task(f"continuing in {param}", total=None, n=0, where="")

        def progress(done: int, total: int | None, what: str) -> None:
            bar.update(task, n=bar.tasks[0].fields["n"] + 1, where=what)

        if stored is not None:  # the branch through it, within the window
            branch, sp = stored
            origin: Any = sp if sp.kind == "H" else (branch, sp.label)
            branches, notes = one_param.window_orbits(m, g, origin, param, lo, hi, V=fixed_v,
                                                      Fz=fixed_fz, ntst=ntst,
                                                      on_progress=progress)
        else:
            branches = one_param.diagram(m, g, param, lo, hi, V=fixed_v, Fz=fixed_fz,
                                         ntst=ntst, on_progress=progress, isolated=search,
                                         beyond=search, attractor=search)
            notes = list(branches[0].attrs.get("notes", []))  # type: ignore[call-overload]
    specials = [sp.as_dict() | {"branch": i} for i, b in enumerate(branches)
                for sp in b.special_points]
    span_key = parameter_key(m, param, f"{param}_range")

    def about(b: Any) -> dict[str, Any]:  # what a branch is, where it lies, where it is from
        d: dict[str, Any] = {"kind": b.kind, "points": len(b), "stop": b.stop,
                             "message": b.message,
                             span_key: [float(b[param].min()), float(b[param].max())]}
        if b.kind == "periodic":
            d["mode"] = b.attrs.get("mode", "")
        for key in ("born_outside", "reached_from", "found_by"):
            if b.attrs.get(key):
                d[key] = b.attrs[key]
        d["notes"] = list(b.attrs.get("notes", [])) if b.kind == "periodic" else []
        return d

    if not branches and (out is not None or plot is not None):
        notes.append("nothing was written: no branch")
    if out is not None and branches:  # the branches, their special points as JSON beside
        from shimmylab._json import dumps
        from shimmylab.results import atomic_write

        save_branches(out, branches)
        text = dumps(specials)
        atomic_write(out.with_suffix(".json"), lambda tmp: tmp.write_text(text))
    if plot is not None and branches:
        from shimmylab import plot as plots

        plots.save(plots.bifurcation_diagram(branches), plot)

    def show(_: Any) -> None:
        from rich.markup import escape
        from rich.table import Table

        table = Table("label", "type", f"{param}", "Fz (kN)", "f (Hz)", "stability",
                      "detail", title=f"continuation in {param}: {len(branches)} branches")
        for sp in (sp for b in branches for sp in b.special_points):
            detail = (f"l1 = {sp.data['l1']:.3g} ({sp.data['criticality']})"
                      if sp.kind == "H" else f"rotation {sp.data['rotation_number']:.4f}"
                      if sp.kind == "TR" else "")
            table.add_row(sp.label, sp.kind, f"{sp.values[param]:.6g}",
                          f"{sp.values['Fz'] / 1e3:.6g}",
                          f"{sp.frequency_Hz:.4f}" if sp.frequency_Hz == sp.frequency_Hz
                          else "", sp.stability, detail)
        con = console()
        con.print(table if specials else "no special points")
        for b in branches:
            d = about(b)
            span = d[span_key]
            kind = f"{d['mode']} {b.kind}" if d.get("mode") else b.kind
            con.print(escape(f"{kind} branch: {len(b)} points, {param} in [{span[0]:.6g}, "
                             f"{span[1]:.6g}], ended: {b.message}"))
            for note in d["notes"]:
                con.print(escape(f"  ({note})"))
        if not branches:
            con.print("no branch in the window")
        for note in notes:
            con.print(escape(f"note: {note}"))

    emit({"model": m.label, "gear": g.name, "parameter": param,
          "branches": [about(b) for b in branches], "special_points": specials,
          "notes": notes}, as_json, show)
