"""``shimmylab stability``: the eigenmodes of straight rolling at one operating point."""

from __future__ import annotations

from typing import Annotated, Any

import typer

from shimmylab.cli.options import GearOpt, JsonOpt, ModelOpt, gear_of, model_of, quantity
from shimmylab.cli.output import console, emit


def mode_rows(modes: Any) -> list[dict[str, Any]]:
    """One record per eigenmode (conjugates left out): eigenvalue, frequency, damping."""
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


def command(
    V: Annotated[str, typer.Option("--V", help="Forward velocity, e.g. 40.")],
    Fz: Annotated[str, typer.Option("--Fz", help="Vertical force, e.g. 150kN.")],
    gear: GearOpt = None,
    model: ModelOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Eigenmodes of straight rolling at one operating point (frequency, damping, mode)."""
    from shimmylab.analyses.stability import modes

    m, g = model_of(model), gear_of(gear)
    v, fz = quantity(V, "m/s", "V"), quantity(Fz, "N", "Fz")
    result = modes(m, m.param_vector(g, v, fz))
    rows = mode_rows(result)

    def show(_: Any) -> None:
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
        console().print(table)

    emit({"V_m_s": v, "Fz_N": fz, "model": m.label, "gear": g.name,
          "straight_rolling_stable": bool(result.stable), "modes": rows}, as_json, show)
