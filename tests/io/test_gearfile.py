"""Tests of shimmylab.io.gearfile: TOML gear files."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shimmylab.errors import InputError
from shimmylab.io.gearfile import dump_gear, load_gear
from shimmylab.model.params import PARAM_SPECS, preset

DEG = math.pi / 180.0


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def _one_line(err: InputError) -> str:
    text = str(err)
    assert "\n" not in text
    return text


def test_round_trip(tmp_path: Path) -> None:
    gear = preset("thota2009").replace(name='odd "name" \\ with\nnewline', phi="9 deg",
                                       c_psi=0.0, k_lambda=1e-17)
    target = tmp_path / "g.toml"
    dump_gear(gear, target)
    assert load_gear(target) == gear
    text = target.read_text(encoding="utf-8")
    assert "# N m/rad" in text and "# rad" in text
    assert [p.name for p in tmp_path.iterdir()] == ["g.toml"]  # no temporary left over


def test_round_trip_preset_and_overwrite(tmp_path: Path) -> None:
    target = tmp_path / "g.toml"
    dump_gear(preset("thota2009").replace(e=0.5), target)
    dump_gear(preset("thota2009"), str(target))
    assert load_gear(str(target)) == preset("thota2009")


def _within(name: str) -> st.SearchStrategy[float]:
    """Any float in the allowed range of a gear parameter."""
    spec = PARAM_SPECS[name]
    return st.floats(min_value=spec.lower, max_value=spec.upper, allow_nan=False)


@settings(max_examples=50, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(c_psi=_within("c_psi"), k_psi=_within("k_psi"),
       phi=st.floats(min_value=0.0, max_value=0.78),
       name=st.text(max_size=20).filter(lambda s: not any(0xD800 <= ord(c) < 0xE000 for c in s)))
def test_round_trip_random(tmp_path: Path, c_psi: float, k_psi: float, phi: float,
                           name: str) -> None:
    gear = preset("thota2009").replace(c_psi=c_psi, k_psi=k_psi, phi=phi, name=name)
    target = tmp_path / "r.toml"
    dump_gear(gear, target)
    assert load_gear(target) == gear


def test_overrides_with_units(tmp_path: Path) -> None:
    path = _write(tmp_path / "mine.toml", """
preset = "thota2009"      # optional
name = "my gear"
[gear]
c_psi = "350 N m s/rad"
phi = "9 deg"
e = 0.12
""")
    gear = load_gear(path)
    assert gear.name == "my gear"
    assert gear.c_psi == 350.0
    assert gear.phi == pytest.approx(9 * DEG, rel=1e-15)
    assert gear.e == 0.12
    rest = {k: v for k, v in gear.as_dict().items() if k not in ("c_psi", "phi", "e")}
    assert rest == {k: v for k, v in preset("thota2009").as_dict().items() if k in rest}


def test_defaults(tmp_path: Path) -> None:
    assert load_gear(_write(tmp_path / "empty.toml", "")) == preset("thota2009")
    gear = load_gear(_write(tmp_path / "stiff.toml", "[gear]\nk_psi = '1 MN m/rad'\n"))
    assert gear.name == "stiff" and gear.k_psi == 1e6


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("foo = 1\n", "foo"),
        ("[strut]\nx = 1\n", "strut"),
        ("[gear]\nk_psy = 1.0\n", "k_psy"),
        ("[gear]\nname = 'x'\n", "name"),
        ("[gear]\nV = 10\n", "V"),
    ],
)
def test_unknown_keys(tmp_path: Path, text: str, needle: str) -> None:
    path = _write(tmp_path / "bad.toml", text)
    with pytest.raises(InputError) as info:
        load_gear(path)
    message = _one_line(info.value)
    assert needle in message and str(path) in message and "allowed" in message


def test_unknown_top_level_key_lists_sections(tmp_path: Path) -> None:
    with pytest.raises(InputError) as info:
        load_gear(_write(tmp_path / "bad.toml", "foo = 1\n"))
    assert str(info.value).endswith("unknown top-level key; allowed: model, preset, name, "
                                    "[gear], [tyre], [restoring], [damper], "
                                    "[material.NAME], [[station]]")


def test_unknown_gear_key_lists_fields(tmp_path: Path) -> None:
    with pytest.raises(InputError) as info:
        load_gear(_write(tmp_path / "bad.toml", "[gear]\nk_psy = 1.0\n"))
    from shimmylab.model.thota2009 import Thota2009

    assert all(key in str(info.value) for key in Thota2009().param_specs)


@pytest.mark.parametrize("text", ["x = \n", "[gear\n", "a = 1\na = 2\n", "e = 'unterminated\n",
                                  "[gear]\ne = 0.12 0.13\n"])
def test_bad_toml(tmp_path: Path, text: str) -> None:
    path = _write(tmp_path / "bad.toml", text)
    with pytest.raises(InputError) as info:
        load_gear(path)
    message = _one_line(info.value)
    assert "invalid TOML" in message and str(path) in message


def test_bad_toml_reports_line_and_column(tmp_path: Path) -> None:
    path = _write(tmp_path / "bad.toml", 'preset = "thota2009"\n[gear]\ne = = 1\n')
    with pytest.raises(InputError) as info:
        load_gear(path)
    assert "line 3, column 5" in str(info.value)


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin.toml"
    path.write_bytes(b'name = "\xe9"\n')
    with pytest.raises(InputError) as info:
        load_gear(path)
    _one_line(info.value)


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[gear]\nk_psi = '150 kg'\n", "k_psi"),
        ("[gear]\nphi = '50 deg'\n", "phi"),
        ("[gear]\nIz = 0\n", "Iz"),
        ("[gear]\nL = nan\n", "L"),
        ("[gear]\nc_psi = -1.0\n", "c_psi"),
        ("[gear]\ne = true\n", "e"),
        ("[gear]\ne = [1, 2]\n", "e"),
        ("[gear]\ne = 1979-05-27\n", "e"),
        ("preset = 'nope'\n", "preset"),
        ("preset = 3\n", "preset"),
        ("name = 3\n", "name"),
        ("gear = 3\n", "gear"),
    ],
)
def test_bad_values(tmp_path: Path, text: str, key: str) -> None:
    path = _write(tmp_path / "bad.toml", text)
    with pytest.raises(InputError) as info:
        load_gear(path)
    message = _one_line(info.value)
    assert key in message and str(path) in message


def test_wrong_unit_message(tmp_path: Path) -> None:
    path = _write(tmp_path / "bad.toml", "[gear]\nk_psi = '150 kg'\n")
    with pytest.raises(InputError) as info:
        load_gear(path)
    assert str(info.value) == (f"{path}: [gear] k_psi = '150 kg': expected a rotational "
                               "stiffness in N m/rad, e.g. '3.8e5 N m/rad' (got [mass])")


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "missing.toml"
    with pytest.raises(InputError) as info:
        load_gear(path)
    assert str(info.value) == f"gear file = {str(path)!r}: no such file"


def test_directory_is_not_a_file(tmp_path: Path) -> None:
    with pytest.raises(InputError) as info:
        load_gear(tmp_path)
    _one_line(info.value)


def test_dump_to_missing_directory(tmp_path: Path) -> None:
    with pytest.raises(InputError) as info:
        dump_gear(preset("thota2009"), tmp_path / "no" / "g.toml")
    assert "cannot write" in _one_line(info.value)


def test_dump_keeps_permissions(tmp_path: Path) -> None:
    target = tmp_path / "g.toml"
    target.write_text("")
    os.chmod(target, 0o640)
    dump_gear(preset("thota2009"), target)
    assert os.stat(target).st_mode & 0o777 == 0o640


# ------------------------------------------------------------------ component laws
_TABLE_1 = dict(preset("thota2009").as_dict())
_MF = {"mf_B": 6.0, "mf_C": 1.9, "mf_mu": 1.2e-3, "mf_E": 0.1,
       "mf_Bm": 5.4, "mf_Cm": 2.9, "mf_t": 0.057, "mf_Em": -3.7}


def _gear_with(laws: dict[str, str], model: str = "thota2009", **extra: float):
    from shimmylab.model.params import Gear, model_of

    specs = model_of(model, tuple(sorted(laws.items()))).param_specs
    values = {**_TABLE_1, "psi_fp": 0.5 * DEG, "c2_psi": 40.0, **_MF, **extra}
    return Gear(name="laws", model=model, laws=laws,
                **{k: v for k, v in values.items() if k in specs})


@pytest.mark.parametrize(("laws", "model"), [
    ({"tyre": "magic_formula"}, "thota2009"),
    ({"tyre": "linear"}, "thota2009"),
    ({"restoring": "freeplay", "damper": "quadratic"}, "thota2009"),
    ({"tyre": "magic_formula", "damper": "quadratic"}, "torsion_only"),
    ({}, "thota2009_freeplay"),
    ({"restoring": "linear"}, "thota2009_freeplay"),
])
def test_round_trip_with_laws(tmp_path: Path, laws: dict[str, str], model: str) -> None:
    gear = _gear_with(laws, model)
    target = tmp_path / "g.toml"
    dump_gear(gear, target)
    back = load_gear(target)
    assert back == gear and back.laws == gear.laws and back.model == gear.model
    text = target.read_text(encoding="utf-8")
    for kind, law in gear.laws:
        assert f'[{kind}]\nmodel = "{law}"' in text


def test_law_table_with_its_parameters(tmp_path: Path) -> None:
    lines = "\n".join(f"{k} = {v}" for k, v in _MF.items())
    g = load_gear(_write(tmp_path / "mf.toml", f'[tyre]\nmodel = "magic_formula"\n{lines}\n'
                                                'L = "25 cm"\n'))
    assert g.laws == (("tyre", "magic_formula"),) and g.L == pytest.approx(0.25)
    assert g.mf_B == 6.0 and g.c_lambda == _TABLE_1["c_lambda"]  # from the preset
    assert "alpha_m" not in g.as_dict()
    fp = load_gear(_write(tmp_path / "fp.toml", '[restoring]\nmodel = "freeplay"\n'
                                                'psi_fp = "0.5 deg"\n'))
    assert fp.laws == (("restoring", "freeplay"),) and fp.psi_fp == pytest.approx(0.5 * DEG)
    # the default law named: no variant, the preset's gear
    same = load_gear(_write(tmp_path / "ss.toml", '[tyre]\nmodel = "stretched_string"\n'))
    assert same.laws == () and same.as_dict() == _TABLE_1


def test_unknown_law_one_line(tmp_path: Path) -> None:
    path = _write(tmp_path / "g.toml", '[tyre]\nmodel = "brush"\n')
    with pytest.raises(InputError) as err:
        load_gear(path)
    text = _one_line(err.value)
    assert "[tyre] model = 'brush'" in text and "stretched_string, linear, magic_formula" in text
    with pytest.raises(InputError) as err:
        load_gear(_write(tmp_path / "h.toml", "[tyre]\nL = 0.3\n"))
    assert "must be a table [tyre] with model = one of" in _one_line(err.value)


@pytest.mark.parametrize(("text", "needle"), [
    ("[gear]\nmf_B = 3.0\n", "(a parameter of the tyre law 'magic_formula', not of "
     "'stretched_string'"),
    ('[tyre]\nmodel = "stretched_string"\nmf_B = 3.0\n', "not a parameter of the tyre "
     "law 'stretched_string'; allowed: model, L, c_lambda, k_alpha, k_lambda, alpha_m"),
])
def test_law_parameter_for_the_default_law_refused(tmp_path: Path, text: str,
                                                   needle: str) -> None:
    with pytest.raises(InputError) as err:
        load_gear(_write(tmp_path / "g.toml", text))
    msg = _one_line(err.value)
    assert "mf_B = 3.0" in msg and needle in msg


def test_parameter_of_another_component_in_a_law_table(tmp_path: Path) -> None:
    path = _write(tmp_path / "g.toml", '[damper]\nmodel = "quadratic"\nc2_psi = 40\n'
                                       "psi_fp = 0.01\n")
    with pytest.raises(InputError) as err:
        load_gear(path)
    msg = _one_line(err.value)
    assert "[damper] psi_fp = 0.01" in msg and "allowed: model, c_psi, c2_psi" in msg


def test_missing_law_parameters_named(tmp_path: Path) -> None:
    path = _write(tmp_path / "g.toml", '[tyre]\nmodel = "magic_formula"\nmf_B = 6\n')
    with pytest.raises(InputError) as err:
        load_gear(path)
    msg = _one_line(err.value)
    assert "[tyre] mf_C = (missing)" in msg
    assert "also missing: mf_mu, mf_E, mf_Bm, mf_Cm, mf_t, mf_Em" in msg
    path = _write(tmp_path / "d.toml", '[damper]\nmodel = "quadratic"\n')
    with pytest.raises(InputError) as err:
        load_gear(path)
    assert "[damper] c2_psi = (missing)" in _one_line(err.value)
