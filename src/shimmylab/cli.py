"""The ``shimmylab`` command line: parse, call the analyses, write results.  No numerics here.

Every command accepts quantities with units ("150 kN", "9 deg"); plain numbers are SI.  Bad
input is reported in one line naming the parameter, the value and what is allowed, with exit
code 2.  ``--json`` prints machine-readable results in SI units with unit-suffixed keys.
"""

from __future__ import annotations

import sys
from importlib import import_module
from pathlib import Path
from typing import Annotated, Any

import typer

from shimmylab.errors import InputError


class _Interrupted(Exception):
    """Ctrl-C or SIGTERM during a command (typer would turn it into a silent exit 130)."""


class _Commands(typer.core.TyperGroup):
    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt as err:
            raise _Interrupted(*err.args) from None


app = typer.Typer(
    cls=_Commands,
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Aircraft nose-landing-gear shimmy: simulation and linear stability "
         "(Thota, Krauskopf & Lowenberg 2009 model).",
)

GearOpt = Annotated[Path | None, typer.Option("--gear", help="Gear TOML file; its model "
                                              "is used unless --model is given. Default: "
                                              "the model's first preset.")]
ModelOpt = Annotated[str | None, typer.Option(
    "--model", help="Model: a built-in name (see `shimmylab models`), an installed plugin, "
    "file.py:Class or package.module:Class. Default: the gear file's model, else "
    "thota2009.", show_default=False)]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print results as JSON (SI units).")]

DEFAULT_MODEL = "thota2009"


# --------------------------------------------------------------------------- helpers
def _current_context() -> Any:
    """The context of the running command (None outside one)."""
    import importlib

    try:  # typer >= 0.20 runs on its own copy of click
        module = importlib.import_module("typer._click.globals")
    except ImportError:
        module = importlib.import_module("click")
    return module.get_current_context(silent=True)


def _given(option: str, value: Any) -> bool:
    """Whether ``option`` was given on the command line (not its default)."""
    if value is None:
        return False
    ctx = _current_context()
    if ctx is None or option not in ctx.params:
        return True
    source = ctx.get_parameter_source(option)
    return source is None or source.name not in ("DEFAULT", "DEFAULT_MAP")


def _context_value(option: str) -> Any:
    ctx = _current_context()
    return None if ctx is None else ctx.params.get(option)


def model_and_gear(name: str | None, path: Path | None) -> tuple[Any, Any]:
    """The model and the gear of ``--model NAME`` and ``--gear FILE``.

    Only ``--gear``: the gear file's model (with the laws it picks).  Only ``--model``:
    the model's first preset.  Both: they must name the same model, else one line.
    Neither: ``thota2009`` and Table 1.  Memoised per command invocation.
    """
    ctx = _current_context()
    path = None if path is None else Path(path)
    key = ("shimmylab.model_and_gear", name if _given("model", name) else None, path)
    if ctx is not None and key in ctx.meta:
        return ctx.meta[key]
    from shimmylab.model import get_model
    from shimmylab.model.params import default_gear

    given = _given("model", name)
    if path is None:
        m = get_model(name if given and name else DEFAULT_MODEL)
        g = default_gear(m)
    else:
        from shimmylab.io.gearfile import load_gear

        g = load_gear(path)
        m = g.for_model()
        if given and name:
            asked = get_model(name)
            if type(asked) is not type(m):
                raise InputError("--model", name, f"the gear file {path} is for model "
                                 f"{m.label} (model = {g.model!r}): drop --model, or give "
                                 f"a gear file for {asked.label}")
    if ctx is not None:
        ctx.meta[key] = (m, g)
    return m, g


def _gear(path: Path | None) -> Any:
    """The gear of ``--gear`` (see :func:`model_and_gear`; ``--model`` is read from the
    running command)."""
    return model_and_gear(_context_value("model"), path)[1]


def _model(name: str | None) -> Any:
    """The model of ``--model`` (see :func:`model_and_gear`; ``--gear`` is read from the
    running command)."""
    gear = _context_value("gear")  # click keeps the text, typer passes a Path
    return model_and_gear(name, Path(gear) if isinstance(gear, str | Path) else None)[0]


def _quantity(value: str, unit: str, name: str) -> float:
    from shimmylab.model.params import OPERATING_SPECS
    from shimmylab.units import parse_quantity

    number = parse_quantity(value, unit, name)
    spec = OPERATING_SPECS.get(name)
    return spec.check(number) if spec is not None else number


def _grid(text: str, unit: str, name: str, default_num: int) -> Any:
    import numpy as np

    from shimmylab.model.params import OPERATING_SPECS
    from shimmylab.units import parse_range

    start, stop, num = parse_range(text, unit, name, default_num=default_num)
    spec = OPERATING_SPECS.get(name)
    if spec is not None:
        spec.check(start)
        spec.check(stop)
    return np.linspace(start, stop, num or default_num)


def _print_json(data: object) -> None:
    """Print standard JSON (non-finite numbers as null; see shimmylab._json)."""
    from shimmylab._json import dumps

    typer.echo(dumps(data))


def _console(stderr: bool = False) -> Any:
    """A rich console that prints every string literally: no markup, emoji codes or
    highlighting are interpreted, so user strings (gear names, paths) are shown as given."""
    from rich.console import Console

    return Console(stderr=stderr, markup=False, emoji=False, highlight=False)


def _out_file(path: Path | None, option: str, suffixes: tuple[str, ...] | None = None
              ) -> Path | None:
    """Check a result file option before computing (writable, allowed suffix)."""
    if path is None:
        return None
    from shimmylab._files import check_file_target

    return check_file_target(path, option, suffixes)


def _out_folder(path: Path | None, option: str = "--out") -> Path | None:
    """Check an output folder option before computing (see shimmylab._files)."""
    if path is None:
        return None
    from shimmylab._files import check_folder_target

    check_folder_target(path, option)
    return path


PLOT_SUFFIXES = (".png", ".svg", ".pdf")


def _workers(value: int | None, option: str = "--workers") -> int | None:
    """A worker count option: None (the default) or an integer in [1, MAX_WORKERS]."""
    if value is None:
        return None
    from shimmylab.limits import MAX_WORKERS, check_count

    return check_count(option, value, 1, MAX_WORKERS, "processes")


# --------------------------------------------------------------------------- commands
@app.command()
def simulate(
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
    out: Annotated[Path | None, typer.Option("--out", help="Write the time series: .nc "
                                             "(netCDF) or .csv.")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Write a Fig. 5-style plot "
                                              "(.png, .svg, .pdf).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Simulate at fixed V and Fz; print the settled motion (frequency, amplitudes, type)."""
    from shimmylab.analyses.simulation import simulate as run
    from shimmylab.units import parse_assignments, parse_quantity

    m = _model(model)
    values = (parse_assignments(x0, "x0") if x0 is not None
              else {m.states[0].name: "0.01"})
    units = {s.name: s.unit for s in m.states}
    init = {}
    for name, text in values.items():
        if name not in units:
            raise InputError("x0", name, f"a state of {m.label}: {', '.join(units)}")
        init[name] = parse_quantity(text, units[name], f"x0.{name}")
    _out_file(out, "--out", (".nc", ".csv"))
    _out_file(plot, "--plot", PLOT_SUFFIXES)
    traj = run(_quantity(V, "m/s", "V"), _quantity(Fz, "N", "Fz"), gear=_gear(gear), model=m,
               x0=init, t_end=parse_quantity(t_end, "s", "t_end"), rtol=rtol,
               dt_out=parse_quantity(dt_out, "s", "dt_out"))
    summary = traj.summary()
    if out is not None:
        traj.save(out, "--out")
    if plot is not None:
        from shimmylab import plot as plots

        plots.save(plots.time_series(traj), plot, parameter="--plot")
    if as_json:
        _print_json({"V_m_s": traj.V, "Fz_N": traj.Fz, "t_end_s": float(traj.t[-1]),
                     "model": m.label, "gear": traj.gear.name, "status": traj.status,
                     "nfev": traj.nfev, **summary.as_dict()})
        return
    con = _console()
    con.print(f"{m.label}, gear {traj.gear.name} at V = {traj.V:g} m/s, Fz = {traj.Fz / 1e3:g} kN, "
              f"t = 0…{traj.t[-1]:g} s ({traj.nfev} evaluations): {summary.motion}",
              style="bold")
    from rich.table import Table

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


def _mode_rows(m: Any, modes: Any) -> list[dict[str, Any]]:
    rows = []
    for k, name in enumerate(modes.names):
        if str(name).endswith("*"):
            continue
        ev = complex(modes.eigenvalues[k])
        rows.append({"mode": str(name), "eigenvalue_real_1_s": ev.real,
                     "eigenvalue_imag_rad_s": ev.imag,
                     "frequency_Hz": float(modes.frequency_Hz[k]),
                     "damping_ratio": float(modes.damping_ratio[k]),
                     "stable": ev.real < 0,
                     "participation": {g: float(s[k]) for g, s in
                                       modes.participation.items()}})
    return rows


@app.command()
def stability(
    V: Annotated[str, typer.Option("--V", help="Forward velocity, e.g. 40.")],
    Fz: Annotated[str, typer.Option("--Fz", help="Vertical force, e.g. 150kN.")],
    gear: GearOpt = None,
    model: ModelOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Eigenmodes of straight rolling at one operating point (frequency, damping, mode)."""
    from shimmylab.analyses.stability import modes

    m, g = _model(model), _gear(gear)
    v, fz = _quantity(V, "m/s", "V"), _quantity(Fz, "N", "Fz")
    result = modes(m, m.param_vector(g, v, fz))
    rows = _mode_rows(m, result)
    if as_json:
        _print_json({"V_m_s": v, "Fz_N": fz, "model": m.label, "gear": g.name,
                     "straight_rolling_stable": bool(result.stable), "modes": rows})
        return
    from rich.table import Table

    groups = list(result.participation)
    table = Table("mode", "Re λ (1/s)", "Im λ (rad/s)", "f (Hz)", "ζ",
                  *(f"share {g}" for g in groups),
                  title=f"straight rolling at V = {v:g} m/s, Fz = {fz / 1e3:g} kN: "
                  f"{'stable' if result.stable else 'UNSTABLE'}")
    for r in rows:
        table.add_row(r["mode"], f"{r['eigenvalue_real_1_s']:.4f}",
                      f"{r['eigenvalue_imag_rad_s']:.3f}", f"{r['frequency_Hz']:.3f}",
                      f"{r['damping_ratio']:.4f}",
                      *(f"{r['participation'][g]:.2f}" for g in groups))
    _console().print(table)


@app.command("stability-map")
def stability_map(
    V: Annotated[str, typer.Option("--V", help="start:stop[:num] in m/s.")] = "1:250:400",
    Fz: Annotated[str, typer.Option("--Fz", help="start:stop[:num], e.g. 10kN:700kN:400."
                                    )] = "10kN:700kN:400",
    gear: GearOpt = None,
    model: ModelOpt = None,
    out: Annotated[Path | None, typer.Option("--out", help="Write the map as netCDF.")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Write a plot.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Linear stability of straight rolling over a (V, Fz) grid."""
    from shimmylab.analyses.stability import stability_map as run

    m = _model(model)
    g = _gear(gear)
    _out_file(out, "--out", (".nc",))
    _out_file(plot, "--plot", PLOT_SUFFIXES)
    ds = run(m, g, _grid(V, "m/s", "V", 400), _grid(Fz, "N", "Fz", 400))
    if out is not None:
        from shimmylab.results import atomic_write

        atomic_write(out, lambda tmp: ds.to_netcdf(tmp, engine="netcdf4"), "--out")
    if plot is not None:
        from shimmylab import plot as plots

        plots.save(plots.stability_map(ds), plot, parameter="--plot")
    stable = ds["stable"].values
    info = {"model": m.label, "gear": g.name, "n_V": ds.sizes["V"], "n_Fz": ds.sizes["Fz"],
            "stable_fraction": float(stable.mean()),
            "max_real_1_s": float(ds["max_real"].max())}
    if as_json:
        _print_json(info)
    else:
        _console().print(f"{info['n_Fz']} × {info['n_V']} points: straight rolling stable on "
                         f"{100 * info['stable_fraction']:.1f} % of the grid"
                         + (f"; written to {out}" if out else ""))


@app.command()
def hopf(
    Fz: Annotated[str, typer.Option("--Fz", help="Vertical force, e.g. 150kN.")],
    V: Annotated[str, typer.Option("--V", help="Velocity window start:stop in m/s.")]
    = "0.5:300",
    gear: GearOpt = None,
    model: ModelOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Linear Hopf points of straight rolling in V at fixed Fz (V, frequency, mode)."""
    from shimmylab.analyses.stability import linear_hopf_points
    from shimmylab.units import parse_range

    m, g = _model(model), _gear(gear)
    fz = _quantity(Fz, "N", "Fz")
    lo, hi, _ = parse_range(V, "m/s", "V")
    _quantity(str(lo), "m/s", "V")
    points = linear_hopf_points(m, g, fz, lo, hi)
    if as_json:
        _print_json({"Fz_N": fz, "model": m.label, "gear": g.name, "V_window_m_s": [lo, hi],
                     "hopf_points": [h.as_dict() for h in points]})
        return
    from rich.table import Table

    table = Table("V (m/s)", "frequency (Hz)", "mode", "crossing",
                  title=f"linear Hopf points at Fz = {fz / 1e3:g} kN")
    for h in points:
        table.add_row(f"{h.V:.6f}", f"{h.frequency_Hz:.4f}", h.mode + ("" if h.mode_certain
                                                                        else "?"),
                      "destabilising" if h.crossing > 0 else "stabilising")
    _console().print(table)
    if not all(h.mode_certain for h in points):
        _console().print("? no point of this Hopf curve names its mode unambiguously: named "
                         "by energy share at the Hopf point")


def _range_or_value(text: str, unit: str, name: str) -> tuple[float, float] | float:
    from shimmylab.units import parse_range

    if ":" in text:
        lo, hi, _ = parse_range(text, unit, name)
        return _quantity(str(lo), unit, name), _quantity(str(hi), unit, name)
    return _quantity(text, unit, name)


@app.command("continue")
def continue_(
    V: Annotated[str, typer.Option("--V", help="Range start:stop (m/s) when continuing in "
                                   "V, else the fixed value.")] = "0.5:180",
    Fz: Annotated[str, typer.Option("--Fz", help="Fixed value (e.g. 150kN), or the range "
                                    "when continuing in Fz.")] = "150kN",
    param: Annotated[str, typer.Option("--param", help="Continued parameter: V, Fz or any "
                                       "gear parameter (then give --range).")] = "V",
    range_: Annotated[str | None, typer.Option("--range", help="start:stop of a gear "
                                               "parameter, e.g. 0deg:10deg.")] = None,
    start_from: Annotated[str | None, typer.Option("--from", help="Restart from a stored "
                                                   "point: FILE.nc:LABEL.")] = None,
    ntst: Annotated[int, typer.Option("--ntst", help="Collocation mesh intervals.")] = 40,
    search: Annotated[bool, typer.Option("--search/--no-search", help="Also seek the orbit "
                                         "branches no Hopf point of the window reaches: from "
                                         "Hopf points outside it, at other forces, and by "
                                         "simulation where straight rolling is unstable."
                                         )] = True,
    gear: GearOpt = None,
    model: ModelOpt = None,
    out: Annotated[Path | None, typer.Option("--out", help="Write the branches (netCDF, "
                                             "one group per branch).")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Fig. 2-style plot.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Continue straight rolling and the shimmy orbits born at its Hopf points in one
    parameter; label Hopf (with l1), SL, torus and period-doubling points."""
    from rich.progress import BarColumn, Progress, TextColumn

    from shimmylab.analyses import one_param
    from shimmylab.results import find_special, load_branches, save_branches

    m = _model(model)
    g = _gear(gear)
    if param not in m.parameters:
        raise InputError("--param", param, f"a parameter of {m.label}: "
                         f"{', '.join(m.parameters)}")
    _out_file(out, "--out", (".nc",))
    _out_file(plot, "--plot", PLOT_SUFFIXES)
    v = _range_or_value(V, "m/s", "V")
    fz = _range_or_value(Fz, "N", "Fz")
    if param in ("V", "Fz") and range_ is not None:
        raise InputError("--range", range_, f"only with a gear parameter as --param (the "
                         f"range of {param} is given by --{param})")
    if param == "V":
        if not isinstance(v, tuple):
            raise InputError("--V", V, "a range start:stop when continuing in V")
        lo, hi = v
    elif param == "Fz":
        if not isinstance(fz, tuple):
            raise InputError("--Fz", Fz, "a range start:stop when continuing in Fz")
        lo, hi = fz
    else:
        if range_ is None:
            raise InputError("--range", None, f"start:stop of {param} when continuing in it")
        from shimmylab.units import parse_range

        lo, hi, _ = parse_range(range_, m.param_specs[param].unit, param)
    fixed_v = v if not isinstance(v, tuple) else v[0]
    fixed_fz = fz if not isinstance(fz, tuple) else fz[0]
    if param != "V" and isinstance(v, tuple):
        raise InputError("--V", V, f"a single value when continuing in {param}")
    if param != "Fz" and isinstance(fz, tuple):
        raise InputError("--Fz", Fz, f"a single value when continuing in {param}")

    stored = None
    if start_from is not None:
        path, _, label = start_from.rpartition(":")
        if not path or not label:
            raise InputError("--from", start_from, "FILE.nc:LABEL")
        if not Path(path).exists():
            raise InputError("--from", start_from, f"an existing file ({path} not found)")
        stored = find_special(load_branches(path), label)

    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.fields[n]}"
                  " points, {task.fields[where]}"), console=_console(stderr=True),
                  transient=True, disable=as_json) as bar:
        task = bar.add_task(f"continuing in {param}", total=None, n=0, where="")

        def progress(point: Any) -> None:
            bar.update(task, n=bar.tasks[0].fields["n"] + 1,
                       where=f"{param} = {point.u[-1]:.6g}")

        if stored is not None:  # the branch through it, within the window
            branch, sp = stored
            origin: Any = sp if sp.kind == "H" else (branch, sp.label)
            branches, notes = one_param.window_orbits(m, g, origin, param, lo, hi, V=fixed_v,
                                                      Fz=fixed_fz, ntst=ntst,
                                                      progress=progress)
        else:
            branches = one_param.diagram(m, g, param, lo, hi, V=fixed_v, Fz=fixed_fz,
                                         ntst=ntst, progress=progress, isolated=search,
                                         beyond=search, attractor=search)
            notes = list(branches[0].attrs.get("notes", []))  # type: ignore[call-overload]
    specials = [sp.as_dict() | {"branch": i} for i, b in enumerate(branches)
                for sp in b.special_points]
    from shimmylab.results import unit_suffix

    suffix = unit_suffix(param)

    def about(b: Any) -> dict[str, Any]:  # what a branch is, where it lies, where it is from
        d: dict[str, Any] = {"kind": b.kind, "points": len(b), "stop": b.stop,
                             "message": b.message,
                             f"{param}_range_{suffix}": [float(b[param].min()),
                                                          float(b[param].max())]}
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

        save_branches(out, branches, "--out")
        text = dumps(specials)
        atomic_write(out.with_suffix(".json"), lambda tmp: tmp.write_text(text), "--out")
    if plot is not None and branches:
        from shimmylab import plot as plots

        plots.save(plots.bifurcation_diagram(branches), plot, parameter="--plot")
    if as_json:
        _print_json({"model": m.label, "gear": g.name, "parameter": param,
                     "branches": [about(b) for b in branches],
                     "special_points": specials, "notes": notes})
        return
    from rich.table import Table

    table = Table("label", "type", f"{param}", "Fz (kN)", "f (Hz)", "stability", "detail",
                  title=f"continuation in {param}: {len(branches)} branches")
    for sp in (sp for b in branches for sp in b.special_points):
        detail = (f"l1 = {sp.data['l1']:.3g} ({sp.data['criticality']})" if sp.kind == "H"
                  else f"rotation {sp.data['rotation_number']:.4f}" if sp.kind == "TR" else "")
        table.add_row(sp.label, sp.kind, f"{sp.values[param]:.6g}",
                      f"{sp.values['Fz'] / 1e3:.6g}",
                      f"{sp.frequency_Hz:.4f}" if sp.frequency_Hz == sp.frequency_Hz else "",
                      sp.stability, detail)
    con = _console()
    con.print(table if specials else "no special points")
    from rich.markup import escape

    for b in branches:
        d = about(b)
        span = d[f"{param}_range_{suffix}"]
        kind = f"{d['mode']} {b.kind}" if d.get("mode") else b.kind
        con.print(escape(f"{kind} branch: {len(b)} points, {param} in [{span[0]:.6g}, "
                         f"{span[1]:.6g}], ended: {b.message}"))
        for note in d["notes"]:
            con.print(escape(f"  ({note})"))
    if not branches:
        con.print("no branch in the window")
    for note in notes:
        con.print(escape(f"note: {note}"))


def _parts(c: Any) -> list[dict[str, Any]]:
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
                          f"{p1}_range": [float(c[p1][seg].min()), float(c[p1][seg].max())],
                          f"{p2}_range": [float(c[p2][seg].min()), float(c[p2][seg].max())]})
            start = i
    return parts


def _curve_summary(c: Any, names: tuple[str, str]) -> dict[str, Any]:
    ends = [e["label"] for e in c.attrs.get("ends_at", [])]
    out: dict[str, Any] = {
        "type": c.kind, "mode": c.attrs.get("mode", ""), "points": len(c),
        "closed": bool(c.attrs.get("closed", False)),
        **{f"{q}_extent": [float(c[q].min()), float(c[q].max())] for q in names},
        "ends_at": ends, "stop": c.message}
    if c.kind == "hopf":
        out["parts"] = _parts(c)
    else:
        out["from"] = c.attrs.get("from")
        out["special_points"] = [{"type": sp.kind, "label": sp.label,
                                  **{q: sp.values[q] for q in names}}
                                 for sp in c.special_points]
    return out


def _point_summary(sp: Any, names: tuple[str, str]) -> dict[str, Any]:
    if sp.kind == "HH":
        coefficient = {"l1_on_Hopf_curve": sp.data.get("l1"),
                       "frequencies_Hz": sp.data.get("frequencies_Hz")}
    else:
        coefficient = {k: sp.data[k] for k in ("l1", "l1_sides", "l2") if k in sp.data}
    return {"type": sp.kind, "label": sp.label, "V_m_s": sp.values["V"],
            "Fz_N": sp.values["Fz"], **{q: sp.values[q] for q in names},
            "coefficient": coefficient, "mode": sp.data.get("mode")}


@app.command()
def diagram(
    params: Annotated[str, typer.Option("--params", help="The two parameters, e.g. V,Fz.")]
    = "V,Fz",
    V: Annotated[str, typer.Option("--V", help="Window start:stop (m/s).")] = "0.5:200",
    Fz: Annotated[str, typer.Option("--Fz", help="Window start:stop, e.g. 0kN:700kN.")]
    = "10kN:700kN",
    gear: GearOpt = None,
    model: ModelOpt = None,
    out: Annotated[Path | None, typer.Option("--out", help="Write the curves (netCDF).")]
    = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Fig. 3-style plot.")] = None,
    ranges: Annotated[list[str] | None, typer.Option(
        "--range", help="Window of a gear parameter of --params, NAME=start:stop, e.g. "
        "phi=0deg:10deg (repeatable).")] = None,
    workers: Annotated[int, typer.Option("--workers", help="Processes for the SL and torus "
                                         "curves.")] = 2,
    reuse: Annotated[bool, typer.Option("--reuse/--no-reuse", help="Take stored curves "
                                        "that ended inside the window.")] = True,
    regions: Annotated[bool, typer.Option("--regions", help="Also the region map (from the "
                                          "curves and one-parameter diagrams; slower).")]
    = False,
    as_json: JsonOpt = False,
) -> None:
    """The two-parameter bifurcation set (Fig. 3): Hopf curves of straight rolling with
    their double-Hopf (HH) and degenerate-Hopf (DH) points, the fold-of-cycles (SL) curves
    born at DH and the torus curves born at HH."""
    from shimmylab.analyses.bifurcation_set import bifurcation_set
    from shimmylab.results import save_branches
    from shimmylab.units import parse_range

    m = _model(model)
    names = tuple(x.strip() for x in params.split(","))
    if len(names) != 2 or names[0] == names[1]:
        raise InputError("--params", params, "two different parameter names, e.g. V,Fz")
    for name in names:
        if name not in m.parameters:
            raise InputError("--params", params, f"names of parameters of the model "
                             f"{m.label}: {', '.join(m.parameters)}")
    window: dict[str, tuple[float, float]] = {}
    operating: dict[str, float] = {}
    for name, text, unit in (("V", V, "m/s"), ("Fz", Fz, "N")):
        try:  # the same ranges as every command: V >= 0.1 m/s, Fz >= 0
            value = _range_or_value(text, unit, name)
        except InputError as err:
            raise InputError(f"--{name}", text, err.allowed) from None
        if name in names:
            if not isinstance(value, tuple):
                raise InputError(f"--{name}", text, "a window start:stop")
            window[name] = value
        elif isinstance(value, tuple):
            raise InputError(f"--{name}", text, f"one value ({name} is not one of --params)")
        else:
            operating[name] = value
    for item in ranges or []:
        name, _, text = item.partition("=")
        name = name.strip()
        if name not in names or name in ("V", "Fz") or name not in m.param_specs:
            raise InputError("--range", item, "NAME=start:stop for a gear parameter of "
                             "--params, e.g. phi=0deg:10deg")
        lo, hi, _ = parse_range(text, m.param_specs[name].unit, name)
        window[name] = (lo, hi)
    for name in names:
        if name not in window:
            raise InputError("--range", ranges, f"a window {name}=start:stop")
    _workers(workers)
    _out_file(out, "--out", (".nc",))
    _out_file(plot, "--plot", PLOT_SUFFIXES)
    g = _gear(gear)  # every input is checked before the progress display starts
    if regions and names != ("V", "Fz"):
        raise InputError("--regions", True, "--params V,Fz (the region map is drawn in the "
                         "(V, Fz) plane)")
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                  console=_console(stderr=True), transient=True, disable=as_json) as bar:
        task = bar.add_task("Hopf curves")

        def report(line: str) -> None:
            bar.update(task, description=f"{line}; next: fold-of-cycles and torus curves")

        result = bifurcation_set(m, g, (names[0], names[1]), bounds=window,
                                 fixed=operating, workers=workers, reuse=reuse,
                                 report=report)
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
                         lambda tmp: ds.to_netcdf(tmp))
    if plot is not None:
        from shimmylab import plot as plots

        fig = (plots.region_map(ds, curves, points=points) if ds is not None
               else plots.two_parameter_diagram(curves, points))
        plots.save(fig, plot, parameter="--plot")
    data = {"model": m.label, "gear": g.name, "parameters": list(names),
            "window": {name: list(window[name]) for name in names},
            "operating": operating,
            "codimension_two_points": [_point_summary(sp, names) for sp in points],
            "curves": [_curve_summary(c, names) for c in curves],
            "reused_curves": result.reused, "failures": list(result.failures)}
    if region_summary is not None:
        data["regions"] = region_summary
    if as_json:
        _print_json(data)
        return
    from rich.table import Table

    from shimmylab.analyses.one_param import _spec, mu_scale

    def shown(name: str) -> str:
        spec = _spec(name)
        return str(getattr(spec, "display_unit", None) or spec.unit)

    table = Table("type", *(f"{q} ({shown(q)})" for q in names), "detail",
                  title="codimension-two points")
    for d in data["codimension_two_points"]:
        detail = (" and ".join(f"{f:.3f} Hz" for f in d["coefficient"]["frequencies_Hz"])
                  if d["type"] == "HH" else f"on the {d['mode']} curve")
        table.add_row(d["label"], *(f"{d[q] / mu_scale(q):.4f}" for q in names), detail)
    con = _console()
    con.print(table)
    kinds = {"hopf": "Hopf curve", "sl": "fold-of-cycles curve", "torus": "torus curve",
             "grazing": "grazing curve"}
    for c in data["curves"]:
        ends = f", ends at {' and '.join(c['ends_at'])}" if c["ends_at"] else ""
        extents = ", ".join(f"{q} {c[q + '_extent'][0] / mu_scale(q):.2f}–"
                            f"{c[q + '_extent'][1] / mu_scale(q):.2f} {shown(q)}"
                            for q in names)
        con.print(f"{kinds.get(c['type'], c['type'])} ({c['mode']}): "
                  f"{'closed' if c['closed'] else 'open'}, {extents}{ends}")
    if result.reused:
        con.print(f"({result.reused} curves taken from the store of an earlier run)")
    for label, share in (region_summary or {}).items():
        con.print(f"region {label}: {100 * share:.1f} % of the window")


def _station(gear: Path | None, station: str | None) -> Any:
    """The strut station: ``station`` (or the first) of the gear file's ``[[station]]``
    tables, or the derived strut tube when there is no gear file."""
    from shimmylab.structures import default_section

    if gear is None:
        if station is not None:
            raise InputError("--station", station, "a station of the gear file given by "
                             "--gear")
        return default_section()
    from shimmylab.io.gearfile import load_structure

    stations, _ = load_structure(gear)
    named = [s for s in stations if station is None or s.name == station]
    if not named:
        raise InputError("--station", station, "one of " + ", ".join(s.name for s in stations))
    return named[0]


def _limit_loads(axial: str | None, bending: str | None, torsion: str | None
                 ) -> dict[str, float] | None:
    """The three limit loads (SI) of the --limit-* options, or None when none is given."""
    limits = {name: text for name, text in (("N_axial", axial), ("M_x", bending),
                                            ("M_t", torsion)) if text is not None}
    if not limits:
        return None
    if len(limits) != 3:
        raise InputError("--limit-axial/--limit-bending/--limit-torsion", sorted(limits),
                         "all three limit loads, or none")
    units = {"N_axial": "N", "M_x": "N*m", "M_t": "N*m"}
    return {k: _quantity(t, units[k], k) for k, t in limits.items()}


LimitAxial = Annotated[str | None, typer.Option("--limit-axial", help="Limit axial load, "
                                                "e.g. 400kN.")]
LimitBending = Annotated[str | None, typer.Option("--limit-bending", help="Limit bending "
                                                  "moment, e.g. 80kN*m.")]
LimitTorsion = Annotated[str | None, typer.Option("--limit-torsion", help="Limit torsional "
                                                  "moment, e.g. 60kN*m.")]


@app.command()
def stress(
    V: Annotated[str, typer.Option("--V", help="Forward speed (m/s), e.g. 40.")] = "40",
    Fz: Annotated[str, typer.Option("--Fz", help="Vertical force, e.g. 150kN.")] = "150kN",
    gear: GearOpt = None,
    model: ModelOpt = None,
    station: Annotated[str | None, typer.Option("--station", help="Station of the gear "
                                                "file ([[station]] name); default the "
                                                "first, or the derived strut tube.")] = None,
    r_link: Annotated[str, typer.Option("--r-link", help="Torque-link lever arm, e.g. "
                                        "150mm.")] = "150mm",
    limit_axial: LimitAxial = None,
    limit_bending: LimitBending = None,
    limit_torsion: LimitTorsion = None,
    method: Annotated[str, typer.Option("--method", help="Mean-stress correction: swt, "
                                        "walker or goodman.")] = "swt",
    gamma: Annotated[float | None, typer.Option("--gamma", help="Walker exponent.")] = None,
    scatter: Annotated[float, typer.Option("--scatter", help="Life scatter factor.")] = 3.0,
    plot: Annotated[Path | None, typer.Option("--plot", help="Stresses over time at the "
                                              "critical angle.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Shimmy stress analysis at one operating point: the motion the gear settles to, its
    internal loads, the stresses round the strut station, margins against limit loads and
    the fatigue damage rate and safe life."""
    import numpy as np

    from shimmylab.analyses.stress import shimmy_stress

    m = _model(model)
    g = _gear(gear)
    v = _quantity(V, "m/s", "V")
    fz = _quantity(Fz, "N", "Fz")
    r = _quantity(r_link, "m", "r_link")
    if not r > 0:
        raise InputError("--r-link", r_link, "a lever arm > 0 m")
    section = _station(gear, station)
    limit_loads = _limit_loads(limit_axial, limit_bending, limit_torsion)
    _out_file(plot, "--plot", PLOT_SUFFIXES)
    from shimmylab.structures.fatigue import check_mean_stress

    note = check_mean_stress(method, gamma)  # refuses a bad --gamma whatever the method
    if note:
        typer.echo(f"warning: {note}", err=True)
    report = shimmy_stress(v, fz, model=m, gear=g, section=section, r_link_m=r,
                           limit_loads=limit_loads, method=method, gamma=gamma,
                           scatter=scatter)
    data = {"model": m.label, "gear": g.name, **report.as_dict()}
    if plot is not None:
        from shimmylab import plot as plots

        plots.save(plots.stress_history(report), plot, parameter="--plot")
    if as_json:
        _print_json(data)
        return
    con = _console()
    con.print(f"{report.motion} at V = {v:g} m/s, Fz = {fz / 1e3:g} kN"
              + (f", {report.frequency_Hz:.3f} Hz" if report.frequency_Hz > 0 else ""))
    for name, d in report.loads.items():
        unit = _kilo_unit(name)
        con.print(f"  {name:10s} amplitude {d['amplitude'] / 1e3:9.3f}  mean "
                  f"{d['mean'] / 1e3:9.3f}  peak {d['peak'] / 1e3:9.3f} {unit}")
    con.print(f"station {report.station} ({report.material}): von Mises max "
              f"{report.von_mises_max_Pa / 1e6:.1f} MPa at θc = "
              f"{np.degrees(report.critical_angle_rad):.1f}°, shear max "
              f"{report.tau_max_Pa / 1e6:.1f} MPa")
    if report.margins:
        con.print(f"margins: yield at limit {report.margins['MS_yield']:+.3f}, ultimate at "
                  f"1.5 × limit {report.margins['MS_ultimate']:+.3f}")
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


def _kilo_unit(load: str) -> str:
    """The unit of an internal load in kilo (``"kN m"`` for a moment, ``"kN"`` for a
    force), from the table of the structural loads."""
    from shimmylab.structures import loads

    unit = getattr(loads, "COMPONENTS", {}).get(load, "")
    return "kN m" if "m" in unit else "kN"


@app.command("stress-map")
def stress_map_(
    V: Annotated[str, typer.Option("--V", help="start:stop[:count] (m/s).")] = "5:200:50",
    Fz: Annotated[str, typer.Option("--Fz", help="start:stop[:count], e.g. "
                                    "20kN:700kN:50.")] = "20kN:700kN:50",
    gear: GearOpt = None,
    model: ModelOpt = None,
    station: Annotated[str | None, typer.Option("--station", help="Station of the gear "
                                                "file.")] = None,
    scatter: Annotated[float, typer.Option("--scatter", help="Life scatter factor.")] = 3.0,
    limit_axial: LimitAxial = None,
    limit_bending: LimitBending = None,
    limit_torsion: LimitTorsion = None,
    workers: Annotated[int, typer.Option("--workers", help="Processes.")] = 2,
    out: Annotated[Path | None, typer.Option("--out", help="Write the map (netCDF).")]
    = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Contour plot of the safe "
                                              "life over the bifurcation curves.")] = None,
    curves: Annotated[bool, typer.Option("--curves/--no-curves", help="Draw the stored or "
                                         "computed bifurcation curves on the plot.")]
    = True,
    as_json: JsonOpt = False,
) -> None:
    """Stress amplitude, peak von Mises stress and safe life of the shimmy of each of the
    model's oscillatory modes over a (V, Fz) grid, every attractor in a multistable region."""
    import numpy as np

    from shimmylab.analyses.stress_map import stress_map
    from shimmylab.units import parse_range

    m = _model(model)
    g = _gear(gear)
    v_lo, v_hi, v_n = parse_range(V, "m/s", "V")
    f_lo, f_hi, f_n = parse_range(Fz, "N", "Fz")
    _workers(workers)
    _out_file(out, "--out", (".nc",))
    _out_file(plot, "--plot", PLOT_SUFFIXES)
    section = _station(gear, station)
    limits = _limit_loads(limit_axial, limit_bending, limit_torsion)
    ds = stress_map(m, g, V=(v_lo, v_hi, int(v_n or 50)), Fz=(f_lo, f_hi, int(f_n or 50)),
                    section=section, scatter=scatter, workers=workers, limit_loads=limits)
    if out is not None:
        from shimmylab.results import atomic_write

        atomic_write(out, lambda tmp: ds.to_netcdf(tmp), "--out")
    if plot is not None:
        from shimmylab import plot as plots

        drawn: list[Any] = []
        points: list[Any] = []
        if curves and len(m.oscillatory_groups) >= 2:  # curves of the (V, Fz) plane
            from shimmylab.analyses.bifurcation_set import bifurcation_set

            bs = bifurcation_set(m, g, bounds={"V": (v_lo, v_hi), "Fz": (f_lo, f_hi)},
                                 workers=workers, criticality=False)
            drawn, points = bs.curves, bs.points
        plots.save(plots.stress_map(ds, drawn, points), plot, parameter="--plot")
    life = ds["seconds_to_failure"].values
    mot = ds["motion"].values
    data: dict[str, Any] = {"model": m.label, "gear": g.name,
                            "grid": {"V_m_s": [v_lo, v_hi, int(ds.sizes["V"])],
                                     "Fz_N": [f_lo, f_hi, int(ds.sizes["Fz"])]},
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
    if as_json:
        _print_json(data)
        return
    con = _console()
    for family in ds["family"].values:
        d = data[f"{family}_shimmy"]
        if d["points"]:
            con.print(f"{family} shimmy at {d['points']} points: shortest safe life "
                      f"{d['shortest_safe_life_s']:.3g} s, largest von Mises "
                      f"{d['largest_von_mises_Pa'] / 1e6:.1f} MPa")
    families = " and ".join(str(f) for f in ds["family"].values)
    con.print(f"bistable ({families}): {data['bistable_points']} points")


def _rake_parameter(m: Any) -> str:
    """The gear parameter of ``m`` that its ParamSpec calls the rake angle."""
    for name, spec in m.param_specs.items():
        if "rake" in spec.description.lower():
            return str(name)
    raise InputError("--model", m.label, "a model with a rake-angle parameter (a ParamSpec "
                     "described as 'rake angle')")


@app.command()
def rake(
    phi: Annotated[str, typer.Option("--phi", help="Rake-angle range, e.g. 0deg:10deg.")]
    = "0deg:10deg",
    Fz: Annotated[str, typer.Option("--Fz", help="Vertical force at which the Hopf curve of "
                                    "the first oscillatory mode is found, e.g. 150kN.")]
    = "150kN",
    gear: GearOpt = None,
    model: ModelOpt = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Fig. 6b-style plot.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Hmin_t and Hmax_t, the leftmost and rightmost points of the Hopf isola of the model's
    first oscillatory mode (torsional for the 2009 gear), continued in the rake angle φ
    (Fig. 6b), each with a straight-line fit of V(φ) over the part that is a graph over φ: a
    curve that turns back in φ ends there (a turning point, reported with the range fitted),
    and a poor fit (R² < 0.99) is warned about."""
    import numpy as np

    from shimmylab.analyses.one_param import equilibrium_branch
    from shimmylab.analyses.two_param import extremum_fit, hopf_curve, hopf_extremum_curve
    from shimmylab.units import parse_range

    m = _model(model)
    g = _gear(gear)
    rake_name = _rake_parameter(m)
    spec = m.param_specs[rake_name]
    lo, hi, _ = parse_range(phi, spec.unit, rake_name)
    _out_file(plot, "--plot", PLOT_SUFFIXES)
    spec.check(lo)
    spec.check(hi)
    fz = _quantity(Fz, "N", "Fz")
    mode = m.oscillatory_groups[0]  # the mode whose Hopf isola the paper's Fig. 6b follows
    eq = equilibrium_branch(m, g, "V", 0.5, 300.0, Fz=fz)
    tors = [h for h in eq.of_kind("H") if h.data.get("mode") == mode]
    if not tors:
        raise InputError("--Fz", Fz, f"a force at which {g.name} has a {mode} Hopf point in "
                         "0.5-300 m/s")
    ht = hopf_curve(m, g, tors[-1])
    missing = [lab for lab in ("Vmin1", "Vmax1") if lab not in {q.label for q in ht.special_points}]
    if missing:
        raise InputError("--Fz", Fz, f"a force on a {mode} Hopf curve of {g.name} with a "
                         "leftmost and a rightmost point in V (an isola, as Fig. 6b follows); "
                         f"this curve has no {' or '.join(missing)} in 0.5-300 m/s, "
                         f"{ht['Fz'].min() / 1e3:.4g}-{ht['Fz'].max() / 1e3:.4g} kN")
    out: dict[str, dict[str, Any]] = {}
    for name, label in (("Hmin_t", "Vmin1"), ("Hmax_t", "Vmax1")):
        # beyond a turning point in φ the curve is no graph over φ: it is not followed
        e = hopf_extremum_curve(m, g, ht, label, rake_name, lo, hi, stop_at_turn=True)
        out[name] = {"phi_rad": e[rake_name], "V_m_s": e["V"], "Fz_N": e["Fz"],
                     **extremum_fit(e, name)}
    warnings = [w for d in out.values() for w in d["warnings"]]
    turns = [d["turning_points"] for d in out.values()]
    if all(turns) and np.allclose([t[0]["phi_rad"] for t in turns], turns[0][0]["phi_rad"],
                                  rtol=1e-6) and np.allclose(
            [t[0]["V_m_s"] for t in turns], turns[0][0]["V_m_s"], rtol=1e-6):
        t0 = turns[0][0]
        warnings.append(f"Hmin_t and Hmax_t meet at φ = {np.degrees(t0['phi_rad']):.4f}° (V = "
                        f"{t0['V_m_s']:.4f} m/s, Fz = {t0['Fz_N'] / 1e3:.4g} kN): there the "
                        f"{mode} Hopf isola has shrunk to zero width in V")
    if plot is not None:
        from shimmylab import plot as plots

        plots.save(plots.rake_study(out), plot, parameter="--plot")
    if as_json:
        _print_json({"model": m.label, "gear": g.name, **out, "warnings": warnings})
        return
    from rich.markup import escape

    con = _console()
    for name, d in out.items():
        a, b = d["fit_phi_range_rad"]
        fit = (f"slope {d['slope_m_s_per_deg']:.3f} m/s per degree, R² {d['r_squared']:.4f}"
               if d["r_squared"] is not None else "no fit")
        # (followed up to its turning points, the curve is the graph that was fitted)
        con.print(f"{name}: V = {d['V_m_s'][0]:.3f} m/s at φ = {np.degrees(a):.2f}° to "
                  f"{d['V_m_s'][-1]:.3f} m/s at {np.degrees(b):.2f}°, {fit} (fitted on φ in "
                  f"[{np.degrees(a):.2f}°, {np.degrees(b):.2f}°], {d['fit_points']} points)")
    for w in warnings:
        con.print(escape(f"warning: {w}"))


@app.command()
def demo(
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("shimmylab-demo"),
    gear: GearOpt = None,
    model: ModelOpt = None,
) -> None:
    """Main job on a gear (default: the model's first preset, Table 1 for thota2009): time
    series, stability map, Hopf points, one-parameter diagrams."""
    from shimmylab.demo import run_demo

    m, g = _model(model), _gear(gear)
    _out_folder(out)
    run_demo(g, out, _console(), model=m)


# --------------------------------------------------------------------------- more commands
# each module registers its commands on app when imported
for _module in ("damper", "models", "paper", "report", "scenario", "sensitivity", "sweep"):
    import_module(f"shimmylab.commands.{_module}")


# --------------------------------------------------------------------------- entry point
def _error(text: str) -> None:
    """Print one error line on stderr (control characters escaped, length bounded)."""
    from shimmylab.errors import printable

    typer.echo(printable(text, limit=2000), err=True)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI.  Bad input or an unwritable output → one line on stderr and exit code
    2; Ctrl-C, SIGTERM or SIGHUP → one line and exit code 130 (finished work is kept, no
    temporary file or process is left); an internal error → one line and exit code 70
    (``SHIMMYLAB_DEBUG=1`` shows the traceback)."""
    import os

    from shimmylab._processes import terminate_as_interrupt

    for stream in (sys.stdout, sys.stderr):  # never fail on printing a strange file name
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            try:
                reconfigure(errors="backslashreplace")
            except (ValueError, OSError):
                pass
    try:
        with terminate_as_interrupt():
            result = app(args=argv, standalone_mode=False)
    except InputError as err:
        _error(f"error: {err}")
        return err.exit_code
    except typer.Exit as err:
        return int(err.exit_code)
    except typer.Abort as err:  # click turns Ctrl-C into Abort
        cause = err.__cause__ or err.__context__
        _error(f"interrupted ({cause.args[0]})" if isinstance(cause, KeyboardInterrupt)
               and cause.args else "interrupted")
        return 130
    except (KeyboardInterrupt, _Interrupted) as err:
        _error(f"interrupted ({err.args[0]})" if err.args else "interrupted")
        return 130
    except typer.TyperException as err:  # usage errors of the command-line parser
        message = err.format_message()  # type: ignore[attr-defined]
        if type(err).__name__ == "NoArgsIsHelpError":
            typer.echo(message)
            return 0
        _error("error: " + " ".join(message.split()))
        return 2
    except RecursionError:
        _error("error: input nested too deeply to be read")
        return 2
    except MemoryError:
        _error("error: out of memory (reduce the size of the grid, sweep or time span)")
        return 2
    except Exception as err:
        if os.environ.get("SHIMMYLAB_DEBUG"):
            raise
        where = ""
        tb = err.__traceback__
        while tb is not None:
            frame = tb.tb_frame
            where = f" at {Path(frame.f_code.co_filename).name}:{tb.tb_lineno}"
            tb = tb.tb_next
        _error(f"internal error: {type(err).__name__}: {err}{where} (a bug of shimmylab: "
               "please report it; SHIMMYLAB_DEBUG=1 shows the traceback)")
        return 70
    return result if isinstance(result, int) else 0


if __name__ == "__main__":
    # run as a module: the study commands register on the imported shimmylab.cli, not on
    # this __main__ copy
    from shimmylab.cli import main as _main

    sys.exit(_main())
