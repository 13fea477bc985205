"""What a long simulation settles into, and the name of a settled shimmy.

A motion is integrated in chunks until it has decayed to straight rolling or its last
window is classified as settled by :func:`~shimmylab.analyses.simulation.summarize`; a
shimmy is named by the frequencies of the map's stable orbits, by energy share or as the
summary names it (:func:`shimmy_name`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from shimmylab.analyses.simulation import STRAIGHT_ROLLING, UNSETTLED
from shimmylab.errors import InputError
from shimmylab.model.params import Gear

if TYPE_CHECKING:
    from shimmylab.model.base import Model


NAMINGS = ("map", "energy", "summary")
"""How :func:`check_by_simulation` names a settled shimmy (see :func:`shimmy_name`)."""


@dataclass(frozen=True)
class Settled:
    """What one simulation settled into.

    Attributes
    ----------
    motion
        The label :func:`summarize` gives the last window (``"straight rolling"``,
        ``"<mode> shimmy"``, ``"quasiperiodic or not settled"``).
    frequency_Hz
        Dominant frequency of the leading coordinate in that window, Hz (0 if at rest).
    energy_share
        Share of each oscillatory group in the strain and kinetic energy of the window,
        Σ w_i var(x_i) over the group's states.
    t_s
        Simulated time, s.
    """

    motion: str
    frequency_Hz: float
    energy_share: dict[str, float]
    t_s: float


def shimmy_name(run: Settled, naming: str = "map",
                frequencies: Mapping[str, Sequence[float]] | None = None) -> str:
    """The label of a settled motion; a shimmy is named by ``naming``:

    ``"map"``
        the mode whose stable orbits on the map's rows have frequencies nearest the
        simulated one (distance of log f to each mode's range ``frequencies``, Hz): the
        simulated orbit is named after the branch family it belongs to.  On the Thota model
        the stable torsional orbits lie at 10.2–13.4 Hz and the lateral ones at
        15.85–16.04 Hz over the whole window.  Without ``frequencies`` as ``"summary"``.
    ``"energy"``
        the oscillatory group with the larger share of the energy.  Lateral shimmy at low
        speed (below about 5 m/s, above 300 kN) carries up to 70 % torsional energy, so this
        names it torsional.
    ``"summary"``
        as :func:`summarize` (the mode whose linear eigenfrequency is nearest, the modes
        named at that point by energy share).  Above about 500 kN the two modes' shares
        are nearly equal and that naming swaps them (at 650 kN its "torsional" mode is at
        16.3 Hz, its "lateral" at 15.0 Hz), so this swaps the names of the large torsional
        orbit (10.9 Hz) and of lateral shimmy (16.0 Hz) there.  Names that follow the modes
        (:func:`~shimmylab.analyses.stability.tracked_modes`) do not cure it: around the
        exceptional points (5–30 m/s, 494–556 kN) the lateral mode is the lower-frequency
        one by up to 2.3 Hz, while the orbits keep to their families' frequencies.
    """
    if naming not in NAMINGS:
        raise InputError("naming", naming, f"one of {', '.join(NAMINGS)}")
    if not run.motion.endswith(" shimmy"):
        return run.motion
    if naming == "energy" and run.energy_share:
        return f"{max(run.energy_share, key=lambda g: run.energy_share[g])} shimmy"
    if naming == "map" and frequencies and run.frequency_Hz > 0:
        f = np.log(run.frequency_Hz)

        def gap(mode: str) -> float:
            lo, hi = (np.log(x) for x in frequencies[mode])
            return float(max(lo - f, f - hi, 0.0))

        return f"{min(frequencies, key=gap)} shimmy"
    return run.motion


def settled_motion(
    model: Model,
    gear: Gear,
    V: float,
    Fz: float,
    x0: Mapping[str, float] | np.ndarray,
    *,
    t_end: float = 60.0,
    t_max: float = 180.0,
    window_s: float = 20.0,
    chunk_s: float = 10.0,
    rtol: float = 1e-6,
    dt_out: float = 5e-3,
    decay: float = 1e-6,
) -> Settled:
    """What a simulation from ``x0`` settles into.

    The motion is integrated in chunks of ``chunk_s``.  It is straight rolling as soon as
    its energy-like size sqrt(Σ w_i x_i²) has fallen below ``decay`` times its largest value
    (where straight rolling is linearly stable).  From ``t_end`` on, the last ``window_s``
    seconds are classified by :func:`summarize` after each chunk; the first settled answer
    is taken, and at ``t_max`` whatever the last window shows (possibly quasiperiodic or
    not settled).

    Parameters
    ----------
    model, gear
        The model and gear.
    V, Fz
        Operating point, m/s and N.
    x0
        Initial state: state name → displacement from straight rolling (the other states
        at straight rolling, :meth:`~shimmylab.model.base.Model.straight_rolling`) or a full
        state array, SI.
    t_end, t_max, window_s, chunk_s, dt_out
        Times, s.
    rtol
        Relative tolerance of the integrator; 1e-6 gives the same outcomes as 1e-8 at a
        dozen test points in the window (two-thirds of the cost).
    decay
        Relative size at which a decaying motion is straight rolling.
    """
    from shimmylab.analyses.simulation import initial_state, simulate
    from shimmylab.analyses.stability import modes

    for name, value in (("t_end", t_end), ("t_max", t_max), ("window_s", window_s),
                        ("chunk_s", chunk_s)):
        if not (np.isfinite(value) and value > 0):
            raise InputError(name, value, "a time > 0 s")
    if not (window_s <= t_end <= t_max):
        raise InputError("t_end", t_end, f"window_s ({window_s} s) <= t_end <= t_max "
                         f"({t_max} s)")
    p = model.param_vector(gear, V, Fz)
    x_eq = model.straight_rolling(p)
    x = initial_state(model, dict(x0) if isinstance(x0, Mapping) else x0)
    if isinstance(x0, Mapping):
        x = x + x_eq
        model.check_state(x, "x0")
    w = model.energy_weights(p)
    lin_stable = bool(modes(model, p).stable)
    keep = int(round(window_s / dt_out)) + 1
    t_win = np.zeros(0)
    x_win = np.zeros((0, model.n_states))
    t0 = 0.0
    peak = float(np.sqrt(np.sum(w * (x - x_eq) ** 2)))
    while t0 < t_max - 1e-9:
        seg = simulate(V, Fz, gear=gear, model=model, x0=x, t_end=min(chunk_s, t_max - t0),
                       dt_out=dt_out, rtol=rtol)
        first = 1 if t_win.size else 0
        t_win = np.concatenate([t_win, seg.t[first:] + t0])[-keep:]
        x_win = np.concatenate([x_win, seg.x[first:]])[-keep:]
        t0 += float(seg.t[-1])
        x = seg.x[-1]
        size = np.sqrt(np.sum(w * (seg.x - x_eq) ** 2, axis=1))
        peak = max(peak, float(size.max()))
        if not seg.success:
            break
        if lin_stable and size[-1] <= decay * peak:
            return Settled(STRAIGHT_ROLLING, 0.0, {}, t0)
        if t0 >= t_end - 1e-9:
            run = _window(model, gear, V, Fz, p, t_win, x_win, t0)
            if run.motion != UNSETTLED:
                return run
    if t_win.size < 16:
        return Settled(UNSETTLED, 0.0, {}, t0)
    return _window(model, gear, V, Fz, p, t_win, x_win, t0)


def _window(model: Model, gear: Gear, V: float, Fz: float, p: np.ndarray, t: np.ndarray,
            x: np.ndarray, t0: float) -> Settled:
    from shimmylab.analyses.simulation import summarize
    from shimmylab.results import Trajectory

    s = summarize(Trajectory(model=model, gear=gear, V=V, Fz=Fz, p=p, t=t, x=x),
                  settle_fraction=1.0)
    w = model.energy_weights(p)
    energy = {g: float(np.sum(w[list(idx)] * np.var(x[:, list(idx)], axis=0)))
              for g, idx in model.groups.items() if g in model.oscillatory_groups}
    total = sum(energy.values())
    share = {g: e / total for g, e in energy.items()} if total > 0 else {}
    lead = max(share, key=lambda g: share[g]) if share else None
    f = s.frequency_Hz[model.states[model.groups[lead][0]].name] if lead else 0.0
    return Settled(s.motion, float(f), share, t0)

