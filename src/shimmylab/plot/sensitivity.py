"""Tornado plot of the elasticities of the Hopf boundaries (one panel per boundary)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from shimmylab.model import group_colour
from shimmylab.plot import _panels, _root

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from shimmylab.analyses.sensitivity import SensitivityResult
    from shimmylab.plot import Panels


def tornado(result: SensitivityResult, top: int | None = None, ax: Panels | None = None
            ) -> Figure:
    """Horizontal bars of (p/V_c) dV_c/dp, largest |elasticity| on top.

    Parameters
    ----------
    result
        From :func:`shimmylab.analyses.sensitivity.hopf_sensitivity`.
    top
        Number of gear parameters shown per boundary; default all ranked ones.
    ax
        One Axes per boundary, in the order of ``result.boundaries`` (one Axes if there is
        none); default a new figure, the panels side by side, with a title naming Fz.

    Returns
    -------
    Figure
        The new figure, or the one ``ax`` belongs to.
    """
    nb = max(len(result.boundaries), 1)
    what = ", ".join(f"{b.mode} at {b.V:.2f} m/s" for b in result.boundaries) or \
        "no boundary"
    fig, axes, own = _panels(ax, nb, what, nrows=1, ncols=nb, figsize=(4.2 * nb, 5.0))
    for ax, b in zip(axes, result.boundaries, strict=False):
        rows = [s for s in b.ranked() if s.rank is not None][:top]
        rows = rows[::-1]
        values = np.array([s.elasticity for s in rows])
        colour = group_colour(b.mode, "tab:grey")
        ax.barh(np.arange(len(rows)), values, color=np.where(values >= 0, colour, "0.55"))
        ax.set_yticks(np.arange(len(rows)), [s.symbol for s in rows])
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel("elasticity (p/V_c) dV_c/dp")
        ax.set_title(f"{b.mode} at V_c = {b.V:.2f} m/s "
                     f"({'destab.' if b.crossing > 0 else 'stab.'})", fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    if not result.boundaries:
        axes[0].text(0.5, 0.5, "no Hopf boundary in the window", ha="center",
                     va="center", transform=axes[0].transAxes)
    if own:
        fig.suptitle(f"sensitivity of the Hopf boundaries at Fz = {result.Fz / 1e3:g} kN",
                     fontsize=10)
    return _root(fig)
