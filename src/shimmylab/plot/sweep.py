"""Figures of sweeps: the basin map of the ``basin`` analysis."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np

from shimmylab.model import group_colour
from shimmylab.plot import _axes, _root

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

OUTCOME_COLOURS = {"none": "0.85", "unsettled": "gold"}
"""Colour of each outcome; a mode without its own colour takes one of the default cycle."""


def _outcomes(ds: xr.Dataset) -> list[str]:
    """Outcome names of a basin map: none, the modes in the order of their codes,
    unsettled."""
    labels = ds["outcome"].values.ravel()
    codes = ds["outcome_code"].values.ravel() if "outcome_code" in ds else np.zeros(labels.size)
    by_code = {str(n): int(c) for n, c in zip(labels, codes, strict=True)
               if n not in ("none", "unsettled", "")}
    return ["none", *sorted(by_code, key=lambda n: by_code[n]), "unsettled"]


def _outcome_colour(name: str, k: int) -> str:
    return OUTCOME_COLOURS.get(name) or group_colour(name, f"C{k % 10}")


def _edges(values: np.ndarray, low: float | None = None) -> np.ndarray:
    """Cell edges around sorted centres (midpoints; the ends extended by half a step)."""
    if values.size == 1:
        return np.array([values[0] * 0.5, values[0] * 1.5])
    mid = 0.5 * (values[1:] + values[:-1])
    first = values[0] - (mid[0] - values[0])
    edges = np.concatenate([[first if low is None else max(first, low)], mid,
                            [values[-1] + (values[-1] - mid[-1])]])
    return edges


def basin_map(ds: xr.Dataset, ax: Axes | None = None) -> Figure:
    """Polar map of the outcome of each disturbance: angle θ, radius its size (in units of
    the scales), one coloured cell per computed point.

    ``ax`` is a polar Axes to draw into (e.g. ``fig.add_subplot(projection="polar")``);
    default a new figure.  Returns the new figure, or the one ``ax`` belongs to.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    options = json.loads(ds.attrs["options_SI"])
    fixed = json.loads(ds.attrs["fixed_SI"])
    a_name, b_name = (options.get("states") or
                      [str(v).removesuffix("_0") for v in ds.data_vars if str(v).endswith("_0")])
    names = _outcomes(ds)
    colours = {n: _outcome_colour(n, k) for k, n in enumerate(names)}
    grid = ds["outcome"].transpose("amplitude", "direction")
    amp = grid["amplitude"].values
    theta = grid["direction"].values
    codes = np.vectorize(lambda s: names.index(s) if s in names else names.index("unsettled"),
                         otypes=[int])(grid.values)
    step = np.diff(theta).mean() if theta.size > 1 else 2 * np.pi
    t_edges = np.concatenate([theta - step / 2, [theta[-1] + step / 2]])
    fig, ax, _ = _axes(ax, polar=True, figsize=(6.4, 6.0))
    cmap = ListedColormap([colours[n] for n in names])
    ax.pcolormesh(t_edges, _edges(amp, 0.0), codes, cmap=cmap,
                  norm=BoundaryNorm(np.arange(len(names) + 1) - 0.5, len(names)),
                  edgecolors="w", linewidth=0.3)
    sa, sb = options["scales"]
    ax.set_title(f"Basin map at V = {fixed['V']:g} m/s, Fz = {fixed['Fz'] / 1e3:g} kN\n"
                 f"disturbance a·(cos θ · {sa:.3g} {a_name}, sin θ · {sb:.3g} {b_name}), SI",
                 fontsize=10)
    ax.set_xlabel(f"θ (0°: {a_name}, 90°: {b_name}); radius: a")
    present = set(codes.ravel())
    handles = [Patch(facecolor=colours[n], edgecolor="k", label=n)
               for i, n in enumerate(names) if i in present]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8,
              title="leads to")
    return _root(fig)
