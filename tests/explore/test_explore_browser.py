"""``shimmylab explore`` in a real headless Chromium (Debian's, driven by playwright, as the
report test does): the page loads with no console error and no request beyond the server;
a click on (40 m/s, 150 kN) shows torsional shimmy at 10.6 ± 0.3 Hz; cψ = 1000 N m s/rad
makes that point stable on the map; a bad value shows its message and the page keeps
working; Ctrl-C stops the server cleanly."""

from __future__ import annotations

import re
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import psutil
import pytest

import browser

POINT = (40.0, 150.0)  # m/s, kN


@pytest.fixture(scope="module")
def chromium() -> Path:
    return browser.chromium_or_skip()


@pytest.fixture(scope="module")
def server() -> Iterator[tuple[subprocess.Popen[str], str]]:
    from shimmylab.explore.client import launch

    proc, url = launch()
    assert url.startswith("http://127.0.0.1:")
    yield proc, url
    if proc.poll() is None:
        proc.kill()
        proc.wait(10)


def _map_code(page: Any) -> int:
    """The map's code at POINT (0: straight rolling stable), read from the drawn figure."""
    return int(page.evaluate("""([v, f]) => {
        const gd = document.querySelector('#map .js-plotly-plot');
        const h = gd.data.find(t => t.type === 'heatmap');
        const near = (a, x) => a.reduce(
            (b, y, i) => Math.abs(y - x) < Math.abs(a[b] - x) ? i : b, 0);
        return h.z[near(h.y, f)][near(h.x, v)];
    }""", list(POINT)))


def _wait_map(page: Any, code_is: str) -> None:
    page.wait_for_function("""([v, f, test]) => {
        const gd = document.querySelector('#map .js-plotly-plot');
        if (!gd || !gd.data) return false;
        const h = gd.data.find(t => t.type === 'heatmap');
        if (!h) return false;
        const near = (a, x) => a.reduce(
            (b, y, i) => Math.abs(y - x) < Math.abs(a[b] - x) ? i : b, 0);
        const c = h.z[near(h.y, f)][near(h.x, v)];
        return test === 'unstable' ? c > 0 : c === 0;
    }""", arg=[*POINT, code_is], timeout=60_000)


def _set_field(page: Any, name: str, text: str) -> None:
    box = page.locator(f"input.param-{name}, .param-{name} input").first
    box.fill(text)
    box.press("Enter")


def test_explore_in_the_browser(server: tuple[subprocess.Popen[str], str],
                                chromium: Path) -> None:
    proc, url = server
    outside: list[str] = []
    with browser.page(chromium, 1600, 1000) as (page, errors):
        page.on("request", lambda r: None if r.url.startswith(url) or
                r.url.startswith("data:") or r.url.startswith("blob:")
                else outside.append(r.url))
        page.goto(url)
        _wait_map(page, "unstable")  # torsional shimmy at (40 m/s, 150 kN) for Table 1
        # click the point: the pixel of (V, Fz) on the plot area
        xy = page.evaluate("""([v, f]) => {
            const gd = document.querySelector('#map .js-plotly-plot');
            const r = gd.querySelector('.nsewdrag').getBoundingClientRect();
            return [r.left + gd._fullLayout.xaxis.l2p(v), r.top + gd._fullLayout.yaxis.l2p(f)];
        }""", list(POINT))
        page.mouse.click(xy[0], xy[1])
        page.wait_for_function(
            "() => document.querySelector('#motion').innerText.includes('settles to')",
            timeout=60_000)
        motion = page.inner_text("#motion")
        found = re.search(r"torsional shimmy at ([0-9.]+) Hz", motion)
        assert found is not None, motion
        assert float(found.group(1)) == pytest.approx(10.6, abs=0.3), motion
        page.wait_for_function(
            "() => document.querySelector('#modes-panel table') !== null", timeout=30_000)
        assert "torsional" in page.inner_text("#modes-panel")
        page.wait_for_function(
            "() => document.querySelector('#stress-panel').innerText.includes('MPa')",
            timeout=60_000)
        page.wait_for_function(
            "() => document.querySelector('#orbits-panel').innerText.includes('stable')",
            timeout=60_000)
        # a stiffer torsional damper: the point becomes stable on the map
        _set_field(page, "c_psi", "1000 N*m*s/rad")
        _wait_map(page, "stable")
        assert _map_code(page) == 0
        # a bad value: its message beside the field, the gear and the page unchanged
        _set_field(page, "k_psi", "-5")
        page.wait_for_function(
            "() => document.querySelector('.error-k_psi').innerText.includes('k_psi')",
            timeout=30_000)
        assert "must be in" in page.inner_text(".error-k_psi")
        _set_field(page, "c_psi", "300 N*m*s/rad")  # still working: back to unstable
        _wait_map(page, "unstable")
        assert "must be in" in page.inner_text(".error-k_psi")
    assert not errors, errors
    assert not outside, outside  # offline: nothing but the local server
    assert proc.poll() is None  # the server lives on


def test_ctrl_c_stops_the_server_cleanly(server: tuple[subprocess.Popen[str], str]) -> None:
    proc, url = server
    kids = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    assert "stopped" in out
    assert "Traceback" not in err
    time.sleep(0.2)
    assert not [k for k in kids if k.is_running() and k.status() != psutil.STATUS_ZOMBIE]
