"""The second model proves the interface: same tyre, no lateral bending."""

from __future__ import annotations

import numpy as np

from shimmylab.analyses.stability import linear_hopf_points, modes


def test_torsion_only_equals_thota_without_bending(thota, torsion, gear):
    """With δ = δ̇ = 0 the ψ, ψ̇ and λ equations of the two models coincide."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        psi, psi_d, lam = rng.normal(scale=[0.2, 2.0, 0.05])
        full = thota.compiled().rhs(np.array([psi, psi_d, 0.0, 0.0, lam]),
                                    thota.param_vector(gear, 30.0, 2e5))
        small = torsion.compiled().rhs(np.array([psi, psi_d, lam]),
                                       torsion.param_vector(gear, 30.0, 2e5))
        np.testing.assert_allclose(small, full[[0, 1, 4]], rtol=1e-14, atol=1e-14)


def test_torsion_only_has_one_oscillatory_mode_and_an_isola_like_window(torsion, gear):
    m = modes(torsion, torsion.param_vector(gear, 40.0, 150e3))
    assert list(m.names) == ["torsional", "torsional*", "aperiodic"]
    hopf = linear_hopf_points(torsion, gear, 150e3)
    assert [h.crossing for h in hopf] == [1, -1]
    assert all(h.mode == "torsional" for h in hopf)
