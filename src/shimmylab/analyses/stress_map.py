"""Stress amplitude, margin and safe life of the shimmy attractors over (V, Fz).

The shimmy families are the model's oscillatory groups (for the 2009 model torsional and
lateral shimmy).  Each row of the grid (one Fz) is swept in V by simulation with warm
starts once per family, from a large disturbance of that family's leading coordinate away
from straight rolling x* (:data:`START`).  Each point starts
from the state the previous point settled to while that was the sweep's own kind of
shimmy, so that the sweep follows its attractor for as long as it exists; where a point
settles to something else, the next one starts from the disturbance again (and is given
``first_settle_s`` to settle instead of ``settle_s``).  At every point the last
``window_s`` seconds are analysed: the motion is named, with ``bands``, by its dominant
frequency against the frequency bands of the shimmy families (not by the nearest linear
mode: around the exceptional points of the strongly coupled region of the 2009 model,
5–30 m/s and 494–556 kN, its lateral mode of straight rolling is the lower-frequency one,
by up to 2.3 Hz, while the orbits of the two families keep to their bands,
:data:`DEFAULT_BANDS`); without bands, by the family whose coordinates carry most of the
oscillation's energy (energy weights of the model).  Its loads and the stresses at the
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
from typing import TYPE_CHECKING

import numpy as np

from shimmylab.errors import InputError
from shimmylab.model.params import Gear

if TYPE_CHECKING:
    import xarray as xr

    from shimmylab.model.base import Model
    from shimmylab.structures import TubeSection

START = np.radians(10.0)
"""Initial disturbance of the first point of each sweep: the leading coordinate of the
first oscillatory group displaced by 10° (0.1745 rad) from straight rolling, that of every
other group by the displacement of the same strain energy, START √(w₁/w_g) (energy weights
of the two leading coordinates; 0.0436 rad of δ for Table 1)."""

DEFAULT_BANDS = ((9.0, 14.0), (15.0, 17.5))
"""Frequency bands (Hz) of the orbits of the shimmy families of the default model (2009,
torsional and lateral, in the order of its oscillatory groups) with its Table 1 gear over
5–200 m/s and 20–700 kN (the default ``bands`` of :func:`stress_map` there)."""


def shimmy_families(model: Model, wanted: tuple[str, ...] | None = None) -> tuple[str, ...]:
    """The shimmy families mapped: ``wanted`` (checked) or every oscillatory group.

    Raises
    ------
    InputError
        In one line, for a model without an oscillatory group or a family it lacks (e.g.
        lateral shimmy of a torsion-only model).
    """
    groups = model.oscillatory_groups
    if not groups:
        raise InputError("model", model.name, "a model with an oscillatory mode (it has no "
                         "shimmy to map)")
    if wanted is None:
        return groups
    for g in wanted:
        if g not in groups:
            raise InputError("families", g, f"a mode of model {model.name}, which has "
                             f"{', '.join(groups)} only (no {g} shimmy to map)")
    if not wanted or len(set(wanted)) != len(wanted):
        raise InputError("families", wanted, f"different modes of model {model.name}: "
                         f"{', '.join(groups)}")
    return tuple(wanted)


def _name(freq: float, amp: float, bands: dict[str, tuple[float, float]] | None,
          energy: dict[str, float]) -> str:
    if amp < 1e-4:
        return "straight rolling"
    if bands is None:
        return f"{max(energy, key=lambda k: energy[k])} shimmy"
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
    families: tuple[str, ...] | None = None,
) -> xr.Dataset:
    """The map (see the module docstring) on a grid of V (start, stop, count; m/s) and
    Fz (N); the rows (one Fz, one sweep each) run in ``workers`` processes.

    ``families`` are the model's oscillatory groups swept (default all; one the model lacks
    is a one-line error).  ``bands`` (family → (f_lo, f_hi) Hz) name each settled motion by
    frequency; default :data:`DEFAULT_BANDS` for the 2009 model with its Table 1 gear,
    otherwise naming by energy (module docstring).

    Returns
    -------
    xarray.Dataset
        Dimensions ``family`` (the sweep), ``Fz``, ``V``; variables ``motion`` (0 straight
        rolling, k the shimmy of the model's k-th oscillatory group: for the 2009 model 1
        torsional, 2 lateral shimmy), ``frequency_Hz``, ``M_t_amplitude_Nm``,
        ``M_x_amplitude_Nm``, ``von_mises_max_Pa``, ``stress_amplitude_Pa`` (amplitude of
        the critical plane's normal stress, Kf, at the worst angle and plane),
        ``damage_per_s``, ``seconds_to_failure`` (safe life), and with ``limit_loads``
        ``MS_yield``; ``M_y_amplitude_Nm`` for a model with longitudinal bending;
        ``bistable`` (Fz, V) where two sweeps settle to different shimmy.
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
    from shimmylab.model import model_spec
    from shimmylab.model.params import check_window, default_gear
    from shimmylab.structures import default_section
    from shimmylab.structures.fatigue import check_scatter
    from shimmylab.structures.margins import check_limit_loads

    model = model or default_model()
    gear = gear or default_gear(model)
    fams = shimmy_families(model, families)
    section = section or default_section()
    section.material.require_fatigue()
    if bands is None and _is_table1(model, gear):
        bands = dict(zip(model.oscillatory_groups, DEFAULT_BANDS, strict=False))
    if bands is not None:
        for k in bands:
            if k not in model.oscillatory_groups:
                raise InputError("bands", k, f"a mode of model {model.name}: "
                                 f"{', '.join(model.oscillatory_groups)}")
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
    tasks = [(model_spec(model), gear, section, fams, family, float(fz), vs, limit_loads,
              scatter, settle_s, first_settle_s, window_s, bands)
             for family in fams for fz in fzs]
    rows = (parallel_map(_row, tasks, workers) if workers > 1
            else [_row(*t) for t in tasks])
    names = list(rows[0])
    out = {k: np.stack([r[k] for r in rows]).reshape(len(fams), fzs.size, vs.size)
           for k in names}
    coords = {"family": list(fams), "Fz": fzs, "V": vs}
    data = {k: (("family", "Fz", "V"), a) for k, a in out.items()
            if k != "MS_yield" or limit_loads is not None}
    ds = xr.Dataset(data, coords=coords)
    mot = out["motion"]
    shimmy = [(mot[a] > 0) & (mot[b] > 0) & (mot[a] != mot[b])
              for a in range(len(fams)) for b in range(a + 1, len(fams))]
    ds["bistable"] = (("Fz", "V"), np.logical_or.reduce(shimmy) if shimmy
                      else np.zeros(mot.shape[1:], dtype=bool))
    ds["motion"].attrs["labels"] = ", ".join(
        ["0 straight rolling"] + [f"{k + 1} {g} shimmy"
                                  for k, g in enumerate(model.oscillatory_groups)])
    units = {"frequency_Hz": "Hz", "M_t_amplitude_Nm": "N m", "M_x_amplitude_Nm": "N m",
             "M_y_amplitude_Nm": "N m",
             "von_mises_max_Pa": "Pa", "stress_amplitude_Pa": "Pa", "damage_per_s": "1/s",
             "seconds_to_failure": "s"}
    for k, u in units.items():
        if k in ds:
            ds[k].attrs["units"] = u
    ds["V"].attrs["units"], ds["Fz"].attrs["units"] = "m/s", "N"
    ds.attrs.update({"model": model.name, "gear": gear.name, "station": section.name,
                     "material": section.material.name,
                     "material_source": section.material.source, "scatter": scatter,
                     "fatigue": "SWT critical plane (normal stress on 36 planes), one cycle "
                                "per period, Basquin; worst fibre angle and plane"})
    return ds


def _is_table1(model: Model, gear: Gear) -> bool:
    """The default model (2009) without other laws, with its first preset's values: where
    :data:`DEFAULT_BANDS` were measured."""
    from shimmylab.analyses.simulation import default_model
    from shimmylab.model.params import default_gear

    if type(model) is not type(default_model()) or model.variant:
        return False
    ref = default_gear(model).as_dict()
    own = gear.as_dict()
    return all(own.get(k) == v for k, v in ref.items())


def _starts(model: Model, p: np.ndarray, x_eq: np.ndarray) -> dict[str, np.ndarray]:
    """Family → first state of its sweep (see :data:`START`)."""
    groups = model.oscillatory_groups
    w = np.asarray(model.energy_weights(p), dtype=float)
    w0 = float(w[model.groups[groups[0]][0]])
    out = {}
    for g in groups:
        lead = model.groups[g][0]
        wg = float(w[lead])
        x = np.array(x_eq, dtype=float)
        x[lead] += START * (np.sqrt(w0 / wg) if g != groups[0] and wg > 0 and w0 > 0
                            else 1.0)
        out[g] = x
    return out


def _row(spec: tuple[str, tuple[tuple[str, str], ...]], gear: Gear, section: TubeSection,
         fams: tuple[str, ...], family: str, fz: float, vs: np.ndarray,
         limit_loads: dict[str, float] | None, scatter: float, settle_s: float,
         first_settle_s: float, window_s: float,
         bands: dict[str, tuple[float, float]] | None) -> dict[str, np.ndarray]:
    """One sweep in V at one force (runs in a worker process)."""
    from shimmylab.analyses.simulation import dominant_frequency
    from shimmylab.model import from_spec
    from shimmylab.numerics.integrate import build_solver, integrate
    from shimmylab.structures import margins, stresses
    from shimmylab.structures.fatigue import cycles_to_failure, equivalent_amplitude
    from shimmylab.structures.loads import loads_from_outputs
    from shimmylab.structures.sections import plane_normal_stress

    model = from_spec(spec)
    sigma_f, b = section.material.require_fatigue()
    c = model.compiled()
    solver = build_solver(c.kernel_module, "rhs_fast_k")
    leads = [model.groups[g][0] for g in model.oscillatory_groups]
    longitudinal = "bending_longitudinal" in model.loads
    out = {k: np.full(vs.size, np.nan) for k in (
        "motion", "frequency_Hz", "M_t_amplitude_Nm", "M_x_amplitude_Nm",
        *(("M_y_amplitude_Nm",) if longitudinal else ()),
        "von_mises_max_Pa", "stress_amplitude_Pa", "damage_per_s", "seconds_to_failure",
        "MS_yield")}
    n_out = int(round(window_s / 1e-3)) + 1
    groups = model.oscillatory_groups
    codes = {"straight rolling": 0, **{f"{g} shimmy": k + 1 for k, g in enumerate(groups)}}

    def kicked(p: np.ndarray) -> np.ndarray:
        return _starts(model, p, model.straight_rolling(p))[family]

    x = kicked(model.param_vector(gear, vs[0], fz))
    fresh = True
    for i, v in enumerate(vs):
        p = model.param_vector(gear, v, fz)
        x_eq = model.straight_rolling(p)
        t_end = first_settle_s if fresh else settle_s
        t_eval = np.linspace(t_end - window_s, t_end, n_out)
        res = integrate(solver, x, c.module.rhs_extend(p), (0.0, t_end), t_eval=t_eval,
                        rtol=1e-7)
        nxt = vs[min(i + 1, vs.size - 1)]
        if not res.success:
            x, fresh = kicked(model.param_vector(gear, nxt, fz)), True
            continue
        xs = res.y
        dev = xs[:, leads] - x_eq[leads]
        amp = float(sum(np.ptp(dev[:, k]) / 2 for k in range(len(leads))))
        fifth = max(n_out // 5, 2)
        size = np.abs(dev).sum(axis=1)
        if size[-fifth:].max() < 0.97 * size[:fifth].max():
            amp = 0.0  # still decaying at the end of the window: towards straight rolling
        freq = dominant_frequency(res.t, xs[:, leads[0]]) if amp > 1e-4 else 0.0
        w = np.asarray(model.energy_weights(p), dtype=float)
        energy = {g: float(np.sum(w[list(model.groups[g])]
                                  * (xs[:, list(model.groups[g])]
                                     - x_eq[list(model.groups[g])]) ** 2))
                  for g in groups}
        code = codes.get(_name(freq, amp, bands, energy), 0)
        # follow the family's attractor; where the point settles to something else (its
        # attractor does not exist here), disturb the next point afresh
        x, fresh = ((res.y_end.copy(), False) if code == groups.index(family) + 1
                    else (kicked(model.param_vector(gear, nxt, fz)), True))
        loads = loads_from_outputs(model, res.t, c.outputs(xs, p),
                                   p[model.param_index("Fz")], 0.15)
        m_t, m_x, m_y, axial = loads.M_t, loads.M_x, loads.M_y, loads.N_axial
        vm_max = stresses(section, axial, m_x, m_t, 16, kind="static",
                          M_y=m_y).von_mises_max
        # σ_n(t, θc, β) on the critical planes: amplitude and mean per (angle, plane).
        # Without longitudinal bending σ depends on θc through cos θc only, so the fibres
        # θc and 2π − θc are alike and the 9 angles 0 … π of the 16 cover them all
        fat = stresses(section, axial, m_x, m_t, 16, kind="fatigue", M_y=m_y)
        if not np.any(m_y):
            fat = replace(fat, theta=fat.theta[:9], sigma=fat.sigma[:, :9],
                          von_mises=fat.von_mises[:, :9])
        s_n = plane_normal_stress(fat)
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
        if longitudinal:
            out["M_y_amplitude_Nm"][i] = np.ptp(np.asarray(m_y)) / 2
        out["von_mises_max_Pa"][i] = vm_max
        out["stress_amplitude_Pa"][i] = s_a[worst]
        out["damage_per_s"][i] = d_rate
        out["seconds_to_failure"][i] = np.inf if d_rate == 0 else 1.0 / (d_rate * scatter)
        if limit_loads is not None:
            peaks = {"N_axial": float(np.max(np.abs(axial))),
                     "M_x": float(np.max(np.abs(m_x))),
                     "M_t": float(np.max(np.abs(m_t)))}
            out["MS_yield"][i] = margins(section, limit_loads, peaks).MS_yield
    return out
