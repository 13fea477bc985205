"""Periodic orbits of x' = f(x, p) by orthogonal collocation (the method of AUTO).

Discretisation (Doedel, Keller & Kernévez 1991, "Numerical analysis and control of
bifurcation problems (II)", Int. J. Bifurcation and Chaos 1; the AUTO manual; Ascher,
Mattheij & Russell 1995, ch. 5):

* Time is rescaled by the unknown period T to τ ∈ [0, 1], so x'(τ) = T f(x(τ), p).
* A mesh 0 = τ_0 < … < τ_ntst = 1, h_j = τ_(j+1) − τ_j.  On interval j the orbit is a
  polynomial of degree m = ``ncol`` given by its values at m + 1 equally spaced nodes; the end
  nodes are shared by neighbouring intervals, so there are ntst·m + 1 node values (the first
  and the last both stand for τ = 0 ≡ 1 and are tied by the periodicity equations).
* The unknown vector is ``u = (X.ravel(), T, μ)`` with X of shape (ntst·m + 1, n) in node
  order (node j·m + i is local node i of interval j), i.e. ``u[node*n + a]`` is component a
  at that node; μ = u[-1] replaces ``p[param_index]``.
* Equations, in this order (N = ntst·m·n + n + 1 of them):

  - collocation at the m Gauss–Legendre points z_k of every interval, written in the local
    coordinate s = (τ − τ_j)/h_j:  Σ_i ℓ_i'(z_k) X_(j,i) − h_j T f(x(z_k), p) = 0,
    rows ``(j*m + k)*n + a``;
  - periodicity x(0) − x(1) = 0 (n rows);
  - the integral phase condition ∫₀¹ ⟨x(τ) − x_ref(τ), x_ref'(τ)⟩ dτ / ‖x_ref'‖ = 0 against
    the reference orbit (the last accepted point), evaluated exactly by the Gauss rule
    (the integrand is a polynomial of degree 2m − 1 on each interval).

Mesh adaptation follows AUTO: the m-th derivative of the piecewise polynomial is constant on
each interval; its jumps between neighbouring intervals estimate the (m+1)-th derivative, and
the new mesh equidistributes ∫ |x^(m+1)|^(1/(m+1)) dτ (the local error per interval is
∝ h^(m+1) |x^(m+1)|; Russell & Christiansen 1978, Doedel et al. 1991).  Because the vector
fields of interest have a kink (a continuous f whose Jacobian jumps on a switching surface),
the indicator is large at the crossings and the mesh concentrates there; three safeguards keep
it from degenerating: the indicator is smoothed over neighbouring intervals, it is floored at
a fraction of its mean (so no interval grows beyond a few times 1/ntst), and the new mesh is
blended with the uniform one so that every interval is at least ``MIN_INTERVAL_FRACTION/ntst``
long.

Floquet multipliers come from the linearised collocation equations at fixed T and μ
(condensation; Doedel et al. 1991): on each interval the m·n collocation equations are solved
for the m non-initial node values in terms of the initial one, giving an n×n transfer matrix
Φ_j.  Rather than multiplying all Φ_j (which loses the small multipliers and, when some are
large, the accuracy of the others), consecutive intervals are multiplied in at most
``FLOQUET_BLOCKS`` groups and the multipliers are computed as the finite eigenvalues of the
cyclic pencil of the groups with the QZ algorithm (the idea of Fairgrieve & Jepson 1991,
"O.K. Floquet multipliers", SIAM J. Numer. Anal. 28).  On a converged smooth orbit the
trivial multiplier is 1 to the discretisation error (≪ 1e-6 on moderate meshes).

Kinks: where an interval contains a crossing of a switching surface, the linearised
equations see the jump of f_x only at the Gauss points on one side of it, so the multipliers
lose accuracy to O(h) (the trivial one can be off by 1e-2 at ntst = 40) and the orbit itself
to a low order; equidistribution shrinks those intervals but does not remove the effect.
Passing ``switching`` puts the crossings on mesh points at every adaptation, which restores
the full order; the crossings drift off the mesh points between adaptations, with an error
∝ the drift, so use a small ``adapt_every`` (1 or 2) when multipliers matter.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from types import ModuleType

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla
from scipy.interpolate import CubicSpline

from shimmylab.errors import InputError
from shimmylab.numerics.periodic.tables import collocation_tables, lagrange_values

__all__ = ["ConvergenceError", "PeriodicProblem", "compiled_collocation"]

VectorField = Callable[[np.ndarray, np.ndarray], np.ndarray]

MAX_NCOL = 7
MIN_INTERVAL_FRACTION = 0.05
"""Every adapted interval is at least this fraction of the uniform length 1/ntst."""
INDICATOR_FLOOR = 0.2
"""The adaptation density is floored at this fraction of its mean."""
FLOQUET_BLOCKS = 4
"""Largest number of interval groups in the cyclic pencil of the multipliers.  On the 380
Thota orbits of the diagrams at 150, 500 and 650 kN, 1, 2, 4, 8 and 16 groups all give the
multipliers with |μ| > 1e-3 to the same accuracy against 40 groups (at most 1.4–2.6e-8
relative, median ~1e-13); the groups guard the smaller multipliers of strongly unstable
orbits, and with 4 the QZ step is on a 4n-square pencil (a third of the cost of 8)."""
POLISH_MEMO = 16
"""Polished orbits remembered until the next acceptance (the point and the trial points of
the locator between two acceptances)."""
SPLU_ORDERING = "MMD_AT_PLUS_A"
"""Column ordering for ``scipy.sparse.linalg.splu`` of the bordered Jacobian: minimum degree
on AᵀA + A keeps the fill of the block structure with its dense phase and bordering rows
several times lower (and the factorisation correspondingly faster) than the default COLAMD."""


@functools.cache
def _kernels():  # type: ignore[no-untyped-def]
    """The compiled kernels (numba is loaded on first use, not with this module)."""
    from shimmylab.numerics.periodic import _kernels as kernels

    return kernels


_TEMPLATE = "_collocation_template.py"
_TEMPLATE_KERNELS = {"_f": "rhs_k", "_f_x": "jac_k", "_f_p": "jac_p_k", "_g": "switching_k"}
CROSSING_TOL = 1e-13
"""Crossings of the switching surfaces are refined until their bracket (or the last step)
is below this in τ."""


@functools.cache
def compiled_collocation(kernel_module: str) -> ModuleType:
    """The model-dependent collocation loops (:mod:`._collocation_template`: residual,
    Jacobian blocks, crossings) compiled with the scalar kernels of the
    loaded module ``kernel_module`` (e.g. ``CompiledModel.kernel_module``); cached on disk."""
    from shimmylab._cache import fill_template, load_generated

    names = ", ".join(f"{k} as {a}" for a, k in _TEMPLATE_KERNELS.items())
    return load_generated("collocation_system", fill_template(
        "shimmylab.numerics.periodic", _TEMPLATE, "kernels",
        f"from {kernel_module} import {names}\n"))


@functools.cache
def _dggev():  # type: ignore[no-untyped-def]
    """LAPACK's generalised eigenvalue driver for real pencils (scipy's wrapper)."""
    from scipy.linalg import lapack

    return lapack.dggev


class ConvergenceError(RuntimeError):
    """Newton's method did not converge."""


class PeriodicProblem:
    """Periodic orbits of x' = f(x, p) continued in p[param_index] (the ``Problem`` protocol).

    Parameters
    ----------
    f, f_x, f_p
        Vectorised vector field and its Jacobians: for x of shape (k, n) and p of shape (m,)
        they return arrays of shape (k, n), (k, n, n) and (k, n, len(p)).
    p
        The full parameter vector; ``p[param_index]`` is replaced by μ = u[-1].
    param_index
        Index of the continued parameter in ``p``.
    n
        Dimension of the state.
    ntst
        Number of mesh intervals (kept fixed by the adaptation; see :meth:`remesh`).
    ncol
        Degree of the polynomial on each interval = number of Gauss collocation points.
    adapt_every
        Redistribute the mesh on every ``adapt_every``-th accepted point (0: never).
    switching
        Optional ``g(x, p)`` (vectorised like ``f``, returning shape (k,) or (k, r)) whose
        zero sets are the surfaces where f_x jumps.  When given, the adaptation makes every
        crossing of the orbit with them a mesh point (the remaining intervals are
        equidistributed between the crossings), so that no interval contains a kink and the
        high order of the method — and the accuracy of the multipliers — are kept.
    state_weights
        Weight of each state component in the norm (default 1 each): a state whose values
        are large numbers in its SI unit (a moment in N m) would otherwise make every step
        of the arclength a tiny change of the others.
    system
        The same functions compiled into the collocation loops (:func:`compiled_collocation`
        of the model's kernels, with ``switching`` the model's switching functions and
        ``n_switch`` their number): then the residual, the Jacobian blocks and the
        crossings are each one compiled call.

    Notes
    -----
    ``weights()`` returns the composite trapezoid weights of the node values on their
    sub-grid (positive for every ``ncol``, unlike Newton–Cotes weights, and summing to 1
    over one period), times the state weights of the n components, so that
    Σ w X² ≈ ∫₀¹ Σ_i s_i x_i(τ)² dτ; T and μ carry weight 1.  They change when the mesh
    does: call ``weights()`` again after ``accept``.

    The phase reference is set by :meth:`accept`, :meth:`from_orbit`, :meth:`from_hopf` and
    :meth:`set_reference`; on a mesh change it is interpolated onto the new mesh.
    """

    def __init__(self, f: VectorField, f_x: VectorField, f_p: VectorField, p: np.ndarray,
                 param_index: int, n: int, ntst: int = 40, ncol: int = 4,
                 adapt_every: int = 3, switching: VectorField | None = None,
                 state_weights: np.ndarray | None = None, system: ModuleType | None = None,
                 n_switch: int = 1) -> None:
        p = np.array(p, dtype=float)
        if p.ndim != 1:
            raise InputError("p", p.shape, "a one-dimensional parameter vector")
        if not 0 <= int(param_index) < p.size:
            raise InputError("param_index", param_index, f"an index into p (0..{p.size - 1})")
        if int(n) < 1:
            raise InputError("n", n, "a positive state dimension")
        if not 1 <= int(ncol) <= MAX_NCOL:
            raise InputError("ncol", ncol, f"an integer from 1 to {MAX_NCOL}")
        if int(adapt_every) < 0:
            raise InputError("adapt_every", adapt_every, "a non-negative integer (0: never)")
        self.f, self.f_x, self.f_p = f, f_x, f_p
        self.switching = switching
        self.system = system
        self._n_switch = int(n_switch)
        self.p = p
        self.param_index = int(param_index)
        self.n = int(n)
        self.ncol = int(ncol)
        self.adapt_every = int(adapt_every)
        sw = np.ones(self.n) if state_weights is None else np.asarray(state_weights, float)
        if sw.shape != (self.n,) or not np.all(np.isfinite(sw) & (sw > 0)):
            raise InputError("state_weights", sw.shape, f"{self.n} positive finite weights")
        self._state_weights = sw
        self.tables = collocation_tables(self.ncol)
        # the basis at 4·ncol equally spaced samples of an interval (crossing brackets)
        self._sub_values = lagrange_values(np.arange(4 * self.ncol) / (4 * self.ncol),
                                           self.tables.nodes)
        self._gauss_tables = np.vstack([self.tables.values, self.tables.derivatives])
        # monomial coefficients of an interval's polynomial from its node values, and
        # 8·ncol + 1 samples of an interval (orbit maxima)
        m = self.ncol
        self._power_basis = np.linalg.inv(np.vander(self.tables.nodes, m + 1, increasing=True))
        self._sample_s = np.linspace(0.0, 1.0, 8 * m + 1)
        self.accepted = 0
        self._set_mesh(self._uniform(self._check_ntst(ntst)))
        self._ref_value = np.zeros((self.n_nodes, self.n))
        self._ref_shape = np.zeros((self.n_nodes, self.n))
        self._update_phase()
        self._mark: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._polish_memo: dict[tuple[bytes, bytes, bytes], tuple[np.ndarray, np.ndarray]] = {}

    # ------------------------------------------------------------------ sizes and layout
    @staticmethod
    def _check_ntst(ntst: int) -> int:
        from shimmylab.limits import MAX_NTST, check_count

        return check_count("ntst", ntst, 2, MAX_NTST, "mesh intervals")

    @staticmethod
    def _uniform(ntst: int) -> np.ndarray:
        return np.linspace(0.0, 1.0, ntst + 1)

    @property
    def mesh(self) -> np.ndarray:
        """The mesh τ_0 = 0 < … < τ_ntst = 1 (a copy)."""
        return self._mesh.copy()

    @property
    def n_nodes(self) -> int:
        """Number of node values per component, ntst·ncol + 1."""
        return self.ntst * self.ncol + 1

    @property
    def n_unknowns(self) -> int:
        """Length of u: (ntst·ncol + 1)·n + 2."""
        return self.n_nodes * self.n + 2

    @property
    def n_equations(self) -> int:
        """Length of F(u): n_unknowns − 1."""
        return self.n_unknowns - 1

    def node_times(self) -> np.ndarray:
        """τ of every node, shape (ntst·ncol + 1,)."""
        m = self.ncol
        tau = (self._mesh[:-1, None] + self._h[:, None] * self.tables.nodes[None, :m]).ravel()
        return np.append(tau, 1.0)

    def _set_mesh(self, mesh: np.ndarray) -> None:
        """Install a mesh and everything that depends on it (node weights, sparsity)."""
        self._mesh = np.asarray(mesh, dtype=float).copy()
        self._mesh[0], self._mesh[-1] = 0.0, 1.0
        self.ntst = self._mesh.size - 1
        self._h = np.diff(self._mesh)
        m, n, ntst = self.ncol, self.n, self.ntst
        if getattr(self, "_pattern_key", None) != (ntst, m, n):  # the pattern ignores h
            # node index of local node i of interval j
            self._int_idx = np.arange(ntst)[:, None] * m + np.arange(m + 1)[None, :]
            self._build_pattern()
            self._pattern_key = (ntst, m, n)
            # first interval of each group of the Floquet pencil (as np.array_split groups)
            groups = min(ntst, FLOQUET_BLOCKS)
            sizes = np.full(groups, ntst // groups)
            sizes[:ntst % groups] += 1
            self._group_starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        # trapezoid weights on the sub-grid (for the norm and the tangent's scale)
        self._node_weights, self._weights = _kernels().node_weights(self._h, m,
                                                                    self._state_weights)

    def _build_pattern(self) -> None:
        """COO pattern of the Jacobian (fixed per mesh) and its permutation into CSR order."""
        m, n, ntst = self.ncol, self.n, self.ntst
        nx = self.n_nodes * n
        j, k, a, i, b = np.meshgrid(np.arange(ntst), np.arange(m), np.arange(n),
                                    np.arange(m + 1), np.arange(n), indexing="ij")
        rows_c = ((j * m + k) * n + a).ravel()
        cols_c = ((j * m + i) * n + b).ravel()
        rows_tm = np.arange(ntst * m * n)
        r0 = ntst * m * n
        rows = np.concatenate([rows_c, rows_tm, rows_tm,
                               r0 + np.arange(n), r0 + np.arange(n),
                               np.full(nx, r0 + n)])
        cols = np.concatenate([cols_c, np.full(rows_tm.size, nx), np.full(rows_tm.size, nx + 1),
                               np.arange(n), (self.n_nodes - 1) * n + np.arange(n),
                               np.arange(nx)])
        order = np.lexsort((cols, rows))
        self._perm = order
        self._indices = cols[order].astype(np.int32)
        counts = np.bincount(rows, minlength=self.n_equations)
        self._indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self._periodic_data = np.concatenate([np.ones(n), -np.ones(n)])

    # ------------------------------------------------------------------ unpacking
    def _checked(self, u: np.ndarray) -> np.ndarray:
        """``u`` as a contiguous float vector of the right length."""
        if not (type(u) is np.ndarray and u.dtype == np.float64 and u.flags.c_contiguous):
            u = np.ascontiguousarray(u, dtype=float)
        if u.shape != (self.n_unknowns,):
            raise InputError("u", u.shape, f"a vector of length {self.n_unknowns} "
                             f"(ntst={self.ntst}, ncol={self.ncol}, n={self.n})")
        return u

    def _split(self, u: np.ndarray) -> tuple[np.ndarray, float, float]:
        u = self._checked(u)
        return u[:-2].reshape(self.n_nodes, self.n), float(u[-2]), float(u[-1])

    def params(self, mu: float) -> np.ndarray:
        """The full parameter vector with the continued parameter set to ``mu``."""
        p = self.p.copy()
        p[self.param_index] = mu
        return p

    def _at_gauss(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Values and local s-derivatives at all Gauss points, each (ntst, ncol, n)."""
        both = _kernels().at_gauss(np.ascontiguousarray(x), self._gauss_tables, self.ncol)
        return both[:, :self.ncol], both[:, self.ncol:]

    # ------------------------------------------------------------------ the Problem protocol
    def residual(self, u: np.ndarray) -> np.ndarray:
        """F(u), shape (N,): collocation, periodicity, phase (see the module docstring)."""
        if self.system is not None:
            tab = self.tables
            return self.system.residual(self._checked(u), self.n, self._h, self.p,
                                        self.param_index, tab.values, tab.derivatives,
                                        self._phase_c, self._phase_offset)
        x, period, mu = self._split(u)
        xc, dc = self._at_gauss(x)
        fc = np.asarray(self.f(xc.reshape(-1, self.n), self.params(mu))).reshape(xc.shape)
        coll = dc - (self._h * period)[:, None, None] * fc
        phase = self._phase_c @ x.ravel() - self._phase_offset
        return np.concatenate([coll.ravel(), x[0] - x[-1], [phase]])

    def jacobian(self, u: np.ndarray) -> sps.csr_matrix:
        """∂F/∂u, shape (N, N+1), CSR, with the ∂/∂T and ∂/∂μ columns."""
        blocks, extra = self._linear_parts(u)
        data = np.concatenate([
            blocks.ravel(), extra[..., 0].ravel(), extra[..., 1].ravel(),
            self._periodic_data,
            self._phase_c,
        ])
        return sps.csr_matrix((data[self._perm], self._indices.copy(), self._indptr.copy()),
                              shape=(self.n_equations, self.n_unknowns))

    def bordered_solver(self, u: np.ndarray, row: np.ndarray) -> Callable[[np.ndarray],
                                                                            np.ndarray]:
        """A solver of [∂F/∂u(u); rowᵀ] x = b by condensation of parameters (compiled; see
        :mod:`shimmylab.numerics.periodic._condensed`), for the continuation's corrector.
        Raises ``numpy.linalg.LinAlgError`` if the matrix is exactly singular."""
        from shimmylab.numerics.periodic._condensed import CondensedSolver

        blocks, extra = self._linear_parts(u)
        row = np.asarray(row, dtype=float)
        if row.shape != (self.n_unknowns,):
            raise InputError("row", row.shape, f"a bordering row of length {self.n_unknowns}")
        return CondensedSolver(blocks, extra, self._phase_c, row, self.n, self.ncol)

    def _linear_parts(self, u: np.ndarray,
                      columns: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The collocation rows of ∂F/∂u: blocks (ntst, m n, (m+1) n) on the node values of
        each interval, and their columns for T and μ, (ntst, m n, 2) (not computed by the
        compiled loops unless ``columns``)."""
        if self.system is not None:
            tab = self.tables
            return self.system.linear_parts(  # type: ignore[no-any-return]
                self._checked(u), self.n, self._h, self.p, self.param_index, tab.values,
                tab.derivatives, columns)
        x, period, mu = self._split(u)
        n, m = self.n, self.ncol
        xc, _ = self._at_gauss(x)
        pts = xc.reshape(-1, n)
        p = self.params(mu)
        fc = np.asarray(self.f(pts, p)).reshape(self.ntst, m, n)
        ac = np.asarray(self.f_x(pts, p)).reshape(self.ntst, m, n, n)
        fpc = np.asarray(self.f_p(pts, p))[..., self.param_index].reshape(self.ntst, m, n)
        hp = self._h * period
        blocks = _kernels().collocation_blocks(ac, hp, self.tables.values,
                                               self.tables.derivatives)
        extra = np.stack([(-self._h[:, None, None] * fc).reshape(self.ntst, m * n),
                          (-hp[:, None, None] * fpc).reshape(self.ntst, m * n)], axis=-1)
        return blocks, extra

    def weights(self) -> np.ndarray:
        """Trapezoid weights of the node values (Σ w X² ≈ ∫|x|² dτ), then 1 for T and μ."""
        return self._weights.copy()

    def accept(self, u: np.ndarray, tangent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Count the point, adapt the mesh every ``adapt_every`` points, set the reference.

        On adaptation ``u`` and ``tangent`` are interpolated onto the new mesh (same length);
        the tangent's T and μ entries are kept and it is rescaled to keep its weighted norm.
        """
        self.accepted += 1
        if self.adapt_every and self.accepted % self.adapt_every == 0:
            adopted = self._adopt_polished(u, tangent)
            if adopted is None:  # (the reference is replaced below: not moved)
                u, tangent = self._adapt(u, tangent, reference=False)
            else:
                u, tangent = adopted
        self._polish_memo = {}
        self.set_reference(u, tangent)
        return u, tangent

    def _adopt_polished(self, u: np.ndarray, tangent: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray] | None:
        """The orbit :meth:`polished` made of ``u`` (on its adapted mesh, corrected there)
        and ``tangent`` moved onto that mesh with its weighted norm kept; None if ``u`` was
        not polished on this mesh.  An accepted point is observed on its polished mesh, so
        the adaptation at acceptance would only repeat that work."""
        found = self._polish_memo.get(self._polish_key(u))
        if found is None:
            return None
        mesh, polished = found
        norm_old = float(np.sqrt(np.sum(self._weights * np.asarray(tangent) ** 2)))
        moved = self._change_mesh(mesh, tangent, reference=False)[0]
        norm_new = float(np.sqrt(np.sum(self._weights * moved ** 2)))
        if norm_new > 0:
            moved *= norm_old / norm_new
        return polished.copy(), moved

    def _polish_key(self, u: np.ndarray) -> tuple[bytes, bytes, bytes]:
        return (np.asarray(u, dtype=float).tobytes(), self._mesh.tobytes(), self.p.tobytes())

    def mark(self, u: np.ndarray) -> None:
        """Remember the mesh, the parameters and the orbit ``u`` as the state :meth:`reset`
        returns to."""
        self._mark = (self.mesh, self.p.copy(), np.array(u, dtype=float))

    def reset(self) -> None:
        """Back to the mesh, parameters and phase reference of the last :meth:`mark`
        (nothing if none was made)."""
        if self._mark is None:
            return
        mesh, p, u = self._mark
        self._set_mesh(mesh)
        self.p[:] = p
        self.set_reference(u)

    def layout(self) -> dict[str, slice]:
        nx = self.n_nodes * self.n
        return {"state": slice(0, nx), "period": slice(nx, nx + 1),
                "parameters": slice(nx + 1, nx + 2)}

    # ------------------------------------------------------------------ phase condition
    def set_reference(self, u: np.ndarray, tangent: np.ndarray | None = None) -> None:
        """Make the orbit in ``u`` the phase reference.

        If that orbit is (numerically) constant — an equilibrium, e.g. at a Hopf point — the
        shape of ``tangent`` (its node part) supplies the direction x_ref' instead.
        """
        x, _, _ = self._split(u)
        shape = x
        if tangent is not None and self._derivative_norm(x) <= 1e-12 * (1.0 + np.abs(x).max()):
            shape = np.asarray(tangent, dtype=float)[:-2].reshape(x.shape)
        self._ref_value = x.copy()
        self._ref_shape = shape.copy()
        self._update_phase()

    def _derivative_norm(self, x: np.ndarray) -> float:
        """‖x'‖ in L2(0, 1) of the piecewise polynomial with node values x."""
        return float(_kernels().derivative_norm(np.ascontiguousarray(x),
                                                self.tables.derivatives,
                                                self.tables.gauss_weights, self._h))

    def _update_phase(self) -> None:
        """Coefficients c (on the node values) and offset of the phase equation."""
        tab = self.tables
        _, dref = self._at_gauss(self._ref_shape)  # h_j x_ref'(z_k)
        # ∫ ⟨x, x_ref'⟩ = Σ_j h_j Σ_k w_k ⟨x(z_jk), dref_jk / h_j⟩: h_j cancels
        c = _kernels().phase_coefficients(np.ascontiguousarray(dref), tab.gauss_weights,
                                          tab.values)
        norm = self._derivative_norm(self._ref_shape)
        c = c.ravel() / norm if norm > 0 else c.ravel()
        self._phase_c = c
        self._phase_offset = float(c @ self._ref_value.reshape(-1))

    # ------------------------------------------------------------------ interpolation
    def evaluate(self, u: np.ndarray, tau: np.ndarray | float) -> np.ndarray:
        """The orbit at times ``tau`` (taken modulo 1), shape ``tau.shape + (n,)``."""
        x, _, _ = self._split(u)
        return self._evaluate_nodes(x, tau)

    def _evaluate_nodes(self, x: np.ndarray, tau: np.ndarray | float,
                        mesh: np.ndarray | None = None) -> np.ndarray:
        mesh = self._mesh if mesh is None else mesh
        tau = np.asarray(tau, dtype=float)
        out = _kernels().interpolate(mesh, self.tables.nodes,
                                     np.ascontiguousarray(x.reshape(-1, self.n)), tau.ravel())
        return out.reshape(tau.shape + (self.n,))

    def orbit(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
        """(τ of the nodes (nodes,), node values (nodes, n), T, μ)."""
        x, period, mu = self._split(u)
        return self.node_times(), x.copy(), period, mu

    def norm_max(self, u: np.ndarray, index: int | None = None) -> float | np.ndarray:
        """max over the orbit of |x_index(τ)| of the piecewise polynomial (to rounding);
        with ``index=None`` the maxima of all components, shape (n,).

        Each interval is sampled at 8·ncol + 1 points and the largest sample of every interval
        is refined by Newton's method on the derivative of its polynomial.
        """
        x, _, _ = self._split(u)
        if index is None:
            return self._norm_max(x, None)
        if not 0 <= int(index) < self.n:
            raise InputError("index", index, f"a state index 0..{self.n - 1}")
        return float(self._norm_max(x, int(index))[0])

    def _norm_max(self, x: np.ndarray, index: int | None) -> np.ndarray:
        """max |x_a| for the component ``index`` (or all, shape (n,))."""
        top = _kernels().orbit_maxima(np.ascontiguousarray(x), self._power_basis,
                                      self._sample_s, self.ncol)
        return top if index is None else top[index:index + 1]

    # ------------------------------------------------------------------ starting points
    def from_hopf(self, x0: np.ndarray, omega: float, q: np.ndarray, amplitude: float = 0.0,
                  mu: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Start of the orbit branch at a Hopf point.

        ``x0`` is the equilibrium, ``omega`` > 0 the angular frequency and ``q`` an
        eigenvector of f_x(x0) for iω (any scaling; if ``q`` is the eigenvector of −iω it is
        conjugated).  The tangent's node part is Re(q e^(2πiτ)) scaled to unit weighted norm
        (so ``amplitude`` is the L2(0,1) norm of the deviation from x0), its T and μ parts 0.
        Returns ``u0 = (x0 + amplitude·Re(q e^(2πiτ))/‖·‖, 2π/ω, μ)`` and the tangent; μ is
        ``p[param_index]`` unless given.  ``amplitude = 0`` gives the equilibrium orbit itself,
        which is a singular point of F: a corrector that corrects its starting point should
        be given a small positive amplitude instead.  The phase reference is set to x0 with
        the direction of the tangent's orbit; the accepted-point counter is reset.
        """
        x0 = np.asarray(x0, dtype=float)
        q = np.asarray(q, dtype=complex)
        if x0.shape != (self.n,):
            raise InputError("x0", x0.shape, f"an equilibrium of shape ({self.n},)")
        if q.shape != (self.n,) or not np.any(q != 0):
            raise InputError("q", q.shape, f"a non-zero complex eigenvector of shape ({self.n},)")
        if not (np.isfinite(omega) and omega > 0):
            raise InputError("omega", omega, "a positive angular frequency")
        mu = float(self.p[self.param_index]) if mu is None else float(mu)
        a = np.asarray(self.f_x(x0[None, :], self.params(mu)))[0]
        if (np.linalg.norm(a @ q.conj() - 1j * omega * q.conj())
                < np.linalg.norm(a @ q - 1j * omega * q)):
            q = q.conj()
        tau = self.node_times()
        shape = np.real(q[None, :] * np.exp(2j * np.pi * tau)[:, None])
        shape /= np.sqrt(np.sum(self._node_weights[:, None] * self._state_weights[None, :]
                                * shape ** 2))
        tangent = np.concatenate([shape.ravel(), [0.0, 0.0]])
        u0 = np.concatenate([(x0[None, :] + amplitude * shape).ravel(),
                             [2.0 * np.pi / omega, mu]])
        self._ref_value = np.tile(x0, (self.n_nodes, 1))
        self._ref_shape = shape
        self._update_phase()
        self.accepted = 0
        return u0, tangent

    def from_orbit(self, t: np.ndarray, x: np.ndarray, T: float, mu: float) -> np.ndarray:
        """u on the current mesh from an orbit sampled at times ``t`` (any spacing).

        ``x`` has shape (len(t), n); the samples must cover one period ``T`` starting at
        t[0] (a last sample at t[0] + T is allowed and dropped).  They are interpolated
        by a periodic cubic spline.  The orbit becomes the phase reference; the
        accepted-point counter is reset.
        """
        t = np.asarray(t, dtype=float)
        x = np.asarray(x, dtype=float)
        if t.ndim != 1 or x.shape != (t.size, self.n):
            raise InputError("x", x.shape, f"samples of shape (len(t), {self.n})")
        if not (np.isfinite(T) and T > 0):
            raise InputError("T", T, "a positive period")
        tau = np.mod((t - t[0]) / T, 1.0)
        tau[np.isclose(tau, 1.0, rtol=0.0, atol=1e-9)] = 0.0
        order = np.argsort(tau, kind="stable")
        tau, x = tau[order], x[order]
        keep = np.concatenate([[True], np.diff(tau) > 1e-9])
        tau, x = tau[keep], x[keep]
        gaps = np.diff(np.append(tau, tau[0] + 1.0))
        if tau.size < 4 or gaps.max() > 0.25:
            raise InputError("t", f"{t.size} samples", "samples covering one period densely "
                             "(at least 4, no gap above a quarter period)")
        spline = CubicSpline(np.append(tau, tau[0] + 1.0), np.vstack([x, x[:1]]),
                             bc_type="periodic")
        nodes = self.node_times()
        xn = spline(np.where(nodes < tau[0], nodes + 1.0, nodes))
        u = np.concatenate([xn.ravel(), [T, mu]])
        self.set_reference(u)
        self.accepted = 0
        return u

    # ------------------------------------------------------------------ meshes
    def _density(self, x: np.ndarray) -> np.ndarray | None:
        """AUTO's indicator |x^(m+1)|^(1/(m+1)) per interval, smoothed and floored (None if
        it vanishes, e.g. for a constant orbit)."""
        h = self._h
        # x^(m) per interval from its nodes, its jumps at the τ_j over the mean width
        # (≈ |x^(m+1)|), to the power 1/(m+1), smoothed over neighbours
        dens = _kernels().indicator(np.ascontiguousarray(x), h, self.ncol)
        total = float(np.sum(dens * h))
        if not np.isfinite(total) or total <= 0.0:
            return None
        return dens + INDICATOR_FLOOR * total

    def crossings(self, u: np.ndarray) -> np.ndarray:
        """τ in (0, 1) where the orbit crosses a zero set of ``switching`` (sorted; empty
        without ``switching``)."""
        x, _, mu = self._split(u)
        return self._crossings(x, mu)

    def _crossings(self, x: np.ndarray, mu: float) -> np.ndarray:
        """The crossings of the orbit with node values ``x`` (memoised for the last orbit,
        mesh and μ: a point is asked for them by its drift and then by its adaptation)."""
        if self.switching is None:
            return np.empty(0)
        key = (x.tobytes(), float(mu), self._mesh.tobytes(), self.p.tobytes())
        cached = getattr(self, "_crossing_memo", None)
        if cached is not None and cached[0] == key:
            return cached[1].copy()
        if self.system is not None:
            found = np.sort(self.system.crossings(
                self._checked(np.concatenate([x.ravel(), [0.0, mu]])), self.n, self._mesh,
                self.p, self.param_index, self._sub_values, self.tables.nodes,
                self._n_switch, CROSSING_TOL))
        else:
            found = self._find_crossings(x, self.params(mu))
        self._crossing_memo = (key, found)
        return found.copy()

    def _find_crossings(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Sign changes of the switching functions at 4·ncol samples per interval, each
        refined to 1e-12 in τ inside its sample bracket (which lies in one interval, so the
        orbit there is that interval's polynomial): all brackets at once by the secant
        method (scipy's vectorised ``newton``), started at the regula falsi point; a root
        that does not converge inside its bracket is found by ``brentq`` on the bracket."""
        import warnings

        from scipy.optimize import brentq, newton

        assert self.switching is not None
        switching = self.switching
        m, n = self.ncol, self.n
        xi = x[self._int_idx]  # (ntst, m+1, n)
        sub = 4 * m
        samples = np.concatenate([(self._sub_values @ xi).reshape(-1, n), x[-1:]])
        val = np.asarray(switching(samples, p), dtype=float).reshape(samples.shape[0], -1)
        idx, col = np.nonzero(np.sign(val[:-1]) * np.sign(val[1:]) < 0)
        if idx.size == 0:
            return np.empty(0)
        j = idx // sub
        start, width = self._mesh[j], self._h[j]
        lo = start + width * (idx % sub) / sub
        hi = start + width * (idx % sub + 1) / sub
        g_lo, g_hi = val[idx, col], val[idx + 1, col]
        nodes, local = self.tables.nodes, xi[j]
        rows = np.arange(idx.size)

        def g(tau: np.ndarray) -> np.ndarray:
            pts = _kernels().local_values(local, (tau - start) / width, nodes)
            return np.asarray(switching(pts, p), dtype=float).reshape(idx.size, -1)[rows, col]

        guess = lo - g_lo * (hi - lo) / (g_hi - g_lo)
        roots = np.full_like(guess, np.nan)
        if idx.size > 1:  # (scipy's newton is vectorised for more than one start)
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore", RuntimeWarning)
                try:
                    roots = np.asarray(newton(g, guess, tol=1e-13, maxiter=20), dtype=float)
                except (RuntimeError, ValueError):
                    pass
        bad = ~(np.isfinite(roots) & (roots >= lo) & (roots <= hi))
        for k in np.flatnonzero(bad).tolist():
            def one(t: float, k: int = k) -> float:
                pt = lagrange_values(np.array((t - start[k]) / width[k]), nodes) @ local[k]
                return float(np.asarray(switching(pt[None, :], p)).reshape(-1)[col[k]])

            roots[k] = brentq(one, lo[k], hi[k], xtol=1e-12, rtol=4 * np.finfo(float).eps)
        return np.sort(roots)

    def _adapted_mesh(self, x: np.ndarray, mu: float) -> np.ndarray:
        """Equidistribution of AUTO's error indicator (with the safeguards above), between
        the crossings of the switching surfaces if there are any."""
        dens = self._density(x)
        if dens is None:
            return self._mesh.copy()
        return _kernels().equidistributed_mesh(self._mesh, dens, self._crossings(x, mu),  # type: ignore[no-any-return]
                                               MIN_INTERVAL_FRACTION)

    def _change_mesh(self, mesh: np.ndarray, *vectors: np.ndarray,
                     reference: bool = True) -> list[np.ndarray]:
        """Install ``mesh``; re-express the node parts of ``vectors`` and (unless the caller
        replaces it next) the phase reference."""
        old_mesh = self._mesh
        old = [np.asarray(v, dtype=float)[:-2].reshape(self.n_nodes, self.n) for v in vectors]
        ref_value, ref_shape = self._ref_value, self._ref_shape
        self._set_mesh(mesh)
        tau = self.node_times()

        def moved(xv: np.ndarray) -> np.ndarray:
            return self._evaluate_nodes(xv, tau, old_mesh)

        out = [np.concatenate([moved(xv).ravel(), np.asarray(v, dtype=float)[-2:]])
               for xv, v in zip(old, vectors, strict=True)]
        if not reference:
            return out
        self._ref_value = moved(ref_value)
        self._ref_shape = moved(ref_shape)
        self._update_phase()
        return out

    def adapt_mesh(self, u: np.ndarray,
                   tangent: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        """Redistribute the ntst intervals for the orbit in ``u``; return u (and tangent)
        interpolated onto the new mesh.  The tangent keeps its weighted norm."""
        if tangent is None:
            x, _, mu = self._split(u)
            return self._change_mesh(self._adapted_mesh(x, mu), u)[0], None
        return self._adapt(u, tangent)

    def _adapt(self, u: np.ndarray, tangent: np.ndarray,
               reference: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`adapt_mesh` with a tangent; ``reference=False`` leaves the phase reference
        to the caller (who replaces it next)."""
        x, _, mu = self._split(u)
        mesh = self._adapted_mesh(x, mu)
        w_old = self._weights
        norm_old = float(np.sqrt(np.sum(w_old * np.asarray(tangent) ** 2)))
        u_new, t_new = self._change_mesh(mesh, u, tangent, reference=reference)
        norm_new = float(np.sqrt(np.sum(self._weights * t_new ** 2)))
        if norm_new > 0:
            t_new *= norm_old / norm_new
        return u_new, t_new

    # ------------------------------------------------------------------ second derivatives
    def param_column(self, u: np.ndarray, index: int) -> np.ndarray:
        """∂F/∂p_index, shape (N,), for any parameter index (not only the continued one)."""
        x, period, mu = self._split(u)
        xc, _ = self._at_gauss(x)
        fp = np.asarray(self.f_p(xc.reshape(-1, self.n), self.params(mu)))[..., index]
        coll = -(self._h * period)[:, None, None] * fp.reshape(xc.shape)
        return np.concatenate([coll.ravel(), np.zeros(self.n + 1)])

    def fold_gradient(self, u: np.ndarray, w: np.ndarray, v: np.ndarray,
                      f_xx: VectorField, f_xp: VectorField,
                      extra: int | None = None) -> tuple[np.ndarray, float]:
        """Gradient of s(u) = vᵀ F_u(u) ŵ, ŵ = (w, 0): w on the node values and T, v on the
        equations — the row of a fold-of-cycles defining system (its derivative with
        respect to u = (X, T, μ), and to the parameter ``extra`` if given).

        ``f_xx`` and ``f_xp`` are the vectorised ∂²f/∂x² (k, n, n, n) and ∂²f/∂x∂p
        (k, n, n, m); only the collocation rows depend on u beyond linearly.
        """
        x, period, mu = self._split(u)
        n, m, ntst = self.n, self.ncol, self.ntst
        p = self.params(mu)
        tab = self.tables
        xc, _ = self._at_gauss(x)
        pts = xc.reshape(-1, n)
        n_x = self.n_nodes * n
        wx = np.asarray(w[:n_x]).reshape(self.n_nodes, n)
        wt = float(w[n_x])
        wg = np.einsum("ki,jia->jka", tab.values, wx[self._int_idx])  # (ntst, m, n)
        vc = np.asarray(v[:ntst * m * n]).reshape(ntst, m, n)
        fx = np.asarray(self.f_x(pts, p)).reshape(ntst, m, n, n)
        hxx = np.asarray(f_xx(pts, p)).reshape(ntst, m, n, n, n)
        h = self._h
        q = (period * np.einsum("jka,jkacb,jkc->jkb", vc, hxx, wg)
             + wt * np.einsum("jka,jkab->jkb", vc, fx))
        grad_g = -h[:, None, None] * q  # with respect to x at the Gauss points
        grad_x = np.zeros((self.n_nodes, n))
        np.add.at(grad_x, self._int_idx, np.einsum("ki,jkb->jib", tab.values, grad_g))
        d_t = -float(np.einsum("j,jka,jkab,jkb->", h, vc, fx, wg))
        fxp = np.asarray(f_xp(pts, p))
        fp = np.asarray(self.f_p(pts, p))

        def d_param(k: int) -> float:
            jxp = fxp[..., k].reshape(ntst, m, n, n)
            fpk = fp[..., k].reshape(ntst, m, n)
            return -float(np.einsum("j,jka,jkac,jkc->", h * period, vc, jxp, wg)
                          + wt * np.einsum("j,jka,jka->", h, vc, fpk))

        grad = np.concatenate([grad_x.ravel(), [d_t, d_param(self.param_index)]])
        return grad, (d_param(extra) if extra is not None else 0.0)

    def drift(self, u: np.ndarray) -> float:
        """Largest distance (in τ) from a crossing of the switching surfaces to the nearest
        mesh point; 0 without switching functions or crossings."""
        cross = self.crossings(u)
        if cross.size == 0:
            return 0.0
        return float(np.max(np.min(np.abs(cross[:, None] - self._mesh[None, :]), axis=1)))

    def polished(self, u: np.ndarray, tangent: np.ndarray,
                 tol: float = 1e-9) -> tuple[PeriodicProblem, np.ndarray]:
        """A problem and solution fit for accurate measurements of the orbit in ``u``.

        Between mesh adaptations the orbit's crossings of the switching surfaces drift off
        the mesh points, and an interval holding a kink loses the method's order — the
        multipliers most of all.  If the drift exceeds ``tol``, a copy of this problem gets a
        mesh adapted to ``u`` and the orbit is corrected on it (Newton on F = 0 and the
        hyperplane through ``u`` orthogonal to ``tangent``); this problem is not changed.
        """
        if self.switching is None or self.drift(u) <= tol:
            return self, u
        import copy

        from shimmylab.numerics.continuation.core import NewtonFailure, Settings, correct

        other = copy.copy(self)
        t: np.ndarray | None = tangent
        given = u
        for _ in range(4):  # adapting moves the orbit a little: repeat until it stays
            u, t = other.adapt_mesh(u, t)
            assert t is not None
            try:
                u, _, _ = correct(other, u, t, Settings(newton_tol=1e-10, newton_max_iter=12))
            except NewtonFailure:
                return self, given  # (u is on the other mesh by now)
            if other.drift(u) <= tol:
                break
        memo = self._polish_memo
        if len(memo) >= POLISH_MEMO:
            memo.pop(next(iter(memo)))
        memo[self._polish_key(given)] = (other.mesh, u.copy())
        return other, u

    def remesh(self, u: np.ndarray, ntst: int) -> np.ndarray:
        """u on ``ntst`` intervals distributed like the current ones (the mesh as a function
        of the interval index is interpolated linearly, so doubling ntst halves every
        interval); the problem switches to the new mesh."""
        ntst = self._check_ntst(ntst)
        self._split(u)
        old = self._uniform(self.ntst)
        mesh = np.interp(self._uniform(ntst), old, self._mesh)
        return self._change_mesh(mesh, u)[0]

    # ------------------------------------------------------------------ stability
    def transfer_matrices(self, u: np.ndarray) -> np.ndarray:
        """Φ_j (ntst, n, n): x(τ_(j+1)) = Φ_j x(τ_j) for the linearised collocation equations
        at fixed T and μ (interior nodes condensed)."""
        blk, _ = self._linear_parts(u, columns=False)  # (ntst, m n, (m+1) n)
        return _kernels().transfer_matrices(blk, self.n)

    def multipliers(self, u: np.ndarray) -> np.ndarray:
        """Floquet multipliers (n,), complex, by decreasing modulus (see the module notes)."""
        phi = self.transfer_matrices(u)
        a, b = _kernels().cyclic_pencil(phi, self._group_starts)
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            raise ValueError("array must not contain infs or NaNs")  # (as scipy.linalg.eig)
        alpha_r, alpha_i, beta, _, _, _, info = _dggev()(a, b, compute_vl=0, compute_vr=0,
                                                         overwrite_a=1, overwrite_b=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"the QZ iteration failed (LAPACK dggev info={info})")
        alpha = alpha_r + 1j * alpha_i
        finite = np.argsort(-np.abs(beta) / np.hypot(np.abs(alpha), np.abs(beta)))[:self.n]
        mult = alpha[finite] / beta[finite]
        return mult[np.argsort(-np.abs(mult), kind="stable")]

    # ------------------------------------------------------------------ Newton
    def solve_fixed_parameter(self, u0: np.ndarray, tol: float = 1e-10,
                              max_iter: int = 20) -> np.ndarray:
        """Newton's method on F(u) = 0 with μ = u0[-1] fixed (phase reference unchanged).

        Stops when max|Δu| ≤ tol·(1 + max|u|); raises :class:`ConvergenceError` otherwise.
        """
        u = np.array(u0, dtype=float)
        self._split(u)
        last = sps.csr_matrix(([1.0], ([0], [self.n_unknowns - 1])), shape=(1, self.n_unknowns))
        for _ in range(max_iter):
            rhs = -np.append(self.residual(u), 0.0)
            mat = sps.vstack([self.jacobian(u), last], format="csc")
            try:
                du = spla.splu(mat, permc_spec=SPLU_ORDERING).solve(rhs)
            except RuntimeError as err:  # singular factor
                raise ConvergenceError(f"singular Newton matrix: {err}") from err
            if not np.all(np.isfinite(du)):
                raise ConvergenceError("non-finite Newton step")
            u += du
            if np.abs(du).max() <= tol * (1.0 + np.abs(u).max()):
                return u
        raise ConvergenceError(f"Newton did not converge in {max_iter} iterations")
