"""Pseudo-arclength continuation (Keller): tangent predictor, Newton corrector, step control.

For F: R^(N+1) → R^N the branch through a regular point u₀ is followed by

* predictor  u* = u_k + Δs τ_k, with τ_k the unit tangent, J(u_k) τ_k = 0;
* corrector  Newton on  F(u) = 0,  ⟨τ_k, u − u*⟩ = 0  (the bordered Jacobian [J; τᵀW]);
* step control: Δs grows after fast convergence, shrinks after a failure or a sharp turn of
  the tangent, within [ds_min, ds_max].

All inner products carry the problem's diagonal weights W, so that step sizes mean the same
for equilibria and for orbits.  A run is an iterator of accepted points (users can watch or
steer it) and always ends with a :class:`Stop` reason — never a hang, never a silent stop.

Reference: Keller, "Numerical solution of bifurcation and nonlinear eigenvalue problems"
(1977); Doedel, Keller & Kernévez, Int. J. Bifurcation and Chaos 1 (1991) 493–520.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from shimmylab.numerics.continuation.problem import Problem


class Stop(enum.Enum):
    """Why a continuation run ended; ``message`` tells the user what to change."""

    BOUNDARY = "boundary"
    CLOSED_LOOP = "closed loop"
    MIN_STEP = "minimum step"
    MAX_POINTS = "point limit"
    STOPPED = "stopped by caller"
    CONDITION = "end condition"
    SINGULAR = "singular system"

    @property
    def message(self) -> str:
        return {
            Stop.BOUNDARY: "the parameter reached the boundary of the requested range",
            Stop.CLOSED_LOOP: "the branch closed on itself (an isola or a loop): complete",
            Stop.MIN_STEP: "Newton failed even at the minimum step; the branch may end, turn "
                           "sharply or be singular here: lower ds_min or tighten the mesh",
            Stop.MAX_POINTS: "the point limit was reached; raise max_points to go further",
            Stop.STOPPED: "the caller stopped the run",
            Stop.CONDITION: "the problem's end condition was met (see the branch message)",
            Stop.SINGULAR: "a linear system of the step was singular (a degenerate point of "
                           "the branch): the points up to it are kept",
        }[self]


@dataclass(frozen=True)
class Settings:
    """Options of a continuation run.

    Attributes
    ----------
    ds, ds_min, ds_max
        Initial, smallest and largest step in the weighted arclength.
    max_points
        Largest number of accepted points (the start included).
    mu_min, mu_max
        Range of the continued parameter; reaching either end stops the run there exactly.
    newton_tol
        Convergence: weighted norm of the Newton step below ``newton_tol (1 + |u|)`` and
        max-norm of the residual below ``newton_tol (1 + |u|)``.
    newton_max_iter
        Newton iterations before a step counts as failed.
    fast_iter
        Convergence in at most this many iterations grows the step by ``grow``.
    max_turn_deg
        Largest angle between consecutive tangents; a sharper turn is retried with a
        smaller step (protects against jumping to another branch).
    mu_scale
        The parameter counts as μ / mu_scale in the arclength (e.g. 1e3 to measure a force
        in kN), so that steps mean the same whatever the parameter's unit.
    """

    ds: float = 0.05
    ds_min: float = 1e-7
    ds_max: float = 2.0
    max_points: int = 1000
    mu_min: float = -np.inf
    mu_max: float = np.inf
    newton_tol: float = 1e-9
    newton_max_iter: int = 10
    fast_iter: int = 3
    grow: float = 1.4
    shrink: float = 0.5
    max_turn_deg: float = 25.0
    mu_scale: float = 1.0


@dataclass
class Point:
    """An accepted point of a branch: solution, unit tangent, step used, Newton iterations."""

    u: np.ndarray
    tangent: np.ndarray
    ds: float
    iterations: int
    data: dict[str, Any] = field(default_factory=dict)


class NewtonFailure(RuntimeError):
    """The corrector did not converge."""


class _Abandoned(Exception):
    """Locating a special point stops: its test function is not finite, or the corrector
    fails at the trial point and a hair beside it (the nearest point so far is kept)."""


# --------------------------------------------------------------------------- linear algebra
Solver = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Solved:
    """The corrector's last factorisation; ``fresh`` if made at its last iterate."""

    solve: Solver
    fresh: bool

    def __call__(self, b: np.ndarray) -> np.ndarray:
        return self.solve(b)


def factorize(jac: np.ndarray | sps.spmatrix, row: np.ndarray) -> Solver:
    """A solver for the bordered system [J; rowᵀ] x = b.

    Sparse Jacobians are bordered in CSR form (appending a row is a concatenation), converted
    to CSC and factorised by SuperLU with the symmetric-structure minimum-degree ordering,
    which on the cyclic band of collocation matrices fills far less than COLAMD (measured on
    the Thota model, 807 unknowns: 1.4 ms against 4.1 ms; 23 k against 108 k non-zeros).
    """
    if sps.issparse(jac):
        j = sps.csr_matrix(jac)
        nz = np.flatnonzero(row)
        data = np.concatenate([j.data, row[nz]])
        indices = np.concatenate([j.indices, nz]).astype(np.int32)
        indptr = np.concatenate([j.indptr, [j.indptr[-1] + nz.size]]).astype(np.int32)
        a = sps.csr_matrix((data, indices, indptr), shape=(j.shape[1], j.shape[1])).tocsc()
        try:
            lu = spla.splu(a, permc_spec="MMD_AT_PLUS_A")
        except RuntimeError as err:  # exactly singular
            raise np.linalg.LinAlgError(str(err)) from err
        return lu.solve
    import warnings

    from scipy.linalg import LinAlgWarning, lu_factor, lu_solve

    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("error", LinAlgWarning)
        try:
            factors = lu_factor(np.vstack([jac, row[None, :]]), check_finite=False)
        except LinAlgWarning as err:
            raise np.linalg.LinAlgError(str(err)) from err
    if not np.all(np.isfinite(factors[0])) or np.any(np.diag(factors[0]) == 0):
        raise np.linalg.LinAlgError("singular bordered matrix")
    return lambda b: lu_solve(factors, b, check_finite=False)


def bordered(problem: Problem, u: np.ndarray, row: np.ndarray) -> Solver:
    """A solver for [F_u(u); rowᵀ] x = b: the problem's own ``bordered_solver`` if it has
    one (a structured factorisation, e.g. condensation for collocation), else
    :func:`factorize` of its Jacobian."""
    own = getattr(problem, "bordered_solver", None)
    if own is not None:
        return own(u, row)  # type: ignore[no-any-return]
    return factorize(problem.jacobian(u), row)


def weights(problem: Problem, settings: Settings) -> np.ndarray:
    """The problem's weights with the parameter's scaled by ``settings.mu_scale``."""
    w = np.array(problem.weights(), dtype=float)
    w[-1] /= settings.mu_scale ** 2
    return w


def tangent(problem: Problem, u: np.ndarray, previous: np.ndarray, settings: Settings,
            solve: Solver | None = None, refine: bool = True) -> np.ndarray:
    """Unit tangent at ``u`` (weighted norm), oriented like ``previous``.

    ``solve`` may be a factorisation of [J; (W previous)ᵀ] left by the corrector, possibly
    of an earlier iterate (chord steps): the solution is then refined against the exact
    J(u) until the residual is at rounding level, so the tangent — and the fold and extremum
    test functions built from it — are those of ``u``.  ``refine=False`` skips that (the
    tangent is then good to O(step) — enough for a predictor and for the sign of a test
    function away from its zero; special points are always located with refined tangents).
    """
    w = weights(problem, settings)
    row = w * previous
    rhs = np.zeros(u.size)
    rhs[-1] = 1.0
    if solve is None:
        t = bordered(problem, u, row)(rhs)
    elif not refine or (isinstance(solve, Solved) and solve.fresh):
        t = solve(rhs)
    else:
        jac = problem.jacobian(u)
        t = solve(rhs)
        for _ in range(6):  # iterative refinement with the exact bordered matrix
            r = np.concatenate([jac @ t, [row @ t - 1.0]])
            if np.max(np.abs(r)) <= 1e-13 * (1.0 + np.max(np.abs(t))):
                break
            t = t - solve(r)
    t /= np.sqrt((w * t * t).sum())  # (array methods: no Python-level wrapper per call)
    return t if (w * t * previous).sum() >= 0 else -t


def _residual(problem: Problem, u: np.ndarray) -> np.ndarray:
    """F(u); a problem that cannot be evaluated there (RuntimeError, e.g. an integration
    that fails far from the curve) or gives non-finite values fails the Newton step."""
    try:
        res = problem.residual(u)
    except RuntimeError as err:
        raise NewtonFailure(str(err)) from err
    if not np.isfinite(res).all():
        raise NewtonFailure("non-finite residual")
    return res


def correct(problem: Problem, u_pred: np.ndarray, direction: np.ndarray, settings: Settings,
            fix_mu: float | None = None) -> tuple[np.ndarray, int, Solved]:
    """Newton from ``u_pred`` on F(u) = 0 and ⟨direction, u − u_pred⟩_W = 0.

    With ``fix_mu`` the second equation is μ = fix_mu instead (used to land on a boundary).
    The factorisation is kept while the steps shrink at least twofold (chord steps) and
    renewed otherwise.  Returns the solution, the number of iterations and the last
    factorisation; raises :class:`NewtonFailure`.
    """
    w = weights(problem, settings)
    u = u_pred.copy()
    row = w * direction
    if fix_mu is not None:
        row = np.zeros(u.size)
        row[-1] = 1.0
        u[-1] = fix_mu
    solve: Solver | None = None
    fresh = False
    last = np.inf
    res = _residual(problem, u)
    for k in range(1, settings.newton_max_iter + 1):
        extra = u[-1] - fix_mu if fix_mu is not None else float(row @ (u - u_pred))
        rhs = np.concatenate([res, [extra]])
        try:
            fresh = solve is None
            if solve is None:
                solve = bordered(problem, u, row)
            du = solve(-rhs)
        except (np.linalg.LinAlgError, RuntimeError) as err:
            raise NewtonFailure(str(err)) from err
        if not np.isfinite(du).all():
            raise NewtonFailure("non-finite Newton step")
        u = u + du
        size = float(np.sqrt((w * du * du).sum()))
        res = _residual(problem, u)
        scale = 1.0 + np.sqrt((w * u * u).sum())
        tol = settings.newton_tol * scale
        if size <= tol and np.abs(res).max() <= tol:
            assert solve is not None
            # a factorisation of the last-but-one iterate is exact to O(|du|) for the
            # tangent; an older one (chord steps) is marked for refinement
            return u, k, Solved(solve, fresh)
        if size > 0.5 * last:
            solve = None  # slow contraction: a fresh Jacobian next time
        last = size
    raise NewtonFailure(f"no convergence in {settings.newton_max_iter} iterations")


# --------------------------------------------------------------------------- the run
Observer = Callable[[np.ndarray, np.ndarray], dict[str, Any]]
"""``observe(u, tangent) -> data``: measurements of a point, made while the problem is in the
state the point was computed in; ``data["tests"]`` (a dict of floats) are test functions
whose sign changes mark special points."""


def _sign_changes(a: dict[str, float], b: dict[str, float]) -> list[str]:
    return [k for k in a if k in b and math.isfinite(a[k]) and math.isfinite(b[k])
            and a[k] * b[k] < 0]


class Continuation:
    """A stepping iterator over the points of a branch, special points included.

    Iterate to receive :class:`Point` objects in arclength order (the start first); a point
    located at a sign change of a test function has ``data["event"]`` set to the name of that
    test.  ``stop`` holds the reason once the iteration ends; :meth:`halt` stops early.

    Parameters
    ----------
    problem
        The discretised problem.
    u0
        A point on or near the branch; it is corrected on the hyperplane through it
        orthogonal to ``direction``.
    direction
        An approximate tangent (e.g. +e_μ to go towards larger μ); it is refined to the true
        unit tangent and fixes the orientation.
    settings
        Step and stopping options.
    observe
        Measurements of each point, with the test functions under ``"tests"``.
    locate_tol
        Special points are located until the bracket in arclength is below this.
    until
        ``until(point) -> reason or None``, asked of each new point before special points
        are sought in the step that led to it: a non-empty reason ends the run with that
        point (no special points sought in its step) and :attr:`Stop.CONDITION`, the reason
        kept in ``reason`` — e.g. an orbit branch passing through zero amplitude at a Hopf
        point, where the test functions flip without a bifurcation.  A pair
        ``(Stop member, reason)`` ends it with that member instead, e.g.
        :attr:`Stop.CLOSED_LOOP` for a problem that detects its own loop.
    """

    def __init__(self, problem: Problem, u0: np.ndarray, direction: np.ndarray,
                 settings: Settings | None = None, observe: Observer | None = None,
                 locate_tol: float = 1e-9,
                 until: Callable[[Point], str | tuple[Stop, str] | None] | None = None
                 ) -> None:
        self.problem = problem
        self.settings = settings or Settings()
        self.u0 = np.asarray(u0, dtype=float)
        self.direction = np.asarray(direction, dtype=float)
        self.observe = observe or (lambda u, t: {})
        self.locate_tol = locate_tol
        self.until = until or (lambda point: None)
        self.reason = ""
        self.stop: Stop | None = None
        self._halt = False
        self.points: list[Point] = []

    def halt(self) -> None:
        """Stop after the current point."""
        self._halt = True

    def _point(self, u: np.ndarray, t: np.ndarray, ds: float, its: int) -> Point:
        return Point(u, t, ds, its, self.observe(u, t))

    def _at(self, prev: Point, s: float, exact: bool = False) -> Point:
        """The corrected point at arclength ``s`` beyond ``prev`` (not accepted); with
        ``exact`` its tangent is refined to the exact Jacobian."""
        u, its, solve = correct(self.problem, prev.u + s * prev.tangent, prev.tangent,
                                self.settings)
        t = tangent(self.problem, u, prev.tangent, self.settings, solve, refine=exact)
        return self._point(u, t, s, its)

    def _locate(self, prev: Point, new: Point, key: str) -> Point | None:
        """The zero of test ``key`` between ``prev`` and ``new``: Brent's method (scipy) in
        the arclength s ∈ [0, new.ds], each trial point corrected onto the branch.  The
        point's ``data["located"]`` is (bracket closed to the tolerance, final bracket
        width); a trial that fails exactly at a singular point is stepped a hair aside, and
        if that fails too the nearest point computed so far is returned."""
        from scipy.optimize import brentq

        ends = {0.0: prev.data["tests"][key], new.ds: new.data["tests"][key]}
        tried: dict[float, Point] = {}

        def test_at(s: float) -> float:
            if s in ends and s not in tried:
                return float(ends[s])
            try:
                pt = self._at(prev, s, exact=True)
            except NewtonFailure:
                try:
                    pt = self._at(prev, s + 1e-6 * new.ds, exact=True)
                except NewtonFailure:
                    raise _Abandoned from None
            tried[s] = pt
            f = pt.data["tests"].get(key, np.nan)
            if not np.isfinite(f):
                raise _Abandoned
            return float(f)

        try:
            root = float(brentq(test_at, 0.0, new.ds, xtol=self.locate_tol,
                                rtol=4 * np.finfo(float).eps, maxiter=60))
        except (_Abandoned, RuntimeError, ValueError):
            root = None
        if root is not None and root not in tried:
            try:
                tried[root] = self._at(prev, root, exact=True)
            except NewtonFailure:
                root = None
        if not tried:
            return None
        if root is None:  # the last trial
            root = next(reversed(tried))
        best = tried[root]
        best.data["event"] = key
        f_root = best.data["tests"].get(key, np.nan)
        values = {**{s: float(v) for s, v in ends.items()},
                  **{s: float(q.data["tests"].get(key, np.nan)) for s, q in tried.items()}}
        # the bracket: from the root to the nearest value of the other sign
        other = [s for s, v in values.items() if np.sign(v) == -np.sign(f_root)]
        width = 0.0 if f_root == 0.0 else min((abs(s - root) for s in other),
                                              default=float(new.ds))
        best.data["located"] = (width <= 10 * self.locate_tol, width)
        return best

    def __iter__(self) -> Iterator[Point]:
        s = self.settings
        w = weights(self.problem, s)
        d = self.direction / np.sqrt(np.sum(w * self.direction ** 2))
        u, its, _ = correct(self.problem, self.u0, d, s)
        t = tangent(self.problem, u, d, s)
        first = self._point(u, t, 0.0, its)
        first.u, first.tangent = self.problem.accept(first.u, first.tangent)
        self.points.append(first)
        yield first
        ds = s.ds
        cos_max = np.cos(np.radians(s.max_turn_deg))
        travelled = 0.0
        while True:
            if self._halt:
                self.stop = Stop.STOPPED
                return
            if len(self.points) >= s.max_points:
                self.stop = Stop.MAX_POINTS
                return
            prev = self.points[-1]
            w = weights(self.problem, s)  # they change with the mesh of orbits
            try:
                new = self._at(prev, ds)
                turn = float((w * new.tangent * prev.tangent).sum())
                if turn < cos_max and ds > s.ds_min:
                    raise NewtonFailure(f"tangent turned by {np.degrees(np.arccos(turn)):.0f}°")
            except NewtonFailure:
                if ds <= s.ds_min:
                    self.stop = Stop.MIN_STEP
                    return
                ds = max(ds * s.shrink, s.ds_min)
                continue
            mu = new.u[-1]
            bound = s.mu_max if mu > s.mu_max else s.mu_min if mu < s.mu_min else None
            if bound is not None:  # land exactly on the boundary
                try:
                    u_b, its_b, _ = correct(self.problem, new.u, prev.tangent, s, fix_mu=bound)
                    new = self._point(u_b, tangent(self.problem, u_b, prev.tangent, s),
                                      float(np.sqrt(np.sum(w * (u_b - prev.u) ** 2))), its_b)
                except NewtonFailure:
                    if ds > s.ds_min:  # from a shorter step the boundary is nearer: retry
                        ds = max(ds * s.shrink, s.ds_min)
                        continue
                    new = None  # type: ignore[assignment]
            reason = self.until(new) if new is not None else None
            if new is not None:
                changes = [] if reason else _sign_changes(prev.data.get("tests", {}),
                                                          new.data.get("tests", {}))
                specials = [self._locate(prev, new, k) for k in changes]
                for sp in sorted((p for p in specials if p is not None), key=lambda p: p.ds):
                    self.points.append(sp)
                    yield sp
                new.u, new.tangent = self.problem.accept(new.u, new.tangent)
                self.points.append(new)
                yield new
            if bound is not None:
                self.stop = Stop.BOUNDARY
                return
            if reason:
                stop, text = reason if isinstance(reason, tuple) else (Stop.CONDITION, reason)
                self.stop, self.reason = stop, text
                return
            travelled += ds
            gap = np.sqrt((w * (new.u - first.u) ** 2).sum())
            if (len(self.points) > 3 and travelled > 4 * ds and gap < 0.5 * ds
                    and (w * new.tangent * first.tangent).sum() > 0.9):
                self.stop = Stop.CLOSED_LOOP
                return
            if new.iterations <= s.fast_iter:
                ds = min(ds * s.grow, s.ds_max)
            elif new.iterations >= s.newton_max_iter - 2:
                ds = max(ds * s.shrink, s.ds_min)

    def run(self) -> list[Point]:
        """Run to the end; returns the points (``self.stop`` gives the reason)."""
        for _ in self:
            pass
        return self.points
