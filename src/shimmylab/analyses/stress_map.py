"""Stress amplitude, margin and safe life of the shimmy attractors over (V, Fz).

Each row of the grid (one Fz) is swept in V twice by simulation with warm starts: once
from a large torsional disturbance and once from a large lateral one.  Each point starts
from the state the previous point settled to while that was the sweep's own kind of
shimmy, so that the sweep follows its attractor for as long as it exists; where a point
settles to something else, the next one starts from the disturbance again (and is given
``first_settle_s`` to settle instead of ``settle_s``).  At every point the last
``window_s`` seconds are analysed: the motion is named by its dominant frequency against
the frequency bands of the two shimmy families (not by the nearest linear mode: around the
exceptional points of the strongly coupled region, 5–30 m/s and 494–556 kN, the lateral
mode of straight rolling is the lower-frequency one, by up to 2.3 Hz, while the orbits of
the two families keep to their bands), and its loads and the stresses at the
station are evaluated vectorised over time and fibre angle.  Fatigue is the
Smith–Watson–Topper critical-plane measure (Socie & Marquis, *Multiaxial Fatigue*, SAE 2000,
ch. 5) on the normal stress σ_n = σ cos²β + τ sin 2β of every material plane β
(:func:`~shimmylab.structures.sections.plane_normal_stress`), with the periodic route and
one cycle per period: damage rate f / N of the amplitude and mean of σ_n at each fibre
angle and plane, SWT; the worst angle and plane.  One cycle per period is exact for a
single-frequency shimmy whose σ_n has one maximum and one minimum per period.
Where both sweeps reach the same motion the point has one attractor; in the bistable
region it has two, and both are kept.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.model.params import Gear, preset

if TYPE_CHECKING:
    import xarray as xr

    from shimmylab.model.base import Model
    from shimmylab.structures import TubeSection

FAMILIES = ("torsional", "lateral")
"""The two sweeps and the attractors they follow."""

STARTS = {"torsional": {"psi": np.radians(10.0)}, "lateral": {"delta": 0.04}}
"""Initial disturbance of the first point of each sweep."""


def _name(freq: float, amp: float, bands: dict[str, tuple[float, float]]) -> str:
    if amp < 1e-4:
        return "straight rolling"
    dist = {k: 0.0 if lo <= freq <= hi else min(abs(freq - lo), abs(freq - hi))
            for k, (lo, hi) in bands.items()}
    return f"{min(dist, key=lambda k: dist[k])} shimmy"


def stress_map(
    model: Model | None = None,
    gear: Gear | None = None,
    *,
    V: tuple[float, float, int] = (5.0, 200.0, 50),
    Fz: tuple[float, float, int] = (20e3, 700e3, 50),
    section: TubeSection | None = None,
    limit_loads: dict[str, float] | None = None,
    scatter: float = 3.0,
    settle_s: float = 10.0,
    first_settle_s: float = 15.0,
    window_s: float = 1.0,
    bands: dict[str, tuple[float, float]] | None = None,
    workers: int = 1,
) -> xr.Dataset:
    """The map (see the module docstring) on a grid of V (start, stop, count; m/s) and
    Fz (N); the rows (one Fz, one sweep each) run in ``workers`` processes.

    Returns
    -------
    xarray.Dataset
        Dimensions ``family`` (the sweep), ``Fz``, ``V``; variables ``motion`` (0 straight
        rolling, 1 torsional, 2 lateral shimmy), ``frequency_Hz``, ``M_t_amplitude_Nm``,
        ``M_x_amplitude_Nm``, ``von_mises_max_Pa``, ``stress_amplitude_Pa`` (amplitude of
        the critical plane's normal stress, Kf, at the worst angle and plane),
        ``damage_per_s``, ``seconds_to_failure`` (safe life), and with ``limit_loads``
        ``MS_yield``; ``bistable`` (Fz, V) where the two sweeps settle to different shimmy.
    """
    from shimmylab.analyses.simulation import default_model
    from shimmylab.limits import (
        MAX_RANGE_POINTS,
        MAX_SIMULATED_TIME_S,
        MAX_STRESS_MAP_POINTS,
        MAX_WORKERS,
        check_count,
        check_grid,
    )
    from shimmylab.model.params import check_window
    from shimmylab.structures import default_section
    from shimmylab.structures.fatigue import check_scatter
    from shimmylab.structures.margins import check_limit_loads

    model = model or default_model()
    gear = gear or preset("thota2009")
    section = section or default_section()
    section.material.require_fatigue()
    bands = bands or {"torsional": (9.0, 14.0), "lateral": (15.0, 17.5)}
    # every input checked before any simulation
    counts: dict[str, int] = {}
    for name, axis in (("V", V), ("Fz", Fz)):
        try:
            lo, hi, count = axis
        except (TypeError, ValueError):
            raise InputError(name, axis, "a grid (start, stop, count)") from None
        check_window(name, (lo, hi), "a grid")
        counts[name] = check_count(f"{name} count", count, 2, MAX_RANGE_POINTS, "points")
    check_grid(counts, MAX_STRESS_MAP_POINTS, "about an hour on one core")
    scatter = check_scatter(scatter)
    if limit_loads is not None:
        limit_loads = check_limit_loads(limit_loads)
    workers = check_count("workers", workers, 1, MAX_WORKERS, "processes")
    for name, value in (("settle_s", settle_s), ("first_settle_s", first_settle_s),
                        ("window_s", window_s)):
        if not (np.isfinite(value) and 0 < value <= MAX_SIMULATED_TIME_S):
            raise InputError(name, value, f"a time in (0, {MAX_SIMULATED_TIME_S:g}] s "
                             "(work limit)")
    if window_s >= settle_s:
        raise InputError("window_s", window_s, f"less than settle_s = {settle_s} s")
    import xarray as xr

    from shimmylab.analyses.bifurcation_set import parallel_map

    vs = np.linspace(float(V[0]), float(V[1]), counts["V"])
    fzs = np.linspace(float(Fz[0]), float(Fz[1]), counts["Fz"])
    from shimmylab.model import model_spec

    tasks = [(model_spec(model), gear, section, family, float(fz), vs, limit_loads, scatter,
              settle_s, first_settle_s, window_s, bands)
             for family in FAMILIES for fz in fzs]
    rows = (parallel_map(_row, tasks, workers) if workers > 1
            else [_row(*t) for t in tasks])
    names = list(rows[0])
    out = {k: np.stack([r[k] for r in rows]).reshape(len(FAMILIES), fzs.size, vs.size)
           for k in names}
    coords = {"family": list(FAMILIES), "Fz": fzs, "V": vs}
    data = {k: (("family", "Fz", "V"), a) for k, a in out.items()
            if k != "MS_yield" or limit_loads is not None}
    ds = xr.Dataset(data, coords=coords)
    mot = out["motion"]
    ds["bistable"] = (("Fz", "V"), (mot[0] > 0) & (mot[1] > 0) & (mot[0] != mot[1]))
    ds["motion"].attrs["labels"] = "0 straight rolling, 1 torsional shimmy, 2 lateral shimmy"
    units = {"frequency_Hz": "Hz", "M_t_amplitude_Nm": "N m", "M_x_amplitude_Nm": "N m",
             "von_mises_max_Pa": "Pa", "stress_amplitude_Pa": "Pa", "damage_per_s": "1/s",
             "seconds_to_failure": "s"}
    for k, u in units.items():
        ds[k].attrs["units"] = u
    ds["V"].attrs["units"], ds["Fz"].attrs["units"] = "m/s", "N"
    ds.attrs.update({"model": model.name, "gear": gear.name, "station": section.name,
                     "material": section.material.name,
                     "material_source": section.material.source, "scatter": scatter,
                     "fatigue": "SWT critical plane (normal stress on 36 planes), one cycle "
                                "per period, Basquin; worst fibre angle and plane"})
    return ds


def _row(spec: Any, gear: Gear, section: TubeSection, family: str, fz: float,
         vs: np.ndarray, limit_loads: dict[str, float] | None, scatter: float,
         settle_s: float, first_settle_s: float, window_s: float,
         bands: dict[str, tuple[float, float]]) -> dict[str, np.ndarray]:
    """One sweep in V at one force (runs in a worker process)."""
    from shimmylab.analyses.simulation import dominant_frequency
    from shimmylab.model import from_spec
    from shimmylab.numerics.integrate import build_solver, integrate
    from shimmylab.structures import margins, stresses
    from shimmylab.structures.fatigue import cycles_to_failure, equivalent_amplitude
    from shimmylab.structures.sections import plane_normal_stress

    model = from_spec(spec)  # the same model in a worker process (a user's file too)
    sigma_f, b = section.material.require_fatigue()
    c = model.compiled()
    solver = build_solver(c.kernel_module, "rhs_fast_k")
    ix = {k: model.index(k) for k in model.state_names}
    out = {k: np.full(vs.size, np.nan) for k in (
        "motion", "frequency_Hz", "M_t_amplitude_Nm", "M_x_amplitude_Nm",
        "von_mises_max_Pa", "stress_amplitude_Pa", "damage_per_s", "seconds_to_failure",
        "MS_yield")}
    n_out = int(round(window_s / 1e-3)) + 1

    def kicked() -> np.ndarray:
        x = np.zeros(model.n_states)
        for k, value in STARTS[family].items():
            x[ix[k]] = value
        return x

    x = kicked()
    fresh = True
    for i, v in enumerate(vs):
        p = model.param_vector(gear, v, fz)
        t_end = first_settle_s if fresh else settle_s
        t_eval = np.linspace(t_end - window_s, t_end, n_out)
        res = integrate(solver, x, c.module.rhs_extend(p), (0.0, t_end), t_eval=t_eval,
                        rtol=1e-7)
        if not res.success:
            x, fresh = kicked(), True
            continue
        xs = res.y
        amp = float(np.ptp(xs[:, ix["psi"]]) / 2 + np.ptp(xs[:, ix["delta"]]) / 2)
        fifth = max(n_out // 5, 2)
        size = np.abs(xs[:, ix["psi"]]) + np.abs(xs[:, ix["delta"]])
        if size[-fifth:].max() < 0.97 * size[:fifth].max():
            amp = 0.0  # still decaying at the end of the window: towards straight rolling
        freq = dominant_frequency(res.t, xs[:, ix["psi"]]) if amp > 1e-4 else 0.0
        code = {"straight rolling": 0, "torsional shimmy": 1,
                "lateral shimmy": 2}[_name(freq, amp, bands)]
        # follow the family's attractor; where the point settles to something else (its
        # attractor does not exist here), disturb the next point afresh
        x, fresh = ((res.y_end.copy(), False) if code == FAMILIES.index(family) + 1
                    else (kicked(), True))
        outs = c.outputs(xs, p)
        m_t = np.asarray(outs["M_torsion"])
        m_x = np.asarray(outs["M_bending"])
        n_ax = fz * np.cos(p[model.param_index("phi")])
        axial = np.full(m_t.shape, n_ax)
        vm_max = stresses(section, axial, m_x, m_t, 16, kind="static").von_mises_max
        # σ_n(t, θc, β) on the critical planes: amplitude and mean per (angle, plane).  σ
        # depends on θc through cos θc only, so the fibres θc and 2π − θc are alike and the
        # 9 angles 0 … π of the 16 cover them all
        fat = stresses(section, axial, m_x, m_t, 16, kind="fatigue")
        s_n = plane_normal_stress(replace(fat, theta=fat.theta[:9], sigma=fat.sigma[:, :9],
                                          von_mises=fat.von_mises[:, :9]))
        hi, lo = s_n.max(axis=0).ravel(), s_n.min(axis=0).ravel()
        s_a, s_m = (hi - lo) / 2, (hi + lo) / 2
        if code:
            rate = freq / cycles_to_failure(equivalent_amplitude(s_a, s_m, "swt"), sigma_f, b)
            worst = int(np.argmax(rate))
            d_rate = float(rate[worst])
        else:
            worst, d_rate = 0, 0.0
        out["motion"][i] = code
        out["frequency_Hz"][i] = freq
        out["M_t_amplitude_Nm"][i] = np.ptp(m_t) / 2
        out["M_x_amplitude_Nm"][i] = np.ptp(m_x) / 2
        out["von_mises_max_Pa"][i] = vm_max
        out["stress_amplitude_Pa"][i] = s_a[worst]
        out["damage_per_s"][i] = d_rate
        out["seconds_to_failure"][i] = np.inf if d_rate == 0 else 1.0 / (d_rate * scatter)
        if limit_loads is not None:
            peaks = {"N_axial": n_ax, "M_x": float(np.max(np.abs(m_x))),
                     "M_t": float(np.max(np.abs(m_t)))}
            out["MS_yield"][i] = margins(section, limit_loads, peaks).MS_yield
    return out
