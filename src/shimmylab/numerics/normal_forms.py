"""Normal-form coefficients of Hopf points: the first and second Lyapunov coefficients.

At an equilibrium ``x0`` of ``dx/dt = f(x)`` whose Jacobian ``A`` has a simple pair of
eigenvalues ``±iω`` (ω > 0), the dynamics on the two-dimensional centre manifold are, in the
complex coordinate ``z`` defined by ``x = x0 + z q + conj(z q) + O(|z|^2)``,

    dz/dt = iω z + c1 z |z|^2 + c2 z |z|^4 + O(|z|^6),

and the first Lyapunov coefficient is ``l1 = Re(c1) / ω`` (Kuznetsov's normalisation).  At a
Hopf bifurcation l1 < 0 means a stable (supercritical, "soft") birth of the limit cycle,
l1 > 0 an unstable (subcritical, "hard") one with a jump to large amplitude.  Where l1
changes sign along a Hopf curve (a generalised Hopf or Bautin point, "DH") the second
Lyapunov coefficient ``l2 = Re(c2) / ω`` decides (:func:`second_lyapunov`,
:func:`second_lyapunov_at`).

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
``<p, q> = 1``) multiplies l1 by ``|s|^2`` (and l2 by ``|s|^4``).  Here ``q`` is normalised to
``<q, q> = 1`` (as in Kuznetsov, Sect. 5.4 and the MATCONT software), with its largest
component real and positive (l1 and l2 do not depend on this phase).  For the planar normal
form

    dx/dt = −ω y + (a r² + b r⁴) x,   dy/dt = ω x + (a r² + b r⁴) y,   r² = x² + y²,

the eigenvector is ``q = (1, −i)/√2``, hence ``z = (x + i y)/√2``, ``r² = 2|z|²``,
``c1 = 2a`` and ``c2 = 4b``, so that ``l1 = 2a/ω`` and ``l2 = 4b/ω``.  (With the unnormalised
``q = (1, −i)``, ``<q, q> = 2``, one would get ``l1 = a/ω`` and ``l2 = b/ω``; the coefficient
``a`` of Guckenheimer & Holmes, eq. (3.4.11), equals ``Re(c1)`` for ``z = x + iy``.)  With
this normalisation l1 and l2 are invariant under orthogonal changes of coordinates; under a
general linear change ``x = S y`` they are multiplied by ``1/|S⁻¹ q|²`` and ``1/|S⁻¹ q|⁴``
(their signs are unchanged).  For models whose states carry different units (rad, rad/s, m)
the magnitudes therefore depend on the units; compare magnitudes only within one model.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shimmylab.errors import InputError

if TYPE_CHECKING:
    from shimmylab.model.base import Model

__all__ = [
    "DEGENERATE_RTOL",
    "FD_STEP",
    "BautinNormalForm",
    "HopfNormalForm",
    "MultilinearForm",
    "bilinear",
    "fd_multilinear_forms",
    "first_lyapunov",
    "lyapunov_at",
    "second_lyapunov",
    "second_lyapunov_at",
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


def _model_point(
    model: Model, p: ArrayLike, x: ArrayLike | None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The checked parameter vector and equilibrium of :func:`lyapunov_at`."""
    n = model.n_states
    p_arr = np.asarray(p, dtype=float)
    if p_arr.shape != (model.n_params,):
        raise InputError("p", f"<array of shape {p_arr.shape}>",
                         f"one parameter vector of shape ({model.n_params},)")
    x_arr = model.straight_rolling(p_arr) if x is None else np.asarray(x, dtype=float)
    if x_arr.shape != (n,) or not np.all(np.isfinite(x_arr)):
        raise InputError("x", x, f"{n} finite numbers")
    return p_arr, x_arr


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
        The equilibrium, shape (n,); default straight rolling (the model's
        :meth:`~shimmylab.model.base.Model.straight_rolling`).
    omega
        Frequency of the critical pair, rad/s (see :func:`first_lyapunov`).
    rtol_degenerate
        Relative threshold below which l1 is reported as ``"degenerate"``
        (see :data:`DEGENERATE_RTOL`).

    Returns
    -------
    HopfNormalForm
    """
    p_arr, x_arr = _model_point(model, p, x)
    cm = model.compiled().fast  # (single points: the compiled kernels)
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


# --------------------------------------------------------------------------- second coefficient
MultilinearForm = Callable[..., NDArray[np.complex128]]
"""A symmetric multilinear form as a function of its vector arguments: ``D(a, b, c, d)``
or ``E(a, b, c, d, e)``, each argument a complex vector of shape (n,), the result a complex
vector of shape (n,) (the complex-multilinear extension of the real form)."""

FD_STEP = 2e-3
"""Default step of :func:`fd_multilinear_forms`, relative to the state scale: the
displacement along a unit direction is ``FD_STEP · max(1, max|x|)`` state units."""


@dataclass(frozen=True, eq=False)
class BautinNormalForm:
    """Normal form ``dz/dt = iω z + c1 z|z|² + c2 z|z|⁴ + O(|z|⁶)`` of a Hopf point.

    Attributes
    ----------
    l1
        First Lyapunov coefficient ``Re(c1)/ω`` (equal to :func:`first_lyapunov`'s).
    l2
        Second Lyapunov coefficient ``Re(c2)/ω``, in 1/(state units)⁴ (normalisation
        ``<q, q> = 1``, see the module docstring).  Meaningful as a bifurcation coefficient
        where l1 = 0 (see :func:`second_lyapunov`).
    c1, c2
        The complex normal-form coefficients, ``c1 = G21/2`` and ``c2 = G32/12``.
    omega
        Angular frequency of the critical pair, rad/s (> 0).
    q, p
        Eigenvector and adjoint eigenvector as in :class:`HopfNormalForm`.
    step
        Finite-difference step used for the fourth and fifth derivatives
        (:func:`second_lyapunov_at`), or None if they were given.
    """

    l1: float
    l2: float
    c1: complex
    c2: complex
    omega: float
    q: NDArray[np.complex128]
    p: NDArray[np.complex128]
    step: float | None = None


def _form(name: str, value: ArrayLike | MultilinearForm, order: int,
          n: int) -> MultilinearForm:
    """A multilinear form of ``order`` vectors from a function or a derivative tensor."""
    if callable(value):
        func = value

        def checked(*args: NDArray[np.complex128]) -> NDArray[np.complex128]:
            out = np.asarray(func(*args))
            if out.shape != (n,) or not np.all(np.isfinite(out)):
                raise InputError(name, f"<function returning an array of shape {out.shape}>",
                                 f"a form of {order} vectors returning {n} finite numbers")
            return np.asarray(out, dtype=np.complex128)

        return checked
    tensor = _real_array(name, value, (n,) * (order + 1))
    idx = "jklmn"[:order]
    spec = f"i{idx}," + ",".join(idx) + "->i"

    def contract(*args: NDArray[np.complex128]) -> NDArray[np.complex128]:
        return np.asarray(np.einsum(spec, tensor, *args, optimize=True), dtype=np.complex128)

    return contract


def _shifted_solver(A: NDArray[np.float64], om: float
                    ) -> Callable[[int, NDArray[np.complex128]], NDArray[np.complex128]]:
    """``solve(k, r) = (k iω I − A)⁻¹ r`` for k = 0, 2, 3; refuses (near-)singular shifts."""
    n = A.shape[0]
    mats = {k: 1j * k * om * np.eye(n) - A for k in (0, 2, 3)}
    if np.linalg.cond(mats[0]) > 1e14:
        raise InputError("A", "<singular matrix>", "a Jacobian without a zero eigenvalue "
                         "(this is a zero-Hopf point)")
    for k in (2, 3):
        if np.linalg.cond(mats[k]) > 1e14:
            raise InputError("A", "<matrix with a resonant eigenvalue>",
                             f"a Jacobian without an eigenvalue {k}iω (strong resonance 1:{k})")

    def solve(k: int, rhs: NDArray[np.complex128]) -> NDArray[np.complex128]:
        return np.asarray(np.linalg.solve(mats[k], rhs), dtype=np.complex128)

    return solve


def second_lyapunov(
    A: ArrayLike,
    B: ArrayLike,
    C: ArrayLike,
    D: ArrayLike | MultilinearForm,
    E: ArrayLike | MultilinearForm,
    omega: float | None = None,
) -> BautinNormalForm:
    """Second Lyapunov coefficient of a Hopf point (generalised Hopf / Bautin point).

    Formula
    -------
    Kuznetsov, *Elements of Applied Bifurcation Theory*, 3rd ed. (2004), Sect. 8.7.2
    (n-dimensional critical normal form of the Bautin bifurcation), and Kuznetsov,
    "Numerical normalization techniques for all codim 2 bifurcations of equilibria in ODE's",
    SIAM J. Numer. Anal. 36 (1999) 1104–1124 (generalised Hopf point, coefficient ``G32``).
    The centre manifold ``x = H(z, z̄) = z q + z̄ q̄ + Σ h_jk z^j z̄^k / (j! k!)`` and the
    normal form ``dz/dt = iωz + (G21/2) z|z|² + (G32/12) z|z|⁴`` are matched order by order
    (the homological equation ``H_z ż + H_z̄ dz̄/dt = A H + F(H)``), with the vectors
    (equations numbered here, not in the references)::

        (N1) h20 = (2iω I − A)⁻¹ B(q, q),       h11 = −A⁻¹ B(q, q̄),
        (N2) G21 = <p, C(q, q, q̄) + B(q̄, h20) + 2 B(q, h11)>,      c1 = G21 / 2,
        (N3) h30 = (3iω I − A)⁻¹ [C(q, q, q) + 3 B(q, h20)],
        (N4) (iω I − A) h21 = C(q, q, q̄) + B(q̄, h20) + 2 B(q, h11) − G21 q,  <p, h21> = 0
             (a bordered system),
        (N5) h31 = (2iω I − A)⁻¹ [D(q, q, q, q̄) + 3 C(q, q, h11) + 3 C(q, q̄, h20)
                    + 3 B(h20, h11) + B(q̄, h30) + 3 B(q, h21) − 3 G21 h20],
        (N6) h22 = −A⁻¹ [D(q, q, q̄, q̄) + 4 C(q, q̄, h11) + C(q, q, h02) + C(q̄, q̄, h20)
                    + 2 B(q, h12) + 2 B(q̄, h21) + B(h20, h02) + 2 B(h11, h11)
                    − 2 (G21 + Ḡ21) h11],
        (N7) G32 = <p, E(q, q, q, q̄, q̄) + D(q, q, q, h02) + 6 D(q, q, q̄, h11)
                    + 3 D(q, q̄, q̄, h20) + 3 C(q, q, h12) + 6 C(q, q̄, h21) + C(q̄, q̄, h30)
                    + 6 C(q, h11, h11) + 3 C(q, h20, h02) + 6 C(q̄, h20, h11) + 3 B(q, h22)
                    + 2 B(q̄, h31) + 3 B(h20, h12) + 6 B(h11, h21) + B(h02, h30)>,
        (N8) c2 = G32 / 12,   l2 = Re(c2) / ω = Re(G32) / (12 ω),

    where ``h02 = conj(h20)``, ``h12 = conj(h21)`` and ``D``, ``E`` are the fourth and fifth
    derivative forms (``f(x0 + u) = ... + D(u,u,u,u)/24 + E(u,u,u,u,u)/120``).  (N7) is the
    formula of the references; the normalisation ``<q, q> = 1``, ``<p, q> = 1`` is that of
    :func:`first_lyapunov`, so that for the planar normal form
    ``dz/dt = iωz + c1 z|z|² + c2 z|z|⁴`` written in ``x + iy = √2 z`` (module docstring)
    the result is ``l2 = Re(c2)/ω`` with that ``c2``: ``ẋ = −ωy + (a r² + b r⁴) x,
    ẏ = ωx + (a r² + b r⁴) y`` gives ``l2 = 4b/ω``.  (Conventions differ between
    packages: DDE-BIFTOOL reports ``Re(c2)/ω`` as here, BifurcationKit ``Re(G32)/12``
    without the division by ω; the normalisation of ``q`` differs too.)

    At l1 = 0 (Re G21 = 0) the restriction to the centre manifold is, in polar coordinates
    ``z = ρ e^{iθ}``, ``dρ/dθ = l2 ρ⁵ + O(ρ⁷)``: the amplitude changes by ``2π l2 ρ⁵`` per
    revolution.  The curve of folds of limit cycles that starts at a Bautin point lies on
    the side of the Hopf curve where l1 > 0 if l2 < 0 (between the Hopf and the fold curve
    an unstable small cycle lies inside a stable large one), and where l1 < 0 if l2 > 0
    (a stable small cycle inside an unstable large one).

    Away from l1 = 0: the terms ``− 3 G21 h20`` in (N5) and ``− 2 (G21 + Ḡ21) h11`` in (N6)
    keep the full ``c1`` (formulas written for l1 = 0 omit the second, which vanishes
    there), so the returned ``c2`` is the exact coefficient of the normal form with
    ``<p, h21> = 0`` at any Hopf point.  Its real part does not depend on that choice of
    ``h21`` (another component along ``q`` changes only Im c2) and is invariant under smooth
    changes of coordinates tangent to the identity; but for l1 ≠ 0 it is not an invariant of
    the orbits (a change of time ``dt → (1 + κ|z|²) dt`` adds ``κ c1`` to ``c2``), and the
    cubic term dominates the quintic one anyway.  Use l2 as a bifurcation coefficient only
    at (or near) points with l1 = 0.

    Parameters
    ----------
    A, B, C
        Jacobian and second and third derivative tensors as in :func:`first_lyapunov`.
    D, E
        Fourth and fifth derivatives at the equilibrium: either the tensors
        ``D[i, j, k, l, m] = ∂⁴f_i/∂x_j∂x_k∂x_l∂x_m``, shape (n,)*5, and ``E``, shape (n,)*6,
        or symmetric multilinear functions ``D(a, b, c, d)`` and ``E(a, b, c, d, e)`` of
        complex vectors (:data:`MultilinearForm`, e.g. from :func:`fd_multilinear_forms`).
    omega
        Frequency of the critical pair, rad/s, as in :func:`first_lyapunov`.

    Returns
    -------
    BautinNormalForm

    Raises
    ------
    InputError
        As :func:`first_lyapunov`; also if ``A`` has an eigenvalue ``2iω`` or ``3iω``
        (strong resonance), or if ``D``, ``E`` have the wrong shape or return non-finite
        values.
    """
    A_arr = np.asarray(A)
    if A_arr.ndim != 2 or A_arr.shape[0] != A_arr.shape[1] or A_arr.shape[0] < 2:
        raise InputError("A", f"<array of shape {A_arr.shape}>", "a square matrix, n >= 2")
    n = A_arr.shape[0]
    A_arr = _real_array("A", A_arr, (n, n))
    B_arr = _real_array("B", B, (n, n, n))
    C_arr = _real_array("C", C, (n, n, n, n))
    d4 = _form("D", D, 4, n)
    d5 = _form("E", E, 5, n)
    om, q, p = _critical_pair(A_arr, omega)
    solve = _shifted_solver(A_arr, om)

    def b2(u: NDArray[np.complex128], v: NDArray[np.complex128]) -> NDArray[np.complex128]:
        return bilinear(B_arr, u, v)

    def c3(u: NDArray[np.complex128], v: NDArray[np.complex128],
           w: NDArray[np.complex128]) -> NDArray[np.complex128]:
        return trilinear(C_arr, u, v, w)

    qb = np.conj(q)
    h20 = solve(2, b2(q, q))                                          # (N1)
    h11 = solve(0, b2(q, qb))
    h02 = np.conj(h20)
    f21 = c3(q, q, qb) + b2(qb, h20) + 2 * b2(q, h11)
    g21 = complex(np.vdot(p, f21))                                    # (N2)
    h30 = solve(3, c3(q, q, q) + 3 * b2(q, h20))                      # (N3)
    bordered = np.zeros((n + 1, n + 1), dtype=complex)                # (N4)
    bordered[:n, :n] = 1j * om * np.eye(n) - A_arr
    bordered[:n, n] = q
    bordered[n, :n] = np.conj(p)
    h21 = np.linalg.solve(bordered, np.append(f21 - g21 * q, 0.0))[:n]
    h12 = np.conj(h21)
    f31 = (d4(q, q, q, qb) + 3 * c3(q, q, h11) + 3 * c3(q, qb, h20) + 3 * b2(h20, h11)
           + b2(qb, h30) + 3 * b2(q, h21))
    h31 = solve(2, f31 - 3 * g21 * h20)                               # (N5)
    f22 = (d4(q, q, qb, qb) + 4 * c3(q, qb, h11) + c3(q, q, h02) + c3(qb, qb, h20)
           + 2 * b2(q, h12) + 2 * b2(qb, h21) + b2(h20, h02) + 2 * b2(h11, h11))
    h22 = solve(0, f22 - 4 * g21.real * h11)                          # (N6)
    # E(q, q, q, q̄, q̄) written as E(q, q, q̄, q, q̄) (E is symmetric): a finite-difference
    # form then differentiates along q and q̄, i.e. takes the Laplacian in the plane of q.
    f32 = (d5(q, q, qb, q, qb) + d4(q, q, q, h02) + 6 * d4(q, q, qb, h11)
           + 3 * d4(q, qb, qb, h20) + 3 * c3(q, q, h12) + 6 * c3(q, qb, h21) + c3(qb, qb, h30)
           + 6 * c3(q, h11, h11) + 3 * c3(q, h20, h02) + 6 * c3(qb, h20, h11)
           + 3 * b2(q, h22) + 2 * b2(qb, h31) + 3 * b2(h20, h12) + 6 * b2(h11, h21)
           + b2(h02, h30))
    g32 = complex(np.vdot(p, f32))                                    # (N7)
    c1, c2 = g21 / 2, g32 / 12                                        # (N8)
    return BautinNormalForm(l1=c1.real / om, l2=c2.real / om, c1=c1, c2=c2, omega=om,
                            q=q, p=p)


def _fd_step(x: NDArray[np.float64], step: float | None) -> float:
    if step is None:
        return FD_STEP * max(1.0, float(np.max(np.abs(x), initial=0.0)))
    h = float(step)
    if not (np.isfinite(h) and h > 0):
        raise InputError("step", step, "a finite finite-difference step > 0 (state units), "
                         "or None")
    return h


def fd_multilinear_forms(
    d3: Callable[[NDArray[np.float64]], ArrayLike],
    x: ArrayLike,
    step: float | None = None,
) -> tuple[MultilinearForm, MultilinearForm]:
    """Fourth and fifth derivative forms at ``x`` by central differences of exact third
    derivatives.

    ``D(a, b, c, d) = d/ds C(x + s d)(a, b, c)`` and ``E(a, b, c, d, e) = ∂²/∂s∂t
    C(x + s d + t e)(a, b, c)`` at s = t = 0, where ``C(y) = d3(y)`` is the exact tensor of
    third derivatives.  For a real unit direction ``u`` and step ``h``

        ∂_u C ≈ [4 G(h/2) − G(h)] / 3,     G(s) = [C(x + s u) − C(x − s u)] / (2s),
        ∂²_u C ≈ [4 S(h/2) − S(h)] / 3,    S(s) = [C(x + s u) − 2 C(x) + C(x − s u)] / s²,

    central differences with one Richardson extrapolation; their truncation errors are
    ``−h⁴/480 ∂⁵_u C`` and ``−h⁴/1440 ∂⁶_u C`` (the next derivatives of ``f`` along ``u``,
    of orders 8 and 9), their rounding errors about ``3 ε |C| / h`` and ``20 ε |C| / h²``
    (ε = 2.2e-16).  Directions of any length are normalised (the result is scaled back),
    complex arguments in the differentiated slots are split into real and imaginary parts,
    and mixed derivatives come from ``∂_u ∂_v = (∂²_{u+v} − ∂²_{u−v}) / 4``.

    Accuracy.  The truncation error grows as ``h⁴``, the rounding error of ``E`` as
    ``1/h²``; the default step ``h = FD_STEP · max(1, max|x|) = 2e-3`` (state units) is
    near the optimum for states of order one and nonlinearities varying on scales down to
    ~0.1 state units.  Measured: on a trigonometric test field with scale 1/3 (atan(3x)) the
    relative errors of ``D`` and ``E`` are 6e-10 and 5e-10 (6e-6 at ten times the step);
    for the gear model at its Bautin points, l2 changes by ~1e-9 relative when the step is
    halved, by < 1e-7 when it is divided by 10 (rounding), by < 3e-5 when it is multiplied
    by 10.  The step must stay small compared with the scale on which ``f`` is smooth (every
    evaluation lies within ``h`` of ``x``; keep away from switching points of piecewise
    terms).

    Parameters
    ----------
    d3
        ``d3(y)`` returns the third-derivative tensor ``∂³f_i/∂x_j∂x_k∂x_l`` at ``y``,
        shape (n, n, n, n).
    x
        The point (the equilibrium), shape (n,).
    step
        Finite-difference step ``h`` in state units; default
        ``FD_STEP · max(1, max|x|)``.

    Returns
    -------
    (D, E)
        :data:`MultilinearForm` functions; the derivative directions are the last argument
        of ``D`` and the last two of ``E`` (the forms are symmetric up to the FD error).
        Tensors along each direction are computed once and cached.
    """
    x_arr = np.asarray(x, dtype=float)
    if x_arr.ndim != 1 or not np.all(np.isfinite(x_arr)):
        raise InputError("x", x, "a vector of finite numbers")
    n = x_arr.size
    h = _fd_step(x_arr, step)
    shape = (n, n, n, n)

    def tensor(y: NDArray[np.float64]) -> NDArray[np.float64]:
        arr = np.asarray(d3(y), dtype=float)
        if arr.shape != shape or not np.all(np.isfinite(arr)):
            raise InputError("d3", f"<function returning an array of shape {arr.shape}>",
                             f"finite third-derivative tensors of shape {shape}")
        return arr

    cache: dict[tuple[int, bytes], NDArray[np.float64]] = {}
    center: list[NDArray[np.float64]] = []

    def derivative(w: NDArray[np.float64], order: int) -> NDArray[np.float64]:
        """∂_w C (order 1) or ∂²_w C (order 2) for a real vector w of any length."""
        size = float(np.linalg.norm(w))
        if size == 0.0:
            return np.zeros(shape)
        u = w / size
        sign = 1.0
        j = int(np.argmax(np.abs(u)))
        if u[j] < 0:  # canonical orientation: ±u share one cache entry
            u, sign = -u, -1.0
        key = (order, u.tobytes())
        if key not in cache:
            if order == 1:
                def est(s: float) -> NDArray[np.float64]:
                    return (tensor(x_arr + s * u) - tensor(x_arr - s * u)) / (2 * s)
            else:
                if not center:
                    center.append(tensor(x_arr))

                def est(s: float) -> NDArray[np.float64]:
                    return (tensor(x_arr + s * u) - 2 * center[0]
                            + tensor(x_arr - s * u)) / s**2
            cache[key] = (4 * est(h / 2) - est(h)) / 3
        return cache[key] * (sign * size if order == 1 else size**2)

    def mixed(u: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        return (derivative(u + v, 2) - derivative(u - v, 2)) / 4

    def form_d(a: ArrayLike, b: ArrayLike, c: ArrayLike, d: ArrayLike
               ) -> NDArray[np.complex128]:
        dv = np.asarray(d, dtype=complex)
        t = derivative(dv.real, 1) + 1j * derivative(dv.imag, 1)
        return trilinear(t, a, b, c)

    def form_e(a: ArrayLike, b: ArrayLike, c: ArrayLike, d: ArrayLike, e: ArrayLike
               ) -> NDArray[np.complex128]:
        dv = np.asarray(d, dtype=complex)
        ev = np.asarray(e, dtype=complex)
        t = (mixed(dv.real, ev.real) - mixed(dv.imag, ev.imag)
             + 1j * (mixed(dv.real, ev.imag) + mixed(dv.imag, ev.real)))
        return trilinear(t, a, b, c)

    return form_d, form_e


def second_lyapunov_at(
    model: Model,
    p: ArrayLike,
    x: ArrayLike | None = None,
    omega: float | None = None,
    *,
    step: float | None = None,
) -> BautinNormalForm:
    """Second Lyapunov coefficient of a model's equilibrium at one parameter point.

    The Jacobian and the second and third derivatives are the model's exact (symbolic) ones;
    the fourth and fifth derivative forms are central differences of the exact third
    derivatives with Richardson extrapolation (:func:`fd_multilinear_forms`, whose docstring
    states the accuracy).  See :func:`second_lyapunov` for the formula and its meaning.

    Parameters
    ----------
    model
        The model.
    p
        Parameter vector, shape (n_params,), at a Hopf point, ideally a generalised Hopf
        point (l1 = 0).
    x
        The equilibrium, shape (n,); default straight rolling (the model's
        :meth:`~shimmylab.model.base.Model.straight_rolling`).
    omega
        Frequency of the critical pair, rad/s (see :func:`first_lyapunov`).
    step
        Finite-difference step in state units (default ``FD_STEP · max(1, max|x|)``); it
        must stay well below the scale of the nonlinearities (for the gear models, below the
        tyre's lateral deformation at the sliding limit, ``L tan(α_m)`` ≈ 5 cm).

    Returns
    -------
    BautinNormalForm
        With ``step`` set to the step used.
    """
    p_arr, x_arr = _model_point(model, p, x)
    h = _fd_step(x_arr, step)
    cm = model.compiled()
    d4, d5 = fd_multilinear_forms(lambda y: cm.d3(y, p_arr), x_arr, h)
    nf = second_lyapunov(cm.jac(x_arr, p_arr), cm.d2(x_arr, p_arr), cm.d3(x_arr, p_arr),
                         d4, d5, omega)
    return replace(nf, step=h)
