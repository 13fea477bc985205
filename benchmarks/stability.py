"""Benchmark: mode tracking in the stability map and the Hopf scan, against the per-point
naming they replace, run in the same process (the machines are shared and noisy, so only
same-run ratios mean much).

    python benchmarks/stability.py [--repeat 3]

Prints
  * the 400 × 400 (V, Fz) stability map (1–250 m/s, 10–700 kN): ``stability_map`` (names
    tracked across the grid, cuts between exceptional points), the former map (modes named
    at each point by energy share, with its naming-jump masks; reconstructed below), and
    the batched eigenpairs alone;
  * ``linear_hopf_points`` at 150 kN and 540 kN on 0.5–300 m/s, and the former scan (a
    linear grid of 600 velocities, per-point names; reconstructed below); the new scan also
    on 0.5–1e4 and 0.1–1e4 m/s, the widest windows V allows (the former scan, on a linear
    grid, misses points there).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from shimmylab.analyses.stability import (
    linear_hopf_points,
    order_modes,
    precise_eigenvalue,
    stability_map,
)
from shimmylab.model.params import preset
from shimmylab.model.thota2009 import Thota2009
from shimmylab.numerics.eig import eig


def best(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


# ------------------------------------------------------------ the former algorithms
def former_map(model, gear, V, Fz):
    """The former stability_map's work: batched eigenpairs, names by energy share at each
    point, the per-mode fields and the masks of the edges where a name jumped."""
    p = model.param_vector(gear, V[None, :], Fz[:, None])
    w, v = eig(model.compiled().jac(np.zeros(model.n_states), p))
    m = order_modes(model, w, v, p)
    out = {"max_real": m.max_real, "stable": m.stable}
    lams = {}
    for g in model.oscillatory_groups:
        lam = lams[g] = m.of(g)
        out[f"{g}_real"] = lam.real
        out[f"{g}_frequency"] = np.abs(lam.imag) / (2 * np.pi)
        out[f"{g}_damping_ratio"] = -lam.real / np.abs(lam)
    for g, lam in lams.items():
        cut = np.zeros(lam.shape, dtype=bool)
        for axis in (0, 1):
            a = tuple(slice(None, -1) if k == axis else slice(None) for k in (0, 1))
            b = tuple(slice(1, None) if k == axis else slice(None) for k in (0, 1))
            own = np.abs(lam[a] - lam[b])
            swap = np.zeros(own.shape, dtype=bool)
            for h, other in lams.items():
                if h != g:
                    swap |= np.abs(lam[a] - other[b]) < own
            cut[a] |= swap
            cut[b] |= swap
        out[f"{g}_cut"] = cut
    return out


def former_hopf(model, gear, Fz, V_min=0.5, V_max=300.0, n_grid=600):
    """The former linear_hopf_points: sign changes of each per-point named mode's real part
    on a linear grid, refined by Brent on the LAPACK eigenvalue named the same way."""
    from scipy.optimize import brentq

    V = np.linspace(V_min, V_max, n_grid)
    p = model.param_vector(gear, V, Fz)
    w, v = eig(model.compiled().jac(np.zeros(model.n_states), p))
    m = order_modes(model, w, v, p)
    found = []
    for g in model.oscillatory_groups:
        sign = np.sign(m.of(g).real)
        for i in np.nonzero(sign[:-1] * sign[1:] < 0)[0]:
            def f(x, g=g):
                return precise_eigenvalue(model, model.param_vector(gear, x, Fz), g).real
            fa, fb = f(V[i]), f(V[i + 1])
            if fa * fb > 0:
                continue
            root = brentq(f, V[i], V[i + 1], xtol=1e-10, rtol=4 * np.finfo(float).eps)
            lam = precise_eigenvalue(model, model.param_vector(gear, root, Fz), g)
            if abs(lam.real) <= 1e-6 * abs(lam):
                found.append((float(root), g))
    return sorted(found)


# ------------------------------------------------------------ benchmarks
def bench_map(repeat: int) -> None:
    model, gear = Thota2009(), preset("thota2009")
    V, Fz = np.linspace(1, 250, 400), np.linspace(10e3, 700e3, 400)
    stability_map(model, gear, V[:4], Fz[:4])  # warm-up: kernels, imports
    former_map(model, gear, V[:4], Fz[:4])
    p = model.param_vector(gear, V[None, :], Fz[:, None])
    t_eig, _ = best(lambda: eig(model.compiled().jac(np.zeros(model.n_states), p)), repeat)
    t_old, _ = best(lambda: former_map(model, gear, V, Fz), repeat)
    t_new, ds = best(lambda: stability_map(model, gear, V, Fz), repeat)
    print("stability map: 400 x 400 (V, Fz) points, 1-250 m/s, 10-700 kN")
    print(f"  batched eigenpairs only         {t_eig:7.3f} s")
    print(f"  former map (per-point names)    {t_old:7.3f} s")
    print(f"  stability_map (tracked names)   {t_new:7.3f} s   ratio to former "
          f"{t_new / t_old:.2f}, to eigenpairs {t_new / t_eig:.2f}")
    print(f"    {ds.attrs['naming_residues']} residue cells, "
          f"{int(ds['naming_cut'].sum())} points next to the cut, "
          f"{ds.attrs['naming_unresolved_points']} unresolved")


def bench_hopf(repeat: int) -> None:
    model, gear = Thota2009(), preset("thota2009")
    linear_hopf_points(model, gear, 150e3)  # warm-up
    former_hopf(model, gear, 150e3)
    print("linear Hopf points of straight rolling in V at fixed Fz")
    for fz in (150e3, 540e3):
        t_old, old = best(lambda fz=fz: former_hopf(model, gear, fz), repeat)
        t_new, new = best(lambda fz=fz: linear_hopf_points(model, gear, fz), repeat)
        print(f"  {fz / 1e3:4.0f} kN, 0.5-300 m/s: former {t_old:6.3f} s "
              f"{[(round(v, 4), g) for v, g in old]}")
        print(f"  {'':23s}new    {t_new:6.3f} s "
              f"{[(round(h.V, 4), h.mode) for h in new]}   ratio {t_new / t_old:.2f}")
    for lo, hi in ((0.5, 1e4), (0.1, 1e4)):  # the widest windows V allows
        t_old, old = best(lambda lo=lo, hi=hi: former_hopf(model, gear, 150e3, lo, hi), 1)
        t_new, new = best(lambda lo=lo, hi=hi: linear_hopf_points(model, gear, 150e3, lo, hi),
                          1)
        print(f"   150 kN, {lo:g}-{hi:g} m/s: former {t_old:6.3f} s, {len(old)} points; new "
              f"{t_new:6.3f} s {[(round(h.V, 4), h.mode) for h in new]}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, "
          f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    bench_map(args.repeat)
    bench_hopf(args.repeat)


if __name__ == "__main__":
    main()
