"""Operating scenarios: simulation with V(t) and Fz(t) prescribed, disturbances, loads, fatigue.

A :class:`Profile` is a table of times (s), forward velocities V (m/s) and vertical forces
Fz (N), linear between its rows and constant outside them: a built-in profile
(:func:`taxi`, :func:`takeoff`, :func:`landing`) or a user's table (:func:`read_table`,
CSV or TOML).  :func:`run_scenario` integrates the model with V and Fz following the table,
applies the :class:`Kick` disturbances as jumps of the state, and reports

* the **shimmy events**: where the modal amplitude of one of the model's oscillatory groups
  (for the 2009 model the torsional and the lateral mode) about straight rolling crosses a
  threshold (:func:`mode_amplitudes`, :func:`shimmy_events`);
* the peak **internal loads** and the largest von Mises stress of the strut section;
* the **fatigue damage** of the whole history (rainflow, Miner) at the worst fibre angle and
  material plane (Smith–Watson–Topper critical plane on the normal stress
  σ_n = σ cos²β + τ sin 2β).

**Integration.**  The kernel ``rhs_scenario_k`` of the generated scenario module
(:func:`shimmylab.model._codegen.scenario_module`) reads the extended parameter vector of
``rhs_extend`` followed by the table.  At each evaluation it interpolates V(t) and Fz(t),
and only where they differ from the values held in the vector writes them and recomputes the
hoisted parameter-only sub-expressions; then it calls ``rhs_fast_k``.  A constant profile
therefore repeats the arithmetic of :func:`~shimmylab.analyses.simulation.simulate` exactly.
The table's breakpoints are kinks of V(t), Fz(t): DOP853's step control handles them by a
few rejected steps, so the integration is split only at the kick times.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab._netcdf import write_netcdf
from shimmylab.errors import InputError
from shimmylab.model.params import OPERATING_SPECS, Gear
from shimmylab.results import StateHistory
from shimmylab.units import DisplayValue

if TYPE_CHECKING:
    import os

    import xarray as xr

    from shimmylab.model.base import Model
    from shimmylab.structures import InternalLoads, TubeSection

__all__ = [
    "DEFAULT_PSI_THRESHOLD",
    "DEFAULT_THRESHOLD",
    "DISTURBANCE",
    "PROFILES",
    "Kick",
    "Profile",
    "ScenarioResult",
    "ShimmyEvent",
    "landing",
    "make_profile",
    "mode_amplitudes",
    "parse_kick",
    "read_table",
    "run_scenario",
    "runway_kicks",
    "shimmy_events",
    "takeoff",
    "taxi",
]

DEFAULT_THRESHOLD = math.radians(0.1)
"""Onset threshold of the first oscillatory group's amplitude in its leading coordinate:
0.1° (of ψ for the 2009 model), rad."""

DEFAULT_PSI_THRESHOLD = DEFAULT_THRESHOLD
"""Earlier name of :data:`DEFAULT_THRESHOLD`."""

DISTURBANCE = 1e-3
"""Default initial state: straight rolling at the first row of the table with the leading
oscillatory coordinate displaced by 1e-3 (ψ = 1e-3 rad, 0.057°, below the onset threshold,
for the 2009 model)."""


# --------------------------------------------------------------------------- profiles
@dataclass(frozen=True, eq=False)
class Profile:
    """A scenario table, linear between rows and constant outside them.

    Attributes
    ----------
    name
        What the table is (``"taxi"``, ``"takeoff"``, ``"landing"``, a file name).
    t
        Times, s, strictly increasing, shape (N,), N ≥ 2.
    V
        Forward velocity at ``t``, m/s (the range of V in
        :data:`~shimmylab.model.params.OPERATING_SPECS`).
    Fz
        Vertical force at ``t``, N (the range of Fz, ≥ 0).
    settings
        The profile's parameters (SI), for the record.
    """

    name: str
    t: np.ndarray
    V: np.ndarray
    Fz: np.ndarray
    settings: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t, V, Fz = _checked_table(self.t, self.V, self.Fz)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "V", V)
        object.__setattr__(self, "Fz", Fz)

    @property
    def t_start(self) -> float:
        """First time of the table, s."""
        return float(self.t[0])

    @property
    def t_end(self) -> float:
        """Last time of the table, s."""
        return float(self.t[-1])

    def at(self, t: Any) -> tuple[np.ndarray, np.ndarray]:
        """V (m/s) and Fz (N) at times ``t`` (s), as the kernel interpolates them."""
        t = np.asarray(t, dtype=float)
        return np.interp(t, self.t, self.V), np.interp(t, self.t, self.Fz)


def _checked_table(t: Any, V: Any, Fz: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    arrays = []
    for name, value in (("t", t), ("V", V), ("Fz", Fz)):
        try:
            arr = np.array(value, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InputError(f"scenario {name}", value, "a list of numbers") from None
        bad = ~np.isfinite(arr)
        if bad.any():
            k = int(np.argmax(bad))
            raise InputError(f"scenario {name}[{k}]", float(arr[k]), "a finite number")
        arrays.append(arr)
    t_arr, v_arr, f_arr = arrays
    if not t_arr.size == v_arr.size == f_arr.size:
        raise InputError("scenario table", (t_arr.size, v_arr.size, f_arr.size),
                         "t, V and Fz need the same number of values")
    if t_arr.size < 2:
        raise InputError("scenario t", t_arr.tolist(), "at least two times")
    if t_arr.size > MAX_TABLE_ROWS:
        raise InputError("scenario table", DisplayValue(f"{t_arr.size} rows"),
                         f"at most {MAX_TABLE_ROWS} rows (work limit)")
    steps = np.diff(t_arr)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        raise InputError(f"scenario t[{k}]", float(t_arr[k]),
                         f"times must increase strictly (previous {t_arr[k - 1]:g} s)")
    for name, arr in (("V", v_arr), ("Fz", f_arr)):
        try:
            OPERATING_SPECS[name].check_array(arr)
        except InputError as err:
            raise InputError(f"scenario {err.parameter}", err.value, err.allowed) from None
    return t_arr, v_arr, f_arr


MAX_TABLE_ROWS = 1_000_000
"""Rows of a scenario table (a work limit)."""

_ACCEL_MAX = 50.0
_ACCEL = {"accel": "an acceleration in [{lo:g}, {hi:g}] m/s² (take-off runs accelerate at a "
                   "few m/s², catapults at about 4 g; below {lo:g} m/s² the run would last "
                   "hours)",
          "decel": "a deceleration in [{lo:g}, {hi:g}] m/s² (braking decelerates at a few "
                   "m/s², arrested landings at about 4 g; below {lo:g} m/s² the run would "
                   "last hours)"}
_DURATION = "a duration in (0, {hi:g}] s (at most an hour of rolling: work limit)"


def _speed(name: str, value: float, what: str) -> float:
    """A speed of a profile, in the range of V (:data:`OPERATING_SPECS`)."""
    _positive(name, value, f"{what} > 0 m/s")
    try:
        return OPERATING_SPECS["V"].check(float(value))
    except InputError as err:
        raise InputError(name, err.value, err.allowed) from None


def _force(name: str, value: float, what: str) -> float:
    """A force of a profile, in the range of Fz (:data:`OPERATING_SPECS`)."""
    _nonnegative(name, value, f"{what} >= 0 N")
    try:
        return OPERATING_SPECS["Fz"].check(float(value))
    except InputError as err:
        raise InputError(name, err.value, err.allowed) from None


def _duration(name: str, value: float) -> float:
    from shimmylab.limits import MAX_SIMULATED_TIME_S

    allowed = _DURATION.format(hi=MAX_SIMULATED_TIME_S)
    d = _positive(name, value, allowed)
    if d > MAX_SIMULATED_TIME_S:
        raise InputError(name, value, allowed)
    return d


def _rate(name: str, value: float) -> float:
    allowed = _ACCEL[name].format(lo=0.1, hi=_ACCEL_MAX)
    a = _positive(name, value, allowed)
    if not 0.1 <= a <= _ACCEL_MAX:
        raise InputError(name, value, allowed)
    return a


def _run_time(name: str, value: float, total: float) -> None:
    """The whole profile within the simulated-time limit."""
    from shimmylab.limits import MAX_SIMULATED_TIME_S

    if total > MAX_SIMULATED_TIME_S:
        raise InputError(name, value, f"a profile of at most {MAX_SIMULATED_TIME_S:g} s "
                         f"(this one lasts {total:.4g} s: work limit)")


def _positive(name: str, value: float, allowed: str = "a finite number > 0") -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise InputError(name, value, allowed)
    return v


def _nonnegative(name: str, value: float, allowed: str = "a finite number >= 0") -> float:
    v = float(value)
    if not (math.isfinite(v) and v >= 0):
        raise InputError(name, value, allowed)
    return v


def taxi(V: float = 10.0, Fz: float = 150e3, duration: float = 20.0) -> Profile:
    """Taxiing: constant V (m/s) and static nose load Fz (N) for ``duration`` s (at most
    3600 s).

    The defaults are illustrative, not from the paper.  With the Table 1 gear straight
    rolling at 10 m/s and 150 kN is linearly unstable (torsional shimmy); at 50 kN it is
    stable at every speed.
    """
    V = _speed("V", V, "a forward velocity")
    Fz = _force("Fz", Fz, "a vertical force")
    d = _duration("duration", duration)
    return Profile("taxi", np.array([0.0, d]), np.array([V, V]), np.array([Fz, Fz]),
                   {"V_m_s": V, "Fz_N": Fz, "duration_s": d})


def takeoff(V0: float = 2.0, V_R: float = 80.0, accel: float = 2.5, Fz_static: float = 150e3,
            Fz_R: float = 10e3, n: int = 201) -> Profile:
    """Take-off run: V rises from ``V0`` at constant acceleration to the rotation speed.

    V(t) = V0 + a t up to V_R at t_R = (V_R − V0)/a, and the nose load falls as the wing's
    lift (∝ V²) builds up, Fz(V) = Fz_R + (Fz_static − Fz_R)(1 − (V/V_R)²), from about
    Fz_static at low speed to Fz_R at rotation; sampled at ``n`` equal time steps (Fz(t)
    is quadratic, the table linear between samples).

    Parameters (illustrative defaults, not from the paper)
    ------------------------------------------------------
    V0, V_R
        Start and rotation speed, m/s (0 < V0 < V_R).
    accel
        Acceleration, m/s², in [0.1, 50]; the run lasts at most 3600 s.
    Fz_static, Fz_R
        Static nose load and the load left at rotation, N (0 ≤ Fz_R ≤ Fz_static).
    n
        Table rows, in [2, 1e6].
    """
    from shimmylab.limits import check_count

    V0 = _speed("V0", V0, "a start speed")
    V_R = _speed("V_R", V_R, "a rotation speed")
    if V_R <= V0:
        raise InputError("V_R", V_R, f"a rotation speed > V0 = {V0:g} m/s")
    a = _rate("accel", accel)
    fs = _force("Fz_static", Fz_static, "a static nose load")
    fr = _force("Fz_R", Fz_R, "a nose load at rotation")
    if fr > fs:
        raise InputError("Fz_R", Fz_R, f"a load <= Fz_static = {fs:g} N")
    if isinstance(n, bool) or not isinstance(n, int):
        raise InputError("n", n, "an integer >= 2")
    check_count("n", n, 2, MAX_TABLE_ROWS, "rows")
    t_R = (V_R - V0) / a
    _run_time("accel", accel, t_R)
    t = np.linspace(0.0, t_R, n)
    V = V0 + a * t
    V[-1] = V_R
    Fz = fr + (fs - fr) * (1.0 - (V / V_R) ** 2)
    return Profile("takeoff", t, V, Fz, {"V0_m_s": V0, "V_R_m_s": V_R, "accel_m_s2": a,
                                         "Fz_static_N": fs, "Fz_R_N": fr})


def landing(V_td: float = 70.0, V_taxi: float = 10.0, decel: float = 3.0,
            Fz_static: float = 150e3, Fz_brake: float = 60e3, Fz_td: float = 0.0,
            t_derotation: float = 1.5, t_release: float = 1.0, t_taxi: float = 5.0
            ) -> Profile:
    """Landing roll from nose-gear touchdown: derotation, braking, taxi.

    At t = 0 the nose wheel touches down at ``V_td`` with ``Fz_td``; the nose load rises
    linearly over ``t_derotation`` to Fz_static + Fz_brake while the aircraft brakes at
    constant deceleration, V(t) = V_td − d t, down to ``V_taxi`` at t_b = (V_td − V_taxi)/d.
    ``Fz_brake`` is the braking load transfer to the nose gear, m d h_cg / wheelbase (mass m,
    height of the centre of gravity h_cg); it is released linearly over ``t_release`` after
    t_b, and the run ends after ``t_taxi`` more seconds at V_taxi and Fz_static.

    Parameters (illustrative defaults, not from the paper)
    ------------------------------------------------------
    V_td, V_taxi
        Touchdown and taxi speed, m/s (0 < V_taxi < V_td).
    decel
        Braking deceleration, m/s², in [0.1, 50]; the run lasts at most 3600 s.
    Fz_static, Fz_brake, Fz_td
        Static nose load, braking load transfer and load at touchdown, N (≥ 0).
    t_derotation, t_release, t_taxi
        Duration of the load build-up, of the brake release and of the final taxi, s (> 0).
    """
    V_td = _speed("V_td", V_td, "a touchdown speed")
    V_taxi = _speed("V_taxi", V_taxi, "a taxi speed")
    if V_taxi >= V_td:
        raise InputError("V_taxi", V_taxi, f"a taxi speed < V_td = {V_td:g} m/s")
    d = _rate("decel", decel)
    fs = _force("Fz_static", Fz_static, "a static nose load")
    fb = _force("Fz_brake", Fz_brake, "a braking load transfer")
    f0 = _force("Fz_td", Fz_td, "a nose load at touchdown")
    if fs + fb > OPERATING_SPECS["Fz"].upper:
        raise InputError("Fz_brake", Fz_brake, f"Fz_static + Fz_brake within the range of Fz, "
                         f"{OPERATING_SPECS['Fz'].allowed()}")
    t_d = _duration("t_derotation", t_derotation)
    t_r = _duration("t_release", t_release)
    t_x = _duration("t_taxi", t_taxi)
    t_b = (V_td - V_taxi) / d
    _run_time("decel", decel, t_b + t_r + t_x)
    if t_b <= t_d:
        raise InputError("t_derotation", t_derotation,
                         f"a load build-up shorter than the braking time {t_b:g} s")
    t = np.array([0.0, t_d, t_b, t_b + t_r, t_b + t_r + t_x])
    V = np.array([V_td, V_td - d * t_d, V_taxi, V_taxi, V_taxi])
    Fz = np.array([f0, fs + fb, fs + fb, fs, fs])
    return Profile("landing", t, V, Fz, {"V_td_m_s": V_td, "V_taxi_m_s": V_taxi,
                                         "decel_m_s2": d, "Fz_static_N": fs,
                                         "Fz_brake_N": fb, "Fz_td_N": f0,
                                         "t_derotation_s": t_d, "t_release_s": t_r,
                                         "t_taxi_s": t_x})


PROFILES = {"taxi": taxi, "takeoff": takeoff, "landing": landing}
"""Built-in profiles by name."""


def make_profile(name: str, **settings: float) -> Profile:
    """The built-in profile ``name`` (taxi, takeoff, landing) with keyword settings (SI)."""
    if name not in PROFILES:
        raise InputError("profile", name, f"one of {', '.join(PROFILES)} (or a table)")
    try:
        return PROFILES[name](**settings)  # type: ignore[operator]
    except TypeError as exc:
        raise InputError(f"{name} settings", sorted(settings), str(exc)) from None


_COLUMNS = {"t": ("t", "s"), "time": ("t", "s"), "v": ("V", "m/s"), "fz": ("Fz", "N")}


def _column(header: str) -> tuple[str, str | None, str | None]:
    """``'Fz [kN]'`` → ('Fz', SI unit, given unit); unknown names give ('', None, None)."""
    text = header.strip().strip('"')
    unit = None
    for open_, close in (("[", "]"), ("(", ")")):
        if open_ in text and text.endswith(close):
            text, _, rest = text.partition(open_)
            unit = rest[:-1].strip() or None
            break
    key = _COLUMNS.get(text.strip().lower())
    if key is None:
        return "", None, None
    return key[0], key[1], unit


def _factor(unit: str | None, si: str, name: str) -> float:
    from shimmylab.units import parse_quantity

    return 1.0 if unit is None else parse_quantity(f"1 {unit}", si, name)


def read_table(path: str | os.PathLike[str], model: Model | None = None
               ) -> tuple[Profile, list[Kick]]:
    """A scenario table from a CSV or TOML file, and the kicks the TOML file lists.

    CSV: a header naming the columns ``t``, ``V``, ``Fz`` with optional units in brackets,
    e.g. ``t [s],V [m/s],Fz [kN]`` (other columns are ignored), then one row per time.
    TOML: ``[scenario]`` with arrays ``t``, ``V``, ``Fz`` of numbers (SI) or strings with
    units (``"150 kN"``), and optionally ``[[scenario.kick]]`` tables with the keys of
    :func:`parse_kick` (``t = "2 s"``, ``torsion_impulse = 5.0``, …) for ``model`` (default
    the 2009 model).
    """
    from shimmylab._inputs import regular_file

    p = regular_file(path, "table", "a CSV or TOML scenario table")
    suffix = p.suffix.lower()
    if suffix == ".csv":
        return _read_csv(p), []
    if suffix == ".toml":
        return _read_toml(p, model)
    raise InputError("table", str(p), "a file ending in .csv or .toml")


def _read_csv(path: Path) -> Profile:
    from shimmylab._inputs import read_text

    text = read_text(path, "table", "a CSV scenario table")
    lines = [ln for ln in text.splitlines() if ln.strip() and
             not ln.lstrip().startswith("#")]
    if len(lines) < 3:
        raise InputError(str(path.name), len(lines), "a header line and at least two rows")
    heads = [_column(h) for h in lines[0].split(",")]
    where = {name: (k, si, unit) for k, (name, si, unit) in enumerate(heads) if name}
    missing = [c for c in ("t", "V", "Fz") if c not in where]
    if missing:
        raise InputError(f"{path.name} header", lines[0],
                         f"columns t, V and Fz (units in brackets allowed); missing "
                         f"{', '.join(missing)}")
    rows = []
    for i, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        try:
            rows.append([float(cells[where[c][0]]) for c in ("t", "V", "Fz")])
        except (ValueError, IndexError):
            raise InputError(f"{path.name} line {i}", line, "numbers in the columns t, V, "
                             "Fz") from None
    table = np.array(rows).T
    scale = [_factor(where[c][2], str(where[c][1]), f"{path.name} {c} unit")
             for c in ("t", "V", "Fz")]
    return Profile(path.name, *(table[k] * scale[k] for k in range(3)))


def _read_toml(path: Path, model: Model | None) -> tuple[Profile, list[Kick]]:
    from shimmylab._inputs import read_toml
    from shimmylab.units import parse_quantity

    doc = read_toml(path, "table", "a TOML scenario table")
    sc = doc.get("scenario")
    if not isinstance(sc, dict):
        raise InputError(path.name, sorted(doc), "a [scenario] table with t, V and Fz")
    arrays = []
    for name, unit in (("t", "s"), ("V", "m/s"), ("Fz", "N")):
        values = sc.get(name)
        if not isinstance(values, list):
            raise InputError(f"scenario.{name}", values, "an array of numbers or quantities")
        arrays.append([parse_quantity(v, unit, f"scenario.{name}[{k}]")
                       for k, v in enumerate(values)])
    kicks_raw = sc.get("kick", [])
    if not isinstance(kicks_raw, list):
        raise InputError("scenario.kick", kicks_raw, "an array of tables [[scenario.kick]]")
    kicks = [_kick_from_mapping(k, f"scenario.kick[{i}]", model)
             for i, k in enumerate(kicks_raw)]
    t, V, Fz = (np.array(a, dtype=float) for a in arrays)
    return Profile(path.name, t, V, Fz), kicks


# --------------------------------------------------------------------------- disturbances
IMPULSE = "_impulse"
"""Suffix of a kick key that is a moment impulse (N m s) on an oscillatory group:
``<group>_impulse`` makes that group's velocity coordinate jump by J / w, w the group's
kinetic-energy weight (its inertia, kg m²; :meth:`~shimmylab.model.base.Model.energy_weights`)."""

LEGACY_IMPULSES = {"torsion_impulse": 0, "bending_impulse": 1}
"""Earlier names of the impulses on the model's first and second oscillatory groups (of
the 2009 model: the torsional and the lateral-bending mode)."""


@dataclass(frozen=True, init=False)
class Kick:
    """An instantaneous disturbance at time ``t`` (s): a jump of the state.

    ``Kick(t, **values)``: each key is a state of the model (its value, in the state's
    unit, is added to that state), ``<group>_impulse`` (a moment impulse J, N m s, on an
    oscillatory group: its velocity jumps by J over the group's inertia, see
    :data:`IMPULSE`) or an earlier impulse name (:data:`LEGACY_IMPULSES`).  Keys are
    checked against the model when the kick is applied (:meth:`jump`).  A value is read as
    ``kick.<key>``.

    Attributes
    ----------
    t
        Time, s.
    values
        ``(key, value)`` pairs in the order given (SI).
    """

    t: float
    values: tuple[tuple[str, float], ...]

    def __init__(self, t: float, **values: float) -> None:
        for name, v in (("t", t), *values.items()):
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating) \
                    or not math.isfinite(float(v)):
                raise InputError(f"kick {name}", v, "a finite number (SI)")
        object.__setattr__(self, "t", float(t))
        object.__setattr__(self, "values", tuple((k, float(v)) for k, v in values.items()))

    def __getattr__(self, name: str) -> float:
        for k, v in self.__dict__.get("values", ()):
            if k == name:
                return v
        raise AttributeError(name)

    def as_dict(self) -> dict[str, float]:
        """``{"t": t, key: value, …}`` (SI)."""
        return {"t": self.t, **dict(self.values)}

    def jump(self, model: Model, p: np.ndarray) -> np.ndarray:
        """The jump of the state (model units) for the parameter vector ``p``.

        Raises
        ------
        InputError
            In one line, for a key that is neither a state nor an impulse on an oscillatory
            group of the model.
        """
        dx = np.zeros(model.n_states)
        groups = model.oscillatory_groups
        weights = None
        for key, value in self.values:
            if key in model.state_names:
                dx[model.index(key)] += value
                continue
            group = (key[: -len(IMPULSE)] if key.endswith(IMPULSE) else None)
            if key in LEGACY_IMPULSES and LEGACY_IMPULSES[key] < len(groups):
                group = groups[LEGACY_IMPULSES[key]]
            if group not in groups:
                allowed = [*model.state_names, *(g + IMPULSE for g in groups)]
                raise InputError(f"kick {key}", value, f"a state of model {model.name} or "
                                 f"an impulse on one of its oscillatory groups: "
                                 f"{', '.join(allowed)}")
            if value == 0.0:
                continue
            if weights is None:
                weights = np.asarray(model.energy_weights(np.asarray(p, dtype=float)))
            rate = model.groups[group][1]
            dx[rate] += value / weights[rate]
        return dx


def _kick_units(model: Model) -> dict[str, str]:
    units = {"t": "s", **{s.name: s.unit for s in model.states}}
    units.update({g + IMPULSE: "N*m*s" for g in model.oscillatory_groups})
    units.update({k: "N*m*s" for k, i in LEGACY_IMPULSES.items()
                  if i < len(model.oscillatory_groups)})
    return units


def _kick_from_mapping(values: Mapping[str, Any], name: str, model: Model | None = None
                       ) -> Kick:
    from shimmylab.analyses.simulation import default_model
    from shimmylab.units import parse_quantity

    if not isinstance(values, Mapping):
        raise InputError(name, values, "a table of kick values")
    units = _kick_units(model or default_model())
    unknown = [k for k in values if k not in units]
    if unknown:
        raise InputError(name, unknown[0], f"a kick key: {', '.join(units)}")
    if "t" not in values:
        raise InputError(name, dict(values), "a time t, e.g. t=2s")
    got = {k: parse_quantity(v, units[k], f"{name}.{k}") for k, v in values.items()}
    return Kick(got.pop("t"), **got)


def parse_kick(text: str, model: Model | None = None) -> Kick:
    """A :class:`Kick` from ``"t=2s,torsion_impulse=5"``: keys t, the model's states (in
    their units) and ``<group>_impulse`` (N m s) of its oscillatory groups; units allowed.
    ``model`` (default the 2009 model) gives the keys and units."""
    from shimmylab.units import parse_assignments

    return _kick_from_mapping(parse_assignments(text, "kick"), "kick", model)


def runway_kicks(t_start: float, t_end: float, rate: float = 2.0, lam_std: float = 2e-3,
                 seed: int = 0, *, model: Model | None = None, state: str | None = None
                 ) -> list[Kick]:
    """Random tyre-deflection kicks of an uneven runway: a Poisson process of ``rate`` kicks
    per second in [t_start, t_end) s, each a jump of the tyre state drawn from
    N(0, lam_std²) (its unit, m for a tyre deformation); reproducible from ``seed``.  The
    defaults are illustrative.  ``state`` is the jumping state, default the first state of
    ``model`` (default the 2009 model) outside its oscillatory groups (the tyre's)."""
    rate = _nonnegative("rate", rate, "a kick rate >= 0 per second")
    std = _nonnegative("lam_std", lam_std, "a standard deviation >= 0 m")
    if not t_end > t_start:
        raise InputError("t_end", t_end, f"a time > t_start = {t_start:g} s")
    rng = np.random.default_rng(seed)
    times: list[float] = []
    t = t_start
    while rate > 0:
        t += float(rng.exponential(1.0 / rate))
        if t >= t_end:
            break
        times.append(t)
    name = state or _tyre_state(model)
    return [Kick(s, **{name: float(rng.normal(0.0, std))}) for s in times]


def _tyre_state(model: Model | None) -> str:
    from shimmylab.analyses.simulation import default_model

    model = model or default_model()
    inside = {i for g in model.oscillatory_groups for i in model.groups[g]}
    rest = [s.name for i, s in enumerate(model.states) if i not in inside]
    if not rest:
        raise InputError("state", None, f"a state to kick: model {model.name} has no state "
                         f"outside its oscillatory groups; name one of "
                         f"{', '.join(model.state_names)}")
    return rest[0]


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class ShimmyEvent:
    """A crossing of the onset threshold by a mode's amplitude (SI).

    ``kind`` is ``"onset"`` (rising above the threshold) or ``"stop"`` (falling below
    ``stop_fraction`` × threshold); ``linearly_unstable`` says whether straight rolling at
    (V, Fz) has that mode growing (Re λ > 0).
    """

    kind: str
    mode: str
    t: float
    V: float
    Fz: float
    amplitude: float
    linearly_unstable: bool

    def as_dict(self, unit: str = "rad") -> dict[str, object]:
        """JSON-ready; ``unit`` is the SI unit of the amplitude (of the mode's leading
        coordinate: rad for an angle, m for a deflection)."""
        return {"kind": self.kind, "mode": self.mode, "t_s": self.t, "V_m_s": self.V,
                "Fz_N": self.Fz, "amplitude": {"value_SI": self.amplitude, "unit": unit},
                "linearly_unstable": self.linearly_unstable}


@dataclass(frozen=True, eq=False)
class ScenarioResult(StateHistory):
    """A simulated scenario: history, shimmy events, loads and fatigue (SI).

    Attributes
    ----------
    t, x
        Output times (s), shape (N,); states, shape (N, n), model units.
    V, Fz
        The prescribed V(t) (m/s) and Fz(t) (N) at ``t``.
    amplitude
        Oscillatory group (mode; ``"torsional"``, ``"lateral"`` for the 2009 model) →
        amplitude in its leading coordinate (ψ resp. δ, rad), shape (N,)
        (:func:`mode_amplitudes`).
    thresholds
        Mode → onset threshold, in the unit of its leading coordinate.
    events
        The :class:`ShimmyEvent` list in time order.
    kicks_applied
        ``(t, x_before, x_after)`` of each kick.
    loads
        :class:`~shimmylab.structures.InternalLoads` over the history.
    peak_loads
        Component → max |·| over the history (N, N m).
    von_mises_max_Pa, critical_time_s
        Largest static von Mises stress (Kt) of the section and when.
    damage, damage_angle_rad, damage_plane_rad
        Miner damage of the whole history at the worst fibre angle and material plane, that
        angle θc and the plane's normal angle β to the strut axis, rad: rainflow of the
        normal stress σ_n = σ cos²β + τ sin 2β on each plane (with Kf), the
        Smith–Watson–Topper critical-plane approach
        (:func:`~shimmylab.structures.sections.plane_normal_stress`).
    """

    model: Model
    gear: Gear
    profile: Profile
    kicks: tuple[Kick, ...]
    t: np.ndarray
    x: np.ndarray
    V: np.ndarray
    Fz: np.ndarray
    status: str
    message: str
    nfev: int
    n_accept: int
    n_reject: int
    rtol: float
    runtime_s: float
    amplitude: dict[str, np.ndarray]
    thresholds: dict[str, float]
    events: list[ShimmyEvent]
    kicks_applied: list[tuple[float, np.ndarray, np.ndarray]]
    loads: InternalLoads
    peak_loads: dict[str, float]
    von_mises_max_Pa: float
    critical_time_s: float
    damage: float
    damage_angle_rad: float
    damage_plane_rad: float
    section: str
    material: str

    @property
    def p(self) -> np.ndarray:  # type: ignore[override]
        """Parameter vector at each output time, shape (N, n_params)."""
        return self.model.param_vector(self.gear, self.V, self.Fz)

    def _lead_unit(self, mode: str) -> str:
        """The SI unit of the leading coordinate of a mode's group (rad for an angle, m for
        a deflection): amplitudes and thresholds are in it, so it differs between modes."""
        return str(self.model.states[self.model.groups[mode][0]].unit)

    def _in_lead_unit(self, mode: str, value: float) -> dict[str, Any]:
        return {"value_SI": float(value), "unit": self._lead_unit(mode)}

    def summary(self) -> dict[str, Any]:
        """Events, peaks, damage and integrator statistics (JSON-ready, SI)."""
        return {"profile": self.profile.name, "profile_settings": self.profile.settings,
                "model": self.model.name, "gear": self.gear.name,
                "t_start_s": float(self.t[0]), "t_end_s": float(self.t[-1]),
                "status": self.status, "message": self.message, "nfev": self.nfev,
                "runtime_s": self.runtime_s,
                "kicks": [kk.as_dict() for kk in self.kicks],
                "thresholds": {m: self._in_lead_unit(m, v) for m, v in self.thresholds.items()},
                "events": [e.as_dict(self._lead_unit(e.mode)) for e in self.events],
                "max_amplitude": {m: self._in_lead_unit(m, float(a.max()))
                                  for m, a in self.amplitude.items()},
                "peak_loads_SI": self.peak_loads,
                "section": self.section, "material": self.material,
                "von_mises_max_Pa": self.von_mises_max_Pa,
                "critical_time_s": self.critical_time_s,
                "damage": self.damage, "damage_angle_rad": self.damage_angle_rad,
                "damage_plane_rad": self.damage_plane_rad}

    def to_dataset(self) -> xr.Dataset:
        """xarray Dataset on ``t``: V, Fz, states, outputs, mode amplitudes, loads."""
        import xarray as xr

        from shimmylab._json import dumps

        data: dict[str, Any] = {
            "V": ("t", self.V, {"units": "m/s", "long_name": "forward velocity"}),
            "Fz": ("t", self.Fz, {"units": "N", "long_name": "vertical force"}),
        }
        for i, s in enumerate(self.model.states):
            data[s.name] = ("t", self.x[:, i], {"units": s.unit, "long_name": s.description})
        for q in self.model.outputs:
            data[q.name] = ("t", self.outputs[q.name], {"units": q.unit,
                                                       "long_name": q.description})
        for mode, a in self.amplitude.items():
            lead = self.model.states[self.model.groups[mode][0]]
            data[f"amplitude_{mode}"] = ("t", a, {"units": lead.unit, "long_name":
                                                  f"amplitude of the {mode} mode in "
                                                  f"{lead.name}"})
        for name, unit in (("F_link", "N"), ("N_axial", "N")):
            data[name] = ("t", getattr(self.loads, name), {"units": unit})
        attrs = {"model": self.model.name, "gear": self.gear.name,
                 "profile": self.profile.name, "status": self.status, "rtol": self.rtol,
                 "summary": dumps(self.summary(), indent=None)}
        return xr.Dataset(data, coords={"t": ("t", self.t, {"units": "s"})}, attrs=attrs)

    def to_netcdf(self, path: str | os.PathLike[str]) -> Path:
        """Write the history as netCDF-4, atomically."""
        from shimmylab.results import atomic_write

        ds = self.to_dataset()
        return atomic_write(path, lambda tmp: write_netcdf(ds, tmp, engine="netcdf4"))


# --------------------------------------------------------------------------- amplitudes
def mode_amplitudes(model: Model, x: np.ndarray, p: np.ndarray,
                    x_eq: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Amplitude of each oscillatory mode of straight rolling in the state ``x``.

    The departure from straight rolling x* is expanded in the eigenvectors of the Jacobian
    at x* for the parameters of each instant, x − x* = Σ_k c_k v_k (c = V⁻¹ (x − x*)); a
    mode's oscillation is c v + conj(c v), so its amplitude in its group's leading
    coordinate (ψ for the torsional mode of the 2009 model, δ for the lateral) is
    2 |c_k v_k,lead|.  For small motions this is the envelope of that mode's
    share; the modes separate even where the other coordinate moves with it.

    Parameters
    ----------
    x
        States, shape (N, n).
    p
        Parameter vectors, shape (N, n_params).
    x_eq
        Straight rolling x*(p), shape (N, n); default computed
        (:meth:`~shimmylab.model.base.Model.straight_rolling`).

    Returns
    -------
    dict
        Oscillatory group → amplitude in its leading coordinate (its unit), shape (N,).
    """
    from shimmylab.analyses.stability import modes
    from shimmylab.numerics.eig import eig as batched_eig

    x = np.asarray(x, dtype=float)
    p = np.broadcast_to(np.asarray(p, dtype=float), x.shape[:-1] + (model.n_params,))
    if x_eq is None:
        from shimmylab.analyses.simulation import equilibrium

        x_eq = equilibrium(model, p)
    x_eq = np.broadcast_to(np.asarray(x_eq, dtype=float), x.shape)
    jac = model.compiled().jac(x_eq, p)
    w, v = batched_eig(jac)
    c = np.linalg.solve(v, (x - x_eq)[..., None].astype(complex))[..., 0]
    named = modes(model, p, x_eq)
    out = {}
    for group in model.oscillatory_groups:
        lam = named.of(group)
        lead = model.groups[group][0]
        k = np.argmin(np.abs(w - np.nan_to_num(lam, nan=np.inf)[..., None]), axis=-1)
        ck = np.take_along_axis(c, k[..., None], -1)[..., 0]
        vk = np.take_along_axis(v[..., lead, :], k[..., None], -1)[..., 0]
        out[group] = np.where(np.isfinite(lam), 2.0 * np.abs(ck * vk), 0.0)
    return out


def shimmy_events(t: np.ndarray, V: np.ndarray, Fz: np.ndarray,
                  amplitude: Mapping[str, np.ndarray], thresholds: Mapping[str, float],
                  growth: Mapping[str, np.ndarray], stop_fraction: float = 0.5
                  ) -> list[ShimmyEvent]:
    """Onsets (amplitude rises to its threshold) and stops (falls below ``stop_fraction``
    × threshold) of each mode, in time order; a motion above the threshold at the start is
    an onset at the first time.  ``growth`` is Re λ of each mode (1/s) at each time.  Each
    crossing time is interpolated linearly between samples in log amplitude."""
    events: list[ShimmyEvent] = []
    for mode, a in amplitude.items():
        on, off = thresholds[mode], stop_fraction * thresholds[mode]
        active = False
        for i in range(a.size):
            if not active and a[i] >= on:
                active = True
                events.append(_event("onset", mode, i, on, t, V, Fz, a, growth[mode]))
            elif active and a[i] < off:
                active = False
                events.append(_event("stop", mode, i, off, t, V, Fz, a, growth[mode]))
    return sorted(events, key=lambda e: e.t)


def _event(kind: str, mode: str, i: int, level: float, t: np.ndarray, V: np.ndarray,
           Fz: np.ndarray, a: np.ndarray, growth: np.ndarray) -> ShimmyEvent:
    w = 1.0
    if i > 0 and a[i - 1] > 0 and a[i] > 0 and a[i] != a[i - 1]:
        w = float(np.clip(np.log(level / a[i - 1]) / np.log(a[i] / a[i - 1]), 0.0, 1.0))
    j = max(i - 1, 0)

    def at(y: np.ndarray) -> float:
        return float(y[j] + w * (y[i] - y[j]))

    return ShimmyEvent(kind, mode, at(t), at(V), at(Fz), level if i > 0 else float(a[0]),
                       bool(growth[i] > 0))


# --------------------------------------------------------------------------- run
def _solver(model: Model, gear: Gear) -> tuple[Any, Any]:
    from shimmylab.model._codegen import scenario_module
    from shimmylab.numerics.integrate import build_solver

    module = scenario_module(model)
    if module.__name__ not in _CHECKED:
        # the hoisted entries of rhs_extend_k must be those of rhs_extend, in its order
        p = model.param_vector(gear, 37.0, 123e3)
        q = module_extend(model, p)
        q2 = q.copy()
        q2[module.N_PARAMS:] = np.nan
        module.rhs_extend_k(q2)
        if not np.allclose(q2, q, rtol=1e-13, atol=0.0):
            raise RuntimeError(f"{module.__name__}: rhs_extend_k disagrees with rhs_extend; "
                               "delete the cache folder")
        _CHECKED.add(module.__name__)
    return module, build_solver(module.__name__, "rhs_scenario_k")


_CHECKED: set[str] = set()


def run_scenario(
    profile: Profile,
    *,
    gear: Gear | None = None,
    model: Model | None = None,
    x0: dict[str, float] | np.ndarray | None = None,
    kicks: Sequence[Kick] = (),
    t_end: float | None = None,
    dt_out: float = 1e-3,
    rtol: float = 1e-8,
    atol: float | np.ndarray | None = None,
    max_steps: int = 10_000_000,
    threshold: float = DEFAULT_THRESHOLD,
    thresholds: Mapping[str, float] | None = None,
    stop_fraction: float = 0.5,
    section: TubeSection | None = None,
    r_link_m: float = 0.15,
    method: str = "swt",
    gamma: float | None = None,
    n_angles: int = 16,
    n_planes: int = 36,
) -> ScenarioResult:
    """Simulate the gear along a scenario and measure shimmy, loads and fatigue.

    Parameters
    ----------
    profile
        V(t) (m/s) and Fz(t) (N); held at the last row after the table ends.
    gear, model
        Default the 5-state model and its first preset (Table 1).
    x0
        Initial state at the table's first time: ``{state: value}`` (SI; the states not
        named at straight rolling x* of the first row) or an array; default x* with the
        leading oscillatory coordinate displaced by :data:`DISTURBANCE` (ψ = 1e-3 rad).
    kicks
        Disturbances within [t_start, t_end) s, keys checked against the model's states and
        oscillatory groups (:class:`Kick`); the integration restarts at each.
    t_end
        End time, s (default the table's last time); at most 3600 s after the start.
    dt_out
        Output interval, s, at least 1e-6 s; at most
        :data:`~shimmylab.limits.MAX_SCENARIO_SAMPLES` output samples.
    rtol, atol, max_steps
        Integrator settings as for :func:`~shimmylab.analyses.simulation.simulate`.
    threshold
        Onset threshold of the amplitude of the model's first oscillatory group in its
        leading coordinate (its unit; default 0.1°, of ψ for the 2009 model).
    thresholds
        Oscillatory group → onset threshold in its leading coordinate, overriding
        ``threshold`` for the first group; a group not given gets the strain-energy
        equivalent of the first group's threshold, th √(w₁/w_g) with the energy weights of
        the two leading coordinates at the first row (for Table 1: ψ_th √(kψ/kδ) = 0.025°
        = 1.1 mm of δ*).  A group the model lacks is a one-line error.
    stop_fraction
        A shimmy stops where its amplitude falls below this fraction of the threshold
        (0 < f ≤ 1).
    section, r_link_m
        Strut section (default :func:`~shimmylab.structures.default_section`) and torque-link
        lever arm, m.
    method, gamma, n_angles, n_planes
        Mean-stress correction of the fatigue damage (``"swt"``, ``"walker"`` with γ,
        ``"goodman"``), fibre angles of the section (≥ 1) and material planes of the
        critical-plane evaluation (≥ 1; default 36, every 5°).
    """
    from shimmylab.analyses.simulation import (
        check_stiffness,
        check_times,
        default_model,
        equilibrium,
        initial_state,
    )
    from shimmylab.limits import MAX_SCENARIO_SAMPLES, MAX_STEPS, check_count
    from shimmylab.model.params import default_gear
    from shimmylab.numerics.integrate import integrate
    from shimmylab.structures import default_section, stresses
    from shimmylab.structures import fatigue as fat
    from shimmylab.structures.loads import check_r_link, load_outputs, loads_from_outputs
    from shimmylab.structures.sections import MAX_ANGLES, plane_angles, plane_normal_stress

    start = time.perf_counter()
    model = model or default_model()
    gear = gear or default_gear(model)
    section = section or default_section()
    if not isinstance(profile, Profile):
        raise InputError("profile", type(profile).__name__, "a Profile")
    for name in ("V", "Fz"):
        if name not in model.parameters:
            raise InputError("model", model.name, f"a model with the parameter {name}")
    t0 = profile.t_start
    t1 = profile.t_end if t_end is None else float(t_end)
    if not (math.isfinite(t1) and t1 > t0):
        raise InputError("t_end", t_end, f"a finite time > {t0:g} s (the table's start)")
    # durations, samples and steps are work limits, checked before anything is allocated
    n_out = check_times(t1, dt_out, MAX_SCENARIO_SAMPLES, t_start=t0)
    max_steps = check_count("max_steps", max_steps, 1, MAX_STEPS, "steps")
    if not (math.isfinite(stop_fraction) and 0 < stop_fraction <= 1):
        raise InputError("stop_fraction", stop_fraction, "a fraction in (0, 1]")
    V0, F0 = profile.at(t0)
    p0 = model.param_vector(gear, float(V0), float(F0))
    ths = _thresholds(model, p0, threshold, thresholds)
    r_link_m = check_r_link(r_link_m)
    load_outputs(model)
    fat.check_mean_stress(method, gamma)
    check_count("n_angles", n_angles, 1, MAX_ANGLES, "fibre angles")
    check_count("n_planes", n_planes, 1, MAX_ANGLES, "planes")
    kicks = tuple(sorted(kicks, key=lambda k: k.t))
    for k in kicks:
        if not t0 <= k.t < t1:
            raise InputError("kick t", k.t, f"a time in [{t0:g}, {t1:g}) s")
        V_k, F_k = profile.at(k.t)
        model.check_state(k.jump(model, model.param_vector(gear, float(V_k), float(F_k))),
                          "kick jump")
    x = initial_state(model, x0, p0, disturbance=DISTURBANCE)
    # the stiffness where the tyre lag V/L or the load is largest, and along the table
    pick = np.unique(np.concatenate([np.linspace(0, profile.t.size - 1, 64).astype(int),
                                     [np.argmax(profile.V), np.argmax(profile.Fz)]]))
    check_stiffness(model, model.param_vector(gear, profile.V[pick], profile.Fz[pick]),
                    t1 - t0, max_steps, "t_end")

    module, solver = _solver(model, gear)
    n = profile.t.size
    q = np.concatenate([module_extend(model, p0), [float(n)], profile.t, profile.V,
                        profile.Fz])
    t_eval = np.linspace(t0, t1, n_out)
    cuts = [t0] + sorted({k.t for k in kicks if k.t > t0}) + [t1]
    ys: list[np.ndarray] = []
    applied: list[tuple[float, np.ndarray, np.ndarray]] = []
    nfev = n_acc = n_rej = 0
    status, message = "success", ""
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        here = [k for k in kicks if k.t == a]
        if here:
            V_a, F_a = profile.at(a)
            p_a = model.param_vector(gear, float(V_a), float(F_a))
            before = x.copy()
            for k in here:
                x = x + k.jump(model, p_a)
            applied.append((a, before, x.copy()))
        last = b == t1
        sel = (t_eval >= a) & ((t_eval <= b) if last else (t_eval < b))
        res = integrate(solver, x, q, (a, b), t_eval=t_eval[sel], rtol=rtol, atol=atol,
                        max_steps=max_steps)
        nfev += res.nfev
        n_acc += res.n_accept
        n_rej += res.n_reject
        if not res.success:
            keep = int(np.searchsorted(t_eval[sel], res.t_reached, side="right"))
            ys.append(res.y[:keep])
            status, message = res.status.name.lower(), res.message
            break
        ys.append(res.y)
        x = res.y_end
    if not message:
        message = "the integration reached the end of the scenario"
    y = np.concatenate(ys) if ys else np.zeros((0, model.n_states))
    t_out = t_eval[: y.shape[0]]
    if t_out.size < 2:
        raise InputError("scenario", profile.name, f"an integrable scenario ({message})")
    V_t, F_t = profile.at(t_out)
    P = model.param_vector(gear, V_t, F_t)

    # shimmy amplitudes and events
    from shimmylab.analyses.stability import modes

    x_eq = equilibrium(model, P)
    amp = mode_amplitudes(model, y, P, x_eq)
    amp = {m: a for m, a in amp.items() if m in ths}
    lin = modes(model, P, x_eq)
    growth = {m: np.nan_to_num(lin.of(m).real, nan=-1.0) for m in amp}
    events = shimmy_events(t_out, V_t, F_t, amp, ths, growth, stop_fraction)

    # loads, stresses, fatigue
    out = model.compiled().outputs(y, P)
    loads = loads_from_outputs(model, t_out, out, F_t, r_link_m)
    peaks = loads.peak_all()
    static = stresses(section, loads.N_axial, loads.M_x, loads.M_t, n_angles, kind="static",
                      M_y=loads.M_y)
    fatigue = stresses(section, loads.N_axial, loads.M_x, loads.M_t, n_angles, kind="fatigue",
                       M_y=loads.M_y)
    sigma_f, b = section.material.require_fatigue()
    # rainflow of σ_n(t, θc, β), one history per fibre angle and plane; one plane at a time
    # (the history may be long)
    beta = plane_angles(n_planes)
    damages = np.zeros((fatigue.theta.size, beta.size))
    for j in range(beta.size):
        s_n = plane_normal_stress(fatigue, beta[j])[:, :, 0]
        for i in range(fatigue.theta.size):
            damages[i, j] = fat.damage(s_n[:, i], sigma_f, b, method, gamma,
                                       section.material.sigma_u_Pa)
    kd, jd = np.unravel_index(int(np.argmax(damages)), damages.shape)
    return ScenarioResult(
        model=model, gear=gear, profile=profile, kicks=kicks, t=t_out, x=y, V=V_t, Fz=F_t,
        status=status, message=message, nfev=nfev, n_accept=n_acc, n_reject=n_rej,
        rtol=float(rtol), runtime_s=time.perf_counter() - start, amplitude=amp,
        thresholds=ths, events=events, kicks_applied=applied, loads=loads, peak_loads=peaks,
        von_mises_max_Pa=static.von_mises_max, critical_time_s=float(t_out[static.i_crit]),
        damage=float(np.max(damages)), damage_angle_rad=float(fatigue.theta[kd]),
        damage_plane_rad=float(beta[jd]),
        section=section.name, material=section.material.name)


def _thresholds(model: Model, p0: np.ndarray, threshold: float,
                thresholds: Mapping[str, float] | None) -> dict[str, float]:
    """Onset threshold of each oscillatory group (see :func:`run_scenario`)."""
    groups = model.oscillatory_groups
    given = dict(thresholds or {})
    for g, value in given.items():
        if g not in groups:
            raise InputError(f"thresholds.{g}", value, f"an oscillatory group of model "
                             f"{model.name}: {', '.join(groups) or 'none'}")
    if not groups:
        return {}
    out: dict[str, float] = {}
    for g in groups:
        lead = model.states[model.groups[g][0]]
        name = "threshold" if g == groups[0] and g not in given else f"thresholds.{g}"
        chosen = given.get(g, threshold if g == groups[0] else None)
        if chosen is None:
            continue
        value = chosen
        th = _positive(name, value, f"an amplitude > 0 {lead.unit} of {lead.name}")
        if th > lead.bound:
            raise InputError(name, value, f"an amplitude in (0, {lead.bound:g}] {lead.unit} "
                             f"(the largest {lead.name} of model {model.name})")
        out[g] = th
    w = np.asarray(model.energy_weights(p0), dtype=float)
    first = out[groups[0]]
    w0 = float(w[model.groups[groups[0]][0]])
    for g in groups[1:]:
        if g not in out:
            wg = float(w[model.groups[g][0]])
            out[g] = first * math.sqrt(w0 / wg) if wg > 0 and w0 > 0 else first
    return out


def module_extend(model: Model, p: np.ndarray) -> np.ndarray:
    """``rhs_extend(p)`` of the model's generated module: parameters and hoisted terms."""
    return np.asarray(model.compiled().module.rhs_extend(p), dtype=float)
