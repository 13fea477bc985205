"""Benchmark: the same three jobs on every model, against thota2009 in the same run.

    python benchmarks/models.py [--models thota2009,thota2010,...] [--repeat 3]

Per model, on its default gear (its first preset) at a force where it has Hopf points:
20 s of simulated time from a small disturbance of straight rolling (DOP853, compiled),
one linear Hopf scan in V over 0.5–180 m/s, and one periodic-orbit branch in V continued
from the first Hopf point of the equilibrium branch (collocation, NTST 40).  Prints the
median seconds of each job and its ratio to thota2009's, with the number of orbit points,
after one untimed warm-up run per model (compilation).  A user's model is given as
``file.py:Class``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np

from shimmylab.analyses.one_param import equilibrium_branch, orbit_branch
from shimmylab.analyses.simulation import simulate
from shimmylab.analyses.stability import linear_hopf_points
from shimmylab.model import get_model
from shimmylab.model.params import default_gear

# a force with Hopf points in 0.5–180 m/s for each built-in model's preset
FORCE_N = {"thota2009": 150e3, "thota2009_freeplay": 150e3, "torsion_only": 150e3,
           "thota2010": 60e3}


def _jobs(name: str) -> dict[str, float | int]:
    model = get_model(name)
    gear = default_gear(model)
    fz = FORCE_N.get(name, 150e3)
    p = model.param_vector(gear, 40.0, fz)
    x0 = model.straight_rolling(p) + 1e-3 * np.ones(model.n_states)
    out: dict[str, float | int] = {}
    t0 = time.perf_counter()
    simulate(40.0, fz, gear=gear, model=model, x0=x0, t_end=20.0)
    out["simulate_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    linear_hopf_points(model, gear, fz, 0.5, 180.0)
    out["hopf_scan_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    eq = equilibrium_branch(model, gear, "V", 0.5, 180.0, Fz=fz)
    hopf = eq.of_kind("H")
    if hopf:
        branch = orbit_branch(model, gear, hopf[0], "V", lower=0.5, upper=180.0)
        out["orbit_points"] = len(branch)
    else:
        out["orbit_points"] = 0
    out["orbit_branch_s"] = time.perf_counter() - t0
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", default="thota2009,thota2010,thota2009_freeplay,"
                        "torsion_only")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    names = [n for n in args.models.split(",") if n]
    if "thota2009" not in names:
        names.insert(0, "thota2009")
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}")
    results = {}
    for name in names:
        _jobs(name)  # warm-up: compilation and first-call costs
        runs = [_jobs(name) for _ in range(args.repeat)]
        results[name] = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    base = results["thota2009"]
    print(f"{'model':<22}{'simulate 20 s':>16}{'Hopf scan':>14}{'orbit branch':>16}"
          f"{'points':>8}")
    for name, r in results.items():
        cells = [f"{r[k]:7.3f} s {r[k] / base[k]:4.2f}x"
                 for k in ("simulate_s", "hopf_scan_s", "orbit_branch_s")]
        print(f"{name:<22}{cells[0]:>16}{cells[1]:>14}{cells[2]:>16}"
              f"{int(r['orbit_points']):>8}")


if __name__ == "__main__":
    main()
