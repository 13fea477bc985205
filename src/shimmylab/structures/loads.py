"""Internal loads of the strut over a simulated trajectory or one period of an orbit.

The loads are the model's own outputs, found through what the model declares in
:attr:`~shimmylab.model.base.Model.loads`: the torsional moment about the strut axis
(``"torsion"``, carried by the torque links), the lateral and longitudinal bending moments
at the root (``"bending_lateral"``, ``"bending_longitudinal"``) and the axial force
(``"axial"``, compression positive).  A bending moment the model does not declare is zero;
a model without an axial output carries the vertical force Fz along the strut.  The
model's other force and moment outputs (N, N m; e.g. the tyre's forces) are passed
through as further components.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.units import parse_quantity

if TYPE_CHECKING:
    from shimmylab.model.base import Model

__all__ = ["COMPONENTS", "R_LINK_RANGE", "STRUCTURAL", "InternalLoads", "check_r_link",
           "internal_loads", "load_outputs"]

STRUCTURAL = {"M_t": "N*m", "M_x": "N*m", "M_y": "N*m", "F_link": "N", "N_axial": "N"}
"""The strut's load components of :class:`InternalLoads` with their SI units."""

COMPONENTS = STRUCTURAL
"""Alias of :data:`STRUCTURAL` (every model has these; a model's other force and moment
outputs are further components of its :class:`InternalLoads`)."""

_ROLE = {"M_t": "torsion", "M_x": "bending_lateral", "M_y": "bending_longitudinal",
         "N_axial": "axial"}
_FORCE_UNITS = ("N", "N*m")


@dataclass(frozen=True)
class InternalLoads:
    """Time histories of the strut's internal loads (SI), each of shape (N,).

    Attributes
    ----------
    t
        Times, s.
    M_t
        Torsional moment about the strut axis (the model's ``"torsion"`` load), N m.
    M_x
        Lateral bending moment at the root (``"bending_lateral"``; zero if the model has
        none), N m.
    F_link
        Torque-link force M_t / r_link, N.
    N_axial
        Axial force (``"axial"``, else Fz), compression positive, N.
    r_link_m
        Torque-link lever arm used, m.
    M_y
        Longitudinal (fore–aft) bending moment at the root (``"bending_longitudinal"``;
        zero if the model has none), N m.
    other
        The model's other force (N) and moment (N m) outputs by name, e.g. tyre forces.
    longitudinal
        Whether the model declares a longitudinal bending moment (only then is ``M_y`` one
        of the :attr:`components`).
    """

    t: np.ndarray
    M_t: np.ndarray
    M_x: np.ndarray
    F_link: np.ndarray
    N_axial: np.ndarray
    r_link_m: float
    M_y: np.ndarray | None = None
    other: dict[str, np.ndarray] = field(default_factory=dict)
    longitudinal: bool = False

    def __post_init__(self) -> None:
        if self.M_y is None:
            object.__setattr__(self, "M_y", np.zeros(np.shape(self.M_t)))

    @property
    def components(self) -> tuple[str, ...]:
        """Names of every component: the structural ones, then the passed-through outputs."""
        own = (k for k in STRUCTURAL if k != "M_y" or self.longitudinal)
        return (*own, *self.other)

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.components and name in STRUCTURAL:
            return getattr(self, name)  # type: ignore[no-any-return]
        if name in self.other:
            return self.other[name]
        raise KeyError(f"{name!r}: not a load component; known: {', '.join(self.components)}")

    def __getattr__(self, name: str) -> np.ndarray:
        other = self.__dict__.get("other", {})
        if name in other:
            return other[name]  # type: ignore[no-any-return]
        raise AttributeError(name)

    def summary(self) -> dict[str, dict[str, float]]:
        """Per component: ``amplitude`` ((max − min)/2), ``mean`` and ``peak`` (max |·|)."""
        out = {}
        for name in self.components:
            y = self[name]
            out[name] = {"amplitude": float(0.5 * (y.max() - y.min())),
                         "mean": float(y.mean()),
                         "peak": float(np.abs(y).max())}
        return out

    def peaks(self) -> dict[str, float]:
        """``{'N_axial', 'M_x', 'M_t'}`` → peak |·|, the form :func:`margins` takes."""
        return {k: float(np.abs(getattr(self, k)).max()) for k in ("N_axial", "M_x", "M_t")}

    def peak_all(self) -> dict[str, float]:
        """Every component → max |·| over the history."""
        return {k: float(np.abs(self[k]).max()) for k in self.components}


def load_outputs(model: Model) -> dict[str, str]:
    """Component of :class:`InternalLoads` → the model output that gives it (only those
    the model declares in :attr:`~shimmylab.model.base.Model.loads`).

    Raises
    ------
    InputError
        If the model declares no torsional moment (``loads["torsion"]``) or names an output
        it does not have.
    """
    names = {q.name for q in model.outputs}
    if "torsion" not in model.loads:
        raise InputError("model", model.name, "a model that declares its torsional moment "
                         "(loads['torsion']) for the internal loads")
    out = {}
    for comp, role in _ROLE.items():
        if role in model.loads:
            if model.loads[role] not in names:
                raise InputError("model", model.name, f"its load {role!r} names the output "
                                 f"{model.loads[role]!r}, which it does not have")
            out[comp] = model.loads[role]
    return out


def passed_through(model: Model) -> tuple[str, ...]:
    """The model's force and moment outputs that are not strut loads (passed through)."""
    used = set(model.loads.values())
    return tuple(q.name for q in model.outputs
                 if q.unit in _FORCE_UNITS and q.name not in used)


def loads_from_outputs(model: Model, t: np.ndarray, out: dict[str, Any], Fz: Any,
                       r_link_m: float) -> InternalLoads:
    """:class:`InternalLoads` from evaluated model outputs ``out`` at times ``t`` (s);
    ``Fz`` (N, scalar or per time) is the axial force of a model without an axial output."""
    roles = load_outputs(model)
    shape = np.shape(t)

    def series(name: str) -> np.ndarray:
        return np.array(np.broadcast_to(np.asarray(out[name], dtype=float), shape))

    zero = np.zeros(shape)
    got = {comp: series(name) for comp, name in roles.items()}
    Mt = got["M_t"]
    N = got.get("N_axial")
    if N is None:
        N = np.array(np.broadcast_to(np.asarray(Fz, dtype=float), shape))
    return InternalLoads(t=np.asarray(t, dtype=float), M_t=Mt, M_x=got.get("M_x", zero),
                         F_link=Mt / r_link_m, N_axial=N, r_link_m=r_link_m,
                         M_y=got.get("M_y", zero.copy()), longitudinal="M_y" in got,
                         other={k: series(k) for k in passed_through(model) if k in out})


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
        The model that produced ``source``; it must declare its torsional moment
        (``loads["torsion"]``, see :func:`load_outputs`).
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
    load_outputs(model)
    t, x, p, out = _source_arrays(model, source)
    if out is None:
        out = model.compiled().outputs(x, p)
    return loads_from_outputs(model, t, out, p[..., model.param_index("Fz")], r)
