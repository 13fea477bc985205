"""Internal loads of the strut over a simulated trajectory or one period of an orbit.

The moments are the model's own outputs: ``M_torsion`` = kψ ψ + cψ ψ̇ (torsion of the strut,
carried by the torque links) and ``M_bending`` = kδ δ + cδ δ̇ (lateral bending at the root);
the tyre's ``F_K_lambda`` and ``M_K_alpha`` are passed through.  The axial force is the
static Fz cos φ (compression positive), the same at every instant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.units import parse_quantity

if TYPE_CHECKING:
    from shimmylab.model.base import Model

__all__ = ["COMPONENTS", "R_LINK_RANGE", "InternalLoads", "check_r_link", "internal_loads"]

#: Load components of :class:`InternalLoads` with their SI units.
COMPONENTS = {"M_t": "N*m", "M_x": "N*m", "F_link": "N", "F_K_lambda": "N",
              "M_K_alpha": "N*m", "N_axial": "N"}

_NEEDED = ("M_torsion", "M_bending", "F_K_lambda", "M_K_alpha")


@dataclass(frozen=True)
class InternalLoads:
    """Time histories of the strut's internal loads (SI), each of shape (N,).

    Attributes
    ----------
    t
        Times, s.
    M_t
        Torsional moment kψ ψ + cψ ψ̇, N m.
    M_x
        Lateral bending moment kδ δ + cδ δ̇, N m.
    F_link
        Torque-link force M_t / r_link, N.
    F_K_lambda, M_K_alpha
        Tyre lateral force (N) and self-aligning moment (N m).
    N_axial
        Axial force Fz cos φ (compression positive), N; constant.
    r_link_m
        Torque-link lever arm used, m.
    """

    t: np.ndarray
    M_t: np.ndarray
    M_x: np.ndarray
    F_link: np.ndarray
    F_K_lambda: np.ndarray
    M_K_alpha: np.ndarray
    N_axial: np.ndarray
    r_link_m: float

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in COMPONENTS:
            raise KeyError(f"{name!r}: not a load component; known: {', '.join(COMPONENTS)}")
        return getattr(self, name)  # type: ignore[no-any-return]

    def summary(self) -> dict[str, dict[str, float]]:
        """Per component: ``amplitude`` ((max − min)/2), ``mean`` and ``peak`` (max |·|)."""
        out = {}
        for name in COMPONENTS:
            y = getattr(self, name)
            out[name] = {"amplitude": float(0.5 * (y.max() - y.min())),
                         "mean": float(y.mean()),
                         "peak": float(np.abs(y).max())}
        return out

    def peaks(self) -> dict[str, float]:
        """``{'N_axial', 'M_x', 'M_t'}`` → peak |·|, the form :func:`margins` takes."""
        return {k: float(np.abs(getattr(self, k)).max()) for k in ("N_axial", "M_x", "M_t")}


def _source_arrays(model: Model, source: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                        dict[str, np.ndarray] | None]:
    from shimmylab.results import Trajectory

    if isinstance(source, Trajectory):
        own = source.outputs if source.model.name == model.name else None
        return (np.asarray(source.t, float), np.asarray(source.x, float),
                np.asarray(source.p, float), own)
    if not (isinstance(source, tuple | list) and len(source) == 3):
        raise InputError("source", type(source).__name__,
                         "must be a Trajectory or a tuple (t, x, p) of one period of an orbit")
    t, x, p = (np.asarray(a, dtype=float) for a in source)
    n = t.shape[0] if t.ndim == 1 else -1
    if n < 1:
        raise InputError("source t", t.shape, "must be a non-empty 1-D array of times")
    if x.shape != (n, model.n_states):
        raise InputError("source x", x.shape, f"must have shape ({n}, {model.n_states}): one "
                         f"row of states {', '.join(model.state_names)} per time")
    if p.shape != (model.n_params,):
        raise InputError("source p", p.shape, f"must have shape ({model.n_params},): the "
                         f"parameters {', '.join(model.parameters)}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x)) and np.all(np.isfinite(p))):
        raise InputError("source", "non-finite value", "t, x and p must be finite")
    return t, x, p, None


R_LINK_RANGE = (0.01, 2.0)
"""Torque-link lever arm, m: centimetres on light aircraft, decimetres on large gears."""


def check_r_link(r_link_m: float | str, name: str = "r_link_m") -> float:
    """A torque-link lever arm (m, or a string with a unit) in :data:`R_LINK_RANGE`."""
    r = parse_quantity(r_link_m, "m", name)
    lo, hi = R_LINK_RANGE
    if not lo <= r <= hi:
        raise InputError(name, r_link_m, f"must be a length in [{lo:g} m, {hi:g} m] (the "
                         "torque-link lever arm: centimetres on light aircraft, decimetres on "
                         "large gears)")
    return r


def internal_loads(model: Model, source: Any, *, r_link_m: float | str) -> InternalLoads:
    """Internal loads over a trajectory or one period of a periodic orbit.

    Parameters
    ----------
    model
        The model that produced ``source``; it must have the outputs ``M_torsion``,
        ``M_bending``, ``F_K_lambda``, ``M_K_alpha`` and the parameters ``Fz``, ``phi``.
    source
        A :class:`~shimmylab.results.Trajectory`, or ``(t, x, p)``: times (N,), states
        (N, n) and the parameter vector (n_params,) of one period of an orbit.
    r_link_m
        Lever arm of the torque links about the strut axis, m (in [0.01, 2] m; a string with
        a unit such as ``"150 mm"`` is accepted).

    Raises
    ------
    InputError
        For a bad ``r_link_m``, a malformed source or a model without the needed outputs.
    """
    r = check_r_link(r_link_m)
    names = [q.name for q in model.outputs]
    missing = [k for k in _NEEDED if k not in names]
    missing += [k for k in ("Fz", "phi") if k not in model.parameters]
    if missing:
        raise InputError("model", model.name, f"lacks {', '.join(missing)} needed for the "
                                               "internal loads")
    t, x, p, out = _source_arrays(model, source)
    if out is None:
        out = model.compiled().outputs(x, p)
    shape = t.shape

    def series(name: str) -> np.ndarray:
        return np.array(np.broadcast_to(np.asarray(out[name], dtype=float), shape))

    Mt = series("M_torsion")
    Fz, phi = p[model.param_index("Fz")], p[model.param_index("phi")]
    N = np.full(shape, Fz * math.cos(phi))
    return InternalLoads(t=t, M_t=Mt, M_x=series("M_bending"), F_link=Mt / r,
                         F_K_lambda=series("F_K_lambda"), M_K_alpha=series("M_K_alpha"),
                         N_axial=N, r_link_m=r)
