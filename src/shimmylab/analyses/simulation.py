"""Time simulation at a fixed operating point, and what the motion settles into.

:func:`simulate` integrates a model with the compiled DOP853 integrator (its kernel and
loop are generated once and cached on disk).  :func:`summarize` measures the settled part of
a trajectory — dominant frequency of each coordinate, amplitudes — and classifies it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from shimmylab.errors import InputError
from shimmylab.model.params import OPERATING_SPECS, Gear, preset

if TYPE_CHECKING:
    from shimmylab.model.base import Model
    from shimmylab.results import Trajectory

DEFAULT_X0 = {"psi": 0.01}
"""Default initial state: ψ = 0.01 rad (0.57°), all other states zero."""

STRAIGHT_ROLLING = "straight rolling"
UNSETTLED = "quasiperiodic or not settled"


def default_model() -> Model:
    """The paper's 5-state model."""
    from shimmylab.model.thota2009 import Thota2009

    return Thota2009()


def initial_state(model: Model, x0: dict[str, float] | np.ndarray | None) -> np.ndarray:
    """A full initial state from a mapping of state names (others zero) or an array."""
    if x0 is None:
        x0 = {k: v for k, v in DEFAULT_X0.items() if k in model.state_names}
    if isinstance(x0, dict):
        out = np.zeros(model.n_states)
        for name, value in x0.items():
            if name not in model.state_names:
                raise InputError("x0", name, f"a state of model {model.name!r}: "
                                 f"{', '.join(model.state_names)}")
            v = float(value)
            if not np.isfinite(v):
                raise InputError(f"x0.{name}", value, "a finite number")
            out[model.index(name)] = v
        return out
    arr = np.asarray(x0, dtype=float)
    if arr.shape != (model.n_states,) or not np.all(np.isfinite(arr)):
        raise InputError("x0", x0, f"{model.n_states} finite numbers")
    return arr


def simulate(
    V: float,
    Fz: float,
    *,
    gear: Gear | None = None,
    model: Model | None = None,
    x0: dict[str, float] | np.ndarray | None = None,
    t_end: float = 20.0,
    dt_out: float = 1e-3,
    rtol: float = 1e-8,
    atol: float | np.ndarray | None = None,
    max_steps: int = 10_000_000,
) -> Trajectory:
    """Simulate the gear at a fixed operating point.

    Parameters
    ----------
    V
        Forward velocity, m/s (> 0).
    Fz
        Vertical force, N (>= 0).
    gear
        Gear parameters; default the ``thota2009`` preset (Table 1).
    model
        The model; default :class:`~shimmylab.model.thota2009.Thota2009`.
    x0
        Initial state: a mapping ``{state name: value}`` in SI (missing states are zero), or
        a full array; default ψ = 0.01 rad.
    t_end
        Simulated time, s (> 0).
    dt_out
        Output interval, s (values between integrator steps from the order-7 dense output).
    rtol, atol
        Relative tolerance in [1e-13, 1e-1]; absolute tolerance (scalar or per state, SI),
        default 1e-12.

    Returns
    -------
    Trajectory
        Times, states, derived outputs and integrator statistics.
    """
    from shimmylab.numerics.integrate import build_solver, integrate
    from shimmylab.results import Trajectory

    model = model or default_model()
    gear = gear or preset("thota2009")
    V = OPERATING_SPECS["V"].check(V)
    Fz = OPERATING_SPECS["Fz"].check(Fz)
    for name, value, low in (("t_end", t_end, 0.0), ("dt_out", dt_out, 0.0)):
        if not (np.isfinite(value) and value > low):
            raise InputError(name, value, "must be a finite time > 0 s")
    if dt_out > t_end:
        raise InputError("dt_out", dt_out, f"must not exceed t_end = {t_end} s")
    x_init = initial_state(model, x0)
    p = model.param_vector(gear, V, Fz)
    compiled = model.compiled()
    # the kernel reads the parameters and their hoisted combinations from one vector
    solver = build_solver(compiled.kernel_module, "rhs_fast_k")
    n_out = int(round(t_end / dt_out)) + 1
    t_eval = np.linspace(0.0, t_end, n_out)
    res = integrate(solver, x_init, compiled.module.rhs_extend(p), (0.0, t_end),
                    t_eval=t_eval, rtol=rtol, atol=atol, max_steps=max_steps)
    n_ok = int(np.searchsorted(t_eval, res.t_reached, side="right")) if not res.success \
        else n_out
    return Trajectory(model=model, gear=gear, V=V, Fz=Fz, p=p, t=res.t[:n_ok], x=res.y[:n_ok],
                      status=res.status.name.lower(), message=res.message, nfev=res.nfev,
                      n_accept=res.n_accept, n_reject=res.n_reject, rtol=rtol)


# --------------------------------------------------------------------------- summary
@dataclass(frozen=True)
class Summary:
    """What the settled part of a trajectory does.

    Attributes
    ----------
    motion
        ``"straight rolling"`` (decays), ``"<mode> shimmy"`` (a periodic oscillation at the
        frequency of that mode, e.g. ``"torsional shimmy"``), or ``"quasiperiodic or not
        settled"``.
    frequency_Hz
        Dominant frequency of each state in the settled window, Hz (0 if it does not move).
    amplitude
        Half the peak-to-peak range of each state and output in the settled window (SI).
    envelope_change
        Relative change of the amplitude of the leading coordinate between the first and
        the last quarter of the settled window (0 for a settled oscillation).
    mode_frequencies_Hz
        Linear eigenfrequency of each oscillatory mode of straight rolling, Hz.
    window_s
        The settled window ``(t_start, t_end)``, s.
    """

    motion: str
    frequency_Hz: dict[str, float]
    amplitude: dict[str, float]
    envelope_change: float
    mode_frequencies_Hz: dict[str, float]
    window_s: tuple[float, float]
    notes: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, object]:
        return {"motion": self.motion,
                "frequency_Hz": self.frequency_Hz,
                "amplitude_SI": self.amplitude,
                "envelope_change": self.envelope_change,
                "mode_frequencies_Hz": self.mode_frequencies_Hz,
                "window_s": list(self.window_s),
                "notes": self.notes}


def dominant_frequency(t: np.ndarray, y: np.ndarray) -> float:
    """Frequency (Hz) of the largest peak of the Hann-windowed spectrum of ``y(t)``.

    The peak is refined by parabolic interpolation of the log magnitude; uniform ``t``.
    """
    y = np.asarray(y, float) - np.mean(y)
    if y.size < 8 or not np.any(y):
        return 0.0
    dt = t[1] - t[0]
    spec = np.abs(np.fft.rfft(y * np.hanning(y.size)))
    k = int(np.argmax(spec[1:])) + 1
    if 1 <= k < spec.size - 1 and np.all(spec[k - 1:k + 2] > 0):
        a, b, c = np.log(spec[k - 1:k + 2])
        k = k + 0.5 * (a - c) / (a - 2 * b + c)
    return float(k / (y.size * dt))


def _amplitude(y: np.ndarray) -> float:
    return float(0.5 * (np.max(y) - np.min(y))) if y.size else 0.0


def summarize(traj: Trajectory, settle_fraction: float = 0.5,
              decay_threshold: float = 1e-4, settle_tolerance: float = 0.01) -> Summary:
    """Measure and classify the settled part (the last ``settle_fraction``) of a trajectory.

    Classification, on the energy-weighted amplitude of the model's oscillatory coordinates:

    * straight rolling if that amplitude at the end is below ``decay_threshold`` times its
      largest value, or — where straight rolling is linearly stable — it shrinks from each
      eighth of the window to the next (by more than ``settle_tolerance`` overall);
    * ``<mode> shimmy`` if the envelope is constant to ``settle_tolerance`` and one frequency
      dominates: the mode whose linear eigenfrequency lies nearest the oscillation frequency
      (the paper's criterion: torsional shimmy oscillates at the torsional-mode frequency,
      lateral shimmy at the lateral-mode frequency, whatever the amplitudes);
    * otherwise quasiperiodic or not settled (growing, beating, or two frequencies).
    """
    from shimmylab.analyses.stability import modes

    model = traj.model
    t = traj.t
    if t.size < 16:
        raise InputError("t_end", float(t[-1] - t[0]) if t.size else 0.0,
                         "too short to summarise: need at least 16 output samples")
    start = int(t.size * (1 - settle_fraction))
    win = slice(start, None)
    tw = t[win]
    freq = {s.name: dominant_frequency(tw, traj.x[win, i]) for i, s in enumerate(model.states)}
    amp = {s.name: _amplitude(traj.x[win, i]) for i, s in enumerate(model.states)}
    amp.update({q: _amplitude(v[win]) for q, v in traj.outputs.items()})

    # energy-like size of the motion over time: sqrt(Σ w_i x_i²)
    weights = model.energy_weights(traj.p)
    size = np.sqrt(np.sum(weights * traj.x ** 2, axis=-1))
    env = np.array([q.max() for q in np.array_split(size[win], 8)])
    change = float((env[-1] - env[0]) / env[0]) if env[0] > 0 else 0.0
    spread = float((env.max() - env.min()) / env.max()) if env.max() > 0 else 0.0
    lin = modes(model, traj.p)
    names = list(lin.names)
    mode_f = {g: float(lin.frequency_Hz[names.index(g)])
              for g in model.oscillatory_groups if g in names}
    notes: list[str] = []
    if traj.status != "success":
        notes.append(f"integration stopped early: {traj.message}")
    lead = max(model.oscillatory_groups,
               key=lambda g: amp[model.states[model.groups[g][0]].name]
               * np.sqrt(weights[model.groups[g][0]]))
    lead_state = model.groups[lead][0]
    peak = float(size.max()) if size.size else 0.0
    shrinking = bool(np.all(np.diff(env) < 0)) and change < -settle_tolerance
    if peak == 0.0 or env[-1] <= decay_threshold * peak or (shrinking and bool(lin.stable)):
        motion = STRAIGHT_ROLLING
        if peak > 0 and env[-1] > decay_threshold * peak:
            notes.append(f"still decaying at the end (envelope {change:+.1%} over the window)")
    elif spread <= settle_tolerance and _single_frequency(tw, traj.x[win, lead_state]):
        f0 = freq[model.states[lead_state].name]
        mode = (min(mode_f, key=lambda g: abs(np.log(f0 / mode_f[g])))
                if mode_f and f0 > 0 else lead)
        motion = f"{mode} shimmy"
    else:
        motion = UNSETTLED
    return Summary(motion, freq, amp, change, mode_f, (float(tw[0]), float(tw[-1])), notes)


def _single_frequency(t: np.ndarray, y: np.ndarray, ratio: float = 0.05) -> bool:
    """True if every spectral peak above ``ratio`` of the largest is a harmonic of it."""
    y = y - y.mean()
    spec = np.abs(np.fft.rfft(y * np.hanning(y.size)))
    if spec.size < 8 or not np.any(spec[1:]):
        return True
    k0 = int(np.argmax(spec[1:])) + 1
    inner = spec[1:-1]
    peaks = np.nonzero((inner > spec[:-2]) & (inner >= spec[2:]) & (inner > ratio * spec[k0]))[0]
    for k in peaks + 1:
        harmonic = round(k / k0)
        if harmonic == 0 or abs(k - harmonic * k0) > 3 + 0.01 * k:
            return False
    return True
