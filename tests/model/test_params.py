"""Tests of shimmylab.model.params: gear validation, presets and operating points."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shimmylab.errors import InputError
from shimmylab.model.params import (
    OPERATING_SPECS,
    PARAM_SPECS,
    PRESETS,
    Gear,
    ParamSpec,
    check_forces,
    check_operating_point,
    check_speeds,
    preset,
)

DEG = math.pi / 180.0

TABLE_1 = {
    "e": 0.12,
    "lg": 2.5,
    "k_psi": 3.8e5,
    "c_psi": 300.0,
    "Iz": 100.0,
    "k_delta": 6.1e6,
    "c_delta": 300.0,
    "Ix": 600.0,
    "phi": 0.1571,
    "R": 0.362,
    "h": 0.1,
    "c_lambda": 570.0,
    "k_alpha": 1.0,
    "k_lambda": 0.002,
    "L": 0.3,
    "alpha_m": 0.1745,
}


def _check_message(err: InputError, name: str) -> str:
    text = str(err)
    assert "\n" not in text
    assert text.startswith(f"{name} = ")
    return text


# ------------------------------------------------------------------ specs and presets
def test_spec_order_and_names() -> None:
    from shimmylab.model.thota2009 import Thota2009

    assert list(Thota2009().param_specs) == list(TABLE_1)
    assert list(PARAM_SPECS)[:len(TABLE_1)] == list(TABLE_1)
    assert list(OPERATING_SPECS) == ["V", "Fz"]
    for key, spec in {**PARAM_SPECS, **OPERATING_SPECS}.items():
        assert isinstance(spec, ParamSpec) and spec.name == key
        assert spec.symbol and spec.description and spec.unit


def test_gear_has_exactly_the_fields() -> None:
    assert list(Gear.model_fields) == ["name", "model", "laws"]
    assert list(preset("thota2009").as_dict()) == list(TABLE_1)


def test_table_1_exactly() -> None:
    gear = preset("thota2009")
    assert gear is PRESETS["thota2009"]
    assert gear.name == "thota2009"
    assert gear.as_dict() == TABLE_1
    assert list(gear.as_dict()) == list(TABLE_1)
    for key, value in TABLE_1.items():
        assert getattr(gear, key) == value
        assert type(getattr(gear, key)) is float
    # as printed, not the exact angles
    assert gear.phi != 9 * DEG and gear.alpha_m != 10 * DEG


def test_unknown_preset() -> None:
    with pytest.raises(InputError) as info:
        preset("nope")
    assert "thota2009" in _check_message(info.value, "preset")


# ------------------------------------------------------------------ construction
def test_construct_with_units() -> None:
    gear = Gear(**{**TABLE_1, "phi": "9 deg", "k_psi": "380 kN m/rad", "e": "12 cm"})
    assert gear.phi == pytest.approx(9 * DEG, rel=1e-15)
    assert gear.k_psi == pytest.approx(3.8e5, rel=1e-15)
    assert gear.e == pytest.approx(0.12, rel=1e-15)
    assert gear.name == "custom"
    assert Gear.from_values(TABLE_1, name="x", e=0.2) == Gear(**{**TABLE_1, "name": "x", "e": 0.2})


def test_missing_parameter() -> None:
    values = dict(TABLE_1)
    del values["L"]
    with pytest.raises(InputError) as info:
        Gear(**values)
    assert "relaxation length" in _check_message(info.value, "L")


def test_unknown_parameter_lists_allowed() -> None:
    with pytest.raises(InputError) as info:
        preset("thota2009").replace(k_psy=1.0)
    text = _check_message(info.value, "k_psy")
    assert all(key in text for key in TABLE_1)


def test_name_must_be_string() -> None:
    with pytest.raises(InputError) as info:
        preset("thota2009").replace(name=3)
    _check_message(info.value, "name")


_POSITIVE = ["lg", "k_psi", "Iz", "k_delta", "Ix", "R", "L", "alpha_m"]
_NON_NEGATIVE = ["e", "c_psi", "c_delta", "phi", "h", "c_lambda", "k_alpha", "k_lambda"]


@pytest.mark.parametrize("key", _POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1.0, "-1e-9"])
def test_positive_parameters(key: str, value: object) -> None:
    with pytest.raises(InputError) as info:
        preset("thota2009").replace(**{key: value})
    assert "must be" in _check_message(info.value, key)


@pytest.mark.parametrize("key", _NON_NEGATIVE)
def test_non_negative_parameters(key: str) -> None:
    gear = preset("thota2009").replace(**{key: 0.0})
    assert getattr(gear, key) == 0.0
    with pytest.raises(InputError) as info:
        preset("thota2009").replace(**{key: -0.01})
    _check_message(info.value, key)


@pytest.mark.parametrize("key", list(TABLE_1))
@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), "nan", "inf",
                                   True, None, "abc", [1.0]])
def test_non_finite_or_junk(key: str, value: object) -> None:
    with pytest.raises(InputError) as info:
        preset("thota2009").replace(**{key: value})
    _check_message(info.value, key)


def test_boundary_values_allowed() -> None:
    gear = preset("thota2009").replace(c_psi=0, phi=0, c_lambda="0 N m^2/rad", h=0.0)
    assert gear.c_psi == 0.0 and gear.phi == 0.0 and gear.c_lambda == 0.0
    assert math.copysign(1.0, preset("thota2009").replace(c_psi=-0.0).c_psi) == 1.0
    assert preset("thota2009").replace(phi="44.99 deg").phi < math.pi / 4


@pytest.mark.parametrize("value", ["45 deg", math.pi / 4, 0.9, "50 deg"])
def test_phi_upper_bound(value: object) -> None:
    with pytest.raises(InputError) as info:
        preset("thota2009").replace(phi=value)
    assert "[0 deg, 45 deg)" in _check_message(info.value, "phi")


def test_phi_message_wording() -> None:
    with pytest.raises(InputError) as info:
        preset("thota2009").replace(phi=0.9)
    assert str(info.value) == ("phi = 0.9 rad (51.57 deg): must be in [0 deg, 45 deg) (rake "
                               "angles of real gears are a few degrees; e_eff grows with tan φ)")


@pytest.mark.parametrize("value", ["90 deg", math.pi / 2, 0.0, "0.9 deg", "45.1 deg"])
def test_alpha_m_bounds(value: object) -> None:
    with pytest.raises(InputError) as info:
        preset("thota2009").replace(alpha_m=value)
    assert "[1 deg, 45 deg]" in _check_message(info.value, "alpha_m")


def test_wrong_unit() -> None:
    with pytest.raises(InputError) as info:
        preset("thota2009").replace(k_psi="150 kg")
    assert "N m/rad" in _check_message(info.value, "k_psi")


# ------------------------------------------------------------------ immutability, replace
def test_replace_validates_and_keeps_name() -> None:
    base = preset("thota2009")
    changed = base.replace(c_psi="350 N m s/rad")
    assert changed.c_psi == 350.0 and changed.name == "thota2009"
    assert base.c_psi == 300.0
    assert base.replace(name="other").name == "other"
    with pytest.raises(InputError):
        base.replace(Iz=-1)


def test_gear_is_immutable() -> None:
    gear = preset("thota2009")
    with pytest.raises(AttributeError):
        gear.e = 0.5  # type: ignore[misc]
    with pytest.raises(AttributeError):
        del gear.e
    assert gear.e == 0.12


def test_equality_and_hash() -> None:
    a = preset("thota2009")
    b = Gear(name="thota2009", **TABLE_1)
    assert a == b and hash(a) == hash(b)
    assert a != a.replace(e=0.13)


def test_pickle_and_copy() -> None:
    gear = preset("thota2009").replace(name="p", phi="5 deg")
    assert pickle.loads(pickle.dumps(gear)) == gear
    assert copy.deepcopy(gear) == gear


def test_pydantic_entry_points_raise_input_error() -> None:
    gear = preset("thota2009")
    assert Gear.model_validate({"name": "thota2009", **TABLE_1}) == gear
    assert Gear.model_validate_json(gear.model_dump_json()) == gear
    with pytest.raises(InputError):
        Gear.model_validate({**TABLE_1, "phi": 1.0})
    with pytest.raises(InputError):
        Gear.model_validate_json('{"e": "abc"}')
    with pytest.raises(InputError):
        Gear.model_validate(3)
    with pytest.raises(InputError):
        gear.model_copy(update={"Ix": 0.0})
    assert gear.model_copy(update={"Ix": 500.0}).Ix == 500.0


# ------------------------------------------------------------------ operating points
def test_operating_point() -> None:
    assert check_operating_point(40, "150 kN") == (40.0, 150e3)
    assert check_operating_point("90 km/h", 0) == (25.0, 0.0)


@pytest.mark.parametrize("V", [0, 0.0, "0 m/s", -1.0])
def test_zero_speed_refused_with_reason(V: object) -> None:
    with pytest.raises(InputError) as info:
        check_operating_point(V, 150e3)
    text = _check_message(info.value, "V")
    assert "proportional to 1/V" in text and "M_Dλ = cλ ψ̇ cos φ / V" in text


def test_zero_speed_message_wording() -> None:
    with pytest.raises(InputError) as info:
        check_operating_point(0, 150e3)
    assert str(info.value) == ("V = 0 m/s: must be in [0.1 m/s, 1e4 m/s] (the tyre damping "
                               "moment M_Dλ = cλ ψ̇ cos φ / V is proportional to 1/V, "
                               "meaningless for a gear slower than 0.1 m/s; 1e4 m/s is far "
                               "above any ground speed and leaves room for wide search "
                               "windows)")


@pytest.mark.parametrize("Fz", [-1.0, "-1 kN", float("nan"), "inf", "150 kg"])
def test_bad_force_refused(Fz: object) -> None:
    with pytest.raises(InputError) as info:
        check_operating_point(40.0, Fz)
    _check_message(info.value, "Fz")


def test_arrays() -> None:
    speeds = check_speeds(np.linspace(1.0, 250.0, 5))
    assert speeds.dtype == float and speeds.shape == (5,)
    assert check_forces([[0, 1e3], [2e3, 3e3]]).shape == (2, 2)
    assert check_speeds(["36 km/h", "5"]).tolist() == [10.0, 5.0]
    assert check_speeds(np.array([1, 2, 3])).dtype == float
    with pytest.raises(InputError) as info:
        check_speeds([10.0, 0.0, 5.0])
    assert "1/V" in _check_message(info.value, "V[1]")
    with pytest.raises(InputError) as info:
        check_forces(np.array([[1.0, 2.0], [3.0, -1.0]]))
    _check_message(info.value, "Fz[1, 1]")
    with pytest.raises(InputError) as info:
        check_forces([1.0, np.nan])
    _check_message(info.value, "Fz[1]")
    for bad in ([True, False], [1 + 2j], [[1.0], [1.0, 2.0]], ["1 kg"]):
        with pytest.raises(InputError):
            check_forces(bad)


# ------------------------------------------------------------------ property
_values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**6), max_value=10**6),
    st.booleans(),
    st.none(),
    st.text(max_size=20),
    st.builds(lambda x, u: f"{x!r} {u}", st.floats(min_value=-1e6, max_value=1e6),
              st.sampled_from(["m", "kN", "deg", "N m/rad", "kg m^2", "rad", "s", "1/rad"])),
)
_keys = st.sampled_from([*TABLE_1, "name", "V", "Fz", "k_psy", ""])


@settings(max_examples=300, deadline=None, database=None)
@given(changes=st.dictionaries(_keys, _values, max_size=6), start_full=st.booleans())
def test_random_values_give_gear_or_input_error(changes: dict, start_full: bool) -> None:
    base = {"name": "x", **TABLE_1} if start_full else {}
    try:
        gear = Gear(**{**base, **changes})
    except InputError as err:
        assert "\n" not in str(err)
    else:
        assert isinstance(gear, Gear)
        for key, spec in gear.for_model().param_specs.items():
            value = getattr(gear, key)
            assert math.isfinite(value) and value >= spec.lower and value <= spec.upper


# ------------------------------------------------------------------ gears with laws
_MF = {"mf_B": 6.0, "mf_C": 1.9, "mf_mu": 1.2e-3, "mf_E": 0.1,
       "mf_Bm": 5.4, "mf_Cm": 2.9, "mf_t": 0.057, "mf_Em": -3.7}


def _mf_gear(**changes: object) -> Gear:
    values = {k: v for k, v in TABLE_1.items() if k not in ("k_alpha", "k_lambda", "alpha_m")}
    return Gear(**{"name": "mf", "laws": {"tyre": "magic_formula"}, **values, **_MF, **changes})


def test_gear_with_laws_hash_equality_pickle() -> None:
    a = _mf_gear()
    b = Gear(name="mf", laws=[("tyre", "magic_formula")], **a.as_dict())
    assert a.laws == (("tyre", "magic_formula"),)
    assert a == b and hash(a) == hash(b)
    assert a.for_model().label == "thota2009[tyre=magic_formula]"
    c = a.replace(mf_B=7.0)
    assert c != a and hash(c) != hash(a)  # the hash sees the parameters, not only the name
    assert len({a, b, c}) == 2
    assert hash(preset("thota2009")) != hash(preset("thota2009").replace(k_psi=4e5))
    for copied in (pickle.loads(pickle.dumps(a)), copy.deepcopy(a), copy.copy(a)):
        assert copied == a and copied.laws == a.laws and hash(copied) == hash(a)


def test_gear_with_laws_json_round_trip() -> None:
    a = _mf_gear(name="json")
    text = a.model_dump_json()
    assert '"laws":[["tyre","magic_formula"]]' in text
    back = Gear.model_validate_json(text)
    assert back == a and back.laws == a.laws
    assert Gear.model_validate(a.model_dump()) == a


def test_replace_keeps_laws_and_switches_them() -> None:
    a = _mf_gear()
    assert a.replace(mf_C=2.0).laws == a.laws
    assert a.replace(name="x").for_model().label == "thota2009[tyre=magic_formula]"
    # to another law: the values it does not read are dropped, the new ones required
    lin = preset("thota2009").replace(laws={"tyre": "linear"})
    assert lin.laws == (("tyre", "linear"),) and "alpha_m" not in lin.as_dict()
    assert lin.k_lambda == TABLE_1["k_lambda"]
    with pytest.raises(InputError) as err:
        preset("thota2009").replace(laws={"tyre": "magic_formula"})
    text = _check_message(err.value, "mf_B")
    assert "also missing: mf_C, mf_mu, mf_E, mf_Bm, mf_Cm, mf_t, mf_Em" in text
    back = a.replace(laws=(), k_alpha=1.0, k_lambda=0.002, alpha_m=0.1745)
    assert back == preset("thota2009").replace(name="mf")
    # a default law named explicitly is no variant
    assert Gear(name="t", laws={"tyre": "stretched_string"}, **TABLE_1) == Gear(name="t",
                                                                                **TABLE_1)


def test_law_parameter_for_the_default_law_is_refused() -> None:
    with pytest.raises(InputError) as err:
        Gear(**TABLE_1, mf_B=3.0)
    text = _check_message(err.value, "mf_B")
    assert "tyre law 'magic_formula'" in text and "laws={'tyre': 'magic_formula'}" in text
    with pytest.raises(InputError) as err:
        Gear(**TABLE_1, c2_psi=10.0)
    assert "damper law 'quadratic'" in _check_message(err.value, "c2_psi")


@pytest.mark.parametrize(("laws", "name"), [
    ({"tyre": "brush"}, "tyre.model"), ({"gearbox": "x"}, "gearbox"), ("magic", "laws")])
def test_bad_laws_one_line(laws: object, name: str) -> None:
    with pytest.raises(InputError) as err:
        Gear(laws=laws, **TABLE_1)
    _check_message(err.value, name)
