"""The stages of ``shimmylab paper``: one function per figure of Thota, Krauskopf &
Lowenberg (2009).

Each stage computes its figure from scratch (or, with ``reuse``, takes the stored curves
and region maps of :mod:`shimmylab.analyses.bifurcation_set`), writes ``<name>.png``,
``<name>.svg`` and the data behind the figure as netCDF into the folder it is given, and
returns the measured quantities the validation table compares with the paper (plain
floats, strings, lists and dicts, SI units unless the key says otherwise).  The stages are
independent of one another, so they can run in separate processes.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab._netcdf import write_netcdf
from shimmylab.progress import Progress

if TYPE_CHECKING:
    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear
    from shimmylab.results import Branch, Trajectory

WINDOW_FIG3 = {"V": (0.5, 200.0), "Fz": (10e3, 700e3)}
"""The (V, Fz) window of Fig. 3 (m/s, N)."""
WINDOW_FIG6A = {"V": (0.5, 300.0), "Fz": (10e3, 1000e3)}
"""The (V, Fz) window of Fig. 6(a) (m/s, N), at rake angle φ = 0."""
V_RANGE = (0.5, 180.0)
"""Speed range of the one-parameter diagrams, m/s."""
RAKE_RANGE_DEG = (0.0, 10.0)
"""Rake-angle range of Fig. 6(b), degrees."""

FIG5C_POINT = (155.0, 350e3)
"""(V m/s, Fz N) of Fig. 5(c)."""
FIG5C_T_END_S = 300.0
"""Simulated time of Fig. 5(c), s: the switch to lateral shimmy comes near 170 s."""
FIG5C_KICK_RAD = 1e-8
"""Added to δ of the torsional orbit at the start of Fig. 5(c), rad.  The orbit is unstable
(a complex pair of multipliers of modulus 1.0044), so the run leaves it; the stated kick,
about 2000 times the integrator's round-off seen from the orbit, fixes when (started
exactly on the orbit the departure is set by round-off and comes about 110 s later)."""
FIG5C_DT_S = 2e-3
"""Output interval of Fig. 5(c), s (sampling at 500 Hz)."""
SPECTRUM_WINDOW_S = 4.0
"""Length of the Hann window of the short-time spectrum, s (0.25 Hz resolution)."""
BOTH_LEVEL = 1e-4
"""Each frequency component counts as present where its band power is at least this
fraction of that of its own fully developed motion (−40 dB: 1 % of the amplitude, well
inside what a short-time spectrum shows)."""


@dataclass(frozen=True)
class Context:
    """What every stage needs: the model, the gear, the output folder, the worker
    processes it may use and whether stored curves may be taken."""

    model: Model
    gear: Gear
    out: Path
    workers: int = 1
    reuse: bool = False


# --------------------------------------------------------------------------- helpers
def _write_branches(ctx: Context, name: str, branches: list[Branch]) -> None:
    from shimmylab.results import save_branches

    save_branches(ctx.out / f"{name}.nc", branches)


def _figure_out(ctx: Context, name: str, fig: Any) -> None:
    from shimmylab.plot.paper import save_png_svg

    save_png_svg(fig, ctx.out / name)


def _point(sp: Any) -> dict[str, Any]:
    d = {"label": sp.label, "kind": sp.kind, "V": float(sp.values["V"]),
         "Fz": float(sp.values["Fz"]), "stability": sp.stability}
    for key in ("l1", "criticality", "rotation_number", "mode", "l2"):
        if key in sp.data:
            v = sp.data[key]
            d[key] = float(v) if isinstance(v, (float, np.floating)) else v
    return d


def _one_param(ctx: Context, name: str, Fz: float, isolated: bool, title: str
               ) -> list[Branch]:
    from shimmylab import plot
    from shimmylab.analyses.one_param import diagram

    branches = diagram(ctx.model, ctx.gear, "V", *V_RANGE, Fz=Fz, isolated=isolated)
    _write_branches(ctx, name, branches)
    _figure_out(ctx, name, plot.bifurcation_diagram(branches, title=title))
    return branches


def _orbits(branches: list[Branch], mode: str) -> list[Branch]:
    return [b for b in branches if b.kind == "periodic" and b.attrs.get("mode") == mode]


# --------------------------------------------------------------------------- Fig. 2
def fig2a(ctx: Context) -> dict[str, Any]:
    """Fig. 2(a): straight rolling and the torsional shimmy branch in V at 150 kN."""
    branches = _one_param(ctx, "fig2a", 150e3, False, "Fig. 2(a): Fz = 150 kN")
    eq = branches[0]
    hopf = [_point(h) for h in eq.of_kind("H") if h.data.get("mode") == "torsional"]
    orbits = _orbits(branches, "torsional")
    ob = orbits[0] if orbits else None
    return {
        "hopf_torsional": hopf,
        "orbit_joins": [str(j) for j in ob.attrs.get("joins", [])]  # type: ignore[attr-defined]
        if ob is not None else [],
        "orbit_stable": bool(np.all(ob["stable"][1:])) if ob is not None else False,
        "orbit_special": [sp.label for sp in ob.special_points] if ob is not None else [],
        "max_psi_deg": float(np.max(ob["max_psi_deg"])) if ob is not None else float("nan"),
    }


def fig2b(ctx: Context) -> dict[str, Any]:
    """Fig. 2(b): the same at 500 kN (subcritical Ht, SL, Tt, stable shimmy, SL, Tt)."""
    branches = _one_param(ctx, "fig2b", 500e3, False, "Fig. 2(b): Fz = 500 kN")
    eq = branches[0]
    hopf = [_point(h) for h in eq.of_kind("H")]
    ob = next(iter(_orbits(branches, "torsional")), None)
    points = [_point(sp) for sp in ob.special_points] if ob is not None else []
    lateral_unstable_below_ht = False
    ht = [h for h in eq.of_kind("H") if h.data.get("mode") == "torsional"]
    if ht:  # straight rolling just below the first Ht: unstable, by the lateral mode
        i = max(ht[0].index - 1, 0)
        lateral_unstable_below_ht = not bool(eq["stable"][i])
    stable_between = False
    if ob is not None and len(ob.special_points) >= 3:
        i1, i2 = ob.special_points[1].index, ob.special_points[2].index
        stable_between = bool(np.all(ob["stable"][i1 + 1:i2]))
    return {"hopf": hopf, "orbit_points": points, "stable_between_Tt1_SL2": stable_between,
            "orbit_message": ob.message if ob is not None else "",
            "orbit_end_V": float(ob["V"][-1]) if ob is not None else float("nan"),
            "unstable_below_Ht1": lateral_unstable_below_ht}


# --------------------------------------------------------------------------- Fig. 4
def fig4(ctx: Context) -> dict[str, Any]:
    """Fig. 4: at 650 kN, above the top of Ht, the isolated torsional shimmy branch."""
    branches = _one_param(ctx, "fig4", 650e3, True, "Fig. 4: Fz = 650 kN")
    eq = branches[0]
    isola = next((b for b in _orbits(branches, "torsional") if "reached_from" in b.attrs),
                 None)
    out: dict[str, Any] = {"torsional_hopf": [_point(h) for h in eq.of_kind("H")
                                              if h.data.get("mode") == "torsional"],
                           "found": isola is not None}
    if isola is None:
        return out
    sls = isola.of_kind("SL")
    trs = isola.of_kind("TR")
    psi = np.asarray(isola["max_psi_deg"])
    stable = np.asarray(isola["stable"], bool)
    tr_parts = []
    for t in trs:
        v = t.values["V"]
        # the partner orbit at the same speed on the other side of the loop
        others = np.nonzero(np.arange(psi.size) != t.index)[0]
        crossing = [k for k in others[:-1]
                    if (isola["V"][k] - v) * (isola["V"][k + 1] - v) <= 0
                    and abs(k - t.index) > 2]
        partner_psi = max((psi[k] for k in crossing), default=float("nan"))
        tr_parts.append({"label": t.label, "V": float(v), "psi_deg": float(psi[t.index]),
                         "partner_psi_deg": float(partner_psi),
                         "on_smaller_psi_part": bool(psi[t.index] < partner_psi),
                         "stability": t.stability})
    # stability of the larger-ψ orbits: at each sample speed between the folds, the orbit
    # with the largest ψ is stable
    larger_stable = []
    if len(sls) == 2:
        v_sl = sorted(s.values["V"] for s in sls)
        for v in np.linspace(v_sl[0], v_sl[1], 23)[1:-1]:
            ks = [k for k in range(psi.size - 1)
                  if (isola["V"][k] - v) * (isola["V"][k + 1] - v) <= 0]
            if len(ks) >= 2:
                k = max(ks, key=lambda j: psi[j])
                larger_stable.append(bool(stable[k] and stable[k + 1]))
    out.update({
        "closed": bool(isola.stop == "closed loop" or "closed" in isola.message),
        "sl": [_point(s) for s in sls], "tr": tr_parts,
        "larger_psi_stable": bool(larger_stable) and all(larger_stable),
        "reached_from": isola.attrs.get("reached_from"),
    })
    return out


# --------------------------------------------------------------------------- Fig. 3
def _set_summary(bs: Any) -> dict[str, Any]:
    """Curves and codimension-two points of a bifurcation set, as plain data."""
    from shimmylab.analyses.two_param import ends_of

    def curve(c: Any) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": c.kind, "mode": c.attrs.get("mode", ""),
                             "closed": bool(c.attrs.get("closed", False)),
                             "V_range": [float(np.min(c["V"])), float(np.max(c["V"]))],
                             "Fz_range": [float(np.min(c["Fz"])), float(np.max(c["Fz"]))],
                             "ends_at": sorted(e["label"] for e in ends_of(c)),
                             "from": c.attrs.get("from")}
        if c.kind == "hopf":
            sub = np.asarray(c["l1"]) > 0
            # where l1 becomes positive: its DH points (l1 = 0 there, located to round-off,
            # so the sign at the located point itself says nothing) and the points above
            starts = [*np.asarray(c["Fz"])[sub].tolist(),
                      *(sp.values["Fz"] for sp in c.special_points if sp.kind == "DH")]
            d["subcritical_Fz_min"] = float(min(starts)) if sub.any() else float("nan")
            d["l1_positive_share"] = float(np.mean(sub))
            ex = {sp.label: {"V": float(sp.values["V"]), "Fz": float(sp.values["Fz"])}
                  for sp in c.special_points if sp.kind == "EX"}
            d["extremes"] = ex
        return d

    return {"curves": [curve(c) for c in bs.curves],
            "points": [_point(sp) for sp in bs.points], "reused": int(bs.reused)}


def _beside(func: Callable[..., Any], *args: Any, **kwargs: Any) -> Future[Any]:
    """``func(*args, **kwargs)`` in a thread of its own, in this thread's context (its
    jobs on the shared pool keep their priority)."""
    import contextvars
    import threading

    done: Future[Any] = Future()
    context = contextvars.copy_context()

    def run() -> None:
        try:
            done.set_result(context.run(func, *args, **kwargs))
        except BaseException as err:
            done.set_exception(err)

    threading.Thread(target=run, daemon=True).start()
    return done


def fig3(ctx: Context, on_progress: Progress | None = None) -> dict[str, Any]:
    """Fig. 3: the (V, Fz) bifurcation set (Hopf, SL and torus curves, HH and DH points)
    and the regions of stable straight rolling, torsional, lateral shimmy and bistability."""
    from shimmylab import plot
    from shimmylab.analyses.bifurcation_set import (
        add_criticality,
        bifurcation_set,
        shared_pool_active,
        stored_region_map,
    )
    from shimmylab.analyses.regions import REGION_LABELS
    from shimmylab.results import atomic_write

    # the region map needs only the courses of the curves: on a shared pool it is computed
    # while the criticality of the torus curves is (the two longest parts after the curves)
    bs = bifurcation_set(ctx.model, ctx.gear, ("V", "Fz"), bounds=dict(WINDOW_FIG3),
                         workers=ctx.workers, reuse=ctx.reuse, on_progress=on_progress,
                         criticality=False)
    if bs.failures:  # the stage fails and says why
        raise RuntimeError("; ".join(bs.failures))
    curves = bs.curves
    side = _beside(add_criticality, ctx.model, bs, workers=ctx.workers) \
        if shared_pool_active() else None
    if side is None:
        add_criticality(ctx.model, bs, workers=ctx.workers)
    ds, added = stored_region_map(ctx.model, ctx.gear, curves, dict(WINDOW_FIG3),
                                  workers=ctx.workers, reuse=ctx.reuse, ends=bs.points)
    if side is not None:
        side.result()
    if bs.failures:
        raise RuntimeError("; ".join(bs.failures))
    # with the curves through the rows' special points that completed the map, if any
    _write_branches(ctx, "fig3", [*bs.curves, *added])
    atomic_write(ctx.out / "fig3_regions.nc", lambda tmp: write_netcdf(ds, tmp))
    _figure_out(ctx, "fig3", plot.region_map(ds, [*bs.curves, *added], points=bs.points,
                                             title="Fig. 3: regions and bifurcation curves"))
    out = _set_summary(bs)
    region = np.asarray(ds["region"].values)
    V, Fz = np.asarray(ds["V"].values), np.asarray(ds["Fz"].values)
    codes, counts = np.unique(region, return_counts=True)
    out["regions"] = {REGION_LABELS[int(c)]: float(k / region.size)
                      for c, k in zip(codes, counts, strict=True)}
    bistable = region == next(c for c, label in REGION_LABELS.items()
                              if label == "bistable: torsional + lateral")
    lateral = region == next(c for c, label in REGION_LABELS.items()
                             if label == "lateral shimmy")
    rows, cols = np.nonzero(bistable)
    out["bistable_Fz_min"] = float(Fz[rows].min()) if rows.size else float("nan")
    upper = Fz >= 300e3  # the bistable speeds above 300 kN, below the top of Ht
    sel = bistable & upper[:, None]
    _, c2 = np.nonzero(sel)
    out["bistable_V_range"] = ([float(V[c2].min()), float(V[c2].max())] if c2.size
                               else [float("nan")] * 2)
    # the right edge of bistability at each force row above 300 kN
    edges = [float(V[np.nonzero(sel[i])[0]].max()) for i in range(Fz.size) if sel[i].any()]
    out["bistable_right_edge_median"] = float(np.median(edges)) if edges else float("nan")
    # below the lowest bistable force: which shimmy, and where the lateral one lies
    below = Fz < out["bistable_Fz_min"]
    torsional = region == next(c for c, label in REGION_LABELS.items()
                               if label == "torsional shimmy")
    lat = lateral & below[:, None]
    shimmy = (lat | torsional) & below[:, None]
    _, lat_cols = np.nonzero(lat)
    out["below_lateral_share"] = float(lat.sum() / max(shimmy.sum(), 1))
    out["below_lateral_V_range"] = ([float(V[lat_cols].min()), float(V[lat_cols].max())]
                                    if lat_cols.size else [])
    mid = (V >= 5.0) & (V <= 140.0)
    out["below_lateral_mid_V"] = int((lat & mid[None, :]).sum())
    return out


# --------------------------------------------------------------------------- Fig. 5
def _series(ctx: Context, name: str, V: float, Fz: float, x0: dict[str, float],
            t_end: float) -> dict[str, Any]:
    from shimmylab import plot
    from shimmylab.analyses.simulation import simulate

    traj = simulate(V, Fz, gear=ctx.gear, model=ctx.model, x0=x0, t_end=t_end)
    traj.to_netcdf(ctx.out / f"{name}.nc")
    _figure_out(ctx, name, plot.time_series(traj, title=f"Fig. 5({name[-1]}): V = {V:g} m/s,"
                                            f" Fz = {Fz / 1e3:g} kN"))
    s = traj.summary()
    return {"motion": s.motion, "frequency_Hz": s.frequency_Hz,
            "psi_amplitude_deg": float(np.degrees(s.amplitude["psi"])),
            "delta_star_amplitude_mm": float(1e3 * s.amplitude.get("delta_star", np.nan)),
            "mode_frequencies_Hz": s.mode_frequencies_Hz}


def fig5a(ctx: Context) -> dict[str, Any]:
    """Fig. 5(a): torsional shimmy at (40 m/s, 150 kN), 20 s from ψ = 0.01 rad."""
    return _series(ctx, "fig5a", 40.0, 150e3, {"psi": 0.01}, 20.0)


def fig5b(ctx: Context) -> dict[str, Any]:
    """Fig. 5(b): lateral shimmy at (175 m/s, 350 kN), 60 s from δ = 1e-3 rad."""
    return _series(ctx, "fig5b", 175.0, 350e3, {"delta": 1e-3}, 60.0)


def torsional_orbit_at(model: Model, gear: Gear, V: float, Fz: float) -> Branch:
    """The torsional shimmy orbit at (V m/s, Fz N): the orbit branch born at the first
    torsional Hopf point of the Fz diagram, continued from its point nearest ``V`` to
    exactly ``V``.  Returns that short branch; its last point is the orbit."""
    from shimmylab.analyses.one_param import diagram, orbit_branch
    from shimmylab.errors import InputError

    branches = diagram(model, gear, "V", V_RANGE[0], V_RANGE[1], Fz=Fz, isolated=False)
    ob = next((b for b in _orbits(branches, "torsional")), None)
    if ob is None:
        raise InputError("V, Fz", (V, Fz), "a point with a torsional shimmy branch")
    i = int(np.argmin(np.abs(ob["V"] - V)))
    # continue along the branch towards V: first try towards larger V, then smaller
    for direction in (1, -1) if ob["V"][i] < V else (-1, 1):
        lower, upper = (V_RANGE[0], V) if direction > 0 else (V, V_RANGE[1])
        part = orbit_branch(model, gear, (ob, i), "V", lower=lower, upper=upper, Fz=Fz,
                            direction=direction, mode="torsional")
        if abs(part["V"][-1] - V) < 1e-9 * V:
            return part
    raise InputError("V", V, "a speed the torsional orbit branch reaches")


def short_time_spectrum(traj: Trajectory, f_torsional: float, f_lateral: float,
                        window_s: float = SPECTRUM_WINDOW_S) -> dict[str, Any]:
    """Short-time spectra of ψ and δ* (Hann window of ``window_s`` s, 75 % overlap;
    frequencies Hz, times s at the window centres).

    The torsional component is the power of ψ in a ±1 Hz band round ``f_torsional``,
    relative to the first window; the lateral one that of δ* round ``f_lateral``, relative
    to the last window (each against its own fully developed motion).  ``switch_s`` is the
    first window from which on the lateral band of ψ holds more power than the torsional
    band; ``both_s`` the first and last window where both components are at least
    :data:`BOTH_LEVEL` (power) of their own reference, ``both10_s`` the same at 1e-2
    (a tenth of the amplitude)."""
    from scipy import signal

    t = traj.t
    fs = 1.0 / float(t[1] - t[0])
    n = int(round(window_s * fs))

    def spectrum(y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        f, ts, p = signal.spectrogram(y, fs=fs, window="hann", nperseg=n,
                                      noverlap=3 * n // 4, detrend="constant")
        return f, ts + float(t[0]), p

    f, ts, power = spectrum(traj["psi"])
    _, _, power_d = spectrum(traj["delta_star"])

    def band(p: np.ndarray, f0: float) -> np.ndarray:
        return p[(f > f0 - 1.0) & (f < f0 + 1.0)].sum(axis=0)

    pt, pl = band(power, f_torsional), band(power, f_lateral)
    lateral_wins = pl > pt
    switch = None
    if lateral_wins[-1]:
        last_torsional = np.nonzero(~lateral_wins)[0]
        switch = float(ts[int(last_torsional[-1]) + 1 if last_torsional.size else 0])
    rel_t = pt / pt[0] if pt[0] > 0 else pt
    dl = band(power_d, f_lateral)
    rel_l = dl / dl[-1] if dl[-1] > 0 else dl

    def stretch(level: float) -> tuple[float, float] | None:
        k = np.nonzero((rel_t >= level) & (rel_l >= level))[0]
        return (float(ts[k[0]]), float(ts[k[-1]])) if k.size else None

    lo = f > 2.0
    return {"f_Hz": f, "t_s": ts, "power": power, "torsional_band": rel_t,
            "lateral_band": rel_l, "torsional_Hz": f_torsional, "lateral_Hz": f_lateral,
            "switch_s": switch, "both_s": stretch(BOTH_LEVEL), "both10_s": stretch(1e-2),
            "peak_first_Hz": float(f[lo][np.argmax(power[lo, 0])]),
            "peak_last_Hz": float(f[lo][np.argmax(power[lo, -1])]),
            "window_s": window_s, "f_max_Hz": 30.0}


def fig5c(ctx: Context) -> dict[str, Any]:
    """Fig. 5(c): at (155 m/s, 350 kN), started on the (unstable) torsional shimmy orbit,
    the long quasiperiodic transient to lateral shimmy, with its short-time spectrum."""
    from shimmylab.analyses.simulation import dominant_frequency, simulate
    from shimmylab.plot.paper import transient_spectrogram
    from shimmylab.results import atomic_write

    model, gear = ctx.model, ctx.gear
    V, Fz = FIG5C_POINT
    part = torsional_orbit_at(model, gear, V, Fz)
    k = len(part) - 1
    period = float(part["period_s"][k])
    mult = np.asarray(part["multipliers"][k])
    x0 = np.array(part["profile_x"][k][0], dtype=float)
    x0[model.index("delta")] += FIG5C_KICK_RAD
    traj = simulate(V, Fz, gear=gear, model=model, x0=x0, t_end=FIG5C_T_END_S,
                    dt_out=FIG5C_DT_S)
    # the motion it ends in: 20 s more from the last state
    tail = simulate(V, Fz, gear=gear, model=model, x0=traj.x[-1], t_end=20.0)
    end = tail.summary()
    f_t = 1.0 / period
    f_l = dominant_frequency(tail.t, tail["psi"])
    spec = short_time_spectrum(traj, f_t, f_l)
    ds = traj.to_dataset()
    ds = ds.assign_coords(f_spec=("f_spec", spec["f_Hz"], {"units": "Hz"}),
                          t_spec=("t_spec", spec["t_s"], {"units": "s"}))
    ds["psi_power"] = (("f_spec", "t_spec"), spec["power"],
                       {"units": "rad2/Hz", "long_name": "short-time power spectral density "
                        f"of psi, Hann window {spec['window_s']:g} s, 75 % overlap"})
    ds["torsional_component"] = ("t_spec", spec["torsional_band"], {
        "units": "1", "long_name": "power of psi within 1 Hz of the torsional frequency, "
        "relative to the first window"})
    ds["lateral_component"] = ("t_spec", spec["lateral_band"], {
        "units": "1", "long_name": "power of delta_star within 1 Hz of the lateral "
        "frequency, relative to the last window"})
    ds.attrs.update({"start": "torsional shimmy orbit (collocation, phase 0) with delta "
                     f"+= {FIG5C_KICK_RAD:g} rad", "orbit_period_s": period,
                     "torsional_Hz": f_t, "lateral_Hz": f_l,
                     "switch_s": spec["switch_s"] if spec["switch_s"] is not None else -1.0,
                     "end_motion": end.motion})
    atomic_write(ctx.out / "fig5c.nc", lambda tmp: write_netcdf(ds, tmp, engine="netcdf4"))
    _figure_out(ctx, "fig5c", transient_spectrogram(traj, spec))
    rest = np.abs(mult[np.argsort(np.abs(np.abs(mult) - 1.0))])  # trivial one first
    return {"orbit_period_s": period, "orbit_stable": bool(part["stable"][k]),
            "orbit_largest_multiplier": float(np.max(np.abs(mult))),
            "orbit_multipliers_abs": [float(m) for m in rest],
            "kick_rad": FIG5C_KICK_RAD, "t_end_s": FIG5C_T_END_S,
            "torsional_Hz": f_t, "lateral_Hz": f_l,
            "peak_first_Hz": spec["peak_first_Hz"], "peak_last_Hz": spec["peak_last_Hz"],
            "switch_s": spec["switch_s"], "both_s": spec["both_s"],
            "both10_s": spec["both10_s"],
            "growth_e_folding_s": period / float(np.log(np.max(np.abs(mult)))),
            "end_motion": end.motion, "end_frequency_Hz": f_l,
            "mode_frequencies_Hz": end.mode_frequencies_Hz}


# --------------------------------------------------------------------------- Fig. 6
def fig6a(ctx: Context, on_progress: Progress | None = None) -> dict[str, Any]:
    """Fig. 6(a): the bifurcation set at rake angle φ = 0 over the larger window."""
    from shimmylab import plot
    from shimmylab.analyses.bifurcation_set import bifurcation_set

    bs = bifurcation_set(ctx.model, ctx.gear, ("V", "Fz"), bounds=dict(WINDOW_FIG6A),
                         fixed={"phi": 0.0}, workers=ctx.workers, reuse=ctx.reuse,
                         criticality=False, on_progress=on_progress)
    if bs.failures:  # the stage fails and says why
        raise RuntimeError("; ".join(bs.failures))
    _write_branches(ctx, "fig6a", bs.curves)
    fig = plot.two_parameter_diagram(bs.curves, bs.points, title="Fig. 6(a): φ = 0")
    ax = fig.axes[0]
    ax.set_xlim(*WINDOW_FIG6A["V"])
    ax.set_ylim(WINDOW_FIG6A["Fz"][0] / 1e3, WINDOW_FIG6A["Fz"][1] / 1e3)
    _figure_out(ctx, "fig6a", fig)
    return _set_summary(bs)


def fig6b(ctx: Context) -> dict[str, Any]:
    """Fig. 6(b): Hmin_t and Hmax_t, the leftmost and rightmost points of the Ht isola,
    continued in the rake angle φ over 0°–10° (as the ``rake`` command)."""
    import xarray as xr

    from shimmylab.analyses.one_param import equilibrium_branch
    from shimmylab.analyses.two_param import hopf_curve, hopf_extremum_curve
    from shimmylab.plot.paper import rake_lines
    from shimmylab.results import atomic_write

    model, gear = ctx.model, ctx.gear
    eq = equilibrium_branch(model, gear, "V", 0.5, 300.0, Fz=150e3)
    tors = [h for h in eq.of_kind("H") if h.data.get("mode") == "torsional"]
    ht = hopf_curve(model, gear, tors[-1])
    lo, hi = np.radians(RAKE_RANGE_DEG)
    curves: dict[str, dict[str, Any]] = {}
    data = {}
    for name, label in (("Hmin_t", "Vmin1"), ("Hmax_t", "Vmax1")):
        e = hopf_extremum_curve(model, gear, ht, label, "phi", float(lo), float(hi))
        order = np.argsort(e["phi"])
        phi, v, fz = (np.asarray(e[q])[order] for q in ("phi", "V", "Fz"))
        slope, intercept = np.polyfit(np.degrees(phi), v, 1)
        r2 = float(np.corrcoef(phi, v)[0, 1] ** 2)
        curves[name] = {"phi_rad": phi, "V_m_s": v, "Fz_N": fz,
                        "slope_m_s_per_deg": float(slope), "intercept_m_s": float(intercept),
                        "r_squared": r2}
        data[f"{name}_V"] = (f"{name}_point", v, {"units": "m/s"})
        data[f"{name}_Fz"] = (f"{name}_point", fz, {"units": "N"})
        data[f"{name}_phi"] = (f"{name}_point", phi, {"units": "rad"})
    ds = xr.Dataset(data, attrs={
        f"{n}_slope_m_s_per_deg": c["slope_m_s_per_deg"] for n, c in curves.items()})
    atomic_write(ctx.out / "fig6b.nc", lambda tmp: write_netcdf(ds, tmp, engine="netcdf4"))
    _figure_out(ctx, "fig6b", rake_lines(curves))
    return {name: {"V_start": float(c["V_m_s"][0]), "V_end": float(c["V_m_s"][-1]),
                   "phi_start_deg": float(np.degrees(c["phi_rad"][0])),
                   "phi_end_deg": float(np.degrees(c["phi_rad"][-1])),
                   "slope_m_s_per_deg": c["slope_m_s_per_deg"], "r_squared": c["r_squared"]}
            for name, c in curves.items()}


STAGES: dict[str, tuple[str, Callable[..., dict[str, Any]]]] = {
    "fig3": ("Fig. 3: (V, Fz) bifurcation set and regions", fig3),
    "fig6a": ("Fig. 6(a): bifurcation set at φ = 0", fig6a),
    "fig4": ("Fig. 4: 650 kN isolated branch", fig4),
    "fig2b": ("Fig. 2(b): diagram at 500 kN", fig2b),
    "fig2a": ("Fig. 2(a): diagram at 150 kN", fig2a),
    "fig6b": ("Fig. 6(b): Hmin_t, Hmax_t against φ", fig6b),
    "fig5c": ("Fig. 5(c): transient to lateral shimmy", fig5c),
    "fig5b": ("Fig. 5(b): lateral shimmy", fig5b),
    "fig5a": ("Fig. 5(a): torsional shimmy", fig5a),
}
"""Every stage: name → (description, function), longest first (the order they start in)."""
