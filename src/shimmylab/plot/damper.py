"""Figure of the shimmy-damper study (:func:`shimmylab.analyses.damper.damper_study`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from shimmylab.model import group_colour
from shimmylab.plot import _panels, _root

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from shimmylab.analyses.damper import DamperStudy
    from shimmylab.plot import Panels


def damper_study(study: DamperStudy, ax: Panels | None = None) -> Figure:
    """Two panels.  Left: the largest real part of each mode over the envelope (1/s) against
    cψ (N m s/rad), the stable intervals shaded and c_min, c_max marked.  Right: the largest
    real part over the envelope in (V, Fz) (m/s, kN) at c_min (or, if no damping in the range
    stabilises the envelope, at the most favourable one), with its zero contour and the
    critical points.

    ``ax`` is two Axes (left, right); default a new figure, which also gets a title naming
    the envelope.  Returns the new figure, or the one ``ax`` belongs to.
    """
    fig, (left, right), own = _panels(ax, 2, "the scan over cψ, the map at c_min", nrows=1,
                                      ncols=2, figsize=(12.0, 4.8))
    scan = study.scan
    cs = np.asarray(scan["coefficient"])
    for name, values in scan.items():
        if name in ("coefficient", "all") or name.startswith("map"):
            continue
        left.plot(cs, values, color=group_colour(name, "k"), lw=1.2, label=name)
    left.axhline(0.0, color="k", lw=0.6)
    for iv in study.intervals:
        left.axvspan(iv.lower, iv.upper, color="tab:green", alpha=0.15, lw=0)
    for label, value, point in (("c_min", study.c_min, study.min_point),
                                ("c_max", study.c_max, study.max_point)):
        if value is None:
            continue
        left.axvline(value, color="tab:green", lw=1.0, ls="--")
        mode = f" ({point.mode})" if point is not None else ""
        left.annotate(f"{label} = {value:.5g}{mode}", (value, 0.0), xytext=(4, 8),
                      textcoords="offset points", fontsize=8, rotation=90, va="bottom")
    left.set_xlabel("cψ (N m s/rad)")
    left.set_ylabel("largest Re λ over the envelope (1/s)")
    top = max(float(np.nanmax(np.asarray(scan["all"]))), 0.0)
    bottom = float(np.nanmin(np.asarray(scan["all"])))
    pad = 0.05 * max(top - bottom, 1e-3)
    left.set_ylim(min(bottom, 0.0) - pad, top + pad)
    left.set_xlim(study.c_range)
    left.legend(fontsize=8, loc="upper right")
    left.grid(alpha=0.3)

    V, Fz = np.asarray(scan["map_V"]), np.asarray(scan["map_Fz"]) / 1e3
    r = np.asarray(scan["map_max_real"])
    lim = float(np.nanmax(np.abs(r))) or 1.0
    mesh = right.pcolormesh(V, Fz, r, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="auto",
                            rasterized=True)
    fig.colorbar(mesh, ax=right, label="largest Re λ (1/s)")
    if np.nanmin(r) < 0 < np.nanmax(r):
        right.contour(V, Fz, r, levels=[0.0], colors="k", linewidths=1.0)
    for point in (study.min_point, study.max_point):
        if point is not None:
            right.plot(point.V, point.Fz / 1e3, "o", mfc="none",
                       color=group_colour(point.mode, "k"), ms=8)
    c_map = float(scan["map_coefficient"])
    state = "stable envelope" if study.intervals else "no stabilising cψ in the range"
    right.set_title(f"cψ = {c_map:.5g} N m s/rad: {state}", fontsize=10)
    right.set_xlabel("V (m/s)")
    right.set_ylabel("Fz (kN)")
    if own:
        fig.suptitle(f"shimmy damper: V {study.V_range[0]:g}–{study.V_range[1]:g} m/s, "
                     f"Fz {study.Fz_range[0] / 1e3:g}–{study.Fz_range[1] / 1e3:g} kN",
                     fontsize=11)
    return _root(fig)
