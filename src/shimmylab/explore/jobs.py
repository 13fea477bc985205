"""The explorer's long computations: the SL and torus curves and the region map of a gear,
in background threads of the server, with their progress.

A job is keyed by the gear's values (:func:`~shimmylab.explore.compute.gear_key`), so
every page showing that gear watches the same one; the curves are taken from the store of
earlier runs where present (``bifurcation_set(reuse=True)``), and what a job computes is
stored there in turn.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.explore.compute import WINDOW, gear_key

if TYPE_CHECKING:
    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear

STAGES = 3
"""Stages of a job: the Hopf curves, the SL and torus curves, the region map."""


@dataclass
class Job:
    """One gear's nonlinear curves: state ``"running"``, ``"done"`` or ``"failed"``."""

    key: str
    state: str = "running"
    done: int = 0
    what: str = "starting"
    result: dict[str, Any] | None = None
    error: str = ""
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def status(self) -> dict[str, Any]:
        with self.lock:
            return {"key": self.key, "state": self.state, "done": self.done,
                    "total": STAGES, "what": self.what, "error": self.error}


def nonlinear_curves(model: Model, gear: Gear, on_progress: Any = None) -> dict[str, Any]:
    """The bifurcation set of ``gear`` in (V, Fz) over the map's window and its region map
    (both from the store when present), as plain data: the SL and torus curves
    ``{"kind", "label", "V", "Fz"}``, the region codes (Fz rows, V columns) with their
    labels, and the curves that could not be computed."""
    from shimmylab.analyses.bifurcation_set import bifurcation_set, stored_region_map
    from shimmylab.analyses.regions import REGION_LABELS

    def stage(done: int, total: int | None, what: str) -> None:
        if on_progress is not None:
            on_progress(min(done, 2), STAGES, what)

    bs = bifurcation_set(model, gear, ("V", "Fz"), bounds=dict(WINDOW), reuse=True,
                         criticality=False, on_progress=stage)
    if on_progress is not None:
        on_progress(2, STAGES, "region map")
    ds, added = stored_region_map(model, gear, bs.curves, dict(WINDOW), reuse=True,
                                  ends=bs.points)
    curves = [{"kind": c.kind.value, "label": str(c.attrs.get("label", "")),
               "V": np.asarray(c["V"], dtype=float).tolist(),
               "Fz": np.asarray(c["Fz"], dtype=float).tolist()}
              for c in [*bs.sl, *bs.torus, *added]]
    region = np.asarray(ds["region"].values)
    return {"curves": curves,
            "regions": {"V": np.asarray(ds["V"].values, dtype=float).tolist(),
                        "Fz": np.asarray(ds["Fz"].values, dtype=float).tolist(),
                        "code": region.astype(int).tolist(),
                        "labels": {int(k): str(v) for k, v in REGION_LABELS.items()}},
            "failures": list(bs.failures)}


class Jobs:
    """The nonlinear-curve jobs of one server (threads; they end with the process)."""

    def __init__(self, model: Model) -> None:
        self.model = model
        self._jobs: dict[str, Job] = {}
        self._lock = threading.Lock()

    def stored(self, gear: Gear) -> bool:
        """True if earlier runs stored this gear's curves (a job then only loads them)."""
        from shimmylab.analyses.bifurcation_set import store_path

        return store_path(self.model, gear, ("V", "Fz")).exists()

    def start(self, gear: Gear) -> str:
        """Start the job of ``gear`` unless it is running or done; its key."""
        key = gear_key(gear)
        with self._lock:
            job = self._jobs.get(key)
            if job is not None and job.state != "failed":
                return key
            job = self._jobs[key] = Job(key)
        thread = threading.Thread(target=self._run, args=(job, gear), daemon=True,
                                  name=f"shimmylab-explore-{key}")
        thread.start()
        return key

    def _run(self, job: Job, gear: Gear) -> None:
        def progress(done: int, total: int | None, what: str) -> None:
            with job.lock:
                job.done, job.what = done, what

        try:
            result = nonlinear_curves(self.model, gear, progress)
        except Exception as err:  # (the page says why; the server carries on)
            with job.lock:
                job.state, job.error = "failed", f"{type(err).__name__}: {err}"
            return
        with job.lock:
            job.state, job.done, job.what, job.result = "done", STAGES, "done", result

    def status(self, key: str) -> dict[str, Any] | None:
        job = self._jobs.get(key)
        return None if job is None else job.status()

    def result(self, key: str) -> dict[str, Any] | None:
        job = self._jobs.get(key)
        return None if job is None or job.state != "done" else job.result

    def latest(self) -> tuple[str, dict[str, Any]] | None:
        """The key and result of the job finished last (drawn as stale for other gears)."""
        done = [(k, j.result) for k, j in self._jobs.items()
                if j.state == "done" and j.result is not None]
        return done[-1] if done else None
