"""Batched small eigenproblems against LAPACK."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab.numerics.eig import charpoly, eig


def _match(w, w_ref):
    """Largest distance from each eigenvalue to the nearest reference eigenvalue."""
    return np.abs(w[..., :, None] - w_ref[..., None, :]).min(-1).max()


def test_charpoly_identities():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(50, 5, 5))
    c = charpoly(a)
    np.testing.assert_allclose(c[:, 1], -np.trace(a, axis1=1, axis2=2), rtol=1e-12)
    np.testing.assert_allclose(c[:, -1], -np.linalg.det(a), rtol=1e-10)


@pytest.mark.parametrize("n", [2, 3, 5, 7])
def test_random_matrices_agree_with_lapack(n):
    rng = np.random.default_rng(n)
    a = rng.normal(size=(20, 30, n, n))
    w, v = eig(a, compiled=True)
    assert _match(w, np.linalg.eigvals(a)) < 1e-9
    residual = np.abs(a @ v - v * w[..., None, :]).max()
    assert residual < 1e-9
    np.testing.assert_allclose(np.linalg.norm(v, axis=-2), 1.0, rtol=1e-12)


def test_defective_and_repeated_cases_fall_back_to_lapack():
    jordan = np.array([[2.0, 1.0, 0.0], [0.0, 2.0, 1.0], [0.0, 0.0, 2.0]])
    diag = np.diag([1.0, 1.0, 3.0])
    w, v = eig(np.stack([jordan, diag]), compiled=True)
    ref = np.linalg.eigvals(np.stack([jordan, diag]))
    assert _match(w, ref) < 1e-4  # a Jordan block's eigenvalue is ill-conditioned (ε^(1/3))
    assert np.abs(np.stack([jordan, diag]) @ v - v * w[..., None, :]).max() < 1e-4


def test_jacobians_of_the_gear_over_a_grid(thota, gear):
    V, Fz = np.meshgrid(np.linspace(1, 250, 60), np.linspace(1e4, 7e5, 50))
    jac = thota.compiled().jac(np.zeros(5), thota.param_vector(gear, V, Fz))
    w, _ = eig(jac, compiled=True)
    ref = np.linalg.eigvals(jac)
    assert _match(w, ref) < 1e-9 * np.abs(ref).max()


def test_rejects_non_finite():
    with pytest.raises(ValueError, match="finite"):
        eig(np.full((2, 2), np.nan))


def test_small_batches_go_to_lapack_and_large_ones_agree(thota, gear):
    """Below COMPILED_FROM matrices the result is LAPACK's; the compiled kernels give the
    same eigenvalues on a large batch."""
    from shimmylab.numerics.eig import COMPILED_FROM

    rng = np.random.default_rng(3)
    small = rng.normal(size=(40, 5, 5))
    w, v = eig(small)
    w_ref, v_ref = np.linalg.eig(small)
    np.testing.assert_array_equal(w, w_ref)
    np.testing.assert_array_equal(v, v_ref)
    V, Fz = np.meshgrid(np.linspace(1, 250, 64), np.linspace(1e4, 7e5, COMPILED_FROM // 64))
    jac = thota.compiled().jac(np.zeros(5), thota.param_vector(gear, V, Fz))
    w_auto, _ = eig(jac)
    assert _match(w_auto, np.linalg.eigvals(jac)) < 1e-9 * np.abs(w_auto).max()
