"""The pseudo-arclength core on problems with known branches."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab.numerics.continuation.core import Continuation, Settings, Stop
from shimmylab.numerics.continuation.equilibria import EquilibriumProblem, equilibrium_tests


def fold_problem():
    """f(x; μ) = μ − x²: the branch x = ±√μ folds at μ = 0."""
    def f(x, p):
        return np.array([p[0] - x[0] ** 2])

    def fx(x, p):
        return np.array([[-2 * x[0]]])

    def fp(x, p):
        return np.array([[1.0]])

    return EquilibriumProblem(f, fx, fp, np.array([1.0]), 0, 1)


def observe_fold(problem):
    def observe(u, t):
        jx = problem.f_x(u[:-1], problem.params(u[-1]))
        return {"tests": equilibrium_tests(jx, np.vstack([problem.jacobian(u), t[None]]))}
    return observe


def test_fold_is_passed_located_and_the_run_stops_at_the_bound():
    prob = fold_problem()
    run = Continuation(prob, np.array([1.0, 1.0]), np.array([0.0, -1.0]),
                       Settings(ds=0.05, ds_max=0.2, mu_min=-1.0, mu_max=1.0),
                       observe_fold(prob))
    points = run.run()
    assert run.stop is Stop.BOUNDARY
    folds = [p for p in points if p.data.get("event") == "fold"]
    assert len(folds) == 1
    assert abs(folds[0].u[-1]) < 1e-12 and abs(folds[0].u[0]) < 1e-6
    # the branch went round the fold: it ends on the lower half at μ = 1 exactly
    assert points[-1].u[-1] == pytest.approx(1.0, abs=1e-14)
    assert points[-1].u[0] == pytest.approx(-1.0, abs=1e-9)
    for p in points:  # every point is on the branch
        assert abs(p.u[-1] - p.u[0] ** 2) < 1e-9


def test_closed_loop_is_detected():
    """x² + μ² = 1 is a circle: the run must stop as a closed loop, not run forever."""
    def f(x, p):
        return np.array([x[0] ** 2 + p[0] ** 2 - 1])

    prob = EquilibriumProblem(f, lambda x, p: np.array([[2 * x[0]]]),
                              lambda x, p: np.array([[2 * p[0]]]), np.array([0.0]), 0, 1)
    run = Continuation(prob, np.array([1.0, 0.0]), np.array([0.0, 1.0]),
                       Settings(ds=0.1, ds_max=0.1, max_points=500))
    points = run.run()
    assert run.stop is Stop.CLOSED_LOOP
    assert 55 < len(points) < 70  # 2π / 0.1 ≈ 63 points
    radius = np.hypot([p.u[0] for p in points], [p.u[1] for p in points])
    np.testing.assert_allclose(radius, 1.0, atol=1e-9)


def test_point_limit_and_end_of_branch():
    prob = fold_problem()
    run = Continuation(prob, np.array([1.0, 1.0]), np.array([0.0, 1.0]),
                       Settings(ds=0.01, ds_max=0.01, max_points=7))
    assert len(run.run()) == 7 and run.stop is Stop.MAX_POINTS



def test_a_branch_that_ends_stops_at_the_minimum_step():
    """x = √μ is defined for μ ≥ 0 only (NaN below): going down, Newton must fail and the
    run must stop with the minimum-step reason, not hang."""
    def f(x, p):
        with np.errstate(invalid="ignore"):
            return np.array([x[0] - np.sqrt(p[0])])

    prob = EquilibriumProblem(f, lambda x, p: np.array([[1.0]]),
                              lambda x, p: np.array([[-0.5 / np.sqrt(p[0])]]),
                              np.array([1.0]), 0, 1)
    run = Continuation(prob, np.array([1.0, 1.0]), np.array([0.0, -1.0]),
                       Settings(ds=0.1, ds_min=1e-6, max_points=10_000))
    with np.errstate(invalid="ignore", divide="ignore"):
        points = run.run()
    assert run.stop is Stop.MIN_STEP
    assert 0 <= points[-1].u[-1] < 1e-3


def test_hopf_of_the_normal_form_is_located():
    """ẋ = μx − y − x r², ẏ = x + μy − y r²: Hopf at μ = 0 with ω = 1."""
    def f(x, p):
        r2 = x[0] ** 2 + x[1] ** 2
        return np.array([p[0] * x[0] - x[1] - x[0] * r2, x[0] + p[0] * x[1] - x[1] * r2])

    def fx(x, p):
        a, b, mu = x[0], x[1], p[0]
        return np.array([[mu - 3 * a * a - b * b, -1 - 2 * a * b],
                         [1 - 2 * a * b, mu - a * a - 3 * b * b]])

    prob = EquilibriumProblem(f, fx, lambda x, p: np.array([[x[0]], [x[1]]]),
                              np.array([-1.0]), 0, 2)
    run = Continuation(prob, np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0]),
                       Settings(ds=0.07, ds_max=0.3, mu_max=1.0), observe_fold(prob))
    hopf = [p for p in run.run() if p.data.get("event") == "hopf"]
    assert len(hopf) == 1 and abs(hopf[0].u[-1]) < 1e-12


def test_branch_switching_at_a_pitchfork():
    """ẋ = μx − x³: the trivial branch has a branch point at μ = 0; switching there finds
    x = ±√μ."""
    from shimmylab.numerics.continuation.switching import other_direction

    def f(x, p):
        return np.array([p[0] * x[0] - x[0] ** 3])

    prob = EquilibriumProblem(f, lambda x, p: np.array([[p[0] - 3 * x[0] ** 2]]),
                              lambda x, p: np.array([[x[0]]]), np.array([-1.0]), 0, 1)
    run = Continuation(prob, np.array([0.0, -1.0]), np.array([0.0, 1.0]),
                       Settings(ds=0.1, ds_max=0.2, mu_max=1.0), observe_fold(prob))
    bp = [p for p in run.run() if p.data.get("event") == "bp"]
    assert len(bp) == 1 and abs(bp[0].u[-1]) < 1e-8  # located to the 1e-9 bracket
    d = other_direction(prob.jacobian(bp[0].u), bp[0].tangent)
    assert abs(d[-1]) < 1e-8 and abs(abs(d[0]) - 1) < 1e-8  # along x
    new = Continuation(prob, bp[0].u + 0.05 * d, d, Settings(ds=0.05, ds_max=0.1, mu_max=1.0))
    points = new.run()
    assert new.stop is Stop.BOUNDARY
    end = points[-1].u
    assert end[-1] == pytest.approx(1.0) and abs(end[0]) == pytest.approx(1.0, abs=1e-9)
    for p in points[1:]:
        assert p.u[0] ** 2 == pytest.approx(p.u[-1], abs=1e-9)
