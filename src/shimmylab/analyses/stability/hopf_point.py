"""A Hopf point of straight rolling in V at fixed Fz, by Newton on the extended system.

With y = (x, v_r, v_i, ω) the point solves the standard extended system G(y, V) = 0 of
:class:`~shimmylab.numerics.continuation.hopf_curve.HopfCurveProblem` (free parameters
Fz, V; Fz held), 3n + 2 equations in 3n + 2 unknowns.  Also the slope dλ/dV of an
eigenvalue of straight rolling by first-order perturbation.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.numerics.continuation.hopf_curve import HopfCurveProblem

if TYPE_CHECKING:
    from shimmylab.model.base import Model


@dataclass(frozen=True, eq=False)
class HopfSolution:
    """A Hopf point of straight rolling solved on the extended system.

    Attributes
    ----------
    V
        Critical velocity, m/s.
    omega
        Angular frequency, rad/s.
    p
        Parameter vector at the point (SI), V included.
    u
        Unknowns (x, v_r, v_i, ω, Fz, V) in the layout of ``problem``.
    problem
        The :class:`HopfCurveProblem` with free parameters (Fz, V).
    residual
        Max-norm of G at the point (mixed units; relative to the size of J v).
    iterations
        Newton steps taken.
    converged
        Whether the Newton step fell below the tolerance.
    """

    V: float
    omega: float
    p: np.ndarray
    u: np.ndarray
    problem: HopfCurveProblem
    residual: float
    iterations: int
    converged: bool


def square(jac: np.ndarray, n: int) -> np.ndarray:
    """G_(y,V): the extended Jacobian without the column of μ₁ = Fz (index 3n + 1)."""
    return np.delete(jac, 3 * n + 1, axis=1)


def refine_hopf(model: Model, p: np.ndarray, q: np.ndarray, omega: float,
                functions: Any = None, tol: float = 1e-12,
                max_iter: int = 30) -> HopfSolution:
    """Newton's method on G(y, V) = 0 from the parameter vector ``p`` (V and Fz in it),
    straight rolling x*(p), the eigenvector ``q`` (J q ≈ iω q) and ``omega``.

    ``functions`` has the model's ``rhs``, ``jac``, ``jac_p``, ``d2`` and ``jac_xp``:
    the numpy functions of :meth:`~shimmylab.model.base.Model.compiled` by default, or
    e.g. its ``fast`` kernels.  ``tol`` is the relative tolerance on the Newton step in V
    and ω.  ``converged`` is False if Newton did not meet it; nothing is raised.
    """
    c = model.compiled()
    fn = c if functions is None else functions
    n = model.n_states
    iV, iF = model.param_index("V"), model.param_index("Fz")
    p = np.asarray(p, dtype=float)
    x = model.straight_rolling(p)
    prob = HopfCurveProblem(fn.rhs, fn.jac, fn.jac_p, fn.d2, fn.jac_xp, p, (iF, iV), n)
    u = prob.start(x, abs(omega), q, float(p[iF]), float(p[iV]))
    converged = False
    steps = 0
    keep = np.ones(u.size, dtype=bool)
    keep[3 * n + 1] = False  # Fz is fixed
    while steps < max_iter:
        steps += 1
        r = prob.residual(u)
        a = square(prob.jacobian(u), n)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                du = np.linalg.solve(a, -r)
            except np.linalg.LinAlgError:
                break
        if not np.all(np.isfinite(du)):
            break
        u[keep] += du
        if (abs(du[-1]) <= tol * max(abs(u[-1]), 1.0)
                and abs(du[3 * n]) <= tol * max(abs(u[3 * n]), 1.0)):
            converged = True
            break
    _, vr, vi, om, fz, v = prob.split(u)
    r = prob.residual(u)
    size = np.linalg.norm(c.jac(u[:n], prob.params(fz, v)), np.inf) * max(
        np.abs(vr).max(), np.abs(vi).max()) + 1.0
    return HopfSolution(v, om, prob.params(fz, v), u, prob, float(np.abs(r).max() / size),
                        steps, converged and v > 0)


def eigenvalue_slope(model: Model, p: np.ndarray, v: np.ndarray, k: int) -> complex:
    """dλ_k/dV along straight rolling x*(p): wᵀ J_V v_k with w the row k of v⁻¹ (``v`` the
    right eigenvectors of J at ``p``), J_V = f_xx · dx*/dV + f_xV, dx*/dV = −J⁻¹ f_V."""
    c = model.compiled()
    iV = model.param_index("V")
    x = model.straight_rolling(p)
    dx = -np.linalg.solve(c.jac(x, p), c.jac_p(x, p)[:, iV])
    jv = c.jac_xp(x, p)[:, :, iV] + np.einsum("ijk,k->ij", c.d2(x, p), dx)
    w = np.linalg.solve(v.T, np.eye(v.shape[0])[k])
    return complex(w @ jv @ v[:, k])
