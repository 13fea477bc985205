"""The bordered collocation system solved by condensation of parameters against a dense
LU of the same matrix, and against SuperLU on a real orbit's Newton matrix."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab.numerics.continuation.core import factorize
from shimmylab.numerics.periodic._condensed import CondensedSolver


def _dense(blocks: np.ndarray, extra: np.ndarray, phase: np.ndarray, border: np.ndarray,
           n: int, m: int) -> np.ndarray:
    ntst = blocks.shape[0]
    nodes = ntst * m + 1
    a = np.zeros((nodes * n + 2, nodes * n + 2))
    for j in range(ntst):
        rows = slice(j * m * n, (j + 1) * m * n)
        a[rows, j * m * n:j * m * n + (m + 1) * n] = blocks[j]
        a[rows, nodes * n:] = extra[j]
    r0 = ntst * m * n
    a[r0:r0 + n, :n] = np.eye(n)
    a[r0:r0 + n, (nodes - 1) * n:nodes * n] = -np.eye(n)
    a[r0 + n, :nodes * n] = phase
    a[r0 + n + 1] = border
    return a


@pytest.mark.parametrize(("n", "m", "ntst"), [(1, 1, 2), (2, 1, 5), (1, 3, 2), (3, 2, 4),
                                              (5, 4, 40), (2, 7, 3)])
def test_condensation_solves_the_bordered_system(n: int, m: int, ntst: int) -> None:
    rng = np.random.default_rng(n * 100 + m * 10 + ntst)
    nodes = ntst * m + 1
    blocks = rng.normal(size=(ntst, m * n, (m + 1) * n))
    extra = rng.normal(size=(ntst, m * n, 2))
    phase, border = rng.normal(size=nodes * n), rng.normal(size=nodes * n + 2)
    a = _dense(blocks, extra, phase, border, n, m)
    solve = CondensedSolver(blocks, extra, phase, border, n, m)
    for _ in range(3):  # the factors are reused
        b = rng.normal(size=a.shape[0])
        x = solve(b)
        expected = np.linalg.solve(a, b)
        bound = 1e-13 * np.linalg.cond(a) * np.abs(expected).max()
        assert np.abs(x - expected).max() <= bound


def test_an_exactly_singular_system_is_refused() -> None:
    n, m, ntst = 2, 2, 3
    rng = np.random.default_rng(0)
    blocks = rng.normal(size=(ntst, m * n, (m + 1) * n))
    blocks[1, :, n:2 * n] = 0.0  # an interior node of interval 1 in no equation
    phase = np.zeros((ntst * m + 1) * n)
    border = np.zeros((ntst * m + 1) * n + 2)
    with pytest.raises(np.linalg.LinAlgError):
        CondensedSolver(blocks, rng.normal(size=(ntst, m * n, 2)), phase, border, n, m)


def test_condensation_agrees_with_superlu_on_an_orbit() -> None:
    """The Newton matrix of a torsional shimmy orbit (Thota model, 150 kN, NTST 40): both
    solvers leave residuals at rounding level and agree to 1e-9 relative."""
    from shimmylab.analyses.one_param import orbit_branch
    from shimmylab.analyses.one_param.equilibria import equilibrium_branch
    from shimmylab.analyses.one_param.starts import periodic_problem
    from shimmylab.model.params import preset
    from shimmylab.model.thota2009 import Thota2009

    model, gear = Thota2009(), preset("thota2009")
    eq = equilibrium_branch(model, gear, "V", 0.5, 180.0, Fz=150e3)
    orbits = orbit_branch(model, gear, eq.of_kind("H")[0], "V", lower=0.5, upper=180.0,
                          Fz=150e3)
    k = len(orbits) // 2
    prob = periodic_problem(model.compiled(),
                            model.param_vector(gear, float(orbits["V"][k]), 150e3),
                            model.param_index("V"), model.n_states, 40, 4)
    tau, x = orbits["profile_tau"][k], orbits["profile_x"][k]
    keep = np.isfinite(tau)
    u = prob.from_orbit(tau[keep] * orbits["period_s"][k], x[keep], orbits["period_s"][k],
                        float(orbits["V"][k]))
    row = np.random.default_rng(1).normal(size=u.size)
    b = np.random.default_rng(2).normal(size=u.size)
    jac = prob.jacobian(u)
    full = np.vstack([jac.toarray(), row[None, :]])
    mine, theirs = prob.bordered_solver(u, row)(b), factorize(jac, row)(b)
    assert np.abs(full @ mine - b).max() <= 1e-10 * np.abs(b).max() * np.abs(full).max()
    assert np.abs(mine - theirs).max() <= 1e-9 * np.abs(theirs).max()
