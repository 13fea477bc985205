"""Curves of Hopf points in two parameters, by the standard extended system.

Unknowns u = (x, v_r, v_i, ω, μ₁, μ₂) (the continued "parameter" of the core is μ₂, the
other free parameter μ₁ sits just before it), equations

    f(x, p) = 0,   J v_r + ω v_i = 0,   J v_i − ω v_r = 0,   ⟨c, v_r⟩ = 1,   ⟨c, v_i⟩ = 0,

i.e. J (v_r + i v_i) = iω (v_r + i v_i) with a normalisation; 3n + 2 equations in 3n + 3
unknowns (Kuznetsov, Elements of Applied Bifurcation Theory, Sect. 10.2.2).  The Jacobian
uses the model's exact second derivatives ∂²f/∂x² and ∂²f/∂x∂p.  After each accepted point
the normalisation vector c is set to the current v_r / |v_r|², which keeps the system well
conditioned along the whole curve.

:func:`compiled_system` builds the residual, the Jacobian and the bordered LU of the system
as numba kernels from a model's own (a few µs per call instead of tens); the problem uses
them when given (``system=``), its numpy route otherwise.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from types import ModuleType

import numpy as np

from shimmylab._cache import fill_template, load_generated

Vectorised = Callable[[np.ndarray, np.ndarray], np.ndarray]
Solver = Callable[[np.ndarray], np.ndarray]

_TEMPLATE = "_hopf_template.py"
_KERNELS = {"_f": "rhs_k", "_f_x": "jac_k", "_f_p": "jac_p_k", "_f_xx": "d2_k",
            "_f_xxx": "d3_k", "_f_xp": "jac_xp_k"}


@functools.cache
def compiled_system(kernel_module: str) -> ModuleType:
    """The compiled Hopf system (:mod:`._hopf_template`) for the scalar kernels of the
    loaded module ``kernel_module`` (e.g. ``CompiledModel.kernel_module``); cached on disk."""
    names = ", ".join(f"{k} as {a}" for a, k in _KERNELS.items())
    return load_generated("hopf_system", fill_template(
        "shimmylab.numerics.continuation", _TEMPLATE, "kernels",
        f"from {kernel_module} import {names}\n"))


class HopfCurveProblem:
    """The extended Hopf system for the continuation core (dense).

    Parameters
    ----------
    f, f_x, f_p, f_xx, f_xp
        Vector field and derivatives: (n,), (n, n), (n, m), (n, n, n), (n, n, m).
    p
        Parameter vector; ``p[indices[0]]`` and ``p[indices[1]]`` are replaced by μ₁, μ₂.
    indices
        Indices of the two free parameters.
    n
        Number of states.
    scales
        Size of one display unit of μ₁ and μ₂ (their weights in the arclength are
        1/scale²; μ₂'s is applied by the core's ``mu_scale``, so only μ₁'s is used here).
    system
        The same functions compiled (:func:`compiled_system` of the model's kernels): then
        the residual, the Jacobian and the bordered solver of the core are its kernels.
    """

    def __init__(self, f: Vectorised, f_x: Vectorised, f_p: Vectorised, f_xx: Vectorised,
                 f_xp: Vectorised, p: np.ndarray, indices: tuple[int, int], n: int,
                 scales: tuple[float, float] = (1.0, 1.0), *,
                 system: ModuleType | None = None) -> None:
        self.f, self.f_x, self.f_p, self.f_xx, self.f_xp = f, f_x, f_p, f_xx, f_xp
        self.system = system
        self.p = np.asarray(p, dtype=float).copy()
        self.indices = indices
        self.n = n
        self.c = np.zeros(n)
        self._start_c = self.c.copy()
        w = np.ones(3 * n + 3)
        w[n:3 * n] = 1e-2 / n  # the eigenvector moves without meaning for the step
        w[3 * n] = 1e-2  # ω
        w[3 * n + 1] = 1.0 / scales[0] ** 2
        self._w = w

    # ------------------------------------------------------------------ layout
    def split(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float,
                                            float, float]:
        n = self.n
        return (u[:n], u[n:2 * n], u[2 * n:3 * n], float(u[3 * n]), float(u[3 * n + 1]),
                float(u[3 * n + 2]))

    def params(self, mu1: float, mu2: float) -> np.ndarray:
        p = self.p.copy()
        p[self.indices[0]], p[self.indices[1]] = mu1, mu2
        return p

    def start(self, x: np.ndarray, omega: float, q: np.ndarray, mu1: float,
              mu2: float) -> np.ndarray:
        """u at a Hopf point with eigenvector ``q`` (J q = iω q, any scaling)."""
        q = np.asarray(q, dtype=complex)
        a, b = q.real, q.imag
        phi = 0.5 * np.arctan2(-2 * a @ b, a @ a - b @ b)  # makes Re q ⟂ Im q
        q = q * np.exp(1j * phi)
        if np.linalg.norm(q.real) < np.linalg.norm(q.imag):
            q = q * 1j
        self.c = q.real / (q.real @ q.real)
        self._start_c = self.c.copy()
        return np.concatenate([x, q.real, q.imag, [omega, mu1, mu2]])

    def reset(self) -> None:
        """The normalisation of the last :meth:`start`."""
        self.c = self._start_c.copy()

    def layout(self) -> dict[str, slice]:
        n = self.n
        return {"state": slice(0, n), "eigenvector_re": slice(n, 2 * n),
                "eigenvector_im": slice(2 * n, 3 * n), "omega": slice(3 * n, 3 * n + 1),
                "parameters": slice(3 * n + 1, 3 * n + 3)}

    # ------------------------------------------------------------------ Problem protocol
    def residual(self, u: np.ndarray) -> np.ndarray:
        if self.system is not None:
            out = np.empty(3 * self.n + 2)
            self.system.residual(u, self.p, *self.indices, self.c, out)
            return out
        x, vr, vi, om, m1, m2 = self.split(u)
        p = self.params(m1, m2)
        j = self.f_x(x, p)
        return np.concatenate([self.f(x, p), j @ vr + om * vi, j @ vi - om * vr,
                               [self.c @ vr - 1.0, self.c @ vi]])

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        n = self.n
        if self.system is not None:
            out = np.empty((3 * n + 2, 3 * n + 3))
            self.system.jacobian(u, self.p, *self.indices, self.c, out)
            return out
        x, vr, vi, om, m1, m2 = self.split(u)
        p = self.params(m1, m2)
        j = self.f_x(x, p)
        h = self.f_xx(x, p)  # h[i, j, k] = ∂²f_i/∂x_j∂x_k
        fxp = self.f_xp(x, p)  # [i, j, k] = ∂²f_i/∂x_j∂p_k
        fp = self.f_p(x, p)
        i1, i2 = self.indices
        eye = np.eye(n)
        out = np.zeros((3 * n + 2, 3 * n + 3))
        out[:n, :n] = j
        out[:n, 3 * n + 1], out[:n, 3 * n + 2] = fp[:, i1], fp[:, i2]
        r = slice(n, 2 * n)
        out[r, :n] = np.einsum("ijk,k->ij", h, vr)
        out[r, n:2 * n] = j
        out[r, 2 * n:3 * n] = om * eye
        out[r, 3 * n] = vi
        out[r, 3 * n + 1], out[r, 3 * n + 2] = fxp[:, :, i1] @ vr, fxp[:, :, i2] @ vr
        r = slice(2 * n, 3 * n)
        out[r, :n] = np.einsum("ijk,k->ij", h, vi)
        out[r, n:2 * n] = -om * eye
        out[r, 2 * n:3 * n] = j
        out[r, 3 * n] = -vr
        out[r, 3 * n + 1], out[r, 3 * n + 2] = fxp[:, :, i1] @ vi, fxp[:, :, i2] @ vi
        out[3 * n, n:2 * n] = self.c
        out[3 * n + 1, 2 * n:3 * n] = self.c
        return out

    def bordered_solver(self, u: np.ndarray, row: np.ndarray) -> Solver:
        """A solver of [∂F/∂u; rowᵀ] x = b (the core's ``bordered``): one compiled LU
        with the :attr:`system`, else :func:`~.core.factorize` of :meth:`jacobian`."""
        if self.system is None:
            from shimmylab.numerics.continuation.core import factorize

            return factorize(self.jacobian(u), row)
        size = 3 * self.n + 3
        a = np.empty((size, size))
        piv = np.empty(size, dtype=np.int64)
        if not self.system.bordered(u, self.p, *self.indices, self.c, row, a, piv):
            raise np.linalg.LinAlgError("singular bordered matrix")
        lu_solve = self.system.lu_solve

        def solve(b: np.ndarray) -> np.ndarray:
            x = np.empty(size)
            lu_solve(a, piv, b, x)
            return x

        return solve

    def weights(self) -> np.ndarray:
        return self._w.copy()

    def accept(self, u: np.ndarray, tangent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        _, vr, _, _, _, _ = self.split(u)
        self.c = vr / (vr @ vr)
        return u, tangent


def remaining_tests(eigenvalues: np.ndarray, omega: float) -> dict[str, float]:
    """Test functions of codimension-two points from the eigenvalues at a Hopf point:
    ``hh`` Π_{i<j}(λ_i + λ_j) over the eigenvalues other than ±iω (a second imaginary pair:
    double Hopf, or a real pair ±λ: discarded later), ``zh`` the product of the others (a
    zero eigenvalue: zero-Hopf), ``bt`` ω itself (→ 0 at a Bogdanov–Takens point)."""
    lam = [complex(z) for z in eigenvalues]  # (Python numbers: a few µs for small n)
    for z in (1j * omega, -1j * omega):
        gaps = [abs(a - z) for a in lam]
        lam.pop(gaps.index(min(gaps)))
    hh = zh = 1.0 + 0j
    for i, a in enumerate(lam):
        zh *= a
        for b in lam[i + 1:]:
            hh *= a + b
    return {"hh": hh.real if len(lam) > 1 else 1.0, "zh": zh.real if lam else 1.0,
            "bt": float(omega)}
