"""One driver for every branch and curve: follow a problem from a start, one way or both.

:func:`follow` owns what every continuation above the stepping core needs: the two
directions from the start (``+direction`` first, then ``−direction``), the reset of the
problem in between (:meth:`Problem.reset`), the join of the two halves into one list of points
in arclength order, the detection of a closed loop (by the core in the whole unknown vector,
or here in the plane of the problem's ``"parameters"`` part when asked), a singular linear
system as a stop reason instead of an exception, and the stop messages of both halves.
The split follows BifurcationKit.jl: a problem (what is solved), settings (how), and one
result (:class:`Followed`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from shimmylab.numerics.continuation.core import (
    Continuation,
    NewtonFailure,
    Observer,
    Point,
    Settings,
    Stop,
    weights,
)
from shimmylab.numerics.continuation.problem import Problem
from shimmylab.progress import Progress

Until = Callable[[Point], "str | tuple[Stop, str] | None"]
"""Asked of each new regular point: a reason ends the half there (see :class:`Continuation`)."""


class StartFailure(NewtonFailure):
    """The start is no solution of the problem: the corrector did not converge there."""


@dataclass
class Half:
    """The points of one direction from the start (the start first) and why it ended."""

    points: list[Point]
    stop: Stop | None
    reason: str = ""

    @property
    def ended(self) -> str:
        """The reason in words: the problem's own reason, else the core's stop value."""
        return self.reason or (self.stop.value if self.stop is not None else "")


@dataclass
class Followed:
    """A followed branch or curve.

    Attributes
    ----------
    points
        All points in arclength order: the backward half reversed, then the forward half
        without its repeated start (or the forward half alone for a closed loop or a run in
        one direction).
    forward, backward
        The halves; ``backward`` is None when it was not run.
    start
        Index of the start in ``points``.
    """

    points: list[Point]
    forward: Half
    backward: Half | None
    start: int

    @property
    def closed(self) -> bool:
        """The forward half went all the way round (an isola or a loop)."""
        return self.forward.stop is Stop.CLOSED_LOOP

    @property
    def halves(self) -> list[Half]:
        return [self.forward] + ([self.backward] if self.backward is not None else [])

    @property
    def message(self) -> str:
        """``"backward: …; forward: …"``, or the forward reason alone for one half."""
        if self.backward is None:
            return self.forward.ended
        return f"backward: {self.backward.ended}; forward: {self.forward.ended}"


def _in_plane(problem: Problem, settings: Settings) -> Callable[[np.ndarray], np.ndarray]:
    """The point of ``u`` in the plane of the problem's declared ``"parameters"`` part, in
    the units of the arclength."""
    part = problem.layout()["parameters"]
    scale = np.sqrt(weights(problem, settings)[part])
    if scale.size < 2:
        raise ValueError("a closed loop in the parameter plane needs two parameters in the "
                         f"problem's layout, not {scale.size}")
    return lambda u: np.asarray(u[part], dtype=float) * scale


def _loop_check(problem: Problem, settings: Settings, until: Until | None) -> Until:
    """``until`` plus a closed-loop test in the parameter plane: after a travel of five
    largest steps, the segment from the previous point to this one passes the start."""
    plane = _in_plane(problem, settings)
    state: dict[str, Any] = {}

    def check(point: Point) -> str | tuple[Stop, str] | None:
        reason = until(point) if until is not None else None
        if reason:
            return reason
        here = plane(point.u)
        first = state.setdefault("first", here)
        prev = state.get("prev", here)
        state["prev"] = here
        state["travel"] = state.get("travel", 0.0) + point.ds
        if state["travel"] > 5 * settings.ds_max:
            a, b = prev - first, here - first
            if a @ b < 0 and np.linalg.norm(a - b) < 2.5 * settings.ds_max:
                return Stop.CLOSED_LOOP, "the curve closed on itself (an isola)"
        return None

    return check


def _half(problem: Problem, u0: np.ndarray, direction: np.ndarray, settings: Settings,
          observe: Observer | None, until: Until | None, halt: Until | None,
          on_progress: Progress | None, what: str, done: int, locate_tol: float) -> Half:
    run = Continuation(problem, u0.copy(), direction, settings, observe, locate_tol,
                       until=until)
    points: list[Point] = []
    try:
        for point in run:
            points.append(point)
            if on_progress is not None:
                on_progress(done + len(points), None, f"{what} = {point.u[-1]:.6g}")
            why = halt(point) if halt is not None else None
            if why:
                stop, text = why if isinstance(why, tuple) else (Stop.CONDITION, why)
                return Half(points, stop, text)
    except NewtonFailure as err:
        if not points:
            raise StartFailure(str(err)) from err
        raise
    except np.linalg.LinAlgError as err:
        if not points:
            raise
        return Half(points, Stop.SINGULAR, f"{Stop.SINGULAR.message} ({err})")
    return Half(points, run.stop, run.reason)


def follow(problem: Problem, u0: np.ndarray, settings: Settings,
           observe: Observer | None = None, *, until: Until | None = None,
           direction: np.ndarray | None = None, both_sides: bool = True,
           closed_in_parameters: bool = False, halt: Until | None = None,
           on_progress: Progress | None = None, what: str = "μ",
           locate_tol: float = 1e-9) -> Followed:
    """Follow the branch of ``problem`` through ``u0``.

    Parameters
    ----------
    problem
        The discretised problem; :meth:`Problem.reset` is called before each half after the
        first, so both start from the same state (mesh, normalisation, references).
    u0, settings, observe, locate_tol
        As for :class:`~shimmylab.numerics.continuation.core.Continuation`.
    until
        Asked of each new regular point; a reason ends that half there (special points of
        its last step are not sought).
    direction
        Approximate tangent of the forward half; default +e_μ (towards larger μ).
    both_sides
        Also follow ``−direction`` (unless the forward half closed a loop).
    closed_in_parameters
        Also detect a closed loop in the plane of the problem's ``"parameters"`` part (for
        curves whose other unknowns are not single-valued, e.g. normalised eigenvectors).
    halt
        Asked of every point (special points included) after it is recorded; a reason ends
        that half with it (e.g. stop at the first located turning point).
    on_progress, what
        Called as ``on_progress(points so far, None, "<what> = <value of μ>")`` with each
        point as it is accepted (:class:`~shimmylab.progress.Progress`); ``what`` names the
        continued parameter.

    Raises
    ------
    StartFailure
        The start is no solution (the corrector did not converge there).
    """
    if direction is None:
        direction = np.zeros(np.size(u0))
        direction[-1] = 1.0
    direction = np.asarray(direction, dtype=float)
    u0 = np.asarray(u0, dtype=float)

    def checked() -> Until | None:  # a fresh loop test per half
        return _loop_check(problem, settings, until) if closed_in_parameters else until

    forward = _half(problem, u0, direction, settings, observe, checked(), halt, on_progress,
                    what, 0, locate_tol)
    if not both_sides or forward.stop is Stop.CLOSED_LOOP:
        return Followed(list(forward.points), forward, None, 0)
    problem.reset()
    backward = _half(problem, u0, -direction, settings, observe, checked(), halt, on_progress,
                     what, len(forward.points), locate_tol)
    points = backward.points[::-1] + forward.points[1:]
    return Followed(points, forward, backward, len(backward.points) - 1)
