"""Benchmark: start-up of the command line, whole processes.

    python benchmarks/startup.py [--runs 7]

Times ``shimmylab --help`` and ``shimmylab hopf --Fz 150kN`` as new processes (interpreter,
imports, loading of the generated model and the computation included; targets 0.3 s and
0.8 s on two cores) and, as the baseline measured in the same run, the bare interpreter
(``python -c pass``).  Prints the median and the range of ``--runs`` runs of each, run in
turn, and the ratio of each median to the baseline's.  Byte-code caching is on for the runs
(as after an installation), whatever PYTHONDONTWRITEBYTECODE says.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

COMMANDS = {
    "python -c pass (baseline)": [sys.executable, "-c", "pass"],
    "shimmylab --help": [sys.executable, "-m", "shimmylab", "--help"],
    "shimmylab hopf --Fz 150kN": [sys.executable, "-m", "shimmylab", "hopf", "--Fz", "150kN"],
}
TARGETS_S = {"shimmylab --help": 0.3, "shimmylab hopf --Fz 150kN": 0.8}


def _once(argv: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   check=True)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}")
    for argv in COMMANDS.values():  # warm: byte code, generated model, kernel caches
        _once(argv, env)
    times: dict[str, list[float]] = {name: [] for name in COMMANDS}
    for _ in range(args.runs):  # in turn, so that load changes hit every command alike
        for name, argv in COMMANDS.items():
            times[name].append(_once(argv, env))
    base = statistics.median(times["python -c pass (baseline)"])
    for name, values in times.items():
        med = statistics.median(values)
        target = TARGETS_S.get(name)
        goal = f", target <= {target:.1f} s" if target is not None else ""
        print(f"  {name:28s} median {med:.3f} s (range {min(values):.3f}-{max(values):.3f} s)"
              f", {med / base:5.1f} x baseline{goal}")


if __name__ == "__main__":
    main()
