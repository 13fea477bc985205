"""The whole two-parameter bifurcation set of straight rolling and its shimmy (paper Fig. 3).

:func:`bifurcation_set` computes, for any pair of parameters:

1. every Hopf curve crossing the window (:func:`~shimmylab.analyses.two_param.hopf_curves`)
   with its double-Hopf (HH) and degenerate-Hopf (DH) points;
2. from each DH point, the fold-of-cycles (SL) curve born there
   (:func:`~shimmylab.analyses.two_param.fold_curve_from_dh`);
3. from each HH point, the torus curves born there
   (:func:`~shimmylab.analyses.two_param.torus_curves_from_hh`), and from the torus points
   of any one-parameter orbit branches passed in (``rows``) the torus curves not yet found,
   each with the criticality of its torus bifurcations
   (:func:`~shimmylab.analyses.two_param.torus_criticality`).

Curves are stored in the cache, keyed by model, gear, fixed parameters and the pair: a
rerun (also with a wider window) takes every stored curve that ended inside its window —
closed, or at a codimension-two point — and computes only the others.  The independent
SL and torus tasks run in ``workers`` processes.
"""

from __future__ import annotations

import contextvars
import functools
import hashlib
import heapq
import itertools
import json
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab._json import dumps
from shimmylab._netcdf import read_netcdf, write_netcdf
from shimmylab.analyses import two_param
from shimmylab.model import ModelSpec, model_spec
from shimmylab.model.params import OPERATING_SPECS, Gear, check_window, default_gear
from shimmylab.progress import Progress, quiet
from shimmylab.results import Branch, SpecialPoint, load_branches, save_branches

if TYPE_CHECKING:
    from shimmylab.model.base import Model

Window = dict[str, tuple[float, float]]


@dataclass
class BifurcationSet:
    """Curves of a two-parameter diagram and its codimension-two points."""

    params: tuple[str, str]
    window: Window
    hopf: list[Branch]
    sl: list[Branch] = field(default_factory=list)
    torus: list[Branch] = field(default_factory=list)
    points: list[SpecialPoint] = field(default_factory=list)
    reused: int = 0
    failures: list[str] = field(default_factory=list)
    """Curves that could not be computed, each with its start and the solver's reason (the
    set is then incomplete; the stored curves are those found)."""
    gear: Gear | None = field(default=None, repr=False)
    """The gear the curves were computed for (with the ``fixed`` gear parameters)."""
    store: Path | None = field(default=None, repr=False)
    """The file the curves are stored in."""

    @property
    def curves(self) -> list[Branch]:
        return [*self.hopf, *self.sl, *self.torus]

    def _display(self) -> tuple[str, list[tuple[str, str]]]:
        kinds: dict[str, int] = {}
        for c in self.curves:
            kinds[str(c.kind)] = kinds.get(str(c.kind), 0) + 1
        p1, p2 = self.params
        rows = [("curves", ", ".join(f"{n} {k}" for k, n in kinds.items()) or "none"),
                ("points", " ".join(sp.label for sp in self.points) or "none"),
                (p1, "{:g} to {:g}".format(*self.window[p1])),
                (p2, "{:g} to {:g}".format(*self.window[p2])),
                ("reused", str(self.reused)), ("failures", str(len(self.failures)))]
        return f"Bifurcation set in ({p1}, {p2})", rows

    def __repr__(self) -> str:
        from shimmylab._display import one_line

        return one_line(self)

    def _repr_html_(self) -> str:
        from shimmylab._display import html_table

        return html_table(self)


def _key(model: Model, gear: Gear, params: tuple[str, str], fixed: dict[str, float]) -> str:
    """Key of stored curves: the model's generated-code key (its source files, its laws,
    the generator and sympy versions), the numerics' sources, the gear and the window's
    parameters; an edited model or continuation code never reuses old curves."""
    from shimmylab.model._codegen import _GENERATOR_VERSION, model_key

    text = dumps({"model": model.label, "source": model_key(model),
                  "numerics": _numerics_key(), "generator": _GENERATOR_VERSION,
                  "gear": gear.model_dump(mode="json"), "params": list(params),
                  "fixed": {k: float(v) for k, v in sorted(fixed.items())},
                  "version": 2}, indent=None, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@functools.cache
def _numerics_key() -> str:
    """Hash of the sources of the numerics and of the two-parameter analyses."""
    here = Path(__file__).resolve().parent
    files = sorted((here.parent / "numerics").rglob("*.py")) + [
        *sorted((here / "two_param").glob("*.py")), *sorted((here / "one_param").glob("*.py")),
        *sorted((here / "stability").glob("*.py")), Path(__file__)]
    h = hashlib.sha256()
    for f in files:
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def store_path(model: Model, gear: Gear, params: tuple[str, str],
               fixed: dict[str, float] | None = None) -> Path:
    """File of the stored curves of this model, gear and parameter pair."""
    from shimmylab._cache import cache_dir

    return cache_dir() / "diagrams" / f"{_key(model, gear, params, fixed or {})}.nc"


def _inside(curve: Branch, window: Window) -> bool:
    """The stored curve holds for ``window``: it was computed in this very window, or it
    ended inside (not at a boundary of the window it was computed in) and lies wholly in
    ``window``."""
    p1, p2 = (str(x) for x in curve.attrs["params"])  # type: ignore[attr-defined]
    computed_in = curve.attrs.get("window")
    if isinstance(computed_in, str):
        old = json.loads(computed_in)
        if all(q in old and q in window and tuple(old[q]) == tuple(map(float, window[q]))
               for q in (p1, p2)):
            return True
    if "boundary" in curve.message or "left its window" in curve.message:
        return False
    return all(window[q][0] <= float(np.min(curve[q])) and float(np.max(curve[q]))
               <= window[q][1] for q in (p1, p2))


def _task(kind: str, spec: ModelSpec, gear: Gear, payload: Any, bounds: Window
          ) -> list[Branch] | str:
    """One SL curve or the torus curves of one HH point (runs in a worker process); a curve
    whose start the solver cannot converge gives the reason as text instead."""
    from shimmylab.numerics.continuation.core import NewtonFailure

    try:
        return _curves(kind, spec, gear, payload, bounds)
    except (NewtonFailure, np.linalg.LinAlgError) as err:
        where = payload[1] if kind == "sl" else getattr(payload[1], "label", kind)
        what = "fold-of-cycles curve" if kind == "sl" else "torus curves"
        return f"the {what} from {where} could not be computed ({err})"


def _curves(kind: str, spec: ModelSpec, gear: Gear, payload: Any, bounds: Window
            ) -> list[Branch]:
    from shimmylab.model import from_spec

    model = from_spec(spec)
    if kind == "sl":
        curve, label = payload
        return [two_param.fold_curve_from_dh(model, gear, curve, label, bounds=bounds)]
    if kind == "criticality":
        return [two_param.torus_criticality(model, gear, payload)]
    curves, hh, known = payload
    return two_param.torus_curves_from_hh(model, gear, curves, hh, bounds=bounds,
                                          known=known)


def bifurcation_set(
    model: Model | None = None,
    gear: Gear | None = None,
    params: tuple[str, str] = ("V", "Fz"),
    *,
    bounds: Window | None = None,
    fixed: dict[str, float] | None = None,
    rows: list[list[Branch]] | None = None,
    workers: int = 1,
    reuse: bool = True,
    store: str | Path | None = None,
    criticality: bool = True,
    on_progress: Progress | None = None,
) -> BifurcationSet:
    """Hopf, SL and torus curves of the window and their codimension-two points.

    Parameters
    ----------
    params
        The two free parameters (SI).
    bounds
        Window of each parameter (SI); default V in [0.5, 200] m/s, Fz in [10, 700] kN.
    fixed
        Gear parameters to hold at other values than the gear's (SI), e.g. ``{"phi": 0}``,
        and the operating values V, Fz not in ``params`` (default 40 m/s, 150 kN).
    rows
        One-parameter diagrams (lists of branches from
        :func:`~shimmylab.analyses.one_param.diagram`) whose torus points seed further
        torus curves.
    workers
        Processes for the independent SL and torus tasks.
    reuse
        Take stored curves that ended inside the window (see the module docstring).
    store
        netCDF file of the stored curves; default :func:`store_path` in the cache.
    criticality
        Also the criticality of the torus bifurcations along each torus curve
        (:func:`~shimmylab.analyses.two_param.torus_criticality`; about 0.15 s a point).
    on_progress
        A :class:`~shimmylab.progress.Progress`: ``on_progress(k, 2, line)`` as stage k of
        two (the Hopf curves; the fold-of-cycles and torus curves) finishes.
    """
    from shimmylab.analyses.simulation import default_model

    model = model or default_model()
    gear = gear or default_gear(model)
    fixed = dict(fixed or {})
    operating: dict[str, float] = {k: float(fixed.pop(k)) for k in ("V", "Fz")
                                   if k in fixed}
    if fixed:  # gear parameters held at other values: a gear of its own (validated)
        gear = type(gear)(**{**gear.model_dump(), **fixed})
    window: Window = {"V": (0.5, 200.0), "Fz": (10e3, 700e3), **(bounds or {})}
    for name in params:
        if name not in window:
            from shimmylab.errors import InputError

            raise InputError("bounds", sorted(bounds or {}), f"a window for {name}")
        window[name] = check_window(name, window[name])
    for name, value in operating.items():
        OPERATING_SPECS[name].check(value)
    from shimmylab.limits import MAX_WORKERS, check_count

    workers = check_count("workers", workers, 1, MAX_WORKERS, "processes")
    say = on_progress or quiet
    path = Path(store) if store is not None else store_path(model, gear, params, operating)
    stored = load_branches(path) if reuse and path.exists() else []
    keep = [c for c in stored if _inside(c, window)]

    kept = [c for c in keep if c.kind == "hopf"]
    if _SHARED is not None:  # on the shared pool: this process only dispatches
        hopf = parallel_map(_hopf_job, [(model_spec(model), gear, params, window,
                                         operating or None, kept)], 1)[0]
    else:
        hopf = two_param.hopf_curves(model, gear, params, bounds=window,
                                     fixed=operating or None, known=kept)
    say(1, 2, f"{len(hopf)} Hopf curves")
    points = two_param.codim2_points(hopf)
    reused = len(kept)

    def reusable(kind: str, origin: str) -> Branch | None:
        return next((c for c in keep if c.kind == kind and c.attrs.get("from") == origin),
                    None)

    sl: list[Branch] = []
    torus: list[Branch] = [c for c in keep if c.kind == "torus"]
    reused += len(torus)
    tasks: list[tuple[str, Any]] = []
    for curve in hopf:
        for dh in curve.of_kind("DH"):
            old = reusable("sl", dh.label) or reusable("grazing", dh.label)
            if old is not None:
                sl.append(old)
                reused += 1
            else:
                tasks.append(("sl", (curve, dh.label)))
    hhs = [p for p in points if p.kind == "HH"]
    pending = [h for h in hhs if _torus_ends(torus, h) < 2]
    if pending:  # first: the torus curves of a double-Hopf point take longest
        tasks.insert(0, ("hh", (hopf, pending[0], list(torus))))
    failures: list[str] = []

    def collect(out: list[Branch] | str, into: list[Branch]) -> None:
        if isinstance(out, str):
            failures.append(out)
        else:
            into.extend(out)

    results = _run_tasks(tasks, model, gear, window, workers)
    for (kind, _), out in zip(tasks, results, strict=True):
        collect(out, sl if kind == "sl" else torus)
    for h in pending[1:]:
        if _torus_ends(torus, h) < 2:
            collect(_run_tasks([("hh", (hopf, h, list(torus)))], model, gear, window,
                               workers)[0], torus)
    torus.extend(_torus_from_rows(model, gear, rows or [], params, window, hhs, torus))
    result = BifurcationSet(params, window, hopf, sl, torus, points, reused, failures,
                            gear, path)
    computed_in = dumps({q: [float(v) for v in window[q]] for q in params}, indent=None)
    for curve in result.curves:
        curve.attrs.setdefault("window", computed_in)  # type: ignore[union-attr]
    if criticality:
        add_criticality(model, result, workers=workers, save=False)
    say(2, 2, f"{len(sl)} fold-of-cycles and {len(torus)} torus curves")
    path.parent.mkdir(parents=True, exist_ok=True)
    save_branches(path, result.curves)
    return result


def add_criticality(model: Model, bs: BifurcationSet, *, workers: int = 1,
                    save: bool = True) -> None:
    """The criticality of the torus bifurcations along each torus curve of ``bs`` that has
    none yet (:func:`~shimmylab.analyses.two_param.torus_criticality`, in ``workers``
    processes), in place; a curve that fails adds its line to ``bs.failures``.  With
    ``save`` the curves are stored again (:attr:`BifurcationSet.store`).

    What :func:`bifurcation_set` does with ``criticality=True``; called on a set computed
    with ``criticality=False`` it lets the caller use the curves (e.g. for a region map,
    which needs only their course) while the criticality is computed."""
    gear = bs.gear or default_gear(model)
    torus = bs.torus
    fresh = [k for k, c in enumerate(torus) if "torus_d" not in c.columns]
    done = _run_tasks([("criticality", torus[k]) for k in fresh], model, gear, bs.window,
                      workers)
    for k, out in zip(fresh, done, strict=True):
        if isinstance(out, str):
            bs.failures.append(out)
        else:
            torus[k] = out[0]
    if save and fresh and bs.store is not None:
        bs.store.parent.mkdir(parents=True, exist_ok=True)
        save_branches(bs.store, bs.curves)


def _torus_ends(torus: list[Branch], hh: SpecialPoint) -> int:
    """How many of the torus curves end at ``hh``."""
    return sum(any(e["label"] == hh.label for e in two_param.ends_of(c)) for c in torus)


def _hopf_job(spec: ModelSpec, gear: Gear, params: tuple[str, str], window: Window,
              fixed: dict[str, float] | None, known: list[Branch]) -> list[Branch]:
    """The Hopf curves of a window in a worker process."""
    from shimmylab.model import from_spec

    return two_param.hopf_curves(from_spec(spec), gear, params, bounds=window, fixed=fixed,
                                 known=known)


def _run_tasks(tasks: list[tuple[str, Any]], model: Model, gear: Gear, window: Window,
               workers: int) -> list[list[Branch] | str]:
    if _SHARED is None and (workers <= 1 or len(tasks) <= 1):
        return [_task(kind, model_spec(model), gear, payload, window) for kind, payload in tasks]
    return parallel_map(_task, [(kind, model_spec(model), gear, payload, window)
                                for kind, payload in tasks], workers)


_SHARED: SharedPool | None = None
PRIORITY: contextvars.ContextVar[int] = contextvars.ContextVar("priority", default=0)
"""Priority of the jobs this context submits to the shared pool (lower first)."""


class SharedPool:
    """One process pool for the jobs of several callers (threads of this process): at most
    ``slots`` jobs run at once, and a free slot takes the waiting job of the lowest
    :data:`PRIORITY` (in order of submission among equals).  Jobs wait here, not in the
    executor's queue, so that a job submitted later with a higher priority still runs
    first."""

    def __init__(self, executor: ProcessPoolExecutor, slots: int) -> None:
        self._executor = executor
        self._slots = max(1, int(slots))
        self._running = 0
        self._heap: list[tuple[int, int, Callable[..., Any], tuple[Any, ...], Future[Any]]] = []
        self._order = itertools.count()
        self._cond = threading.Condition()
        self._closed = False
        self._thread = threading.Thread(target=self._dispatch, name="shared-pool",
                                        daemon=True)
        self._thread.start()

    def submit(self, func: Callable[..., Any], *args: Any,
               priority: int | None = None) -> Future[Any]:
        outer: Future[Any] = Future()
        rank = PRIORITY.get() if priority is None else priority
        with self._cond:
            if self._closed:
                raise RuntimeError("the shared pool is closed")
            heapq.heappush(self._heap, (rank, next(self._order), func, args, outer))
            self._cond.notify_all()
        return outer

    def map(self, func: Callable[..., Any], arguments: list[tuple[Any, ...]]) -> list[Any]:
        futures = [self.submit(func, *a) for a in arguments]
        return [f.result() for f in futures]

    def close(self, error: BaseException | None = None) -> None:
        """No more jobs; the waiting ones fail with ``error`` (default: cancelled)."""
        with self._cond:
            self._closed = True
            waiting, self._heap = self._heap, []
            self._cond.notify_all()
        for *_, outer in waiting:
            if error is None:
                outer.cancel()
            else:
                outer.set_exception(error)
        self._thread.join(timeout=5.0)

    def _dispatch(self) -> None:
        while True:
            with self._cond:
                while not self._closed and (self._running >= self._slots or not self._heap):
                    self._cond.wait()
                if self._closed:
                    return
                _, _, func, args, outer = heapq.heappop(self._heap)
                self._running += 1
            try:
                inner = self._executor.submit(func, *args)
            except BaseException as err:  # a broken or shut-down pool
                with self._cond:
                    self._running -= 1
                outer.set_exception(err)
                continue
            inner.add_done_callback(functools.partial(self._done, outer))

    def _done(self, outer: Future[Any], inner: Future[Any]) -> None:
        with self._cond:
            self._running -= 1
            self._cond.notify_all()
        if inner.cancelled():
            outer.cancel()
        elif inner.exception() is not None:
            outer.set_exception(inner.exception())  # type: ignore[arg-type]
        else:
            outer.set_result(inner.result())


@contextmanager
def shared_pool(pool: SharedPool) -> Iterator[SharedPool]:
    """Within the block, :func:`parallel_map` (the SL, torus and criticality tasks of
    :func:`bifurcation_set`, its Hopf curves, the rows of a region map) submits to ``pool``
    from any thread of this process: several analyses side by side share its processes
    instead of each starting processes of its own."""
    global _SHARED
    previous, _SHARED = _SHARED, pool
    try:
        yield pool
    finally:
        _SHARED = previous


def shared_pool_active() -> bool:
    """Whether a :func:`shared_pool` is in use."""
    return _SHARED is not None


def parallel_map(func: Callable[..., Any], arguments: list[tuple[Any, ...]],
                 workers: int) -> list[Any]:
    """``[func(*a) for a in arguments]`` in up to ``workers`` spawned processes (a clean
    interpreter each: forking a process that holds library threads is not safe).  If the
    pool breaks (a worker dies), the calls without a result are made here, one by one.
    Within :func:`shared_pool` the calls go to that pool instead (no processes of their
    own; its errors are raised).

    The workers die with this process and leave Ctrl-C to it
    (:func:`shimmylab._processes.worker_init`); on an interrupt, SIGTERM or an error of
    ``func`` they are stopped at once, not after the calls in progress.
    """
    import multiprocessing
    import os
    from concurrent.futures.process import BrokenProcessPool

    from shimmylab._processes import (
        quiet_resource_tracker,
        sigint_blocked_in_children,
        stop_workers,
        worker_init,
    )
    from shimmylab.limits import MAX_WORKERS, check_count

    workers = check_count("workers", workers, 1, MAX_WORKERS, "processes")
    if _SHARED is not None:
        return _SHARED.map(func, arguments)
    quiet_resource_tracker()
    results: list[Any] = [None] * len(arguments)
    done = [False] * len(arguments)
    pool = ProcessPoolExecutor(max_workers=min(workers, len(arguments)),
                               mp_context=multiprocessing.get_context("spawn"),
                               initializer=worker_init, initargs=(os.getpid(),))
    try:
        with sigint_blocked_in_children():  # the workers start here
            futures = [pool.submit(func, *a) for a in arguments]
        for k, fut in enumerate(futures):
            results[k] = fut.result()
            done[k] = True
        pool.shutdown(wait=True)
    except BrokenProcessPool:
        pool.shutdown(wait=True, cancel_futures=True)
    except BaseException:
        stop_workers(pool)
        raise
    for k, a in enumerate(arguments):
        if not done[k]:
            results[k] = func(*a)
    return results


def _torus_from_rows(model: Model, gear: Gear, rows: list[list[Branch]],
                     params: tuple[str, str], window: Window, hhs: list[SpecialPoint],
                     known: list[Branch]) -> list[Branch]:
    """Torus curves through the TR points of one-parameter orbit branches not yet on a
    known curve."""
    new, failures = curves_from_rows(model, gear, rows, params, window, known, hhs,
                                     kinds=("TR",))
    if failures:  # a torus point the caller asked for must give its curve
        from shimmylab.numerics.continuation.core import NewtonFailure

        raise NewtonFailure("; ".join(failures))
    return new


SEED_DISTANCE = 0.5
"""A special point of a row lies on a known curve within this distance (display units)."""


def curves_from_rows(model: Model, gear: Gear, rows: list[list[Branch]],
                     params: tuple[str, str], window: Window, known: list[Branch],
                     ends: list[SpecialPoint], kinds: tuple[str, ...] = ("TR", "SL")
                     ) -> tuple[list[Branch], list[str]]:
    """The curves through the special points ``kinds`` of one-parameter orbit branches in
    ``params[0]`` (rows) that no known curve passes: torus curves through TR points, fold
    curves through SL points (grazing curves where the branch turns at a grazing).  These
    are the curves not born at a codimension-two point of the Hopf curves, which
    :func:`bifurcation_set` cannot reach from there.

    Returns
    -------
    (curves, failures)
        The new curves, each with ``attrs["from"]`` its seed (label and force), and for
        each seed whose curve could not be computed a line saying why.
    """
    from shimmylab.numerics.continuation.core import NewtonFailure
    from shimmylab.numerics.shooting import ShootingError

    found = list(known)
    new: list[Branch] = []
    failures: list[str] = []
    for row in rows:
        for branch in row:
            if branch.kind != "periodic" or branch.parameter != params[0]:
                continue
            for sp in branch.special_points:
                if sp.kind not in kinds or any(
                        two_param.curve_distance(c, sp.values) < SEED_DISTANCE for c in found):
                    continue
                seed = f"{sp.label} at {params[1]} = {sp.values[params[1]]:.6g}"
                try:
                    if sp.kind == "TR":
                        curve = two_param.torus_curve(model, gear, branch, sp.label, params,
                                                      bounds=window, ends=ends)
                    else:
                        grazing = two_param.grazing_turn(model, branch, sp, params[0])
                        curve = two_param.cycle_curve(
                            model, gear, branch, sp.label, params,
                            condition="grazing" if grazing else "fold", bounds=window,
                            ends=None if grazing else ends)
                except (NewtonFailure, ShootingError, np.linalg.LinAlgError) as err:
                    failures.append(f"the curve through {seed} could not be computed ({err})")
                    continue
                curve.attrs["from"] = seed
                found.append(curve)
                new.append(curve)
    return new, failures


def region_rows(window: Window) -> list[float]:
    """The forces (N) of the one-parameter rows that classify a region map of ``window``:
    at 20, 45 and 64 % of its Fz range (about 150, 320 and 450 kN of the Fig. 3 window,
    below the top of Ht where the mode labels swap); faces no row crosses get their own."""
    lo, hi = window["Fz"]
    return [lo + f * (hi - lo) for f in (0.2, 0.45, 0.64)]


COMPLETION_ROUNDS = 3
"""How many times a region map with conflicts is completed by curves from its rows."""


def stored_region_map(model: Model, gear: Gear, curves: list[Branch], window: Window, *,
                      workers: int = 1, reuse: bool = True,
                      ends: list[SpecialPoint] | None = None) -> tuple[Any, list[Branch]]:
    """:func:`~shimmylab.analyses.regions.region_map` of ``curves`` with the rows of
    :func:`region_rows`, stored in the cache beside the curves and taken from there while
    the model, gear, window and every curve are unchanged.

    Where the map has a conflict (a face whose rows disagree: a bounding curve is missing),
    the curves through the rows' TR and SL points that no curve passes
    (:func:`curves_from_rows`, ``ends`` the codimension-two points they may end at) are
    added and the map is drawn again, up to :data:`COMPLETION_ROUNDS` times (a map drawn
    again may add rows for its new faces, whose points seed the next round).

    Returns
    -------
    (map, added)
        The map and the curves added to complete it (stored with it).
    """

    from shimmylab.analyses.regions import region_map
    from shimmylab.results import atomic_write

    digest = hashlib.sha256()
    for c in curves:
        for q in ("V", "Fz"):
            digest.update(np.ascontiguousarray(c[q], dtype=float).tobytes())
    text = dumps({"set": _key(model, gear, ("V", "Fz"), {}), "curves": digest.hexdigest(),
                  "window": {k: list(map(float, v)) for k, v in sorted(window.items())},
                  "rows": region_rows(window), "version": 2}, indent=None, sort_keys=True)
    key = hashlib.sha256(text.encode()).hexdigest()[:16]
    path = store_path(model, gear, ("V", "Fz")).with_name(f"regions-{key}.nc")
    added_path = path.with_name(f"regions-{key}-curves.nc")
    if reuse and path.exists():
        try:
            stored = read_netcdf(path)
            return stored, load_branches(added_path) if added_path.exists() else []
        except (OSError, ValueError):
            path.unlink(missing_ok=True)
    rows: dict[float, list[Branch]] = {}
    ds = region_map(model, gear, curves, region_rows(window), window=window, workers=workers,
                    row_cache=rows)
    added: list[Branch] = []
    notes: list[str] = []
    for _ in range(COMPLETION_ROUNDS):
        if not json.loads(ds.attrs["conflicts"]):
            break
        new, failures = curves_from_rows(model, gear, list(rows.values()), ("V", "Fz"),
                                         window, [*curves, *added], list(ends or []))
        notes.extend(failures)
        if not new:
            break
        added.extend(new)
        ds = region_map(model, gear, [*curves, *added], region_rows(window), window=window,
                        workers=workers, row_cache=rows)
    ds.attrs["curves_from_rows"] = dumps([str(c.attrs["from"]) for c in added], indent=None)
    ds.attrs["curves_from_rows_failures"] = dumps(notes, indent=None)
    if added:
        save_branches(added_path, added)
    else:
        added_path.unlink(missing_ok=True)
    atomic_write(path, lambda tmp: write_netcdf(ds, tmp))  # last: a stored map has its curves
    return ds, added
