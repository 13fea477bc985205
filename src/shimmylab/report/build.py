"""Computations of the gear report: every section's tables, figures and captions.

:func:`build_report` validates the gear (file or preset name) and the options before any
computation, runs the sections of :data:`SECTIONS` in order, each writing its PNG figures
into ``img/`` of a temporary sibling folder of the output and returning a
:class:`Section` (paragraphs, :class:`Table` and :class:`Figure` items), renders the page
with :func:`shimmylab.report.html.render` and only then renames the folder onto the output.
On any error the temporary folder is removed: nothing is left behind.

All numbers are SI inside; tables show them in the units named in their headers.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.progress import Progress, quiet
from shimmylab.units import display_scale, pretty_unit

if TYPE_CHECKING:
    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear
    from shimmylab.structures import TubeSection
    from shimmylab.structures.materials import Material

__all__ = ["Figure", "ReportOptions", "Section", "Table", "build_report", "check_inputs",
           "resolve_gear"]


# --------------------------------------------------------------------------- document
@dataclass
class Table:
    """A table: ``id`` (HTML id), caption, header cells and rows of text cells."""

    id: str
    caption: str
    header: list[str]
    rows: list[list[str]]


@dataclass
class Figure:
    """An image in ``img/`` (``src`` relative to ``index.html``) with its caption."""

    src: str
    caption: str
    alt: str


@dataclass
class Section:
    """One section of the report: title, anchor and items (str paragraphs, tables,
    figures) in order; ``seconds`` is its computing time."""

    id: str
    title: str
    items: list[str | Table | Figure] = field(default_factory=list)
    seconds: float = 0.0


@dataclass(frozen=True)
class ReportOptions:
    """Options of :func:`build_report`.

    Attributes
    ----------
    Fz_rows
        Forces of the one-parameter diagrams, N (the first is also the force of the
        sensitivity study).
    quick
        Coarser grids (stability map 80 × 80, stress map 12 × 12, shorter simulations,
        coarser damper test grid, 5 ms scenario output) for tests and previews.
    workers
        Processes for the bifurcation set, region map and stress map.
    envelope_V, envelope_Fz
        Operating envelope of the damper study, m/s and N.
    model
        The model (a name, ``file.py:Class``, ``package.module:Class`` or a plugin, see
        :func:`shimmylab.model.get_model`); None (the default): the gear's model.  Given
        with a gear file for another model, it is refused in one line.
    """

    Fz_rows: tuple[float, ...] = (150e3, 500e3)
    quick: bool = False
    workers: int = 2
    envelope_V: tuple[float, float] = (5.0, 150.0)
    envelope_Fz: tuple[float, float] = (30e3, 180e3)
    model: str | None = None


@dataclass
class _Context:
    """What the sections share: inputs, options, the image folder and earlier results."""

    model: Model
    gear: Gear
    source: str
    stations: list[TubeSection]
    stations_from_file: bool
    materials: dict[str, Material]
    options: ReportOptions
    img: Path
    figure_count: int = 0
    shared: dict[str, Any] = field(default_factory=dict)

    @property
    def station(self) -> TubeSection:
        return self.stations[0]

    def figure(self, fig: Any, name: str, caption: str, alt: str) -> Figure:
        """Save a matplotlib figure as ``img/<name>.png`` and return its report item."""
        from shimmylab import plot as plots

        self.figure_count += 1
        plots.save(fig, self.img / f"{name}.png", dpi=100)
        return Figure(f"img/{name}.png", f"Figure {self.figure_count}. {caption}", alt)


# --------------------------------------------------------------------------- inputs
def resolve_gear(gear: str | os.PathLike[str] | None, model: Model | None = None
                 ) -> tuple[Gear, list[TubeSection], dict[str, Material], str, bool]:
    """The gear of a gear file or preset name, validated.

    ``gear`` may also be a preset of ``model`` (a model instance), or None for the
    model's first preset.

    Returns
    -------
    (gear, stations, materials, source, stations_from_file)
        ``stations`` is the file's ``[[station]]`` list, or the derived default section
        when there is none (``stations_from_file`` False); ``source`` the file path or
        ``"preset NAME"``.

    Raises
    ------
    InputError
        For a missing file that is no preset name, and for every problem of the file.
    """
    from shimmylab.io.gearfile import load_gear, load_structure
    from shimmylab.model.params import PRESETS, Gear, default_gear, preset
    from shimmylab.structures import default_section

    if gear is None:
        from shimmylab.model.params import DEFAULT_MODEL, model_of

        g = default_gear(model if model is not None else model_of(DEFAULT_MODEL))
        return g, [default_section()], {}, f"preset {g.name}", False
    text = os.fspath(gear)
    path = Path(text)
    own = dict(model.presets) if model is not None else {}
    if not path.exists() and text in own and model is not None:
        g = Gear(name=text, model=model.import_name or model.name, laws=model.variant,
                 **{k: v for k, v in own[text].items() if k in model.param_specs})
        return g, [default_section()], {}, f"preset {text}", False
    if not path.exists() and text in PRESETS:
        return preset(text), [default_section()], {}, f"preset {text}", False
    if not path.exists():
        raise InputError("GEAR", text, "a gear file (TOML) or a preset name: "
                         + ", ".join([*own, *(k for k in PRESETS if k not in own)]))
    g = load_gear(path)
    stations, materials = load_structure(path)
    from_file = not (len(stations) == 1 and stations[0] == default_section())
    return g, stations, materials, str(path), from_file


def _check_options(options: ReportOptions) -> None:
    from shimmylab.model.params import OPERATING_SPECS

    if not options.Fz_rows:
        raise InputError("Fz_rows", "", "at least one force, e.g. 150kN,500kN")
    for fz in options.Fz_rows:
        OPERATING_SPECS["Fz"].check(fz)
        if not 1e3 <= fz <= 1200e3:
            raise InputError("Fz_rows", fz, "forces between 1 kN and 1200 kN")
    if isinstance(options.workers, bool) or int(options.workers) < 1:
        raise InputError("workers", options.workers, "an integer >= 1")
    for name, (lo, hi) in (("envelope V", options.envelope_V),
                           ("envelope Fz", options.envelope_Fz)):
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
            raise InputError(name.replace(" ", "_"), (lo, hi), "start:stop, "
                             "0 <= start < stop")
    if options.envelope_V[0] <= 0:
        raise InputError("envelope_V", options.envelope_V, "speeds > 0 m/s")


# --------------------------------------------------------------------------- helpers
def _f(value: float | None, digits: int = 4) -> str:
    from shimmylab.units import format_number

    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    if isinstance(value, float) and math.isinf(value):
        return "unlimited" if value > 0 else "−∞"
    return format_number(float(value), digits)


def _life(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return "unlimited"
    return f"{_f(seconds, 3)} s ({_f(seconds / 3600, 3)} h)"


def _share(fraction: float) -> str:
    pct = 100 * float(fraction)
    return "<0.1" if 0 < pct < 0.05 else f"{pct:.1f}"


# key suffix of a profile setting -> the unit it is shown in (scales from shimmylab.units)
_SETTING_UNITS = {"_m_s2": "m/s²", "_m_s": "m/s", "_N": "kN", "_s": "s"}


def _setting(key: str, value: float) -> str:
    """A profile setting ``V_R_m_s`` = 80 as ``V_R 80 m/s``."""
    for suffix, unit in _SETTING_UNITS.items():
        if key.endswith(suffix):
            return f"{key[: -len(suffix)]} {_f(value / display_scale(unit), 4)} {unit}"
    return f"{key} {_f(value, 4)}"


def _kn(value: float) -> str:
    return _f(value / 1e3, 4)


def _stored_regions(model: Model, gear: Gear) -> dict[str, float]:
    from shimmylab.analyses.bifurcation_set import store_path

    folder = store_path(model, gear, ("V", "Fz")).parent
    if not folder.exists():
        return {}
    return {p.name: p.stat().st_mtime for p in folder.glob("regions-*.nc")}


def _grid(quick: bool, full: int, coarse: int) -> int:
    return coarse if quick else full


# --------------------------------------------------------------------------- sections
def _section_gear(ctx: _Context) -> Section:
    from shimmylab.units import pretty_unit

    sec = Section("gear", "Gear parameters")
    g = ctx.gear
    sec.items.append(f"Gear {g.name!r} from {ctx.source}, model {ctx.model.label} "
                     f"({ctx.model.n_states} states: "
                     f"{', '.join(s.symbol for s in ctx.model.states)}).  Values are shown "
                     "in their display unit and in SI; the operating point (V, Fz) is given "
                     "per analysis.")
    rows = []
    for key, spec in ctx.model.param_specs.items():
        value = float(getattr(g, key))
        rows.append([key, spec.symbol, spec.description, spec.format(value),
                     f"{_f(value, 6)} {pretty_unit(spec.unit)}".strip()])
    sec.items.append(Table("gear-parameters", f"Parameters of gear {g.name!r} for model "
                           f"{ctx.model.label} (from {ctx.source})",
                           ["key", "symbol", "description", "value", "SI value"], rows))
    st_rows = []
    for s in ctx.stations:
        st_rows.append([s.name, _f(s.D_m * 1e3, 5), _f(s.t_m * 1e3, 4), s.material.name,
                        _f(s.Kt, 3), _f(s.Kf if s.Kf is not None else s.Kt, 3)])
    origin = ("the gear file's [[station]] tables" if ctx.stations_from_file else
              "no [[station]] in the gear: the derived default tube, I = kδ lg / (3E) with "
              "a 15 mm wall")
    sec.items.append(Table("stations", f"Strut stations ({origin}); the first is used "
                           "for the stresses and fatigue", ["station", "D (mm)", "t (mm)",
                                                            "material", "Kt", "Kf"], st_rows))
    mats: dict[str, Material] = {s.material.name: s.material for s in ctx.stations}
    mats.update(ctx.materials)
    m_rows = [[m.name, _f(m.E_Pa / 1e9, 4), _f(m.sigma_y_Pa / 1e6, 5),
               _f(m.sigma_u_Pa / 1e6, 5),
               _f(m.sigma_f_Pa / 1e6, 5) if m.sigma_f_Pa is not None else "—",
               _f(m.b, 4) if m.b is not None else "—", m.source] for m in mats.values()]
    sec.items.append(Table("materials", "Materials of the stations (and the file's own)",
                           ["material", "E (GPa)", "σ_y (MPa)", "σ_u (MPa)", "σ'_f (MPa)",
                            "b", "source"], m_rows))
    return sec


def _hopf_forces(options: ReportOptions) -> list[float]:
    base = {50e3, 100e3, 150e3, 300e3, 500e3, 650e3}
    base.update(f for f in options.Fz_rows if 10e3 <= f <= 700e3)
    return sorted(base)


def _section_stability(ctx: _Context) -> Section:
    from shimmylab import plot as plots
    from shimmylab.analyses.stability import (
        double_hopf_points,
        linear_hopf_points,
        stability_map,
    )
    from shimmylab.report import figures

    sec = Section("stability", "Linear stability of straight rolling")
    m, g = ctx.model, ctx.gear
    n = _grid(ctx.options.quick, 400, 80)
    V = np.linspace(1.0, 250.0, n)
    Fz = np.linspace(10e3, 700e3, n)
    ds = stability_map(m, g, V, Fz)
    groups = tuple(m.oscillatory_groups)
    forces = _hopf_forces(ctx.options)
    hopf = [h for fz in forces for h in linear_hopf_points(m, g, fz, 0.5, 300.0)]
    dh = (double_hopf_points(m, g, np.linspace(1.0, 250.0, 80), np.linspace(10e3, 700e3, 80))
          if len(groups) >= 2 else [])
    ctx.shared["stability_map"] = ds
    share = float(ds["stable"].values.mean())
    sec.items.append(f"Straight rolling (x = 0) is stable on {100 * share:.1f} % of the "
                     f"window V 1–250 m/s × Fz 10–700 kN; largest growth rate "
                     f"{_f(float(ds['max_real'].max()))} 1/s.")
    sec.items.append(ctx.figure(
        plots.stability_map(ds, hopf, dh), "stability_map",
        f"Largest real part of the eigenvalues of the Jacobian at straight rolling over a "
        f"{n} × {n} grid (V 1–250 m/s, Fz 10–700 kN), batched eigenvalues (Aberth "
        f"iteration on the characteristic polynomial); the zero contour of each named mode "
        f"({', '.join(groups)}) is its Hopf curve; squares: the linear Hopf points "
        f"of the table (Brent's method on LAPACK eigenvalues, 1e-10 m/s); HH: double-Hopf "
        f"points (MINPACK hybr on both real parts, seeded on an 80 × 80 grid).  Dotted: "
        f"stable.", "stability map"))
    sec.items.append(ctx.figure(
        figures.damping_ratios(ds, groups), "damping_ratio",
        f"Damping ratio ζ = −Re λ/|λ| of each oscillatory mode on the same {n} × {n} grid; "
        f"modes are named by the share of each group's energy ({', '.join(groups)}) in the "
        f"eigenvector, "
        f"not by frequency order.  Negative ζ (red): the mode grows.", "damping ratios"))
    rows = [[_kn(h.Fz), _f(h.V, 7), _f(h.frequency_Hz, 6), h.mode,
             "destabilising" if h.crossing > 0 else "stabilising"] for h in hopf]
    sec.items.append(Table("hopf-points", "Linear Hopf points of straight rolling in V "
                           f"(window 0.5–300 m/s) at Fz = {', '.join(_kn(f) for f in forces)} "
                           "kN: grid of 600 speeds, refined by Brent's method to 1e-10 m/s",
                           ["Fz (kN)", "V (m/s)", "f (Hz)", "mode", "crossing in V"], rows))
    if dh:
        sec.items.append(Table("double-hopf", "Double-Hopf points (both oscillatory modes "
                               "critical)", ["V (m/s)", "Fz (kN)", "frequencies (Hz)"],
                               [[_f(d.V, 6), _kn(d.Fz),
                                 ", ".join(f"{k} {_f(w / (2 * np.pi), 5)}"
                                           for k, w in d.omegas.items())] for d in dh]))
    return sec


def _section_diagram(ctx: _Context) -> Section:
    from shimmylab import plot as plots
    from shimmylab.analyses.bifurcation_set import bifurcation_set, stored_region_map
    from shimmylab.analyses.regions import REGION_LABELS

    sec = Section("diagram", "Two-parameter diagram (V, Fz) and regions")
    m, g = ctx.model, ctx.gear
    start = time.perf_counter()
    try:
        bs = bifurcation_set(m, g, ("V", "Fz"), workers=ctx.options.workers)
    except InputError:
        raise
    except (RuntimeError, ArithmeticError, np.linalg.LinAlgError) as err:
        # as a stage of `paper`: the failure is stated, the report goes on without it
        return _hopf_curves_only(ctx, sec, err)
    if bs.failures:
        return _hopf_curves_only(ctx, sec, RuntimeError("; ".join(bs.failures)))
    t_set = time.perf_counter() - start
    before = _stored_regions(m, g)
    start = time.perf_counter()
    ds, added = stored_region_map(m, g, bs.curves, bs.window, workers=ctx.options.workers,
                                  ends=bs.points)
    t_map = time.perf_counter() - start
    after = _stored_regions(m, g)
    map_reused = bool(after) and after == before
    curves = [*bs.curves, *added]
    ctx.shared.update(curves=curves, points=bs.points, regions=ds, window=bs.window)
    n_curves = len(bs.curves)
    stored = (f"{bs.reused} of the {n_curves} curves were taken from the store of an "
              "earlier run (shimmylab's cache folder), the others computed now"
              if bs.reused else f"all {n_curves} curves were computed now and stored")
    region_note = ("the region map was taken from the store (unchanged model, gear, window "
                   "and curves)" if map_reused else "the region map was computed now "
                   "(one-parameter rows in V at "
                   + ", ".join(_kn(f) for f in _region_rows(bs.window)) + " kN) and stored")
    win = bs.window
    sec.items.append(f"Window V {win['V'][0]:g}–{win['V'][1]:g} m/s, Fz "
                     f"{win['Fz'][0] / 1e3:g}–{win['Fz'][1] / 1e3:g} kN.  {stored}; "
                     f"{region_note}.  Curves {t_set:.1f} s, region map {t_map:.1f} s.")
    sec.items.append(ctx.figure(
        plots.region_map(ds, curves, points=bs.points), "regions",
        f"Regions of the (V, Fz) plane by their stable attractors, as `shimmylab diagram "
        f"--regions`: the plane is cut into faces by the bifurcation curves (rasterised on "
        f"a {ds.sizes['V']} × {ds.sizes['Fz']} grid) and each face classified by the stable "
        f"branches of one-parameter diagrams in V crossing it (orthogonal collocation, "
        f"Floquet multipliers).  Curves: Hopf curves of straight rolling (red; continued "
        f"with the extended Hopf system, subcritical parts dashed), fold-of-cycles curves "
        f"SL from the degenerate-Hopf points DH (green) and torus curves from the "
        f"double-Hopf points HH (black).  Hatched faces: the rows disagree.  {stored}; "
        f"{region_note}.", "region map"))
    codes, counts = np.unique(ds["region"].values, return_counts=True)
    sec.items.append(Table("region-shares", "Share of the window of each region",
                           ["region", "share (%)"],
                           [[REGION_LABELS[int(c)], _share(k / counts.sum())]
                            for c, k in zip(codes, counts, strict=True)]))
    _curve_tables(sec, curves, bs.points)
    return sec


def _hopf_curves_only(ctx: _Context, sec: Section, err: BaseException) -> Section:
    """The diagram section when the fold-of-cycles or torus curves fail: the Hopf curves
    and their codimension-two points, no region map, and the failure in words."""
    from shimmylab import plot as plots
    from shimmylab.analyses import two_param

    curves = two_param.hopf_curves(ctx.model, ctx.gear, ("V", "Fz"))
    points = two_param.codim2_points(curves)
    ctx.shared.update(curves=curves, points=points, regions=None)
    why = f"{type(err).__name__}: {err}"
    ctx.shared["diagram_failure"] = why
    sec.items.append(f"The fold-of-cycles and torus curves of this gear could not be "
                     f"computed ({why}).  Shown: the Hopf curves of straight rolling with "
                     f"their codimension-two points only; there is no region map, and the "
                     f"time series below are taken on a fixed grid instead.")
    sec.items.append(ctx.figure(
        plots.two_parameter_diagram(curves, points), "hopf_curves",
        "Hopf curves of straight rolling in the (V, Fz) plane (continued with the extended "
        "Hopf system, subcritical parts dashed) with their double-Hopf (HH) and "
        "degenerate-Hopf (DH) points.", "Hopf curves"))
    _curve_tables(sec, curves, points)
    return sec


def _curve_tables(sec: Section, curves: list[Any], points: list[Any]) -> None:
    rows = []
    for sp in points:
        if sp.kind == "HH":
            freqs: list[float] = list(sp.data.get("frequencies_Hz") or [])
            detail = " and ".join(f"{_f(f, 5)} Hz" for f in freqs)
        else:
            detail = f"on the {sp.data.get('mode', '')} Hopf curve"
        rows.append([sp.label, sp.kind, _f(sp.values["V"], 6), _kn(sp.values["Fz"]),
                     detail])
    sec.items.append(Table("codim2-points", "Codimension-two points: double-Hopf (HH) and "
                           "degenerate-Hopf (DH, l1 = 0)",
                           ["label", "type", "V (m/s)", "Fz (kN)", "detail"], rows))
    kinds = {"hopf": "Hopf", "sl": "fold of cycles", "torus": "torus", "grazing": "grazing"}
    c_rows = []
    for c in curves:
        ends_at: Any = c.attrs.get("ends_at", [])
        ends = ", ".join(str(e["label"]) for e in ends_at)
        c_rows.append([kinds.get(c.kind, c.kind), str(c.attrs.get("mode", "")),
                       "closed" if c.attrs.get("closed") else "open",
                       f"{_f(float(np.min(c['V'])), 4)}–{_f(float(np.max(c['V'])), 4)}",
                       f"{_kn(float(np.min(c['Fz'])))}–{_kn(float(np.max(c['Fz'])))}",
                       ends or "—", str(c.message)])
    sec.items.append(Table("curves", "Bifurcation curves of the diagram",
                           ["curve", "mode", "shape", "V (m/s)", "Fz (kN)", "ends at",
                            "stop"], c_rows))


def _region_rows(window: dict[str, tuple[float, float]]) -> list[float]:
    from shimmylab.analyses.bifurcation_set import region_rows

    return region_rows(window)



def _section_one_param(ctx: _Context) -> Section:
    from shimmylab import plot as plots
    from shimmylab.analyses import one_param

    sec = Section("one-parameter", "One-parameter diagrams in V")
    m, g = ctx.model, ctx.gear
    ntst = 20 if ctx.options.quick else 40
    sec.items.append(f"Straight rolling continued in V from 0.5 to 180 m/s at each force, "
                     f"then the periodic shimmy orbits born at its Hopf points (orthogonal "
                     f"collocation, {ntst} mesh intervals of degree 4, pseudo-arclength "
                     f"continuation; Floquet multipliers give the stability and the fold "
                     f"SL, torus TR and period-doubling points).")
    for fz in ctx.options.Fz_rows:
        branches = one_param.diagram(m, g, "V", 0.5, 180.0, Fz=fz, ntst=ntst)
        tag = f"{fz / 1e3:g}".replace(".", "_")
        sec.items.append(ctx.figure(
            plots.bifurcation_diagram(branches, title=f"Fz = {fz / 1e3:g} kN"),
            f"one_param_{tag}kN",
            f"One-parameter bifurcation diagram in V at Fz = {fz / 1e3:g} kN (as Fig. 2 "
            f"of the paper): the largest deflections of straight rolling and of the shimmy "
            f"orbits; stable solid green, unstable dashed red; H Hopf, SL fold of cycles, "
            f"TR torus points.  {len(branches)} branches, collocation with {ntst} mesh "
            f"intervals.", f"bifurcation diagram at {fz / 1e3:g} kN"))
        rows = []
        for sp in (sp for b in branches for sp in b.special_points):
            if sp.kind == "EP":
                continue
            if sp.kind == "H":
                detail = f"l1 = {_f(sp.data.get('l1'), 3)} ({sp.data.get('criticality', '')})"
            elif sp.kind == "TR":
                detail = f"rotation {_f(sp.data.get('rotation_number'), 4)}"
            else:
                detail = ""
            freq = sp.frequency_Hz
            rows.append([sp.label, sp.kind, _f(sp.values["V"], 6),
                         _f(freq, 5) if freq == freq else "—", sp.stability or "—", detail])
        sec.items.append(Table(f"special-points-{tag}kN", f"Special points at Fz = "
                               f"{fz / 1e3:g} kN", ["label", "type", "V (m/s)", "f (Hz)",
                                                    "stability", "detail"], rows))
    return sec


_SMALL_KICK = 1e-3
_LARGE_KICKS = (math.radians(10.0), 0.04)
"""Starts of the time series: every oscillatory group's first state deflected by
``_SMALL_KICK`` ("small"), or the k-th group's first state alone by ``_LARGE_KICKS[k]``
(named after the group; for the 2009 model 10° of torsion and 0.04 rad of bending)."""


def _starts(model: Model) -> dict[str, dict[str, float]]:
    firsts = [model.states[model.groups[g][0]].name for g in model.oscillatory_groups]
    out = {"small": {s: _SMALL_KICK for s in firsts}}
    for group, first, kick in zip(model.oscillatory_groups, firsts, _LARGE_KICKS,
                                  strict=False):
        out[group] = {first: kick}
    return out


def _representatives(ds: Any) -> list[dict[str, Any]]:
    """One point per region code present: the pixel deepest inside its largest face."""
    from scipy import ndimage

    from shimmylab.analyses.regions import REGION_LABELS

    region = ds["region"].values
    V, Fz = ds["V"].values, ds["Fz"].values
    # distances in fractions of the window; the window's edge counts as a boundary
    sampling = (1.0 / region.shape[0], 1.0 / region.shape[1])
    out = []
    for code in sorted(int(c) for c in np.unique(region)):
        if code == 0:
            continue
        mask = region == code
        labels, count = ndimage.label(mask)
        if count == 0:
            continue
        sizes = ndimage.sum(mask, labels, range(1, count + 1))
        biggest = labels == (int(np.argmax(sizes)) + 1)
        depth = ndimage.distance_transform_edt(np.pad(biggest, 1), sampling=sampling)
        j, i = np.unravel_index(int(np.argmax(depth[1:-1, 1:-1])), biggest.shape)
        out.append({"code": code, "label": REGION_LABELS[code], "V": float(V[i]),
                    "Fz": float(Fz[j])})
    return out


def _starts_for(code: int, model: Model) -> list[str]:
    """The starts of the time series at a region of ``code`` (the attractors it holds:
    straight rolling is reached from "small", each mode's shimmy from its own start)."""
    groups = list(model.oscillatory_groups) + ["", ""]
    picks = {4: [groups[0], groups[1]], 5: ["small", groups[0]], 6: ["small", groups[1]],
             8: ["small", groups[0], groups[1]]}.get(code, ["small"])
    return [k for k in picks if k]


_GRID_V = (20.0, 60.0, 120.0)
"""Speeds of the time series (m/s) when there is no region map to pick them from."""


def _section_time_series(ctx: _Context) -> Section:
    from shimmylab import plot as plots
    from shimmylab.analyses.simulation import simulate
    from shimmylab.report import figures

    sec = Section("time-series", "Representative time series")
    ds = ctx.shared.get("regions")
    t_end = 15.0 if ctx.options.quick else 30.0
    if ds is not None:
        picks = _representatives(ds)
        sec.items.append(f"One simulation at a point deep inside the largest face of each "
                         f"region kind of the map (two or three in the multistable regions, "
                         f"from different starts), t = 0…{t_end:g} s, explicit Runge–Kutta "
                         f"DOP853 (rtol 1e-8, output every 1 ms).  The motion is classified "
                         f"from the last half of the run by `simulate`.")
        sec.items.append(ctx.figure(
            figures.region_legend_points(ds, picks, ctx.shared["curves"],
                                         ctx.shared["points"]),
            "time_series_points", "The points of the time series (numbered as in the "
            "table) on the region map of the previous section.", "points"))
    else:  # no region map: a fixed grid, every start at each point
        fz = ctx.options.Fz_rows[0]
        picks = [{"code": 8, "label": "(no map)", "V": v, "Fz": fz} for v in _GRID_V]
        sec.items.append(f"No region map (see the previous section): one simulation from "
                         f"each start at V = {', '.join(f'{v:g}' for v in _GRID_V)} m/s, Fz = "
                         f"{fz / 1e3:g} kN, t = 0…{t_end:g} s, explicit Runge–Kutta DOP853 "
                         f"(rtol 1e-8, output every 1 ms).  The motion is classified from the "
                         f"last half of the run by `simulate`.")
    rows = []
    starts = _starts(ctx.model)
    units = {s.name: s.unit for s in ctx.model.states}
    for k, p in enumerate(picks, 1):
        for start in _starts_for(p["code"], ctx.model):
            x0 = starts.get(start, starts["small"])
            traj = simulate(p["V"], p["Fz"], gear=ctx.gear, model=ctx.model, x0=x0,
                            t_end=t_end)
            motion = traj.summary().motion
            start_text = ", ".join(f"{s} = {v:.4g} {units[s]}" for s, v in x0.items())
            rows.append([str(k), p["label"], _f(p["V"], 4), _kn(p["Fz"]), start_text,
                         motion])
            sec.items.append(ctx.figure(
                plots.time_series(traj, title=f"{k}: V = {p['V']:.1f} m/s, Fz = "
                                              f"{p['Fz'] / 1e3:.0f} kN, start {start_text}: "
                                              f"{motion}"),
                f"time_series_{k}_{start}",
                f"Time series at point {k} ({p['label']} in the map): V = {p['V']:.2f} m/s, "
                f"Fz = {p['Fz'] / 1e3:.1f} kN, from {start_text} (other states zero), "
                f"DOP853 with rtol 1e-8 for {t_end:g} s; the states of each mode group "
                f"and the model's outputs.  Settled motion: {motion}.",
                f"time series {k} {start}"))
    sec.items.insert(1, Table("time-series-table", "Representative points: the region "
                              "predicted by the map and the motion the simulation settled "
                              "to", ["#", "map region", "V (m/s)", "Fz (kN)", "start",
                                     "simulated motion"], rows))
    return sec


def _section_stress(ctx: _Context) -> Section:
    from shimmylab import plot as plots
    from shimmylab.analyses.stress import shimmy_stress
    from shimmylab.analyses.stress_map import stress_map
    from shimmylab.report import figures

    sec = Section("stress", "Strut stress and fatigue")
    m, g, station = ctx.model, ctx.gear, ctx.station
    n = _grid(ctx.options.quick, 50, 12)
    ds = stress_map(m, g, V=(5.0, 200.0, n), Fz=(20e3, 700e3, n), section=station,
                    workers=ctx.options.workers)
    curves, points = ctx.shared.get("curves"), ctx.shared.get("points")
    mat = station.material
    families = [str(f) for f in ds["family"].values]
    method = (f"{n} × {n} grid (V 5–200 m/s, Fz 20–700 kN); each force row swept in V by "
              f"simulation (DOP853, rtol 1e-7) with warm starts, once following the shimmy "
              f"of each mode ({', '.join(families)}) from a large deflection of it, 10 s "
              f"per point (15 s after a restart), the last 1 s analysed")
    sec.items.append(f"Station {station.name!r}: tube D = {station.D_m * 1e3:.4g} mm, t = "
                     f"{station.t_m * 1e3:.4g} mm, {mat.name} (σ_y {mat.sigma_y_Pa / 1e6:.5g} "
                     f"MPa; {mat.source}), Kt {station.Kt:g}, Kf "
                     f"{station.Kf if station.Kf is not None else station.Kt:g}.  Fatigue: "
                     "Smith–Watson–Topper on the critical plane (normal stress on 36 planes "
                     "at 16 fibre angles), Basquin, Miner; safe life = mean life / 3.")
    sec.items.append(ctx.figure(
        plots.stress_map(ds, curves, points), "stress_life",
        f"log10 of the safe life (s) of the shimmy attractors of each mode "
        f"({', '.join(families)}, left to right) at station {station.name!r}: {method}; "
        f"one cycle per period of the "
        f"critical-plane normal stress σ_n, SWT mean-stress correction, worst fibre angle "
        f"and plane.  Blank: straight rolling or the other attractor.  White dashed: "
        f"bistable points.  Curves from the two-parameter section.", "safe life map"))
    sec.items.append(ctx.figure(
        figures.stress_amplitude(ds, curves, points), "stress_amplitude",
        f"Amplitude of the critical-plane normal stress σ_n,a (MPa, with Kf) of each shimmy "
        f"attractor, same map ({method}).", "stress amplitude map"))
    mot = ds["motion"].values
    life = ds["seconds_to_failure"].values
    vm = ds["von_mises_max_Pa"].values
    amp = ds["stress_amplitude_Pa"].values
    cand = []
    for k, family in enumerate(ds["family"].values):
        for j, fz in enumerate(ds["Fz"].values):
            for i, v in enumerate(ds["V"].values):
                if mot[k, j, i] == k + 1:
                    cand.append((float(life[k, j, i]), -float(vm[k, j, i]), str(family),
                                 float(v), float(fz), float(vm[k, j, i]),
                                 float(amp[k, j, i]), bool(ds["bistable"].values[j, i])))
    cand.sort()
    worst = [c for fam in ds["family"].values for c in [c for c in cand
                                                        if c[2] == str(fam)][:5]]
    rows = [[_f(v, 4), _kn(fz), f"{fam} shimmy" + (" (bistable)" if bi else ""),
             _f(vmax / 1e6, 4), _f(a / 1e6, 4), _life(lf),
             "yes" if vmax > mat.sigma_y_Pa else "no"]
            for lf, _, fam, v, fz, vmax, a, bi in worst]
    sec.items.append(Table("worst-points", "The points of the stress map with the shortest "
                           f"safe life, five per attractor ({len(cand)} shimmy attractor "
                           f"points of {mot.shape[1] * mot.shape[2]} grid points × 2 sweeps)"
                           f"; beyond yield (σ_y = {mat.sigma_y_Pa / 1e6:.5g} MPa): the "
                           "stress exceeds the limit of the linear model and a fatigue "
                           "figure there is meaningless",
                           ["V (m/s)", "Fz (kN)", "attractor", "von Mises max (MPa)",
                            "σ_n,a (MPa)", "safe life", "beyond yield"], rows))
    # one point report: the worst torsional point below yield off the bistable region
    first = str(ds["family"].values[0])  # the first mode group of the map
    ok = [c for c in cand if c[2] == first and not c[7] and c[5] < mat.sigma_y_Pa]
    v_pt, fz_pt = (ok[0][3], ok[0][4]) if ok else (40.0, 150e3)
    rep = shimmy_stress(v_pt, fz_pt, model=m, gear=g, section=station)
    why = (f"the {first} point of the map with the shortest safe life below yield, off the "
           "bistable region" if ok else f"the guide's example point (no {first} point of "
           "the map qualified)")
    sec.items.append(f"Point report (as `shimmylab stress`) at V = {v_pt:.4g} m/s, Fz = "
                     f"{fz_pt / 1e3:.4g} kN, {why}: {rep.motion}"
                     + (f" at {rep.frequency_Hz:.4g} Hz" if rep.frequency_Hz > 0 else "")
                     + f"; von Mises max {rep.von_mises_max_Pa / 1e6:.4g} MPa, shear max "
                     f"{rep.tau_max_Pa / 1e6:.4g} MPa; fatigue ({rep.route}): damage "
                     f"{_f(rep.damage_per_s, 3)} per s, safe life "
                     f"{_life(rep.seconds_to_failure)}.")
    l_rows = [[name, unit, _f(d["amplitude"] / s, 5), _f(d["mean"] / s, 5),
               _f(d["peak"] / s, 5)] for name, d in rep.loads.items()
              for unit, s in [_kilo(name)]]
    sec.items.append(Table("point-loads", f"Internal loads at V = {v_pt:.4g} m/s, Fz = "
                           f"{fz_pt / 1e3:.4g} kN (torque-link lever arm 0.15 m)",
                           ["load", "unit", "amplitude", "mean", "peak"], l_rows))
    for w in rep.warnings:
        sec.items.append(f"Warning: {w}")
    if rep.history:
        sec.items.append(ctx.figure(
            plots.stress_history(rep), "stress_point",
            f"Normal stress σ, shear τ and von Mises stress at the critical fibre angle over "
            f"the analysed time at V = {v_pt:.4g} m/s, Fz = {fz_pt / 1e3:.4g} kN: simulated "
            f"40 s from δ = 1 mrad, a periodic shimmy refined to its orbit by shooting and "
            f"one period analysed (16 fibre angles, Kt).", "stress history"))
    return sec


def _kilo(load: str) -> tuple[str, float]:
    """Unit and scale of an internal load in the tables: kN m for a moment, kN for a force
    (units from :data:`shimmylab.structures.loads.COMPONENTS`), else SI."""
    from shimmylab.structures import loads

    unit = str(getattr(loads, "COMPONENTS", {}).get(load, ""))
    if not unit:
        return "SI", 1.0
    shown = "kN*m" if "m" in unit else "kN"
    return pretty_unit(shown), display_scale(shown)


def _section_design(ctx: _Context) -> Section:
    from shimmylab.analyses.damper import damper_study
    from shimmylab.analyses.sensitivity import hopf_sensitivity, parameter_spec
    from shimmylab.plot.damper import damper_study as damper_figure
    from shimmylab.plot.sensitivity import tornado

    sec = Section("design", "Design studies: damper and sensitivity")
    m, g, opt = ctx.model, ctx.gear, ctx.options
    n_test = 31 if opt.quick else 61
    try:  # a model without the damper's parameter says so in one line
        study: Any = damper_study(m, g, opt.envelope_V, opt.envelope_Fz, n_test=n_test)
    except InputError as err:
        sec.items.append(f"No damper study for model {m.label}: {err}.")
        study = None
    if study is not None:
        lo, hi = study.c_range
        env = (f"V {opt.envelope_V[0]:g}–{opt.envelope_V[1]:g} m/s × Fz "
               f"{opt.envelope_Fz[0] / 1e3:g}–{opt.envelope_Fz[1] / 1e3:g} kN")
        sec.items.append(ctx.figure(
            damper_figure(study), "damper",
            f"Damper study over the envelope {env}, cψ searched in [{lo:g}, {hi:g}] N m s/rad:"
            f" left, the largest real part of each mode over the envelope against cψ (stable "
            f"intervals shaded); right, the largest real part over the envelope at c_min.  "
            f"The ends of the stable intervals are candidate values of cψ from Hopf points at "
            f"the corners, extrema of Hopf curves continued along the edges and interior "
            f"critical points (continuation of the extended Hopf system), each interval "
            f"tested once on a {n_test} × {n_test} envelope grid; {study.seconds:.1f} s.",
            "damper study"))
        rows = []
        for k, iv in enumerate(study.intervals, 1):
            def end(p: Any) -> str:
                if p is None:
                    return "end of the search range"
                return (f"{p.mode} Hopf point at V = {p.V:.4g} m/s, Fz = {p.Fz / 1e3:.4g} "
                        f"kN ({p.source}, {p.omega / (2 * np.pi):.4g} Hz)")
            rows.append([str(k), _f(iv.lower, 6), _f(iv.upper, 6), end(iv.lower_point),
                         end(iv.upper_point)])
        if not rows:
            for u in study.unstable:
                rows.append(["—", "—", "—", u.describe(study.c_range, study.Fz_range), ""])
        sec.items.append(Table("damper", f"Torsional damping cψ keeping straight rolling "
                               f"stable over {env}: c_min = {_f(study.c_min, 6)}, c_max = "
                               f"{_f(study.c_max, 6) if study.c_max is not None else 'none'}"
                               " N m s/rad", ["interval", "cψ from (N m s/rad)",
                                              "cψ to (N m s/rad)", "lower end", "upper end"],
                               rows))
    fz = opt.Fz_rows[0]
    res = hopf_sensitivity(m, g, fz)
    top = 6
    sec.items.append(ctx.figure(
        tornado(res, top=10), "sensitivity",
        f"Elasticity (p/V_c) dV_c/dp of each Hopf boundary V_c of straight rolling at Fz = "
        f"{fz / 1e3:g} kN for the ten most influential gear parameters: implicit "
        f"differentiation of the extended Hopf system (Newton-refined boundary, one LU "
        f"factorisation for all parameters).", "sensitivity tornado"))
    if not res.boundaries:
        sec.items.append(f"No Hopf boundary of straight rolling at Fz = {fz / 1e3:g} kN in "
                         "V 0.5–300 m/s.")
    for i, b in enumerate(res.boundaries, 1):
        ranked = [s for s in b.ranked() if s.rank is not None][:top]
        rows = [[str(s.rank), s.name if s.symbol == s.name else f"{s.name} ({s.symbol})",
                 parameter_spec(s.name, m).format(s.value), _f(s.dV_dp, 5),
                 s.dV_dp_unit.removeprefix("m/s per "), _f(s.elasticity, 4)] for s in ranked]
        sec.items.append(Table(f"sensitivity-{i}", f"Boundary {i} at Fz = {fz / 1e3:g} kN: "
                               f"V_c = {b.V:.6g} m/s, {b.mode} ({b.frequency_Hz:.5g} Hz), "
                               f"{'destabilising' if b.crossing > 0 else 'stabilising'}; top "
                               f"{len(rows)} parameters by |elasticity|",
                               ["rank", "parameter", "value", "dV_c/dp", "(m/s per)",
                                "elasticity"], rows))
    return sec


def _section_scenarios(ctx: _Context) -> Section:
    from shimmylab.analyses import scenario as sc
    from shimmylab.plot import scenario as scplot

    sec = Section("scenarios", "Operating scenarios: takeoff and landing")
    dt = 5e-3 if ctx.options.quick else 1e-3
    sec.items.append(f"The built-in profiles with their default settings (illustrative, "
                     f"not from the paper), simulated with the non-autonomous kernel "
                     f"(DOP853, rtol 1e-8, output every {dt * 1e3:g} ms) from ψ = 1e-3 rad; "
                     "shimmy onsets where a modal amplitude reaches its threshold (0.1° in ψ) "
                     "and stops below half of it; fatigue by rainflow of the critical-plane "
                     f"normal stress over the whole run at station {ctx.station.name!r}.")
    summary_rows = []
    peak_names: list[str] = []
    for name in ("takeoff", "landing"):
        prof = sc.make_profile(name)
        res = sc.run_scenario(prof, gear=ctx.gear, model=ctx.model, section=ctx.station,
                              dt_out=dt)
        settings = ", ".join(_setting(k, v) for k, v in prof.settings.items())
        ev_rows = [[e.kind, e.mode, _f(e.t, 5), _f(e.V, 4), _kn(e.Fz),
                    "unstable" if e.linearly_unstable else "stable"] for e in res.events]
        if not ev_rows:
            ev_rows = [["none", "—", "—", "—", "—", "—"]]
        sec.items.append(Table(f"scenario-{name}", f"{name}: shimmy events (settings: "
                               f"{settings})", ["event", "mode", "t (s)", "V (m/s)",
                                                "Fz (kN)", "straight rolling there"],
                               ev_rows))
        pk = res.peak_loads
        peak_names = peak_names or list(pk)
        summary_rows.append([name, f"{res.t[0]:g}–{res.t[-1]:.4g}", str(len(res.events)),
                             *(_f(pk[k] / _kilo(k)[1], 4) if k in pk else "—"
                               for k in peak_names),
                             _f(res.von_mises_max_Pa / 1e6, 4), _f(res.damage, 3),
                             res.status])
        sec.items.append(ctx.figure(
            scplot.history(res), f"scenario_{name}_history",
            f"{name}: V and Fz of the profile, the leading state of each mode group with "
            f"its modal amplitude and the strut loads over time; onsets solid, stops dashed "
            f"({res.nfev} right-hand-side evaluations, {res.runtime_s:.2f} s).",
            f"{name} history"))
        sec.items.append(ctx.figure(
            scplot.path(res, ctx.shared.get("curves"), ctx.shared.get("points"),
                        ctx.shared.get("regions")), f"scenario_{name}_path",
            f"{name}: the path through the (V, Fz) plane over the region map and curves of "
            f"the two-parameter section, coloured by the modal amplitude relative to the "
            f"onset threshold; onsets ▲, stops ▼.", f"{name} path"))
    sec.items.insert(1, Table("scenario-summary", "Peak loads and fatigue damage of each "
                              "scenario", ["scenario", "t (s)", "events",
                                           *(f"{k} peak ({_kilo(k)[0]})" for k in peak_names),
                                           "von Mises max (MPa)", "damage (Miner)",
                                           "status"], summary_rows))
    return sec


SECTIONS: tuple[tuple[str, str, Callable[[_Context], Section]], ...] = (
    ("gear", "gear parameters", _section_gear),
    ("stability", "stability map", _section_stability),
    ("diagram", "two-parameter diagram", _section_diagram),
    ("one-parameter", "one-parameter diagrams", _section_one_param),
    ("time-series", "time series", _section_time_series),
    ("stress", "stress and fatigue", _section_stress),
    ("design", "damper and sensitivity", _section_design),
    ("scenarios", "scenarios", _section_scenarios),
)
"""(id, progress title, function) of every section, in report order."""


# --------------------------------------------------------------------------- building
def _resolved(gear: str | os.PathLike[str] | None, options: ReportOptions
              ) -> tuple[tuple[Gear, list[TubeSection], dict[str, Material], str, bool],
                         Model]:
    """The gear (with stations, materials, source) and the model of the report: the gear's
    model unless ``options.model`` names one; both must agree."""
    from shimmylab.model import get_model

    asked = get_model(options.model) if options.model else None
    resolved = resolve_gear(gear, asked)
    model = resolved[0].for_model()
    if asked is not None and type(asked) is not type(model):
        raise InputError("model", options.model, f"the gear {resolved[3]} is for model "
                         f"{model.label}: drop --model, or give a gear for {asked.label}")
    return resolved, model


def check_inputs(gear: str | os.PathLike[str] | None, out: str | os.PathLike[str],
                 options: ReportOptions) -> tuple[Gear, list[TubeSection],
                                                  dict[str, Material], str, bool]:
    """Validate everything :func:`build_report` reads before it computes anything: the
    gear (file or preset, :func:`resolve_gear`), the options, the model name, the fatigue
    constants of the first station's material and the output path.

    Raises
    ------
    InputError
        For the first problem found, in one line.
    """
    resolved, _ = _resolved(gear, options)
    _check_options(options)
    resolved[1][0].material.require_fatigue()
    from shimmylab._files import check_folder_target

    check_folder_target(out, "out")
    return resolved


def build_report(gear: str | os.PathLike[str] | None, out: str | os.PathLike[str],
                 options: ReportOptions | None = None, *,
                 on_progress: Progress | None = None) -> Path:
    """Build the HTML report of a gear into the folder ``out``.

    Parameters
    ----------
    gear
        A gear file (TOML, see :mod:`shimmylab.io.gearfile`) or a preset name
        (``thota2009``); validated before any computation.
    out
        The report folder: ``index.html``, ``report.json`` (the tables and run
        information) and ``img/*.png``.  Built in a temporary sibling and renamed onto
        ``out`` when complete (an existing folder is replaced only then).
    options
        Forces, resolution, workers and the damper envelope (:class:`ReportOptions`).
    on_progress
        A :class:`~shimmylab.progress.Progress`: called as ``on_progress(k, n, title)``
        when section ``k + 1`` of ``n`` starts and as ``on_progress(k + 1, n, title)`` when
        it is done.

    Returns
    -------
    Path
        The report folder.

    Raises
    ------
    InputError
        For a bad gear or option, before anything is computed or written.
    """
    import shimmylab
    from shimmylab._json import dumps
    from shimmylab.model import model_spec
    from shimmylab.report.html import render
    from shimmylab.results import atomic_folder

    options = options or ReportOptions()
    g, stations, materials, source, from_file = check_inputs(gear, out, options)
    model = _resolved(gear, options)[1]
    target = Path(out).absolute()
    say = on_progress or quiet
    started = time.perf_counter()
    with atomic_folder(target, "out") as tmp:
        (tmp / "img").mkdir()
        ctx = _Context(model, g, source, stations, from_file, materials, options,
                       tmp / "img")
        sections = []
        for k, (_, title, func) in enumerate(SECTIONS):
            say(k, len(SECTIONS), title)
            t0 = time.perf_counter()
            sec = func(ctx)
            sec.seconds = time.perf_counter() - t0
            sections.append(sec)
            say(k + 1, len(SECTIONS), title)
        meta = {"gear": g.name, "source": source, "model": model.label,
                "model_import": model_spec(model)[0],
                "version": shimmylab.__version__,
                "date": datetime.now(UTC).astimezone().strftime("%Y-%m-%d %H:%M %Z"),
                "quick": options.quick, "workers": options.workers,
                "Fz_rows_N": list(options.Fz_rows),
                "envelope": {"V_m_s": list(options.envelope_V),
                             "Fz_N": list(options.envelope_Fz)},
                "seconds": time.perf_counter() - started}
        (tmp / "index.html").write_text(render(meta, sections), encoding="utf-8")
        doc = {**meta, "sections": [
            {"id": s.id, "title": s.title, "seconds": s.seconds,
             "tables": [{"id": t.id, "caption": t.caption, "header": t.header,
                         "rows": t.rows} for t in s.items if isinstance(t, Table)],
             "figures": [{"src": f.src, "caption": f.caption} for f in s.items
                         if isinstance(f, Figure)]} for s in sections]}
        (tmp / "report.json").write_text(dumps(doc),
                                         encoding="utf-8")
    return target
