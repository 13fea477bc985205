"""Benchmark: the complete one-parameter diagram at Fz = 500 kN (paper Fig. 2b).

    python benchmarks/continuation.py [--ntst 40]

Times the equilibrium branch in V (0.5–180 m/s) with its Hopf points and l1, plus every
periodic-orbit branch born there, with all special points (SL, TR, PD) located, at the
default accuracy, and prints points per second and the total.  As a baseline measured in
the same run it times the same number of right-hand-side + Jacobian evaluations over the
collocation points done in a plain Python loop, one point at a time.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from shimmylab.analyses.one_param import diagram
from shimmylab.model.params import preset
from shimmylab.model.thota2009 import Thota2009


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ntst", type=int, default=40)
    parser.add_argument("--Fz", type=float, default=500e3)
    parser.add_argument("--kink", action="store_true",
                        help="also compare the switching-aware mesh with a plain one")
    args = parser.parse_args()
    model, gear = Thota2009(), preset("thota2009")
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}")
    diagram(model, gear, "V", 0.5, 180.0, Fz=args.Fz, ntst=args.ntst,
            isolated=False)  # warm-up / compile
    runs = []
    for _ in range(3):
        t0 = time.perf_counter()
        branches = diagram(model, gear, "V", 0.5, 180.0, Fz=args.Fz, ntst=args.ntst,
                           isolated=False)
        runs.append(time.perf_counter() - t0)
    total = min(runs)
    points = sum(len(b) for b in branches)
    print(f"Fz = {args.Fz / 1e3:g} kN, V 0.5–180 m/s, ntst = {args.ntst}, ncol = 4")
    for b in branches:
        labels = " ".join(f"{sp.label}@{sp.values['V']:.3f}" for sp in b.special_points)
        print(f"  {b.kind:11s} {len(b):5d} points  stop: {b.stop:13s} {labels}")
    print(f"  total {total:7.2f} s (best of 3; median {sorted(runs)[1]:.2f} s) for {points} "
          f"points: {points / total:7.1f} points/s (target <= 3 s)")
    t3 = time.perf_counter()
    extra = diagram(model, gear, "V", 0.5, 180.0, Fz=args.Fz, ntst=args.ntst)[len(branches):]
    print(f"  plus the search for branches no Hopf point reaches: {len(extra)} found in "
          f"{time.perf_counter() - t3:.2f} s")
    # baseline: the model evaluations of one Newton iteration, point by point in Python
    c = model.compiled()
    p = model.param_vector(gear, 40.0, args.Fz)
    x = np.random.default_rng(0).normal(scale=0.01, size=(args.ntst * 4, 5))
    t1 = time.perf_counter()
    for xi in x:
        c.rhs(xi, p)
        c.jac(xi, p)
    loop = time.perf_counter() - t1
    t2 = time.perf_counter()
    c.rhs(x, p)
    c.jac(x, p)
    vec = time.perf_counter() - t2
    print(f"  baseline: one residual + Jacobian sweep over {len(x)} collocation points: "
          f"Python loop {loop * 1e3:.2f} ms, vectorised {vec * 1e3:.2f} ms "
          f"(ratio {loop / vec:.0f})")
    if args.kink:
        kink_comparison(args.Fz)


def kink_comparison(fz: float) -> None:
    """Special points and the trivial multiplier with and without switching-aware meshes."""
    import shimmylab.analyses.one_param as op
    from shimmylab.analyses.one_param import starts
    from shimmylab.numerics.periodic.collocation import PeriodicProblem

    eq = op.equilibrium_branch(Fz=fz)
    aware = starts.periodic_problem

    def plain(c, p, idx, n, ntst, ncol, weights=None):  # adaptive mesh ignoring the kink
        return PeriodicProblem(c.rhs, c.jac, c.jac_p, p, idx, n, ntst=ntst, ncol=ncol,
                               state_weights=weights)

    print("kink of the aligning moment: switching-aware mesh against a plain adaptive one")
    try:
        for label, fn in (("switching-aware", aware), ("plain", plain)):
            starts.periodic_problem = fn
            for ntst in (40, 80):
                ob = op.orbit_branch(start=eq.special("Ht1"), lower=0.5, upper=180.0,
                                     Fz=fz, ntst=ntst)
                err = np.abs(ob["multipliers"] - 1).min(axis=1)[1:].max()
                pts = " ".join(f"{sp.label}@{sp.values['V']:.5f}" for sp in ob.special_points)
                print(f"  {label:16s} ntst {ntst:3d}: {pts}; max |trivial - 1| {err:.1e}")
    finally:
        starts.periodic_problem = aware


if __name__ == "__main__":
    main()
