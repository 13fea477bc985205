"""Equilibria f(x, p) = 0 continued in one parameter, with their test functions.

u = (x, μ) with μ = p[param_index].  The test functions (Kuznetsov, Elements of Applied
Bifurcation Theory, Sect. 10.2) change sign at

* ``fold``:  det f_x (a real eigenvalue through zero),
* ``hopf``:  the bialternate-product determinant Π_{i<j} (λ_i + λ_j), zero when a pair
  λ, −λ exists: a Hopf point if the pair is ±iω, a neutral saddle if it is real (the
  analysis layer keeps only the former),
* ``bp``:    det of the bordered Jacobian [f_x f_μ; τᵀ] (a branch point).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Vectorised = Callable[[np.ndarray, np.ndarray], np.ndarray]


class EquilibriumProblem:
    """F(x, μ) = f(x, p(μ)) for the continuation core (dense, small).

    Parameters
    ----------
    f, f_x, f_p
        Vector field and its derivatives with respect to the state and to the parameter
        vector, vectorised (x (n,), p (m,) → (n,), (n, n), (n, m)).
    p
        Parameter vector; ``p[param_index]`` is replaced by μ = u[-1].
    param_index
        Index of the continued parameter.
    n
        Number of states.
    """

    def __init__(self, f: Vectorised, f_x: Vectorised, f_p: Vectorised, p: np.ndarray,
                 param_index: int, n: int) -> None:
        self.f, self.f_x, self.f_p = f, f_x, f_p
        self.p = np.asarray(p, dtype=float).copy()
        self.index = param_index
        self.n = n

    def params(self, mu: float) -> np.ndarray:
        """The full parameter vector at μ."""
        p = self.p.copy()
        p[self.index] = mu
        return p

    def residual(self, u: np.ndarray) -> np.ndarray:
        return np.asarray(self.f(u[:-1], self.params(u[-1])), dtype=float)

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        p = self.params(u[-1])
        return np.hstack([self.f_x(u[:-1], p), self.f_p(u[:-1], p)[:, self.index:self.index + 1]])

    def weights(self) -> np.ndarray:
        return np.ones(self.n + 1)

    def reset(self) -> None:
        """Nothing to reset: the problem keeps no state between points."""

    def layout(self) -> dict[str, slice]:
        return {"state": slice(0, self.n), "parameters": slice(self.n, self.n + 1)}

    def accept(self, u: np.ndarray, tangent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return u, tangent


def equilibrium_tests(jac_x: np.ndarray, bordered: np.ndarray) -> dict[str, float]:
    """Fold, Hopf and branch-point test functions from f_x and the bordered Jacobian."""
    lam = np.linalg.eigvals(jac_x)
    i, j = np.triu_indices(lam.size, 1)
    return {"fold": float(np.prod(lam).real),
            "hopf": float(np.prod(lam[i] + lam[j]).real),
            "bp": float(np.linalg.det(bordered))}
