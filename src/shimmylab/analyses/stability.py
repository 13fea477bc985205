"""Linear stability of straight rolling (the equilibrium x*(p) of the model).

Eigenvalues of the Jacobian at the straight-rolling equilibrium x*(p), solved for at each
parameter point by the model (:meth:`~shimmylab.model.base.Model.straight_rolling`; x* = 0
for the 2009 model, a bent strut for models with longitudinal bending), batched over any
grid of parameter points.  Each oscillatory eigenmode is named by the model's group of
coordinates (its ``oscillatory_groups``, e.g. torsional, lateral) that holds
most of its energy, not by the ordering of frequencies, which cross at high Fz; and where
the two modes are so strongly coupled that their energy shares are nearly equal, a name
follows its mode: along a path or over a grid the eigenpairs of neighbouring points are
matched and each tracked branch is named once, where the shares are unambiguous
(:func:`tracked_modes`; exceptional points, round which two eigenvalues exchange, are
joined by documented cuts).  Linear Hopf points — a mode's real part crossing zero — are
found by a scan in V on a fixed logarithmic lattice with a search for pairs of crossings
between samples, refined by Brent's method and named by their Hopf curve
(:func:`hopf_mode`); double-Hopf points (two modes critical at once) by a two-dimensional
Newton solve.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.numerics.eig import eig as batched_eig

if TYPE_CHECKING:
    import xarray as xr

    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear

APERIODIC = "aperiodic"


def rest_jacobian(model: Model, p: np.ndarray) -> np.ndarray:
    """The Jacobian of ``model`` at its straight-rolling equilibrium x*(p), for parameter
    vectors ``p`` of shape ``(..., n_params)`` (result ``(..., n, n)``)."""
    p = np.asarray(p, dtype=float)
    return model.compiled().jac(model.straight_rolling(p), p)


@dataclass(frozen=True)
class Modes:
    """Eigenmodes of straight rolling at a batch of parameter points.

    Attributes
    ----------
    eigenvalues
        Complex eigenvalues, 1/s, shape ``(..., n)``, sorted so that named oscillatory modes
        come first (in the model's group order, each followed by its conjugate), then the
        remaining eigenvalues by decreasing real part.
    codes
        Integer label of each eigenvalue, an index into ``labels``; shape ``(..., n)``.
    labels
        Mode names: a group name for an oscillatory mode (the member of the conjugate pair
        with positive imaginary part), ``"<group>*"`` for its conjugate, ``"aperiodic"`` for
        real eigenvalues, ``"unnamed"`` for complex ones no group claimed.
    participation
        Group → share of that group in each eigenvector, shape ``(..., n)``.
    """

    eigenvalues: np.ndarray
    codes: np.ndarray
    labels: tuple[str, ...]
    participation: dict[str, np.ndarray]

    @property
    def names(self) -> np.ndarray:
        """Mode name of each eigenvalue (object array of the shape of ``eigenvalues``)."""
        return np.array(self.labels, dtype=object)[self.codes]

    def of(self, mode: str) -> np.ndarray:
        """The eigenvalue of the named mode at each point, NaN where there is none."""
        hit = self.codes == self.labels.index(mode)
        return np.where(hit.any(-1), np.sum(np.where(hit, self.eigenvalues, 0), -1),
                        np.nan + 0j)

    @property
    def frequency_Hz(self) -> np.ndarray:
        """Damped frequency |Im λ| / 2π, Hz."""
        return np.abs(self.eigenvalues.imag) / (2 * np.pi)

    @property
    def damping_ratio(self) -> np.ndarray:
        """ζ = −Re λ / |λ| (dimensionless; negative for growing modes)."""
        mag = np.abs(self.eigenvalues)
        return np.where(mag > 0, -self.eigenvalues.real / np.where(mag > 0, mag, 1), 0.0)

    @property
    def growth_rate(self) -> np.ndarray:
        """Re λ, 1/s (positive: the mode grows)."""
        return self.eigenvalues.real

    @property
    def max_real(self) -> np.ndarray:
        """Largest real part over all eigenvalues, 1/s."""
        return self.eigenvalues.real.max(axis=-1)

    @property
    def stable(self) -> np.ndarray:
        """True where every eigenvalue has negative real part."""
        return self.max_real < 0


SHARE_THRESHOLD = 0.7
"""A point names its oscillatory modes unambiguously when every oscillatory group has an energy
share above this in exactly one eigenvector of positive imaginary part.  Above 0.5 no
eigenvector can be claimed by two groups (the shares of one eigenvector sum to one); 0.7 asks
for a clear majority, so that e.g. the lateral mode of the Thota model at (1 m/s, 300 kN),
70 % torsional by energy, is not taken as a place to name the modes."""

CUT_PENALTY = 1e3
"""Cost of placing a naming cut across a grid edge at whose ends the oscillatory modes are
not all growing or all decaying, against at most about 1 per edge elsewhere: a cut there
would exchange a growing and a decaying mode's names and so make or break a zero level of a
named growth rate.  Cuts go where the modes have one stability wherever they can, so that
each Hopf curve keeps one name on the map."""


def _put(arr: np.ndarray, idx: np.ndarray, value: Any, where: np.ndarray) -> None:
    """arr[..., idx] = value where ``where`` (idx, where of the batch shape)."""
    old = np.take_along_axis(arr, idx[..., None], -1)[..., 0]
    np.put_along_axis(arr, idx[..., None], np.where(where, value, old)[..., None], -1)


def _upper_slots(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The eigenvalues with positive imaginary part at each point, by decreasing imaginary
    part: their indices, shape ``(..., K)`` with K the largest count (padded with 0), and a
    mask of the slots that hold one."""
    up = w.imag > 0
    k = int(up.sum(-1).max()) if w.size else 0
    order = np.argsort(np.where(up, -w.imag, np.inf), axis=-1, kind="stable")[..., :k]
    valid = np.take_along_axis(up, order, -1)
    return np.where(valid, order, 0), valid


def _local_groups(share: dict[str, np.ndarray], groups: tuple[str, ...], slots: np.ndarray,
                  valid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Naming at each point on its own, by energy share.

    Returns the group index of each slot (−1 for none): each group in turn takes the free
    slot in which its share is largest; whether the point is unambiguous (every group has a
    share above :data:`SHARE_THRESHOLD` in exactly one slot); and a margin, the smallest over
    the groups of (largest − second largest share among the slots).
    """
    shape = slots.shape
    out = np.full(shape, -1)
    taken = ~valid.copy()
    clear = np.ones(shape[:-1], dtype=bool)
    margin = np.full(shape[:-1], np.inf)
    for gi, g in enumerate(groups):
        s = np.where(valid, np.take_along_axis(share[g], slots, -1), -1.0)
        score = np.where(taken, -1.0, s)
        k = np.argmax(score, axis=-1) if shape[-1] else np.zeros(shape[:-1], dtype=int)
        if shape[-1]:
            has = np.take_along_axis(score, k[..., None], -1)[..., 0] >= 0
            _put(out, k, gi, has)
            _put(taken, k, True, has)
        clear &= (s > SHARE_THRESHOLD).sum(-1) == 1
        top = -np.sort(-s, axis=-1)
        second = top[..., 1] if shape[-1] > 1 else np.zeros(shape[:-1])
        first = top[..., 0] if shape[-1] else np.zeros(shape[:-1])
        margin = np.minimum(margin, first - np.maximum(second, 0.0))
    return out, clear, margin


def _assemble(model: Model, w: np.ndarray, share: dict[str, np.ndarray], slots: np.ndarray,
              valid: np.ndarray, slot_group: np.ndarray) -> Modes:
    """Modes from the group index of each slot: a named eigenvalue's conjugate is named
    ``<group>*``; named modes come first in group order, then the rest by decreasing real
    part."""
    groups = model.oscillatory_groups
    labels = tuple(x for g in groups for x in (g, g + "*")) + (APERIODIC, "unnamed")
    upper = w.imag > 0
    codes = np.where(w.imag == 0, 2 * len(groups), 2 * len(groups) + 1)
    taken = np.zeros(w.shape, dtype=bool)
    for gi in range(len(groups)):
        mine = valid & (slot_group == gi)
        has = mine.any(-1)
        k = np.take_along_axis(slots, np.argmax(mine, axis=-1)[..., None], -1)[..., 0] \
            if slots.shape[-1] else np.zeros(w.shape[:-1], dtype=int)
        _put(codes, k, 2 * gi, has)
        _put(taken, k, True, has)
        target = np.conj(np.take_along_axis(w, k[..., None], -1))
        dist = np.where(taken | upper, np.inf, np.abs(w - target))
        c = np.argmin(dist, axis=-1)
        has_c = has & np.isfinite(np.take_along_axis(dist, c[..., None], -1)[..., 0])
        _put(codes, c, 2 * gi + 1, has_c)
        _put(taken, c, True, has_c)
    key = np.where(taken, codes, len(labels)) + 0.5 - np.arctan(w.real) / np.pi
    order = np.argsort(key, axis=-1, kind="stable")
    return Modes(np.take_along_axis(w, order, -1), np.take_along_axis(codes, order, -1),
                 labels, {g: np.take_along_axis(s, order, -1) for g, s in share.items()})


def _order_modes(model: Model, w: np.ndarray, v: np.ndarray, p: np.ndarray) -> Modes:
    """Name eigenvalues by participation at each point on its own, in a canonical order.

    Each oscillatory group in turn takes the free eigenvalue of positive imaginary part in
    which its share of the energy is largest, and the conjugate of that eigenvalue; the
    remaining eigenvalues follow by decreasing real part.  Where two modes are strongly
    coupled the shares are close and this naming can pass from one eigenvalue to the other
    between neighbouring points: scans and maps use :func:`tracked_modes` instead.
    """
    share = model.participation(v, p)
    slots, valid = _upper_slots(w)
    local, _, _ = _local_groups(share, model.oscillatory_groups, slots, valid)
    return _assemble(model, w, share, slots, valid, local)


# --------------------------------------------------------------------------- tracking
def _slot_bases(v: np.ndarray, slots: np.ndarray, valid: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """For each slot, its unit eigenvector (columns, ``(..., n, K)``) and its dual row in the
    span of the point's slot eigenvectors (``(..., K, n)``, the rows of G⁻¹ Uᴴ with U the
    eigenvectors and G = Uᴴ U, so that row_a · v_b = δ_ab at the point); zero for empty slots
    and where the eigenvectors are linearly dependent (at an exceptional point)."""
    n, k = v.shape[-1], slots.shape[-1]
    flat = np.swapaxes(v, -1, -2).reshape(-1, n, n)  # eigenvectors as rows
    uh = np.conj(flat[np.arange(flat.shape[0])[:, None], slots.reshape(-1, k)])
    uh = uh.reshape(slots.shape + (n,))
    uh /= np.maximum(np.sqrt((uh.real ** 2 + uh.imag ** 2).sum(-1, keepdims=True)), 1e-300)
    uh *= valid[..., None]
    u = np.conj(np.swapaxes(uh, -1, -2))
    g = uh @ u + np.eye(k) * ~valid[..., None, :]  # empty slots: a unit diagonal
    if k == 2:
        det = g[..., 0, 0] * g[..., 1, 1] - g[..., 0, 1] * g[..., 1, 0]
        good = np.abs(det) > 1e-24
        inv_det = np.where(good, 1 / np.where(good, det, 1), 0)
        ginv = np.empty_like(g)
        ginv[..., 0, 0], ginv[..., 1, 1] = g[..., 1, 1] * inv_det, g[..., 0, 0] * inv_det
        ginv[..., 0, 1], ginv[..., 1, 0] = -g[..., 0, 1] * inv_det, -g[..., 1, 0] * inv_det
    else:
        flat = g.reshape(-1, k, k)
        ginv = np.zeros_like(flat)
        ok = np.abs(np.linalg.det(flat)) > 1e-24 if k else np.ones(0, dtype=bool)
        ginv[ok] = np.linalg.inv(flat[ok])
        ginv = ginv.reshape(g.shape)
    return u, ginv @ uh


def _best_permutation(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The assignment a → π(a) maximising Σ c[a, π(a)] for each matrix of ``c`` (..., K, K),
    and its quality (best − second best) / best in [0, 1]: 0 where two assignments are
    equally good, i.e. where the modes cannot be told apart."""
    k = c.shape[-1]
    if k <= 4:
        perms = np.array(list(itertools.permutations(range(k))), dtype=int).reshape(-1, k)
        scores = c[..., np.arange(k), perms].sum(-1)  # (..., n_perms)
        best = np.argmax(scores, axis=-1)
        top = np.take_along_axis(scores, best[..., None], -1)[..., 0]
        second = np.sort(scores, axis=-1)[..., -2] if perms.shape[0] > 1 else 0.0 * top
        perm = perms[best]
    else:  # many modes: Hungarian assignment edge by edge
        from scipy.optimize import linear_sum_assignment

        flat = c.reshape(-1, k, k)
        perm = np.empty((flat.shape[0], k), dtype=int)
        top = np.empty(flat.shape[0])
        second = np.empty(flat.shape[0])
        for e, m in enumerate(flat):
            _, col = linear_sum_assignment(-m)
            perm[e], top[e] = col, m[np.arange(k), col].sum()
            alt = -np.inf
            for a in range(k):  # the best assignment that differs from this one
                m2 = m.copy()
                m2[a, col[a]] = -1e300
                _, c2 = linear_sum_assignment(-m2)
                alt = max(alt, m2[np.arange(k), c2].sum())
            second[e] = alt
        perm = perm.reshape(c.shape[:-1])
        top, second = top.reshape(c.shape[:-2]), second.reshape(c.shape[:-2])
    quality = np.where(top > 0, (top - second) / np.where(top > 0, top, 1.0), 0.0)
    return perm, np.clip(quality, 0.0, 1.0)


def _match(rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Match the slots of point A (its dual ``rows``, :func:`_slot_bases`) to those of point
    B (its unit eigenvectors ``cols``): c_ab = |row_a(A) · v_b(B)| is the coefficient of A's
    eigenvector a when B's eigenvector b is expanded (by least squares) in A's eigenvectors
    (1 for the same eigenvector).  The expansion, rather than the plain overlap |v_a^H v_b|,
    tells apart modes whose eigenvectors are nearly parallel: at 540 kN the two oscillatory
    eigenvectors of the Thota model overlap by 0.999."""
    return _best_permutation(np.abs(rows @ cols))


@dataclass(frozen=True)
class ModeTracking:
    """How the names of :func:`tracked_modes` were found on a path or grid.

    Attributes
    ----------
    cut_inner, cut_outer
        Grid edges across which names pass between eigenvalues: ``cut_inner[i, j]`` between
        points (i, j) and (i, j+1) (along V on a stability map), ``cut_outer[i, j]`` between
        (i, j) and (i+1, j) (along Fz).
    residues
        Grid cells (i, j) around which the tracked eigenvalues do not return to themselves:
        cells holding an exceptional point (two eigenvalues coalesce) or where tracking
        failed between neighbours.
    seeds
        Points where the naming by energy share is unambiguous.
    disagreements
        Unambiguous points whose share naming differs from the tracked name of the branch.
    unresolved
        Points where a name could not be tracked from an unambiguous point (a branch no
        seed reaches, named by elimination among the names its neighbours do not hold, or
        by mean energy share) or where two branches claimed one name.
    """

    cut_inner: np.ndarray
    cut_outer: np.ndarray
    residues: tuple[tuple[int, int], ...]
    seeds: np.ndarray
    disagreements: int
    unresolved: np.ndarray


def _edge_permutations(rows: np.ndarray, cols: np.ndarray, axis: int
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Matching of every point to its next neighbour along grid axis 0 or 1."""
    a = [slice(None)] * 2
    b = [slice(None)] * 2
    a[axis], b[axis] = slice(None, -1), slice(1, None)
    return _match(rows[tuple(a)], cols[tuple(b)])


def _compose(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(q ∘ p)(a) = q[p[a]] along the last axis."""
    return np.take_along_axis(q, p, -1)


def _inverse(p: np.ndarray) -> np.ndarray:
    return np.argsort(p, axis=-1)


def _pairing(d: np.ndarray, border: np.ndarray) -> list[tuple[int, int]]:
    """Pairs (r, s) of residues, or (r, −1) for a residue joined to the border, of least
    total cost, given the costs ``d`` between residues and ``border`` to the border: exact
    (dynamic programming over subsets) up to 16 residues, nearest pairs first beyond."""
    n = len(border)
    if n > 16:
        cand = sorted([(float(border[r]), r, -1) for r in range(n)]
                      + [(float(d[r, q]), r, q) for r in range(n) for q in range(r + 1, n)])
        used: set[int] = set()
        out = []
        for c, r, q in cand:
            if r in used or q in used or not np.isfinite(c):
                continue
            used |= {r, q} - {-1}
            out.append((r, q))
        return out
    best: dict[int, tuple[float, list[tuple[int, int]]]] = {0: (0.0, [])}

    def solve(mask: int) -> tuple[float, list[tuple[int, int]]]:
        if mask in best:
            return best[mask]
        r = (mask & -mask).bit_length() - 1  # the first residue left
        rest = mask & ~(1 << r)
        c, pairs = solve(rest)
        top = (c + float(border[r]), [*pairs, (r, -1)])
        for q in range(r + 1, n):
            if rest >> q & 1:
                c, pairs = solve(rest & ~(1 << q))
                if c + d[r, q] < top[0]:
                    top = (c + float(d[r, q]), [*pairs, (r, q)])
        best[mask] = top
        return top

    return solve((1 << n) - 1)[1]


def _cuts(perm_v: np.ndarray, perm_f: np.ndarray, cost_v: np.ndarray, cost_f: np.ndarray,
          valid: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int]]]:
    """Residue cells and the cuts that join them.

    A cell is a residue if the matchings around it, composed, are not the identity (the
    monodromy of the eigenvalues round an exceptional point).  Residues are joined in pairs,
    or to the grid's border, by the cheapest paths through the cells (Dijkstra on the dual
    graph, the cost of crossing an edge ``cost_*``), the pairs chosen to make the total cost
    least (:func:`_pairing`); the grid edges the paths cross are the cuts.  Names are then
    propagated only across the other edges, where the monodromy is trivial.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    nf, nv = perm_v.shape[0], perm_f.shape[1]
    cut_v = np.zeros(cost_v.shape, dtype=bool)
    cut_f = np.zeros(cost_f.shape, dtype=bool)
    if nf < 2 or nv < 2:
        return cut_v, cut_f, []
    # around cell (i, j): (i,j) → (i,j+1) → (i+1,j+1) → (i+1,j) → (i,j)
    loop = _compose(perm_v[:-1], perm_f[:, 1:])
    loop = _compose(loop, _inverse(perm_v[1:]))
    loop = _compose(loop, _inverse(perm_f[:, :-1]))
    res = np.argwhere(((loop != np.arange(loop.shape[-1])) & valid[:-1, :-1]).any(-1))
    residues = [(int(i), int(j)) for i, j in res]
    if not residues:
        return cut_v, cut_f, []
    cells = (nf - 1) * (nv - 1)

    def cell(i: Any, j: Any) -> Any:
        return i * (nv - 1) + j

    # dual edges: each grid edge joins the two cells it separates (a border edge joins a
    # cell to a border node of its own)
    i, j = np.meshgrid(np.arange(nf), np.arange(nv - 1), indexing="ij")
    lo_v = np.where(i > 0, cell(i - 1, j), -1)
    hi_v = np.where(i < nf - 1, cell(np.minimum(i, nf - 2), j), -1)
    i2, j2 = np.meshgrid(np.arange(nf - 1), np.arange(nv), indexing="ij")
    lo_f = np.where(j2 > 0, cell(i2, j2 - 1), -1)
    hi_f = np.where(j2 < nv - 1, cell(i2, np.minimum(j2, nv - 2)), -1)
    a = np.concatenate([lo_v.ravel(), lo_f.ravel()])
    b = np.concatenate([hi_v.ravel(), hi_f.ravel()])
    cost = np.concatenate([cost_v.ravel(), cost_f.ravel()])
    border = (a < 0) | (b < 0)
    n_border = int(border.sum())
    border_nodes = cells + np.arange(n_border)
    a[border & (a < 0)] = border_nodes[(a < 0)[border]]
    b[border & (b < 0)] = border_nodes[(b < 0)[border]]
    n_nodes = cells + n_border
    graph = coo_matrix((cost, (a, b)), shape=(n_nodes, n_nodes)).tocsr()
    keys = np.minimum(a, b).astype(np.int64) * n_nodes + np.maximum(a, b)
    by_key = np.argsort(keys)
    nodes = np.array([cell(i0, j0) for i0, j0 in residues])
    dist, pred = dijkstra(graph, directed=False, indices=nodes, return_predecessors=True)
    to_border = border_nodes[np.argmin(dist[:, border_nodes], axis=1)]
    n_v = cost_v.size
    for r, s in _pairing(dist[:, nodes], dist[np.arange(len(nodes)), to_border]):
        path = [int(to_border[r]) if s < 0 else int(nodes[s])]
        while path[-1] != nodes[r]:
            path.append(int(pred[r, path[-1]]))
        x, y = np.array(path[:-1]), np.array(path[1:])
        step = np.minimum(x, y).astype(np.int64) * n_nodes + np.maximum(x, y)
        e = by_key[np.searchsorted(keys, step, sorter=by_key)]  # the grid edges crossed
        cut_v.ravel()[e[e < n_v]] = True
        cut_f.ravel()[e[e >= n_v] - n_v] = True
    return cut_v, cut_f, residues


def _track(model: Model, w: np.ndarray, v: np.ndarray, p: np.ndarray
           ) -> tuple[Modes, ModeTracking]:
    """Tracked naming on a grid of shape (F, N) (a path is a grid with F = 1)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    groups = model.oscillatory_groups
    share = model.participation(v, p)
    slots, valid = _upper_slots(w)
    nf, nv, k = slots.shape
    local, clear, margin = _local_groups(share, groups, slots, valid)
    cols, rows = _slot_bases(v, slots, valid)
    lam = np.take_along_axis(w, slots, -1)
    perm_v, q_v = _edge_permutations(rows, cols, 1)
    perm_f, q_f = _edge_permutations(rows, cols, 0)

    def mixed(axis: int) -> np.ndarray:
        """Edges at whose ends the tracked real parts are not all of one sign: a cut there
        would swap a growing and a decaying mode, making or breaking a zero level of a named
        growth rate (a Hopf curve)."""
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        hi = np.where(valid, lam.real, -np.inf)
        lo = np.where(valid, lam.real, np.inf)
        return ((np.maximum(hi[tuple(a)], hi[tuple(b)]).max(-1) > 0)
                & (np.minimum(lo[tuple(a)], lo[tuple(b)]).min(-1) < 0))

    cost_v = 0.02 + q_v + CUT_PENALTY * mixed(1)
    cost_f = 0.02 + q_f + CUT_PENALTY * mixed(0)
    cut_v, cut_f, residues = _cuts(perm_v, perm_f, cost_v, cost_f, valid)

    # branches: connected components of (point, slot) joined by matchings across uncut edges
    node = np.arange(nf * nv * k).reshape(nf, nv, k)
    src, dst = [], []
    for perm, cut, axis in ((perm_v, cut_v, 1), (perm_f, cut_f, 0)):
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        other = np.take_along_axis(node[tuple(b)], perm, -1)
        ok = (valid[tuple(a)] & np.take_along_axis(valid[tuple(b)], perm, -1)
              & ~cut[..., None])
        src.append(node[tuple(a)][ok])
        dst.append(other[ok])
    s, d = np.concatenate(src), np.concatenate(dst)
    n_nodes = nf * nv * k
    graph = coo_matrix((np.ones(s.size), (s, d)), shape=(n_nodes, n_nodes))
    _, comp = connected_components(graph, directed=False)
    comp = comp.reshape(nf, nv, k)

    # each branch takes the name of its most clearly named seed point
    seed_slot = valid & clear[..., None] & (local >= 0)
    c_s, g_s = comp[seed_slot], local[seed_slot]
    m_s = np.broadcast_to(margin[..., None], slots.shape)[seed_slot]
    n_comp = int(comp.max()) + 1 if comp.size else 0
    name = np.full(n_comp, -1)
    best = np.full(n_comp, -np.inf)
    order = np.lexsort((m_s, c_s))  # by branch, then margin: the last of each branch wins
    name[c_s[order]] = g_s[order]
    best[c_s[order]] = m_s[order]
    slot_group = np.where(valid, name[comp], -1)
    disagreements = int(np.sum(name[c_s] != g_s))
    unresolved = np.zeros((nf, nv), dtype=bool)
    strength = np.where(valid, best[comp], -np.inf)
    for gi in range(len(groups)):  # one slot per name and point: the best seeded branch
        mine = slot_group == gi
        dup = mine.sum(-1) > 1
        if dup.any():
            keep = np.argmax(np.where(mine, strength, -np.inf), axis=-1)
            drop = mine & dup[..., None] & (np.arange(k) != keep[..., None])
            slot_group[drop] = -1
            unresolved |= dup
    # branches no seed reaches: the name, of those the branches beside them do not hold,
    # in which they have the largest mean energy share (by elimination for two modes)
    lost = np.nonzero((valid & (name[comp] < 0)).ravel())[0]  # their (point, slot) nodes
    if len(groups) and lost.size:
        shares = np.stack([np.take_along_axis(share[g], slots, -1) for g in groups],
                          -1).reshape(-1, len(groups))
        flat_group = slot_group.reshape(-1)
        order = lost[np.argsort(comp.ravel()[lost], kind="stable")]
        starts = np.nonzero(np.diff(np.concatenate([[-1], comp.ravel()[order]])))[0]
        for here in np.split(order, starts[1:]):
            points = np.unique(here // k)
            near = flat_group.reshape(-1, k)[points]
            mean = shares[here].mean(0)
            mean[np.unique(near[near >= 0])] = -np.inf
            if np.isfinite(mean).any():
                flat_group[here] = int(np.argmax(mean))
            unresolved.ravel()[points] = True
        slot_group = flat_group.reshape(slot_group.shape)
    modes = _assemble(model, w, share, slots, valid, slot_group)
    return modes, ModeTracking(cut_v, cut_f, tuple(residues), clear, disagreements,
                               unresolved)


def tracked_modes(model: Model, p: np.ndarray, x: np.ndarray | None = None
                  ) -> tuple[Modes, ModeTracking]:
    """Eigenmodes along a path (``p`` of shape ``(N, n_params)``) or over a grid
    (``(F, N, n_params)``), named so that a name follows its eigenvalue.

    Neighbouring points' eigenpairs are matched (:func:`_match`; along the path, and along
    both axes of a grid).  On a grid, the cells around which the matched eigenvalues do not
    return to themselves — exceptional points, where two eigenvalues coalesce and the naming
    is multivalued around a loop — are joined by cuts where the modes are least
    distinguishable (low matching quality), kept off Hopf curves (:data:`CUT_PENALTY`); names
    pass between eigenvalues only across the cuts.  Each tracked branch is named once, by
    energy share at its point of clearest naming among the unambiguous points
    (:data:`SHARE_THRESHOLD`); a branch that reaches no such point is named by elimination
    (flagged in :attr:`ModeTracking.unresolved`).
    """
    p = np.asarray(p, dtype=float)
    if p.ndim not in (2, 3):
        from shimmylab.errors import InputError

        raise InputError("p", f"shape {p.shape}", "a path (N, n_params) or a grid "
                         "(F, N, n_params)")
    grid = p if p.ndim == 3 else p[None]
    jac = rest_jacobian(model, grid) if x is None else model.compiled().jac(x, grid)
    w, v = batched_eig(jac)
    m, info = _track(model, w, v, grid)
    if p.ndim == 2:
        m = Modes(m.eigenvalues[0], m.codes[0], m.labels,
                  {g: s[0] for g, s in m.participation.items()})
        info = ModeTracking(info.cut_inner[0], info.cut_outer, (), info.seeds[0],
                            info.disagreements, info.unresolved[0])
    return m, info


def modes(model: Model, p: np.ndarray, x: np.ndarray | None = None) -> Modes:
    """Eigenmodes at the equilibrium ``x`` (default straight rolling, x*(p)).

    Parameters
    ----------
    model
        The model.
    p
        Parameter vectors, shape ``(..., n_params)`` (see :meth:`Model.param_vector`).
    x
        Equilibrium state, shape ``(n,)`` or ``(..., n)``; default straight rolling
        (:meth:`~shimmylab.model.base.Model.straight_rolling`).
    """
    p = np.asarray(p, dtype=float)
    jac = rest_jacobian(model, p) if x is None else model.compiled().jac(x, p)
    w, v = batched_eig(jac)
    return _order_modes(model, w, v, p)


def mode_eigenvalue(model: Model, p: np.ndarray, mode: str) -> np.ndarray:
    """The eigenvalue (Im > 0) of the named oscillatory mode, NaN where it has none."""
    return modes(model, p).of(mode)


# --------------------------------------------------------------------------- maps
def stability_map(model: Model, gear: Gear, V: np.ndarray, Fz: np.ndarray) -> xr.Dataset:
    """Linear stability of straight rolling over a (V, Fz) grid.

    Mode names follow the modes across the grid (:func:`tracked_modes`): where the two
    oscillatory modes are strongly coupled their energy shares are nearly equal, but the
    matched eigenpairs of neighbouring points keep their names.  Around an exceptional point
    (two eigenvalues coalesce) the naming is multivalued: going round it exchanges the two
    eigenvalues.  Such points come in pairs (two inside the Ht isola of the Thota model, at
    about (7.3 m/s, 542 kN) and (30 m/s, 494 kN)); a cut joins each pair along the edges
    where the two modes are least distinguishable, kept off the Hopf curves, and names pass
    between the eigenvalues only across it.  There a named mode's growth rate and frequency
    jump (between values of one sign: no zero level of a growth rate is made or broken).

    Parameters
    ----------
    V
        Forward velocities, m/s, 1-D.
    Fz
        Vertical forces, N, 1-D.

    Returns
    -------
    xarray.Dataset
        Dimensions ``(Fz, V)``; variables ``max_real`` (1/s), ``stable``, ``n_unstable``,
        ``naming_cut`` (points next to a cut) and, for each oscillatory mode,
        ``<mode>_real`` (1/s), ``<mode>_frequency`` (Hz), ``<mode>_damping_ratio``.
        Attributes ``exceptional_points`` (JSON list of ``{"V_m_s", "Fz_N",
        "eigenvalue_real_1_s", "eigenvalue_imag_rad_s"}``, located by Newton's method on
        the discriminant), ``naming_residues`` (cells the tracked names do not go round
        consistently, each holding an exceptional point or a failed match between
        neighbours), ``naming_unresolved_points`` and ``naming_disagreements`` (see
        :class:`ModeTracking`).
    """
    import xarray as xr

    from shimmylab._json import dumps
    from shimmylab.limits import MAX_MAP_POINTS, check_grid
    from shimmylab.model.params import check_forces, check_speeds

    V = check_speeds(V)
    Fz = check_forces(Fz)
    if V.ndim != 1 or Fz.ndim != 1:
        raise InputError("V, Fz", (V.shape, Fz.shape), "one-dimensional arrays")
    check_grid({"V": V.size, "Fz": Fz.size}, MAX_MAP_POINTS, "about 15 s and 1.6 GB")
    # names are tracked between neighbours: on the grid sorted along both axes
    sv, sf = np.argsort(V, kind="stable"), np.argsort(Fz, kind="stable")
    m, info = _map_modes(model, gear, V[sv], Fz[sf])
    cut = np.zeros(m.max_real.shape, dtype=bool)
    cut[:, :-1] |= info.cut_inner
    cut[:, 1:] |= info.cut_inner
    cut[:-1, :] |= info.cut_outer
    cut[1:, :] |= info.cut_outer
    eps = [e for e in (_exceptional_point(model, gear, V[sv], Fz[sf], i, j)
                       for i, j in info.residues) if e is not None]
    back = np.ix_(np.argsort(sf), np.argsort(sv))
    m = Modes(m.eigenvalues[back], m.codes[back], m.labels,
              {g: x[back] for g, x in m.participation.items()})
    cut, unresolved = cut[back], info.unresolved[back]
    coords = {"Fz": ("Fz", Fz, {"units": "N", "long_name": "vertical force"}),
              "V": ("V", V, {"units": "m/s", "long_name": "forward velocity"})}
    data = {
        "max_real": (("Fz", "V"), m.max_real, {"units": "1/s",
                                                "long_name": "largest real part"}),
        "stable": (("Fz", "V"), m.stable, {"long_name": "straight rolling stable"}),
        "n_unstable": (("Fz", "V"), (m.eigenvalues.real > 0).sum(-1),
                       {"long_name": "eigenvalues with positive real part"}),
    }
    for g in model.oscillatory_groups:
        lam = m.of(g)
        data[f"{g}_real"] = (("Fz", "V"), lam.real, {"units": "1/s",
                                                    "long_name": f"{g} mode growth rate"})
        data[f"{g}_frequency"] = (("Fz", "V"), np.abs(lam.imag) / (2 * np.pi),
                                  {"units": "Hz", "long_name": f"{g} mode frequency"})
        zeta = -lam.real / np.abs(lam)
        data[f"{g}_damping_ratio"] = (("Fz", "V"), zeta,
                                      {"units": "1", "long_name": f"{g} mode damping ratio"})
    data["naming_cut"] = (("Fz", "V"), cut, {
        "long_name": "mode names pass between eigenvalues next to this point (a cut between "
                     "exceptional points)"})
    attrs = {"model": model.name, "gear": gear.name, "exceptional_points": dumps(eps, indent=None),
             "naming_residues": len(info.residues),
             "naming_unresolved_points": int(unresolved.sum()),
             "naming_disagreements": info.disagreements}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _map_modes(model: Model, gear: Gear, V: np.ndarray, Fz: np.ndarray
               ) -> tuple[Modes, ModeTracking]:
    """:func:`tracked_modes` on the (Fz, V) grid.  If some branch reaches no point of
    unambiguous naming (a window wholly in the strongly coupled region, e.g. above 450 kN
    for the Thota model), the grid is extended below its least force by up to 60 rows to
    Fz = 0, where the tyre forces that couple the modes vanish, and the names are tracked
    from there."""
    m, info = tracked_modes(model, model.param_vector(gear, V[None, :], Fz[:, None]))
    if not info.unresolved.any() or Fz.size < 2 or Fz[0] <= 0:  # (Fz sorted)
        return m, info
    step = max(float(np.max(np.diff(Fz))), float(Fz[0]) / 60, 1e-300)
    below = np.linspace(0.0, Fz[0], int(np.ceil(Fz[0] / step)) + 1)[:-1]
    grid = np.concatenate([below, Fz])
    m2, info2 = tracked_modes(model, model.param_vector(gear, V[None, :], grid[:, None]))
    k = below.size
    if info2.unresolved[k:].sum() >= info.unresolved.sum():
        return m, info
    crop = Modes(m2.eigenvalues[k:], m2.codes[k:], m2.labels,
                 {g: s[k:] for g, s in m2.participation.items()})
    residues = tuple((i - k, j) for i, j in info2.residues if i >= k and i - k < Fz.size - 1)
    return crop, ModeTracking(info2.cut_inner[k:], info2.cut_outer[k:], residues,
                              info2.seeds[k:], info2.disagreements, info2.unresolved[k:])


def _exceptional_point(model: Model, gear: Gear, V: np.ndarray, Fz: np.ndarray, i: int,
                       j: int) -> dict[str, float] | None:
    """The exceptional point in grid cell (i, j), if there is one: the root of the
    discriminant (λ_a − λ_b)² of the two closest eigenvalues of positive imaginary part, by
    Newton's method (finite-difference Jacobian) from the cell's centre, accepted within 1.5
    cells of it."""
    v0, f0 = (V[j] + V[j + 1]) / 2, (Fz[i] + Fz[i + 1]) / 2
    dv, df = V[j + 1] - V[j], Fz[i + 1] - Fz[i]

    def pair(z: np.ndarray) -> tuple[complex, complex]:
        w = np.linalg.eigvals(rest_jacobian(model, model.param_vector(
            gear, v0 + z[0] * dv, f0 + z[1] * df)))
        u = w[w.imag > 0]
        if u.size < 2:
            return complex(np.nan), complex(np.nan)
        d = np.abs(u[:, None] - u[None, :]) + np.diag(np.full(u.size, np.inf))
        a, b = np.unravel_index(int(np.argmin(d)), d.shape)
        return complex(u[a]), complex(u[b])

    def residual(z: np.ndarray) -> np.ndarray:
        la, lb = pair(z)
        d = (la - lb) ** 2 / max(abs(la), 1e-300) ** 2
        return np.array([d.real, d.imag])

    z = np.zeros(2)
    for _ in range(30):
        r = residual(z)
        h = 1e-7
        jac = np.column_stack([(residual(z + h * e) - r) / h for e in np.eye(2)])
        if not (np.all(np.isfinite(jac)) and np.all(np.isfinite(r))):
            return None
        try:
            step = np.linalg.solve(jac, -r)
        except np.linalg.LinAlgError:
            return None
        z = z + step
        if np.max(np.abs(z)) > 3 or np.max(np.abs(step)) < 1e-12:
            break
    la, lb = pair(z)
    if not (np.max(np.abs(z)) <= 1.5 and abs(la - lb) <= 1e-5 * abs(la)):
        return None
    return {"V_m_s": float(v0 + z[0] * dv), "Fz_N": float(f0 + z[1] * df),
            "eigenvalue_real_1_s": float((la.real + lb.real) / 2),
            "eigenvalue_imag_rad_s": float((la.imag + lb.imag) / 2)}


# --------------------------------------------------------------------------- Hopf points
@dataclass(frozen=True)
class LinearHopf:
    """A linear Hopf point of straight rolling: a mode's real part is zero.

    Attributes
    ----------
    V, Fz
        Operating point, m/s and N.
    omega
        Angular frequency Im λ, rad/s.
    mode
        Name of the critical mode: the name of the Hopf curve through the point
        (:func:`hopf_mode`).
    crossing
        ``+1`` if the mode becomes unstable as the continued parameter increases, ``−1`` if
        it becomes stable.
    mode_certain
        False if no point of the Hopf curve with an unambiguous naming was reached, so that
        ``mode`` is only the energy-share name at this point.
    """

    V: float
    Fz: float
    omega: float
    mode: str
    crossing: int
    mode_certain: bool = True

    @property
    def frequency_Hz(self) -> float:
        return self.omega / (2 * np.pi)

    def as_dict(self) -> dict[str, float | str | int | bool]:
        return {"V_m_s": self.V, "Fz_N": self.Fz, "frequency_Hz": self.frequency_Hz,
                "omega_rad_s": self.omega, "mode": self.mode, "crossing": self.crossing,
                "mode_certain": self.mode_certain}


def _precise_eigenvalue(model: Model, p: np.ndarray, mode: str) -> complex:
    """The named mode's eigenvalue at one point, by LAPACK, named at that point alone."""
    w, v = np.linalg.eig(rest_jacobian(model, p))
    return complex(_order_modes(model, w, v, p).of(mode))


def _point_name(model: Model, w: np.ndarray, v: np.ndarray, p: np.ndarray, k: int
                ) -> tuple[str | None, str]:
    """Naming of eigenvalue ``k`` of (w, v) at one point by energy share: the group if the
    point is unambiguous (:data:`SHARE_THRESHOLD`, else None), and the group that the naming
    of :func:`_order_modes` gives it."""
    up = np.nonzero(w.imag > 0)[0]
    if k not in up:
        return None, "unnamed"
    share = model.participation(v[:, up][None], p[None])
    groups = model.oscillatory_groups
    s = np.array([share[g][0] for g in groups])  # (groups, slots)
    mine = int(np.nonzero(up == k)[0][0])
    clear = bool(np.all((s > SHARE_THRESHOLD).sum(-1) == 1))
    unambiguous = groups[int(np.argmax(s[:, mine]))] if clear and s[:, mine].max() > \
        SHARE_THRESHOLD else None
    free = np.ones(up.size, dtype=bool)
    local = "unnamed"
    for gi, g in enumerate(groups):
        if not free.any():
            break
        j = int(np.argmax(np.where(free, s[gi], -1.0)))
        free[j] = False
        if j == mine:
            local = g
            break
    return unambiguous, local


class _Follower:
    """One oscillatory eigenvalue of straight rolling followed from point to point by LAPACK:
    at each new point the eigenvalue of positive imaginary part whose eigenvector has the
    largest coefficient along the reference eigenvector when expanded in the reference
    point's eigenvectors (as :func:`_match`)."""

    def __init__(self, model: Model, p: np.ndarray, target: complex) -> None:
        self.model = model
        w, v = self.eig(np.asarray(p, dtype=float)[None])
        up = np.nonzero(w[0].imag > 0)[0]
        if not up.size:
            raise ValueError("no oscillatory eigenvalue to follow")
        self.set_reference(w[0], v[0], int(up[np.argmin(np.abs(w[0, up] - target))]))

    def eig(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """LAPACK at a stack of points (NaN where the Jacobian is not finite)."""
        jac = rest_jacobian(self.model, p)
        n = self.model.n_states
        w = np.full(p.shape[:-1] + (n,), np.nan + 0j)
        v = np.zeros(p.shape[:-1] + (n, n), dtype=complex)
        ok = np.all(np.isfinite(jac), axis=(-1, -2))
        if ok.any():
            w[ok], v[ok] = np.linalg.eig(jac[ok])
        return w, v

    def set_reference(self, w: np.ndarray, v: np.ndarray, k: int) -> None:
        """Follow eigenvalue ``k`` of (w, v) from here on."""
        up = np.nonzero(w.imag > 0)[0]
        u = v[:, up] / np.linalg.norm(v[:, up], axis=0)
        uh = np.conj(u.T)
        try:
            rows = np.linalg.solve(uh @ u, uh)  # dual rows in the span of the eigenvectors
        except np.linalg.LinAlgError:
            rows = uh
        self.row = rows[int(np.nonzero(up == k)[0][0])]
        self.lam, self.k, self.w, self.v = complex(w[k]), k, w, v

    def at(self, p: np.ndarray) -> tuple[complex, float, tuple[Any, ...]]:
        """The followed eigenvalue at ``p``, the match quality (0 when it cannot be told
        from another eigenvalue) and the arguments of :meth:`set_reference` to move there."""
        w, v = self.eig(p[None])
        return self._pick(w[0], v[0])

    def at_many(self, p: np.ndarray) -> np.ndarray:
        """The followed eigenvalue at each of a stack of points."""
        w, v = self.eig(p)
        return np.array([self._pick(wi, vi)[0] for wi, vi in zip(w, v, strict=True)])

    def _pick(self, w: np.ndarray, v: np.ndarray) -> tuple[complex, float, tuple[Any, ...]]:
        up = np.nonzero(w.imag > 0)[0]
        if not (up.size and np.all(np.isfinite(w))):
            return complex(np.nan), 0.0, ()
        c = np.abs(self.row @ v[:, up]) / np.linalg.norm(v[:, up], axis=0)
        order = np.argsort(-c)
        best = float(c[order[0]])
        second = float(c[order[1]]) if c.size > 1 else 0.0
        k = int(up[order[0]])
        return complex(w[k]), (best - second) / best if best > 0 else 0.0, (w, v, k)

    def names(self, p: np.ndarray) -> tuple[str | None, str]:
        """:func:`_point_name` of the followed eigenvalue at the reference point ``p``."""
        return _point_name(self.model, self.w, self.v, p, self.k)


def hopf_mode(model: Model, p: np.ndarray, omega: float, *, max_steps: int = 1000
              ) -> tuple[str, bool]:
    """The name of the Hopf curve of straight rolling through the Hopf point ``p`` (critical
    eigenvalue ≈ iω), in the (V, Fz) plane with the other parameters of ``p`` held.

    The critical eigenvalue is continuous along a Hopf curve, so the curve has one name: the
    energy-share name at a point of it where the naming is unambiguous
    (:data:`SHARE_THRESHOLD`).  If ``p`` is such a point, that is the name.  Otherwise the
    zero level Re λ(V, Fz) = 0 of the critical eigenvalue is followed in both directions,
    the one at the lower force first (pseudo-arclength in display units, m/s and kN, steps
    up to 50; secant corrector along the gradient to |Re λ| ≤ 1e-6 |λ|; the eigenvalue
    followed by its eigenvector, :class:`_Follower`) until such a point is reached — the
    curve the two-parameter continuation (:func:`~shimmylab.analyses.two_param.hopf_curve`)
    computes and names the same way.

    Returns
    -------
    (str, bool)
        The name and True; or, if the curve closes, leaves V > 0 and Fz > 0 or takes more
        than ``max_steps`` steps each way before a point of unambiguous naming, the
        energy-share name at ``p`` and False.
    """
    from shimmylab.analyses.one_param import mu_scale

    iv, ifz = model.param_index("V"), model.param_index("Fz")
    scale = np.array([mu_scale("V"), mu_scale("Fz")])
    p = np.asarray(p, dtype=float)
    start = _Follower(model, p, 1j * omega)
    name, local = start.names(p)
    if name is not None:
        return name, True

    def params(z: np.ndarray) -> np.ndarray:
        q = np.array(np.broadcast_to(p, np.shape(z)[:-1] + p.shape))
        q[..., iv], q[..., ifz] = z[..., 0] * scale[0], z[..., 1] * scale[1]
        return q

    z0 = np.array([p[iv], p[ifz]]) / scale

    def gradient(f: _Follower, z: np.ndarray, g0: float) -> np.ndarray:
        h = 1e-6 * np.maximum(1.0, np.abs(z))
        lam = f.at_many(params(z + np.diag(h)))
        return (lam.real - g0) / h

    class Arm:
        def __init__(self, sign: int) -> None:
            self.f = _Follower(model, p, 1j * omega)
            self.z = z0.copy()
            self.g = gradient(self.f, self.z, self.f.lam.real)
            self.t = sign * np.array([-self.g[1], self.g[0]]) / np.linalg.norm(self.g)
            self.h, self.travel, self.steps, self.done = 4.0, 0.0, 0, False

        def step(self) -> str | None:
            while self.h > 1e-6:
                z = self.z + self.h * self.t
                d = self.g / np.linalg.norm(self.g)  # correct along the last gradient:
                slope = float(np.linalg.norm(self.g))  # secant steps in the distance s
                s_prev, f_prev, s_now = np.nan, np.nan, 0.0
                state: tuple[Any, ...] = ()
                for _ in range(12):
                    lam, quality, state = self.f.at(params(z + s_now * d))
                    if not (np.isfinite(lam.real) and quality > 0.3):
                        state = ()
                        break
                    if abs(lam.real) <= 1e-6 * abs(lam):  # on the curve, for naming
                        break
                    if np.isfinite(s_prev) and s_now != s_prev and lam.real != f_prev:
                        slope = (lam.real - f_prev) / (s_now - s_prev)
                    s_prev, f_prev = s_now, lam.real
                    s_now -= lam.real / slope
                else:
                    state = ()
                z = z + s_now * d
                if not state or np.linalg.norm(z - self.z) > 1.5 * self.h:
                    self.h /= 2
                    continue
                if z[0] <= 0 or z[1] <= 0:
                    self.done = True  # left V > 0, Fz > 0
                    return None
                self.f.set_reference(*state)
                self.g = gradient(self.f, z, self.f.lam.real)
                if not (np.all(np.isfinite(self.g)) and np.any(self.g)):
                    self.done = True
                    return None
                t = np.array([-self.g[1], self.g[0]]) / np.linalg.norm(self.g)
                self.t = t if t @ self.t >= 0 else -t
                self.travel += float(np.linalg.norm(z - self.z))
                self.z, self.h = z, min(2 * self.h, 50.0)
                self.steps += 1
                if self.steps > max_steps or (self.travel > 4 * self.h
                                              and np.linalg.norm(z - z0) < self.h):
                    self.done = True  # out of steps, or round a closed curve
                return self.f.names(params(z))[0]
            self.done = True
            return None

    arms = [Arm(1), Arm(-1)]
    while not all(a.done for a in arms):
        # the arm at the lower force first: the tyre forces that couple the modes grow with
        # Fz, so the naming is clearer there
        arm = min((a for a in arms if not a.done), key=lambda a: a.z[1])
        name = arm.step()
        if name is not None:
            return name, True
    return local, False


PER_DECADE = 200
"""Samples per decade of V of the Hopf scan (:func:`linear_hopf_points`): neighbouring
samples differ by 1.2 %."""


def _scan_velocities(V_min: float, V_max: float, per_decade: int) -> np.ndarray:
    """The window's ends and the points 10^(k/per_decade) m/s between them: the same
    samples whatever the window, so a wider window only adds samples."""
    lo, hi = np.log10(V_min), np.log10(V_max)
    k = np.arange(np.ceil(lo * per_decade), np.floor(hi * per_decade) + 1)
    inner = 10.0 ** (k / per_decade)
    inner = inner[(inner > V_min * (1 + 1e-12)) & (inner < V_max * (1 - 1e-12))]
    return np.concatenate([[V_min], inner, [V_max]])


def _branches(w: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Oscillatory eigenvalues followed along a path of samples (:func:`_match` between
    neighbours): the index of each branch's eigenvalue at each sample, shape (branches, N),
    −1 where the branch has none.  A sample whose matrix is not finite ends every branch;
    new ones start after it."""
    n_pts = w.shape[0]
    finite = np.all(np.isfinite(w), axis=-1)
    slots, valid = _upper_slots(np.where(finite[:, None], w, 0))
    valid &= finite[:, None]
    k = slots.shape[-1]
    cols, rows = _slot_bases(np.where(finite[:, None, None], v, 0), slots, valid)
    perm = _match(rows[:-1], cols[1:])[0] if n_pts > 1 else np.zeros((0, k), dtype=int)
    branch: list[np.ndarray] = []
    edges = np.nonzero(np.diff(np.concatenate([[0], finite.astype(int), [0]])))[0]
    moved = np.nonzero((perm != np.arange(k)).any(-1))[0] + 1  # samples where slots move
    for start, stop in zip(edges[::2], edges[1::2], strict=True):  # runs of finite samples
        mine = np.full((k, n_pts), -1)
        cur = np.arange(k)
        marks = [start, *moved[(moved > start) & (moved < stop)].tolist(), stop]
        for a, b in zip(marks[:-1], marks[1:], strict=True):
            if a != start:
                cur = perm[a - 1][cur]
            mine[:, a:b] = np.where(valid[a:b, cur].T, slots[a:b, cur].T, -1)
        branch += list(mine)
    return np.array(branch) if branch else np.full((0, n_pts), -1)


def linear_hopf_points(model: Model, gear: Gear, Fz: float, V_min: float = 0.5,
                       V_max: float = 300.0, per_decade: int = PER_DECADE,
                       xtol: float = 1e-10) -> list[LinearHopf]:
    """Velocities where a mode of straight rolling crosses the imaginary axis at fixed Fz.

    The samples are the window's ends and the points 10^(k/``per_decade``) m/s between them,
    the same whatever the window.  Each oscillatory eigenvalue is followed from sample to
    sample by its eigenvector (:func:`_match`), so that its real part is one continuous
    function of V.  A sign change of that real part between neighbouring samples is refined
    by Brent's method to ``xtol`` m/s, the eigenvalue computed by LAPACK and followed from
    the sample.  A pair of crossings can hide between samples without a sign change; the
    real part then has an interior maximum below zero or minimum above zero among the
    samples: each such extremum is refined by bounded minimisation (Brent) between its two
    neighbouring samples, and if the refined extremum has the other sign, the two crossings
    on either side of it are located as above.  Each point is named by its Hopf curve
    (:func:`hopf_mode`).

    Guarantee: every crossing of the imaginary axis by a followed eigenvalue is found, as
    long as its real part has at most one extremum between any three consecutive samples
    (a factor 1.024 in V at the default 200 per decade).  It can still miss two or more
    pairs of crossings, or a wiggle with several extrema, squeezed between three samples;
    crossings where the following of the eigenvalues fails (next to an exceptional point,
    where two eigenvalues nearly coalesce; their real parts are equal there, so a crossing
    is missed only if the exceptional point lies on the imaginary axis); extrema whose
    sampled depth is at the level of rounding, 100 ε ‖J‖∞ (about 1e-10 1/s at 300 m/s for
    the Thota model, but above 1e17 m/s the tyre's V/σ makes it larger than the real parts
    themselves); and crossings by eigenvalues that become complex between two samples.

    Parameters
    ----------
    Fz
        Vertical force, N.
    V_min, V_max
        Velocity window, m/s (``0 < V_min < V_max``).
    per_decade
        Samples per decade of V.
    """
    from scipy.optimize import brentq, minimize_scalar

    from shimmylab.limits import check_count
    from shimmylab.model.params import OPERATING_SPECS, check_window

    V_min, V_max = check_window("V", (V_min, V_max))
    Fz = OPERATING_SPECS["Fz"].check(Fz)
    per_decade = check_count("per_decade", per_decade, 1, 10_000, "samples per decade")

    V = _scan_velocities(V_min, V_max, per_decade)
    p = model.param_vector(gear, V, Fz)
    jac = rest_jacobian(model, p)
    finite = np.all(np.isfinite(jac), axis=(-1, -2))
    n = model.n_states
    w = np.full((V.size, n), np.nan + 0j)
    v = np.zeros((V.size, n, n), dtype=complex)
    if finite.any():  # LAPACK: the polynomial route loses the small eigenvalues next to
        w[finite], v[finite] = np.linalg.eig(jac[finite])  # the tyre's −V/σ at high V
    slots = _branches(w, v)
    ok = slots >= 0
    # what rounding can do to an eigenvalue of J: 100 ε ‖J‖∞ (an extremum no deeper than
    # that may be rounding noise, e.g. above 1e17 m/s, where ‖J‖ grows with V/σ)
    noise = 100 * np.finfo(float).eps * np.where(finite, np.abs(np.where(
        finite[:, None, None], jac, 0)).sum(-1).max(-1), np.inf)
    lam = np.where(ok, w[np.arange(V.size)[None, :], np.maximum(slots, 0)], np.nan + 0j)
    found: list[tuple[float, complex, int]] = []

    iv = model.param_index("V")

    def at(x: float) -> np.ndarray:
        q = p[0].copy()
        q[iv] = x
        return q

    def follower(i: int, b: int) -> Any:
        f = _Follower(model, p[i], complex(lam[b, i]))

        def re(x: float) -> float:
            return f.at(at(x))[0].real

        return re

    for b in range(slots.shape[0]):
        r = lam[b].real
        pos = r > 0
        brackets: list[tuple[int, float, float]] = [
            (int(i), V[i], V[i + 1])
            for i in np.nonzero(ok[b, :-1] & ok[b, 1:] & (pos[:-1] != pos[1:]))[0]]
        left, right = np.diff(r)[:-1], np.diff(r)[1:]  # at the samples 1 … N−2
        mid = slice(1, -1)
        hide = (ok[b, :-2] & ok[b, mid] & ok[b, 2:] & (left * right < 0)
                & (pos[:-2] == pos[mid]) & (pos[mid] == pos[2:])
                & ((left > 0) != pos[mid])  # a maximum below zero or a minimum above
                & (np.minimum(np.abs(left), np.abs(right)) > noise[mid]))
        for j in (np.nonzero(hide)[0] + 1).tolist():
            s = 1.0 if left[j - 1] < 0 else -1.0  # +1: a minimum, −1: a maximum
            re = follower(j, b)
            opt = minimize_scalar(lambda x, s=s, re=re: s * re(np.exp(x)), method="bounded",
                                  bounds=(np.log(V[j - 1]), np.log(V[j + 1])),
                                  options={"xatol": 1e-8})
            if opt.fun < 0:  # the extremum lies on the other side of zero
                vx = float(np.exp(opt.x))
                brackets += [(j, V[j - 1], vx), (j, vx, V[j + 1])]
        for i, a, c in brackets:
            re = follower(i, b)
            fa, fc = re(a), re(c)
            if not (np.isfinite(fa) and np.isfinite(fc)) or (fa > 0) == (fc > 0):
                continue
            root = brentq(re, a, c, xtol=xtol, rtol=4 * np.finfo(float).eps)
            f = _Follower(model, p[i], complex(lam[b, i]))
            lam_root = f.at(at(root))[0]
            if not abs(lam_root.real) <= 1e-6 * abs(lam_root):
                continue  # the followed eigenvalue jumped: not a crossing
            if any(abs(root - x) <= 1e-9 * root and abs(lr - lam_root) <= 1e-6 * abs(lr)
                   for x, lr, _ in found):
                continue
            found.append((float(root), lam_root, 1 if fc > fa else -1))
    out = []
    for root, lam_root, crossing in sorted(found, key=lambda t: t[0]):
        name, certain = hopf_mode(model, at(root), abs(lam_root.imag))
        out.append(LinearHopf(root, float(Fz), abs(lam_root.imag), name, crossing, certain))
    return out


@dataclass(frozen=True)
class DoubleHopf:
    """Two modes critical at once: (V, Fz) with both real parts zero."""

    V: float
    Fz: float
    omegas: dict[str, float]

    def as_dict(self) -> dict[str, object]:
        return {"V_m_s": self.V, "Fz_N": self.Fz,
                "frequency_Hz": {k: w / (2 * np.pi) for k, w in self.omegas.items()}}


def double_hopf_points(model: Model, gear: Gear, V: np.ndarray, Fz: np.ndarray,
                       modes_pair: tuple[str, str] | None = None) -> list[DoubleHopf]:
    """Double-Hopf points of straight rolling inside a (V, Fz) window.

    The stability map on the grid (with names that follow the modes, :func:`stability_map`)
    gives the cells in which both modes' zero levels pass; from each connected patch of
    them, Re λ_a(V, Fz) = Re λ_b(V, Fz) = 0 is solved by a Newton-type method (MINPACK
    ``hybr``), each eigenvalue followed by its eigenvector from the start (:class:`_Follower`).

    A zero level is seen in a cell only if the mode's real part changes sign between the
    cell's corners: a Hopf curve that enters and leaves a cell between two corners, or a
    small closed one inside a cell, is missed.  The search is confined to the given grid
    (there is no default window to outgrow); refine the grid to resolve such curves.

    Parameters
    ----------
    V, Fz
        1-D grids, m/s and N, spanning the window to search.
    modes_pair
        The two mode names; default the model's first two oscillatory groups.
    """
    from scipy import ndimage
    from scipy.optimize import root

    a, b = modes_pair or model.oscillatory_groups[:2]
    V = np.asarray(V, dtype=float)
    Fz = np.asarray(Fz, dtype=float)
    ds = stability_map(model, gear, V, Fz)
    ra, rb = ds[f"{a}_real"].values, ds[f"{b}_real"].values

    def crossed(r: np.ndarray) -> np.ndarray:
        """Cells (i, j) in which the zero level of r passes."""
        q = np.stack([r[:-1, :-1], r[1:, :-1], r[:-1, 1:], r[1:, 1:]])
        return (np.nanmin(q, axis=0) < 0) & (np.nanmax(q, axis=0) > 0)

    # one start per connected patch of cells crossed by both zero levels
    labels, count = ndimage.label(crossed(ra) & crossed(rb), structure=np.ones((3, 3)))
    cells = []
    for i, j in ndimage.center_of_mass(np.ones_like(labels), labels, range(1, count + 1)):
        cells.append((float(np.interp(j + 0.5, np.arange(len(V)), V)),
                      float(np.interp(i + 0.5, np.arange(len(Fz)), Fz)),
                      int(round(i)), int(round(j))))
    scale = np.array([V.max() - V.min(), Fz.max() - Fz.min()])
    out: list[DoubleHopf] = []
    for v0, f0, i, j in cells:
        p0 = model.param_vector(gear, v0, f0)
        follow = {}
        for g in (a, b):  # the map's eigenvalue of each mode at the nearest grid point
            lam = ds[f"{g}_real"].values[i, j] + 2j * np.pi * ds[f"{g}_frequency"].values[i, j]
            follow[g] = _Follower(model, p0, complex(lam))

        def residual(z: np.ndarray, follow: dict[str, _Follower] = follow) -> np.ndarray:
            pp = model.param_vector(gear, *(z * scale))
            return np.array([follow[g].at(pp)[0].real for g in (a, b)])

        sol = root(residual, np.array([v0, f0]) / scale, method="hybr", tol=1e-13)
        v, fz = sol.x * scale
        if not sol.success or not (V.min() <= v <= V.max() and Fz.min() <= fz <= Fz.max()):
            continue
        if any(abs(d.V - v) < 1e-6 * scale[0] and abs(d.Fz - fz) < 1e-6 * scale[1]
               for d in out):
            continue
        p = model.param_vector(gear, v, fz)
        omegas = {g: abs(follow[g].at(p)[0].imag) for g in (a, b)}
        if abs(omegas[a] - omegas[b]) <= 1e-6 * omegas[a]:
            continue  # both followers on one eigenvalue: not two modes
        out.append(DoubleHopf(float(v), float(fz), omegas))
    return sorted(out, key=lambda d: d.V)
