"""Figures of ``shimmylab paper`` that :mod:`shimmylab.plot` has no function for: the
transient of Fig. 5(c) with its short-time spectrum, and a helper that writes one figure as
PNG and SVG.  The figures take ``ax=`` as every function of :mod:`shimmylab.plot` does."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.plot import _axes, _close, _panels, _root

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from shimmylab.plot import Panels


def save_png_svg(fig: Figure, stem: str | os.PathLike[str], dpi: int = 130) -> list[Path]:
    """Write ``fig`` as ``<stem>.png`` and ``<stem>.svg`` (atomically each); a figure that
    pyplot manages is closed afterwards (as by :func:`shimmylab.plot.save`)."""
    from shimmylab.results import atomic_write

    def writer(fmt: str) -> Callable[[Path], None]:
        def write(tmp: Path) -> None:
            fig.savefig(tmp, dpi=dpi, format=fmt, bbox_inches="tight")
        return write

    try:
        return [atomic_write(Path(f"{stem}.{fmt}"), writer(fmt)) for fmt in ("png", "svg")]
    finally:
        _close(fig)


def transient_spectrogram(traj: Any, spec: dict[str, Any], zoom_s: float = 2.0,
                          ax: Panels | None = None) -> Figure:
    """Fig. 5(c) style, for a :class:`~shimmylab.results.Trajectory` and the short-time
    spectrum ``spec`` of :func:`shimmylab.paper.figures.short_time_spectrum`:

    1. ψ (deg) over the whole run;
    2. δ* (mm, black) and λ (mm, blue) over the whole run;
    3. ψ and δ* over ``zoom_s`` seconds in the middle of the two-frequency stretch
       (the paper's panels c3/c4);
    4. the short-time spectrum of ψ (Hann window, dB) over time and frequency (Hz), with
       the torsional and lateral frequencies dashed and the switching time dotted.

    ``ax`` is four Axes, in that order; default a new figure (with a tight layout).
    Returns the new figure, or the one ``ax`` belongs to.
    """
    fig, axes, own = _panels(ax, 4, "ψ; δ* and λ; the zoom; the spectrum",
                             figsize=(8.0, 10.0),
                             gridspec_kw={"height_ratios": [1.0, 1.0, 1.0, 1.4]})
    t = traj.t
    psi = np.degrees(traj["psi"])
    dstar = 1e3 * traj["delta_star"]
    lam = 1e3 * traj["lam"]
    ax = axes[0]
    ax.plot(t, psi, color="k", lw=0.4)
    ax.set_ylabel("ψ (deg)")
    ax.set_title(f"V = {traj.V:g} m/s, Fz = {traj.Fz / 1e3:g} kN: from the torsional orbit "
                 f"to lateral shimmy", fontsize=10)
    ax = axes[1]
    ax.plot(t, lam, color="tab:blue", lw=0.4, label="λ")
    ax.plot(t, dstar, color="k", lw=0.4, label="δ*")
    ax.set_ylabel("δ*, λ (mm)")
    ax.legend(loc="upper left", fontsize=8)
    lo, hi = spec["both_s"] if spec["both_s"] is not None else (t[0], t[-1])
    mid = 0.5 * (lo + hi)
    win = (t >= mid - zoom_s / 2) & (t <= mid + zoom_s / 2)
    ax = axes[2]
    ax.plot(t[win], psi[win], color="k", lw=0.8, label="ψ (deg)")
    twin = ax.twinx()
    twin.plot(t[win], dstar[win], color="tab:orange", lw=0.8, label="δ* (mm)")
    ax.set_ylabel("ψ (deg)")
    twin.set_ylabel("δ* (mm)", color="tab:orange")
    ax.set_title(f"{zoom_s:g} s in the two-frequency stretch", fontsize=9)
    for a in axes[:3]:
        a.set_xlabel("t (s)")
        a.grid(alpha=0.3)
    ax = axes[3]
    power = 10 * np.log10(np.maximum(spec["power"], 1e-30))
    top = float(np.max(power))
    keep = spec["f_Hz"] <= spec["f_max_Hz"]
    mesh = ax.pcolormesh(spec["t_s"], spec["f_Hz"][keep], power[keep], shading="nearest",
                         cmap="magma", vmin=top - 80.0, vmax=top, rasterized=True)
    fig.colorbar(mesh, ax=ax, label="power of ψ (dB)")
    for f, name in ((spec["torsional_Hz"], "torsional"), (spec["lateral_Hz"], "lateral")):
        ax.axhline(f, color="w", ls="--", lw=0.8)
        ax.annotate(f"{name} {f:.2f} Hz", (spec["t_s"][0], f), xytext=(4, 3),
                    textcoords="offset points", color="w", fontsize=8)
    if spec["switch_s"] is not None:
        ax.axvline(spec["switch_s"], color="c", ls=":", lw=1.2)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("f (Hz)")
    ax.set_title(f"short-time spectrum of ψ (Hann window {spec['window_s']:g} s)",
                 fontsize=9)
    if own:
        _root(fig).tight_layout()
    return _root(fig)


def rake_lines(curves: dict[str, dict[str, Any]], ax: Axes | None = None) -> Figure:
    """Fig. 6(b) style with the straight-line fits: Hmin_t and Hmax_t (m/s) against φ (deg),
    each with its least-squares line (dotted).

    ``ax`` is the Axes to draw into; default a new figure.  Returns the new figure, or the
    one ``ax`` belongs to.
    """
    fig, ax, _ = _axes(ax, figsize=(6.0, 4.0))
    for name, d in curves.items():
        deg = np.degrees(d["phi_rad"])
        line = ax.plot(deg, d["V_m_s"], lw=1.6, label=name)[0]
        ax.plot(deg, np.polyval([d["slope_m_s_per_deg"], d["intercept_m_s"]], deg), ":",
                color=line.get_color(), lw=1.0)
    ax.set_xlabel("φ (deg)")
    ax.set_ylabel("V (m/s)")
    ax.grid(alpha=0.3)
    ax.legend()
    return _root(fig)
