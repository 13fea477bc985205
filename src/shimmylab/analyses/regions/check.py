"""The check of a region map by simulation: at random operating points, what simulations
from several initial conditions settle into against the attractors the map predicts.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.regions.classification import classify
from shimmylab.analyses.regions.geometry import distance_to_curves
from shimmylab.analyses.regions.settling import NAMINGS, Settled, settled_motion, shimmy_name
from shimmylab.analyses.simulation import default_model
from shimmylab.errors import InputError
from shimmylab.model.params import Gear, default_gear

if TYPE_CHECKING:
    import xarray as xr

    from shimmylab.model.base import Model


KICK_FRACTION = 0.1
"""Size of the large start of a mode group when the model declares no initial conditions:
this fraction of the bound of the group's coordinate (:attr:`Quantity.bound`), or 0.1 in
its unit if unbounded."""


def initial_conditions(model: Model) -> Mapping[str, Mapping[str, float]]:
    """The initial conditions of :func:`check_by_simulation` for ``model``: name → state
    name → displacement from straight rolling (SI).

    The model's own ``initial_conditions`` where it declares them (the 2009 model: starts
    measured to reach each of its attractors).  Otherwise, from its groups: ``"small"``
    (1e-3 in the coordinate, the first state, of every oscillatory group), one large start
    per group (:data:`KICK_FRACTION` of its coordinate's bound) and ``"mixed"`` (every
    group's large start at half size).
    """
    declared = getattr(model, "initial_conditions", None)
    if declared:
        return MappingProxyType({k: MappingProxyType(dict(v)) for k, v in declared.items()})
    coords = [model.states[model.groups[g][0]] for g in model.oscillatory_groups]
    big = {s.name: KICK_FRACTION * s.bound if np.isfinite(s.bound) else KICK_FRACTION
           for s in coords}
    out: dict[str, Mapping[str, float]] = {"small": {s.name: 1e-3 for s in coords}}
    for g, s in zip(model.oscillatory_groups, coords, strict=True):
        out.setdefault(g, {s.name: big[s.name]})
    if len(coords) > 1:
        out.setdefault("mixed", {n: v / 2 for n, v in big.items()})
    return MappingProxyType({k: MappingProxyType(dict(v)) for k, v in out.items()})

@dataclass(frozen=True)
class PointCheck:
    """The map's prediction and the simulations at one operating point.

    Attributes
    ----------
    V, Fz
        Operating point, m/s and N.
    predicted
        Attractors of the map (:func:`classify`).
    observed
        What the simulations settled into (one label per distinct outcome, shimmy named
        as the check's ``naming`` says).
    distance
        Distance to the nearest curve (:func:`distance_to_curves`, scaled units).
    runs
        Each initial condition's :class:`Settled` outcome.
    """

    V: float
    Fz: float
    predicted: frozenset[str]
    observed: frozenset[str]
    distance: float
    runs: dict[str, Settled]

    @property
    def agree(self) -> bool:
        return self.predicted == self.observed

    def as_dict(self) -> dict[str, object]:
        return {"V_m_s": self.V, "Fz_N": self.Fz, "predicted": sorted(self.predicted),
                "observed": sorted(self.observed), "agree": self.agree,
                "distance": self.distance,
                "runs": {k: {"motion": r.motion, "frequency_Hz": r.frequency_Hz,
                             "energy_share": r.energy_share, "t_s": r.t_s}
                         for k, r in self.runs.items()}}


@dataclass(frozen=True)
class SimulationCheck:
    """A map checked by simulation at random operating points.

    Attributes
    ----------
    points
        One :class:`PointCheck` per operating point.
    runtime_s
        Wall-clock time of the simulations, s.
    naming
        How each shimmy was named (:func:`shimmy_name`).
    frequencies
        The map's frequency range (Hz) of the stable orbits of each mode.
    settings
        ``t_end``, ``t_max``, ``window_s``, ``rtol``, ``dt_out``, seed and the initial
        conditions.
    """

    points: tuple[PointCheck, ...]
    runtime_s: float
    naming: str = "map"
    frequencies: dict[str, list[float]] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def agreement(self) -> float:
        """Fraction of points where the simulated attractors equal the predicted ones."""
        return float(np.mean([p.agree for p in self.points])) if self.points else float("nan")

    def agreement_beyond(self, distance: float) -> float:
        """Agreement among the points farther than ``distance`` (scaled units) from every
        curve."""
        far = [p.agree for p in self.points if p.distance > distance]
        return float(np.mean(far)) if far else float("nan")

    def disagreements(self) -> list[PointCheck]:
        return [p for p in self.points if not p.agree]

    def renamed(self, naming: str) -> SimulationCheck:
        """The same simulations with shimmy named another way (no new simulation)."""
        pts = tuple(replace(p, observed=frozenset(
            shimmy_name(r, naming, self.frequencies) for r in p.runs.values()))
            for p in self.points)
        return replace(self, points=pts, naming=naming)

    def as_records(self) -> list[dict[str, object]]:
        return [p.as_dict() for p in self.points]


def check_by_simulation(
    model: Model | None,
    gear: Gear | None,
    dataset: xr.Dataset,
    curves: Sequence[Any],
    n_points: int = 100,
    seed: int = 0,
    *,
    t_end: float = 60.0,
    t_max: float = 180.0,
    window_s: float = 20.0,
    initial_conditions: Mapping[str, Mapping[str, float]] | None = None,
    naming: str = "map",
    rtol: float = 1e-6,
    dt_out: float = 5e-3,
) -> SimulationCheck:
    """Compare a region map with simulations at random operating points.

    At ``n_points`` points drawn uniformly from the map's window (``numpy`` generator
    seeded with ``seed``) every initial condition is simulated until it settles
    (:func:`settled_motion`, classified by :func:`summarize`); the set of outcomes, each
    shimmy named by ``naming`` (:func:`shimmy_name`), is compared with :func:`classify`.

    Parameters
    ----------
    model, gear
        Default the Thota (2009) model with the Table 1 gear.
    dataset
        A map from :func:`region_map`.
    curves
        The curves of the map (for the distance of each point to the nearest one).
    n_points, seed
        Number of random points and the seed of their generator.
    t_end, t_max, window_s
        Every run lasts at least ``t_end`` (unless it has decayed) and at most ``t_max``;
        the last ``window_s`` are classified, s.  The defaults cover the slowest
        transients measured on the Thota model: from ψ = 10° at (155 m/s, 350 kN) the
        motion looks quasiperiodic for about 55 s before it settles into lateral shimmy,
        and near weakly unstable orbits (10 m/s, 320 kN) it lingers for 50 s.
    initial_conditions
        Name → initial state (state name → displacement from straight rolling, SI);
        default :func:`initial_conditions` of the model.
    naming
        ``"map"``, ``"energy"`` or ``"summary"`` (see :func:`shimmy_name`);
        :meth:`SimulationCheck.renamed` gives the others without simulating again.
    rtol, dt_out
        Integrator tolerance and output step (s); 5 ms resolves the 10–16 Hz shimmy and its
        harmonics to the sixth, so none is aliased into a false second frequency.
    """
    model = model or default_model()
    gear = gear or default_gear(model)
    if not isinstance(n_points, int | np.integer) or n_points < 1:
        raise InputError("n_points", n_points, "an integer >= 1")
    if naming not in NAMINGS:
        raise InputError("naming", naming, f"one of {', '.join(NAMINGS)}")
    ics = _initial_conditions(model) if initial_conditions is None else initial_conditions
    if not isinstance(ics, Mapping) or not ics:
        raise InputError("initial_conditions", ics, "a non-empty mapping name -> "
                         "{state: value}")
    from shimmylab.analyses.simulation import initial_state

    for x0 in ics.values():
        initial_state(model, dict(x0) if isinstance(x0, Mapping) else x0)
    frequencies = json.loads(dataset.attrs.get("orbit_frequencies_Hz", "{}"))
    started = time.perf_counter()
    rng = np.random.default_rng(seed)
    Vc, Fc = dataset["V"].values, dataset["Fz"].values
    Vs = rng.uniform(Vc[0], Vc[-1], int(n_points))
    Fs = rng.uniform(Fc[0], Fc[-1], int(n_points))
    dists = distance_to_curves(curves, Vs, Fs)
    out = []
    for V, Fz, d in zip(Vs, Fs, dists, strict=True):
        runs = {name: settled_motion(model, gear, float(V), float(Fz), x0, t_end=t_end,
                                     t_max=t_max, window_s=window_s, rtol=rtol,
                                     dt_out=dt_out)
                for name, x0 in ics.items()}
        observed = frozenset(shimmy_name(r, naming, frequencies) for r in runs.values())
        out.append(PointCheck(float(V), float(Fz), classify(dataset, float(V), float(Fz)),
                              observed, float(d), runs))
    settings = {"t_end": t_end, "t_max": t_max, "window_s": window_s, "rtol": rtol,
                "dt_out": dt_out, "seed": seed,
                "initial_conditions": {k: dict(v) for k, v in ics.items()}}
    return SimulationCheck(tuple(out), time.perf_counter() - started, naming, frequencies,
                           settings)


_initial_conditions = initial_conditions  # (a parameter of check_by_simulation has its name)
