"""Work limits: the most computation and memory one input may ask for.

Every count, duration and resolution a user gives is checked against these limits before
anything is allocated or computed.  A refusal is one line naming the value, the allowed range
and the limit, e.g. ``V = '1:250:999999999': number of points 999999999 must be an integer in
[2, 1000000] (work limit)``.

The figures come from what a two-core machine does in reasonable time and memory, measured on
the Table 1 gear:

* a stability map of 1000 × 1000 points takes about 15 s and 1.6 GB;
* a stress map costs about 0.08 s per grid point (two simulations of 10–15 s);
* a simulation of 200 s takes 0.08 s; 2 million output samples of the 5-state model with its
  8 outputs take about 200 MB;
* a scenario of 200 s (2e5 samples, mode amplitudes and rainflow counts of every sample on
  16 fibre angles × 36 planes) takes 12 s and 640 MB;
* one-parameter continuation at 200 collocation intervals takes about twice as long as at the
  default 40.

The limits are constants of this module; the Python API refuses the same inputs as the
command line.
"""

from __future__ import annotations

import numbers
from typing import Any

from shimmylab.errors import InputError

__all__ = [
    "MAX_MAP_POINTS",
    "MAX_NTST",
    "MAX_RANGE_POINTS",
    "MAX_SAMPLES",
    "MAX_SCENARIO_SAMPLES",
    "MAX_SIMULATED_TIME_S",
    "MAX_STEPS",
    "MAX_STRESS_MAP_POINTS",
    "MAX_WORKERS",
    "check_count",
    "check_grid",
]

MAX_RANGE_POINTS = 1_000_000
"""Points of one ``start:stop:num`` range."""

MAX_MAP_POINTS = 1_000_000
"""Points of a stability map (V × Fz): about 15 s and 1.6 GB."""

MAX_STRESS_MAP_POINTS = 40_000
"""Points of a stress map (V × Fz): about an hour on one core (0.08 s per point)."""

MAX_SIMULATED_TIME_S = 3600.0
"""Simulated time of one simulation or scenario, s: an hour of rolling, longer than any
take-off, landing or taxi."""

MAX_SAMPLES = 2_000_000
"""Output samples of one simulation (about 200 MB with the outputs)."""

MAX_SCENARIO_SAMPLES = 500_000
"""Output samples of one scenario (about 30 s and 1.6 GB: eigenvectors and rainflow counts
of every sample)."""

MAX_STEPS = 100_000_000
"""Integrator steps of one simulation (about a minute)."""

MAX_NTST = 1000
"""Collocation mesh intervals of a periodic orbit (25 times the default 40)."""

MAX_WORKERS = 256
"""Worker processes of one command."""


def check_count(name: str, value: Any, low: int, high: int, what: str = "") -> int:
    """An integer count in ``[low, high]``, else InputError naming both bounds.

    ``what`` says what the count is, for the message (``"points"``, ``"intervals"``);
    ``high`` is a work limit.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise InputError(name, value, f"an integer in [{low}, {high}]")
    number = int(value)
    if number < low:
        raise InputError(name, number, f"an integer in [{low}, {high}]")
    if number > high:
        limit = f"at most {high} {what}".rstrip()
        raise InputError(name, number, f"an integer in [{low}, {high}] ({limit}: work limit)")
    return number


def check_grid(counts: dict[str, int], high: int, note: str = "") -> int:
    """The product of the axis counts of a grid, at most ``high`` (a work limit).

    Raises InputError naming each axis and the limit, e.g. ``V × Fz = 2000 × 2000 =
    4000000 points: at most 1000000 points (work limit: about 15 s and 1.6 GB)``.
    """
    total = 1
    for count in counts.values():
        total *= int(count)
    if total > high:
        axes = " × ".join(counts)
        sizes = " × ".join(str(int(c)) for c in counts.values())
        from shimmylab.units import DisplayValue

        detail = f": {note}" if note else ""
        raise InputError(axes, DisplayValue(f"{sizes} = {total} points"),
                         f"at most {high} points (work limit{detail})")
    return total
