"""Branch switching at a simple branch point of F(u) = 0.

At a branch point the Jacobian F_u (N × (N+1)) has a two-dimensional null space that
contains the tangents of both branches.  The direction off the current branch is taken as
the null vector orthogonal (in the weighted inner product) to the current tangent; a
pseudo-arclength corrector started a small step along it converges to the other branch
(Keller 1977; Doedel, Keller & Kernévez 1991, Sect. 4).  For a pitchfork the branches are
orthogonal and this is exact; for a transcritical point it is a good predictor.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps


def other_direction(jac: np.ndarray | sps.spmatrix, tangent: np.ndarray,
                    weights: np.ndarray | None = None) -> np.ndarray:
    """Unit direction of the other branch at a branch point (weighted norm).

    Parameters
    ----------
    jac
        F_u at the branch point, shape (N, N+1) (dense; sparse is densified — meant for the
        small systems of equilibria).
    tangent
        Tangent of the branch being followed, shape (N+1,).
    weights
        Diagonal weights of the inner product; default ones.
    """
    a = sps.csr_matrix(jac).toarray() if sps.issparse(jac) else np.asarray(jac, dtype=float)
    w = np.ones(a.shape[1]) if weights is None else np.asarray(weights, dtype=float)
    sw = np.sqrt(w)
    # null space in the weighted coordinates y = sqrt(w) u
    _, _, vt = np.linalg.svd(a / sw[None, :])
    null = vt[-2:].T  # two smallest right singular vectors, (N+1, 2)
    t = sw * tangent
    t /= np.linalg.norm(t)
    candidates = null - t[:, None] * (t @ null)[None, :]
    k = int(np.argmax(np.linalg.norm(candidates, axis=0)))
    d = candidates[:, k] / np.linalg.norm(candidates[:, k])
    return d / sw
