"""What a sweep computes at each point: a registry of per-point analyses.

Each :class:`PointAnalysis` declares the per-point inputs it takes besides the gear and the
operating point, its options (with units and defaults), and its outputs (name, unit, type,
extra dimensions), and evaluates one point to a dict of those outputs.  A point whose input
is out of range or whose computation fails gets NaN outputs and its reason in ``status``; it
does not stop the sweep.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.model.params import OPERATING_SPECS, Gear, ParamSpec
from shimmylab.units import parse_quantity

if TYPE_CHECKING:
    from shimmylab.model.base import Model

__all__ = ["ANALYSES", "Option", "Output", "PointAnalysis", "basin_outcomes", "basin_states",
           "evaluate_point"]

MAX_HOPF = 6
"""Hopf points kept per point by the ``continuation`` analysis (the ``hopf`` dimension)."""

def basin_outcomes(model: Model) -> dict[str, int]:
    """Outcome codes of the ``basin`` analysis: ``none`` (straight rolling) 0, the shimmy of
    the k-th oscillatory group of the model k (1 torsional, 2 lateral for the 2009 model),
    ``unsettled`` -1."""
    return {"none": 0, **{g: k + 1 for k, g in enumerate(model.oscillatory_groups)},
            "unsettled": -1}


def basin_states(model: Model, options: Mapping[str, Any]) -> list[str]:
    """The two disturbed states of the ``basin`` analysis: ``options["states"]``, default
    the leading coordinates of the model's first two oscillatory groups (ψ and δ of the
    2009 model), or the position and velocity of its only one."""
    if options.get("states"):
        return list(options["states"])
    groups = model.oscillatory_groups
    if len(groups) >= 2:
        return [model.states[model.groups[g][0]].name for g in groups[:2]]
    if groups:
        return [model.states[i].name for i in model.groups[groups[0]][:2]]
    raise InputError("options.states", None, f"two states of model {model.name} to disturb "
                     f"(it has no oscillatory mode): {', '.join(model.state_names)}")


@dataclass(frozen=True)
class Output:
    """One result of a point analysis: ``kind`` is ``"f"`` (float), ``"i"`` (int) or ``"s"``
    (text); ``dims`` are extra dimensions of that size (name, length)."""

    name: str
    unit: str
    description: str
    kind: str = "f"
    dims: tuple[tuple[str, int], ...] = ()

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(n for _, n in self.dims)

    def empty(self, n: int) -> np.ndarray:
        """An array for ``n`` points filled with the missing value (NaN, -1 or "")."""
        shape = (n, *self.shape)
        if self.kind == "f":
            return np.full(shape, np.nan)
        if self.kind == "i":
            return np.full(shape, -1, dtype=np.int64)
        return np.full(shape, "", dtype=object)


@dataclass(frozen=True)
class Option:
    """An analysis option: SI ``unit`` for quantities, or ``kind`` ``"str"``/``"int"``/
    ``"states"`` (a table state name → value) with ``choices`` for text.  A quantity is
    > 0 if ``positive``, and within [``lower``, ``upper``] (SI) for the ``reason`` given."""

    unit: str
    default: Any
    description: str
    kind: str = "quantity"
    choices: tuple[str, ...] = ()
    positive: bool = True
    lower: float = -math.inf
    upper: float = math.inf
    reason: str = ""


@dataclass(frozen=True)
class PointAnalysis:
    """A per-point analysis of a sweep.

    Attributes
    ----------
    name, description
        Key in :data:`ANALYSES` and one line on what it computes.
    needs
        Quantities every point must have (``V``, ``Fz``).
    inputs
        Per-point inputs besides gear and operating parameters (sweepable like them).
    options
        Option name → :class:`Option`.
    outputs
        ``outputs(model, options)`` → the :class:`Output` list.
    run
        ``run(model, gear, values, options)`` → output name → value, for one point.
    """

    name: str
    description: str
    needs: tuple[str, ...]
    inputs: dict[str, ParamSpec]
    options: dict[str, Option]
    outputs: Callable[[Model, Mapping[str, Any]], list[Output]]
    run: Callable[[Model, Gear, Mapping[str, float], Mapping[str, Any]], dict[str, Any]]
    notes: tuple[str, ...] = field(default=())
    consistent: Callable[[dict[str, Any], Model], None] | None = None

    def check_options(self, given: Mapping[str, Any], model: Model) -> dict[str, Any]:
        """Options with defaults filled in and values in SI; one InputError per problem."""
        out: dict[str, Any] = {}
        for key in given:
            if key not in self.options:
                raise InputError(f"options.{key}", given[key], "an option of the "
                                 f"{self.name} analysis: {', '.join(self.options) or 'none'}")
        for key, opt in self.options.items():
            value = given.get(key, opt.default)
            out[key] = _option(f"options.{key}", opt, value, model)
        if self.consistent is not None:
            self.consistent(out, model)
        return out


def _option(name: str, opt: Option, value: Any, model: Model) -> Any:
    if value is None and opt.default is None:
        return None
    if opt.kind == "str":
        if not isinstance(value, str) or (opt.choices and value not in opt.choices):
            raise InputError(name, value, f"one of {', '.join(opt.choices)}")
        return value
    if opt.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InputError(name, value, "an integer >= 1")
        return value
    if opt.kind == "states":
        if not isinstance(value, Mapping):
            raise InputError(name, value, "a table of state values, e.g. { psi = 0.01 }")
        units = {s.name: s.unit for s in model.states}
        states = {}
        for k, v in value.items():
            if k not in units:
                raise InputError(f"{name}.{k}", v, f"a state of {model.name}: "
                                 f"{', '.join(units)}")
            states[k] = parse_quantity(v, units[k], f"{name}.{k}")
        return states
    if opt.kind == "state_pair":
        if (not isinstance(value, list) or len(value) != 2
                or any(v not in model.state_names for v in value) or value[0] == value[1]):
            raise InputError(name, value, f"two different states of {model.name}: "
                             f"{', '.join(model.state_names)}")
        return list(value)
    if opt.kind == "quantities":
        if not isinstance(value, list) or len(value) != 2:
            raise InputError(name, value, "two values")
        numbers = [parse_quantity(v, opt.unit, name) for v in value]
        if opt.positive and not all(v > 0 for v in numbers):
            raise InputError(name, value, "values > 0")
        return numbers
    number = parse_quantity(value, opt.unit, name)
    if opt.positive and not number > 0:
        raise InputError(name, value, "a value > 0")
    if not opt.lower <= number <= opt.upper:
        unit = f" {opt.unit}" if opt.unit else ""
        window = (f"in [{opt.lower:g}, {opt.upper:g}]{unit}" if math.isfinite(opt.lower) else
                  f"at most {opt.upper:g}{unit}") if math.isfinite(opt.upper) else \
            f"at least {opt.lower:g}{unit}"
        raise InputError(name, value, window + (f" ({opt.reason})" if opt.reason else ""))
    return number


def _model(which: Any) -> Model:
    """The model of a sweep: a :class:`~shimmylab.sweep.spec.SweepSpec` (its
    ``model_spec``), a :data:`~shimmylab.model.ModelSpec` or a model name; built once per
    process (:func:`~shimmylab.model.from_spec`)."""
    from shimmylab.model import from_spec

    if hasattr(which, "model_spec"):
        which = which.model_spec if which.model_spec[0] else which.model
    if isinstance(which, str):
        which = (which, ())
    return from_spec(which)


def point_gear(gear: Gear, values: Mapping[str, float], model: Model) -> Gear:
    """The gear with the point's gear parameters applied (validated)."""
    changes = {k: v for k, v in values.items() if k in model.parameters
               and k not in OPERATING_SPECS}
    return gear.replace(**changes) if changes else gear


def evaluate_point(analysis: str, model: Any, gear: Gear, values: Mapping[str, float],
                   options: Mapping[str, Any]) -> tuple[dict[str, Any], str]:
    """Run one point: (outputs, status) with status ``"ok"`` or the one-line reason it failed.

    ``model`` is what :func:`_model` takes: the sweep's :data:`~shimmylab.model.ModelSpec`
    (pass this to worker processes) or a model name."""
    model = _model(model)
    spec = ANALYSES[analysis]
    try:
        for name, value in values.items():
            if name in OPERATING_SPECS:
                OPERATING_SPECS[name].check(value)
            elif name in spec.inputs:
                spec.inputs[name].check(value)
        g = point_gear(gear, values, model)
        return spec.run(model, g, values, options), "ok"
    except InputError as err:
        return {}, str(err)
    except (RuntimeError, ArithmeticError, np.linalg.LinAlgError) as err:
        return {}, f"failed: {type(err).__name__}: {err}".splitlines()[0]


# ------------------------------------------------------------------ stability
def _stability_outputs(model: Model, options: Mapping[str, Any]) -> list[Output]:
    out = [Output("max_real", "1/s", "largest real part of the eigenvalues of straight rolling"),
           Output("stable", "1", "1 if straight rolling is linearly stable, else 0", "i")]
    for g in model.oscillatory_groups:
        out += [Output(f"{g}_growth_rate", "1/s", f"Re λ of the {g} mode"),
                Output(f"{g}_frequency", "Hz", f"damped frequency of the {g} mode"),
                Output(f"{g}_damping_ratio", "1", f"damping ratio of the {g} mode")]
    return out


def _stability(model: Model, gear: Gear, values: Mapping[str, float],
               options: Mapping[str, Any]) -> dict[str, Any]:
    from shimmylab.analyses.stability import modes

    p = model.param_vector(gear, values["V"], values["Fz"])
    m = modes(model, p, model.straight_rolling(p))
    out: dict[str, Any] = {"max_real": float(m.max_real), "stable": int(bool(m.stable))}
    names = list(m.names)
    for g in model.oscillatory_groups:
        if g in names:
            k = names.index(g)
            out[f"{g}_growth_rate"] = float(m.growth_rate[k])
            out[f"{g}_frequency"] = float(m.frequency_Hz[k])
            out[f"{g}_damping_ratio"] = float(m.damping_ratio[k])
    return out


# ------------------------------------------------------------------ simulation summary
MAX_SIM_S = 3600.0
"""Longest simulated time of one point, s."""
_SIM_REASON = ("an hour of rolling at one operating point; a take-off or landing roll lasts "
               "about a minute, and shimmy settles within seconds")
MAX_SAMPLES = 1_000_000
"""Most output samples (t_end / dt_out) of one simulated point."""

_SIM_OPTIONS = {
    "t_end": Option("s", 20.0, "simulated time", upper=MAX_SIM_S, reason=_SIM_REASON),
    "dt_out": Option("s", 2e-3, "output interval"),
    "rtol": Option("", 1e-8, "relative tolerance of the integrator", lower=1e-13, upper=0.1,
                   reason="the range of the integrator: finer is below round-off"),
    "x0": Option("", {}, "initial state, state → value (others at straight rolling; "
                 "default the leading oscillatory coordinate displaced by 0.01)", "states"),
}


def _sim_consistent(options: dict[str, Any], model: Model) -> None:
    t_end, dt_out = options["t_end"], options["dt_out"]
    if dt_out > t_end:
        raise InputError("options.dt_out", dt_out, f"at most t_end = {t_end:g} s")
    if t_end / dt_out > MAX_SAMPLES:
        raise InputError("options.dt_out", dt_out, f"at least t_end / {MAX_SAMPLES} = "
                         f"{t_end / MAX_SAMPLES:g} s (at most {MAX_SAMPLES} output samples per "
                         "point)")


def _summary_outputs(model: Model, options: Mapping[str, Any]) -> list[Output]:
    out = [Output("motion", "", "what the settled motion is (as the simulate command says)",
                  "s"),
           Output("envelope_change", "1", "relative change of the envelope over the window"),
           Output("nfev", "1", "right-hand-side evaluations", "i")]
    for s in model.states:
        out += [Output(f"{s.name}_frequency", "Hz", f"dominant frequency of {s.name}"),
                Output(f"{s.name}_amplitude", s.unit, f"half the peak-to-peak range of "
                       f"{s.name} in the settled window")]
    return out


def _summary(model: Model, gear: Gear, values: Mapping[str, float],
             options: Mapping[str, Any]) -> dict[str, Any]:
    from shimmylab.analyses.simulation import simulate, summarize

    traj = simulate(values["V"], values["Fz"], gear=gear, model=model,
                    x0=dict(options["x0"]) or None,
                    t_end=options["t_end"], dt_out=options["dt_out"], rtol=options["rtol"])
    if not traj.success:
        raise RuntimeError(traj.message)
    s = summarize(traj)
    out: dict[str, Any] = {"motion": s.motion, "envelope_change": s.envelope_change,
                           "nfev": int(traj.nfev)}
    for st in model.states:
        out[f"{st.name}_frequency"] = s.frequency_Hz[st.name]
        out[f"{st.name}_amplitude"] = s.amplitude[st.name]
    return out


# ------------------------------------------------------------------ continuation
_CONT_OPTIONS = {
    "parameter": Option("", "V", "the continued parameter", "str",
                        choices=("V", "Fz")),
    "start": Option("", None, "start of the continued range (SI; default 0.5 m/s or 1 kN)",
                    positive=False),
    "stop": Option("", None, "end of the continued range (SI; default 300 m/s or 1200 kN)",
                   positive=False),
}
_CONT_RANGE = {"V": (0.5, 300.0), "Fz": (1e3, 1200e3)}


def _cont_consistent(options: dict[str, Any], model: Model) -> None:
    name = options["parameter"]
    ps = OPERATING_SPECS[name]
    bounds = []
    for key, default in zip(("start", "stop"), _CONT_RANGE[name], strict=True):
        value = options[key]
        if value is not None and not ps._in_bounds(value):
            raise InputError(f"options.{key}", value, f"a value of {name} "
                             f"{ps.allowed().removeprefix('must be ')}")
        bounds.append(default if value is None else value)
    if bounds[0] == bounds[1]:
        raise InputError("options.stop", bounds[1], f"a value other than start = {bounds[0]:g}")


def _cont_outputs(model: Model, options: Mapping[str, Any]) -> list[Output]:
    unit = OPERATING_SPECS[options["parameter"]].unit
    dim = (("hopf", MAX_HOPF),)
    return [Output("n_hopf", "1", "Hopf points of straight rolling in the range", "i"),
            Output("hopf_value", unit, f"{options['parameter']} at each Hopf point", "f", dim),
            Output("hopf_frequency", "Hz", "frequency at each Hopf point", "f", dim),
            Output("hopf_l1", "1", "first Lyapunov coefficient (< 0: supercritical)", "f", dim),
            Output("hopf_mode", "", "mode that changes stability", "s", dim)]


def _continuation(model: Model, gear: Gear, values: Mapping[str, float],
                  options: Mapping[str, Any]) -> dict[str, Any]:
    from shimmylab.analyses.one_param import equilibrium_branch

    name = options["parameter"]
    start, stop = (d if v is None else v
                   for v, d in zip((options["start"], options["stop"]), _CONT_RANGE[name],
                                   strict=True))
    branch = equilibrium_branch(model, gear, name, start, stop, V=values.get("V", 40.0),
                                Fz=values.get("Fz", 150e3))
    hopf = branch.of_kind("H")[:MAX_HOPF]
    value = np.full(MAX_HOPF, np.nan)
    freq = np.full(MAX_HOPF, np.nan)
    l1 = np.full(MAX_HOPF, np.nan)
    mode = np.full(MAX_HOPF, "", dtype=object)
    for k, h in enumerate(hopf):
        value[k] = h.values[name]
        freq[k] = h.data["omega_rad_s"] / (2 * np.pi)
        l1[k] = h.data.get("l1", np.nan)
        mode[k] = h.data.get("mode", "")
    return {"n_hopf": len(branch.of_kind("H")), "hopf_value": value, "hopf_frequency": freq,
            "hopf_l1": l1, "hopf_mode": mode}


# ------------------------------------------------------------------ stress
_STRESS_OPTIONS = {
    "r_link": Option("m", 0.15, "torque-link lever arm", upper=2.0,
                     reason="a torque link is shorter than the strut it sits on"),
    "t_settle": Option("s", 40.0, "simulated time before the motion is classified",
                       upper=MAX_SIM_S, reason=_SIM_REASON),
    "method": Option("", "swt", "mean-stress correction", "str",
                     choices=("swt", "walker", "goodman")),
}


def _stress_outputs(model: Model, options: Mapping[str, Any]) -> list[Output]:
    return [Output("motion", "", "settled motion", "s"),
            Output("frequency", "Hz", "shimmy frequency (0 for straight rolling)"),
            Output("M_t_amplitude", "N*m", "amplitude of the strut torque"),
            Output("M_x_amplitude", "N*m", "amplitude of the strut bending moment"),
            Output("von_mises_max", "Pa", "largest von Mises stress round the station"),
            Output("tau_max", "Pa", "largest shear stress"),
            Output("damage_rate", "1/s", "fatigue damage per second (Miner)"),
            Output("safe_life", "s", "safe life with the scatter factor (inf: unlimited)")]


def _stress(model: Model, gear: Gear, values: Mapping[str, float],
            options: Mapping[str, Any]) -> dict[str, Any]:
    from shimmylab.analyses.stress import shimmy_stress

    r = shimmy_stress(values["V"], values["Fz"], model=model, gear=gear,
                      r_link_m=options["r_link"], method=options["method"],
                      t_settle=options["t_settle"])
    life = r.seconds_to_failure
    return {"motion": r.motion, "frequency": r.frequency_Hz,
            "M_t_amplitude": r.loads["M_t"]["amplitude"],
            "M_x_amplitude": r.loads["M_x"]["amplitude"],
            "von_mises_max": r.von_mises_max_Pa, "tau_max": r.tau_max_Pa,
            "damage_rate": r.damage_per_s if r.damage_per_s is not None else 0.0,
            "safe_life": np.inf if life is None else life}


# ------------------------------------------------------------------ basin of attraction
_BASIN_INPUTS = {
    "amplitude": ParamSpec("amplitude", "a", "size of the disturbance in units of the scales",
                           "", lower=0.0),
    "direction": ParamSpec("direction", "θ", "direction of the disturbance in the plane of the "
                           "two states (0: the first)", "rad", display_unit="deg"),
}
_BASIN_OPTIONS = {
    "states": Option("", None, "the two disturbed states (default the leading coordinates "
                     "of the first two oscillatory groups)", "state_pair"),
    "scales": Option("", None, "size of one unit of amplitude in each state (SI; default "
                     "the model's typical disturbance of each, e.g. 1 deg of ψ and 0.1 deg of "
                     "δ for thota2009)", "quantities"),
    "t_end": Option("s", 60.0, "time after which the motion is classified", upper=MAX_SIM_S,
                    reason=_SIM_REASON),
    "t_max": Option("s", 180.0, "longest simulated time", upper=MAX_SIM_S, reason=_SIM_REASON),
    "naming": Option("", "summary", "how a shimmy is named (see regions.shimmy_name)", "str",
                     choices=("summary", "energy")),
}


def _basin_outputs(model: Model, options: Mapping[str, Any]) -> list[Output]:
    a, b = basin_states(model, options)
    units = {s.name: s.unit for s in model.states}
    codes = basin_outcomes(model)
    shimmy = [g for g in codes if g not in ("none", "unsettled")]
    return [Output("outcome", "", "where the disturbance leads: none (straight rolling), "
                   f"{', '.join(shimmy)} (shimmy) or unsettled", "s"),
            Output("outcome_code", "1", ", ".join(f"{c} {k}" for k, c in codes.items()), "i"),
            Output("frequency", "Hz", "frequency of the settled shimmy (0: none)"),
            Output("settle_time", "s", "simulated time until the outcome was clear"),
            Output(f"{a}_0", units[a], f"initial {a}"),
            Output(f"{b}_0", units[b], f"initial {b}")]


def _basin_consistent(options: dict[str, Any], model: Model) -> None:
    """Fill in the default states and scales from the model's declarations."""
    states = basin_states(model, options)
    options["states"] = states
    if options.get("scales") is None:
        options["scales"] = [model.disturbance_scale(s) for s in states]


def basin_initial_state(options: Mapping[str, Any], amplitude: float, direction: float,
                        model: Model | None = None) -> dict[str, float]:
    """The disturbance: amplitude · (cos θ · scale_a, sin θ · scale_b) (SI) of the two
    states (:func:`basin_states`), added to straight rolling."""
    (a, b) = (options["states"] if model is None else basin_states(model, options))
    sa, sb = options["scales"]
    return {a: amplitude * np.cos(direction) * sa, b: amplitude * np.sin(direction) * sb}


def _basin(model: Model, gear: Gear, values: Mapping[str, float],
           options: Mapping[str, Any]) -> dict[str, Any]:
    from shimmylab.analyses.regions import settled_motion, shimmy_name

    dx = basin_initial_state(options, values.get("amplitude", 1.0),
                             values.get("direction", 0.0), model)
    # the disturbance is about straight rolling x*(V, Fz, gear)
    x0 = np.array(model.straight_rolling(model.param_vector(gear, values["V"], values["Fz"])),
                  dtype=float)
    for k, v in dx.items():
        x0[model.index(k)] += v
    model.check_state(x0, "x0")
    run = settled_motion(model, gear, values["V"], values["Fz"], x0, t_end=options["t_end"],
                         t_max=max(options["t_max"], options["t_end"]))
    codes = basin_outcomes(model)
    label = shimmy_name(run, options["naming"])
    if label.endswith(" shimmy"):
        outcome = label.removesuffix(" shimmy")
        outcome = outcome if outcome in codes else "unsettled"
    else:
        outcome = "none" if label == "straight rolling" else "unsettled"
    a, b = dx
    return {"outcome": outcome, "outcome_code": codes[outcome],
            "frequency": run.frequency_Hz if outcome not in ("none",) else 0.0,
            "settle_time": run.t_s, f"{a}_0": dx[a], f"{b}_0": dx[b]}


ANALYSES: dict[str, PointAnalysis] = {
    a.name: a for a in (
        PointAnalysis("stability", "eigenvalues of straight rolling: growth rate, frequency "
                      "and damping ratio of each mode", ("V", "Fz"), {}, {},
                      _stability_outputs, _stability),
        PointAnalysis("summary", "simulate and summarise the settled motion (frequency, "
                      "amplitudes, type)", ("V", "Fz"), {}, _SIM_OPTIONS, _summary_outputs,
                      _summary, consistent=_sim_consistent),
        PointAnalysis("continuation", "continue straight rolling in V or Fz; the Hopf points "
                      "with their frequency, criticality and mode", (), {}, _CONT_OPTIONS,
                      _cont_outputs, _continuation, consistent=_cont_consistent),
        PointAnalysis("stress", "shimmy loads, stresses and fatigue of the settled motion "
                      "(default strut station)", ("V", "Fz"), {}, _STRESS_OPTIONS,
                      _stress_outputs, _stress),
        PointAnalysis("basin", "which motion a disturbance of given size and direction "
                      "leads to (none or the shimmy of one of the model's modes)", ("V", "Fz"),
                      _BASIN_INPUTS, _BASIN_OPTIONS, _basin_outputs, _basin,
                      consistent=_basin_consistent),
    )
}
