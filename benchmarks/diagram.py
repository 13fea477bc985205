"""Benchmark: the parts of the two-parameter diagram (Fig. 3) and the rake study (Fig. 6b)
that shimmylab computes so far, each stage timed.

    python benchmarks/diagram.py

Stages: every Hopf curve in the (V, Fz) window (seeded from equilibrium branches at eight
forces) with its double-Hopf, degenerate-Hopf and extremal points; the two extremal points
of the Ht isola continued in the rake angle over [0°, 10°].  As a baseline measured in the
same run: one equilibrium branch in V, the unit every seed costs.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from shimmylab.analyses.one_param import equilibrium_branch
from shimmylab.analyses.two_param import codim2_points, hopf_curves, hopf_extremum_curve
from shimmylab.model.params import preset
from shimmylab.model.thota2009 import Thota2009


def main() -> None:
    model, gear = Thota2009(), preset("thota2009")
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}")
    bounds = {"V": (0.5, 200.0), "Fz": (1e3, 700e3)}
    hopf_curves(model, gear, bounds=bounds)  # warm-up
    t0 = time.perf_counter()
    eq = equilibrium_branch(model, gear, "V", 0.5, 200.0, Fz=300e3)
    t_eq = time.perf_counter() - t0
    t0 = time.perf_counter()
    curves = hopf_curves(model, gear, bounds=bounds)
    t_curves = time.perf_counter() - t0
    points = codim2_points(curves)
    print(f"Hopf curves: {len(curves)} curves, {sum(len(c) for c in curves)} points, "
          f"{t_curves:.2f} s")
    for sp in points:
        v, fz = sp.values["V"], sp.values["Fz"] / 1e3
        print(f"  {sp.label:4s} V = {v:9.4f} m/s  Fz = {fz:8.3f} kN")
    ht = [c for c in curves if c.attrs["mode"] == "torsional"][0]
    t0 = time.perf_counter()
    for label in ("Vmin1", "Vmax1"):
        e = hopf_extremum_curve(model, gear, ht, label)
        slope = np.polyfit(np.degrees(e["phi"]), e["V"], 1)[0]
        print(f"  {label}: {len(e)} points, slope {slope:.3f} m/s per degree")
    t_rake = time.perf_counter() - t0
    print(f"rake study (both extremes over 0°–10°): {t_rake:.2f} s")
    print(f"baseline: one equilibrium branch in V ({len(eq)} points) {t_eq:.3f} s; "
          f"curves / baseline = {t_curves / t_eq:.1f}")
    print("not yet computed: fold-of-cycles and torus curves, the region map")


if __name__ == "__main__":
    main()
