"""The model interface.

A model is a first-order vector field ``dx/dt = f(x, p)`` written once in symbolic form
(sympy); everything numerical — the vectorised right-hand side, its exact Jacobians with
respect to the state and the parameters, the second and third state derivatives for normal
forms, and compiled scalar kernels for the integrator — is generated from it by
:mod:`shimmylab.model._codegen`.  A new model is therefore one new file: a subclass of
:class:`Model` that declares its states, parameters and outputs and writes its equations.
No numerical code has to change.

Why symbolic generation rather than automatic differentiation: the models are small (a few
states) and fixed, so a computer-algebra system gives closed-form derivatives of any order,
simplified and with common subexpressions shared, that compile to straight-line code with no
run-time overhead; the same expressions print as broadcasting numpy code (for grids of
parameter points) and as scalar numba code (for the integrator and Newton solves).  The
generated source is cached on disk, keyed by a hash of the model's source files, so sympy only
runs when a model changes.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:
    import sympy as sp

    from shimmylab.model._codegen import CompiledModel
    from shimmylab.model.params import Gear


@dataclass(frozen=True)
class Quantity:
    """A named state or output of a model.

    Attributes
    ----------
    name
        Identifier (ASCII), e.g. ``"psi_dot"``.
    symbol
        Symbol for plots and tables, e.g. ``"ψ̇"``.
    unit
        SI unit, e.g. ``"rad/s"``.
    description
        One line.
    group
        For states: the mode the coordinate belongs to (``"torsional"``, ``"lateral"``,
        ``"tyre"``); used to name eigenmodes and classify motion.
    bound
        For states: the largest magnitude a given state (an initial state, a state after a
        kick) may have, in ``unit``; beyond it the model no longer describes a gear.
    bound_reason
        Why, in a few words (shown when a value is refused).
    scale
        For states: the size of a typical small disturbance, in ``unit`` (the default unit
        of amplitude of basin maps).  Undeclared (NaN): from the unit, see
        :meth:`Model.disturbance_scale`.
    """

    name: str
    symbol: str
    unit: str
    description: str
    group: str = ""
    bound: float = math.inf
    bound_reason: str = ""
    scale: float = math.nan


class NoEquilibriumError(RuntimeError):
    """Straight rolling was not found at some parameter values (e.g. beyond the load at
    which a bending strut buckles, where the model has no nearby equilibrium)."""


DISTURBANCE_BY_UNIT = {"rad": math.radians(1.0), "rad/s": math.radians(10.0), "m": 1e-3,
                       "m/s": 1e-2}
"""A typical small disturbance (SI) of a state of this unit when its model declares none:
1°, 10°/s, 1 mm, 1 cm/s; any other unit: 1 % of the state's bound, or 1."""


class Model(ABC):
    """Base class of all models: declare states, parameters, outputs; write the equations.

    Subclasses set the class attributes and implement :meth:`equations` and
    :meth:`output_expressions` in sympy.  Parameters are identified by name; the parameter
    vector ``p`` holds them in the order of :attr:`parameters`, which must contain the
    operating parameters ``"V"`` (m/s) and ``"Fz"`` (N).  Each other parameter has a
    :class:`~shimmylab.model.params.ParamSpec` (unit, range, reason): the shared ones of
    :data:`~shimmylab.model.params.PARAM_SPECS`, or the model's own in :attr:`own_specs`.

    A model may compose components (:mod:`shimmylab.model.components`): :attr:`laws` names
    the default law of each kind it uses, and ``Model(tyre="magic_formula")`` picks another.
    The parameters of the instance are then those of :attr:`parameters` with the default
    laws' parameters replaced by the chosen laws' ones.
    """

    name: ClassVar[str]
    description: ClassVar[str]
    states: ClassVar[tuple[Quantity, ...]]
    parameters: tuple[str, ...]
    outputs: ClassVar[tuple[Quantity, ...]]
    laws: ClassVar[Mapping[str, str]] = {}
    """Kind → default law name (``{"tyre": "stretched_string", ...}``); empty if none."""
    own_specs: ClassVar[tuple[Any, ...]] = ()
    """:class:`~shimmylab.model.params.ParamSpec` of parameters not in ``PARAM_SPECS``."""
    presets: ClassVar[Mapping[str, Mapping[str, float]]] = {}
    """Named gears of this model: name → parameter values (SI), every gear parameter."""
    group_colours: ClassVar[Mapping[str, str]] = {}
    """Matplotlib colour of each mode group in plots (groups without one get the palette)."""
    roles: ClassVar[Mapping[str, str]] = {}
    """Parameters that studies look for by what they are: ``"rake"`` (the rake angle, rad,
    varied by the rake study).  A study that needs a role the model lacks says so."""
    loads: ClassVar[Mapping[str, str]] = {}
    """Structural load → output name: ``"torsion"`` (N m, about the strut axis),
    ``"bending_lateral"`` and ``"bending_longitudinal"`` (N m at the strut root) and
    ``"axial"`` (N, compression positive).  A load the model lacks is absent."""

    import_name: str = ""
    """How :func:`shimmylab.model.get_model` found this model (set by it; worker processes
    load the model again from it)."""

    def __init__(self, **laws: str) -> None:
        from shimmylab.errors import InputError
        from shimmylab.model.components import law

        for kind in laws:
            if kind not in self.laws:
                allowed = ", ".join(self.laws) or "none"
                raise InputError(kind, laws[kind], f"model {self.name} has no {kind} "
                                 f"component; its components: {allowed}")
        chosen = {kind: law(kind, laws.get(kind, default)) for kind, default in
                  self.laws.items()}
        self.components = chosen
        self.variant: tuple[tuple[str, str], ...] = tuple(
            (kind, c.name) for kind, c in chosen.items() if c.name != self.laws[kind])
        if self.variant:
            from shimmylab.model.components import LAWS

            base = list(type(self).parameters)
            drop = {n for kind in dict(self.variant)
                    for n in LAWS[kind][self.laws[kind]].parameters}
            keep = {n for c in chosen.values() for n in c.parameters}
            names = [n for n in base if n not in drop or n in keep]
            names += [n for c in chosen.values() for n in c.parameters if n not in names]
            self.parameters = tuple(names)

    def law(self, kind: str) -> Any:
        """The component of ``kind`` this instance composes (see :attr:`laws`)."""
        return self.components[kind]

    @property
    def label(self) -> str:
        """Name and non-default laws, e.g. ``thota2009[tyre=magic_formula]``."""
        if not self.variant:
            return self.name
        return f"{self.name}[{','.join(f'{k}={v}' for k, v in self.variant)}]"

    @property
    def ident(self) -> str:
        """:attr:`label` as an identifier (file and module names)."""
        return "".join(c if c.isalnum() else "_" for c in self.label).strip("_")

    @property
    def gear_parameters(self) -> tuple[str, ...]:
        """The parameters a gear gives (all but ``V`` and ``Fz``)."""
        return tuple(n for n in self.parameters if n not in ("V", "Fz"))

    @cached_property
    def param_specs(self) -> dict[str, Any]:
        """Gear parameter → :class:`~shimmylab.model.params.ParamSpec`, in parameter order
        (built once per instance: a model's parameters and laws do not change)."""
        from shimmylab.model.params import PARAM_SPECS

        own = {s.name: s for s in self.own_specs}
        out = {}
        for n in self.gear_parameters:
            spec = own.get(n) or PARAM_SPECS.get(n)
            if spec is None:
                raise TypeError(f"model {self.name}: parameter {n!r} has no ParamSpec "
                                "(declare it in own_specs)")
            out[n] = spec
        return out

    def equilibrium_guess(self, p: np.ndarray) -> np.ndarray:
        """A starting state for the straight-rolling equilibrium at parameters ``p``
        (shape ``p.shape[:-1] + (n,)``); zero unless the model knows better."""
        return np.zeros(np.shape(p)[:-1] + (self.n_states,))

    def straight_rolling(self, p: np.ndarray, *, tol: float = 1e-12,
                         max_iter: int = 30) -> np.ndarray:
        """The straight-rolling equilibrium x*(p), f(x*, p) = 0, for parameter vectors ``p``
        (shape ``(..., n_params)``; result ``(..., n)``).

        Newton's method from :meth:`equilibrium_guess`, vectorised over the batch; where
        the guess is already an equilibrium (x = 0 for the 2009 model) it is returned
        unchanged.  Converged when every correction is below ``tol`` times (1 + |x|).

        Raises
        ------
        NoEquilibriumError
            If some point does not converge in ``max_iter`` iterations (the model's guess
            is too far from an equilibrium there).
        """
        p = np.asarray(p, dtype=float)
        c = self.compiled()
        x = np.array(self.equilibrium_guess(p), dtype=float)
        for _ in range(max_iter):
            r = c.rhs(x, p)
            if np.all(r == 0.0):
                return x
            dx = np.linalg.solve(c.jac(x, p), -r[..., None])[..., 0]
            x = x + dx
            if np.all(np.abs(dx) <= tol * (1.0 + np.abs(x))):
                return x
        raise NoEquilibriumError(f"model {self.name}: straight rolling not found from its "
                                 f"guess in {max_iter} Newton steps")

    @abstractmethod
    def equations(self, x: Sequence[sp.Symbol], p: Mapping[str, sp.Symbol]) -> list[sp.Expr]:
        """The vector field f(x, p) in sympy, one expression per state."""

    @abstractmethod
    def output_expressions(
        self, x: Sequence[sp.Symbol], p: Mapping[str, sp.Symbol]
    ) -> dict[str, sp.Expr]:
        """Derived outputs (keys as in :attr:`outputs`) as sympy expressions of x and p."""

    @abstractmethod
    def energy_weights(self, p: np.ndarray) -> np.ndarray:
        """Per-state weights w (shape ``p.shape[:-1] + (n,)``) such that ``sum w |v|^2`` over
        a group's states measures how much of an eigenvector ``v`` lives in that group."""

    # ----------------------------------------------------------------- derived facts
    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def n_params(self) -> int:
        return len(self.parameters)

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.states)

    @property
    def groups(self) -> dict[str, tuple[int, ...]]:
        """Mode group → indices of its states, in state order."""
        out: dict[str, list[int]] = {}
        for i, s in enumerate(self.states):
            out.setdefault(s.group, []).append(i)
        return {k: tuple(v) for k, v in out.items()}

    @property
    def oscillatory_groups(self) -> tuple[str, ...]:
        """Groups with a position and a velocity (second-order coordinates)."""
        return tuple(g for g, idx in self.groups.items() if len(idx) >= 2)

    def index(self, name: str) -> int:
        """Index of a state by name."""
        return self.state_names.index(name)

    def disturbance_scale(self, name: str) -> float:
        """A typical small disturbance of state ``name`` (SI): its declared
        :attr:`Quantity.scale`, else :data:`DISTURBANCE_BY_UNIT` of its unit."""
        q = self.states[self.index(name)]
        if math.isfinite(q.scale) and q.scale > 0:
            return float(q.scale)
        if q.unit in DISTURBANCE_BY_UNIT:
            return DISTURBANCE_BY_UNIT[q.unit]
        return 0.01 * q.bound if math.isfinite(q.bound) else 1.0

    def norm_weights(self) -> np.ndarray:
        """Weight of each state in the norms of continuation (step lengths): 1 for states in
        rad, rad/s, m or m/s; for a state of any other unit (e.g. a moment in N m) the
        square of 1° over its typical disturbance (:meth:`disturbance_scale`), so that a
        typical disturbance of it counts as much as 1° of an angle."""
        unit_free = DISTURBANCE_BY_UNIT["rad"]
        return np.array([1.0 if q.unit in DISTURBANCE_BY_UNIT else
                         (unit_free / self.disturbance_scale(q.name)) ** 2
                         for q in self.states])

    def check_state(self, x: np.ndarray, name: str = "x0") -> None:
        """Refuse a state with a component beyond its declared :attr:`Quantity.bound`.

        Raises
        ------
        InputError
            Naming the first such component, its value and the bound, e.g.
            ``x0.psi = 1e+10 rad: |psi| must be <= 1.571 rad (...)``.
        """
        from shimmylab.errors import InputError
        from shimmylab.units import DisplayValue, format_number, pretty_unit

        for s, value in zip(self.states, np.asarray(x, dtype=float), strict=True):
            if abs(value) <= s.bound:
                continue
            unit = pretty_unit(s.unit)
            reason = f" ({s.bound_reason})" if s.bound_reason else ""
            raise InputError(f"{name}.{s.name}", DisplayValue(f"{format_number(value, 6)} {unit}"),
                             f"|{s.name}| must be <= {format_number(s.bound)} {unit} in model "
                             f"{self.name}{reason}")

    def param_index(self, name: str) -> int:
        """Index of a parameter in the parameter vector."""
        return self.parameters.index(name)

    def source_files(self) -> list[Path]:
        """Files whose content determines the generated code (hashed for the cache key)."""
        import sys

        here = Path(__file__).parent
        files = sorted(here.glob("*.py"))
        own = Path(sys.modules[type(self).__module__].__file__ or "")
        if own not in files:
            files.append(own)
        return files

    # ----------------------------------------------------------------- numerics
    def compiled(self) -> CompiledModel:
        """The generated numerical functions of this model (built once, cached on disk)."""
        from shimmylab.model._codegen import compile_model

        return compile_model(self)

    def param_vector(
        self,
        gear: Gear,
        V: float | np.ndarray,
        Fz: float | np.ndarray,
        **overrides: float | np.ndarray,
    ) -> np.ndarray:
        """The parameter vector(s) for a gear at operating point(s).

        Parameters
        ----------
        gear
            Gear parameters (SI).
        V
            Forward velocity, m/s; scalar or array.
        Fz
            Vertical force, N; scalar or array (broadcast against ``V``).
        overrides
            Any other parameter by name (SI), scalar or array, e.g. ``phi=np.linspace(...)``.

        Returns
        -------
        numpy.ndarray
            Shape ``broadcast(V, Fz, *overrides).shape + (n_params,)``.
        """
        values: dict[str, float | np.ndarray] = dict(gear.as_dict())
        values.update(V=V, Fz=Fz)
        unknown = set(overrides) - set(self.parameters)
        if unknown:
            from shimmylab.errors import InputError

            name = sorted(unknown)[0]
            raise InputError(name, overrides[name], f"not a parameter of model {self.name!r}; "
                             f"allowed: {', '.join(self.parameters)}")
        values.update(overrides)
        columns = [np.asarray(values[n], dtype=float) for n in self.parameters]
        shape = np.broadcast_shapes(*(c.shape for c in columns))
        return np.stack([np.broadcast_to(c, shape) for c in columns], axis=-1)

    def participation(self, vectors: np.ndarray, p: np.ndarray) -> dict[str, np.ndarray]:
        """Share of each oscillatory group in eigenvectors.

        Parameters
        ----------
        vectors
            Eigenvectors as columns, shape ``(..., n, k)`` (complex).
        p
            Parameter vectors, shape ``(..., n_params)``.

        Returns
        -------
        dict
            Group → fractions of shape ``(..., k)`` summing to one over the groups.
        """
        w = self.energy_weights(p)[..., :, None]
        e = w * np.abs(vectors) ** 2
        shares = {g: e[..., list(idx), :].sum(axis=-2) for g, idx in self.groups.items()
                  if g in self.oscillatory_groups}
        total = sum(shares.values())
        total = np.where(total > 0, total, 1.0)
        return {g: s / total for g, s in shares.items()}
