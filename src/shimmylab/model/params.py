"""Validated gear parameters, operating points and presets.

A :class:`Gear` holds the 16 parameters of the nose landing gear of Thota, Krauskopf &
Lowenberg (2009), all in SI units.  Every value may be given as a number (SI) or as a string
with a unit (``"9 deg"``, ``"3.8e5 N m/rad"``); it is checked for finiteness and for its
bounds, listed in :data:`PARAM_SPECS`, and the gear as a whole for the rules between
parameters in :data:`CONSISTENCY` (e.g. the contact patch against the wheel radius).  The
operating point — forward velocity V and vertical force Fz — is not part of the gear; its
rules are in :data:`OPERATING_SPECS`.  Every rejection raises
:class:`shimmylab.errors.InputError` with a one-line message.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from shimmylab.errors import InputError
from shimmylab.units import (
    DisplayValue,
    format_number,
    format_quantity,
    parse_quantity,
    pretty_unit,
)

__all__ = [
    "CONSISTENCY",
    "OPERATING_SPECS",
    "PARAM_SPECS",
    "PRESETS",
    "Consistency",
    "Gear",
    "ParamSpec",
    "check_forces",
    "check_operating_point",
    "check_speeds",
    "check_window",
    "preset",
]


@dataclass(frozen=True)
class ParamSpec:
    """Specification of one scalar parameter: meaning, SI unit and allowed range.

    Attributes
    ----------
    name
        Identifier, e.g. ``"k_psi"``.
    symbol
        Symbol as printed in the paper, e.g. ``"kψ"``.
    description
        One line, e.g. ``"torsional stiffness of strut"``.
    unit
        SI unit in pint syntax, e.g. ``"N*m/rad"``; values are stored in it.
    display_unit
        Unit shown to humans (e.g. ``"kN"``, ``"deg"``); ``None`` shows ``unit``.
    lower, upper
        Bounds in ``unit``; ``-inf``/``inf`` for none.
    lower_inclusive, upper_inclusive
        Whether the bound itself is allowed.
    reason
        Physical reason for the bounds, appended to rejection messages; empty if none.
    """

    name: str
    symbol: str
    description: str
    unit: str
    display_unit: str | None = None
    lower: float = -math.inf
    lower_inclusive: bool = True
    upper: float = math.inf
    upper_inclusive: bool = True
    reason: str = ""

    @property
    def shown_unit(self) -> str:
        """The unit values are shown in (``display_unit`` or else ``unit``)."""
        return self.display_unit or self.unit

    def format(self, value_si: float, digits: int = 4) -> str:
        """A value (in ``unit``) in the display unit, e.g. ``"150 kN"``."""
        return format_quantity(value_si, self.unit, display_unit=self.shown_unit, digits=digits)

    def describe(self, value_si: float) -> str:
        """A value in SI and, if different, in the display unit: ``"0.9 rad (51.57 deg)"``."""
        label = pretty_unit(self.unit)
        text = format_number(value_si, 6) + (f" {label}" if label else "")
        if self.shown_unit != self.unit:
            text += f" ({self.format(value_si)})"
        return text

    def allowed(self) -> str:
        """The allowed range as text, e.g. ``"must be in [0 deg, 45 deg)"``."""
        has_lower, has_upper = math.isfinite(self.lower), math.isfinite(self.upper)
        if has_lower and has_upper:
            left = "[" if self.lower_inclusive else "("
            right = "]" if self.upper_inclusive else ")"
            text = f"must be in {left}{self.format(self.lower)}, {self.format(self.upper)}{right}"
        elif has_lower:
            text = f"must be {'>=' if self.lower_inclusive else '>'} {self.format(self.lower)}"
        elif has_upper:
            text = f"must be {'<=' if self.upper_inclusive else '<'} {self.format(self.upper)}"
        else:
            text = "must be finite"
        return f"{text} ({self.reason})" if self.reason else text

    def _in_bounds(self, values: Any) -> Any:
        ok = np.isfinite(values)
        if math.isfinite(self.lower):
            ok &= (values >= self.lower) if self.lower_inclusive else (values > self.lower)
        if math.isfinite(self.upper):
            ok &= (values <= self.upper) if self.upper_inclusive else (values < self.upper)
        return ok

    def check(self, value: Any) -> float:
        """Parse and validate one value.

        Parameters
        ----------
        value
            Number in ``unit`` or string with a unit.

        Returns
        -------
        float
            The value in ``unit``.

        Raises
        ------
        InputError
            If the value cannot be read, is not finite, or is out of bounds.
        """
        number = parse_quantity(value, self.unit, self.name)
        if not self._in_bounds(number):
            raise InputError(self.name, DisplayValue(self.describe(number)), self.allowed())
        return number + 0.0  # turns -0.0 into 0.0

    def check_array(self, values: Any) -> np.ndarray:
        """Parse and validate an array of values (numbers in ``unit`` or strings with units).

        Parameters
        ----------
        values
            Array-like of any shape.

        Returns
        -------
        numpy.ndarray
            New float array in ``unit``, same shape.

        Raises
        ------
        InputError
            Naming the first bad element, e.g. ``V[3] = 0 m/s: must be > 0 m/s (...)``.
        """
        try:
            raw = np.asarray(values)
        except (TypeError, ValueError):
            shown = DisplayValue(f"<{type(values).__name__}>")
            raise InputError(self.name, shown, "expected an array of numbers") from None
        if raw.dtype.kind in "iuf":
            out = raw.astype(float)
        elif raw.dtype.kind in "USO":
            out = np.empty(raw.shape)
            for index in np.ndindex(raw.shape):
                item = raw[index]
                item = str(item) if isinstance(item, np.str_) else item
                try:
                    out[index] = parse_quantity(item, self.unit, self.name)
                except InputError as err:
                    raise InputError(_label(self.name, index), err.value, err.allowed) from None
        else:
            shown = DisplayValue(f"<array of {raw.dtype}>")
            raise InputError(self.name, shown, f"expected numbers in {pretty_unit(self.unit)}")
        ok = self._in_bounds(out)
        if not ok.all():
            index = tuple(int(i) for i in np.argwhere(~ok)[0])
            bad = float(out[index])
            allowed = self.allowed() if math.isfinite(bad) else "must be finite"
            raise InputError(_label(self.name, index), DisplayValue(self.describe(bad)), allowed)
        return out + 0.0


def _label(name: str, index: tuple[int, ...]) -> str:
    return f"{name}[{', '.join(str(i) for i in index)}]"


_DEG = math.pi / 180.0
# The ranges are wide envelopes round real gears, from light aircraft to the largest
# transports, with a margin of about ten each way where the size of a gear sets the scale.
# They refuse impossible input; they do not judge a design.
_DAMPING = "0 is no damping; 1e7 N m s/rad is far above the critical damping 2√(k I) of real struts"
_INERTIA = ("the equation of motion is divided by it; about {lo} on light aircraft to {hi} "
            "for the bogies of the largest transports, with margin")
_STIFFNESS = "struts of light aircraft to the largest transports, with margin"

PARAM_SPECS: Mapping[str, ParamSpec] = MappingProxyType({
    s.name: s
    for s in (
        ParamSpec("e", "e", "caster length", "m", lower=0.0, upper=1.0,
                  reason="trails of real gears are centimetres to decimetres; 0 is no trail"),
        ParamSpec("lg", "lg", "gear height", "m", lower=0.1, upper=10.0,
                  reason="about 0.3 m on light aircraft to about 5 m on the largest "
                         "transports, with margin"),
        ParamSpec("k_psi", "kψ", "torsional stiffness of strut", "N*m/rad",
                  lower=1e2, upper=1e9, reason=_STIFFNESS),
        ParamSpec("c_psi", "cψ", "torsional damping of strut", "N*m*s/rad",
                  lower=0.0, upper=1e7, reason=_DAMPING),
        ParamSpec("Iz", "Iz", "moment of inertia of strut about Z", "kg*m**2",
                  lower=1e-2, upper=1e5,
                  reason=_INERTIA.format(lo="0.1 kg m²", hi="1e4 kg m²")),
        ParamSpec("k_delta", "kδ", "lateral bending stiffness of strut", "N*m/rad",
                  lower=1e3, upper=1e10, reason=_STIFFNESS),
        ParamSpec("c_delta", "cδ", "lateral bending damping of strut", "N*m*s/rad",
                  lower=0.0, upper=1e7, reason=_DAMPING),
        ParamSpec("Ix", "Ix", "moment of inertia of strut about X", "kg*m**2",
                  lower=1e-1, upper=1e6,
                  reason=_INERTIA.format(lo="1 kg m²", hi="1e5 kg m²")),
        ParamSpec("phi", "φ", "rake angle", "rad", display_unit="deg",
                  lower=0.0, upper=45.0 * _DEG, upper_inclusive=False,
                  reason="rake angles of real gears are a few degrees; e_eff grows with "
                         "tan φ"),
        ParamSpec("R", "R", "radius of nose wheel", "m", lower=0.05, upper=1.5,
                  reason="tail wheels of about 0.1 m to the largest aircraft tyres, 0.7 m "
                         "for a 1400×530R23, with margin"),
        ParamSpec("h", "h", "contact patch length", "m", lower=0.0, upper=1.5,
                  reason="patches of real tyres are centimetres to a few decimetres long; "
                         "0 is a point contact"),
        ParamSpec("c_lambda", "cλ", "damping coefficient of elastic tyre", "N*m**2/rad",
                  lower=0.0, upper=1e6,
                  reason="0 is no tread damping; 1e6 is over 1000 times Table 1's nose tyre"),
        ParamSpec("k_alpha", "kα", "self-aligning coefficient of tyre", "m/rad",
                  lower=0.0, upper=10.0,
                  reason="the largest aligning moment kα αm Fz/π is Fz times a pneumatic "
                         "trail, 5.6 cm for Table 1; 10 m/rad allows trails of metres"),
        ParamSpec("k_lambda", "kλ", "restoring coefficient of tyre", "1/rad",
                  lower=0.0, upper=5.0,
                  reason="the largest side force, 0.59 kλ Fz, cannot exceed the tyre's "
                         "friction, μ of about 1; 5 allows μ up to 3"),
        ParamSpec("L", "L", "relaxation length", "m", lower=0.02, upper=5.0,
                  reason="aircraft tyres relax over decimetres; the slip angle "
                         "α = atan(λ/L) and the tyre lag V/L divide by L"),
        ParamSpec("alpha_m", "αm", "self-aligning moment limit", "rad", display_unit="deg",
                  lower=1.0 * _DEG, upper=45.0 * _DEG,
                  reason="the aligning moment of real tyres peaks at a few degrees of slip, "
                         "at αm/2; M_Kα contains sin(α π/αm)"),
        # longitudinal (fore-aft) bending: Thota, Krauskopf & Lowenberg (2010)
        ParamSpec("k_beta", "kβ", "longitudinal bending stiffness of strut", "N*m/rad",
                  lower=1e3, upper=1e10, reason=_STIFFNESS),
        ParamSpec("c_beta", "cβ", "longitudinal bending damping of strut", "N*m*s/rad",
                  lower=0.0, upper=1e7, reason=_DAMPING),
        ParamSpec("Iy", "Iy", "moment of inertia of strut about Y", "kg*m**2",
                  lower=1e-1, upper=1e6,
                  reason=_INERTIA.format(lo="1 kg m²", hi="1e5 kg m²")),
        # torsional freeplay and the quadratic damper
        ParamSpec("psi_fp", "ψ_fp", "torsional freeplay (half-width of the dead band)", "rad",
                  display_unit="deg", lower=0.0, upper=10.0 * _DEG,
                  reason="worn torque links open a play of tenths of a degree to a few "
                         "degrees; 0 is no play"),
        ParamSpec("c2_psi", "c₂", "quadratic coefficient of the torsional damper",
                  "N*m*s**2/rad**2", lower=0.0, upper=1e7,
                  reason="orifice damping c₂ ψ̇ abs(ψ̇); 0 is a linear damper"),
        # magic-formula tyre (Pacejka)
        ParamSpec("mf_B", "B", "stiffness factor of the side force", "1/rad",
                  lower=0.0, upper=1e3, reason="B C D is the cornering stiffness per Fz"),
        ParamSpec("mf_C", "C", "shape factor of the side force", "1", lower=0.0, upper=3.0,
                  reason="about 1.3 for side forces of real tyres; C > 2 has more than one "
                         "peak"),
        ParamSpec("mf_mu", "μ", "peak side force per unit vertical force", "1",
                  lower=0.0, upper=3.0, reason="the friction coefficient, about 1 and at "
                  "most 3"),
        ParamSpec("mf_E", "E", "curvature factor of the side force", "1", lower=-10.0,
                  upper=1.0, reason="E > 1 makes the curve fold back"),
        ParamSpec("mf_Bm", "Bm", "stiffness factor of the aligning moment", "1/rad",
                  lower=0.0, upper=1e3, reason="Bm Cm t is the aligning stiffness per Fz"),
        ParamSpec("mf_Cm", "Cm", "shape factor of the aligning moment", "1", lower=0.0,
                  upper=3.0, reason="about 2.3 for aligning moments of real tyres"),
        ParamSpec("mf_t", "t", "peak aligning moment per unit vertical force", "m",
                  lower=0.0, upper=1.0, reason="a pneumatic trail, centimetres on real "
                  "tyres"),
        ParamSpec("mf_Em", "Em", "curvature factor of the aligning moment", "1",
                  lower=-10.0, upper=1.0, reason="E > 1 makes the curve fold back"),
    )
})
"""Gear parameters known to shimmylab: name -> :class:`ParamSpec`.  A model's gear has those
of :attr:`shimmylab.model.base.Model.parameters` (and the model's own specs)."""

OPERATING_SPECS: Mapping[str, ParamSpec] = MappingProxyType({
    "V": ParamSpec("V", "V", "forward velocity", "m/s", lower=0.1, upper=1e4,
                   reason="the tyre damping moment M_Dλ = cλ ψ̇ cos φ / V is proportional "
                          "to 1/V, meaningless for a gear slower than 0.1 m/s; 1e4 m/s is "
                          "far above any ground speed and leaves room for wide search "
                          "windows"),
    "Fz": ParamSpec("Fz", "Fz", "vertical force on the gear", "N", display_unit="kN",
                    lower=0.0, upper=1e7,
                    reason="the ground can only push on the tyre, 0 being a tyre that "
                           "touches unloaded; 10 MN exceeds the weight of the heaviest "
                           "aircraft, the 640 t An-225"),
})
"""Operating parameters: name -> :class:`ParamSpec`."""


@dataclass(frozen=True)
class Consistency:
    """A rule between two gear parameters: ``value(first) <= factor * value(second)``.

    Attributes
    ----------
    first, second
        Parameter names, e.g. ``"h"`` and ``"R"``.
    factor
        The largest allowed ratio first/second.
    relation
        The rule as printed, e.g. ``"2 R"``.
    reason
        Why physics requires it.
    """

    first: str
    second: str
    factor: float
    relation: str
    reason: str

    def check(self, values: Mapping[str, float]) -> None:
        """Raise InputError naming both parameters if the rule is broken."""
        a, b = values[self.first], values[self.second]
        if a <= self.factor * b:
            return
        first, second = PARAM_SPECS[self.first], PARAM_SPECS[self.second]
        limit = first.format(self.factor * b)
        bound = (f"{self.relation} = {limit}" if self.factor == 1.0 else
                 f"{self.relation} = {limit} with {self.second} = {second.format(b)}")
        raise InputError(self.first, DisplayValue(first.format(a)),
                         f"must be <= {bound} ({self.reason})")


CONSISTENCY: tuple[Consistency, ...] = (
    Consistency("h", "R", 2.0, "2 R", "half the contact patch, h/2, is a chord of the "
                "deflected wheel and cannot exceed its radius"),
    Consistency("L", "R", 2.0 * math.pi, "2π R", "the tyre's deflection relaxes within one "
                "revolution of the wheel"),
    Consistency("R", "lg", 1.0, "lg", "the wheel hangs below the strut's pivot, which is lg "
                "above the ground"),
    Consistency("e", "lg", 1.0, "lg", "the caster arm trails from the strut and is shorter "
                "than the gear is tall"),
)
"""Rules between gear parameters, checked when a :class:`Gear` is built."""

_GEAR_FIELDS = ("name", "model", "laws")


def _laws_of(data: Mapping[str, Any]) -> tuple[tuple[str, str], ...]:
    laws = data.get("laws", ())
    if isinstance(laws, Mapping):
        laws = tuple(laws.items())
    try:
        pairs = tuple((str(k), str(v)) for k, v in laws)
    except (TypeError, ValueError):
        raise InputError("laws", laws, "a mapping kind -> law name, e.g. "
                         "{'tyre': 'magic_formula'}") from None
    return tuple(sorted(pairs))


def model_of(model: str, laws: tuple[tuple[str, str], ...] = ()) -> Any:
    """The model instance a gear is validated against (memoised)."""
    return _model_of(model, laws)


@lru_cache(maxsize=64)
def _model_of(model: str, laws: tuple[tuple[str, str], ...]) -> Any:
    from shimmylab.model import get_model

    return get_model(model, **dict(laws))


def _law_hint(model: Any, key: str) -> str:
    """Which other law of the model's components reads ``key`` ('' if none)."""
    from shimmylab.model.components import LAWS

    for kind in model.laws:
        chosen = model.law(kind).name
        for name, cls in LAWS[kind].items():
            if name != chosen and key in cls.parameters:
                return (f" (a parameter of the {kind} law {name!r}, not of {chosen!r}: choose "
                        f"it with laws={{{kind!r}: {name!r}}} or a [{kind}] table)")
    return ""


def _checked_gear_data(data: Any) -> dict[str, Any]:
    """Validate constructor input of :class:`Gear`; returns name, model, laws, SI floats."""
    if isinstance(data, Gear):
        return {"name": data.name, "model": data.model, "laws": data.laws, **data.as_dict()}
    if not isinstance(data, Mapping):
        shown = DisplayValue(f"<{type(data).__name__}>")
        raise InputError("gear", shown, "expected a mapping of gear parameters")
    model_name = data.get("model", DEFAULT_MODEL)
    if not isinstance(model_name, str):
        raise InputError("model", model_name, "must be a string (a model name or path)")
    model = model_of(model_name, _laws_of(data))
    laws = model.variant
    specs = model.param_specs
    keys = (*_GEAR_FIELDS, *specs)
    for key in data:
        if key not in keys:
            allowed = ", ".join(keys)
            raise InputError(str(key), data[key], f"unknown parameter of a {model.label} gear"
                             f"{_law_hint(model, str(key))}; allowed: {allowed}")
    missing = [n for n in specs if n not in data]
    if missing:
        spec = specs[missing[0]]
        more = f" (also missing: {', '.join(missing[1:])})" if len(missing) > 1 else ""
        start = next(iter(model.presets), None)
        hint = (f"or start from a preset, e.g. preset({start!r}).replace(...)" if start else
                "model " + model.label + " has no preset: give every parameter")
        raise InputError(
            spec.name, DisplayValue("(missing)"),
            f"required: {spec.description} in {pretty_unit(spec.unit)}{more}; {hint}",
        )
    name = data.get("name", "custom")
    if not isinstance(name, str):
        raise InputError("name", name, "must be a string")
    out: dict[str, Any] = {"name": str(name), "model": model_name, "laws": laws}
    for key, spec in specs.items():
        out[key] = spec.check(data[key])
    for rule in CONSISTENCY:
        if rule.first in specs and rule.second in specs:
            rule.check(out)
    return out


def _unwrapped(exc: ValidationError) -> InputError:
    for error in exc.errors():
        inner = (error.get("ctx") or {}).get("error")
        if isinstance(inner, InputError):
            return inner
    first: dict[str, Any] = dict(exc.errors()[0]) if exc.errors() else {}
    where = ".".join(str(p) for p in first.get("loc", ())) or "gear"
    return InputError(where, first.get("input"), str(first.get("msg", "invalid value")))


DEFAULT_MODEL = "thota2009"


class Gear(BaseModel):
    """Parameters of one landing gear for one model, all SI; immutable and always valid.

    A gear names its model (``model``, default ``"thota2009"``; a registered name or an
    import path, see :func:`shimmylab.model.get_model`) and the laws it picks for the
    model's components (``laws``, e.g. ``{"tyre": "magic_formula"}``); its parameters are
    exactly those the model declares (:attr:`~shimmylab.model.base.Model.param_specs`),
    read as attributes (``gear.k_psi``).  Construct with keyword arguments, each a number in
    SI or a string with a unit, e.g. ``Gear(e="12 cm", phi="9 deg", ...)``; every parameter
    is required (start from a preset with :func:`preset` and :meth:`replace` to change a
    few).  Bad values raise :class:`~shimmylab.errors.InputError`; the rules between
    parameters (h <= 2R, L <= 2πR, R <= lg, e <= lg) are in :data:`CONSISTENCY`.
    """

    model_config = ConfigDict(frozen=True, extra="allow", strict=True)

    name: str = Field("custom", description="label of the gear (not a parameter)")
    model: str = Field(DEFAULT_MODEL, description="the model the parameters are for")
    laws: tuple[tuple[str, str], ...] = Field((), description="non-default component laws")

    def __init__(self, /, **data: Any) -> None:
        # The data is checked once, by _validate_input (pydantic runs it for __init__,
        # model_validate and model_validate_json alike); the InputError it raises reaches
        # the caller as is, not wrapped in a ValidationError.
        try:
            super().__init__(**data)
        except ValidationError as exc:
            raise _unwrapped(exc) from None

    @model_validator(mode="before")
    @classmethod
    def _validate_input(cls, data: Any) -> Any:
        return _checked_gear_data(data)

    @classmethod
    def model_validate(cls, obj: Any, **kwargs: Any) -> Gear:  # type: ignore[override]
        """As pydantic's, but bad input raises InputError instead of ValidationError."""
        try:
            return super().model_validate(obj, **kwargs)
        except ValidationError as exc:
            raise _unwrapped(exc) from None

    @classmethod
    def model_validate_json(cls, json_data: Any, **kwargs: Any) -> Gear:  # type: ignore[override]
        """As pydantic's, but bad input raises InputError instead of ValidationError."""
        try:
            return super().model_validate_json(json_data, **kwargs)
        except ValidationError as exc:
            raise _unwrapped(exc) from None

    @classmethod
    def from_values(cls, values: Mapping[str, Any] | None = None, /, **kw: Any) -> Gear:
        """Build a gear from a mapping and/or keywords (keywords win).

        Parameters
        ----------
        values
            Parameter name -> number (SI) or string with a unit; may include ``name``,
            ``model`` and ``laws``.
        **kw
            More parameters, same form.

        Returns
        -------
        Gear

        Raises
        ------
        InputError
            For unknown names, missing parameters or bad values.
        """
        return cls(**{**(values or {}), **kw})

    def replace(self, **changes: Any) -> Gear:
        """A copy with some parameters changed (numbers in SI or strings with units).

        The name, model and laws are kept unless among the changes; when ``model`` or
        ``laws`` changes, the values the new model or law does not read are dropped (and
        those it needs but the gear lacks must be among the changes).

        Raises
        ------
        InputError
            For unknown names or bad values.
        """
        values = self.as_dict()
        if "model" in changes or "laws" in changes:
            # another model or law: keep the values the new one reads, drop the others
            target = model_of(changes.get("model", self.model),
                              _laws_of({"laws": changes.get("laws", self.laws)}))
            values = {k: v for k, v in values.items() if k in target.param_specs}
        return type(self)(**{"name": self.name, "model": self.model, "laws": self.laws,
                             **values, **changes})

    def model_copy(self, *, update: Mapping[str, Any] | None = None, deep: bool = False) -> Gear:
        """A copy; changes in ``update`` are validated as in :meth:`replace`."""
        if update:
            return self.replace(**update)
        return super().model_copy(deep=deep)

    def __hash__(self) -> int:
        # pydantic's hash of a frozen model covers the declared fields only (not the
        # parameters): equal gears hash equal, and gears that differ in a value hash apart
        return hash((self.name, self.model, self.laws, tuple(self.as_dict().items())))

    def as_dict(self) -> dict[str, float]:
        """The parameters (SI) in the model's order, without name, model and laws."""
        extra = self.__pydantic_extra__ or {}
        return dict(extra)

    def for_model(self) -> Any:
        """The model instance this gear is for (its laws chosen)."""
        return model_of(self.model, self.laws)

    def __getattr__(self, key: str) -> Any:
        extra = self.__dict__.get("__pydantic_extra__") or {}
        if key in extra:
            return extra[key]
        try:
            return super().__getattr__(key)  # type: ignore[misc]
        except AttributeError:
            raise AttributeError(f"gear {self.name!r} ({self.model}) has no parameter "
                                 f"{key!r}") from None

    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError(f"Gear is immutable; use gear.replace({key}=...) for a changed copy")

    def __delattr__(self, key: str) -> None:
        raise AttributeError("Gear is immutable")


class _Presets(Mapping[str, Gear]):
    """Named gears of every built-in model (see each model's ``presets``), built on use."""

    def __init__(self) -> None:
        self._gears: dict[str, Gear] = {}
        self._owners: dict[str, str] | None = None

    def _names(self) -> dict[str, str]:
        """Preset name → its model's name (the registry and the presets are class data:
        read once)."""
        if self._owners is None:
            from shimmylab.model import MODELS, model_class

            self._owners = {}
            for model in MODELS:
                for name in model_class(model).presets:
                    self._owners.setdefault(name, model)
        return self._owners

    def __getitem__(self, name: str) -> Gear:
        if name not in self._gears:
            from shimmylab.model import model_class

            model = self._names()[name]
            values = model_class(model).presets[name]
            self._gears[name] = Gear(name=name, model=model, **values)
        return self._gears[name]

    def __iter__(self):  # type: ignore[no-untyped-def]
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())


PRESETS: Mapping[str, Gear] = _Presets()
"""Named gears: name -> :class:`Gear` (the presets of the built-in models)."""


def preset(name: str) -> Gear:
    """The preset gear of that name (see :data:`PRESETS`).

    Raises
    ------
    InputError
        If there is no such preset; the message lists the available ones.
    """
    if not isinstance(name, str) or name not in PRESETS:
        raise InputError("preset", name, f"unknown preset; available: {', '.join(PRESETS)}")
    return PRESETS[name]


def default_gear(model: Any) -> Gear:
    """The first preset of ``model`` (a model instance), with its laws.

    Raises
    ------
    InputError
        If the model has no preset (a gear file must then give every parameter).
    """
    if not model.presets:
        raise InputError("gear", DisplayValue("(none)"), f"model {model.label} has no preset: "
                         "give a gear file with every parameter")
    key = (type(model), _registered_name(model), model.variant)
    gear = _DEFAULT_GEARS.get(key)
    if gear is None:  # gears are frozen: one per model class and choice of laws
        name = next(iter(model.presets))
        specs = model.param_specs
        gear = Gear(name=name, model=_registered_name(model), laws=model.variant,
                    **{k: v for k, v in model.presets[name].items() if k in specs})
        _DEFAULT_GEARS[key] = gear
    return gear


_DEFAULT_GEARS: dict[tuple[Any, ...], Gear] = {}


def _registered_name(model: Any) -> str:
    return getattr(model, "import_name", None) or model.name


def check_operating_point(V: Any, Fz: Any) -> tuple[float, float]:
    """Validate one operating point.

    Parameters
    ----------
    V
        Forward velocity, m/s (number) or string with a unit, e.g. ``"90 m/s"``; in
        [0.1, 1e4] m/s.
    Fz
        Vertical force, N (number) or string with a unit, e.g. ``"150 kN"``; in [0, 10 MN].

    Returns
    -------
    tuple of float
        ``(V, Fz)`` in m/s and N.

    Raises
    ------
    InputError
        For bad values; V below 0.1 m/s is refused because the tyre damping moment scales
        with 1/V.
    """
    return OPERATING_SPECS["V"].check(V), OPERATING_SPECS["Fz"].check(Fz)


def check_speeds(values: Any) -> np.ndarray:
    """Validate an array of forward velocities (m/s, or strings with units), each in
    :data:`OPERATING_SPECS` ``["V"]``.

    Returns a new float array in m/s; raises InputError naming the first bad element.
    """
    return OPERATING_SPECS["V"].check_array(values)


def check_forces(values: Any) -> np.ndarray:
    """Validate an array of vertical forces (N, or strings with units), each in
    :data:`OPERATING_SPECS` ``["Fz"]``.

    Returns a new float array in N; raises InputError naming the first bad element.
    """
    return OPERATING_SPECS["Fz"].check_array(values)


def check_window(name: str, window: Any, what: str = "a window") -> tuple[float, float]:
    """A window ``(start, stop)`` of a gear or operating parameter: both ends in the
    parameter's range (:data:`PARAM_SPECS`, :data:`OPERATING_SPECS`), start below stop.

    Returns the two ends as floats (in the SI unit); raises InputError naming ``name``.
    """
    spec = OPERATING_SPECS.get(name) or PARAM_SPECS.get(name)
    try:
        lo, hi = (float(x) for x in window)
    except (TypeError, ValueError):
        raise InputError(name, window, f"{what} (start, stop)") from None
    if spec is not None:
        spec.check(lo)
        spec.check(hi)
    elif not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(name, window, f"{what} of finite numbers")
    if not lo < hi:
        raise InputError(name, window, f"{what} with start below stop")
    return lo, hi
