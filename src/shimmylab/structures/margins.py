"""Margins of safety of a strut station at limit load.

MS_y = σ_y / σ_vm − 1 against yield at limit load, and MS_u = σ_u / (1.5 σ_vm) − 1 against
ultimate at 1.5 × limit load, with σ_vm the largest von Mises stress over the fibre angles
at limit load, Kt applied (static convention of :mod:`shimmylab.structures.sections`).
Stresses are taken linear in the loads, so 1.5 × limit load gives 1.5 σ_vm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from shimmylab.errors import InputError
from shimmylab.structures.sections import TubeSection, stresses
from shimmylab.units import DisplayValue, format_number

__all__ = ["KEYS", "LIMIT_LOAD_MAX", "ULTIMATE_FACTOR", "Margins", "check_limit_loads",
           "margins"]

KEYS = ("N_axial", "M_x", "M_t")
ULTIMATE_FACTOR = 1.5

WARNING = ("shimmy peak exceeds the limit load for {names}: the strut is outside its "
           "design envelope and fatigue figures are meaningless beyond limit load")


@dataclass(frozen=True)
class Margins:
    """Margins of safety of a station.

    Attributes
    ----------
    section
        The station.
    sigma_vm_limit_Pa
        Largest von Mises stress at limit load (Kt applied), Pa.
    theta_crit
        Fibre angle where it occurs, rad.
    MS_yield, MS_ultimate
        σ_y / σ_vm − 1 and σ_u / (1.5 σ_vm) − 1 (positive: the station holds).
    exceeds_limit
        Per load component: whether |shimmy peak| > |limit load|.
    warning
        Text when any component exceeds its limit load, else ``""``.
    """

    section: TubeSection
    sigma_vm_limit_Pa: float
    theta_crit: float
    MS_yield: float
    MS_ultimate: float
    exceeds_limit: dict[str, bool] = field(default_factory=dict)
    warning: str = ""


LIMIT_LOAD_MAX = {"N_axial": 1e8, "M_x": 1e9, "M_t": 1e9}
"""Largest limit load of each component, SI (N, N m)."""

_LIMIT_REASON = ("a limit load is the magnitude the station must carry, so > 0; 1e8 N and "
                 "1e9 N m are ten times the largest gear force, 10 MN, and its moment at "
                 "10 m")


def check_limit_loads(limit_loads: Any) -> dict[str, float]:
    """The three limit loads, each > 0 and at most :data:`LIMIT_LOAD_MAX` (SI).

    A zero limit load would give infinite margins and a negative one was taken as its
    magnitude; both are refused.  Raises InputError naming the component.
    """
    loads = _loads("limit_loads", limit_loads)
    for key, value in loads.items():
        high = LIMIT_LOAD_MAX[key]
        unit = "N" if key == "N_axial" else "N m"
        if not 0.0 < value <= high:
            raise InputError(f"limit load {key}", DisplayValue(f"{format_number(value)} {unit}"),
                             f"must be in (0, {format_number(high)}] {unit} ({_LIMIT_REASON})")
    return loads


def _loads(name: str, value: Any) -> dict[str, float]:
    if not isinstance(value, dict):
        raise InputError(name, value, f"must be a dict with keys {', '.join(KEYS)} (SI)")
    unknown = set(value) - set(KEYS)
    if unknown:
        key = sorted(unknown)[0]
        raise InputError(f"{name}[{key!r}]", value[key],
                         f"unknown load component; allowed: {', '.join(KEYS)}")
    out = {}
    for key in KEYS:
        if key not in value:
            raise InputError(f"{name}[{key!r}]", None, "is required (SI: N or N m)")
        raw = value[key]
        if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
            raise InputError(f"{name}[{key!r}]", raw, "must be a finite number (SI)")
        out[key] = float(raw)
    return out


def margins(section: TubeSection, limit_loads: dict[str, float],
            shimmy_peaks: dict[str, float], n_angles: int = 72) -> Margins:
    """Margins of safety against yield and ultimate, and a check of the shimmy peaks.

    Parameters
    ----------
    section
        The station.
    limit_loads
        ``{'N_axial': N, 'M_x': N m, 'M_t': N m}``: the limit loads, SI magnitudes > 0
        (:func:`check_limit_loads`).
    shimmy_peaks
        The same keys: the peaks (max |·|) of the shimmy loads, e.g.
        :meth:`~shimmylab.structures.loads.InternalLoads.peaks`.
    n_angles
        Fibre angles searched for the worst point.
    """
    if not isinstance(section, TubeSection):
        raise InputError("section", section, "must be a TubeSection")
    lim = check_limit_loads(limit_loads)
    peaks = _loads("shimmy_peaks", shimmy_peaks)
    res = stresses(section, lim["N_axial"], lim["M_x"], lim["M_t"], n_angles, kind="static")
    svm = res.von_mises_max
    mat = section.material
    ms_y = mat.sigma_y_Pa / svm - 1 if svm > 0 else math.inf
    ms_u = mat.sigma_u_Pa / (ULTIMATE_FACTOR * svm) - 1 if svm > 0 else math.inf
    exceeds = {k: abs(peaks[k]) > abs(lim[k]) for k in KEYS}
    over = [k for k in KEYS if exceeds[k]]
    warning = WARNING.format(names=", ".join(over)) if over else ""
    return Margins(section, svm, res.theta_crit, ms_y, ms_u, exceeds, warning)
