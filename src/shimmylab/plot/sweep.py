"""Figures of sweeps: the basin map of the ``basin`` analysis."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np

from shimmylab.plot import MODE_COLOURS, _figure

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.figure import Figure

OUTCOME_COLOURS = {"none": "0.85", "torsional": MODE_COLOURS["torsional"],
                   "lateral": MODE_COLOURS["lateral"], "unsettled": "gold"}


def basin_map(ds: xr.Dataset) -> Figure:
    """Outcome of each disturbance, drawn at (a cos θ, a sin θ) in units of the scales."""
    from matplotlib.patches import Patch

    options = json.loads(ds.attrs["options_SI"])
    fixed = json.loads(ds.attrs["fixed_SI"])
    a_name, b_name = options["states"]
    amp = ds["amplitude"].values
    theta = ds["direction"].values
    A, T = np.meshgrid(amp, theta, indexing="ij")
    outcome = ds["outcome"].transpose("amplitude", "direction").values
    fig, ax = _figure(figsize=(6.0, 5.6))
    for name, colour in OUTCOME_COLOURS.items():
        hit = outcome == name
        if hit.any():
            ax.scatter((A * np.cos(T))[hit], (A * np.sin(T))[hit], s=28, c=colour,
                       edgecolors="k", linewidths=0.3, label=name)
    sa, sb = options["scales"]
    ax.set_xlabel(f"{a_name}(0) / {sa:.3g}")
    ax.set_ylabel(f"{b_name}(0) / {sb:.3g}")
    ax.set_aspect("equal")
    ax.set_title(f"Basin map at V = {fixed['V']:g} m/s, Fz = {fixed['Fz'] / 1e3:g} kN")
    handles = [Patch(facecolor=c, edgecolor="k", label=n) for n, c in OUTCOME_COLOURS.items()
               if (outcome == n).any()]
    ax.legend(handles=handles, loc="upper right", fontsize=8, title="leads to")
    return fig
