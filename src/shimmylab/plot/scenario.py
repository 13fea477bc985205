"""Figures of an operating scenario (:mod:`shimmylab.analyses.scenario`).

:func:`history` draws the time history with the shimmy onsets and stops marked;
:func:`path` draws the scenario's path through the (V, Fz) plane over the two-parameter
diagram (or the region map), coloured by the shimmy amplitude.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.plot import MODE_COLOURS, _figure, region_map, two_parameter_diagram

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.figure import Figure

    from shimmylab.analyses.scenario import ScenarioResult

__all__ = ["history", "path", "relative_amplitude"]


def relative_amplitude(result: ScenarioResult) -> np.ndarray:
    """The larger of each mode's amplitude divided by its onset threshold, shape (N,)."""
    ratios = [a / result.thresholds[m] for m, a in result.amplitude.items()]
    return np.max(np.stack(ratios), axis=0)


def _mark_events(ax: Any, result: ScenarioResult) -> None:
    for e in result.events:
        ax.axvline(e.t, color=MODE_COLOURS.get(e.mode, "k"), lw=1.0,
                   ls="-" if e.kind == "onset" else "--")
    for t, _, _ in result.kicks_applied:
        ax.axvline(t, color="0.5", lw=0.8, ls=":")


def history(result: ScenarioResult, title: str | None = None) -> Figure:
    """Time history: V (m/s) and Fz (kN); ψ (deg) with the torsional amplitude; δ* (mm)
    with the lateral amplitude; torsional and bending moments (kN m).  Onsets are solid,
    stops dashed vertical lines in the mode's colour, kicks dotted grey."""
    fig, axes = _figure(4, 1, figsize=(8.0, 8.5), sharex=True)
    t = result.t
    ax = axes[0]
    ax.plot(t, result.V, color="k", lw=1.2, label="V")
    ax.set_ylabel("V (m/s)")
    twin = ax.twinx()
    twin.plot(t, result.Fz / 1e3, color="tab:green", lw=1.2, label="Fz")
    twin.set_ylabel("Fz (kN)", color="tab:green")
    ax = axes[1]
    ax.plot(t, np.degrees(result["psi"]), color="k", lw=0.5)
    if "torsional" in result.amplitude:
        ax.plot(t, np.degrees(result.amplitude["torsional"]), color=MODE_COLOURS["torsional"],
                lw=1.0, label="torsional amplitude")
        ax.axhline(np.degrees(result.thresholds["torsional"]), color="0.4", lw=0.6, ls=":")
        ax.legend(loc="upper left", fontsize=8)
    ax.set_ylabel("ψ (deg)")
    ax = axes[2]
    if "delta" in result.model.state_names:
        lg = result.gear.lg
        ax.plot(t, 1e3 * lg * np.sin(result["delta"]), color="k", lw=0.5)
        if "lateral" in result.amplitude:
            ax.plot(t, 1e3 * lg * np.sin(result.amplitude["lateral"]),
                    color=MODE_COLOURS["lateral"], lw=1.0, label="lateral amplitude")
            ax.axhline(1e3 * lg * np.sin(result.thresholds["lateral"]), color="0.4", lw=0.6,
                       ls=":")
            ax.legend(loc="upper left", fontsize=8)
        ax.set_ylabel("δ* (mm)")
    else:
        ax.plot(t, 1e3 * result["lam"], color="k", lw=0.5)
        ax.set_ylabel("λ (mm)")
    ax = axes[3]
    ax.plot(t, result.loads.M_t / 1e3, color=MODE_COLOURS["torsional"], lw=0.5, label="M_t")
    ax.plot(t, result.loads.M_x / 1e3, color=MODE_COLOURS["lateral"], lw=0.5, label="M_x")
    ax.set_ylabel("moment (kN m)")
    ax.set_xlabel("t (s)")
    ax.legend(loc="upper left", fontsize=8)
    for a in axes:
        a.grid(alpha=0.3)
        _mark_events(a, result)
    axes[0].set_title(title or f"scenario {result.profile.name}: {len(result.events)} shimmy "
                      f"events, damage {result.damage:.3g}", fontsize=10)
    return fig


def path(result: ScenarioResult, curves: list[Any] | None = None,
         points: list[Any] | None = None, regions: xr.Dataset | None = None,
         title: str | None = None) -> Figure:
    """The scenario's path in the (V m/s, Fz kN) plane over the curves of
    :func:`~shimmylab.plot.two_parameter_diagram` (or over the region map ``regions`` of
    :func:`~shimmylab.analyses.regions.region_map` with the curves), coloured by the
    amplitude relative to the onset threshold (log scale); onsets ▲, stops ▼."""
    from matplotlib.collections import LineCollection
    from matplotlib.colors import LogNorm

    if regions is not None:
        fig = region_map(regions, curves, points=points)
        ax = fig.axes[0]
    elif curves:
        fig = two_parameter_diagram(curves, points)
        ax = fig.axes[0]
    else:
        fig, ax = _figure(figsize=(7.5, 5.5))
        ax.set_xlabel("V (m/s)")
        ax.set_ylabel("Fz (kN)")
        ax.grid(alpha=0.3)
    xy = np.column_stack([result.V, result.Fz / 1e3])
    rel = relative_amplitude(result)
    step = max(1, xy.shape[0] // 4000)
    xy, rel = xy[::step], rel[::step]
    segs = np.stack([xy[:-1], xy[1:]], axis=1)
    lo = max(float(rel.min()), 1e-3)
    hi = max(float(rel.max()), 10 * lo)
    lines = LineCollection(list(segs), cmap="viridis", norm=LogNorm(lo, hi), lw=3.0,
                           zorder=5)
    lines.set_array(np.clip(rel[1:], lo, hi))
    ax.add_collection(lines)
    if regions is not None:  # the region map's legend takes the right-hand side
        fig.colorbar(lines, ax=ax, orientation="horizontal", pad=0.12, fraction=0.05,
                     label="amplitude / onset threshold")
    else:
        fig.colorbar(lines, ax=ax, pad=0.02, label="amplitude / onset threshold")
    ax.plot(*xy[0], "ko", ms=5, zorder=6)
    ax.annotate("start", xy[0], textcoords="offset points", xytext=(5, 5), fontsize=8)
    ax.plot(*xy[-1], "ks", ms=5, zorder=6)
    ax.annotate("end", xy[-1], textcoords="offset points", xytext=(5, 5), fontsize=8)
    for e in result.events:
        ax.plot(e.V, e.Fz / 1e3, "^" if e.kind == "onset" else "v", ms=9, zorder=7,
                color=MODE_COLOURS.get(e.mode, "k"), mec="k")
        ax.annotate(f"{e.mode} {e.kind}", (e.V, e.Fz / 1e3), textcoords="offset points",
                    xytext=(6, -12), fontsize=8, zorder=7)
    if regions is None and not curves:
        ax.autoscale_view()
    ax.set_title(title or f"scenario {result.profile.name} in the (V, Fz) plane", fontsize=10)
    return fig
