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
from shimmylab.model.params import OPERATING_SPECS, Gear, default_gear
from shimmylab.units import DisplayValue

if TYPE_CHECKING:
    from shimmylab.model.base import Model
    from shimmylab.results import Trajectory

DISTURBANCE = 0.01
"""Default disturbance: the model's leading oscillatory coordinate (the first state of its
first oscillatory group, e.g. ψ of the 2009 model) displaced by 0.01 (its unit; 0.57° for an
angle) from straight rolling, every other state at straight rolling."""

STRAIGHT_ROLLING = "straight rolling"
UNSETTLED = "quasiperiodic or not settled"


def default_model() -> Model:
    """The paper's 5-state model."""
    from shimmylab.model.thota2009 import Thota2009

    return Thota2009()


def leading_state(model: Model, group: str | None = None) -> int:
    """Index of the leading coordinate (first state) of ``group``, default of the model's
    first oscillatory group (its first state if it has none)."""
    if group is None:
        groups = model.oscillatory_groups
        return model.groups[groups[0]][0] if groups else 0
    return model.groups[group][0]


def equilibrium(model: Model, p: np.ndarray) -> np.ndarray:
    """Straight rolling x*(p) (:meth:`~shimmylab.model.base.Model.straight_rolling`); a
    point where the model's Newton iteration fails is one line naming the model."""
    try:
        return model.straight_rolling(np.asarray(p, dtype=float))
    except RuntimeError as err:
        raise InputError("parameters", DisplayValue(f"model {model.name}"),
                         f"a gear and operating point with a straight-rolling equilibrium "
                         f"({err})") from None


def initial_state(model: Model, x0: dict[str, float] | np.ndarray | None,
                  p: np.ndarray | None = None, *, disturbance: float = DISTURBANCE
                  ) -> np.ndarray:
    """A full initial state.

    Parameters
    ----------
    model
        The model.
    x0
        ``{state name: value}`` (SI; the states not named are at straight rolling), a full
        array, or None: straight rolling with the leading oscillatory coordinate displaced
        by ``disturbance`` (:func:`leading_state`).
    p
        Parameter vector (n_params,) at which straight rolling x*(p) is taken; without it
        x* = 0.
    """
    if isinstance(x0, dict) or x0 is None:
        base = (np.zeros(model.n_states) if p is None else
                np.array(equilibrium(model, p), dtype=float).reshape(model.n_states))
        if x0 is None:
            base[leading_state(model)] += disturbance
            model.check_state(base, "x0")
            return base
    if isinstance(x0, dict):
        out = base
        for name, value in x0.items():
            if name not in model.state_names:
                raise InputError("x0", name, f"a state of model {model.name!r}: "
                                 f"{', '.join(model.state_names)}")
            v = float(value)
            if not np.isfinite(v):
                raise InputError(f"x0.{name}", value, "a finite number")
            out[model.index(name)] = v
        model.check_state(out, "x0")
        return out
    arr = np.asarray(x0, dtype=float)
    if arr.shape != (model.n_states,) or not np.all(np.isfinite(arr)):
        raise InputError("x0", x0, f"{model.n_states} finite numbers")
    model.check_state(arr, "x0")
    return arr


def check_times(t_end: float, dt_out: float, max_samples: int, *, t_start: float = 0.0,
                t_name: str = "t_end", dt_name: str = "dt_out") -> int:
    """Validate a simulated time span and output interval; the number of output samples.

    The span ``t_end - t_start`` must be in (0, :data:`~shimmylab.limits.MAX_SIMULATED_TIME_S`],
    ``dt_out`` in [1e-6 s, span] and ``span / dt_out + 1`` at most ``max_samples`` (work
    limits, checked before anything is allocated).
    """
    from shimmylab.limits import MAX_SIMULATED_TIME_S

    for name, value in ((t_name, t_end), (dt_name, dt_out)):
        if isinstance(value, bool) or not isinstance(value, int | float | np.floating) \
                or not np.isfinite(value):
            raise InputError(name, value, "must be a finite time in s")
    span = float(t_end) - float(t_start)
    after = f" after the start at {t_start:g} s" if t_start else ""
    if not 0 < span <= MAX_SIMULATED_TIME_S:
        raise InputError(t_name, float(t_end), f"a simulated time in (0, "
                         f"{MAX_SIMULATED_TIME_S:g}] s{after} (at most an hour of rolling: "
                         "work limit)")
    if not _DT_MIN <= dt_out <= span:
        raise InputError(dt_name, float(dt_out), f"an interval in [{_DT_MIN:g} s, {span:g} s] "
                         "(a megahertz sampling is far finer than any gear vibration; at most "
                         f"the simulated time)")
    n_out = int(round(span / dt_out)) + 1
    if n_out > max_samples:
        longest = (max_samples - 1) * dt_out
        raise InputError(t_name, float(t_end), f"{n_out} output samples at {dt_name} = "
                         f"{dt_out:g} s: at most {max_samples} samples (work limit), a "
                         f"simulated time of at most {longest:g} s{after} at that interval")
    return n_out


_DT_MIN = 1e-6
_STABILITY_RADIUS = 6.4  # |hλ| reached by DOP853's stability region (see check_stiffness)


def check_stiffness(model: Model, p: np.ndarray, duration: float, max_steps: int,
                    name: str = "t_end") -> None:
    """Refuse a run the explicit integrator could not finish within ``max_steps`` steps.

    An explicit method is stable only while h |λ| stays inside its stability region; that of
    DOP853 reaches |hλ| = 6.39 on the negative real axis and 5.96 on the imaginary axis (from
    its stability function 1 + z bᵀ(I − zA)⁻¹1), so a run of ``duration`` s needs at least
    |λ|max duration / 6.4 steps, λ the eigenvalues of the Jacobian at straight rolling (for
    ``p`` of shape ``(..., n_params)`` the largest over all).  Checked before the run: a
    stiff corner of the parameter space is refused in one line instead of running into the
    step limit.
    """
    n = model.n_states
    p = np.asarray(p, dtype=float)
    jac = np.asarray(model.compiled().jac(equilibrium(model, p), p), dtype=float)
    if not np.all(np.isfinite(jac)):
        raise InputError("parameters", DisplayValue("non-finite Jacobian"),
                         "a gear and operating point with a finite linearisation")
    lam = np.linalg.eigvals(jac.reshape(-1, n, n))
    fastest = float(np.max(np.abs(lam))) if lam.size else 0.0
    needed = fastest * duration / _STABILITY_RADIUS
    if needed > max_steps:
        raise InputError(name, float(duration), f"the fastest mode here (|λ| = {fastest:.3g} "
                         f"1/s) needs about {needed:.3g} integrator steps: at most "
                         f"{max_steps} steps (work limit); simulate a shorter time")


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
        Gear parameters; default the model's first preset (Table 1 for the 2009 model).
    model
        The model; default :class:`~shimmylab.model.thota2009.Thota2009`.
    x0
        Initial state: a mapping ``{state name: value}`` in SI (missing states at straight
        rolling), or a full array; default straight rolling with the leading oscillatory
        coordinate displaced by 0.01 (:data:`DISTURBANCE`, e.g. ψ = 0.01 rad).
    t_end
        Simulated time, s, in (0, 3600] (:data:`~shimmylab.limits.MAX_SIMULATED_TIME_S`).
    dt_out
        Output interval, s, in [1e-6, t_end] (values between integrator steps from the
        order-7 dense output); at most :data:`~shimmylab.limits.MAX_SAMPLES` samples.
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
    gear = gear or default_gear(model)
    from shimmylab.limits import MAX_SAMPLES, MAX_STEPS, check_count

    V = OPERATING_SPECS["V"].check(V)
    Fz = OPERATING_SPECS["Fz"].check(Fz)
    n_out = check_times(t_end, dt_out, MAX_SAMPLES)
    max_steps = check_count("max_steps", max_steps, 1, MAX_STEPS, "steps")
    p = model.param_vector(gear, V, Fz)
    x_init = initial_state(model, x0, p)
    check_stiffness(model, p, t_end, max_steps)
    compiled = model.compiled()
    # the kernel reads the parameters and their hoisted combinations from one vector
    solver = build_solver(compiled.kernel_module, "rhs_fast_k")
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
        reached = float(t[-1] - t[0]) if t.size else 0.0
        if traj.status != "success":  # the integrator gave up: say why, not "too short"
            raise InputError("simulation", DisplayValue(
                f"V = {traj.V:g} m/s, Fz = {traj.Fz:g} N"),
                f"the integration failed after {reached:g} s of simulated time: "
                f"{traj.message}")
        raise InputError("t_end", reached,
                         "too short to summarise: need at least 16 output samples")
    start = int(t.size * (1 - settle_fraction))
    win = slice(start, None)
    tw = t[win]
    freq = {s.name: dominant_frequency(tw, traj.x[win, i]) for i, s in enumerate(model.states)}
    amp = {s.name: _amplitude(traj.x[win, i]) for i, s in enumerate(model.states)}
    amp.update({q: _amplitude(v[win]) for q, v in traj.outputs.items()})

    # energy-like size of the motion about straight rolling x*: sqrt(Σ w_i (x_i − x*_i)²)
    weights = model.energy_weights(traj.p)
    x_eq = equilibrium(model, traj.p)
    size = np.sqrt(np.sum(weights * (traj.x - x_eq) ** 2, axis=-1))
    env = np.array([q.max() for q in np.array_split(size[win], 8)])
    change = float((env[-1] - env[0]) / env[0]) if env[0] > 0 else 0.0
    spread = float((env.max() - env.min()) / env.max()) if env.max() > 0 else 0.0
    lin = modes(model, traj.p, x_eq)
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
