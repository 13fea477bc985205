"""Benchmark: a 1 000-point simulation-summary sweep on one and on all cores (target: >= 1.7x
on 2 cores), and the numbers behind a projection to more workers.

    python benchmarks/sweep.py [--points 1000]

Timed, each in the same run:

* the per-point cost: the summary analysis evaluated in this process (no dask);
* the sweep through ``run_sweep`` on a LocalCluster of 1 worker (the baseline) and of one
  worker per core, end to end (cluster start, worker warm-up, chunks, assembling and
  writing the netCDF file), and in steady state: points per second from the first stored
  chunk to the last;
* the scheduler's cost per task: 2 000 empty tasks through the same kind of cluster.

Projection: with t_p the per-point cost in a worker (steady state, 1 worker), c points per
chunk and o the per-task overhead of the scheduler, n workers process n / t_p points per
second until the scheduler's own rate c / o is reached, plus the fixed cost per run.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

from shimmylab.model.params import preset
from shimmylab.sweep import parse_spec, run_sweep
from shimmylab.sweep.analyses import evaluate_point

SPEC = """
[sweep]
analysis = "summary"
chunk = {chunk}
[grid]
V = "5:150:{nv}"
Fz = "50kN:450kN:{nf}"
"""


def _sweep(spec, workers: int, folder: Path) -> tuple[float, float]:
    """(total seconds, steady-state points per second from the first to the last chunk)."""
    marks: list[float] = []

    def progress(done: int, total: int) -> None:
        marks.append((time.perf_counter(), done))

    t0 = time.perf_counter()
    run_sweep(spec, folder / f"w{workers}.nc", workers=workers, progress=progress)
    total = time.perf_counter() - t0
    (t1, n1), (t2, n2) = marks[1], marks[-1]  # marks[0]: before the cluster starts
    return total, (n2 - n1) / (t2 - t1)


def _task_overhead(n_tasks: int = 2000) -> float:
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        client.gather(client.map(abs, range(50)))
        t0 = time.perf_counter()
        client.gather(client.map(abs, range(-n_tasks, 0)))
        return (time.perf_counter() - t0) / n_tasks


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--points", type=int, default=1000)
    parser.add_argument("--chunk", type=int, default=10)
    args = parser.parse_args()
    nf = 20
    nv = max(args.points // nf, 2)
    cores = os.cpu_count() or 1
    print(f"python {sys.version.split()[0]}, {cores} cores, load {os.getloadavg()[0]:.2f}")
    spec = parse_spec(SPEC.format(chunk=args.chunk, nv=nv, nf=nf))
    gear = preset("thota2009")
    evaluate_point("summary", spec.model, gear, spec.point(0), spec.options)  # warm-up
    t0 = time.perf_counter()
    n_probe = 40
    for i in range(0, spec.n_points, spec.n_points // n_probe):
        evaluate_point("summary", spec.model, gear, spec.point(i), spec.options)
    t_point = (time.perf_counter() - t0) / n_probe
    print(f"per point (in process, mean of {n_probe}): {1e3 * t_point:.1f} ms")
    with tempfile.TemporaryDirectory() as tmp:
        one, one_rate = _sweep(spec, 1, Path(tmp))
        many, many_rate = _sweep(spec, cores, Path(tmp))
    n = spec.n_points
    print(f"{n} points, chunks of {args.chunk}:")
    print(f"  1 worker:  {one:6.1f} s end to end ({n / one:6.1f} points/s), steady state "
          f"{one_rate:6.1f} points/s ({1e3 / one_rate:.1f} ms per point)")
    print(f"  {cores} workers: {many:6.1f} s end to end ({n / many:6.1f} points/s), steady state "
          f"{many_rate:6.1f} points/s")
    print(f"  speed-up on {cores} cores: {many_rate / one_rate:.2f}x steady state, "
          f"{one / many:.2f}x end to end (target >= 1.7x); parallel efficiency "
          f"{many_rate / one_rate / cores:.0%} steady, {one / many / cores:.0%} end to end")
    fixed = one - n / one_rate
    print(f"  fixed cost per run (cluster start, warm-up, assembling, writing): about "
          f"{fixed:.1f} s")
    o = _task_overhead()
    print(f"scheduler overhead per task (2000 empty tasks): {1e3 * o:.2f} ms")
    per_point = 1.0 / one_rate
    for workers in (1, 2, 4, 8, 16, 32, 64, 128):
        rate = min(workers / per_point, args.chunk / o)
        print(f"  projected {workers:3d} workers: {rate:7.0f} points/s, "
              f"{fixed + n / rate:5.1f} s for {n} points")


if __name__ == "__main__":
    main()
