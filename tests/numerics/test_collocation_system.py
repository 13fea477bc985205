"""The collocation loops compiled with a model's kernels (``compiled_collocation``) against
the numpy route of :class:`PeriodicProblem` (the model's vectorised functions), on orbits
that cross the kink of the tyre model several times per period."""

import numpy as np
import pytest

from shimmylab.analyses.one_param import periodic_problem
from shimmylab.model.params import preset
from shimmylab.model.thota2009 import Thota2009


@pytest.fixture(scope="module")
def problems():  # type: ignore[no-untyped-def]
    model = Thota2009()
    c = model.compiled()
    p = model.param_vector(preset("thota2009"), 60.0, 150e3)
    fast = periodic_problem(c, p, model.param_index("V"), model.n_states, 40, 4,
                            model.norm_weights())
    plain = periodic_problem(c, p, model.param_index("V"), model.n_states, 40, 4,
                             model.norm_weights())
    plain.system = None
    return model, fast, plain


def _orbit(model, prob, amplitude: float, seed: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """An orbit-like u: harmonics in every state, the relaxation length's λ swinging past
    the kink |atan(λ/L)| = α_m by ``amplitude`` times its bound."""
    rng = np.random.default_rng(seed)
    gear = preset("thota2009")
    tau = prob.node_times()
    lam_kink = gear.L * np.tan(gear.alpha_m)
    phase = tau[:, None] + rng.random(prob.n)
    x = 1e-2 * rng.normal(size=(1, prob.n)) * np.sin(2 * np.pi * phase)
    x[:, model.index("lam")] = amplitude * lam_kink * np.sin(2 * np.pi * tau + 0.3)
    x[-1] = x[0]
    return np.concatenate([x.ravel(), [0.1, 60.0]])


@pytest.mark.parametrize("amplitude", [0.5, 1.5, 3.0])
def test_residual_and_linear_parts_agree(problems, amplitude: float) -> None:  # type: ignore[no-untyped-def]
    model, fast, plain = problems
    u = _orbit(model, fast, amplitude, 1)
    for prob in (fast, plain):
        prob.set_reference(u)
    r_fast, r_plain = fast.residual(u), plain.residual(u)
    np.testing.assert_allclose(r_fast, r_plain, rtol=0, atol=1e-13 * np.abs(r_plain).max())
    (b_fast, e_fast), (b_plain, e_plain) = fast._linear_parts(u), plain._linear_parts(u)
    np.testing.assert_allclose(b_fast, b_plain, rtol=0, atol=1e-14 * np.abs(b_plain).max())
    np.testing.assert_allclose(e_fast, e_plain, rtol=1e-13, atol=1e-14 * np.abs(e_plain).max())
    np.testing.assert_allclose(fast.multipliers(u), plain.multipliers(u), rtol=1e-10)


@pytest.mark.parametrize(("amplitude", "expected"), [(0.5, 0), (1.5, 4), (3.0, 4)])
def test_crossings_agree(problems, amplitude: float, expected: int) -> None:  # type: ignore[no-untyped-def]
    model, fast, plain = problems
    u = _orbit(model, fast, amplitude, 2)
    got, ref = fast.crossings(u), plain.crossings(u)
    assert got.size == ref.size == expected
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    # the switching function vanishes there, to rounding of the polynomial
    g = model.compiled().switching(fast.evaluate(u, got), fast.params(u[-1]))
    assert np.all(np.abs(g) < 1e-13)
