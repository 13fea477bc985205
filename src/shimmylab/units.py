"""Parsing and formatting of physical quantities given by users.

Values are numbers (taken as already in the SI unit asked for) or strings such as
``"150 kN"``, ``"9 deg"`` or ``"3.8e5 N m/rad"``.  Strings with a unit are converted with
pint, which is imported only when such a string is met, so importing this module stays cheap.
Angles are dimensionless in pint: ``"9 deg"`` gives 0.157 rad and a plain ``"0.1"`` is 0.1 rad.

Every rejection raises :class:`shimmylab.errors.InputError` with a one-line message naming the
parameter, the value given and what is allowed.
"""

from __future__ import annotations

import math
import numbers
import re
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any

from shimmylab.errors import InputError

if TYPE_CHECKING:
    import pint

__all__ = [
    "DISPLAY_SCALES",
    "STATE_DISPLAY",
    "DisplayValue",
    "UNITS",
    "UnitInfo",
    "describe_unit",
    "display_scale",
    "format_number",
    "format_quantity",
    "key_suffix",
    "parse_assignments",
    "parse_quantity",
    "parse_range",
    "pretty_unit",
    "state_scale",
]


@dataclass(frozen=True)
class UnitInfo:
    """What an SI unit measures, for messages and tables.

    Attributes
    ----------
    dimension
        Human description with article, e.g. ``"a force"``.
    pretty
        The unit as printed for humans, e.g. ``"N m/rad"``.
    example
        A valid input string, e.g. ``"150 kN"``.
    """

    dimension: str
    pretty: str
    example: str


#: SI unit string (as used in parameter specifications) -> description.
UNITS: dict[str, UnitInfo] = {
    "1": UnitInfo("a pure number", "", "0.5"),
    "m": UnitInfo("a length", "m", "0.12 m"),
    "s": UnitInfo("a time", "s", "2 s"),
    "Hz": UnitInfo("a frequency", "Hz", "10 Hz"),
    "kg": UnitInfo("a mass", "kg", "100 kg"),
    "N": UnitInfo("a force", "N", "150 kN"),
    "N*m": UnitInfo("a moment", "N m", "2 kN m"),
    "m/s": UnitInfo("a speed", "m/s", "90 m/s"),
    "rad": UnitInfo("an angle", "rad", "9 deg"),
    "rad/s": UnitInfo("an angular velocity", "rad/s", "1 rad/s"),
    "N*m/rad": UnitInfo("a rotational stiffness", "N m/rad", "3.8e5 N m/rad"),
    "N*m*s/rad": UnitInfo("a rotational damping", "N m s/rad", "300 N m s/rad"),
    "kg*m**2": UnitInfo("a moment of inertia", "kg m²", "100 kg m^2"),
    "N*m**2/rad": UnitInfo("a tyre damping coefficient", "N m²/rad", "570 N m^2/rad"),
    "m/rad": UnitInfo("a length per angle", "m/rad", "1 m/rad"),
    "1/rad": UnitInfo("a coefficient per angle", "1/rad", "0.002 1/rad"),
    "Pa": UnitInfo("a stress", "Pa", "1103 MPa"),
}

#: The one table of display units: display unit -> (SI unit, size of one display unit in SI
#: units).  These are converted without pint, both ways (parsing "150 kN", showing a value in
#: kN); modules that scale values for tables and plots take their factors from here
#: (:func:`display_scale`, :func:`state_scale`).
DISPLAY_SCALES: dict[str, tuple[str, float]] = {
    "kN": ("N", 1e3),
    "MN": ("N", 1e6),
    "deg": ("rad", math.pi / 180.0),
    "mm": ("m", 1e-3),
    "cm": ("m", 1e-2),
    "km/h": ("m/s", 1.0 / 3.6),
    "kN*m/rad": ("N*m/rad", 1e3),
    "kN*m": ("N*m", 1e3),
    "MPa": ("Pa", 1e6),
    "GPa": ("Pa", 1e9),
}

#: How states are shown in time series: SI unit -> display unit (angles in degrees, lengths
#: in millimetres).
STATE_DISPLAY: dict[str, str] = {"rad": "deg", "m": "mm"}


def display_scale(display_unit: str | None) -> float:
    """Size of one ``display_unit`` in its SI unit (``1e3`` for ``"kN"``, π/180 for
    ``"deg"``); 1.0 for None, an SI unit or a unit not in :data:`DISPLAY_SCALES`.
    Divide an SI value by it to show it in ``display_unit``."""
    return DISPLAY_SCALES.get(display_unit or "", ("", 1.0))[1]


def key_suffix(unit: str) -> str:
    """The suffix of a JSON key for a value in the SI ``unit``: ``m/s`` → ``m_s``,
    ``N*m*s/rad`` → ``N_m_s_rad``, ``kg*m**2`` → ``kg_m2``, ``1/s`` → ``1_s``; ``1`` for no
    unit."""
    text = str(unit).strip().replace(" ", "*")
    if text in ("", "1", "-"):
        return "1"
    return text.replace("**", "").replace("*", "_").replace("/", "_")


def state_scale(unit: str) -> tuple[float, str]:
    """Factor (SI value times factor = shown value) and unit label of a state in SI
    ``unit``, as :data:`STATE_DISPLAY` shows it: ``(180/π, "deg")`` for ``"rad"``,
    ``(1e3, "mm")`` for ``"m"``, ``(1.0, unit)`` otherwise."""
    shown = STATE_DISPLAY.get(unit)
    if shown is None:
        return 1.0, unit
    return 1.0 / display_scale(shown), shown

# ASCII digits only: Python's float() takes any Unicode digit ("１２"), TOML and most tools do not
_NUMBER = re.compile(
    r"""\s*(?P<num>[+-]?(?:(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?
                     |(?:inf(?:inity)?|nan)(?![^\W\d]))
        )\s*(?P<unit>.*?)\s*\Z""",
    re.VERBOSE | re.IGNORECASE | re.DOTALL,
)
# A unit expression: names (letters, µ, Ω, °) with optional small integer exponents, joined by
# spaces, '*', '·' or '/', optionally led by '1/' or '/'.  Numbers other than exponents and
# parentheses are refused, so nothing costly is ever handed to pint's expression parser.
_TERM = r"(?:[^\W\d]|°)+(?:\s*(?:\^|\*\*)\s*[+-]?\d{1,2}|[²³])?"
_UNIT_EXPR = re.compile(rf"(?:1\s*/\s*|/\s*)?{_TERM}(?:(?:\s*[*/·]\s*|\s+){_TERM})*\Z")
_MAX_TEXT = 200  # longer input strings are refused outright
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


class DisplayValue(str):
    """Text shown as is in error messages: its ``repr`` is the text itself, without quotes.

    Used to report a value with its unit, e.g. ``phi = 0.9 rad (51.57 deg): ...``.
    """

    __slots__ = ()

    def __repr__(self) -> str:
        return str.__str__(self)


def describe_unit(unit: str) -> UnitInfo:
    """Description of an SI unit string; a generic one for units not in :data:`UNITS`."""
    info = UNITS.get(unit)
    if info is None:
        text = unit.replace("**", "^").replace("*", " ").strip()
        if text in ("", "1"):  # dimensionless
            return UNITS["1"]
        return UnitInfo("a quantity", text, f"1 {text}")
    return info


def pretty_unit(unit: str) -> str:
    """A unit string as printed for humans, e.g. ``"N*m/rad"`` -> ``"N m/rad"``."""
    if unit in UNITS:
        return UNITS[unit].pretty
    if unit in DISPLAY_SCALES:
        return unit.replace("*", " ")
    return describe_unit(unit).pretty


def _expected(unit: str) -> str:
    info = describe_unit(unit)
    where = f" in {info.pretty}" if info.pretty else ""
    return f"expected {info.dimension}{where}, e.g. {info.example!r}"


@cache
def _registry() -> pint.UnitRegistry:
    """pint's registry, built without its disk cache: that cache is a pickle (code, were
    someone else able to write it) written without a rename, so two processes building it
    at once could read half a file.  Only units outside the fast path need it (0.5 s more
    once per process)."""
    import pint

    return pint.UnitRegistry(cache_folder=None)


def _finite(number: float, name: str, value: object, unit: str) -> float:
    if not math.isfinite(number):
        raise InputError(name, value, f"must be a finite number; {_expected(unit)}")
    return number


def parse_quantity(value: Any, unit: str, name: str) -> float:
    """Magnitude of a user-given quantity in an SI unit.

    Parameters
    ----------
    value
        A number (int or float, taken as already in ``unit``) or a string: a plain number
        (SI) or a number followed by a unit, e.g. ``"150 kN"``, ``"9 deg"``, ``"3.8e5 N m/rad"``.
    unit
        Target SI unit, pint syntax, e.g. ``"N*m/rad"``.
    name
        Parameter name used in error messages.

    Returns
    -------
    float
        The magnitude in ``unit``; always finite.

    Raises
    ------
    InputError
        For bools, non-numbers, unparseable text, unknown units, a wrong dimension, NaN or
        infinite values.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real | str):
        raise InputError(name, value, f"must be a number or a string; {_expected(unit)}")
    if not isinstance(value, str):
        try:
            number = float(value)
        except (OverflowError, TypeError, ValueError):
            shown = DisplayValue(f"<{type(value).__name__} out of the float range>")
            raise InputError(name, shown, f"not a usable number; {_expected(unit)}") from None
        return _finite(number, name, value, unit)
    if len(value) > _MAX_TEXT:
        shown = DisplayValue(f"{value[:40]!r}... ({len(value)} characters)")
        raise InputError(name, shown, f"text too long; {_expected(unit)}")

    match = _NUMBER.match(value)
    if match is None:
        raise InputError(name, value, f"not a number with an optional unit; {_expected(unit)}")
    number = _finite(float(match["num"]), name, value, unit)
    unit_text = match["unit"]
    if not unit_text:
        return number
    if _UNIT_EXPR.match(unit_text) is None:
        raise InputError(name, value, f"cannot read the unit {unit_text!r}; {_expected(unit)}")
    return _finite(_convert(number, unit_text, unit, name, value), name, value, unit)


def _fast_factor(unit_text: str, unit: str) -> float | None:
    """Conversion factor for the common cases (the SI unit itself, or a display unit of the
    table) without loading pint, whose registry takes most of a second to build."""
    text = re.sub(r"\s*([*/·])\s*", r"\1", unit_text.strip())
    text = re.sub(r"\s+", "*", text).replace("·", "*").replace("^", "**")
    if text == unit:
        return 1.0
    target, factor = DISPLAY_SCALES.get(text, (None, 0.0))
    return factor if target == unit else None


def _convert(number: float, unit_text: str, unit: str, name: str, value: str) -> float:
    fast = _fast_factor(unit_text, unit)
    if fast is not None:
        return number * fast
    import pint

    text = unit_text.replace("·", "*")
    if text.startswith("/"):
        text = "1" + text
    ureg = _registry()
    try:
        quantity = ureg.Quantity(number, text)
    except pint.UndefinedUnitError:
        raise InputError(name, value, f"unknown unit {unit_text!r}; {_expected(unit)}") from None
    except Exception:  # whatever pint cannot make sense of is a bad input, not a crash
        allowed = f"cannot read the unit {unit_text!r}; {_expected(unit)}"
        raise InputError(name, value, allowed) from None
    try:
        return float(quantity.to(unit).magnitude)
    except pint.DimensionalityError:
        got = str(quantity.dimensionality)
        raise InputError(name, value, f"{_expected(unit)} (got {got})") from None
    except Exception:
        raise InputError(name, value, f"cannot convert to {unit}; {_expected(unit)}") from None


def parse_range(
    text: str, unit: str, name: str, *, default_num: int | None = None,
    max_num: int | None = None,
) -> tuple[float, float, int | None]:
    """Read a range ``"start:stop[:num]"``, each bound optionally with a unit.

    Parameters
    ----------
    text
        E.g. ``"1:250:400"``, ``"10kN:700kN:400"``, ``"0.5:300"``.
    unit
        SI unit of the bounds, pint syntax, e.g. ``"N"``.
    name
        Parameter name used in error messages.
    default_num
        Number of points returned when ``text`` gives none.
    max_num
        Largest number of points (a work limit); default
        :data:`shimmylab.limits.MAX_RANGE_POINTS`.  It is checked on the text, before the
        count is converted.

    Returns
    -------
    tuple
        ``(start, stop, num)``: bounds in ``unit`` and the number of points (or
        ``default_num``).

    Raises
    ------
    InputError
        If there are not 2 or 3 fields, a bound is bad (see :func:`parse_quantity`),
        ``start >= stop``, or ``num`` is not an integer in ``[2, max_num]``.
    """
    from shimmylab.limits import MAX_RANGE_POINTS

    form = f"expected 'start:stop' or 'start:stop:num', e.g. {_range_example(unit)!r}"
    if not isinstance(text, str):
        raise InputError(name, text, form)
    if len(text) > 2 * _MAX_TEXT:
        shown = DisplayValue(f"{text[:40]!r}... ({len(text)} characters)")
        raise InputError(name, shown, f"text too long; {form}")
    fields = text.split(":")
    if len(fields) not in (2, 3):
        raise InputError(name, text, form)
    bounds = []
    for label, field in zip(("start", "stop"), fields[:2], strict=True):
        try:
            bounds.append(parse_quantity(field.strip(), unit, name))
        except InputError as err:
            allowed = f"range {label} {field.strip()!r}: {err.allowed}"
            raise InputError(name, text, allowed) from None
    start, stop = bounds
    if not start < stop:
        raise InputError(name, text, f"range start must be below stop; {form}")
    num = default_num
    if len(fields) == 3:
        high = MAX_RANGE_POINTS if max_num is None else int(max_num)
        count = fields[2].strip()
        allowed = f"number of points {count!r} must be an integer in [2, {high}]"
        if re.fullmatch(r"\+?\d+", count) is None:
            raise InputError(name, text, allowed)
        digits = count.lstrip("+").lstrip("0") or "0"
        if len(digits) > len(str(high)) or int(digits) > high:
            raise InputError(name, text, f"{allowed} (at most {high} points: work limit)")
        if int(digits) < 2:
            raise InputError(name, text, allowed)
        num = int(digits)
    return start, stop, num


def _range_example(unit: str) -> str:
    example = describe_unit(unit).example
    match = _NUMBER.match(example)
    if match is None or not match["unit"]:
        return "1:100:200"
    suffix = match["unit"].replace(" ", "")
    return f"0{suffix}:{example.replace(' ', '')}:200"


def parse_assignments(text: str, name: str) -> dict[str, str]:
    """Read comma-separated ``key=value`` pairs; values are kept as text.

    Parameters
    ----------
    text
        E.g. ``"psi=0.01,delta=0.001"`` or ``"psi=0.5deg"``; empty text gives ``{}``.
    name
        Option name used in error messages.

    Returns
    -------
    dict
        Key -> value text (stripped), in the order given.

    Raises
    ------
    InputError
        For an item without ``=``, an empty key or value, a key that is not an identifier, or
        a key given twice.
    """
    form = "expected comma-separated key=value pairs, e.g. 'psi=0.01,delta=0.5deg'"
    if not isinstance(text, str):
        raise InputError(name, text, form)
    out: dict[str, str] = {}
    if not text.strip():
        return out
    for item in text.split(","):
        key, sep, val = item.partition("=")
        key, val = key.strip(), val.strip()
        if not sep or not val or _NAME.match(key) is None:
            raise InputError(name, text, f"bad item {item.strip()!r}; {form}")
        if key in out:
            raise InputError(name, text, f"key {key!r} given twice; {form}")
        out[key] = val
    return out


def format_number(value: float, digits: int = 4) -> str:
    """A number with ``digits`` significant digits, exponent written short (``"3.8e5"``)."""
    text = f"{value:.{digits}g}"
    if "e" in text:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}e{int(exponent)}"
    return text


def format_quantity(
    value_si: float, unit: str, *, display_unit: str | None = None, digits: int = 4
) -> str:
    """Format an SI value for tables and messages.

    Parameters
    ----------
    value_si
        Value in ``unit``.
    unit
        SI unit, pint syntax, e.g. ``"N"``.
    display_unit
        Unit to show, e.g. ``"kN"``; default ``unit``.
    digits
        Significant digits.

    Returns
    -------
    str
        E.g. ``"150 kN"`` for ``format_quantity(150000, "N", display_unit="kN")``.
    """
    shown = unit if display_unit is None else display_unit
    if shown == unit:
        number = value_si
    elif DISPLAY_SCALES.get(shown, ("", 0.0))[0] == unit:
        number = value_si / DISPLAY_SCALES[shown][1]
    else:
        number = float(_registry().Quantity(value_si, unit).to(shown).magnitude)
    text = format_number(number, digits)
    label = pretty_unit(shown)
    return f"{text} {label}" if label else text
