"""Curves of folds of periodic orbits (saddle-node of limit cycles, SL) in two parameters.

A fold of cycles with respect to a is a point of the collocation problem F(X, T, a; b) = 0
where A = ∂F/∂(X, T) is singular.  With the minimally augmented system (Govaerts 2000,
Sect. 7; Doedel, Govaerts & Kuznetsov, SIAM J. Numer. Anal. 41 (2003) 401–435)

    F(X, T, a; b) = 0,    g(X, T, a; b) = 0,    [A  β; γᵀ 0] [w; g] = [0; 1]

the fold is continued in (a, b).  The Jacobian is exact: the row of g is −vᵀ (∂A/∂u) w,
assembled from the model's second derivatives by
:meth:`~shimmylab.numerics.periodic.collocation.PeriodicProblem.fold_gradient`
(v the left null vector from the transposed bordered system), and the column of b is
∂F/∂b.  β and γ are renewed to the current null vectors at every accepted point.

Unknowns U = (X, T, a, b): the core's continued parameter is b.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from shimmylab.numerics.periodic.collocation import PeriodicProblem, VectorField


class FoldOfCyclesProblem:
    """Folds in a = ``periodic.p[param_index]`` continued together with b = p[index_b].

    Parameters
    ----------
    periodic
        The collocation problem (its continued parameter is a).
    index_b
        Index of the second free parameter b.
    f_xx, f_xp
        Vectorised ∂²f/∂x² and ∂²f/∂x∂p of the model.
    """

    def __init__(self, periodic: PeriodicProblem, index_b: int, f_xx: VectorField,
                 f_xp: VectorField) -> None:
        self.per = periodic
        self.ib = index_b
        self.f_xx, self.f_xp = f_xx, f_xp
        size = periodic.n_equations
        self.beta = np.zeros(size)
        self.gamma = np.zeros(size)
        self.beta[-1] = self.gamma[-1] = 1.0

    def _set_b(self, u: np.ndarray) -> np.ndarray:
        self.per.p[self.ib] = u[-1]
        return u[:-1]

    def _bordered_lu(self, inner: np.ndarray) -> spla.SuperLU:
        a_mat = sps.csr_matrix(self.per.jacobian(inner))[:, :-1]  # drop the column of a
        k = a_mat.shape[0]
        full = sps.bmat([[a_mat, sps.csr_matrix(self.beta[:, None])],
                         [sps.csr_matrix(self.gamma[None, :]), None]], format="csc")
        assert full.shape == (k + 1, k + 1)
        return spla.splu(full, permc_spec="MMD_AT_PLUS_A")

    def _null(self, inner: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        lu = self._bordered_lu(inner)
        rhs = np.zeros(self.per.n_equations + 1)
        rhs[-1] = 1.0
        wg = lu.solve(rhs)
        vg = lu.solve(rhs, trans="T")
        return float(wg[-1]), wg[:-1], vg[:-1]

    def start(self, u_periodic: np.ndarray, b: float) -> np.ndarray:
        """U from a point (X, T, a) of an orbit branch near a fold, at b."""
        self.per.mark(u_periodic)
        self._start = (np.array(u_periodic, dtype=float), float(b))
        u = np.concatenate([u_periodic, [b]])
        self._renew(u)
        return u

    def reset(self) -> None:
        """Back to the mesh, references and borders of the last :meth:`start`."""
        self.per.reset()
        self.start(*self._start)

    def layout(self) -> dict[str, slice]:
        inner = self.per.layout()
        nx = inner["state"].stop
        return {"state": inner["state"], "period": inner["period"],
                "orbit": slice(0, nx + 2), "a": slice(nx + 1, nx + 2),
                "parameters": slice(nx + 1, nx + 3)}

    def _renew(self, u: np.ndarray) -> None:
        _, w, v = self._null(self._set_b(u))
        self.gamma = w / np.linalg.norm(w)
        self.beta = v / np.linalg.norm(v)

    # ------------------------------------------------------------------ Problem protocol
    def residual(self, u: np.ndarray) -> np.ndarray:
        inner = self._set_b(u)
        g, _, _ = self._null(inner)
        return np.concatenate([self.per.residual(inner), [g]])

    def jacobian(self, u: np.ndarray) -> sps.csr_matrix:
        inner = self._set_b(u)
        _, w, v = self._null(inner)
        grad, d_b = self.per.fold_gradient(inner, w, v, self.f_xx, self.f_xp, extra=self.ib)
        top = sps.hstack([self.per.jacobian(inner),
                          sps.csr_matrix(self.per.param_column(inner, self.ib)[:, None])])
        row = sps.csr_matrix(-np.concatenate([grad, [d_b]])[None, :])
        return sps.vstack([top, row], format="csr")

    def weights(self) -> np.ndarray:
        return np.concatenate([self.per.weights(), [1.0]])

    def accept(self, u: np.ndarray, tangent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        inner = self._set_b(u)
        inner, t_inner = self.per.accept(inner, tangent[:-1])
        u = np.concatenate([inner, [u[-1]]])
        self._renew(u)
        return u, np.concatenate([t_inner, [tangent[-1]]])
