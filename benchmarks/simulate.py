"""Benchmark: simulation, CLI start-up and the stability map, each against a baseline run in
the same process (the machines are shared and noisy, so only same-run ratios mean much).

    python benchmarks/simulate.py [--repeat 20]

Prints, for 20 s simulated at (40 m/s, 150 kN), rtol 1e-8, outputs every 1 ms:
  * the compiled DOP853 path (after warm-up) and scipy's DOP853 with a plain numpy
    right-hand side at the same tolerances and output times, wall times, RHS evaluations and
    the ratio;
  * the cold (empty cache) and warm start-up of ``shimmylab simulate`` in a new process;
  * the 400 × 400 (V, Fz) stability map with the batched eigen-solver, with numpy's batched
    LAPACK eig, and a Python loop over points (timed on a sample, scaled to 160 000 points).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from shimmylab.analyses.simulation import simulate
from shimmylab.analyses.stability import stability_map
from shimmylab.model.params import preset
from shimmylab.model.thota2009 import Thota2009

V, FZ, T_END, RTOL, ATOL, DT = 40.0, 150e3, 20.0, 1e-8, 1e-12, 1e-3


def plain_numpy_rhs(g):
    """Eqs. (2)-(4) as an ordinary numpy function, the way one writes it for scipy."""
    e_eff = g.e * np.cos(g.phi) + (g.R + g.e * np.sin(g.phi)) * np.tan(g.phi)

    def rhs(t, x):
        psi, psi_d, delta, delta_d, lam = x
        theta = psi * np.cos(g.phi)
        alpha = np.arctan(lam / g.L)
        m_ka = (g.k_alpha * g.alpha_m / np.pi * np.sin(alpha * np.pi / g.alpha_m) * FZ
                if abs(alpha) <= g.alpha_m else 0.0)
        a7 = np.arctan(7 * np.tan(alpha))
        f_kl = g.k_lambda * a7 * np.cos(0.95 * a7) * FZ
        m_dl = g.c_lambda * psi_d * np.cos(g.phi) / V
        psi_dd = -(g.k_psi * psi + g.c_psi * psi_d + m_ka + e_eff * f_kl + m_dl
                   - FZ * np.sin(g.phi) * e_eff * np.sin(theta)) / g.Iz
        delta_dd = -(g.k_delta * delta + g.c_delta * delta_d
                     + g.lg * f_kl * np.cos(theta) * np.cos(g.phi)
                     - FZ * e_eff * np.sin(theta)) / g.Ix
        lam_d = (-V / g.L * lam + V * np.sin(theta) + g.lg * delta_d * np.cos(delta)
                 + (e_eff - g.h) * np.cos(theta) * psi_d * np.cos(g.phi))
        return np.array([psi_d, psi_dd, delta_d, delta_dd, lam_d])

    return rhs


def best(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), float(np.median(times)), out


def bench_simulation(repeat: int) -> None:
    from scipy.integrate import solve_ivp

    gear = preset("thota2009")
    simulate(V, FZ, t_end=T_END, rtol=RTOL, atol=ATOL, dt_out=DT)  # warm-up / compile
    t_min, t_med, traj = best(lambda: simulate(V, FZ, t_end=T_END, rtol=RTOL, atol=ATOL,
                                               dt_out=DT), repeat)
    rhs = plain_numpy_rhs(gear)
    x0 = np.array([0.01, 0, 0, 0, 0.0])
    t_eval = np.linspace(0, T_END, int(round(T_END / DT)) + 1)
    s_min, s_med, ref = best(lambda: solve_ivp(rhs, (0, T_END), x0, method="DOP853",
                                               rtol=RTOL, atol=ATOL, t_eval=t_eval),
                             max(1, repeat // 10))
    diff = np.abs(traj.x - ref.y.T).max(axis=0) / np.abs(ref.y.T).max(axis=0)
    print(f"simulation: 20 s at (40 m/s, 150 kN), rtol {RTOL:g}, atol {ATOL:g}, "
          f"outputs every {DT * 1e3:g} ms")
    print(f"  compiled DOP853     {t_min * 1e3:8.2f} ms (median {t_med * 1e3:.2f} ms), "
          f"nfev {traj.nfev}, steps {traj.n_accept} accepted / {traj.n_reject} rejected")
    print(f"  scipy DOP853+numpy  {s_min * 1e3:8.2f} ms (median {s_med * 1e3:.2f} ms), "
          f"nfev {ref.nfev}")
    print(f"  speed-up            {s_min / t_min:8.1f} x   (target >= 50 x, <= 10 ms)")
    print(f"  max relative difference between the two solutions: {diff.max():.2e}")


def bench_cli() -> None:
    cmd = [sys.executable, "-m", "shimmylab", "simulate", "--V", "40", "--Fz", "150kN",
           "--t-end", "20", "--json"]
    base = [sys.executable, "-c", "import numpy"]
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, SHIMMYLAB_CACHE_DIR=cache)
        times = {}
        for label, c in (("python + numpy", base), ("cold cache", cmd), ("warm cache", cmd),
                         ("warm cache again", cmd)):
            t0 = time.perf_counter()
            subprocess.run(c, env=env, check=True, capture_output=True)
            times[label] = time.perf_counter() - t0
    print("CLI start-up: shimmylab simulate --V 40 --Fz 150kN --t-end 20 (new process)")
    for label, t in times.items():
        print(f"  {label:18s} {t:7.2f} s")
    warm = min(times["warm cache"], times["warm cache again"])
    print(f"  warm / cold         {warm / times['cold cache']:7.3f}   (target: warm < 2 s)")


def bench_map() -> None:
    model, gear = Thota2009(), preset("thota2009")
    Vg = np.linspace(1, 250, 400)
    Fg = np.linspace(10e3, 700e3, 400)
    stability_map(model, gear, Vg[:4], Fg[:4])  # warm-up
    t_map, _, _ = best(lambda: stability_map(model, gear, Vg, Fg), 3)
    p = model.param_vector(gear, Vg[None, :], Fg[:, None])
    jac = model.compiled().jac(np.zeros(5), p)
    t_lapack, _, _ = best(lambda: np.linalg.eig(jac), 2)
    sample = [(v, f) for v in Vg[::10] for f in Fg[::10]]
    jac_fn, x0 = model.compiled().jac, np.zeros(5)
    t0 = time.perf_counter()
    for v, f in sample:  # the plain way: one Jacobian and one LAPACK call per point
        np.linalg.eig(jac_fn(x0, model.param_vector(gear, v, f)))
    t_loop = (time.perf_counter() - t0) / len(sample) * Vg.size * Fg.size
    print("stability map: 400 x 400 (V, Fz) points, eigenvalues + named modes")
    print(f"  shimmylab.stability_map      {t_map:7.3f} s   (target <= 1 s)")
    print(f"  numpy.linalg.eig (batched)   {t_lapack:7.3f} s   eigenpairs only, "
          f"ratio {t_lapack / t_map:.2f}")
    print(f"  Python loop over points      {t_loop:7.1f} s   jacobian + eig per point, timed on "
          f"{len(sample)} points, ratio {t_loop / t_map:.0f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--skip-cli", action="store_true")
    args = parser.parse_args()
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, "
          f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    bench_simulation(args.repeat)
    if not args.skip_cli:
        bench_cli()
    bench_map()


if __name__ == "__main__":
    main()
