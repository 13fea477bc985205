"""Lagrange bases on equally spaced nodes and their values at Gauss–Legendre points.

On one mesh interval, mapped to the local coordinate s ∈ [0, 1], a collocation polynomial of
degree m = ``ncol`` is represented by its values at the m + 1 equally spaced nodes s_i = i/m
(the representation used by AUTO, Doedel et al.).  The collocation equations are imposed at
the m Gauss–Legendre points z_k of the interval; for a smooth solution this gives an error
O(h^(m+1)) uniformly and O(h^(2m)) at the mesh points (superconvergence; de Boor & Swartz
1973, Ascher, Mattheij & Russell 1995, ch. 5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CollocationTables", "collocation_tables", "lagrange_basis", "lagrange_values"]


def lagrange_basis(s: np.ndarray, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values and first derivatives of the Lagrange basis of ``nodes`` (at least two) at ``s``.

    Returns two arrays of shape ``s.shape + (len(nodes),)``: ℓ_i(s) and ℓ_i'(s).  Uses the
    product form (no division by s − s_l), so it is exact at the nodes themselves.
    """
    s = np.asarray(s, dtype=float)
    nodes = np.asarray(nodes, dtype=float)
    q = nodes.size
    values = np.empty(s.shape + (q,))
    derivs = np.zeros(s.shape + (q,))
    for i in range(q):
        others = [r for r in range(q) if r != i]
        denom = np.prod([nodes[i] - nodes[r] for r in others])
        values[..., i] = np.prod([s - nodes[r] for r in others], axis=0) / denom
        for skip in others:
            term = np.ones(s.shape)
            for r in others:
                if r != skip:
                    term = term * (s - nodes[r])
            derivs[..., i] += term / denom
    return values, derivs


def lagrange_values(s: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Values ℓ_i(s) of the Lagrange basis only, shape ``s.shape + (len(nodes),)``
    (vectorised product form, exact at the nodes)."""
    s = np.asarray(s, dtype=float)
    nodes = np.asarray(nodes, dtype=float)
    q = nodes.size
    diff = s[..., None] - nodes  # (..., q)
    factors = np.broadcast_to(diff[..., None, :], s.shape + (q, q)).copy()
    eye = np.eye(q, dtype=bool)
    factors[..., eye] = 1.0
    denom = np.where(eye, 1.0, nodes[:, None] - nodes[None, :]).prod(axis=1)
    return factors.prod(axis=-1) / denom


@dataclass(frozen=True)
class CollocationTables:
    """Precomputed tables of one collocation degree (all on the local interval [0, 1]).

    Attributes
    ----------
    ncol
        Degree m of the polynomial on each interval = number of collocation points.
    nodes
        (m+1,) equally spaced representation nodes i/m.
    gauss
        (m,) Gauss–Legendre points.
    gauss_weights
        (m,) Gauss–Legendre weights (they sum to 1).
    values
        (m, m+1): ℓ_i(z_k), the basis at the Gauss points.
    derivatives
        (m, m+1): dℓ_i/ds (z_k), derivatives with respect to the local coordinate s.
    """

    ncol: int
    nodes: np.ndarray
    gauss: np.ndarray
    gauss_weights: np.ndarray
    values: np.ndarray
    derivatives: np.ndarray


def collocation_tables(ncol: int) -> CollocationTables:
    """The tables for degree ``ncol`` (Gauss points from ``numpy.polynomial.legendre``)."""
    g, w = np.polynomial.legendre.leggauss(ncol)
    gauss = 0.5 * (g + 1.0)
    weights = 0.5 * w
    nodes = np.arange(ncol + 1) / ncol
    values, derivs = lagrange_basis(gauss, nodes)
    for arr in (nodes, gauss, weights, values, derivs):
        arr.setflags(write=False)
    return CollocationTables(ncol, nodes, gauss, weights, values, derivs)
