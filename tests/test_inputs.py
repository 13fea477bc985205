"""Input files are read safely, and --json is standard JSON.

Gear files, sweep definitions, scenario tables and stored branches must be regular files
of bounded size and nesting; a folder, a device, a named pipe (also behind a symbolic
link), a huge, binary or deeply nested file is refused in one line without being read or
blocking.  Every ``--json`` output parses as strict JSON (no NaN or Infinity).
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np
import pytest

from shimmylab._inputs import MAX_BYTES, MAX_DEPTH, read_text, read_toml
from shimmylab._json import dumps, jsonable
from shimmylab.cli import main
from shimmylab.errors import InputError


@pytest.fixture
def hostile(tmp_path: Path) -> dict[str, Path]:
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    zero = tmp_path / "zero.toml"
    zero.symlink_to("/dev/zero")
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (MAX_BYTES + 1))
    binary = tmp_path / "binary.toml"
    binary.write_bytes(bytes(range(256)) * 4)
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 3000 + "]" * 3000 + "\n")
    header = tmp_path / "header.toml"
    header.write_text("[" + ".".join(["a"] * 2000) + "]\n")
    return {"fifo": fifo, "zero": zero, "device": Path("/dev/zero"), "folder": folder,
            "big": big, "binary": binary, "deep": deep, "header": header}


WHY = {"fifo": "named pipe", "zero": "device", "device": "device", "folder": "folder",
       "big": "at most 4 MiB", "binary": "UTF-8", "deep": f"at most {MAX_DEPTH} levels",
       "header": f"at most {MAX_DEPTH} levels"}


@pytest.mark.parametrize("kind", sorted(WHY))
def test_hostile_files_are_refused_without_reading_or_blocking(hostile: dict[str, Path],
                                                               kind: str) -> None:
    start = time.perf_counter()
    with pytest.raises(InputError) as err:
        read_toml(hostile[kind], "gear file", "a gear file")
    assert time.perf_counter() - start < 1.0
    assert WHY[kind] in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("argv", [
    ["stability", "--V", "40", "--Fz", "150kN", "--gear", "{fifo}"],
    ["stability", "--V", "40", "--Fz", "150kN", "--gear", "{zero}"],
    ["sweep", "{deep}", "--out", "{tmp}/s.nc"],
    ["sweep", "{fifo}", "--out", "{tmp}/s.nc"],
    ["scenario", "table", "--table", "{binary}"],
    ["scenario", "table", "--table", "{zero}"],
    ["continue", "--from", "{folder}:H1"],
    ["continue", "--from", "{binary}:H1"],
    ["continue", "--from", "{device}:H1"],
    ["report", "{header}", "--out", "{tmp}/rep"],
], ids=lambda a: f"{a[0]}-{a[-1].strip('{}').split('/')[-1]}")
def test_commands_refuse_hostile_files_in_one_line(
        argv: list[str], hostile: dict[str, Path], tmp_path: Path,
        capfd: pytest.CaptureFixture[str]) -> None:
    names = {k: str(v) for k, v in hostile.items()} | {"tmp": str(tmp_path)}
    start = time.perf_counter()
    assert main([a.format(**names) for a in argv]) == 2
    assert time.perf_counter() - start < 5.0
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    assert not (tmp_path / "s.nc").exists() and not (tmp_path / "rep").exists()


def test_a_byte_order_mark_is_dropped(tmp_path: Path) -> None:
    path = tmp_path / "bom.toml"
    path.write_bytes("\ufeff[gear]\nc_psi = 350\n".encode())
    assert read_toml(path, "gear file", "a gear file") == {"gear": {"c_psi": 350}}
    assert read_text(path, "x", "a file").startswith("[gear]")


def test_a_plot_name_the_command_cannot_write_is_refused_before_the_run(
        tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    start = time.perf_counter()
    assert main(["simulate", "--V", "40", "--Fz", "150kN", "--plot",
                 str(tmp_path / "p.txt")]) == 2
    assert time.perf_counter() - start < 2.0
    assert ".png" in capfd.readouterr().err
    assert main(["simulate", "--V", "40", "--Fz", "150kN", "--out",
                 str(tmp_path / ("x" * 300 + ".nc"))]) == 2
    assert "255 bytes" in capfd.readouterr().err
    assert list(tmp_path.iterdir()) == []


def _strict(text: str) -> object:
    def refuse(token: str) -> None:
        raise ValueError(f"non-standard JSON token {token}")

    return json.loads(text, parse_constant=refuse)


def test_json_has_no_nan_or_infinity() -> None:
    data = {"life_s": math.inf, "x": np.array([1.0, np.nan]), "z": 1 - 2j,
            "n": np.int64(3), "nested": [{"v": -math.inf}]}
    parsed = _strict(dumps(data))
    assert parsed == {"life_s": None, "life_s_nonfinite": "+inf", "x": [1.0, None],
                      "z": [1.0, -2.0], "n": 3,
                      "nested": [{"v": None, "v_nonfinite": "-inf"}]}
    assert jsonable("a\udcffb") == "a\\udcffb"  # a name read with surrogate escapes


@pytest.mark.parametrize("argv", [["stability", "--V", "40", "--Fz", "150kN"],
                                  ["hopf", "--Fz", "150kN"]], ids=lambda a: a[0])
def test_command_json_is_strict(argv: list[str], capfd: pytest.CaptureFixture[str]) -> None:
    assert main([*argv, "--json"]) == 0
    assert isinstance(_strict(capfd.readouterr().out), dict)
