"""Mode names that follow their eigenvalues along a path or over a grid of parameter points.

Where the two oscillatory modes are so strongly coupled that their energy shares are nearly
equal, a name follows its mode: the eigenpairs of neighbouring points are matched and each
tracked branch is named once, where the shares are unambiguous (:func:`tracked_modes`);
exceptional points, round which two eigenvalues exchange, are joined by documented cuts.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.stability.modes import (
    Modes,
    assemble_modes,
    local_groups,
    rest_jacobian,
    upper_slots,
)
from shimmylab.numerics.eig import eig as batched_eig

if TYPE_CHECKING:
    from shimmylab.model.base import Model


CUT_PENALTY = 1e3
"""Cost of placing a naming cut across a grid edge at whose ends the oscillatory modes are
not all growing or all decaying, against at most about 1 per edge elsewhere: a cut there
would exchange a growing and a decaying mode's names and so make or break a zero level of a
named growth rate.  Cuts go where the modes have one stability wherever they can, so that
each Hopf curve keeps one name on the map."""


def slot_bases(v: np.ndarray, slots: np.ndarray, valid: np.ndarray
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


def match_slots(rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Match the slots of point A (its dual ``rows``, :func:`slot_bases`) to those of point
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
    return match_slots(rows[tuple(a)], cols[tuple(b)])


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
    slots, valid = upper_slots(w)
    nf, nv, k = slots.shape
    local, clear, margin = local_groups(share, groups, slots, valid)
    cols, rows = slot_bases(v, slots, valid)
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
    modes = assemble_modes(model, w, share, slots, valid, slot_group)
    return modes, ModeTracking(cut_v, cut_f, tuple(residues), clear, disagreements,
                               unresolved)


def tracked_modes(model: Model, p: np.ndarray, x: np.ndarray | None = None
                  ) -> tuple[Modes, ModeTracking]:
    """Eigenmodes along a path (``p`` of shape ``(N, n_params)``) or over a grid
    (``(F, N, n_params)``), named so that a name follows its eigenvalue.

    Neighbouring points' eigenpairs are matched (:func:`match_slots`; along the path, and along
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
