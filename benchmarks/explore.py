"""Benchmark: ``shimmylab explore`` — map updates, time to first paint, concurrent sessions.

    python benchmarks/explore.py [--sessions 20] [--updates 10] [--grid 200] [--no-browser]

Printed:

* **update against grid size**: for each grid (50 … 200 points a side), the time of one
  map update of a new gear in this process — the linear map (eigenvalues at every grid
  point, mode tracking) plus the Hopf curves, the figure built and encoded as the server
  sends it — against the baseline measured in the same run: the stability map of that
  grid alone (``stability_map``, what the map is built from).  Target: ≤ 1 s for 200 × 200
  with the Hopf curves.
* **first paint**: from starting ``shimmylab explore --no-browser`` to the map drawn in
  headless Chromium (Debian's, as in the browser test), the server's start-up included.
* **load**: ``--sessions`` concurrent sessions on 127.0.0.1, each changing c_psi to a value
  of its own and redrawing the map ``--updates`` times over HTTP (every update a gear the
  server has not seen, so nothing comes from its caches); the median and 95th percentile
  of the update times and the number of failed requests.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def update_against_grid() -> None:
    import numpy as np

    from shimmylab.analyses.stability import stability_map
    from shimmylab.explore import compute
    from shimmylab.explore.app import Explorer, map_figure
    from shimmylab.model.params import preset
    from shimmylab.model.thota2009 import Thota2009

    model, gear = Thota2009(), preset("thota2009")
    ex = Explorer(model, gear)
    map_figure(ex, gear, 50, "linear", None)  # warm-up: kernels loaded
    print(f"{'grid':>9s} {'update (s)':>11s} {'map alone (s)':>14s} {'ratio':>6s}")
    k = 0
    for size in compute.GRID_SIZES:
        runs, base = [], []
        for _ in range(3):
            k += 1
            g = gear.replace(c_psi=300.0 + 7.0 * k)  # a new gear: nothing cached
            t0 = time.perf_counter()
            fig, _ = map_figure(ex, g, size, "linear", None)
            json.dumps(fig)
            runs.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            stability_map(model, g, np.linspace(*compute.WINDOW["V"], size),
                          np.linspace(*compute.WINDOW["Fz"], size))
            base.append(time.perf_counter() - t0)
        a, b = statistics.median(runs), statistics.median(base)
        print(f"{size:4d}x{size:<4d} {a:11.3f} {b:14.3f} {a / b:6.2f}"
              + ("   target <= 1 s" if size == 200 else ""))


def _start_server() -> tuple[subprocess.Popen[str], str, float]:
    from shimmylab.explore.client import launch

    t0 = time.perf_counter()
    proc, url = launch()
    return proc, url, t0


def _stop(proc: subprocess.Popen[str]) -> None:
    import signal

    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(20)
    except subprocess.TimeoutExpired:
        proc.kill()


def first_paint() -> None:
    sys.path.insert(0, str(ROOT / "tests"))
    import browser

    path = browser.chromium_path()
    if path is None:
        print(f"first paint: not measured ({browser.why_not})")
        return
    from playwright.sync_api import sync_playwright

    proc, url, t0 = _start_server()
    try:
        listening = time.perf_counter() - t0
        with sync_playwright() as pw:
            b = pw.chromium.launch(executable_path=str(path), args=browser.CHROMIUM_ARGS)
            page = b.new_page(viewport={"width": 1600, "height": 1000})
            t1 = time.perf_counter()
            page.goto(url)
            page.wait_for_function("""() => {
                const gd = document.querySelector('#map .js-plotly-plot');
                return gd && gd.data && gd.data.some(t => t.type === 'heatmap')
                    && gd.querySelector('.heatmaplayer image, .hm image, image') !== null;
            }""", timeout=120_000)
            painted = time.perf_counter()
            b.close()
        print(f"first paint: {painted - t0:.2f} s from the command (server listening after "
              f"{listening:.2f} s; page load to the map drawn {painted - t1:.2f} s, "
              f"browser start excluded)")
    finally:
        _stop(proc)


def load(sessions: int, updates: int, grid: int) -> None:
    from shimmylab.explore.client import Session

    proc, url, _ = _start_server()
    times: list[float] = []
    failures: list[str] = []
    lock = threading.Lock()
    try:
        Session(url).draw_map(50)  # warm-up of the server's kernels

        def one(k: int) -> None:
            try:
                s = Session(url)
                for u in range(updates):
                    c_psi = 310.0 + 3.0 * (k * updates + u)  # a gear of its own each time
                    s.set_fields({"c_psi": f"{c_psi:g} N*m*s/rad"})
                    seconds, answer = s.draw_map(grid)
                    if "map" not in answer:
                        raise RuntimeError(f"no map in the answer: {answer}")
                    with lock:
                        times.append(seconds)
            except Exception as err:  # (counted and printed)
                with lock:
                    failures.append(f"session {k}: {type(err).__name__}: {err}")

        t0 = time.perf_counter()
        threads = [threading.Thread(target=one, args=(k,)) for k in range(sessions)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        wall = time.perf_counter() - t0
    finally:
        _stop(proc)
    times.sort()
    p95 = times[min(len(times) - 1, int(0.95 * len(times)))] if times else float("nan")
    print(f"load: {sessions} sessions x {updates} map updates ({grid} x {grid}, each a new "
          f"gear): {len(times)} done, {len(failures)} failed, in {wall:.1f} s; update time "
          f"median {statistics.median(times) if times else float('nan'):.2f} s, "
          f"95th percentile {p95:.2f} s")
    for f in failures[:5]:
        print("  " + f)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=20)
    parser.add_argument("--updates", type=int, default=10)
    parser.add_argument("--grid", type=int, default=200)
    parser.add_argument("--no-browser", action="store_true",
                        help="skip the first-paint measurement")
    args = parser.parse_args()
    if not 1 <= args.sessions <= 200 or not 1 <= args.updates <= 100:
        raise SystemExit("error: --sessions takes 1 to 200 and --updates 1 to 100")
    if args.grid not in (50, 100, 150, 200):
        raise SystemExit("error: --grid takes 50, 100, 150 or 200")
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}")
    update_against_grid()
    if not args.no_browser:
        first_paint()
    load(args.sessions, args.updates, args.grid)


if __name__ == "__main__":
    main()
