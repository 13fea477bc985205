"""Figures of an operating scenario (:mod:`shimmylab.analyses.scenario`).

:func:`history` draws the time history with the shimmy onsets and stops marked;
:func:`path` draws the scenario's path through the (V, Fz) plane over the two-parameter
diagram (or the region map), coloured by the shimmy amplitude.  Both take ``ax=`` as every
function of :mod:`shimmylab.plot` does.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.model import group_colour
from shimmylab.plot import _axes, _panels, _root, region_map, two_parameter_diagram

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from shimmylab.analyses.scenario import ScenarioResult
    from shimmylab.plot import Panels

__all__ = ["history", "path", "relative_amplitude"]


def relative_amplitude(result: ScenarioResult) -> np.ndarray:
    """The larger of each mode's amplitude divided by its onset threshold, shape (N,)."""
    ratios = [a / result.thresholds[m] for m, a in result.amplitude.items()]
    if not ratios:  # a model without oscillatory groups
        return np.zeros(np.shape(result.t))
    return np.max(np.stack(ratios), axis=0)


def _mark_events(ax: Any, result: ScenarioResult) -> None:
    for e in result.events:
        ax.axvline(e.t, color=group_colour(e.mode, "k"), lw=1.0,
                   ls="-" if e.kind == "onset" else "--")
    for t, _, _ in result.kicks_applied:
        ax.axvline(t, color="0.5", lw=0.8, ls=":")


def _colour(group: str, k: int) -> str:
    return group_colour(group, f"C{k % 10}")


def _scaled(unit: str) -> tuple[float, str]:
    """Display factor and unit of a state: degrees for an angle, mm for a length."""
    return {"rad": (180.0 / np.pi, "deg"), "m": (1e3, "mm")}.get(unit, (1.0, unit))


def history(result: ScenarioResult, title: str | None = None, ax: Panels | None = None
            ) -> Figure:
    """Time history: V (m/s) and Fz (kN); per oscillatory group of the model its leading
    coordinate (deg for an angle, mm for a length) with the group's modal amplitude and
    onset threshold (a model without one: its first state); the torsional and bending
    moments (kN m).  Onsets are solid, stops dashed vertical lines in the mode's colour,
    kicks dotted grey.

    ``ax`` is one Axes per panel, top to bottom: V and Fz, one per oscillatory group of the
    model (at least one), the moments (four for the Table 1 gear); default a new figure,
    the panels sharing the time axis.  Returns the new figure, or the one ``ax`` belongs
    to.
    """
    model = result.model
    groups = list(model.oscillatory_groups)
    n_panels = 2 + max(1, len(groups))
    what = ", ".join(["V and Fz", *(groups or [model.states[0].name]), "the moments"])
    fig, axes, _ = _panels(ax, n_panels, what, figsize=(8.0, 2.1 * n_panels), sharex=True)
    t = result.t
    ax = axes[0]
    ax.plot(t, result.V, color="k", lw=1.2, label="V")
    ax.set_ylabel("V (m/s)")
    twin = ax.twinx()
    twin.plot(t, result.Fz / 1e3, color="tab:green", lw=1.2, label="Fz")
    twin.set_ylabel("Fz (kN)", color="tab:green")
    leads = [(g, model.states[model.groups[g][0]]) for g in groups] or \
        [("", model.states[0])]
    for k, (g, state) in enumerate(leads):
        ax = axes[1 + k]
        f, unit = _scaled(state.unit)
        ax.plot(t, f * result[state.name], color="k", lw=0.5)
        if g in result.amplitude:
            ax.plot(t, f * result.amplitude[g], color=_colour(g, k), lw=1.0,
                    label=f"{g} amplitude")
            ax.axhline(f * result.thresholds[g], color="0.4", lw=0.6, ls=":")
            ax.legend(loc="upper left", fontsize=8)
        ax.set_ylabel(f"{state.symbol} ({unit})")
    ax = axes[-1]
    ax.plot(t, result.loads.M_t / 1e3, color=_colour(groups[0] if groups else "", 0),
            lw=0.5, label="M_t")
    for k, name in enumerate(("M_x", "M_y")):
        if name in result.loads.components:
            ax.plot(t, result.loads[name] / 1e3, color=f"C{k + 1}", lw=0.5, label=name)
    ax.set_ylabel("moment (kN m)")
    ax.set_xlabel("t (s)")
    ax.legend(loc="upper left", fontsize=8)
    for a in axes:
        a.grid(alpha=0.3)
        _mark_events(a, result)
    axes[0].set_title(title or f"scenario {result.profile.name}: {len(result.events)} shimmy "
                      f"events, damage {result.damage:.3g}", fontsize=10)
    return _root(fig)


def path(result: ScenarioResult, curves: list[Any] | None = None,
         points: list[Any] | None = None, regions: xr.Dataset | None = None,
         title: str | None = None, ax: Axes | None = None) -> Figure:
    """The scenario's path in the (V m/s, Fz kN) plane over the curves of
    :func:`~shimmylab.plot.two_parameter_diagram` (or over the region map ``regions`` of
    :func:`~shimmylab.analyses.regions.region_map` with the curves), coloured by the
    amplitude relative to the onset threshold (log scale); onsets ▲, stops ▼.

    ``ax`` is the Axes to draw into; default a new figure.  Returns the new figure, or the
    one ``ax`` belongs to.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.colors import LogNorm

    fig, ax, _ = _axes(ax, figsize=(8.0, 6.0) if regions is not None else (7.5, 5.5))
    if regions is not None:
        region_map(regions, curves, points=points, ax=ax)
    elif curves:
        two_parameter_diagram(curves, points, ax=ax)
    else:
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
                color=group_colour(e.mode, "k"), mec="k")
        ax.annotate(f"{e.mode} {e.kind}", (e.V, e.Fz / 1e3), textcoords="offset points",
                    xytext=(6, -12), fontsize=8, zorder=7)
    if regions is None and not curves:
        ax.autoscale_view()
    ax.set_title(title or f"scenario {result.profile.name} in the (V, Fz) plane", fontsize=10)
    return _root(fig)
