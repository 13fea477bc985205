"""Running a sweep on ``dask.distributed``, with checkpoints, and assembling the Dataset.

One code path for every machine: the chunks of a sweep are tasks of a ``dask.distributed``
client, connected to the scheduler given (``--scheduler`` or ``DASK_SCHEDULER_ADDRESS``) or
to an embedded ``LocalCluster`` of one single-threaded worker process per core.  The client
stores each finished chunk at once (:mod:`shimmylab.sweep.store`), so the workers need no
shared file system, a lost worker only costs its running chunk (the scheduler runs it
again elsewhere), and a killed run resumes from the stored chunks.  Every point is computed
from the sweep definition alone, so the result does not depend on where or in which order
its chunks ran.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from shimmylab.errors import InputError
from shimmylab.sweep.analyses import ANALYSES, Output, evaluate_point
from shimmylab.sweep.spec import SweepSpec
from shimmylab.sweep.store import Checkpoint, parts_folder

__all__ = ["SweepInterrupted", "SweepOutcome", "assemble", "run_chunk", "run_sweep"]

SUFFIXES = (".nc", ".zarr")


@dataclass(frozen=True)
class SweepOutcome:
    """What a run did.

    Attributes
    ----------
    dataset
        The complete result.
    path
        Where it was written.
    n_points, computed, reused, failed
        Points in all, computed by this run, loaded from checkpoints, and with a failed
        status.
    seconds
        Wall time of this run, s.
    workers
        Worker processes (threads) the scheduler had when the run started.
    scheduler, dashboard
        Scheduler address (None: the embedded local cluster) and its dashboard link.
    """

    dataset: xr.Dataset
    path: Path
    n_points: int
    computed: int
    reused: int
    failed: int
    seconds: float
    workers: int
    scheduler: str | None
    dashboard: str | None

    def as_dict(self) -> dict[str, Any]:
        return {"path": str(self.path), "n_points": self.n_points, "computed": self.computed,
                "reused": self.reused, "failed": self.failed, "seconds": self.seconds,
                "workers": self.workers, "scheduler": self.scheduler,
                "dashboard": self.dashboard,
                "points_per_second": self.computed / self.seconds if self.seconds > 0 else None}


class SweepInterrupted(Exception):
    """The run was interrupted; ``stored`` of ``total`` chunks are in the checkpoint."""

    def __init__(self, stored: int, total: int, folder: Path) -> None:
        self.stored, self.total, self.folder = stored, total, folder
        super().__init__(f"interrupted: {stored} of {total} chunks are stored in {folder.name}; "
                         "run again with --resume to compute the rest")


def run_chunk(spec: SweepSpec, indices: np.ndarray) -> dict[str, np.ndarray]:
    """Evaluate the points ``indices`` of ``spec``: output name → array over the points."""
    from shimmylab.sweep.analyses import _model

    analysis = ANALYSES[spec.analysis]
    outputs = analysis.outputs(_model(spec.model), spec.options)
    arrays = {o.name: o.empty(len(indices)) for o in outputs}
    status = np.full(len(indices), "", dtype=object)
    for j, i in enumerate(indices):
        result, status[j] = evaluate_point(spec.analysis, spec.model, spec.gear,
                                           spec.point(int(i)), spec.options)
        for name, value in result.items():
            arrays[name][j] = value
    arrays["status"] = status
    return arrays


def warm_up(spec: SweepSpec) -> None:
    """Compute the sweep's first point once, in the calling worker's main thread.

    Run on every worker (``client.run``) before the chunks are submitted.  Measured on a
    two-core machine: when the first evaluation of a worker happened in its task thread
    instead, every later chunk of a summary sweep ran about 1.5 times slower (15.8 s
    against 10.4 s for 1 000 points on two workers); a worker that joins later runs
    unwarmed, only slower.
    """
    run_chunk(spec, np.arange(1))


def _check_out(out: Path) -> None:
    if out.suffix.lower() not in SUFFIXES:
        raise InputError("--out", str(out), "a file name ending in .nc (netCDF) or .zarr")
    if out.suffix.lower() == ".zarr":
        try:
            import zarr  # noqa: F401
        except ImportError:
            raise InputError("--out", str(out), "a .nc file (writing .zarr needs the zarr "
                             "package: pip install zarr)") from None


def _client(scheduler: str | None, workers: int | None) -> tuple[Any, Any, str | None]:
    """(client, local cluster or None, scheduler address or None)."""
    from dask.distributed import Client, LocalCluster

    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    if address:
        try:
            return Client(address, timeout="15s", set_as_default=False), None, address
        except (OSError, TimeoutError) as err:
            raise InputError("--scheduler", address, "the address of a running dask scheduler, "
                             f"e.g. tcp://HOST:8786 ({type(err).__name__})") from None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.ERROR)
    return Client(cluster, set_as_default=False), cluster, None


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    on_start: Callable[[int, str | None, str | None], None] | None = None,
) -> SweepOutcome:
    """Run a sweep and write its Dataset to ``out`` (.nc, or .zarr with zarr installed).

    Parameters
    ----------
    spec
        The sweep (:func:`~shimmylab.sweep.spec.load_spec`).
    out
        Result file; the checkpoint folder ``<out>.parts`` lives beside it until the result
        is written.
    scheduler
        Address of a dask scheduler, e.g. ``tcp://10.0.0.5:8786``; default the
        ``DASK_SCHEDULER_ADDRESS`` environment variable, else a local cluster.
    workers
        Worker processes of the local cluster (default: one per core).
    resume
        Continue from the checkpoint folder of an interrupted run of the same sweep.
    progress
        Called with (points finished, points in all) as chunks finish.
    on_start
        Called once with (workers, scheduler address, dashboard link) when connected.

    Raises
    ------
    InputError
        Bad ``out``, an unreachable scheduler, or a checkpoint that cannot be resumed.
    SweepInterrupted
        On Ctrl-C; finished chunks are kept.
    """
    out = Path(out)
    _check_out(out)
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise InputError("--workers", workers, "an integer >= 1")
    started = time.perf_counter()
    store = Checkpoint(parts_folder(out), spec)
    chunks = spec.chunks()
    if resume and not store.folder.exists() and out.exists() and _complete(out, spec):
        ds = _open(out)
        return SweepOutcome(ds, out, spec.n_points, 0, spec.n_points, _failed(ds), 0.0, 0,
                            None, None)
    done = store.open(resume)
    todo = [k for k in range(len(chunks)) if k not in done]
    reused = sum(len(chunks[k]) for k in done)
    n_finished = reused
    if progress:
        progress(n_finished, spec.n_points)
    n_workers, address, dashboard = 0, None, None
    if todo:
        client, cluster, address = _client(scheduler, workers)
        try:
            info = client.scheduler_info()
            n_workers = sum(w.get("nthreads", 1) for w in info.get("workers", {}).values())
            dashboard = client.dashboard_link if address else None
            if on_start:
                on_start(n_workers, address, dashboard)
            n_finished = _compute(client, spec, chunks, todo, store, n_finished, progress,
                                  max(4 * max(n_workers, 1), 8))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    ds = assemble(spec, store)
    _write(ds, out)
    store.remove()
    return SweepOutcome(ds, out, spec.n_points, spec.n_points - reused, reused, _failed(ds),
                        time.perf_counter() - started, n_workers, address, dashboard)


def _compute(client: Any, spec: SweepSpec, chunks: list[np.ndarray], todo: list[int],
             store: Checkpoint, n_finished: int, progress: Callable[[int, int], None] | None,
             window: int) -> int:
    """Submit the missing chunks (at most ``window`` in flight) and store each result."""
    from dask.distributed import as_completed
    from distributed.scheduler import KilledWorker

    token = uuid.uuid4().hex[:8]
    client.run(warm_up, spec)
    spec_future = client.scatter(spec, broadcast=True, hash=False)
    queue = list(todo)
    number: dict[str, int] = {}

    def submit() -> Any:
        k = queue.pop(0)
        fut = client.submit(run_chunk, spec_future, chunks[k], key=f"shimmylab-chunk-{k}-{token}",
                            retries=0)
        number[fut.key] = k
        return fut

    running = as_completed([submit() for _ in range(min(window, len(queue)))], loop=client.loop)
    try:
        for fut in running:
            k = number.pop(fut.key)
            try:
                arrays = fut.result()
            except KilledWorker:
                raise RuntimeError(f"chunk {k} (points {chunks[k][0]}–{chunks[k][-1]}) killed "
                                   "the workers that ran it several times") from None
            store.save(k, arrays)
            fut.release()
            n_finished += len(chunks[k])
            if progress:
                progress(n_finished, spec.n_points)
            if queue:
                running.add(submit())
    except KeyboardInterrupt:
        raise SweepInterrupted(len(store.finished()), len(chunks), store.folder) from None
    return n_finished


def assemble(spec: SweepSpec, store: Checkpoint) -> xr.Dataset:
    """The Dataset of a sweep whose chunks are all stored."""
    from shimmylab.sweep.analyses import _model

    model = _model(spec.model)
    analysis = ANALYSES[spec.analysis]
    outputs: list[Output] = analysis.outputs(model, spec.options)
    n = spec.n_points
    full = {o.name: o.empty(n) for o in outputs}
    status = np.full(n, "", dtype=object)
    for k, idx in enumerate(spec.chunks()):
        part = store.load(k)
        for o in outputs:
            full[o.name][idx] = part[o.name]
        status[idx] = part["status"]
    dims = spec.dims
    shape = spec.shape
    data_vars: dict[str, Any] = {}
    for o in outputs:
        values = full[o.name].reshape(shape + o.shape)
        data_vars[o.name] = xr.Variable(dims + tuple(d for d, _ in o.dims), values,
                                        {"units": o.unit, "long_name": o.description})
    data_vars["status"] = xr.Variable(dims, status.reshape(shape),
                                      {"long_name": "ok, or why the point has no result"})
    coords: dict[str, Any] = {name: (name, v, {"units": spec.units.get(name, "")})
                              for name, v in spec.grid.items()}
    if spec.n_samples:
        coords["sample"] = ("sample", np.arange(spec.n_samples))
        for name, v in spec.samples.items():
            coords[name] = ("sample", v, {"units": spec.units.get(name, ""),
                                          "distribution": json.dumps(spec.distributions[name])})
    from shimmylab import __version__

    attrs = {"title": f"shimmylab sweep: {spec.analysis}", "analysis": spec.analysis,
             "analysis_description": analysis.description, "model": spec.model,
             "gear": spec.gear.name, "gear_parameters_SI": json.dumps(spec.gear.as_dict()),
             "fixed_SI": json.dumps(spec.fixed), "options_SI": json.dumps(spec.options),
             "seed": spec.seed, "fingerprint": spec.fingerprint, "spec": spec.source,
             "shimmylab_version": __version__}
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def _write(ds: xr.Dataset, out: Path) -> None:
    """Write ``ds`` to ``out`` in one rename (a folder for .zarr)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        if out.suffix.lower() == ".zarr":
            ds.to_zarr(tmp, mode="w")
            if out.exists():
                old = out.with_name(f".{out.name}.old")
                os.replace(out, old)
                os.replace(tmp, out)
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.replace(tmp, out)
        else:
            ds.to_netcdf(tmp, engine="netcdf4")
            os.replace(tmp, out)
    except BaseException:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)
        raise


def _open(out: Path) -> xr.Dataset:
    if out.suffix.lower() == ".zarr":
        return xr.open_zarr(out).load()
    with xr.open_dataset(out, engine="netcdf4") as ds:
        return ds.load()


def _complete(out: Path, spec: SweepSpec) -> bool:
    try:
        return bool(_open(out).attrs.get("fingerprint") == spec.fingerprint)
    except (OSError, ValueError):
        return False


def _failed(ds: xr.Dataset) -> int:
    return int(np.sum(ds["status"].values != "ok"))
