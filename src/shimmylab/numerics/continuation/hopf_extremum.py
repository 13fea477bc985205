"""Extremal points of a Hopf curve in its first parameter, continued in a third parameter.

On a Hopf curve G(y, a, b) = 0 (the extended system of :mod:`.hopf_curve`, y = (x, v, ω),
free parameters a, b) the points where a is extremal (the leftmost and rightmost points of
the Ht isola in V, Fig. 6b of Thota et al. 2009) are the folds of the curve with respect to
a: there A = ∂G/∂(y, b) is singular.  They are continued in a third parameter c with the
minimally augmented system (Govaerts, Numerical Methods for Bifurcations of Dynamical
Equilibria, SIAM 2000, Sect. 4.3)

    G(y, a, b; c) = 0,    g(y, a, b; c) = 0,    [A  β; γᵀ 0] [w; g] = [0; 1],

with bordering vectors β, γ renewed at every accepted point (the left and right null
vectors of A).  The row of g in the Jacobian, −vᵀ (∂A/∂z) w, is formed from a central
difference of the exact Jacobian of G along each unknown (second-order accurate; all
other rows are exact).

Unknowns u = (y, b, a, c): the core's continued parameter is c, a sits just before it.
"""

from __future__ import annotations

import numpy as np

from shimmylab.numerics.continuation.hopf_curve import HopfCurveProblem


class HopfExtremumProblem:
    """Folds in ``a`` of the Hopf curve in (a, b), continued in ``c``.

    Parameters
    ----------
    curve_ab
        A :class:`HopfCurveProblem` with free parameters (a, b).
    curve_ac
        The same system with free parameters (a, c) (for the ∂G/∂c column).
    index_c
        Index of c in the parameter vector.
    scale_b
        Size of one display unit of b (its weight in the arclength is 1/scale_b²).
    """

    def __init__(self, curve_ab: HopfCurveProblem, curve_ac: HopfCurveProblem,
                 index_c: int, scale_b: float = 1.0) -> None:
        self.ab, self.ac = curve_ab, curve_ac
        self.ic = index_c
        self.m = 3 * curve_ab.n + 1  # size of y
        size = self.m + 1
        self.beta = np.zeros(size)
        self.gamma = np.zeros(size)
        self.beta[-1] = self.gamma[-1] = 1.0
        w = np.ones(self.m + 3)
        w[:self.m] = curve_ab.weights()[:self.m]
        w[self.m] = 1.0 / scale_b ** 2
        w[self.m + 1] = curve_ab.weights()[self.m]  # a
        self._w = w

    # ------------------------------------------------------------------ layout
    def _curve_u(self, u: np.ndarray) -> np.ndarray:
        """u of the (a, b) curve: (y, a, b)."""
        y, b, a, c = u[:self.m], u[self.m], u[self.m + 1], u[self.m + 2]
        self._set_c(c)
        return np.concatenate([y, [a, b]])

    def _set_c(self, c: float) -> None:
        self.ab.p[self.ic] = c
        self.ac.p[self.ic] = c

    def from_curve(self, u_curve: np.ndarray, c: float) -> np.ndarray:
        """u from a point (y, a, b) of the curve at parameter value c."""
        y, a, b = u_curve[:self.m], u_curve[self.m], u_curve[self.m + 1]
        self.ac.c = self.ab.c.copy()
        u = np.concatenate([y, [b, a, c]])
        self._renew_borders(u)
        self._start = (np.array(u_curve, dtype=float), float(c), self.ab.c.copy())
        return u

    def curve_point(self, u: np.ndarray) -> np.ndarray:
        """The point (y, a, b) of the (a, b) Hopf curve in ``u`` (sets c in both curves)."""
        return self._curve_u(u)

    def reset(self) -> None:
        """Back to the point and normalisation of the last :meth:`from_curve`."""
        u_curve, c, norm = self._start
        self.ab.c = norm.copy()
        self.from_curve(u_curve, c)

    def layout(self) -> dict[str, slice]:
        n, m = self.ab.n, self.m
        return {"state": slice(0, n), "omega": slice(3 * n, m), "b": slice(m, m + 1),
                "a": slice(m + 1, m + 2), "c": slice(m + 2, m + 3),
                "parameters": slice(m, m + 3)}

    def _a_matrix(self, u: np.ndarray) -> np.ndarray:
        jac = self.ab.jacobian(self._curve_u(u))  # columns y, a, b
        return np.hstack([jac[:, :self.m], jac[:, self.m + 1:self.m + 2]])

    def _bordered(self, a_mat: np.ndarray) -> np.ndarray:
        k = a_mat.shape[0]
        out = np.zeros((k + 1, k + 1))
        out[:k, :k] = a_mat
        out[:k, k] = self.beta
        out[k, :k] = self.gamma
        return out

    def _g(self, u: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        m = self._bordered(self._a_matrix(u))
        rhs = np.zeros(m.shape[0])
        rhs[-1] = 1.0
        wg = np.linalg.solve(m, rhs)
        vg = np.linalg.solve(m.T, rhs)
        return float(wg[-1]), wg[:-1], vg[:-1]

    def _renew_borders(self, u: np.ndarray) -> None:
        _, w, v = self._g(u)
        self.gamma = w / np.linalg.norm(w)
        self.beta = v / np.linalg.norm(v)

    # ------------------------------------------------------------------ Problem protocol
    def residual(self, u: np.ndarray) -> np.ndarray:
        g, _, _ = self._g(u)
        self.ac.c = self.ab.c
        return np.concatenate([self.ab.residual(self._curve_u(u)), [g]])

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        cu = self._curve_u(u)
        self.ac.c = self.ab.c
        j_ab = self.ab.jacobian(cu)  # (3n+2) × (y, a, b)
        y, a = cu[:self.m], cu[self.m]
        j_ac = self.ac.jacobian(np.concatenate([y, [a, float(u[self.m + 2])]]))
        top = np.hstack([j_ab[:, :self.m], j_ab[:, self.m + 1:self.m + 2],
                         j_ab[:, self.m:self.m + 1], j_ac[:, -1:]])
        _, w, v = self._g(u)
        row = np.zeros(u.size)
        for k in range(u.size):
            h = 1e-6 * max(1.0, abs(u[k]))
            up, dn = u.copy(), u.copy()
            up[k] += h
            dn[k] -= h
            d_a = (self._a_matrix(up) - self._a_matrix(dn)) / (2 * h)
            row[k] = -v @ d_a @ w
        self._set_c(float(u[self.m + 2]))
        return np.vstack([top, row[None, :]])

    def weights(self) -> np.ndarray:
        return self._w.copy()

    def accept(self, u: np.ndarray, tangent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.ab.accept(self._curve_u(u), np.zeros(self.m + 2))
        self.ac.c = self.ab.c
        self._renew_borders(u)
        return u, tangent
