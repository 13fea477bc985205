"""``shimmylab scenario``: a simulation along an operating profile V(t), Fz(t) with kicks:
shimmy onsets and stops, peak loads and fatigue damage."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Any

import typer

from shimmylab.cli.options import GearOpt, JsonOpt, ModelOpt, gear_of, model_of, out_folder
from shimmylab.cli.output import console, emit, unit_key
from shimmylab.errors import InputError

# units of the settings of the built-in profiles (see shimmylab.analyses.scenario)
_SETTING_UNITS = {
    "taxi": {"V": "m/s", "Fz": "N", "duration": "s"},
    "takeoff": {"V0": "m/s", "V_R": "m/s", "accel": "m/s**2", "Fz_static": "N", "Fz_R": "N"},
    "landing": {"V_td": "m/s", "V_taxi": "m/s", "decel": "m/s**2", "Fz_static": "N",
                "Fz_brake": "N", "Fz_td": "N", "t_derotation": "s", "t_release": "s",
                "t_taxi": "s"},
}


def _settings(profile: str, items: list[str]) -> dict[str, float]:
    from shimmylab.units import parse_assignments, parse_quantity

    units = _SETTING_UNITS[profile]
    out: dict[str, float] = {}
    for item in items:
        for name, text in parse_assignments(item, "settings").items():
            if name not in units:
                raise InputError("settings", name, f"a setting of the {profile} profile: "
                                 f"{', '.join(units)}")
            out[name] = parse_quantity(text, units[name], f"settings {name}")
    return out


def _write_folder(out: Path, write: Any) -> None:
    """Call ``write(tmp_dir)`` on a temporary sibling of ``out``, then move it onto ``out``
    (an existing folder is replaced only after the new one is complete)."""
    from shimmylab.results import atomic_folder

    with atomic_folder(out) as tmp:
        write(tmp)


def _diagram(m: Any, gear: Any, regions: bool) -> tuple[list[Any], list[Any], Any]:
    """Curves, codimension-two points and (with ``regions``) the region map of (V, Fz)."""
    from shimmylab.analyses import two_param

    if not regions:
        curves = two_param.hopf_curves(m, gear, ("V", "Fz"))
        return curves, two_param.codim2_points(curves), None

    from shimmylab.analyses.bifurcation_set import bifurcation_set, stored_region_map

    workers = os.cpu_count() or 1
    result = bifurcation_set(m, gear, ("V", "Fz"), workers=workers)
    ds = stored_region_map(m, gear, result.curves, result.window, workers=workers)
    return result.curves, result.points, ds


def command(
    profile: Annotated[str, typer.Argument(
        metavar="PROFILE", help="The operating profile: taxi, takeoff, landing, or table (with "
        "--table).", show_default=False)],
    table: Annotated[Path | None, typer.Option(
        "--table", help="CSV (header t [s],V [m/s],Fz [N]) or TOML ([scenario] t, V, Fz) "
        "file.")] = None,
    settings: Annotated[list[str] | None, typer.Option(
        "--set", help="Profile setting, e.g. accel=2 or 'V_R=75 m/s' (repeatable).")] = None,
    kick: Annotated[list[str] | None, typer.Option(
        "--kick", help="Disturbance, e.g. 't=2s,torsional_impulse=5': keys t, the model's "
        "states (a jump, in their units) and <group>_impulse (N m s) of its oscillatory "
        "groups; repeatable.")] = None,
    t_end: Annotated[str | None, typer.Option(
        "--t-end", help="End time (s); default the profile's end.")] = None,
    x0: Annotated[str, typer.Option(
        "--x0", help="Initial state, e.g. psi=0.001 (others at straight rolling); default "
        "straight rolling with the leading oscillatory coordinate displaced by 1e-3.")] = "",
    threshold: Annotated[str | None, typer.Option(
        "--threshold", help="Onset threshold: a value for the model's first oscillatory "
        "group (default 0.1 deg), or group=value pairs, e.g. 'lateral=0.05deg'.")] = None,
    psi_threshold: Annotated[str | None, typer.Option(
        "--psi-threshold", hidden=True, help="Earlier name of --threshold VALUE.")] = None,
    gear: GearOpt = None,
    model: ModelOpt = "thota2009",
    out: Annotated[Path | None, typer.Option(
        "--out", help="Folder for history.nc, scenario.json and the plots.")] = None,
    regions: Annotated[bool, typer.Option(
        "--regions/--no-regions", help="Draw the path over the region map and the full "
        "bifurcation set (slow the first time) or over the Hopf curves only.")] = True,
    as_json: JsonOpt = False,
) -> None:
    """Simulate an operating scenario with V(t), Fz(t) and kicks; report shimmy onsets and
    stops, peak loads and fatigue damage."""
    from shimmylab.analyses import scenario as sc
    from shimmylab.units import parse_assignments, parse_quantity

    m = model_of(model)
    g = gear_of(gear)
    out_folder(out)
    kicks = [sc.parse_kick(k, m) for k in kick or []]
    if profile == "table":
        if table is None:
            raise InputError("table", None, "a CSV or TOML file for the profile 'table'")
        if settings:
            raise InputError("settings", settings, "settings of a built-in profile, not a table")
        prof, listed = sc.read_table(table, m)
        kicks = listed + kicks
    elif profile in sc.PROFILES:
        if table is not None:
            raise InputError("table", str(table), "only with the profile 'table'")
        prof = sc.make_profile(profile, **_settings(profile, settings or []))
    else:
        raise InputError("profile", profile, "taxi, takeoff, landing or table")
    units = {s.name: s.unit for s in m.states}
    init = {}
    for name, text in parse_assignments(x0, "x0").items():
        if name not in units:
            raise InputError("x0", name, f"a state of {m.name}: {', '.join(units)}")
        init[name] = parse_quantity(text, units[name], f"x0 {name}")
    first, per_group = _thresholds(m, threshold, psi_threshold)
    result = sc.run_scenario(
        prof, gear=g, model=m, x0=init or None, kicks=kicks,
        t_end=None if t_end is None else parse_quantity(t_end, "s", "t_end"),
        threshold=first, thresholds=per_group)
    summary = result.summary()
    if out is not None:
        from shimmylab import plot as plots
        from shimmylab._json import dumps
        from shimmylab.plot import scenario as scplot

        curves, points, ds = _diagram(m, g, regions)

        def write(folder: Path) -> None:
            result.to_netcdf(folder / "history.nc")
            doc = {**summary, "table": {"t_s": prof.t.tolist(), "V_m_s": prof.V.tolist(),
                                        "Fz_N": prof.Fz.tolist()}}
            (folder / "scenario.json").write_text(dumps(doc), encoding="utf-8")
            for ext in ("png", "svg"):
                plots.save(scplot.history(result), folder / f"history.{ext}")
                plots.save(scplot.path(result, curves, points, ds), folder / f"path.{ext}")

        _write_folder(out, write)
    emit(summary_json(m, summary), as_json, lambda _: _print_summary(result, out))


def summary_json(m: Any, summary: dict[str, Any]) -> dict[str, Any]:
    """The scenario's summary with every dimensional number under a key with its unit:
    peak loads (``M_t_N_m``) and kicks (``t_s``, ``psi_rad``, ``torsional_impulse_N_m_s``)."""
    from shimmylab.cli.stress import load_units

    data = dict(summary)
    loads = load_units(m)
    data["peak_loads"] = {unit_key(k, loads.get(k, "SI")): v
                          for k, v in data.pop("peak_loads_SI", {}).items()}
    units = {s.name: s.unit for s in m.states}
    units.update({f"{g}_impulse": "N*m*s" for g in m.oscillatory_groups})
    units["t"] = "s"
    data["kicks"] = [{unit_key(k, units.get(k, "SI")): v for k, v in kick.items()}
                     for kick in data.get("kicks", [])]
    return data


def _thresholds(m: Any, text: str | None, legacy: str | None
                ) -> tuple[float, dict[str, float]]:
    """``--threshold``: a bare value (the first oscillatory group's) or group=value pairs,
    each in the unit of the group's leading coordinate."""
    from shimmylab.analyses.scenario import DEFAULT_THRESHOLD
    from shimmylab.units import parse_assignments, parse_quantity

    if legacy is not None:
        if text is not None:
            raise InputError("psi_threshold", legacy, "only one of --threshold and "
                             "--psi-threshold (its earlier name)")
        text = legacy
    if text is None:
        return DEFAULT_THRESHOLD, {}
    groups = m.oscillatory_groups
    if "=" not in text:
        unit = m.states[m.groups[groups[0]][0]].unit if groups else "rad"
        return parse_quantity(text, unit, "threshold"), {}
    out = {}
    for g, value in parse_assignments(text, "threshold").items():
        if g not in groups:
            raise InputError("threshold", g, f"an oscillatory group of model {m.name}: "
                             f"{', '.join(groups) or 'none'}")
        out[g] = parse_quantity(value, m.states[m.groups[g][0]].unit, f"threshold {g}")
    return DEFAULT_THRESHOLD, out


def _print_summary(result: Any, out: Path | None) -> None:
    import math

    from rich.table import Table
    from rich.text import Text

    con = console()
    head = f"scenario {result.profile.name}"
    con.print(Text.assemble(
        (head, "bold"),
        f" ({result.model.name}, gear {result.gear.name}): t = {result.t[0]:g}…"
        f"{result.t[-1]:g} s, V {result.V.min():.1f}–{result.V.max():.1f} m/s, "
        f"Fz {result.Fz.min() / 1e3:.1f}–{result.Fz.max() / 1e3:.1f} kN, "
        f"{len(result.kicks_applied)} kicks, {result.nfev} evaluations, "
        f"{result.runtime_s:.2f} s: {result.status}"))
    if result.events:
        table = Table("event", "mode", "t (s)", "V (m/s)", "Fz (kN)", "straight rolling")
        for e in result.events:
            table.add_row(e.kind, e.mode, f"{e.t:.3f}", f"{e.V:.2f}", f"{e.Fz / 1e3:.1f}",
                          "unstable" if e.linearly_unstable else "stable")
        con.print(table)
    else:
        model = result.model
        unit = {g: model.states[model.groups[g][0]].unit for g in result.thresholds}
        th = ", ".join(f"{m} {math.degrees(v):.3g}°" if unit[m] == "rad" else
                       f"{m} {v:.3g} {unit[m]}" for m, v in result.thresholds.items())
        con.print(f"no shimmy: no mode amplitude reached its threshold ({th})")
    units = {q.name: q.unit for q in result.model.outputs}
    units.update({"M_t": "N*m", "M_x": "N*m", "M_y": "N*m", "F_link": "N", "N_axial": "N"})
    con.print("peak loads: " + ", ".join(
        f"{k} {v / 1e3:.2f} {'kN m' if units.get(k) == 'N*m' else 'kN'}"
        for k, v in result.peak_loads.items()))
    con.print(f"von Mises max {result.von_mises_max_Pa / 1e6:.1f} MPa at t = "
              f"{result.critical_time_s:.3f} s; fatigue damage {result.damage:.3g} "
              f"({result.section}, {result.material})")
    if not result.success:
        con.print(f"note: {result.message}")
    if out is not None:
        con.print(f"written: {out}/history.nc, scenario.json, history.png/svg, path.png/svg")
