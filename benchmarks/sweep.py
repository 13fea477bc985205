"""Benchmark: a 1 000-point simulation-summary sweep on one and on all cores (target: >= 1.7x
on 2 cores), and the numbers behind a projection to more workers.

    python benchmarks/sweep.py [--points 1000]

Timed, each in the same run:

* the per-point cost: the summary analysis evaluated in this process (no dask);
* the sweep through ``run_sweep`` on a LocalCluster of 1 worker (the baseline) and of one
  worker per core, from cluster start to the written netCDF file; each sweep is
  also timed without the cluster start-up, from the first submitted chunk to the last
  stored one (the part that scales);
* the scheduler's cost per task: 2 000 empty tasks through the same kind of cluster.

Projection: with t_p the per-point cost, c points per chunk and o the per-task overhead of
the client (submit, result transfer, checkpoint write), n workers process
n / (t_p + o / c) points per second until the client's own rate c / o is reached.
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
    """(total seconds, seconds from the first to the last chunk)."""
    marks: list[float] = []

    def progress(done: int, total: int) -> None:
        marks.append(time.perf_counter())

    t0 = time.perf_counter()
    run_sweep(spec, folder / f"w{workers}.nc", workers=workers, progress=progress)
    total = time.perf_counter() - t0
    return total, marks[-1] - marks[0]


def _task_overhead(n_tasks: int = 2000) -> float:
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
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
        one, one_run = _sweep(spec, 1, Path(tmp))
        many, many_run = _sweep(spec, cores, Path(tmp))
    n = spec.n_points
    print(f"{n} points, chunks of {args.chunk}:")
    print(f"  1 worker:      {one:6.1f} s total ({n / one:6.1f} points/s), "
          f"{one_run:6.1f} s chunks ({n / one_run:6.1f} points/s)")
    print(f"  {cores} workers:     {many:6.1f} s total ({n / many:6.1f} points/s), "
          f"{many_run:6.1f} s chunks ({n / many_run:6.1f} points/s)")
    print(f"  speed-up on {cores} cores: {one / many:.2f}x total, {one_run / many_run:.2f}x "
          f"chunks (target >= 1.7x); parallel efficiency {one / many / cores:.0%} total")
    o = _task_overhead()
    start_up = one - one_run
    print(f"scheduler overhead per task (2000 empty tasks): {1e3 * o:.2f} ms; "
          f"cluster start-up and write about {start_up:.1f} s")
    per_point = t_point + o / args.chunk
    for workers in (1, 2, 4, 8, 16, 32, 64):
        rate = min(workers / per_point, args.chunk / o)
        print(f"  projected {workers:3d} workers: {rate:7.0f} points/s "
              f"({n * 1000 / rate / 1000:.1f} s for {n} points + start-up)")


if __name__ == "__main__":
    main()
