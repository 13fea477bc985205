"""Running a sweep on ``dask.distributed``, with checkpoints, and assembling the Dataset.

One code path for every machine: the chunks of a sweep are tasks of a ``dask.distributed``
client, connected to the scheduler given (``--scheduler`` or ``DASK_SCHEDULER_ADDRESS``) or
to an embedded ``LocalCluster`` of one single-threaded worker process per core.  The client
stores each finished chunk at once (:mod:`shimmylab.sweep.store`), so the workers need no
shared file system, a lost worker only costs its running chunk (the scheduler runs it
again elsewhere), and a killed run resumes from the stored chunks.  Every point is computed
from the sweep definition alone, so the result does not depend on where or in which order
its chunks ran.

The sweep definition goes to the workers, and every chunk's results come back, by pickle:
the scheduler and its workers must be trusted (running the code it is sent is what a
scheduler does).  The embedded cluster listens on 127.0.0.1 only
(:mod:`shimmylab.sweep.cluster`).  Every way a run can fail ends in one line: an
:class:`~shimmylab.errors.InputError` before anything is computed, :class:`SweepInterrupted`
on Ctrl-C (or SIGTERM where the caller turns it into Ctrl-C) and :class:`SweepError`
otherwise; the stored chunks are kept in both cases.
"""

from __future__ import annotations

import os
import signal
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from shimmylab._files import atomic_folder, atomic_write, check_folder_target
from shimmylab._json import dumps
from shimmylab._netcdf import read_netcdf, write_netcdf
from shimmylab.errors import InputError, OutputError
from shimmylab.progress import Progress, quiet
from shimmylab.sweep.analyses import ANALYSES, Output, evaluate_point
from shimmylab.sweep.cluster import (
    connect,
    local_cluster,
    quiet_dask,
    scheduler_address,
)
from shimmylab.sweep.spec import SweepSpec
from shimmylab.sweep.store import (
    Checkpoint,
    OutputLock,
    parts_folder,
    remove_stale,
)

__all__ = ["SweepError", "SweepInterrupted", "SweepOutcome", "assemble", "run_chunk",
           "run_sweep"]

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
        if stored == 0:
            text = f"interrupted before any of the {total} chunks was stored; run again"
        elif stored == total:
            text = (f"interrupted: all {total} chunks are stored in {folder.name}; run again "
                    "with --resume to write the result")
        else:
            text = (f"interrupted: {stored} of {total} chunks are stored in {folder.name}; "
                    "run again with --resume to compute the rest")
        super().__init__(text)


class SweepError(Exception):
    """The run failed after it started (one line); the stored chunks are kept."""


def run_chunk(spec: SweepSpec, indices: np.ndarray) -> dict[str, np.ndarray]:
    """Evaluate the points ``indices`` of ``spec``: output name → array over the points."""
    from shimmylab.sweep.analyses import _model

    analysis = ANALYSES[spec.analysis]
    outputs = analysis.outputs(_model(spec), spec.options)
    arrays = {o.name: o.empty(len(indices)) for o in outputs}
    status = np.full(len(indices), "", dtype=object)
    for j, i in enumerate(indices):
        result, status[j] = evaluate_point(spec.analysis, _spec_of(spec), spec.gear,
                                           spec.point(int(i)), spec.options)
        for name, value in result.items():
            arrays[name][j] = value
    arrays["status"] = status
    return arrays


def _spec_of(spec: SweepSpec) -> Any:
    """The model spec of a sweep (or its model name for a spec without one)."""
    return spec.model_spec if spec.model_spec[0] else spec.model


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
        raise InputError("out", str(out), "a file name ending in .nc (netCDF) or .zarr")
    if out.suffix.lower() == ".zarr":
        try:
            import zarr  # noqa: F401
        except ImportError:
            raise InputError("out", str(out), "a .nc file (writing .zarr needs the zarr "
                             "package: pip install zarr)") from None
        if out.exists() and not (out.is_dir() and not out.is_symlink() and any(
                (out / marker).exists() for marker in (".zgroup", "zarr.json"))):
            raise InputError("out", str(out), "a new .zarr name, or a Zarr store to "
                             "replace; this is something else (move it away)")
        check_folder_target(out, "out")  # replaced only if shimmylab wrote it
    elif out.is_dir():
        raise InputError("out", str(out), "a file name; this is a folder")


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    on_progress: Progress | None = None,
    on_start: Callable[[int, str | None, str | None], None] | None = None,
    connect_timeout: float | None = None,
) -> SweepOutcome:
    """Run a sweep and write its Dataset to ``out`` (.nc, or .zarr with zarr installed).

    Parameters
    ----------
    spec
        The sweep (:func:`~shimmylab.sweep.spec.load_spec`).
    out
        Result file; the checkpoint folder ``<out>.parts`` lives beside it until the result
        is written, and the lock file ``.<out>.lock`` while the run lasts.
    scheduler
        Address of a dask scheduler, ``tcp://HOST:PORT`` or ``tls://HOST:PORT``; default
        the ``DASK_SCHEDULER_ADDRESS`` environment variable, else a local cluster.  It must
        be trusted: the definition and the results travel by pickle.
    workers
        Worker processes of the local cluster (default: one per core).
    resume
        Continue from the checkpoint folder of an interrupted run of the same sweep.
    on_progress
        A :class:`~shimmylab.progress.Progress`, called as ``on_progress(points finished,
        points in all, "points")`` at the start and as chunks finish.
    on_start
        Called once with (workers, scheduler address, dashboard link) when connected.
    connect_timeout
        Longest time the connection to ``scheduler`` may take, s (a hard deadline);
        default :data:`~shimmylab.sweep.cluster.CONNECT_TIMEOUT_S` (15 s).

    Raises
    ------
    InputError
        Bad ``out``, a malformed or unreachable scheduler address, an output another run
        is writing, or a checkpoint that cannot be resumed; nothing is created then.
    SweepInterrupted
        On Ctrl-C; finished chunks are kept.
    SweepError
        The run failed (a chunk that kills its workers, a lost scheduler, a failed write);
        finished chunks are kept.
    """
    out = Path(out)
    _check_out(out)
    say = on_progress or quiet
    if workers is not None:
        from shimmylab.limits import MAX_WORKERS, check_count

        workers = check_count("workers", workers, 1, MAX_WORKERS, "processes")
    address, parameter = scheduler_address(scheduler)
    if connect_timeout is not None and not (isinstance(connect_timeout, int | float)
                                            and 0 < connect_timeout <= 3600):
        raise InputError("connect_timeout", connect_timeout, "a time in (0, 3600] s")
    started = time.perf_counter()
    store = Checkpoint(parts_folder(out), spec)
    chunks = spec.chunks()
    with OutputLock(out):
        try:
            remove_stale(out)
            if resume and not store.folder.exists() and out.exists() and _complete(out, spec):
                ds = _open(out)
                return SweepOutcome(ds, out, spec.n_points, 0, spec.n_points, _failed(ds), 0.0,
                                    0, None, None)
            done = store.inspect(resume)
            todo = [k for k in range(len(chunks)) if k not in done]
            reused = sum(len(chunks[k]) for k in done)
            n_workers, dashboard = 0, None
            say(reused, spec.n_points, "points")
            if todo:
                n_workers, dashboard = _run_chunks(spec, chunks, todo, store, reused, address,
                                                   parameter, workers, connect_timeout,
                                                   say, on_start)
            try:
                ds = assemble(spec, store)
            except ValueError as err:
                raise SweepError(f"{err}; run again with --resume to compute it") from None
            try:
                _write(ds, out)
            except (OSError, RuntimeError, OutputError) as err:
                why = (err.reason or err.allowed) if isinstance(err, OutputError) else \
                    _one_line(err)
                raise SweepError(f"cannot write {out} ({why}); all {len(chunks)} "
                                 f"chunks are stored in {store.folder.name}: run again with "
                                 "--resume to write it") from None
        except KeyboardInterrupt:
            raise SweepInterrupted(len(store.finished()), len(chunks), store.folder) from None
        store.remove()
    return SweepOutcome(ds, out, spec.n_points, spec.n_points - reused, reused, _failed(ds),
                        time.perf_counter() - started, n_workers, address, dashboard)


def _run_chunks(spec: SweepSpec, chunks: list[np.ndarray], todo: list[int], store: Checkpoint,
                n_finished: int, address: str | None, parameter: str, workers: int | None,
                timeout: float | None, say: Progress,
                on_start: Callable[[int, str | None, str | None], None] | None
                ) -> tuple[int, str | None]:
    """Connect (or start the local cluster), compute the chunks ``todo``, close.

    The checkpoint folder is created only once connected, so a scheduler that cannot be
    reached leaves nothing behind.  Returns (workers, dashboard link or None).
    """
    with quiet_dask():
        return _connected(spec, chunks, todo, store, n_finished, address, parameter, workers,
                          timeout, say, on_start)


def _connected(spec: SweepSpec, chunks: list[np.ndarray], todo: list[int], store: Checkpoint,
               n_finished: int, address: str | None, parameter: str, workers: int | None,
               timeout: float | None, say: Progress,
               on_start: Callable[[int, str | None, str | None], None] | None
               ) -> tuple[int, str | None]:
    if address is not None:
        client, cluster = connect(address, timeout=timeout, parameter=parameter), None
    else:
        try:
            client, cluster = local_cluster(workers or os.cpu_count() or 1)
        except (OSError, RuntimeError, TimeoutError) as err:
            raise SweepError(f"the local dask cluster did not start ({_one_line(err)})"
                             ) from None
    try:
        info = client.scheduler_info()
        n_workers = sum(w.get("nthreads", 1) for w in info.get("workers", {}).values())
        dashboard = client.dashboard_link if address else None
        store.create()
        if on_start:
            on_start(n_workers, address, dashboard)
        _compute(client, spec, chunks, todo, store, n_finished, say,
                 max(4 * max(n_workers, 1), 8))
        return n_workers, dashboard
    finally:
        with _uninterrupted():
            _close(client, cluster)


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    text = text if len(text) <= 200 else text[:197] + "..."
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


@contextmanager
def _uninterrupted() -> Iterator[None]:
    """Within the block Ctrl-C, SIGTERM and SIGHUP wait (where Python handles them): the
    cluster is closed in one piece, and the interrupt is raised after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    # only signals that Python handles now (Ctrl-C; SIGTERM where made an interrupt)
    names = ("SIGINT", "SIGTERM", "SIGHUP")
    wanted = [s for s in (getattr(signal, n) for n in names if hasattr(signal, n))
              if callable(signal.getsignal(s))]
    previous = {s: signal.signal(s, lambda signum, frame: caught.append(signum))
                for s in wanted}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if caught:
        raise KeyboardInterrupt


def _close(client: Any, cluster: Any) -> None:
    """Close the client and the local cluster; failures to close are not the run's."""
    for thing in (client, cluster):
        if thing is None:
            continue
        try:
            thing.close()
        except Exception:  # noqa: BLE001 - a cluster that is gone is closed
            pass


def _compute(client: Any, spec: SweepSpec, chunks: list[np.ndarray], todo: list[int],
             store: Checkpoint, n_finished: int, say: Progress,
             window: int) -> int:
    """Submit the missing chunks (at most ``window`` in flight) and store each result."""
    from dask.distributed import as_completed
    from distributed.scheduler import KilledWorker

    token = uuid.uuid4().hex[:8]
    try:
        client.run(warm_up, spec)
        spec_future = client.scatter(spec, broadcast=True, hash=False)
    except (KeyboardInterrupt, SweepError):
        raise
    except Exception as err:  # noqa: BLE001 - whatever the workers raise, one line
        raise SweepError(f"the workers cannot run the sweep ({_one_line(err)})") from None
    queue = list(todo)
    number: dict[str, int] = {}

    def submit() -> Any:
        k = queue.pop(0)
        fut = client.submit(run_chunk, spec_future, chunks[k], key=f"shimmylab-chunk-{k}-{token}",
                            retries=0)
        number[fut.key] = k
        return fut

    def stored() -> str:
        return (f"{len(store.finished())} of {len(chunks)} chunks are stored in "
                f"{store.folder.name}; run again with --resume to continue")

    running = as_completed([submit() for _ in range(min(window, len(queue)))], loop=client.loop)
    try:
        for fut in running:
            k = number.pop(fut.key)
            try:
                arrays = fut.result()
            except KilledWorker:
                raise SweepError(f"chunk {k} (points {chunks[k][0]}–{chunks[k][-1]}) killed the "
                                 f"workers that ran it several times; {stored()}") from None
            except Exception as err:  # noqa: BLE001 - a lost scheduler, a failed task: one line
                if "cancelled" in type(err).__name__.lower():
                    raise SweepError(f"the scheduler cancelled the run ({_one_line(err)}); "
                                     f"{stored()}") from None
                raise SweepError(f"chunk {k} (points {chunks[k][0]}–{chunks[k][-1]}) failed "
                                 f"({_one_line(err)}); {stored()}") from None
            try:
                store.save(k, arrays)
            except (OSError, OutputError) as err:
                why = ((err.reason or err.allowed) if isinstance(err, OutputError) else
                       (err.strerror or err))
                raise SweepError(f"cannot store chunk {k} in {store.folder} "
                                 f"({why}); {stored()}") from None
            fut.release()
            n_finished += len(chunks[k])
            say(n_finished, spec.n_points, "points")
            if queue:
                running.add(submit())
    except KeyboardInterrupt:
        raise SweepInterrupted(len(store.finished()), len(chunks), store.folder) from None
    return n_finished


def assemble(spec: SweepSpec, store: Checkpoint) -> xr.Dataset:
    """The Dataset of a sweep whose chunks are all stored."""
    from shimmylab.sweep.analyses import _model

    model = _model(spec)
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
                                          "distribution": dumps(spec.distributions[name],
                                                                indent=None)})
    from shimmylab import __version__

    attrs = {"title": f"shimmylab sweep: {spec.analysis}", "analysis": spec.analysis,
             "analysis_description": analysis.description, "model": spec.model,
             "gear": spec.gear.name, "gear_parameters_SI": dumps(spec.gear.as_dict(), indent=None),
             "fixed_SI": dumps(spec.fixed, indent=None),
             "options_SI": dumps(spec.options, indent=None),
             "seed": spec.seed, "fingerprint": spec.fingerprint, "spec": spec.source,
             "shimmylab_version": __version__}
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def _write(ds: xr.Dataset, out: Path) -> None:
    """Write ``ds`` to ``out`` in one rename: :func:`~shimmylab._files.atomic_write`, or
    :func:`~shimmylab._files.atomic_folder` for a .zarr folder."""
    if out.suffix.lower() == ".zarr":
        with atomic_folder(out, "out") as tmp:
            ds.to_zarr(tmp, mode="w")
    else:
        atomic_write(out, lambda tmp: write_netcdf(ds, tmp, engine="netcdf4"), "out")


def _open(out: Path) -> xr.Dataset:
    if out.suffix.lower() == ".zarr":
        return xr.open_zarr(out).load()
    return read_netcdf(out, engine="netcdf4")


def _complete(out: Path, spec: SweepSpec) -> bool:
    try:
        return bool(_open(out).attrs.get("fingerprint") == spec.fingerprint)
    except Exception:  # noqa: BLE001 - a file that cannot be read is not the finished result
        return False


def _failed(ds: xr.Dataset) -> int:
    return int(np.sum(ds["status"].values != "ok"))
