"""Stress-life fatigue of a gear member: rainflow counting, mean-stress correction, Basquin, Miner.

Pure functions of stress histories (Pa, 1-D arrays) and material constants (floats); nothing
here knows about the gear models.

**Cycle counting.**  :func:`count_cycles` applies the rainflow method of ASTM E1049-85
(reapproved 2017), Sect. 5.4.4, through ``rainflow.extract_cycles``.  The half cycles of the
residue are kept with weight 0.5, as in the standard's example.

**Equivalent fully reversed amplitude** σ_ar of a cycle of amplitude σ_a, mean σ_m and
maximum σ_max = σ_m + σ_a (Dowling, *Mechanical Behavior of Materials*, 4th ed., Ch. 9,
mean-stress effects):

- ``"swt"`` (Smith–Watson–Topper, the default): σ_ar = √(σ_max σ_a).  A cycle with
  σ_max ≤ 0, compressive throughout, gets σ_ar = 0 and does no damage.
- ``"walker"``: σ_ar = σ_max^(1−γ) σ_a^γ with γ set by the user, 0 < γ ≤ 1; γ = 0.5 is SWT
  and γ = 1 ignores the mean.  σ_max ≤ 0 does no damage, as for SWT.
- ``"goodman"``: σ_ar = σ_a / (1 − σ_m/σ_u), which needs σ_m < σ_u for every cycle.

SWT is the default and Goodman is available but not recommended: comparing the Goodman,
Morrow, SWT and Walker equations with mean-stress data for steels, aluminium alloys and a
titanium alloy, Dowling, Calhoun & Arcari (*Fatigue Fract. Engng Mater. Struct.* 32 (2009)
163–179) found the Goodman relationship highly inaccurate, SWT reasonably accurate and
Walker, with its fitted γ, the best; for relatively high-strength aluminium alloys the fitted
γ is about 0.5, i.e. SWT.  No default γ is offered: it is a material constant.

**Life.**  Basquin's stress-life curve σ_ar = σ'_f (2N)^b (Dowling, Ch. 9) is inverted to
N = ½ (σ_ar/σ'_f)^(1/b) cycles, with b < 0 and σ'_f > 0; σ_ar = 0 gives N = ∞.  Damage is the
Palmgren–Miner sum D = Σ nᵢ/Nᵢ; failure is expected at D = 1.

**Rates.**  For steady shimmy, one period of the stress is counted as a *closed* history
(rotated to start at its maximum and closed by that maximum, so the residue pairs up into
whole cycles) and the damage rate is f · Σ nᵢ/Nᵢ per second; a single harmonic cycle per
period gives f/N without counting.  For a transient, the damage of the record is divided by
its duration.  :func:`time_to_failure_s` turns a rate into a safe life 1/(rate · scatter).

Every bad input raises :class:`shimmylab.errors.InputError` naming the parameter, the value and
what is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import rainflow
from numpy.typing import ArrayLike, NDArray

from shimmylab.errors import InputError

__all__ = [
    "GAMMA_RANGE",
    "METHODS",
    "SCATTER_RANGE",
    "Cycles",
    "check_mean_stress",
    "check_scatter",
    "count_cycles",
    "cycles_to_failure",
    "damage",
    "damage_of_cycles",
    "damage_rate",
    "damage_rate_harmonic",
    "damage_rate_periodic",
    "equivalent_amplitude",
    "time_to_failure_s",
]

METHODS = ("swt", "walker", "goodman")

GAMMA_RANGE = (0.0, 1.0)
"""Walker exponent γ: 0 < γ ≤ 1 (γ = 0.5 is SWT, γ = 1 ignores the mean stress)."""

SCATTER_RANGE = (1.0, 20.0)
"""Life scatter factor: 1 gives the mean life; factors in use are about 3 to 5."""

_FROM_GEAR_FILE = "this material has none: supply it in the gear file"


@dataclass(frozen=True)
class Cycles:
    """Rainflow cycles of a history, one entry per counted cycle or half cycle (Pa)."""

    amplitude: NDArray[np.float64]
    """σ_a = range / 2."""
    mean: NDArray[np.float64]
    """σ_m."""
    count: NDArray[np.float64]
    """1.0 for a full cycle, 0.5 for a half cycle."""
    maximum: NDArray[np.float64]
    """σ_max = σ_m + σ_a."""


# ------------------------------------------------------------------------------------ checks


def _stress_history(stress: ArrayLike, name: str = "stress") -> NDArray[np.float64]:
    try:
        s = np.asarray(stress, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, stress, "a 1-D array of stresses in Pa") from None
    if s.ndim != 1 or s.size < 2:
        raise InputError(
            name, f"array of shape {s.shape}", "a 1-D array of at least two stresses in Pa"
        )
    bad = ~np.isfinite(s)
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(f"{name}[{k}]", float(s[k]), "a finite stress in Pa (no NaN or inf)")
    return s


def _finite(name: str, value: object, allowed: str) -> float:
    if value is None or isinstance(value, bool):
        raise InputError(name, value, allowed)
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(name, value, allowed) from None
    if not math.isfinite(x):
        raise InputError(name, value, allowed)
    return x


def _material(sigma_f: object, b: object) -> tuple[float, float]:
    sf_allowed = f"a fatigue strength coefficient σ'_f > 0 Pa ({_FROM_GEAR_FILE})"
    b_allowed = f"a fatigue strength exponent b < 0 ({_FROM_GEAR_FILE})"
    sf = _finite("sigma_f", sigma_f, sf_allowed)
    if sf <= 0.0:
        raise InputError("sigma_f", sigma_f, sf_allowed)
    bb = _finite("b", b, b_allowed)
    if bb >= 0.0:
        raise InputError("b", b, "a fatigue strength exponent b < 0 (Basquin: N falls as σ rises)")
    return sf, bb


def _positive(name: str, value: object, allowed: str) -> float:
    x = _finite(name, value, allowed)
    if x <= 0.0:
        raise InputError(name, value, allowed)
    return x


def check_mean_stress(method: object, gamma: object = None) -> str:
    """Validate a mean-stress correction before any work: ``method`` one of :data:`METHODS`,
    ``gamma`` (whenever given) in (0, 1], and required by ``"walker"``.

    Returns a one-line note when ``gamma`` is given but has no effect (another method),
    else ``""``.
    """
    if not isinstance(method, str) or method not in METHODS:
        raise InputError("method", method, "one of " + ", ".join(repr(m) for m in METHODS))
    allowed = ("a Walker exponent in (0, 1] (γ = 0.5 is SWT, γ = 1 ignores the mean stress; "
               "a material constant)")
    if gamma is None:
        if method == "walker":
            raise InputError("gamma", gamma, allowed + ", required by method 'walker'")
        return ""
    g = _finite("gamma", gamma, allowed)
    if not GAMMA_RANGE[0] < g <= GAMMA_RANGE[1]:
        raise InputError("gamma", gamma, allowed)
    if method != "walker":
        return f"gamma = {g:g} has no effect with method {method!r} (only 'walker' uses it)"
    return ""


def check_scatter(scatter: object) -> float:
    """A life scatter factor in :data:`SCATTER_RANGE`, [1, 20]."""
    allowed = (f"a life scatter factor in [{SCATTER_RANGE[0]:g}, {SCATTER_RANGE[1]:g}] (1 gives "
               "the mean life; factors in use are about 3 to 5)")
    k = _finite("scatter", scatter, allowed)
    if not SCATTER_RANGE[0] <= k <= SCATTER_RANGE[1]:
        raise InputError("scatter", scatter, allowed)
    return k


# ---------------------------------------------------------------------------------- counting


def count_cycles(stress: ArrayLike) -> Cycles:
    """Rainflow cycles of a stress history (ASTM E1049-85, Sect. 5.4.4), half cycles as 0.5.

    Returns the amplitude σ_a = range/2, mean σ_m, count and maximum σ_max = σ_m + σ_a of every
    counted cycle, in the order the rainflow package extracts them.  Zero ranges (the package
    reports a constant history as one half cycle of range 0) are dropped, so a constant
    history has no cycles (empty arrays).
    """
    s = _reversals(_stress_history(stress))
    if s.size == 2:
        # rainflow 3.x reports no cycle for a two-point series but a half cycle for the same
        # series with its last point repeated; ASTM E1049 counts the one range as a half cycle.
        s = np.append(s, s[-1])
    rows = [
        (rng, mean, count) for rng, mean, count, _i, _j in rainflow.extract_cycles(s) if rng > 0.0
    ]
    table = np.array(rows, dtype=float).reshape(-1, 3)
    amplitude = 0.5 * table[:, 0]
    mean = table[:, 1]
    return Cycles(amplitude, mean, table[:, 2], mean + amplitude)


def _reversals(s: NDArray[np.float64]) -> NDArray[np.float64]:
    """The first point, the turning points and the last point of a history, vectorised.

    The values ``rainflow.reversals`` yields (a plateau counts once, the first and last
    points always), so that the package's Python loop only sees the reversals; a history
    reduced this way is counted exactly as the full one.
    """
    if s.size <= 2:
        return s
    keep = np.empty(s.size, dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    v = s[keep]  # consecutive repeats removed
    if v.size <= 2:
        return np.array([s[0], s[-1]]) if v.size == 1 else v
    d = np.diff(v)
    turn = np.empty(v.size, dtype=bool)
    turn[0] = turn[-1] = True
    np.less(d[:-1] * d[1:], 0.0, out=turn[1:-1])
    return v[turn]


def _closed_period(stress_one_period: ArrayLike) -> NDArray[np.float64]:
    """One period rotated to start at its maximum and closed by it."""
    s = _stress_history(stress_one_period, "stress_one_period")
    k = int(np.argmax(s))
    rotated = np.roll(s, -k)
    return np.append(rotated, rotated[0])


# ------------------------------------------------------------------------ mean-stress effect


def equivalent_amplitude(
    amplitude: ArrayLike,
    mean: ArrayLike,
    method: str = "swt",
    gamma: float | None = None,
    sigma_u: float | None = None,
) -> NDArray[np.float64]:
    """Equivalent fully reversed amplitude σ_ar (Pa) of cycles of amplitude σ_a and mean σ_m.

    ``method`` is ``"swt"`` (default, √(σ_max σ_a)), ``"walker"`` (σ_max^(1−γ) σ_a^γ, needs
    ``gamma`` in (0, 1]) or ``"goodman"`` (σ_a / (1 − σ_m/σ_u), needs ``sigma_u`` > 0 and
    σ_m < σ_u).  For SWT and Walker a cycle with σ_max ≤ 0 gets σ_ar = 0 (no damage).
    """
    if method not in METHODS:
        raise InputError("method", method, "one of " + ", ".join(repr(m) for m in METHODS))
    sa = np.atleast_1d(np.asarray(amplitude, dtype=float))
    sm = np.atleast_1d(np.asarray(mean, dtype=float))
    if not np.all(np.isfinite(sa)) or np.any(sa < 0.0):
        raise InputError("amplitude", amplitude, "finite stress amplitudes σ_a ≥ 0 Pa")
    if not np.all(np.isfinite(sm)):
        raise InputError("mean", mean, "finite mean stresses σ_m in Pa")
    sa, sm = np.broadcast_arrays(sa, sm)
    smax = sm + sa

    if method == "goodman":
        su = _positive(
            "sigma_u",
            sigma_u,
            "an ultimate tensile strength σ_u > 0 Pa (needed by method='goodman'; "
            f"{_FROM_GEAR_FILE})",
        )
        if np.any(sm >= su):
            worst = float(np.max(sm))
            raise InputError(
                "mean", worst, f"mean stresses below σ_u = {su:g} Pa for the Goodman correction"
            )
        return np.asarray(sa / (1.0 - sm / su), dtype=float)

    if method == "walker":
        g = _finite("gamma", gamma, "a Walker exponent 0 < γ ≤ 1 (γ = 0.5 is SWT)")
        if not 0.0 < g <= 1.0:
            raise InputError("gamma", gamma, "a Walker exponent 0 < γ ≤ 1 (γ = 0.5 is SWT)")
    else:
        g = 0.5
    tensile = smax > 0.0
    out = np.zeros_like(sa)
    if method == "swt":
        out[tensile] = np.sqrt(smax[tensile] * sa[tensile])
    else:
        out[tensile] = smax[tensile] ** (1.0 - g) * sa[tensile] ** g
    return out


# ------------------------------------------------------------------------------ life, damage


def cycles_to_failure(sigma_ar: ArrayLike, sigma_f: float, b: float) -> NDArray[np.float64]:
    """Basquin life N = ½ (σ_ar/σ'_f)^(1/b) in cycles; σ_ar ≤ 0 gives N = ∞.

    An amplitude so small that N exceeds the floating-point range (e.g. the rounding-level
    normal stress of a plane at 90° to a purely axial stress) also gives N = ∞.
    """
    sf, bb = _material(sigma_f, b)
    s = np.atleast_1d(np.asarray(sigma_ar, dtype=float))
    if not np.all(np.isfinite(s)):
        raise InputError("sigma_ar", sigma_ar, "finite equivalent amplitudes in Pa")
    life = np.full(s.shape, np.inf)
    pos = s > 0.0
    with np.errstate(over="ignore"):
        life[pos] = 0.5 * (s[pos] / sf) ** (1.0 / bb)
    return life


def damage_of_cycles(
    cycles: Cycles,
    sigma_f: float,
    b: float,
    method: str = "swt",
    gamma: float | None = None,
    sigma_u: float | None = None,
) -> float:
    """Palmgren–Miner damage Σ nᵢ/Nᵢ of counted cycles."""
    sf, bb = _material(sigma_f, b)
    sar = equivalent_amplitude(cycles.amplitude, cycles.mean, method, gamma, sigma_u)
    life = cycles_to_failure(sar, sf, bb)
    return float(np.sum(cycles.count / life))


def damage(
    stress: ArrayLike,
    sigma_f: float,
    b: float,
    method: str = "swt",
    gamma: float | None = None,
    sigma_u: float | None = None,
) -> float:
    """Palmgren–Miner damage D = Σ nᵢ/Nᵢ of a stress history (Pa), rainflow counted.

    The material is checked before the history is counted, so a missing constant is reported
    even for a history without cycles.
    """
    sf, bb = _material(sigma_f, b)
    return damage_of_cycles(count_cycles(stress), sf, bb, method, gamma, sigma_u)


def damage_rate(
    stress: ArrayLike,
    duration_s: float,
    sigma_f: float,
    b: float,
    method: str = "swt",
    gamma: float | None = None,
    sigma_u: float | None = None,
) -> float:
    """Mean damage per second of a transient record lasting ``duration_s``: D / duration."""
    t = _positive("duration_s", duration_s, "a record duration > 0 s")
    return damage(stress, sigma_f, b, method, gamma, sigma_u) / t


def damage_rate_periodic(
    stress_one_period: ArrayLike,
    f_Hz: float,
    sigma_f: float,
    b: float,
    method: str = "swt",
    gamma: float | None = None,
    sigma_u: float | None = None,
) -> float:
    """Damage per second of steady shimmy: f · Σ nᵢ/Nᵢ over the cycles of one period.

    ``stress_one_period`` samples one period (the end point may be included or not); it is
    counted as a closed history that starts and ends at its maximum.
    """
    f = _positive("f_Hz", f_Hz, "a shimmy frequency > 0 Hz")
    sf, bb = _material(sigma_f, b)
    cycles = count_cycles(_closed_period(stress_one_period))
    return f * damage_of_cycles(cycles, sf, bb, method, gamma, sigma_u)


def damage_rate_harmonic(
    amplitude: float,
    mean: float,
    f_Hz: float,
    sigma_f: float,
    b: float,
    method: str = "swt",
    gamma: float | None = None,
    sigma_u: float | None = None,
) -> float:
    """Damage per second f/N of one cycle of amplitude σ_a and mean σ_m per period, no counting."""
    f = _positive("f_Hz", f_Hz, "a shimmy frequency > 0 Hz")
    sf, bb = _material(sigma_f, b)
    sa = _finite("amplitude", amplitude, "a finite stress amplitude σ_a ≥ 0 Pa")
    sm = _finite("mean", mean, "a finite mean stress σ_m in Pa")
    sar = equivalent_amplitude(sa, sm, method, gamma, sigma_u)
    return f / float(cycles_to_failure(sar, sf, bb)[0])


def time_to_failure_s(rate: float, scatter: float = 3.0) -> float:
    """Safe life 1/(rate · scatter) in s for a damage rate in 1/s; rate 0 gives ∞.

    ``scatter`` is the life scatter factor (in [1, 20]; 1 gives the mean life), default 3.
    """
    r = _finite("rate", rate, "a damage rate ≥ 0 per second")
    if r < 0.0:
        raise InputError("rate", rate, "a damage rate ≥ 0 per second")
    k = check_scatter(scatter)
    if r == 0.0:
        return math.inf
    return 1.0 / (r * k)
