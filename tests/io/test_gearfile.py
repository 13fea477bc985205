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
