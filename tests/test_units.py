"""Tests of shimmylab.units: parsing and formatting of quantities."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shimmylab.errors import InputError
from shimmylab.units import (
    UNITS,
    format_quantity,
    parse_assignments,
    parse_quantity,
    parse_range,
)

DEG = math.pi / 180.0


def _one_line_naming(err: InputError, name: str) -> None:
    text = str(err)
    assert "\n" not in text and "\r" not in text
    assert text.startswith(f"{name} = ")


# ------------------------------------------------------------------ parse_quantity examples
@pytest.mark.parametrize(
    ("value", "unit", "expected"),
    [
        (40, "m", 40.0),
        (2.5, "m", 2.5),
        ("40", "m", 40.0),
        ("150 kN", "N", 150e3),
        ("150kN", "N", 150e3),
        ("9 deg", "rad", 9 * DEG),
        ("0.1", "rad", 0.1),
        ("0.12 m", "m", 0.12),
        ("12 cm", "m", 0.12),
        ("3.8e5 N m/rad", "N*m/rad", 3.8e5),
        ("300 N*m*s/rad", "N*m*s/rad", 300.0),
        ("570 N m^2/rad", "N*m**2/rad", 570.0),
        ("100 kg m²", "kg*m**2", 100.0),
        ("0.002 1/rad", "1/rad", 0.002),
        ("0.002 /rad", "1/rad", 0.002),
        ("90 km/h", "m/s", 25.0),
        ("  -3.5e-2 m  ", "m", -0.035),
        (".5", "m", 0.5),
    ],
)
def test_parse_quantity_examples(value: object, unit: str, expected: float) -> None:
    assert parse_quantity(value, unit, "x") == pytest.approx(expected, rel=1e-12)


def test_parse_quantity_returns_float() -> None:
    assert type(parse_quantity(40, "m", "x")) is float
    assert type(parse_quantity("150 kN", "N", "x")) is float


@pytest.mark.parametrize(
    "value",
    ["", "abc", "kN", "1..2", "150 kN kN", "5 (m)", "5 foo", "1/0", "2**1000", "5 m 5",
     "9**9**9 m", "150 kN\n2", None, [1.0], object(), 10**400, "1" * 500],
)
def test_parse_quantity_rejects_junk(value: object) -> None:
    with pytest.raises(InputError) as info:
        parse_quantity(value, "N", "Fz")
    _one_line_naming(info.value, "Fz")


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), "nan", "inf",
                                   "-inf", "NaN kN", "Infinity", "1e400", "1e308 kN"])
def test_parse_quantity_rejects_non_finite(value: object) -> None:
    with pytest.raises(InputError, match="finite") as info:
        parse_quantity(value, "N", "Fz")
    _one_line_naming(info.value, "Fz")


@pytest.mark.parametrize("value", [True, False])
def test_parse_quantity_rejects_bool(value: bool) -> None:
    with pytest.raises(InputError) as info:
        parse_quantity(value, "N", "Fz")
    _one_line_naming(info.value, "Fz")


def test_wrong_dimension_message() -> None:
    with pytest.raises(InputError) as info:
        parse_quantity("150 kg", "N", "Fz")
    assert str(info.value) == "Fz = '150 kg': expected a force in N, e.g. '150 kN' (got [mass])"
    assert info.value.parameter == "Fz"
    assert info.value.value == "150 kg"


def test_import_does_not_load_pint() -> None:
    code = (
        "import sys, shimmylab.units as u\n"
        "u.parse_quantity('40', 'm', 'x'); u.parse_quantity(3.0, 'm', 'x')\n"
        "u.parse_range('1:250:400', 'm/s', 'V')\n"
        "u.format_quantity(150e3, 'N', display_unit='kN')\n"
        "assert 'pint' not in sys.modules\n"
        "u.parse_quantity('150 kN', 'N', 'x'); u.parse_quantity('9 deg', 'rad', 'x')\n"
        "assert 'pint' not in sys.modules\n"
        "u.parse_quantity('30 lbf', 'N', 'x')\n"
        "assert 'pint' in sys.modules\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    subprocess.run([sys.executable, "-c", code], check=True, env=env)


def test_unit_table_entries_parse() -> None:
    for unit, info in UNITS.items():
        assert math.isfinite(parse_quantity(info.example, unit, "x"))
        assert info.dimension.startswith(("a ", "an "))


# ------------------------------------------------------------------ parse_range
@pytest.mark.parametrize(
    ("text", "unit", "expected"),
    [
        ("1:250:400", "m/s", (1.0, 250.0, 400)),
        ("10kN:700kN:400", "N", (1e4, 7e5, 400)),
        ("0.5:300", "m/s", (0.5, 300.0, None)),
        ("0kN:700kN", "N", (0.0, 7e5, None)),
        (" 1 : 2 : 3 ", "m", (1.0, 2.0, 3)),
        ("0:10 deg:5", "rad", (0.0, 10 * DEG, 5)),
    ],
)
def test_parse_range_examples(text: str, unit: str, expected: tuple) -> None:
    start, stop, num = parse_range(text, unit, "x")
    assert start == pytest.approx(expected[0], rel=1e-12)
    assert stop == pytest.approx(expected[1], rel=1e-12)
    assert num == expected[2]


def test_parse_range_default_num() -> None:
    assert parse_range("1:2", "m", "x", default_num=50) == (1.0, 2.0, 50)
    assert parse_range("1:2:7", "m", "x", default_num=50) == (1.0, 2.0, 7)


@pytest.mark.parametrize(
    "text",
    ["", "1", "1:2:3:4", "5:1", "1:1", "1:2:1", "1:2:0", "1:2:-3", "1:2:2.5", "1:2:x",
     "1:2:", "1kg:2kN", "a:b", "nan:5", "1:inf", ":", "1:2:1e3"],
)
def test_parse_range_rejects(text: str) -> None:
    with pytest.raises(InputError) as info:
        parse_range(text, "N", "Fz")
    _one_line_naming(info.value, "Fz")


# ------------------------------------------------------------------ parse_assignments
def test_parse_assignments() -> None:
    assert parse_assignments("psi=0.01,delta=0.001", "x0") == {"psi": "0.01", "delta": "0.001"}
    assert parse_assignments("psi=0.5deg", "x0") == {"psi": "0.5deg"}
    assert parse_assignments(" psi = 0.5 deg , lam=1 mm ", "x0") == {"psi": "0.5 deg",
                                                                        "lam": "1 mm"}
    assert parse_assignments("", "x0") == {}


@pytest.mark.parametrize("text", ["psi", "=1", "psi=", "psi=1,", "psi=1,,d=2", "1a=3",
                                  "psi=1,psi=2", "p s=1"])
def test_parse_assignments_rejects(text: str) -> None:
    with pytest.raises(InputError) as info:
        parse_assignments(text, "x0")
    _one_line_naming(info.value, "x0")


# ------------------------------------------------------------------ format_quantity
def test_format_quantity() -> None:
    assert format_quantity(150000.0, "N", display_unit="kN") == "150 kN"
    assert format_quantity(0.15707963267948966, "rad", display_unit="deg") == "9 deg"
    assert format_quantity(3.8e5, "N*m/rad") == "3.8e5 N m/rad"
    assert format_quantity(0.12, "m") == "0.12 m"
    assert format_quantity(1.0, "m", display_unit="mm") == "1000 mm"
    assert format_quantity(25.0, "m/s", display_unit="km/h") == "90 km/h"
    assert format_quantity(123456.0, "N", display_unit="kN", digits=6) == "123.456 kN"


# ------------------------------------------------------------------ properties
_PREFIXES = {"k": 1e3, "M": 1e6, "m": 1e-3}
_finite_floats = st.floats(min_value=-1e250, max_value=1e250, allow_nan=False).filter(
    lambda x: x == 0.0 or abs(x) > 1e-250
)


@settings(max_examples=300, deadline=None, database=None)
@given(x=_finite_floats, prefix=st.sampled_from(sorted(_PREFIXES)),
       base=st.sampled_from(["N", "m", "s"]), space=st.sampled_from(["", " "]))
def test_prefixed_value_scales(x: float, prefix: str, base: str, space: str) -> None:
    got = parse_quantity(f"{x!r}{space}{prefix}{base}", base, "x")
    expected = x * _PREFIXES[prefix]
    assert got == pytest.approx(expected, rel=1e-12, abs=0.0)


@settings(max_examples=200, deadline=None, database=None)
@given(x=_finite_floats)
def test_plain_numbers_are_si(x: float) -> None:
    assert parse_quantity(repr(x), "N", "x") == x
    assert parse_quantity(x, "N", "x") == x


_unit_alphabet = "0123456789.eE+-: kNMmradegs/*^()_°²·,=\t\nxyzinfaINF"
_texts = st.one_of(st.text(max_size=30), st.text(alphabet=_unit_alphabet, max_size=30))


@settings(max_examples=500, deadline=None, database=None)
@given(text=_texts, unit=st.sampled_from(sorted(UNITS)))
def test_any_text_parses_or_input_error(text: str, unit: str) -> None:
    try:
        value = parse_quantity(text, unit, "param")
    except InputError as err:
        _one_line_naming(err, "param")
    else:
        assert isinstance(value, float) and math.isfinite(value)


@settings(max_examples=500, deadline=None, database=None)
@given(text=_texts, unit=st.sampled_from(["N", "m/s", "rad"]))
def test_any_range_parses_or_input_error(text: str, unit: str) -> None:
    try:
        start, stop, num = parse_range(text, unit, "param")
    except InputError as err:
        _one_line_naming(err, "param")
    else:
        assert math.isfinite(start) and math.isfinite(stop) and start < stop
        assert num is None or num >= 2


@settings(max_examples=200, deadline=None, database=None)
@given(text=_texts)
def test_any_assignments_parse_or_input_error(text: str) -> None:
    try:
        out = parse_assignments(text, "param")
    except InputError as err:
        _one_line_naming(err, "param")
    else:
        assert all(k.isidentifier() and v for k, v in out.items())


_WRONG = {"N": ["kg", "m", "s", "N m", "Pa"], "m": ["kg", "N", "s", "m^2", "m/s"],
          "N*m/rad": ["kg", "N", "N m s", "kg m^2"], "m/s": ["m", "s", "N", "m/s^2"],
          "rad": ["m", "s", "kN", "rad/s"]}


@settings(max_examples=200, deadline=None, database=None)
@given(x=_finite_floats, unit=st.sampled_from(sorted(_WRONG)), data=st.data())
def test_wrong_dimension_always_input_error(x: float, unit: str, data: st.DataObject) -> None:
    wrong = data.draw(st.sampled_from(_WRONG[unit]))
    with pytest.raises(InputError) as info:
        parse_quantity(f"{x!r} {wrong}", unit, "param")
    _one_line_naming(info.value, "param")
    assert UNITS[unit].dimension in str(info.value)
