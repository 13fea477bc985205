"""One driver for every branch and curve: follow a problem from a start, one way or both.

:func:`follow` owns what every continuation above the stepping core needs: the two
directions from the start (``+direction`` first, then ``−direction``), the reset of the
problem in between (:meth:`Problem.reset`), the join of the two halves into one list of points
in arclength order, the detection of a closed loop (by the core in the whole unknown vector,
or here in the plane of the problem's ``"parameters"`` part when asked), a singular linear
system as a stop reason instead of an exception, and the stop messages of both halves.
A half that leaves the window of the continued parameter lands on its edge in the core
(:func:`~shimmylab.numerics.continuation.core.correct` with ``fix_mu``); :func:`follow`
extends that to a window on any single component the problem's layout names (e.g. the
first of two free parameters) with the same corrector, applied to the problem with that
component and the continued parameter swapped (:func:`land`).  The split follows
BifurcationKit.jl: a problem (what is solved), settings (how), and one result
(:class:`Followed`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.sparse as sps

from shimmylab.numerics.continuation.core import (
    Continuation,
    NewtonFailure,
    Observer,
    Point,
    Settings,
    Stop,
    correct,
    tangent,
    weights,
)
from shimmylab.numerics.continuation.problem import Problem
from shimmylab.progress import Progress

Until = Callable[[Point], "str | tuple[Stop, str] | None"]
"""Asked of each new regular point: a reason ends the half there (see :class:`Continuation`)."""

Window = dict[str, tuple[float, float]]
"""Ranges (low, high) of single components of ``u``, keyed by the names of the problem's
layout (each a slice of one component)."""

Finish = Callable[["Half"], list[Point]]
"""Called with each half as it ends, the problem still in the state of the half's last
point; the points it returns are appended to the half."""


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


class _Swapped:
    """``problem`` with the components ``index`` and the last of ``u`` swapped, and the
    weights of the arclength fixed to ``w`` (swapped too): the core's corrector with
    ``fix_mu`` then holds component ``index`` fixed instead of the continued parameter."""

    def __init__(self, problem: Problem, index: int, w: np.ndarray) -> None:
        self.problem = problem
        self.perm = np.arange(w.size)
        self.perm[[index, -1]] = self.perm[[-1, index]]
        self.w = w[self.perm]

    def residual(self, u: np.ndarray) -> np.ndarray:
        return self.problem.residual(u[self.perm])

    def jacobian(self, u: np.ndarray) -> np.ndarray | sps.spmatrix:
        jac = self.problem.jacobian(u[self.perm])
        return sps.csr_matrix(jac)[:, self.perm] if sps.issparse(jac) else jac[:, self.perm]

    def weights(self) -> np.ndarray:
        return self.w


def land(problem: Problem, inside: Point, outside: Point | None, settings: Settings,
         index: int, value: float, observe: Observer | None = None) -> Point | None:
    """The point of the branch where component ``index`` of ``u`` equals ``value`` (an edge
    of its window), between the accepted points ``inside`` and ``outside`` (``outside``
    None: ahead of ``inside`` along its tangent), or None if the corrector fails there.

    The predictor is the linear interpolation to the edge, the corrector Newton's method on
    F(u) = 0 and u[index] = value: the core's landing on the continued parameter
    (:func:`~shimmylab.numerics.continuation.core.correct` with ``fix_mu``), run on the
    problem with component ``index`` and the continued parameter swapped."""
    a = inside.u[index]
    if outside is not None and outside.u[index] != a:
        guess = inside.u + (value - a) / (outside.u[index] - a) * (outside.u - inside.u)
    elif inside.tangent[index] != 0:
        guess = inside.u + (value - a) / inside.tangent[index] * inside.tangent
    else:
        return None
    w = weights(problem, settings)
    view = _Swapped(problem, index, w)
    try:
        u, its, _ = correct(view, guess[view.perm], inside.tangent[view.perm],  # type: ignore[arg-type]
                            replace(settings, mu_scale=1.0), fix_mu=value)
        u = u[view.perm]
        t = tangent(problem, u, inside.tangent, settings)
    except (NewtonFailure, np.linalg.LinAlgError):
        return None
    data = observe(u, t) if observe is not None else {}
    return Point(u, t, float(np.sqrt(np.sum(w * (u - inside.u) ** 2))), its, data)


def _edges(problem: Problem, window: Window | None) -> list[tuple[str, int, float, float]]:
    """(name, index, low, high) of each windowed component of the problem's layout."""
    out = []
    layout = problem.layout()
    size = max(part.stop for part in layout.values())
    for name, (lo, hi) in (window or {}).items():
        part = layout.get(name)
        if part is None or len(range(*part.indices(size))) != 1:
            raise ValueError(f"the window names {name!r}, which is no single component of "
                             f"the problem's layout {sorted(layout)}")
        out.append((name, part.indices(size)[0], float(lo), float(hi)))
    return out


def _in_window(until: Until | None, edges: list[tuple[str, int, float, float]]) -> Until | None:
    """``until`` preceded by the window's test: a point off an edge ends the half with
    :attr:`Stop.BOUNDARY` (it is landed on the edge afterwards, :func:`_landed`)."""
    if not edges:
        return until

    def check(point: Point) -> str | tuple[Stop, str] | None:
        if any(not lo <= point.u[k] <= hi for _, k, lo, hi in edges):
            return Stop.BOUNDARY, ""
        return until(point) if until is not None else None

    return check


def _landed(problem: Problem, half: Half, settings: Settings, observe: Observer | None,
            edges: list[tuple[str, int, float, float]]) -> Half:
    """A half that ended at the boundary, with its last point on the edge it crossed: a
    windowed component beyond its edge, or the continued parameter short of its bound (the
    core's landing failed) — both by :func:`land`."""
    if half.stop is not Stop.BOUNDARY or len(half.points) < 2:
        return half
    last, points = half.points[-1], half.points[:-1]
    for name, k, lo, hi in edges:
        if not lo <= last.u[k] <= hi:
            edge = hi if last.u[k] > hi else lo
            landed = land(problem, points[-1], last, settings, k, edge, observe)
            if landed is None:
                return Half(points, Stop.BOUNDARY, f"{name} left its window (the landing on "
                            f"its edge {edge:g} failed)")
            landed.u, landed.tangent = problem.accept(landed.u, landed.tangent)
            return Half(points + [landed], Stop.BOUNDARY, half.reason)
    mu = last.u[-1]
    bounds = [b for b in (settings.mu_min, settings.mu_max) if np.isfinite(b)]
    if bounds and min(abs(mu - b) for b in bounds) > 1e-12 * max(1.0, abs(mu)):
        bound = min(bounds, key=lambda b: abs(mu - b))
        landed = land(problem, last, None, settings, last.u.size - 1, bound, observe)
        if landed is not None:
            landed.u, landed.tangent = problem.accept(landed.u, landed.tangent)
            return Half(half.points + [landed], Stop.BOUNDARY, half.reason)
    return half


def _half(problem: Problem, u0: np.ndarray, direction: np.ndarray, settings: Settings,
          observe: Observer | None, until: Until | None, halt: Until | None,
          on_progress: Progress | None, what: str, done: int, locate_tol: float,
          edges: list[tuple[str, int, float, float]], finish: Finish | None) -> Half:
    run = Continuation(problem, u0.copy(), direction, settings, observe, locate_tol,
                       until=_in_window(until, edges))
    points: list[Point] = []
    try:
        for point in run:
            points.append(point)
            if on_progress is not None:
                on_progress(done + len(points), None, f"{what} = {point.u[-1]:.6g}")
            why = halt(point) if halt is not None else None
            if why:
                stop, text = why if isinstance(why, tuple) else (Stop.CONDITION, why)
                return _finished(Half(points, stop, text), finish)
    except NewtonFailure as err:
        if not points:
            raise StartFailure(str(err)) from err
        raise
    except np.linalg.LinAlgError as err:
        if not points:
            raise
        return _finished(Half(points, Stop.SINGULAR, f"{Stop.SINGULAR.message} ({err})"),
                         finish)
    half = _landed(problem, Half(points, run.stop, run.reason), settings, observe, edges)
    return _finished(half, finish)


def _finished(half: Half, finish: Finish | None) -> Half:
    if finish is not None:
        half.points.extend(finish(half))
    return half


def follow(problem: Problem, u0: np.ndarray, settings: Settings,
           observe: Observer | None = None, *, until: Until | None = None,
           direction: np.ndarray | None = None, both_sides: bool = True,
           closed_in_parameters: bool = False, halt: Until | None = None,
           on_progress: Progress | None = None, what: str = "μ",
           locate_tol: float = 1e-9, window: Window | None = None,
           finish: Finish | None = None) -> Followed:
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
    window
        Ranges of further single components of ``u``, by the names of the problem's layout
        (e.g. ``{"a": (lo, hi)}`` for the first of two free parameters; the continued one
        has ``settings.mu_min``/``mu_max``): a half that leaves one ends with
        :attr:`Stop.BOUNDARY` at a point landed exactly on the edge (:func:`land`), like the
        core's landing on the bounds of the continued parameter.
    finish
        Called with each half as it ends (:data:`Finish`), before the problem is reset; the
        points it returns are appended to that half (e.g. the way to a point where a curve
        ends that the continuation cannot reach).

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

    edges = _edges(problem, window)

    def checked() -> Until | None:  # a fresh loop test per half
        return _loop_check(problem, settings, until) if closed_in_parameters else until

    forward = _half(problem, u0, direction, settings, observe, checked(), halt, on_progress,
                    what, 0, locate_tol, edges, finish)
    if not both_sides or forward.stop is Stop.CLOSED_LOOP:
        return Followed(list(forward.points), forward, None, 0)
    problem.reset()
    backward = _half(problem, u0, -direction, settings, observe, checked(), halt, on_progress,
                     what, len(forward.points), locate_tol, edges, finish)
    points = backward.points[::-1] + forward.points[1:]
    return Followed(points, forward, backward, len(backward.points) - 1)
