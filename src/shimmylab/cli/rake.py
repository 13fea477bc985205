"""``shimmylab rake``: the extremes of the torsional Hopf isola continued in the rake angle
(Fig. 6b)."""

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
    gear_of,
    model_of,
    out_file,
    quantity,
)
from shimmylab.cli.output import console, emit
from shimmylab.errors import InputError


def rake_parameter(m: Any) -> str:
    """The gear parameter of ``m`` that its ParamSpec calls the rake angle."""
    for name, spec in m.param_specs.items():
        if "rake" in spec.description.lower():
            return str(name)
    raise InputError("model", m.label, "a model with a rake-angle parameter (a ParamSpec "
                     "described as 'rake angle')")


def _si_fit(fit: dict[str, Any]) -> dict[str, Any]:
    """The straight-line fit with its slope in SI (m/s per rad, not per degree)."""
    out = dict(fit)
    slope = out.pop("slope_m_s_per_deg", None)
    out["slope_m_s_per_rad"] = None if slope is None else slope * 180.0 / math.pi
    return out


def command(
    phi: Annotated[str, typer.Option(
        "--phi", help="Rake-angle range, e.g. 0deg:10deg.")] = "0deg:10deg",
    Fz: Annotated[str, typer.Option(
        "--Fz", help="Vertical force at which the Hopf curve of the first oscillatory mode is "
        "found, e.g. 150kN.")] = "150kN",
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

    m = model_of(model)
    g = gear_of(gear)
    rake_name = rake_parameter(m)
    spec = m.param_specs[rake_name]
    lo, hi, _ = parse_range(phi, spec.unit, "phi")
    out_file(plot, "plot", PLOT_SUFFIXES)
    spec.check(lo)
    spec.check(hi)
    fz = quantity(Fz, "N", "Fz")
    mode = m.oscillatory_groups[0]  # the mode whose Hopf isola the paper's Fig. 6b follows
    eq = equilibrium_branch(m, g, "V", 0.5, 300.0, Fz=fz)
    tors = [h for h in eq.of_kind("H") if h.data.get("mode") == mode]
    if not tors:
        raise InputError("Fz", Fz, f"a force at which {g.name} has a {mode} Hopf point in "
                         "0.5-300 m/s")
    ht = hopf_curve(m, g, tors[-1])
    missing = [lab for lab in ("Vmin1", "Vmax1")
               if lab not in {q.label for q in ht.special_points}]
    if missing:
        raise InputError("Fz", Fz, f"a force on a {mode} Hopf curve of {g.name} with a "
                         "leftmost and a rightmost point in V (an isola, as Fig. 6b follows); "
                         f"this curve has no {' or '.join(missing)} in 0.5-300 m/s, "
                         f"{ht['Fz'].min() / 1e3:.4g}-{ht['Fz'].max() / 1e3:.4g} kN")
    out: dict[str, dict[str, Any]] = {}
    for name, label in (("Hmin_t", "Vmin1"), ("Hmax_t", "Vmax1")):
        # beyond a turning point in φ the curve is no graph over φ: it is not followed
        e = hopf_extremum_curve(m, g, ht, label, rake_name, lo, hi, stop_at_turn=True)
        out[name] = {"phi_rad": e[rake_name], "V_m_s": e["V"], "Fz_N": e["Fz"],
                     **_si_fit(extremum_fit(e, name))}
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

        plots.save(plots.rake_study(out), plot)

    def show(_: Any) -> None:
        from rich.markup import escape

        con = console()
        for name, d in out.items():
            a, b = d["fit_phi_range_rad"]
            slope = d["slope_m_s_per_rad"]
            fit = (f"slope {slope * math.pi / 180:.3f} m/s per degree, R² "
                   f"{d['r_squared']:.4f}" if d["r_squared"] is not None and slope is not None
                   else "no fit")
            # (followed up to its turning points, the curve is the graph that was fitted)
            con.print(f"{name}: V = {d['V_m_s'][0]:.3f} m/s at φ = {np.degrees(a):.2f}° to "
                      f"{d['V_m_s'][-1]:.3f} m/s at {np.degrees(b):.2f}°, {fit} (fitted on φ "
                      f"in [{np.degrees(a):.2f}°, {np.degrees(b):.2f}°], {d['fit_points']} "
                      "points)")
        for w in warnings:
            con.print(escape(f"warning: {w}"))

    emit({"model": m.label, "gear": g.name, **out, "warnings": warnings}, as_json, show)
