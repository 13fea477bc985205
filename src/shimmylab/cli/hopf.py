"""``shimmylab hopf``: the linear Hopf points of straight rolling in V at fixed Fz."""

from __future__ import annotations

from typing import Annotated, Any

import typer

from shimmylab.cli.options import GearOpt, JsonOpt, ModelOpt, gear_of, model_of, quantity
from shimmylab.cli.output import console, emit


def command(
    Fz: Annotated[str, typer.Option("--Fz", help="Vertical force, e.g. 150kN.")],
    V: Annotated[str, typer.Option(
        "--V", help="Velocity window start:stop in m/s.")] = "0.5:300",
    gear: GearOpt = None,
    model: ModelOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Linear Hopf points of straight rolling in V at fixed Fz (V, frequency, mode)."""
    from shimmylab.analyses.stability import linear_hopf_points
    from shimmylab.units import parse_range

    m, g = model_of(model), gear_of(gear)
    fz = quantity(Fz, "N", "Fz")
    lo, hi, _ = parse_range(V, "m/s", "V")
    quantity(str(lo), "m/s", "V")
    points = linear_hopf_points(m, g, fz, lo, hi)

    def show(_: Any) -> None:
        from rich.table import Table

        table = Table("V (m/s)", "frequency (Hz)", "mode", "crossing",
                      title=f"linear Hopf points at Fz = {fz / 1e3:g} kN")
        for h in points:
            table.add_row(f"{h.V:.6f}", f"{h.frequency_Hz:.4f}",
                          h.mode + ("" if h.mode_certain else "?"),
                          "destabilising" if h.crossing > 0 else "stabilising")
        con = console()
        con.print(table)
        if not all(h.mode_certain for h in points):
            con.print("? no point of this Hopf curve names its mode unambiguously: named "
                      "by energy share at the Hopf point")

    emit({"Fz_N": fz, "model": m.label, "gear": g.name, "V_window_m_s": [lo, hi],
          "hopf_points": [h.as_dict() for h in points]}, as_json, show)
