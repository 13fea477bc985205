"""Benchmark: ``shimmylab paper`` from scratch (every curve and region map recomputed).

    python benchmarks/paper.py

Timed: the whole run (every figure of the paper and the validation table, its jobs on
one pool of ``os.cpu_count()`` processes; targets on two cores: 60 s with the compiled
kernels built first, 30 s with them cached), each stage from its start to its end, and
the processor time of the run (this process and every process it started: on a shared
machine the wall time varies with the load, the processor time much less; wall time
times cores over processor time is the share of the cores the run kept busy).  Baseline
measured in the same run: the one-parameter diagram of Fig. 2(a) (straight rolling and
the torsional shimmy branch in V at 150 kN) in this process, after a warm-up.
"""

from __future__ import annotations

import os
import resource
import sys
import tempfile
import time
from pathlib import Path

from shimmylab.analyses.one_param import diagram
from shimmylab.model.params import preset
from shimmylab.model.thota2009 import Thota2009
from shimmylab.paper import STAGES, run_paper


def _cpu() -> float:
    """Processor seconds (user + system) of this process and its finished children."""
    own, kids = (resource.getrusage(w) for w in (resource.RUSAGE_SELF,
                                                  resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}")
    model, gear = Thota2009(), preset("thota2009")
    diagram(model, gear, "V", 0.5, 180.0, Fz=150e3, isolated=False)  # warm-up
    t0 = time.perf_counter()
    diagram(model, gear, "V", 0.5, 180.0, Fz=150e3, isolated=False)
    base = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        cpu0 = _cpu()
        t0 = time.perf_counter()
        summary = run_paper(Path(tmp) / "paper", reuse=False)
        total = time.perf_counter() - t0
        cpu = _cpu() - cpu0
    for name, seconds in sorted(summary["stage_seconds"].items(), key=lambda kv: -kv[1]):
        print(f"  {name:6s} {STAGES[name][0]:46s} {seconds:7.1f} s  "
              f"({seconds / base:6.1f} × baseline)")
    busy = sum(summary["stage_seconds"].values())
    print(f"whole run: {total:.1f} s wall (target < 60 s, < 30 s with cached kernels), "
          f"stages {busy:.1f} s summed, on {summary['workers']} workers; status: "
          f"{summary['status']}")
    print(f"processor time: {cpu:.1f} s (this process and its workers); cores kept busy "
          f"{cpu / total / summary['workers']:.0%}; load {os.getloadavg()[0]:.2f}")
    print(f"baseline: Fig. 2(a) diagram {base:.2f} s; whole run / baseline = "
          f"{total / base:.0f}")


if __name__ == "__main__":
    main()
