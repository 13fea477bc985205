"""The one continuation driver: both directions, reset, join, loops, stops."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab.numerics.continuation.core import Settings, Stop
from shimmylab.numerics.continuation.follow import StartFailure, follow
from shimmylab.numerics.continuation.problem import Problem, named_part


class _Curve:
    """F(x, μ) = g(x, μ) for a scalar g: a curve in the (x, μ) plane."""

    def __init__(self, g, dg, singular_above: float = np.inf) -> None:
        self.g, self.dg = g, dg
        self.singular_above = singular_above
        self.resets = 0

    def residual(self, u: np.ndarray) -> np.ndarray:
        return np.array([self.g(*u)])

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        if u[-1] > self.singular_above:
            raise np.linalg.LinAlgError("singular by construction")
        return np.array([self.dg(*u)])

    def weights(self) -> np.ndarray:
        return np.ones(2)

    def accept(self, u: np.ndarray, tangent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return u, tangent

    def reset(self) -> None:
        self.resets += 1

    def layout(self) -> dict[str, slice]:
        return {"state": slice(0, 1), "parameters": slice(1, 2)}


def _line() -> _Curve:
    return _Curve(lambda x, mu: x - 2 * mu, lambda x, mu: [1.0, -2.0])


def _circle() -> _Curve:
    """A curve in two parameters (x, μ): both are "parameters" of its layout."""
    prob = _Curve(lambda x, mu: x ** 2 + mu ** 2 - 1.0, lambda x, mu: [2 * x, 2 * mu])
    prob.layout = lambda: {"parameters": slice(0, 2)}  # type: ignore[method-assign]
    return prob


def test_both_directions_are_joined_in_arclength_order_after_a_reset() -> None:
    prob = _line()
    assert isinstance(prob, Problem)
    done = follow(prob, np.array([1.0, 0.5]), Settings(ds=0.05, ds_max=0.05, mu_min=0.0,
                                                       mu_max=1.0))
    mu = np.array([pt.u[-1] for pt in done.points])
    assert np.all(np.diff(mu) > 0)
    assert mu[0] == 0.0 and mu[-1] == 1.0  # each half lands on its boundary
    assert mu[done.start] == pytest.approx(0.5, abs=1e-12)
    assert prob.resets == 1
    assert done.message == "backward: boundary; forward: boundary"
    assert not done.closed
    x = np.array([named_part(prob, pt.u, "state")[0] for pt in done.points])
    np.testing.assert_allclose(x, 2 * mu, atol=1e-10)


def test_a_closed_loop_is_one_half() -> None:
    for in_plane in (False, True):
        prob = _circle()
        done = follow(prob, np.array([1.0, 0.0]), Settings(ds=0.05, ds_max=0.1,
                                                           max_points=1000),
                      closed_in_parameters=in_plane)
        assert done.closed and done.backward is None and prob.resets == 0
        radius = [np.hypot(*pt.u) for pt in done.points]
        np.testing.assert_allclose(radius, 1.0, atol=1e-8)
        angles = np.unwrap([np.arctan2(pt.u[1], pt.u[0]) for pt in done.points])
        assert abs(angles[-1] - angles[0]) > 2 * np.pi - 0.3  # once round
    with pytest.raises(ValueError, match="two parameters"):
        follow(_line(), np.array([1.0, 0.5]), Settings(), closed_in_parameters=True)


def test_one_side_and_the_halt_condition() -> None:
    done = follow(_line(), np.array([1.0, 0.5]), Settings(ds=0.05, ds_max=0.05, mu_min=0.0,
                                                          mu_max=1.0),
                  direction=np.array([0.0, -1.0]), both_sides=False,
                  halt=lambda pt: "below 0.3" if pt.u[-1] < 0.3 else None)
    assert done.backward is None and done.forward.stop is Stop.CONDITION
    assert done.message == "below 0.3"
    assert 0.25 <= done.points[-1].u[-1] < 0.3


def test_a_start_that_is_no_solution_and_a_singular_step() -> None:
    nowhere = _Curve(lambda x, mu: x ** 2 + 1.0, lambda x, mu: [2 * x, 0.0])
    with pytest.raises(StartFailure):
        follow(nowhere, np.array([0.0, 0.0]), Settings(newton_max_iter=5))
    prob = _Curve(lambda x, mu: x - 2 * mu, lambda x, mu: [1.0, -2.0], singular_above=0.7)
    done = follow(prob, np.array([1.0, 0.5]), Settings(ds=0.05, ds_max=0.05, mu_min=0.0,
                                                       mu_max=1.0))
    assert done.forward.stop in (Stop.SINGULAR, Stop.MIN_STEP)
    assert done.backward is not None and done.backward.stop is Stop.BOUNDARY
    assert max(pt.u[-1] for pt in done.points) <= 0.7 + 1e-12
