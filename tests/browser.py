"""Headless Chromium for the browser tests: Debian's ``chromium`` driven by playwright.

:func:`chromium_path` returns ``/usr/bin/chromium``, installing the Debian package with
``apt-get install -y --no-install-recommends chromium`` when it is missing and this process
may do so (root, apt-get on the path); otherwise it returns ``None`` with the reason in
:data:`why_not`.  playwright never downloads a browser of its own here: the browser is
launched from that executable with :data:`CHROMIUM_ARGS`.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

CHROMIUM = Path("/usr/bin/chromium")

CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]

why_not = ""
install_seconds: float | None = None
"""Seconds the apt-get install took in this process (None: nothing was installed)."""


def _apt(*args: str, timeout: float) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    return subprocess.run(["apt-get", *args], capture_output=True, text=True, env=env,
                          timeout=timeout, check=False)


def chromium_path(timeout: float = 900.0) -> Path | None:
    """The Chromium executable, installed from Debian's package if missing and possible."""
    global why_not, install_seconds
    if CHROMIUM.exists():
        return CHROMIUM
    if shutil.which("apt-get") is None:
        why_not = f"{CHROMIUM} is missing and apt-get is not available to install chromium"
        return None
    if os.geteuid() != 0:
        why_not = (f"{CHROMIUM} is missing and installing it needs root: run "
                   "'apt-get install -y --no-install-recommends chromium'")
        return None
    start = time.perf_counter()
    try:
        res = _apt("install", "-y", "--no-install-recommends", "chromium", timeout=timeout)
        if res.returncode != 0:  # the package lists may be missing or stale
            _apt("update", timeout=timeout)
            res = _apt("install", "-y", "--no-install-recommends", "chromium",
                       timeout=timeout)
    except (OSError, subprocess.TimeoutExpired) as exc:
        why_not = f"installing chromium with apt-get failed: {exc}"
        return None
    install_seconds = time.perf_counter() - start
    if res.returncode != 0 or not CHROMIUM.exists():
        tail = (res.stderr or res.stdout).strip().splitlines()[-1:] or ["no output"]
        why_not = f"apt-get install chromium failed (exit {res.returncode}): {tail[0]}"
        return None
    return CHROMIUM


def chromium_or_skip() -> Path:
    """:func:`chromium_path`, or the calling test skipped with the reason."""
    import pytest

    path = chromium_path()
    if path is None:
        pytest.skip(f"no Chromium for the browser test: {why_not}")
    return path


@contextlib.contextmanager
def page(chromium: Path, width: int, height: int) -> Iterator[tuple[Any, list[str]]]:
    """A page of a headless Chromium of ``width`` × ``height`` pixels and the list its
    console errors and uncaught page errors are collected in (the browser is closed on
    leaving)."""
    from playwright.sync_api import sync_playwright

    errors: list[str] = []
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(chromium), args=CHROMIUM_ARGS)
        try:
            p = b.new_page(viewport={"width": width, "height": height})
            p.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            p.on("pageerror", lambda e: errors.append(str(e)))
            yield p, errors
        finally:
            b.close()
