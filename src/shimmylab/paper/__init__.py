"""Reproduce the figures of Thota, Krauskopf & Lowenberg (2009) and validate them.

:func:`run_paper` runs every stage of :mod:`shimmylab.paper.figures` (Figs. 2(a), 2(b), 3,
4, 5(a)-(c), 6(a), 6(b)), in ``workers`` processes, into a temporary folder beside the
output folder; writes ``validation.md`` and ``validation.json`` (the rows of
:func:`shimmylab.paper.validation.validation_rows`); and only then moves the folder into
place, replacing an earlier one.  An interrupted run leaves no partial folder.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from shimmylab.paper.figures import STAGES, Context
from shimmylab.paper.validation import overall, validation_rows

if TYPE_CHECKING:
    from shimmylab.model import ModelSpec
    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear

__all__ = ["run_paper", "STAGES"]

_PAPER_MODEL = "thota2009"
"""The model of the paper (the default of :func:`run_paper`)."""

_QUEUE: Any = None


def _init_worker(queue: Any, parent_pid: int) -> None:
    """Stage worker: dies with the main process, ignores Ctrl-C (the main process stops
    it) and leads its own process group, which the pools it starts join, so that the main
    process can stop a stage with everything it started at once."""
    from shimmylab._processes import worker_init

    global _QUEUE
    worker_init(parent_pid)
    _QUEUE = queue
    if hasattr(os, "setpgid"):
        os.setpgid(0, 0)


def _send(message: tuple[Any, ...]) -> None:
    if _QUEUE is not None:
        _QUEUE.put(message)


def run_stage(name: str, spec: ModelSpec, gear: Gear, out: Path, workers: int,
              reuse: bool) -> tuple[str, dict[str, Any], float, str]:
    """Run stage ``name`` into folder ``out``; returns (name, measured values, seconds,
    error text or "").  The model is built from ``spec`` (:func:`shimmylab.model.model_spec`:
    a worker process loads the same model, a user's file included).  Progress goes to the
    queue of the worker (if any)."""
    from shimmylab.model import from_spec

    _send(("start", name))
    t0 = time.perf_counter()
    ctx = Context(from_spec(spec), gear, Path(out), workers, reuse)
    func = STAGES[name][1]
    try:
        if name in ("fig3", "fig6a"):
            result = func(ctx, on_progress=lambda done, total, line: _send(
                ("info", name, line)))
        else:
            result = func(ctx)
        error = ""
    except Exception as err:  # the stage fails, the others go on; its rows fail
        result, error = {}, f"{type(err).__name__}: {err}"
    seconds = time.perf_counter() - t0
    _send(("done", name, seconds, error))
    return name, result, seconds, error


def run_paper(out: str | os.PathLike[str], *, model: Model | None = None,
              gear: Gear | None = None, workers: int | None = None, reuse: bool = False,
              console: Any = None, stages: list[str] | None = None) -> dict[str, Any]:
    """Compute the paper's figures into folder ``out`` and validate them.

    Parameters
    ----------
    out
        Output folder; built beside it under a temporary name and renamed when complete
        (an existing folder is replaced only then).
    model, gear
        Default the paper's model and Table 1.
    workers
        Processes (default ``os.cpu_count()``): the stages run side by side, and the
        bifurcation sets and region map use as many for their independent curves.
    reuse
        Take curves and region maps stored by earlier runs (default: recompute all).
    console
        A ``rich`` console for the progress display (None: no display).
    stages
        Names of the stages to run (default all of :data:`STAGES`); rows of the others fail.

    Returns
    -------
    dict
        ``status``, ``rows``, ``stage_seconds``, ``total_seconds``, ``errors`` and the
        folder written (``out``), as written to ``validation.json`` (plus ``results``, the
        measured values of each stage).
    """
    from shimmylab._json import dumps
    from shimmylab.model import get_model, model_spec
    from shimmylab.model.params import default_gear
    from shimmylab.paper.validation import markdown
    from shimmylab.results import atomic_folder

    t_start = time.perf_counter()
    if model is None:
        model = gear.for_model() if gear is not None else get_model(_PAPER_MODEL)
    gear = gear or default_gear(model)
    n = max(1, int(workers or os.cpu_count() or 1))
    names = list(stages or STAGES)
    target = Path(out).absolute()
    with atomic_folder(target, "out") as work:
        done = _run_all(names, model, gear, work, n, reuse, console)
        results = {k: v[0] for k, v in done.items()}
        seconds = {k: v[1] for k, v in done.items()}
        errors = {k: v[2] for k, v in done.items() if v[2]}
        table_1 = default_gear(get_model(_PAPER_MODEL))
        paper_gear = (model.name == _PAPER_MODEL and gear.as_dict() == table_1.as_dict()
                      and gear.laws == table_1.laws)
        rows = validation_rows(results, paper_gear)
        status = overall(rows)
        total = time.perf_counter() - t_start
        summary: dict[str, Any] = {
            "status": status, "paper": "Thota, Krauskopf & Lowenberg, Nonlinear Dyn. 57 "
            "(2009) 455-467", "model": model.label, "model_import": model_spec(model)[0],
            "gear": gear.name, "workers": n,
            "reuse": reuse, "stage_seconds": seconds, "total_seconds": total,
            "errors": errors, "rows": rows}
        text = dumps({**summary, "results": results})
        (work / "validation.json").write_text(text, encoding="utf-8")
        header = ("" if paper_gear else
                  f"**Not the paper's model and gear** (`{_PAPER_MODEL}` with Table 1): "
                  "each row compares this gear's figure with the paper's statement, "
                  "which need not hold for it.\n\n")
        header += (f"Model `{model.label}`, gear `{gear.name}`; computed "
                  f"{'with stored curves where available' if reuse else 'from scratch'} "
                  f"on {n} worker processes in {total:.0f} s.  Regenerate with "
                  f"`shimmylab paper --out DIR`.")
        (work / "validation.md").write_text(markdown(rows, status, header), encoding="utf-8")
        _permissions(work)
    summary["out"] = str(target)
    summary["results"] = results
    return summary


def _permissions(folder: Path) -> None:
    """The modes an ordinary ``mkdir`` and ``open`` would have given (the temporary
    folder and files are created private)."""
    mask = os.umask(0)
    os.umask(mask)
    folder.chmod(0o777 & ~mask)
    for f in folder.iterdir():
        f.chmod(0o666 & ~mask)


def _run_all(names: list[str], model: Model, gear: Gear, work: Path, workers: int,
             reuse: bool, console: Any) -> dict[str, tuple[dict[str, Any], float, str]]:
    from rich.progress import (
        BarColumn,
        Progress,
        SpinnerColumn,
        TextColumn,
        TimeElapsedColumn,
    )

    from shimmylab.model import model_spec

    done: dict[str, tuple[dict[str, Any], float, str]] = {}
    columns = (SpinnerColumn(finished_text="✓"), TextColumn("{task.description:<46}"),
               BarColumn(bar_width=12), TimeElapsedColumn(),
               TextColumn("{task.fields[note]}", markup=False))
    with Progress(*columns, console=console, disable=console is None,
                  transient=False) as progress:
        tasks = {k: progress.add_task(STAGES[k][0], total=1, start=False, note="waiting")
                 for k in names}

        def handle(message: tuple[Any, ...]) -> None:
            kind, name = message[0], message[1]
            task = tasks[name]
            if kind == "start":
                progress.start_task(task)
                progress.update(task, note="running")
            elif kind == "info":
                progress.update(task, note=str(message[2]))
            else:
                error = message[3]
                progress.update(task, completed=1,
                                note=f"failed: {error}" if error else "done")

        if workers <= 1:
            global _QUEUE

            class _Direct:
                def put(self, message: tuple[Any, ...]) -> None:
                    handle(message)

            _QUEUE = _Direct()
            spec = model_spec(model)
            try:
                for k in names:
                    name, result, seconds, error = run_stage(k, spec, gear, work, 1,
                                                             reuse)
                    done[name] = (result, seconds, error)
            finally:
                _QUEUE = None
            return done
        _run_pool(names, model, gear, work, workers, reuse, handle, done)
    return done


SPLIT = ("fig3", "fig6a")
"""Stages that hand their independent parts (Hopf curves, each SL curve, the torus curves
of each double-Hopf point, each criticality, each row of the region map) to the pool
themselves: with several workers they run as threads of the main process that dispatch
those parts to the shared pool, beside the whole stages the pool runs."""


def _run_pool(names: list[str], model: Model, gear: Gear, work: Path, workers: int,
              reuse: bool, handle: Any,
              done: dict[str, tuple[dict[str, Any], float, str]]) -> None:
    """The stages on one pool of ``workers`` processes: the parts of the :data:`SPLIT`
    stages and every other stage whole, each as a job; a free process takes the waiting
    job of the stage earliest in :data:`STAGES` (the longest first), so the parts of the
    long stages are never queued behind short stages submitted before them.  No stage
    starts processes of its own."""
    import multiprocessing
    import queue as queue_module
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait

    from shimmylab._processes import (
        quiet_resource_tracker,
        sigint_blocked_in_children,
        stop_workers,
    )
    from shimmylab.analyses.bifurcation_set import SharedPool, shared_pool
    from shimmylab.model import model_spec

    global _QUEUE
    quiet_resource_tracker()
    ctx = multiprocessing.get_context("spawn")
    messages = ctx.Queue()
    rank = {k: i for i, k in enumerate(STAGES)}
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                               initializer=_init_worker, initargs=(messages, os.getpid()))
    shared: SharedPool | None = None
    previous, _QUEUE = _QUEUE, messages  # the main process's stages report through it too
    try:
        spec = model_spec(model)  # the workers build the same model from it
        with sigint_blocked_in_children():  # the processes start from the dispatcher
            shared = SharedPool(pool, workers)
        with shared_pool(shared):
            pending: set[Future[Any]] = set()
            for k in sorted(names, key=lambda k: rank.get(k, len(rank))):
                if k in SPLIT:
                    pending.add(_in_thread(rank.get(k, 0), run_stage, k, spec, gear, work,
                                           workers, reuse))
                else:
                    pending.add(shared.submit(run_stage, k, spec, gear, work, 1, reuse,
                                              priority=rank.get(k, len(rank))))
            while pending:
                finished, pending = wait(pending, timeout=0.2,
                                         return_when=FIRST_COMPLETED)
                while True:
                    try:
                        handle(messages.get_nowait())
                    except queue_module.Empty:
                        break
                for fut in finished:
                    name, result, seconds, error = fut.result()
                    done[name] = (result, seconds, error)
        shared.close()
        pool.shutdown(wait=True)
    except BaseException as err:
        # Ctrl-C, SIGTERM or a broken pool: stop each stage process and the processes it
        # started (its process group) now, not after their stage, and wait until they are
        # gone, so that nothing writes into the folder while it is removed
        stop_workers(pool, groups=True)
        if shared is not None:
            shared.close(err if isinstance(err, Exception) else RuntimeError("stopped"))
        raise
    finally:
        _QUEUE = previous
        messages.close()


def _in_thread(priority: int, func: Any, *args: Any) -> Any:
    """``func(*args)`` in a daemon thread whose jobs on the shared pool have ``priority``;
    returns its future."""
    import threading
    from concurrent.futures import Future

    from shimmylab.analyses.bifurcation_set import PRIORITY

    done: Future[Any] = Future()

    def run() -> None:
        PRIORITY.set(priority)
        try:
            done.set_result(func(*args))
        except BaseException as err:
            done.set_exception(err)

    threading.Thread(target=run, daemon=True).start()
    return done
