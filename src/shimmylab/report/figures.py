"""Figures of the report that the plot package has no function for (built without pyplot)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.plot import _figure

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.figure import Figure


def damping_ratios(ds: xr.Dataset, modes: tuple[str, ...]) -> Figure:
    """One panel per oscillatory mode: its damping ratio ζ = −Re λ / |λ| (dimensionless)
    over V (m/s) and Fz (kN) from :func:`shimmylab.analyses.stability.stability_map`, a
    diverging scale centred on ζ = 0 (negative: the mode grows), the zero contour black."""
    n = max(len(modes), 1)
    fig, axes = _figure(1, n, figsize=(6.0 * n, 4.8), squeeze=False, sharey=True,
                        layout="constrained")
    V, Fz = ds["V"].values, ds["Fz"].values / 1e3
    for ax, mode in zip(axes[0], modes, strict=False):
        zeta = ds[f"{mode}_damping_ratio"].values
        lim = float(np.nanmax(np.abs(zeta))) or 1.0
        lim = min(lim, 0.2)
        mesh = ax.pcolormesh(V, Fz, zeta, cmap="RdBu", vmin=-lim, vmax=lim, shading="auto",
                             rasterized=True)
        fig.colorbar(mesh, ax=ax, label=f"ζ {mode} (clipped at ±{lim:.2g})")
        real = ds[f"{mode}_real"].values
        if np.nanmin(real) < 0 < np.nanmax(real):
            ax.contour(V, Fz, real, levels=[0.0], colors="k", linewidths=1.2)
        ax.set_title(f"{mode} mode: damping ratio ζ (black: ζ = 0)", fontsize=10)
        ax.set_xlabel("V (m/s)")
    axes[0][0].set_ylabel("Fz (kN)")
    return fig


def stress_amplitude(ds: xr.Dataset, curves: list[Any] | None = None,
                     points: list[Any] | None = None) -> Figure:
    """One panel per family (oscillatory mode of the model) of
    :func:`shimmylab.analyses.stress_map.stress_map`: the
    amplitude of the critical-plane normal stress (MPa, with Kf) of that sweep's shimmy
    attractor over V (m/s) and Fz (kN); straight rolling and the other attractor blank; the
    bifurcation curves drawn over it."""
    from shimmylab.plot import two_parameter_diagram

    families = [str(f) for f in ds["family"].values]
    n = max(len(families), 1)
    fig, axes = _figure(1, n, figsize=(6.25 * n, 5.0), sharey=True, layout="constrained",
                        squeeze=False)
    V, Fz = ds["V"].values, ds["Fz"].values / 1e3
    amp = ds["stress_amplitude_Pa"].values / 1e6
    mot = ds["motion"].values
    for k, (ax, family) in enumerate(zip(axes[0], families, strict=False)):
        own = np.where(mot[k] == k + 1, amp[k], np.nan)
        finite = own[np.isfinite(own)]
        if finite.size:  # each attractor on its own scale: lateral stresses are far larger
            top = max(float(np.percentile(finite, 98)), 1.0)
            levels = np.linspace(0.0, top, 12)
            mappable = ax.contourf(V, Fz, np.clip(own, 0.0, top), levels=levels,
                                   cmap="magma_r")
            fig.colorbar(mappable, ax=ax, label=f"σ_n,a (MPa), clipped at {top:.0f}")
        if curves:
            two_parameter_diagram(curves, points, ax=ax)
        ax.set_xlim(V[0], V[-1])
        ax.set_ylim(Fz[0], Fz[-1])
        ax.set_title(f"{family} shimmy: stress amplitude σ_n,a (MPa)", fontsize=9)
    return fig


def region_legend_points(ds: xr.Dataset, picks: list[dict[str, Any]],
                         curves: list[Any] | None, points: list[Any] | None) -> Figure:
    """The region map with the representative points of the time series marked (numbered
    as in the report's table)."""
    from shimmylab.plot import region_map

    fig = region_map(ds, curves, points=points,
                     title="regions and the points of the time series")
    ax = fig.axes[0]
    for k, p in enumerate(picks, 1):
        ax.plot(p["V"], p["Fz"] / 1e3, "o", ms=11, mfc="white", mec="k", zorder=8)
        ax.annotate(str(k), (p["V"], p["Fz"] / 1e3), ha="center", va="center", fontsize=8,
                    zorder=9)
    return fig
