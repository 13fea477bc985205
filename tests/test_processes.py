"""Killing ``paper`` and ``report`` leaves nothing behind.

Each test runs a small script in a fresh process session: ``run_paper`` with two stage
workers, one of which runs a stage whose own pool (grandchildren of the main process)
writes a file into the output every 50 ms; or ``shimmylab report`` with one section that
draws matplotlib figures and then does the same.  The process tree is recorded while it
runs, the main process is killed at a random moment, and then: within a few seconds no
process of the tree is left (the resource tracker included), nothing beside the output
was touched, no temporary folder is left (SIGTERM, Ctrl-C) or the next run removes it and
completes (SIGKILL; the next run is made here, in the test's process).
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import psutil
import pytest

import shimmylab
from shimmylab._files import MARKER
from shimmylab.cli import main
from shimmylab.paper import STAGES, run_paper
from shimmylab.report import build

SRC_DIR = Path(shimmylab.__path__[0]).parent
GONE_WITHIN_S = 15.0  # generous: workers still importing check their parent only then
START_WITHIN_S = 180.0  # the first file of the pool, on a loaded machine

COMMON = """\
import os, sys, time
from pathlib import Path

def tick(folder, k, n):
    # a pool worker: writes a file into the output folder every 50 ms
    for i in range(n):
        (Path(folder) / f"tick-{k}-{i}").write_text("x")
        time.sleep(0.05)
    return k

def ticking_pool(folder):
    from shimmylab.analyses.bifurcation_set import parallel_map

    os.environ["POOL_WORKER"] = "1"  # the pool's workers skip the imports below
    return parallel_map(tick, [(folder, k, int(os.environ["TICKS"])) for k in range(2)], 2)
"""

PAPER = COMMON + """
def ticking(ctx):
    return {"n": len(ticking_pool(str(ctx.out)))}

def waiting(ctx):
    time.sleep(60)
    return {}

if not os.environ.get("POOL_WORKER"):
    from shimmylab.paper import figures

    figures.STAGES["ticking"] = ("a stage with a pool of its own", ticking)
    figures.STAGES["waiting"] = ("a stage that waits", waiting)

if __name__ == "__main__":
    from shimmylab._processes import terminate_as_interrupt
    from shimmylab.paper import run_paper

    try:
        with terminate_as_interrupt():
            run_paper(sys.argv[1], workers=2, stages=sys.argv[2].split(","))
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
"""

REPORT = COMMON + """
def ticking(ctx):
    from shimmylab.plot import _figure
    from shimmylab.report.build import Section

    items = []
    for i in range(2):
        fig, ax = _figure()
        ax.plot(range(2000))
        items.append(ctx.figure(fig, f"line{i}", "a line", "a line"))
    ticking_pool(str(ctx.img))
    return Section("ticking", "ticking", items)

if __name__ == "__main__":
    from shimmylab.cli import main
    from shimmylab.report import build

    build.SECTIONS = (("ticking", "ticking", ticking),)
    sys.exit(main(["report", "thota2009", "--out", sys.argv[1], "--quick", "--workers", "2"]))
"""


def _start(script: str, tmp_path: Path, out: Path, ticks: int, *args: str
           ) -> tuple[subprocess.Popen[bytes], Path]:
    path = tmp_path / "run.py"
    path.write_text(textwrap.dedent(script))
    env = {**os.environ, "TICKS": str(ticks),
           "PYTHONPATH": os.pathsep.join([str(SRC_DIR), os.environ.get("PYTHONPATH", "")])}
    log = tmp_path / f"stderr-{time.monotonic_ns()}.txt"
    with open(log, "wb") as err:  # a file, not a pipe: a survivor would hold a pipe open
        proc = subprocess.Popen([sys.executable, str(path), str(out), *args], env=env,
                                stdout=subprocess.DEVNULL, stderr=err, cwd=tmp_path,
                                start_new_session=True)
    return proc, log


def _tree(proc: subprocess.Popen[bytes], seen: dict[int, tuple[float, str]]) -> None:
    """Add the processes of ``proc``'s tree to ``seen`` (pid: start time, command).  The
    command is read again while it is empty or still the parent's: a process caught between
    fork and exec has not got its own yet."""
    try:
        for child in psutil.Process(proc.pid).children(recursive=True):
            try:
                created, command = child.create_time(), " ".join(child.cmdline())
            except psutil.Error:
                continue
            known = seen.get(child.pid)
            if known is None or (known[0] == created and command and
                                 "spawn_main" not in known[1] and
                                 "resource_tracker" not in known[1]):
                seen[child.pid] = (created, command)
    except psutil.Error:
        pass


def _kinds(seen: dict[int, tuple[float, str]]) -> tuple[int, int]:
    """(pool workers, resource trackers) among ``seen``."""
    commands = [c for _, c in seen.values()]
    return (sum("spawn_main" in c for c in commands),
            sum("resource_tracker" in c for c in commands))


def _temporaries(out: Path) -> list[Path]:
    return [p for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.shimmylab-")]


def _survivors(seen: dict[int, tuple[float, str]]) -> list[str]:
    alive = []
    for pid, (created, _) in seen.items():
        try:
            p = psutil.Process(pid)
            if p.create_time() == created and p.status() != psutil.STATUS_ZOMBIE:
                alive.append(f"{pid} {' '.join(p.cmdline())[:80]}")
        except psutil.Error:
            pass
    return alive


def _run_and_kill(proc: subprocess.Popen[bytes], how: str, until, jitter_s: float,
                  out: Path, foreign: Path) -> dict[int, tuple[float, str]]:
    """Record the tree of ``proc`` until ``until(seen)`` holds, wait a random time up to
    ``jitter_s``, kill it (``how``: a signal name for the main process, or ``"ctrl-c"``
    for SIGINT to its whole group, as a terminal sends it) and check that every process of
    the tree is gone soon and nothing beside the output was touched.  Returns the tree."""
    before = (foreign.read_bytes(), foreign.stat().st_mtime_ns)
    seen: dict[int, tuple[float, str]] = {}
    try:
        deadline = time.monotonic() + START_WITHIN_S
        while not until(seen):
            assert proc.poll() is None, "the run ended before it was killed"
            assert time.monotonic() < deadline, "the run did not get going"
            _tree(proc, seen)
            time.sleep(0.05)
        delay = random.uniform(0.0, jitter_s)
        time.sleep(delay)
        _tree(proc, seen)
        t0 = time.monotonic()
        if how == "ctrl-c":
            os.killpg(proc.pid, signal.SIGINT)
        else:
            os.kill(proc.pid, getattr(signal, how))
        proc.wait(60)
        t1 = time.monotonic()
        deadline = t1 + GONE_WITHIN_S
        while _survivors(seen) and time.monotonic() < deadline:
            time.sleep(0.1)
        print(f"{how}, {delay:.2f} s in: main ended after {t1 - t0:.2f} s, "
              f"all {len(seen)} of its tree after {time.monotonic() - t0:.2f} s")
        assert not _survivors(seen), (delay, _survivors(seen))
    finally:
        for pid, (created, _) in seen.items():  # after a failure: this test's processes
            try:
                if psutil.Process(pid).create_time() == created:
                    os.kill(pid, signal.SIGKILL)
            except (psutil.Error, OSError):
                pass
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert (foreign.read_bytes(), foreign.stat().st_mtime_ns) == before
    assert not out.exists()
    names = {p.name for p in out.parent.iterdir()} - {foreign.name}
    assert all(n.startswith((f".{out.name}.shimmylab-tmp-", "stderr-", "run.py"))
               for n in names), names
    return seen


def _check_clean_exit(proc: subprocess.Popen[bytes], log: Path, out: Path) -> None:
    text = log.read_text(errors="replace")
    assert proc.returncode == 130, text[-3000:]
    lines = [line for line in text.replace("\r", "\n").splitlines() if line.strip()]
    assert "Traceback" not in text and "KeyboardInterrupt" not in text, text[-3000:]
    assert lines[-1].startswith("interrupted"), text[-3000:]
    assert "Warning" not in text, text[-3000:]  # e.g. the resource tracker's on leaks
    assert not _temporaries(out)  # removed at once


def _setup(tmp_path: Path) -> tuple[Path, Path]:
    out = tmp_path / "out"
    foreign = tmp_path / "notes.txt"  # someone else's file beside the output
    foreign.write_text("mine")
    os.utime(foreign, ns=(1_000_000_000, 1_000_000_000))
    return out, foreign


def _ticking(out: Path):
    """True once the pool of the run writes into the temporary folder."""
    def ticking(seen: dict[int, tuple[float, str]]) -> bool:
        return any(any(t.rglob("tick-*")) for t in _temporaries(out))
    return ticking


@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_killed_paper_leaves_no_process_and_no_folder(tmp_path: Path, how: str,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    out, foreign = _setup(tmp_path)
    proc, log = _start(PAPER, tmp_path, out, 400, "ticking,waiting")
    seen = _run_and_kill(proc, how, _ticking(out), 1.0, out, foreign)
    # two stage workers, the two workers of the stage's pool and the resource tracker
    # (the tracker is in the tree only once a semaphore was made: not seen at every kill)
    assert _kinds(seen)[0] == 4 and _kinds(seen)[1] <= 1, seen
    if how == "SIGTERM":
        _check_clean_exit(proc, log, out)
        return
    assert len(_temporaries(out)) == 1  # a killed process cannot clean up ...
    monkeypatch.setitem(STAGES, "quick", ("a quick stage", lambda ctx: {}))
    run_paper(out, workers=1, stages=["quick"])
    assert not _temporaries(out)  # ... the next run does
    assert (out / MARKER).is_file() and (out / "validation.json").is_file()
    assert foreign.read_text() == "mine"


@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_killed_report_leaves_no_process_and_no_folder(tmp_path: Path, how: str,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    out, foreign = _setup(tmp_path)
    proc, log = _start(REPORT, tmp_path, out, 400)
    seen = _run_and_kill(proc, how, _ticking(out), 1.0, out, foreign)
    workers, trackers = _kinds(seen)  # the two pool workers and, once started, the tracker
    assert workers == 2 and trackers <= 1, seen
    if how == "SIGTERM":
        _check_clean_exit(proc, log, out)
        return
    assert len(_temporaries(out)) == 1

    def quick(ctx):
        return build.Section("quick", "quick", ["a paragraph"])

    monkeypatch.setattr(build, "SECTIONS", (("quick", "quick", quick),))
    assert main(["report", "thota2009", "--out", str(out), "--quick"]) == 0
    assert not _temporaries(out)
    assert (out / MARKER).is_file() and "a paragraph" in (out / "index.html").read_text()
    assert foreign.read_text() == "mine"


def test_ctrl_c_on_report_while_its_workers_start(tmp_path: Path) -> None:
    """Ctrl-C reaches every process of the terminal's group, also pool workers still
    importing their modules: one line "interrupted", no traceback from any of them."""
    out, foreign = _setup(tmp_path)
    proc, log = _start(REPORT, tmp_path, out, 400)
    _run_and_kill(proc, "ctrl-c", lambda seen: _kinds(seen)[0] == 2, 0.3, out, foreign)
    _check_clean_exit(proc, log, out)


class _InterruptedFinalizer:
    """An object whose finalizer is interrupted, as Ctrl-C can land in any finalizer or
    weak-reference callback (matplotlib's figures have many)."""

    def __init__(self, *args: str) -> None:
        self.args = args

    def __del__(self) -> None:
        raise KeyboardInterrupt(*self.args)


@pytest.mark.parametrize("args", [(), ("signal SIGTERM",)])
def test_interrupt_in_a_finalizer_is_raised_again_not_lost(capfd, args) -> None:
    import threading

    from shimmylab._processes import terminate_as_interrupt

    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt) as caught:
        with terminate_as_interrupt():
            _InterruptedFinalizer(*args)  # dropped at once: interrupted in __del__
            threading.Event().wait(10)  # a wait, as for a pool's result
    assert caught.value.args == args and time.monotonic() - t0 < 2.0
    assert "Exception ignored" not in capfd.readouterr().err
