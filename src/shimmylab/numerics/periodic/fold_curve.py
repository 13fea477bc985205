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

The bordered matrices are assembled as CSR arrays from the collocation Jacobian's (a column
replaced or appended, a row appended); one factorisation per iterate gives both null
vectors (w by the plain solve, v by the transposed one) and serves the residual and the
Jacobian.  (SuperLU of the transpose, which is the same arrays read as CSC, would save the
conversion but factorises about four times slower here, 5 ms against 1.3 ms, with the dense
rows and columns.)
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
        self._memo: tuple[tuple[bytes, bytes, bytes],
                          tuple[float, np.ndarray, np.ndarray]] | None = None

    def _set_b(self, u: np.ndarray) -> np.ndarray:
        self.per.p[self.ib] = u[-1]
        return u[:-1]

    def _bordered_lu(self, inner: np.ndarray) -> spla.SuperLU:
        """SuperLU of [A β; γᵀ 0] (A: the collocation Jacobian without the column of a,
        which β takes the place of)."""
        jac = self.per.jacobian(inner)
        k = jac.shape[0]
        data, indices, indptr = _replace_last_column(jac, self.beta)
        data, indices, indptr = _append_row(data, indices, indptr,
                                            np.append(self.gamma, 0.0))
        full = sps.csr_matrix((data, indices, indptr), shape=(k + 1, k + 1)).tocsc()
        try:
            return spla.splu(full, permc_spec="MMD_AT_PLUS_A")
        except RuntimeError as err:  # exactly singular
            raise np.linalg.LinAlgError(str(err)) from err

    def _null(self, inner: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """(g, w, v) at ``inner`` (remembered for the last one: the residual and the
        Jacobian of an iterate ask for the same)."""
        key = (inner.tobytes(), self.per.p.tobytes(), self.per.mesh.tobytes())
        if self._memo is not None and self._memo[0] == key:
            return self._memo[1]
        lu = self._bordered_lu(inner)
        rhs = np.zeros(self.per.n_equations + 1)
        rhs[-1] = 1.0
        wg = lu.solve(rhs)
        vg = lu.solve(rhs, trans="T")
        found = (float(wg[-1]), wg[:-1], vg[:-1])
        self._memo = (key, found)
        return found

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
        self._memo = None  # (the borders changed)

    # ------------------------------------------------------------------ Problem protocol
    def residual(self, u: np.ndarray) -> np.ndarray:
        inner = self._set_b(u)
        g, _, _ = self._null(inner)
        return np.concatenate([self.per.residual(inner), [g]])

    def jacobian(self, u: np.ndarray) -> sps.csr_matrix:
        inner = self._set_b(u)
        _, w, v = self._null(inner)
        grad, d_b = self.per.fold_gradient(inner, w, v, self.f_xx, self.f_xp, extra=self.ib)
        jac = self.per.jacobian(inner)
        k, cols = jac.shape
        data, indices, indptr = _append_column(jac, self.per.param_column(inner, self.ib))
        data, indices, indptr = _append_row(data, indices, indptr,
                                            -np.concatenate([grad, [d_b]]))
        return sps.csr_matrix((data, indices, indptr), shape=(k + 1, cols + 1))

    def weights(self) -> np.ndarray:
        return np.concatenate([self.per.weights(), [1.0]])

    def accept(self, u: np.ndarray, tangent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        inner = self._set_b(u)
        inner, t_inner = self.per.accept(inner, tangent[:-1])
        u = np.concatenate([inner, [u[-1]]])
        self._renew(u)
        return u, np.concatenate([t_inner, [tangent[-1]]])


CsrArrays = tuple[np.ndarray, np.ndarray, np.ndarray]


def _append_column(a: sps.csr_matrix, column: np.ndarray) -> CsrArrays:
    """CSR arrays of [a column] (``column`` dense: one stored entry in every row)."""
    return _with_column(a.data, a.indices, a.indptr, a.shape[1], column)


def _replace_last_column(a: sps.csr_matrix, column: np.ndarray) -> CsrArrays:
    """CSR arrays of ``a`` with its last column replaced by the dense ``column``."""
    last = a.shape[1] - 1
    keep = a.indices != last
    rows = np.repeat(np.arange(a.shape[0]), np.diff(a.indptr))
    counts = np.bincount(rows[keep], minlength=a.shape[0])
    indptr = np.concatenate([[0], np.cumsum(counts)])
    return _with_column(a.data[keep], a.indices[keep], indptr, last, column)


def _with_column(data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, at: int,
                 column: np.ndarray) -> CsrArrays:
    """CSR arrays with ``column`` appended as column ``at`` (after the other entries of
    each row, whose column indices are all smaller)."""
    rows = indptr.size - 1
    counts = np.diff(indptr)
    new_ptr = indptr + np.arange(rows + 1)
    pos = np.arange(data.size) + np.repeat(np.arange(rows), counts)
    out_data = np.empty(data.size + rows)
    out_idx = np.empty(data.size + rows, dtype=np.int32)
    out_data[pos], out_idx[pos] = data, indices
    out_data[new_ptr[1:] - 1], out_idx[new_ptr[1:] - 1] = column, at
    return out_data, out_idx, new_ptr.astype(np.int32)


def _append_row(data: np.ndarray, indices: np.ndarray, indptr: np.ndarray,
                row: np.ndarray) -> CsrArrays:
    """CSR arrays with the dense ``row`` appended (all its entries stored)."""
    return (np.concatenate([data, row]),
            np.concatenate([indices, np.arange(row.size, dtype=np.int32)]),
            np.append(indptr, indptr[-1] + row.size).astype(np.int32))
