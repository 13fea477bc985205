"""What the explorer shows, computed without any web framework: the linear map and the
Hopf curves of a gear, the analyses of one operating point, and the stored or computed
nonlinear curves.  Every function takes SI values and returns plain data (numbers, lists,
strings) that the page draws; bad input raises :class:`~shimmylab.errors.InputError`.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError

if TYPE_CHECKING:
    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear

WINDOW: dict[str, tuple[float, float]] = {"V": (0.5, 200.0), "Fz": (10e3, 700e3)}
"""The (V, Fz) window of the map, SI: that of the bifurcation sets."""
GRID_SIZES = (50, 100, 150, 200)
"""Points per axis the map may have."""
CACHE_SIZE = 32
"""Gears whose map, curves and point analyses are kept."""


def parameter_fields(model: Model) -> list[dict[str, str]]:
    """One entry per gear parameter of ``model``: name, display unit, description."""
    return [{"name": name, "unit": spec.shown_unit, "label": spec.description or name}
            for name, spec in model.param_specs.items()]


def shown_values(model: Model, gear: Gear) -> dict[str, str]:
    """Each parameter of ``gear`` as text in its display unit (``"9 deg"``), exact enough
    to give the same gear back when parsed (12 significant digits)."""
    values = gear.as_dict()
    return {name: spec.format(values[name], digits=12)
            for name, spec in model.param_specs.items()}


def gear_from_fields(gear: Gear, fields: Mapping[str, str]) -> tuple[Gear, dict[str, str]]:
    """The gear with the parameters of ``fields`` (text with or without units) applied, and
    a one-line message for each field that was refused (the field keeps the old value).

    Fields are checked one by one, then together (the consistency rules between
    parameters, e.g. h <= 2R): a set that breaks a rule is refused as a whole, with the
    message next to the parameter the rule names."""
    changes: dict[str, str] = {}
    errors: dict[str, str] = {}
    for name, text in fields.items():
        text = "" if text is None else str(text).strip()
        if not text:
            errors[name] = f"{name}: empty; give a number, with a unit if not SI"
            continue
        try:
            gear.replace(**{name: text})
        except InputError as err:
            errors[name] = str(err)
            continue
        changes[name] = text
    try:
        return gear.replace(**changes), errors
    except InputError as err:  # a rule between parameters
        named = err.parameter if err.parameter in fields else next(iter(changes), "")
        errors[named] = str(err)
        return gear, errors


def gear_key(gear: Gear) -> str:
    """A short stable name of a gear's values (for caches and jobs)."""
    import hashlib

    text = repr((gear.model, gear.laws, sorted(gear.as_dict().items())))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def linear_regions(model: Model) -> list[str]:
    """Labels of the linear map's codes: code 0 stable, code k > 0 has bit i set when the
    i-th oscillatory mode is unstable."""
    groups = model.oscillatory_groups
    labels = []
    for code in range(2 ** len(groups)):
        names = [g for i, g in enumerate(groups) if code >> i & 1]
        labels.append("straight rolling stable" if not names
                      else " and ".join(names) + (" mode unstable" if len(names) == 1
                                                   else " modes unstable"))
    return labels


@dataclass(frozen=True)
class LinearMap:
    """The linear stability of straight rolling on a grid (Fz rows, V columns)."""

    V: np.ndarray
    Fz: np.ndarray
    code: np.ndarray
    max_real: np.ndarray
    labels: list[str]


def linear_map(model: Model, gear: Gear, size: int) -> LinearMap:
    """:func:`~shimmylab.analyses.stability.stability_map` on ``size`` × ``size`` points
    of :data:`WINDOW`, each point coded by its unstable modes (:func:`linear_regions`)."""
    from shimmylab.analyses.stability import stability_map

    if int(size) not in GRID_SIZES:
        raise InputError("grid", size, f"one of {', '.join(map(str, GRID_SIZES))} points")
    V = np.linspace(*WINDOW["V"], int(size))
    Fz = np.linspace(*WINDOW["Fz"], int(size))
    ds = stability_map(model, gear, V, Fz)
    code = np.zeros((Fz.size, V.size), dtype=int)
    for i, g in enumerate(model.oscillatory_groups):
        code |= (np.asarray(ds[f"{g}_real"].values) > 0).astype(int) << i
    return LinearMap(V, Fz, code, np.asarray(ds["max_real"].values),
                     linear_regions(model))


def hopf_lines(model: Model, gear: Gear) -> list[dict[str, Any]]:
    """The Hopf curves of the window cut into pieces of one criticality: each piece
    ``{"V", "Fz", "critical": "supercritical" | "subcritical", "mode"}``, and the curves'
    double-Hopf points (HH, DH) as pieces with ``"points"``."""
    from shimmylab.analyses.two_param import hopf_curves

    out: list[dict[str, Any]] = []
    for curve in hopf_curves(model, gear, bounds=WINDOW):
        V, Fz, l1 = (np.asarray(curve[c], dtype=float) for c in ("V", "Fz", "l1"))
        sign = np.where(np.isfinite(l1), np.sign(l1), 0.0)
        cuts = np.flatnonzero(np.diff(sign) != 0) + 1
        for a, b in zip(np.r_[0, cuts], np.r_[cuts, V.size], strict=True):
            hi = min(b + 1, V.size)  # overlap one point: the pieces join
            out.append({"V": V[a:hi].tolist(), "Fz": Fz[a:hi].tolist(),
                        "critical": "subcritical" if sign[a] > 0 else "supercritical",
                        "mode": str(curve.attrs.get("mode", ""))})
        pts = [sp for sp in curve.special_points if sp.kind.value in ("HH", "DH")]
        if pts:
            out.append({"points": [{"label": sp.label, "kind": sp.kind.value,
                                    "V": float(sp.values["V"]), "Fz": float(sp.values["Fz"])}
                                   for sp in pts]})
    return out


def oscillation_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows of :func:`point_modes` without the conjugates (one per complex pair)."""
    return [m for m in rows if not m["mode"].endswith("*") and m["imag_rad_s"] >= 0]


def point_modes(model: Model, gear: Gear, V: float, Fz: float) -> list[dict[str, Any]]:
    """The eigenmodes of straight rolling at (V, Fz): name, eigenvalue (1/s and rad/s),
    frequency (Hz), damping ratio, and whether it grows."""
    from shimmylab.analyses.stability import modes
    from shimmylab.model.params import check_operating_point

    V, Fz = check_operating_point(V, Fz)
    m = modes(model, model.param_vector(gear, V, Fz))
    rows = []
    for name, lam, f, zeta in zip(m.names, m.eigenvalues, m.frequency_Hz, m.damping_ratio,
                                  strict=True):
        rows.append({"mode": str(name), "real_1_s": float(lam.real),
                     "imag_rad_s": float(lam.imag), "frequency_Hz": float(f),
                     "damping_ratio": float(zeta), "growing": bool(lam.real > 0)})
    return rows


def plotted_states(model: Model) -> list[int]:
    """The states a time series shows: the position of each oscillatory group (its first
    state) and every state of a group of one (e.g. the tyre's λ)."""
    out: list[int] = []
    for idx in model.groups.values():
        out.extend(idx[:1] if len(idx) >= 2 else idx)
    return sorted(out)


def time_series(model: Model, gear: Gear, V: float, Fz: float, state: str,
                amplitude: float, t_end: float) -> dict[str, Any]:
    """A simulation from straight rolling with ``state`` displaced by ``amplitude`` (SI)
    for ``t_end`` s, and the motion it settles into (:func:`settled_motion`, up to 180 s).
    """
    from shimmylab.analyses.regions.settling import settled_motion
    from shimmylab.analyses.simulation import simulate

    if state not in model.state_names:
        raise InputError("state", state, f"one of {', '.join(model.state_names)}")
    if not (np.isfinite(amplitude) and amplitude != 0):
        raise InputError("amplitude", amplitude, "a non-zero disturbance (SI)")
    if not (np.isfinite(t_end) and 0.1 <= t_end <= 120.0):
        raise InputError("t_end", t_end, "a time in [0.1, 120] s")
    p = model.param_vector(gear, V, Fz)
    x0 = model.straight_rolling(p).copy()
    x0[model.index(state)] += amplitude
    traj = simulate(V, Fz, gear=gear, model=model, x0=x0, t_end=t_end,
                    dt_out=max(t_end / 4000, 1e-3))
    settled = settled_motion(model, gear, V, Fz, {state: amplitude})
    shown = plotted_states(model)
    return {"t_s": traj.t.tolist(),
            "series": {model.states[i].name: traj.x[:, i].tolist() for i in shown},
            "units": {model.states[i].name: model.states[i].unit for i in shown},
            "motion": settled.motion, "frequency_Hz": float(settled.frequency_Hz),
            "settled_after_s": float(settled.t_s), "status": traj.status}


def point_orbits(model: Model, gear: Gear, V: float, Fz: float) -> list[dict[str, Any]]:
    """The periodic orbits at (V, Fz): every orbit branch of the one-parameter diagram in
    V at this Fz (NTST 40) that passes this V, at its point nearest to it — period,
    amplitude of each oscillatory coordinate, Floquet multipliers, stability."""
    from shimmylab.analyses.one_param import diagram

    branches = diagram(model, gear, "V", *WINDOW["V"], Fz=Fz, ntst=40, isolated=False,
                       attractor=False)
    out = []
    for b in branches:
        if b.kind.value != "periodic" or len(b) < 2:
            continue
        col = b.columns
        v = np.asarray(col["V"], dtype=float)
        for k in np.flatnonzero((v[:-1] - V) * (v[1:] - V) <= 0):
            i = int(k if abs(v[k] - V) <= abs(v[k + 1] - V) else k + 1)
            mult = np.asarray(col["multipliers"][i])
            top = np.asarray(col["max_abs"][i], dtype=float)
            out.append({"branch": f"{b.attrs.get('mode', '')} orbits".strip(),
                        "V_m_s": float(v[i]), "period_s": float(col["period_s"][i]),
                        "frequency_Hz": float(col["frequency_Hz"][i]),
                        "stable": bool(col["stable"][i]),
                        "amplitude_SI": {model.states[j].name: float(top[j])
                                         for j in plotted_states(model)},
                        "multipliers_abs": np.abs(mult).tolist(),
                        "multipliers_arg_rad": np.angle(mult).tolist()})
    return out


def point_stress(model: Model, gear: Gear, V: float, Fz: float) -> dict[str, Any]:
    """Strut loads, stresses and the fatigue damage rate of the motion the gear settles to
    at (V, Fz) (:func:`~shimmylab.analyses.stress.shimmy_stress`, default station)."""
    from shimmylab.analyses.stress import shimmy_stress

    rep = shimmy_stress(V, Fz, model=model, gear=gear)
    return {"motion": rep.motion, "frequency_Hz": rep.frequency_Hz,
            "von_mises_max_Pa": rep.von_mises_max_Pa, "tau_max_Pa": rep.tau_max_Pa,
            "damage_per_s": rep.damage_per_s, "seconds_to_failure": rep.seconds_to_failure,
            "loads": rep.loads, "station": rep.station, "material": rep.material,
            "route": rep.route, "warnings": list(rep.warnings)}


def warm_up(model: Model, gear: Gear) -> None:
    """Load what the map and the Hopf curves need (modules, compiled kernels) in a worker
    process, at the cost of one point's eigenvalues."""
    import shimmylab.analyses.two_param  # noqa: F401

    point_modes(model, gear, 40.0, 150e3)


class Cache:
    """A small thread-safe least-recently-used store of computed results; a value asked
    for by several threads at once is computed once (the others wait for it)."""

    def __init__(self, size: int = CACHE_SIZE) -> None:
        self._data: OrderedDict[Any, Any] = OrderedDict()
        self._size = size
        self._lock = threading.Lock()
        self._making: dict[Any, threading.Lock] = {}

    def get(self, key: Any, make: Callable[[], Any]) -> Any:
        with self._lock:
            if key in self._data:
                self._data.move_to_end(key)
                return self._data[key]
            making = self._making.setdefault(key, threading.Lock())
        with making:  # (one thread computes; the others find the value after it)
            with self._lock:
                if key in self._data:
                    return self._data[key]
            try:
                value = make()
                with self._lock:
                    self._data[key] = value
                    self._data.move_to_end(key)
                    while len(self._data) > self._size:
                        self._data.popitem(last=False)
            finally:  # (also when make fails: the next call tries again)
                with self._lock:
                    self._making.pop(key, None)
        return value
