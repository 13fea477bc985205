"""Outputs never cost the user a file: refused places, failed writes, stale temporaries.

Covers :mod:`shimmylab._files` directly and through the commands: an output folder is
replaced only if shimmylab wrote it (marker file), never the current directory, a parent
or a foreign folder; a place that cannot be written is refused before any computation; a
write that fails (full or read-only file system, simulated and, where this process may
mount one, real) is one line and leaves no partial file; created files follow the umask;
the temporaries of killed runs are removed by the next run.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from shimmylab import _files
from shimmylab._files import MARKER, atomic_folder, atomic_write, check_folder_target
from shimmylab.cli import main
from shimmylab.errors import OutputError

FOLDER_COMMANDS = [
    ["scenario", "taxi", "--set", "duration=1s", "--no-regions"],
    ["report", "thota2009", "--quick"],
    ["paper"],
    ["demo"],
]


def _one_error_line(capfd: pytest.CaptureFixture[str]) -> str:
    cap = capfd.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), cap.err
    assert "Traceback" not in cap.err
    return lines[0]


def _tree(root: Path) -> dict[str, tuple[float, bytes]]:
    return {str(p.relative_to(root)): (p.stat().st_mtime, p.read_bytes() if p.is_file() else b"")
            for p in sorted(root.rglob("*"))}


@pytest.fixture
def user_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A working folder with a user's files in it and in ``mydata/``."""
    (tmp_path / "userfile").write_text("user data")
    (tmp_path / "mydata").mkdir()
    (tmp_path / "mydata" / "precious.nc").write_text("precious")
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("command", FOLDER_COMMANDS, ids=lambda c: c[0])
@pytest.mark.parametrize("out", [".", "", "mydata", "..", "userfile"])
def test_folder_commands_refuse_places_they_did_not_write(
        command: list[str], out: str, user_dir: Path,
        capfd: pytest.CaptureFixture[str]) -> None:
    before = _tree(user_dir)
    start = time.perf_counter()
    assert main([*command, "--out", out]) == 2
    assert time.perf_counter() - start < 5  # refused before computing
    line = _one_error_line(capfd)
    assert "--out" in line
    assert _tree(user_dir) == before  # nothing created, changed or removed


def test_marker_folder_and_empty_folder_are_replaced(tmp_path: Path) -> None:
    own = tmp_path / "own"
    with atomic_folder(own) as tmp:
        (tmp / "a.txt").write_text("first")
    assert (own / MARKER).is_file() and (own / "a.txt").read_text() == "first"
    with atomic_folder(own) as tmp:
        (tmp / "b.txt").write_text("second")
    assert sorted(p.name for p in own.iterdir()) == [MARKER, "b.txt"]
    empty = tmp_path / "empty"
    empty.mkdir()
    with atomic_folder(empty) as tmp:
        (tmp / "c.txt").write_text("x")
    assert (empty / "c.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "own"]


def test_a_foreign_file_put_in_meanwhile_stops_the_replacement(tmp_path: Path) -> None:
    own = tmp_path / "own"
    with atomic_folder(own) as tmp:
        (tmp / "a.txt").write_text("first")
    (own / MARKER).unlink()
    (own / "mine.txt").write_text("the user's")
    with pytest.raises(OutputError, match="left untouched"):
        with atomic_folder(own) as tmp:
            (tmp / "b.txt").write_text("second")
    assert (own / "mine.txt").read_text() == "the user's"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["own"]


def test_symbolic_link_and_home_are_refused(tmp_path: Path) -> None:
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    with pytest.raises(OutputError, match="symbolic link"):
        check_folder_target(tmp_path / "link")
    with pytest.raises(OutputError, match="home"):
        check_folder_target(Path.home())
    with pytest.raises(OutputError, match="a new folder, not the"):
        check_folder_target("/")


def test_failed_write_leaves_no_partial_file(tmp_path: Path) -> None:
    target = tmp_path / "r.nc"
    target.write_text("earlier result")

    def full(tmp: Path) -> None:
        tmp.write_text("half")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OutputError) as err:
        atomic_write(target, full, "--out")
    assert "no space left" in str(err.value) and "\n" not in str(err.value)
    assert target.read_text() == "earlier result"  # the finished earlier file is kept
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.nc"]


def test_failed_write_inside_a_folder_names_the_file(tmp_path: Path) -> None:
    def full(tmp: Path) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OutputError) as err:
        with atomic_folder(tmp_path / "out", "--out") as tmp:
            atomic_write(tmp / "history.nc", full)
    text = str(err.value)
    assert text.startswith("--out = ") and "history.nc" in text and "no space" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.parametrize("mask", [0o022, 0o077])
def test_created_files_follow_the_umask(tmp_path: Path, mask: int) -> None:
    old = os.umask(mask)
    try:
        f = atomic_write(tmp_path / "f.txt", lambda tmp: tmp.write_text("x"))
        with atomic_folder(tmp_path / "d") as tmp:
            (tmp / "inner.txt").write_text("y")
            atomic_write(tmp / "made.txt", lambda p: p.write_text("z"))
    finally:
        os.umask(old)
    assert f.stat().st_mode & 0o777 == 0o666 & ~mask
    assert (tmp_path / "d").stat().st_mode & 0o777 == 0o777 & ~mask
    for name in ("inner.txt", "made.txt"):
        assert (tmp_path / "d" / name).stat().st_mode & 0o777 == 0o666 & ~mask


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_temporaries_of_dead_runs_are_removed(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "out"
    dead = _dead_pid()
    monkeypatch.setattr(_files.os, "getpid", lambda: dead)
    stale_dir = Path(_files.tempfile.mkdtemp(prefix=_files._tmp_prefix(target),
                                             dir=tmp_path))
    (stale_dir / MARKER).write_text("{}")
    stale_file = Path(_files.tempfile.mkstemp(prefix=_files._tmp_prefix(tmp_path / "r.nc"),
                                              suffix=".tmp", dir=tmp_path)[1])
    monkeypatch.undo()
    live = Path(_files.tempfile.mkdtemp(prefix=_files._tmp_prefix(target), dir=tmp_path))
    (live / MARKER).write_text("{}")  # this process's: alive, kept
    unmarked = Path(_files.tempfile.mkdtemp(prefix=f".out.shimmylab-tmp-{_files._host_tag()}-"
                                            f"{dead}-", dir=tmp_path))  # no marker: kept
    lookalike = tmp_path / ".out.user-notes"
    lookalike.mkdir()
    assert set(_files.clean_stale(target)) == {stale_dir}
    assert _files.clean_stale(tmp_path / "r.nc") == [stale_file]
    assert live.exists() and unmarked.exists() and lookalike.exists()


def _mount_tmpfs(where: Path, options: str) -> bool:
    where.mkdir()
    try:
        res = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)],
                             capture_output=True, timeout=10, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return res.returncode == 0


@pytest.fixture
def small_fs(tmp_path: Path):
    """A real 1 MiB file system (needs the right to mount; skipped otherwise)."""
    where = tmp_path / "small"
    if not _mount_tmpfs(where, "size=1m"):
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        yield where
    finally:
        subprocess.run(["umount", str(where)], check=False, timeout=30)


@pytest.fixture
def read_only_fs(tmp_path: Path):
    """A real read-only file system (needs the right to mount; skipped otherwise)."""
    where = tmp_path / "ro"
    if not _mount_tmpfs(where, "ro,size=1m"):
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        yield where
    finally:
        subprocess.run(["umount", str(where)], check=False, timeout=30)


@pytest.mark.parametrize("argv", [
    ["simulate", "--V", "40", "--Fz", "150kN", "--t-end", "1", "--out", "{d}/ts.nc"],
    ["simulate", "--V", "40", "--Fz", "150kN", "--t-end", "1", "--plot", "{d}/ts.png"],
    ["stability-map", "--V", "1:250:10", "--Fz", "10kN:700kN:10", "--out", "{d}/m.nc"],
    ["scenario", "taxi", "--set", "duration=1s", "--no-regions", "--out", "{d}/sc"],
    ["report", "thota2009", "--quick", "--out", "{d}/rep"],
], ids=lambda a: a[0] + ("-plot" if "--plot" in a else ""))
def test_read_only_location_is_refused_before_computing(
        argv: list[str], read_only_fs: Path, capfd: pytest.CaptureFixture[str]) -> None:
    start = time.perf_counter()
    assert main([a.replace("{d}", str(read_only_fs)) for a in argv]) == 2
    assert time.perf_counter() - start < 5
    assert "Read-only file system" in _one_error_line(capfd)


def test_full_file_system_is_one_line_and_leaves_nothing(
        small_fs: Path, capfd: pytest.CaptureFixture[str]) -> None:
    (small_fs / "filler").write_bytes(b"\0" * (768 << 10))  # three quarters used
    out = small_fs / "ts.nc"
    assert main(["simulate", "--V", "40", "--Fz", "150kN", "--t-end", "2", "--dt-out",
                 "1e-4", "--out", str(out)]) == 2  # 20 000 samples of 16 series: 2.6 MB
    line = _one_error_line(capfd)
    assert "no space left" in line and "nothing was written" in line
    assert sorted(p.name for p in small_fs.iterdir()) == ["filler"]
    assert main(["scenario", "taxi", "--set", "duration=1s", "--no-regions", "--out",
                 str(small_fs / "sc")]) == 2  # history and plots: 0.7 MB
    assert "no space left" in _one_error_line(capfd)
    assert sorted(p.name for p in small_fs.iterdir()) == ["filler"]
