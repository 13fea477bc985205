"""Messages are one bounded, printable line, and user strings are printed as given."""

from __future__ import annotations

from pathlib import Path

import pytest

from shimmylab.cli import main
from shimmylab.errors import InputError, printable, shown_value


def test_a_huge_value_gives_a_short_line(capfd: pytest.CaptureFixture[str]) -> None:
    huge = "x" * (5 << 20)
    assert main(["simulate", "--V", "40", "--Fz", "150kN", "--x0", f"psi={huge}"]) == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and len(err) < 2000
    assert "characters" in err  # it says how long the value was


def test_control_characters_are_escaped() -> None:
    err = InputError("gear \x1b[31mred", "a\nb\x1b[2J", "allowed\rhere")
    text = str(err)
    assert "\x1b" not in text and "\n" not in text and "\r" not in text
    assert "\\x1b" in text and "\\n" in text
    assert printable("a\tb") == "a\\tb"
    assert len(shown_value("y" * 10_000)) < 400


def test_markup_in_a_gear_name_is_printed_as_given(tmp_path: Path,
                                                   capfd: pytest.CaptureFixture[str]) -> None:
    gear = tmp_path / "g.toml"
    gear.write_text('name = "[/] [bold red]loud[/] :smile:"\n[gear]\nc_psi = 350\n')
    assert main(["scenario", "taxi", "--set", "duration=0.2s", "--gear", str(gear)]) == 0
    assert "[/] [bold red]loud[/] :smile:" in " ".join(capfd.readouterr().out.split())


def test_markup_in_an_output_name_is_printed_as_given(tmp_path: Path,
                                                      capfd: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "[/][bold]m.nc"
    assert main(["stability-map", "--V", "1:250:5", "--Fz", "10kN:700kN:5", "--out",
                 str(out)]) == 0
    assert "[/][bold]m.nc" in "".join(capfd.readouterr().out.split()) and out.is_file()


@pytest.mark.parametrize("value", ["１２", "٣", "1٢ kN", "１.5e3"])
def test_numbers_need_ascii_digits(value: str, capfd: pytest.CaptureFixture[str]) -> None:
    """Python's float() reads any Unicode digit; shimmylab, like TOML, only ASCII ones."""
    assert main(["stability", "--V", "40", "--Fz", value]) == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: --Fz = ")
    assert "not a number" in err or "cannot read the unit" in err


@pytest.mark.parametrize("command", [["basin", "--Fz", "40"], ["sweep", "spec.toml", "--out",
                                                                  "x.nc"]])
def test_a_huge_worker_count_is_refused_before_any_work(command: list[str], tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch,
                                                         capfd: pytest.CaptureFixture[str]
                                                         ) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "spec.toml").write_text('[sweep]\nanalysis = "stability"\n[grid]\n'
                                        'V = ["10", "20"]\nFz = ["100kN"]\n', encoding="utf-8")
    assert main([*command, "--workers", "99999999999999999999"]) == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and "--workers = 99999999999999999999" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.toml"]
