"""The contract between a discretised problem and the continuation core.

A problem is a map F: R^(N+1) → R^N whose zero set near a regular point is a curve.  The
unknown vector ``u`` ends with the continued parameter μ: ``u[-1]``.  Equilibria use
u = (x, μ); periodic orbits u = (mesh values, T, μ).  The core never looks inside ``u``;
everyone else reads it through the problem's :meth:`~Problem.layout` (named slices), never
by raw index.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sps


@runtime_checkable
class Problem(Protocol):
    """What the continuation core needs from a discretised problem."""

    def residual(self, u: np.ndarray) -> np.ndarray:
        """F(u), shape (N,)."""
        ...

    def jacobian(self, u: np.ndarray) -> np.ndarray | sps.spmatrix:
        """∂F/∂u, shape (N, N+1): dense for small problems, sparse (CSR/CSC) for large ones."""
        ...

    def weights(self) -> np.ndarray:
        """Positive diagonal weights w (N+1,) of the inner product ⟨a, b⟩ = Σ w a b used for
        arclength, tangents and step sizes (e.g. quadrature weights of an orbit's values, so
        that the step is measured in the L2 norm of the orbit)."""
        ...

    def accept(self, u: np.ndarray, tangent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Called on every accepted point; returns (u, tangent), possibly re-expressed (for
        instance on an adapted mesh), after updating any internal reference (phase condition).
        """
        ...

    def reset(self) -> None:
        """Return to the state of the last ``start`` (mesh, normalisation, references), so
        that a second direction starts where the first did."""
        ...

    def layout(self) -> dict[str, slice]:
        """Named parts of ``u``: at least ``"parameters"`` (the free parameters, the
        continued one last); e.g. ``"state"``, ``"period"``, ``"eigenvector_re"``."""
        ...


def named_part(problem: Problem, u: np.ndarray, name: str) -> np.ndarray:
    """The named part of ``u`` (a view), by the problem's layout."""
    return u[problem.layout()[name]]
