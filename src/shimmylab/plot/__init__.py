"""Matplotlib figures in the paper's style (axes in m/s, kN, degrees, millimetres).

Imported lazily: nothing in the numerics imports matplotlib.  The figures are built without
pyplot: no function here selects a backend, opens a window or registers a figure with
:mod:`matplotlib.pyplot`, so plotting leaves the session's backend and figure list as they
were, in a notebook as in a headless job.

Every plot function takes ``ax=None``:

* without it, the function returns a new :class:`matplotlib.figure.Figure` (built with
  ``Figure()``, not with pyplot); :func:`save` writes it (PNG, SVG or PDF, no display
  needed), and a notebook shows it as a cell's value once its inline backend is active
  (``%matplotlib inline``, or after ``import matplotlib.pyplot``);
* with it, the function draws into the given axes and returns the figure they belong to
  (the top-level figure, also for axes in a subfigure).  A one-panel figure takes one
  :class:`~matplotlib.axes.Axes`; a figure of several panels (:func:`time_series`,
  :func:`bifurcation_diagram`, :func:`stress_map`, ...) takes a sequence of Axes, one per
  panel in the order its docstring gives (a 1-D array from ``plt.subplots`` will do), and
  names the number it needs when given another.  Colour bars take their room from the
  given axes; the title of the whole figure (``suptitle``) and its layout are left to the
  caller.

>>> import matplotlib.pyplot as plt                      # doctest: +SKIP
>>> fig, (left, right) = plt.subplots(1, 2)              # doctest: +SKIP
>>> two_parameter_diagram(result.curves, result.points, ax=left)  # doctest: +SKIP
>>> stress_history(report, ax=right)                     # doctest: +SKIP
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np

from shimmylab.model import group_colour

if TYPE_CHECKING:
    from collections.abc import Sequence

    import xarray as xr
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure, SubFigure

    from shimmylab.analyses.stability import DoubleHopf, LinearHopf
    from shimmylab.results import Trajectory

    Panels: TypeAlias = Axes | Sequence[Axes] | np.ndarray
    """One Axes per panel of a figure of several panels (a lone Axes for one panel)."""


def _figure(nrows: int = 1, ncols: int = 1, *, sharex: Any = False,
            sharey: Any = False, squeeze: bool = True,
            subplot_kw: dict[str, Any] | None = None,
            gridspec_kw: dict[str, Any] | None = None, **fig_kw: Any) -> tuple[Figure, Any]:
    """A new figure and its grid of axes, as ``plt.subplots`` gives, but built with
    :class:`~matplotlib.figure.Figure` alone: nothing is registered with pyplot and the
    backend is never chosen (saving picks a canvas for the file format)."""
    from matplotlib.figure import Figure

    fig = Figure(**fig_kw)
    axes = fig.subplots(nrows, ncols, sharex=sharex, sharey=sharey, squeeze=squeeze,
                        subplot_kw=subplot_kw, gridspec_kw=gridspec_kw)
    return fig, axes


def _root(fig: Figure | SubFigure) -> Figure:
    """The top-level figure of a figure or subfigure."""
    return getattr(fig, "figure", None) or fig  # type: ignore[return-value]


def _check_axes(value: Any, parameter: str, allowed: str) -> Axes:
    from matplotlib.axes import Axes

    from shimmylab.errors import InputError

    if not isinstance(value, Axes):
        raise InputError(parameter, value, allowed)
    return value


def _axes(ax: Axes | None, polar: bool = False, **fig_kw: Any
          ) -> tuple[Figure | SubFigure, Axes, bool]:
    """Where a one-panel figure draws: ``(figure, axes, own)``, a new figure's axes
    (``own``) or the given ``ax`` and the (sub)figure it belongs to."""
    if ax is None:
        fig, new = _figure(subplot_kw={"projection": "polar"} if polar else None, **fig_kw)
        return fig, new, True
    kind = "a polar matplotlib Axes (subplot_kw={'projection': 'polar'})" if polar \
        else "a matplotlib Axes"
    ax = _check_axes(ax, "ax", kind)
    if polar and ax.name != "polar":
        from shimmylab.errors import InputError

        raise InputError("ax", ax, kind)
    return ax.figure, ax, False  # type: ignore[return-value]


def _panels(ax: Panels | None, n: int, what: str, nrows: int | None = None,
            ncols: int = 1, **fig_kw: Any) -> tuple[Figure | SubFigure, list[Axes], bool]:
    """Where a figure of ``n`` panels draws: ``(figure, axes, own)``, a new figure's grid
    (``nrows`` x ``ncols``, default one column) or the ``n`` given axes, which must belong
    to one figure; ``what`` names the panels in the message for a wrong number."""
    if ax is None:
        fig, grid = _figure(n if nrows is None else nrows, ncols, squeeze=False, **fig_kw)
        return fig, list(grid.ravel()), True
    from matplotlib.axes import Axes

    from shimmylab.errors import InputError

    given = [ax] if isinstance(ax, Axes) else list(np.ravel(np.asarray(ax, dtype=object)))
    allowed = (f"{n} matplotlib Axes, one per panel ({what})" if n > 1 else
               f"a matplotlib Axes (one panel: {what})")
    if len(given) != n:
        raise InputError("ax", ax, allowed)
    axes = [_check_axes(a, "ax", allowed) for a in given]
    if len({id(_root(a.figure)) for a in axes}) > 1:  # type: ignore[arg-type]
        raise InputError("ax", ax, allowed + ", all in one figure")
    return axes[0].figure, axes, False  # type: ignore[return-value]


FORMATS = ("png", "svg", "pdf")
"""File formats :func:`save` writes (from the file name's extension)."""


def save(fig: Figure, path: str | os.PathLike[str], dpi: int = 130,
         parameter: str = "plot") -> Path:
    """Write a figure (format from the extension: .png, .svg or .pdf) atomically; a figure
    that pyplot manages (made by ``plt.figure`` or ``plt.subplots``) is closed afterwards.
    ``parameter`` names the option in messages.  Needs no display: a figure of this
    package is drawn by the canvas of the file format."""
    from shimmylab.errors import OutputError
    from shimmylab.results import atomic_write

    fmt = Path(path).suffix.lstrip(".").lower()
    try:
        if fmt not in FORMATS:
            raise OutputError(parameter, os.fspath(path), "a file name ending in "
                              + ", ".join(f".{f}" for f in FORMATS))
        return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format=fmt,
                                                          bbox_inches="tight"), parameter)
    finally:
        _close(fig)


def _close(fig: Figure) -> None:
    """Release ``fig`` from pyplot if pyplot manages it; a figure built without pyplot (as
    every figure of this package) holds nothing to release.  Never imports pyplot."""
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close(fig)


def _shown(unit: str) -> tuple[float, str]:
    """Scale and unit label for a state of SI ``unit`` in a time series."""
    return {"rad": (180.0 / np.pi, "deg"), "m": (1e3, "mm")}.get(unit, (1.0, unit))


def time_series(traj: Trajectory, title: str | None = None, ax: Panels | None = None
                ) -> Figure:
    """The motion in time, one panel per oscillatory mode group (its coordinate, e.g. ψ in
    deg) and one for the other states (e.g. the tyre's λ in mm), coloured by group.

    Parameters
    ----------
    traj
        From :func:`shimmylab.analyses.simulation.simulate`.
    title
        Title of the top panel; default the operating point and the motion.
    ax
        One Axes per panel, top to bottom: the oscillatory groups of the model in its
        order, then the other states if it has any (three for the Table 1 gear: ψ, δ and
        the tyre's λ).  Default: a new figure, the panels sharing the time axis.

    Returns
    -------
    Figure
        The new figure, or the one ``ax`` belongs to.
    """
    model = traj.model
    groups = model.groups
    osc = list(model.oscillatory_groups)
    rest = [i for g, idx in groups.items() if g not in osc for i in idx]
    panels = [[groups[g][0]] for g in osc] + ([rest] if rest else [])
    names = [model.states[idx[0]].symbol for idx in panels[:len(osc)]] + \
        (["the other states"] if rest else [])
    fig, axes, _ = _panels(ax, len(panels), ", ".join(names),
                           figsize=(7.5, 2.2 + 1.4 * len(panels)), sharex=True)
    for ax, idx in zip(axes, panels, strict=True):
        labels = []
        for k, i in enumerate(idx):
            s = model.states[i]
            scale, unit = _shown(s.unit)
            colour = group_colour(s.group, f"C{k}") if len(idx) == 1 else f"C{k}"
            ax.plot(traj.t, scale * traj[s.name], color=colour, lw=0.8, label=s.symbol)
            labels.append(f"{s.symbol} ({unit})")
        ax.set_ylabel(", ".join(labels))
        ax.ticklabel_format(axis="y", useOffset=False)
        if len(idx) > 1:
            ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    top = axes[0]
    summary = traj.summary()
    top.set_title(title or f"V = {traj.V:g} m/s, Fz = {traj.Fz / 1e3:g} kN: {summary.motion}",
                  fontsize=10)
    for ax in axes:
        ax.grid(alpha=0.3)
    return _root(fig)


def stability_map(ds: xr.Dataset, hopf: list[LinearHopf] | None = None,
                  double_hopf: list[DoubleHopf] | None = None, ax: Axes | None = None
                  ) -> Figure:
    """Growth rate of straight rolling over (V, Fz), with each mode's Hopf curve Re λ = 0.

    Parameters
    ----------
    ds
        From :func:`shimmylab.analyses.stability.stability_map`.
    hopf, double_hopf
        Points to mark (squares, and circles labelled HH).
    ax
        The Axes to draw into (its colour bar takes room from it); default a new figure.

    Returns
    -------
    Figure
        The new figure, or the one ``ax`` belongs to.
    """
    fig, ax, _ = _axes(ax, figsize=(7.5, 5.5))
    V, Fz = ds["V"].values, ds["Fz"].values / 1e3
    lim = float(np.nanmax(np.abs(ds["max_real"].values))) or 1.0
    mesh = ax.pcolormesh(V, Fz, ds["max_real"].values, cmap="RdBu_r", vmin=-lim, vmax=lim,
                         shading="auto", rasterized=True)
    fig.colorbar(mesh, ax=ax, label="largest Re λ (1/s)")
    names = [str(v)[:-5] for v in ds.data_vars if str(v).endswith("_real") and v != "max_real"]
    for name in names:
        colour = group_colour(name, "k")
        real = ds[f"{name}_real"].values
        ax.contour(V, Fz, real, levels=[0.0], colors=colour, linewidths=1.6)
        ax.plot([], [], color=colour, label=f"H ({name}): Re λ = 0")
    for d in double_hopf or []:
        ax.plot(d.V, d.Fz / 1e3, "ko", ms=6)
        ax.annotate("HH", (d.V, d.Fz / 1e3), textcoords="offset points", xytext=(5, 5))
    for h in hopf or []:
        ax.plot(h.V, h.Fz / 1e3, "s", color=group_colour(h.mode, "k"), ms=5)
    ax.contourf(V, Fz, ds["stable"].values.astype(float), levels=[0.5, 1.5], colors="none",
                hatches=[".."])
    ax.set_xlabel("V (m/s)")
    ax.set_ylabel("Fz (kN)")
    ax.set_title("straight rolling: stable where dotted", fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    return _root(fig)


BRANCH_STYLE: dict[bool, dict[str, Any]] = {True: {"color": "tab:green", "ls": "-"},
                                             False: {"color": "tab:red", "ls": "--"}}


def _stability_runs(stable: np.ndarray) -> list[tuple[int, int, bool]]:
    """(start, stop, stable) index runs, each sharing its end point with the next."""
    runs = []
    start = 0
    for i in range(1, stable.size + 1):
        if i == stable.size or stable[i] != stable[start]:
            runs.append((start, min(i + 1, stable.size), bool(stable[start])))
            start = i
    return runs


def bifurcation_diagram(branches: list[Any], measures: tuple[str, ...] | None = None,
                        title: str | None = None, ax: Panels | None = None) -> Figure:
    """Fig. 2 / Fig. 4 style: max ψ (deg) on top, max δ* (mm) below, against the continued
    parameter; stable parts solid green, unstable dashed red; special points labelled.

    Parameters
    ----------
    branches
        Branches of one continued parameter (:func:`shimmylab.analyses.one_param.diagram`,
        :func:`~shimmylab.analyses.one_param.orbit_branch`, ...); straight rolling is drawn
        at zero.
    measures
        The branch columns shown, one panel each; default ``max_psi_deg`` and, where an
        orbit branch has it, ``max_delta_star_mm``.
    title
        Title of the top panel.
    ax
        One Axes per measure, top to bottom.  Default: a new figure, the panels sharing
        the parameter axis.

    Returns
    -------
    Figure
        The new figure, or the one ``ax`` belongs to.
    """
    if measures is None:
        has_delta = any("max_delta_star_mm" in b.columns for b in branches if
                        b.kind == "periodic")
        measures = ("max_psi_deg", "max_delta_star_mm") if has_delta else ("max_psi_deg",)
    ylabels = {"max_psi_deg": "max ψ (deg)", "max_delta_star_mm": "max δ* (mm)",
               "max_lambda_m": "max λ (m)"}
    fig, axes, _ = _panels(ax, len(measures), ", ".join(measures),
                           figsize=(7.0, 2.8 * len(measures)), sharex=True)
    param = branches[0].parameter
    scale = 1e-3 if param == "Fz" else 1.0
    for ax, measure in zip(axes, measures, strict=True):
        for b in branches:
            x = b[param] * scale
            y = b[measure] if b.kind == "periodic" else np.zeros(len(b))
            for i0, i1, st in _stability_runs(np.asarray(b["stable"], bool)):
                ax.plot(x[i0:i1], y[i0:i1], lw=1.4, **BRANCH_STYLE[st])
            for sp in b.special_points:
                if sp.kind in ("H", "SL", "TR", "PD", "LP", "BP"):
                    yy = y[sp.index]
                    ax.plot(x[sp.index], yy, "o", ms=4, color="k")
                    ax.annotate(sp.label.rstrip("0123456789"), (x[sp.index], yy),
                                textcoords="offset points", xytext=(3, 4), fontsize=8)
        ax.set_ylabel(ylabels.get(measure, measure))
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel({"V": "V (m/s)", "Fz": "Fz (kN)"}.get(param, param))
    if title:
        axes[0].set_title(title, fontsize=10)
    return _root(fig)


def two_parameter_diagram(curves: list[Any], points: list[Any] | None = None,
                          title: str | None = None, ax: Axes | None = None) -> Figure:
    """Fig. 3 style: Hopf curves red (subcritical parts, l1 > 0, dashed), fold-of-cycles (SL)
    curves green, torus curves black (each drawn on to the codimension-two points it ends
    at), HH and DH points labelled; axes V (m/s) and Fz (kN).

    Parameters
    ----------
    curves, points
        The curves and codimension-two points of
        :func:`shimmylab.analyses.bifurcation_set.bifurcation_set` (``result.curves``,
        ``result.points``) or of :mod:`shimmylab.analyses.two_param`.
    title
        Title of the axes.
    ax
        The Axes to draw into (e.g. over a map already drawn there); default a new figure.

    Returns
    -------
    Figure
        The new figure, or the one ``ax`` belongs to.
    """
    fig, ax, _ = _axes(ax, figsize=(7.5, 5.5))
    styles = {"sl": ("tab:green", "SL"), "torus": ("black", "T"), "grazing": ("tab:olive", "G")}
    for c in curves:
        p1, p2 = c.attrs.get("params", ["V", "Fz"])
        x, y = np.asarray(c["V"]), np.asarray(c["Fz"]) * 1e-3
        mode = (c.attrs.get("mode") or " ")[0]
        if c.kind == "hopf":
            sub = np.asarray(c["l1"]) > 0
            for i0, i1, st in _stability_runs(~sub):
                ax.plot(x[i0:i1], y[i0:i1], color="tab:red", lw=1.6, ls="-" if st else "--")
            colour, name = "tab:red", "H" + mode
        else:
            colour, name = styles.get(c.kind, ("tab:gray", c.kind))
            name += mode if c.kind == "torus" else ""
            for end in c.attrs.get("ends_at", []):
                k = 0 if np.hypot(x[0] - end["V"], y[0] - end["Fz"] * 1e-3) < np.hypot(
                    x[-1] - end["V"], y[-1] - end["Fz"] * 1e-3) else -1
                if (x[k], y[k]) != (end["V"], end["Fz"] * 1e-3):  # not computed to it
                    ax.plot([x[k], end["V"]], [y[k], end["Fz"] * 1e-3], color=colour,
                            lw=1.2)
            ax.plot(x, y, color=colour, lw=1.2)
        k = int(np.argmax(y))
        ax.annotate(name, (x[k], y[k]), textcoords="offset points", xytext=(4, 4),
                    color=colour)
    for sp in points or []:
        if sp.kind in ("HH", "DH", "BT", "ZH"):
            ax.plot(sp.values["V"], sp.values["Fz"] / 1e3, "ko", ms=5)
            ax.annotate(sp.kind, (sp.values["V"], sp.values["Fz"] / 1e3),
                        textcoords="offset points", xytext=(5, -10), fontsize=9)
    ax.set_xlabel("V (m/s)")
    ax.set_ylabel("Fz (kN)")
    ax.grid(alpha=0.3)
    ax.plot([], [], color="tab:red", label="Hopf (supercritical)")
    ax.plot([], [], color="tab:red", ls="--", label="Hopf (subcritical)")
    kinds = {c.kind for c in curves}
    if "sl" in kinds:
        ax.plot([], [], color="tab:green", label="fold of cycles (SL)")
    if "torus" in kinds:
        ax.plot([], [], color="black", label="torus (Tt, Tl)")
    if "grazing" in kinds:
        ax.plot([], [], color="tab:olive", label="grazing of a switching surface (G)")
    ax.legend(loc="upper right", fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    return _root(fig)


def rake_study(curves: dict[str, dict[str, Any]], ax: Axes | None = None) -> Figure:
    """Fig. 6b style: the extremal speeds of the Ht isola against the rake angle.

    Parameters
    ----------
    curves
        Per curve name (e.g. ``Hmin_t``), its ``phi_rad`` and ``V_m_s`` arrays, as
        ``shimmylab rake --json`` gives them.
    ax
        The Axes to draw into; default a new figure.

    Returns
    -------
    Figure
        The new figure, or the one ``ax`` belongs to.
    """
    fig, ax, _ = _axes(ax, figsize=(6.0, 4.0))
    for name, d in curves.items():
        ax.plot(np.degrees(d["phi_rad"]), d["V_m_s"], lw=1.6, label=name)
    ax.set_xlabel("φ (deg)")
    ax.set_ylabel("V (m/s)")
    ax.grid(alpha=0.3)
    ax.legend()
    return _root(fig)


REGION_COLOURS = {0: "#bdbdbd", 1: "#ffffff", 2: "#f4a582", 3: "#92c5de", 4: "#c2a5cf",
                  5: "#fddbc7", 6: "#d1e5f0", 7: "#fee08b", 8: "#878787"}
"""Fill colour of each region code of :data:`shimmylab.analyses.regions.REGIONS`."""


def region_map(ds: xr.Dataset, curves: list[Any] | None = None, check: Any = None,
               title: str | None = None, points: list[Any] | None = None,
               ax: Axes | None = None) -> Figure:
    """The regions of a map from :func:`shimmylab.analyses.regions.region_map` over V (m/s)
    and Fz (kN): one colour per attractor set, conflicting faces hatched, the curves drawn
    as by :func:`two_parameter_diagram` (Hopf red with subcritical parts dashed, SL green,
    torus black, named), the codimension-two ``points`` labelled and, from a
    :class:`~shimmylab.analyses.regions.SimulationCheck`, the simulated points (circles
    where the simulations agree with the map, red crosses where they do not).

    ``ax`` is the Axes to draw into (the legend goes to its right); default a new figure.
    Returns the new figure, or the one ``ax`` belongs to.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    from shimmylab.analyses.regions import REGION_LABELS

    fig, ax, _ = _axes(ax, figsize=(8.0, 6.0))
    V, Fz = ds["V"].values, ds["Fz"].values / 1e3
    codes = sorted(REGION_LABELS)
    cmap = ListedColormap([REGION_COLOURS[c] for c in codes])
    norm = BoundaryNorm(np.arange(len(codes) + 1) - 0.5, len(codes))
    region = ds["region"].values
    ax.pcolormesh(V, Fz, region, cmap=cmap, norm=norm, shading="nearest", rasterized=True)
    if bool(ds["conflict"].values.any()):
        ax.contourf(V, Fz, ds["conflict"].values.astype(float), levels=[0.5, 1.5],
                    colors="none", hatches=["///"])
    curve_handles: list[Any] = []
    if curves:
        two_parameter_diagram(curves, points, ax=ax)
        curve_handles = list(ax.get_legend_handles_labels()[0])
    handles: list[Any] = [Patch(facecolor=REGION_COLOURS[c], edgecolor="0.5",
                                label=REGION_LABELS[c])
               for c in codes if np.any(region == c)]
    if bool(ds["conflict"].values.any()):
        handles.append(Patch(facecolor="none", edgecolor="0.3", hatch="///",
                             label="conflict: a curve is missing"))
    if check is not None:
        pts = list(check.points)
        good = [p for p in pts if p.agree]
        bad = [p for p in pts if not p.agree]
        ax.plot([p.V for p in good], [p.Fz / 1e3 for p in good], "o", mfc="none", mec="k",
                ms=4, label=f"simulation agrees ({len(good)})")
        ax.plot([p.V for p in bad], [p.Fz / 1e3 for p in bad], "x", color="tab:red", ms=6,
                mew=1.5, label=f"simulation disagrees ({len(bad)})")
        handles += [h for h in ax.get_legend_handles_labels()[0] if h not in curve_handles]
    handles += curve_handles
    ax.set_xlim(V[0], V[-1])
    ax.set_ylim(Fz[0], Fz[-1])
    ax.set_xlabel("V (m/s)")
    ax.set_ylabel("Fz (kN)")
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title(title or "regions by stable attractors", fontsize=10)
    return _root(fig)


def stress_history(report: Any, ax: Axes | None = None) -> Figure:
    """Normal, shear and von Mises stress (MPa) at the critical fibre angle over the
    analysed time (one period of a periodic shimmy) of a
    :class:`~shimmylab.analyses.stress.StressReport`.

    ``ax`` is the Axes to draw into; default a new figure.  Returns the new figure, or the
    one ``ax`` belongs to.
    """
    fig, ax, _ = _axes(ax, figsize=(7.0, 4.0))
    h = report.history
    t = np.asarray(h["t_s"])
    for key, label, colour in (("sigma_Pa", "σ", "tab:blue"), ("tau_Pa", "τ", "tab:green"),
                               ("von_mises_Pa", "von Mises", "tab:red")):
        ax.plot(t, np.asarray(h[key]) / 1e6, color=colour, lw=1.4, label=label)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("stress (MPa)")
    ax.set_title(f"{report.motion} at V = {report.V:g} m/s, Fz = {report.Fz / 1e3:g} kN; "
                 f"{report.station}, θc = {np.degrees(report.critical_angle_rad):.0f}°",
                 fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _root(fig)


def stress_map(ds: xr.Dataset, curves: list[Any] | None = None,
               points: list[Any] | None = None, ax: Panels | None = None) -> Figure:
    """Safe life of the shimmy attractors over (V, Fz) (from
    :func:`shimmylab.analyses.stress_map.stress_map`): one panel per family of the model's
    oscillatory modes (e.g. torsional, lateral), filled contours of log10(safe life / s),
    straight rolling blank, the bistable points outlined, and the curves of a bifurcation
    set drawn over it as in Fig. 3.

    ``ax`` is one Axes per family, in the order of ``ds["family"]`` (the colour bar takes
    room from all of them); default a new figure, the panels side by side.  Returns the
    new figure, or the one ``ax`` belongs to.
    """
    families = [str(f) for f in ds["family"].values]
    n = max(len(families), 1)
    fig, axes, _ = _panels(ax, n, ", ".join(families) or "one family", nrows=1, ncols=n,
                           figsize=(6.0 * n, 5.0), sharey=True, layout="constrained")
    V, Fz = ds["V"].values, ds["Fz"].values / 1e3
    # unlimited life (the stress cycle stays compressive: no SWT damage) shown at the top
    life = np.log10(np.clip(ds["seconds_to_failure"].values, 1e-4, 1e20))
    levels = np.arange(-4.0, 20.5, 2.0)
    mappable: Any = None
    for ax, (k, family) in zip(axes, enumerate(families), strict=False):
        mot = ds["motion"].values[k]
        own = np.where(mot == k + 1, life[k], np.nan)
        mappable = ax.contourf(V, Fz, own, levels=levels, cmap="viridis_r")
        ax.contour(V, Fz, ds["bistable"].values.astype(float), levels=[0.5], colors="white",
                   linewidths=1.0, linestyles="--")
        if curves:
            two_parameter_diagram(curves, points, ax=ax)
        ax.set_xlim(V[0], V[-1])
        ax.set_ylim(Fz[0], Fz[-1])
        ax.set_title(f"{family} shimmy: log10 safe life (s); bistable region dashed",
                     fontsize=9)
    if mappable is not None:
        fig.colorbar(mappable, ax=axes, label="log10(safe life / s); 20: unlimited")
    return _root(fig)
