"""Normal-form coefficients of Hopf points: the first Lyapunov coefficient.

At an equilibrium ``x0`` of ``dx/dt = f(x)`` whose Jacobian ``A`` has a simple pair of
eigenvalues ``±iω`` (ω > 0), the dynamics on the two-dimensional centre manifold are, in the
complex coordinate ``z`` defined by ``x = x0 + z q + conj(z q) + O(|z|^2)``,

    dz/dt = iω z + c1 z |z|^2 + O(|z|^4),

and the first Lyapunov coefficient is ``l1 = Re(c1) / ω`` (Kuznetsov's normalisation).  At a
Hopf bifurcation l1 < 0 means a stable (supercritical, "soft") birth of the limit cycle,
l1 > 0 an unstable (subcritical, "hard") one with a jump to large amplitude.

Formula
-------
Yu. A. Kuznetsov, *Elements of Applied Bifurcation Theory*, 3rd ed., Springer 2004,
eq. (3.20) for the plane and its n-dimensional form (5.39), which avoids computing the
centre manifold explicitly::

    l1 = 1/(2ω) Re[ <p, C(q, q, q̄)> − 2 <p, B(q, A⁻¹ B(q, q̄))>
                    + <p, B(q̄, (2iω I − A)⁻¹ B(q, q))> ]

with ``<a, b> = conj(a) · b``, ``A q = iω q``, ``Aᵀ p = −iω p``, ``<p, q> = 1``, and the
multilinear forms of the Taylor expansion ``f(x0 + u) = A u + B(u, u)/2 + C(u, u, u)/6 + ...``

    B(u, v)_i = Σ_jk ∂²f_i/∂x_j∂x_k u_j v_k,
    C(u, v, w)_i = Σ_jkl ∂³f_i/∂x_j∂x_k∂x_l u_j v_k w_l.

Normalisation
-------------
Only the sign of l1 is intrinsic: scaling ``q → s q`` (and ``p → p / conj(s)`` to keep
``<p, q> = 1``) multiplies l1 by ``|s|^2``.  Here ``q`` is normalised to ``<q, q> = 1`` (as in
Kuznetsov, Sect. 5.4 and the MATCONT software), with its largest component real and positive
(l1 does not depend on this phase).  For the planar normal form

    dx/dt = −ω y + a x (x² + y²),   dy/dt = ω x + a y (x² + y²)

the eigenvector is ``q = (1, −i)/√2``, hence ``z = (x + i y)/√2`` and ``c1 = 2a``, so that
``l1 = 2a/ω``.  (With the unnormalised ``q = (1, −i)``, ``<q, q> = 2``, one would get
``l1 = a/ω``; the coefficient ``a`` of Guckenheimer & Holmes, eq. (3.4.11), equals
``Re(c1)`` for ``z = x + iy``.)  With this normalisation l1 is invariant under orthogonal
changes of coordinates; under a general linear change ``x = S y`` it is multiplied by
``1/|S⁻¹ q|²`` (its sign is unchanged).  For models whose states carry different units
(rad, rad/s, m) the magnitude of l1 therefore depends on the units; compare magnitudes only
within one model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shimmylab.errors import InputError

if TYPE_CHECKING:
    from shimmylab.model.base import Model

__all__ = [
    "DEGENERATE_RTOL",
    "HopfNormalForm",
    "bilinear",
    "first_lyapunov",
    "lyapunov_at",
    "trilinear",
]

DEGENERATE_RTOL = 1e-8
"""l1 counts as zero ("degenerate") when ``|l1| <= DEGENERATE_RTOL * scale``, where ``scale``
is the sum of the magnitudes of the three terms of the formula (each divided by 2ω), i.e.
when the terms cancel to within this fraction of their size."""

Criticality = Literal["supercritical", "subcritical", "degenerate"]


@dataclass(frozen=True, eq=False)
class HopfNormalForm:
    """First Lyapunov coefficient of a Hopf point and the vectors it was computed with.

    Attributes
    ----------
    l1
        First Lyapunov coefficient (Kuznetsov's normalisation with ``<q, q> = 1``; see the
        module docstring).  Its units are 1/(state units)² — only its sign is intrinsic.
    omega
        Angular frequency of the critical pair, rad/s (> 0).
    q
        Right eigenvector, ``A q = iω q``, ``<q, q> = 1``; shape (n,), complex.
    p
        Adjoint eigenvector, ``Aᵀ p = −iω p``, ``<p, q> = 1``; shape (n,), complex.
    criticality
        ``"supercritical"`` (l1 < 0: a small stable limit cycle is born),
        ``"subcritical"`` (l1 > 0: the bifurcating cycle is unstable, the motion jumps to
        large amplitude) or ``"degenerate"`` (l1 is zero to within the rounding of its
        terms, see :data:`DEGENERATE_RTOL`: a Bautin point or a numerically undecidable case).
    """

    l1: float
    omega: float
    q: NDArray[np.complex128]
    p: NDArray[np.complex128]
    criticality: Criticality


def bilinear(d2: ArrayLike, u: ArrayLike, v: ArrayLike) -> NDArray[np.complex128]:
    """``B(u, v)_i = Σ_jk d2[i, j, k] u_j v_k`` (complex vectors allowed)."""
    out = np.einsum("ijk,j,k->i", np.asarray(d2), np.asarray(u), np.asarray(v))
    return np.asarray(out, dtype=np.complex128)


def trilinear(d3: ArrayLike, u: ArrayLike, v: ArrayLike, w: ArrayLike) -> NDArray[np.complex128]:
    """``C(u, v, w)_i = Σ_jkl d3[i, j, k, l] u_j v_k w_l`` (complex vectors allowed)."""
    out = np.einsum("ijkl,j,k,l->i", np.asarray(d3), np.asarray(u), np.asarray(v), np.asarray(w))
    return np.asarray(out, dtype=np.complex128)


def _real_array(name: str, value: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.float64]:
    arr = np.asarray(value)
    if np.iscomplexobj(arr):
        raise InputError(name, "<complex array>", "a real array")
    try:
        arr = np.asarray(arr, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(name, value, "an array of real numbers") from exc
    if arr.shape != shape:
        raise InputError(name, f"<array of shape {arr.shape}>", f"an array of shape {shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(name, "<array with NaN or inf>", "finite values")
    return arr


def _critical_pair(
    A: NDArray[np.float64], omega: float | None
) -> tuple[float, NDArray[np.complex128], NDArray[np.complex128]]:
    """ω, q and p of the critical pair (see :func:`first_lyapunov`)."""
    w, v = np.linalg.eig(A)
    if omega is None:
        upper = np.nonzero(w.imag > 0)[0]
        if upper.size == 0:
            raise InputError("A", "<matrix with real spectrum>",
                             "a Jacobian with a complex pair of eigenvalues ±iω")
        k = int(upper[np.argmin(np.abs(w.real[upper]))])
    else:
        om = float(omega)
        if not (np.isfinite(om) and om > 0):
            raise InputError("omega", omega, "a finite angular frequency > 0 rad/s, or None")
        k = int(np.argmin(np.abs(w - 1j * om)))
        if w[k].imag <= 0:
            raise InputError("omega", omega, "close to the imaginary part of a complex "
                             "eigenvalue of A (the nearest eigenvalue is real)")
    om_k = float(w[k].imag)
    q = v[:, k].astype(complex)
    q /= np.linalg.norm(q)
    j = int(np.argmax(np.abs(q)))
    q *= np.conj(q[j]) / abs(q[j])  # largest component real and positive
    wt, vt = np.linalg.eig(A.T)
    kt = int(np.argmin(np.abs(wt - np.conj(w[k]))))
    p = vt[:, kt].astype(complex)
    pq = np.vdot(p, q)
    if abs(pq) < 1e-12 * np.linalg.norm(p):
        raise InputError("A", "<matrix>", "a Jacobian whose critical eigenvalue is simple "
                         "(the adjoint eigenvector is orthogonal to the eigenvector)")
    p = p / np.conj(pq)
    return om_k, q, p


def _lyapunov_terms(
    A: ArrayLike, B: ArrayLike, C: ArrayLike, omega: float | None
) -> tuple[float, float, float, NDArray[np.complex128], NDArray[np.complex128]]:
    """``(l1, scale, omega, q, p)`` with ``scale`` the size of the terms (see DEGENERATE_RTOL)."""
    A_arr = np.asarray(A)
    if A_arr.ndim != 2 or A_arr.shape[0] != A_arr.shape[1] or A_arr.shape[0] < 2:
        raise InputError("A", f"<array of shape {A_arr.shape}>", "a square matrix, n >= 2")
    n = A_arr.shape[0]
    A_arr = _real_array("A", A_arr, (n, n))
    B_arr = _real_array("B", B, (n, n, n))
    C_arr = _real_array("C", C, (n, n, n, n))
    om, q, p = _critical_pair(A_arr, omega)
    qb = np.conj(q)
    eye = np.eye(n)
    # A must be invertible (no zero eigenvalue: a zero-Hopf point has no l1 of this form)
    if np.linalg.cond(A_arr) > 1e14:
        raise InputError("A", "<singular matrix>", "a Jacobian without a zero eigenvalue "
                         "(this is a zero-Hopf point)")
    h11 = np.linalg.solve(A_arr, bilinear(B_arr, q, qb))
    h20 = np.linalg.solve(2j * om * eye - A_arr, bilinear(B_arr, q, q))
    t1 = np.vdot(p, trilinear(C_arr, q, q, qb))
    t2 = np.vdot(p, bilinear(B_arr, q, h11))
    t3 = np.vdot(p, bilinear(B_arr, qb, h20))
    l1 = float((t1 - 2.0 * t2 + t3).real / (2.0 * om))
    scale = float((abs(t1) + 2.0 * abs(t2) + abs(t3)) / (2.0 * om))
    return l1, scale, om, q, p


def first_lyapunov(
    A: ArrayLike, B: ArrayLike, C: ArrayLike, omega: float | None = None
) -> tuple[float, float, NDArray[np.complex128], NDArray[np.complex128]]:
    """First Lyapunov coefficient of a Hopf point (Kuznetsov 2004, eqs. (3.20), (5.39)).

    Parameters
    ----------
    A
        Jacobian at the equilibrium, shape (n, n), with a simple pair ``±iω``.  Only the
        imaginary part of the chosen eigenvalue is used; its real part should be negligible
        (the point should be a Hopf point to the accuracy wanted).
    B
        Second-derivative tensor ``B[i, j, k] = ∂²f_i/∂x_j∂x_k`` at the equilibrium,
        shape (n, n, n).
    C
        Third-derivative tensor ``C[i, j, k, l] = ∂³f_i/∂x_j∂x_k∂x_l``, shape (n, n, n, n).
    omega
        Frequency of the critical pair, rad/s: the eigenvalue of ``A`` nearest ``iω`` is used.
        Default: the eigenvalue with positive imaginary part closest to the imaginary axis.

    Returns
    -------
    l1 : float
        First Lyapunov coefficient, with ``q`` normalised to ``<q, q> = 1`` (module
        docstring); l1 < 0 supercritical, l1 > 0 subcritical.
    omega : float
        Imaginary part of the eigenvalue used, rad/s.
    q : ndarray, complex, shape (n,)
        ``A q = iω q``, ``<q, q> = 1``, largest component real and positive.
    p : ndarray, complex, shape (n,)
        ``Aᵀ p = −iω p``, ``<p, q> = conj(p) · q = 1``.

    Raises
    ------
    InputError
        If the shapes do not match, ``A`` has no complex pair (near ``omega``), the pair is
        not simple, or ``A`` is singular.
    """
    l1, _, om, q, p = _lyapunov_terms(A, B, C, omega)
    return l1, om, q, p


def lyapunov_at(
    model: Model,
    p: ArrayLike,
    x: ArrayLike | None = None,
    omega: float | None = None,
    *,
    rtol_degenerate: float = DEGENERATE_RTOL,
) -> HopfNormalForm:
    """First Lyapunov coefficient of a model's equilibrium at one parameter point.

    Parameters
    ----------
    model
        The model; its exact (symbolic) second and third derivatives are used.
    p
        Parameter vector, shape (n_params,) (see :meth:`Model.param_vector`), at a Hopf point,
        e.g. one found by :func:`shimmylab.analyses.stability.linear_hopf_points`.
    x
        The equilibrium, shape (n,); default straight rolling (zeros).
    omega
        Frequency of the critical pair, rad/s (see :func:`first_lyapunov`).
    rtol_degenerate
        Relative threshold below which l1 is reported as ``"degenerate"``
        (see :data:`DEGENERATE_RTOL`).

    Returns
    -------
    HopfNormalForm
    """
    n = model.n_states
    p_arr = np.asarray(p, dtype=float)
    if p_arr.shape != (model.n_params,):
        raise InputError("p", f"<array of shape {p_arr.shape}>",
                         f"one parameter vector of shape ({model.n_params},)")
    x_arr = np.zeros(n) if x is None else np.asarray(x, dtype=float)
    if x_arr.shape != (n,) or not np.all(np.isfinite(x_arr)):
        raise InputError("x", x, f"{n} finite numbers")
    cm = model.compiled()
    l1, scale, om, q, pv = _lyapunov_terms(cm.jac(x_arr, p_arr), cm.d2(x_arr, p_arr),
                                           cm.d3(x_arr, p_arr), omega)
    crit: Criticality
    if abs(l1) <= rtol_degenerate * scale:
        crit = "degenerate"
    elif l1 < 0:
        crit = "supercritical"
    else:
        crit = "subcritical"
    return HopfNormalForm(l1=l1, omega=om, q=q, p=pv, criticality=crit)
