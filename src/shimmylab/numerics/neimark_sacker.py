"""Criticality of a torus (Neimark–Sacker) bifurcation of a periodic orbit.

At a torus bifurcation the Poincaré map P of the orbit on a cross-section has a fixed point
whose Jacobian A has a simple pair of eigenvalues e^{±iθ} (0 < θ < π, no strong resonance).
On its two-dimensional centre manifold, in the complex coordinate z of
``ξ = z q + conj(z q) + …``,

    z ↦ e^{iθ} z (1 + d |z|²) + …   (after a change of phase, Re of the cubic coefficient)

and the criticality coefficient is (Kuznetsov, *Elements of Applied Bifurcation Theory*,
3rd ed., Sect. 4.7, eq. (4.23), and its n-dimensional form in Sect. 5.4)

    d = Re( e^{−iθ} c1 ),
    c1 = ½ ⟨p, C(q, q, q̄) + 2 B(q, (I − A)⁻¹ B(q, q̄)) + B(q̄, (e^{2iθ} I − A)⁻¹ B(q, q))⟩,

with ``A q = e^{iθ} q``, ``Aᵀ p = e^{−iθ} p``, ⟨p, q⟩ = 1 and B, C the second and third
derivatives of P.  d < 0: a stable invariant torus is born on the side where the orbit is
unstable (supercritical, quasiperiodic shimmy of small modulation); d > 0: subcritical, an
unstable torus on the stable side and a jump when the orbit loses stability.  Here
⟨q, q⟩ = 1 as for the Lyapunov coefficients of Hopf points (only the sign is intrinsic).

P acts on the hyperplane through x0 normal to f(x0), in an orthonormal basis of it; its
return time is found by Newton's method on the crossing condition (each correction
integrates the last 5 % of the period again, the tiny ones are a step of Heun's method
along the flow).  The Jacobian is
projected from the monodromy matrix, ``DP = Eᵀ (I − f nᵀ / ⟨n, f⟩) Φ(T) E``; B and C are
central differences of P (step ``h`` in the units of the states, scaled per component),
evaluated with the compiled flow at tight tolerance, and combined by polarisation for the
complex arguments.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from shimmylab.model.base import Model

Flow = Callable[[np.ndarray, float], np.ndarray]
"""``flow(x, t)``: the state at time t > 0 from x at time 0."""


@dataclass(frozen=True)
class TorusNormalForm:
    """Criticality of a torus bifurcation: ``d`` (< 0 supercritical), the angle θ of the
    critical multipliers (rad) and the return time of the section (s)."""

    d: float
    theta: float
    period: float

    @property
    def criticality(self) -> str:
        return "supercritical" if self.d < 0 else "subcritical"


LEAD = 0.05
"""The return is integrated to (1 − LEAD)·T once; Newton's corrections of the return time
integrate only the last stretch from there."""
SHORT_STEP = 1e-5
"""Newton's corrections of the return time below this fraction of the period move the
point along the flow by one step of Heun's method (its error, ~(2π dt/T)³/12 of the
orbit's size, is below 2e-14 there) instead of a new integration from the section."""


class PoincareMap:
    """The first-return map of ``flow`` to the hyperplane through ``x0`` normal to the flow,
    in the scaled states y = (x − x0) / scale and coordinates ξ of an orthonormal basis E of
    the hyperplane there (``y = E ξ``), so that a step in ξ means the same fraction of each
    state's size (``scale``, default 1)."""

    def __init__(self, flow: Flow, f: Callable[[np.ndarray], np.ndarray], x0: np.ndarray,
                 period: float, scale: np.ndarray | None = None) -> None:
        self.flow, self.f = flow, f
        self.x0 = np.asarray(x0, dtype=float)
        self.scale = np.ones(self.x0.size) if scale is None else np.asarray(scale, float)
        self.period = float(period)
        fy = self._f(self.x0)
        self.normal = fy / np.linalg.norm(fy)
        q, _ = np.linalg.qr(np.column_stack([self.normal, np.eye(self.x0.size)]))
        self.basis = q[:, 1:self.x0.size]

    def _f(self, x: np.ndarray) -> np.ndarray:
        """The vector field in the scaled states."""
        return np.asarray(self.f(x)) / self.scale

    def __call__(self, xi: np.ndarray) -> np.ndarray:
        x = self.x0 + self.scale * (self.basis @ xi)
        lead = (1.0 - LEAD) * self.period  # the start of the last stretch, once
        y_lead = self.flow(x, lead)
        t = self.period
        y = self.flow(y_lead, t - lead)
        for _ in range(12):
            g = self.normal @ ((y - self.x0) / self.scale)
            dt = -g / (self.normal @ self._f(y))
            t += dt
            if not 0.5 * self.period < t < 2.0 * self.period:
                raise ValueError("no return to the section near the period")
            if abs(dt) <= SHORT_STEP * self.period:  # Heun's step along the flow, O(dt³)
                fy = np.asarray(self.f(y))
                y = y + 0.5 * dt * (fy + np.asarray(self.f(y + dt * fy)))
            elif t > lead:
                y = self.flow(y_lead, t - lead)
            else:
                y = self.flow(x, t)
            if abs(dt) < 1e-14 * self.period:
                break
        return np.asarray(self.basis.T @ ((y - self.x0) / self.scale))

    def jacobian(self, monodromy: np.ndarray) -> np.ndarray:
        """DP at ξ = 0 from the monodromy matrix of the orbit through x0."""
        fy = self._f(self.x0)
        m_scaled = monodromy * self.scale[None, :] / self.scale[:, None]
        proj = np.eye(self.x0.size) - np.outer(fy, self.normal) / (self.normal @ fy)
        return np.asarray(self.basis.T @ proj @ m_scaled @ self.basis)


def _second(P: Callable[[np.ndarray], np.ndarray], u: np.ndarray, v: np.ndarray,
            h: float) -> np.ndarray:
    """B(u, v) = ∂²P/∂s∂t (s u + t v) at 0, by a central 4-point stencil along the unit
    vectors of u and v (the step is ``h`` whatever their size)."""
    nu, nv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
    if nu == 0.0 or nv == 0.0:
        return np.zeros(u.size)
    u, v = u / nu, v / nv
    return nu * nv * (P(h * (u + v)) - P(h * (u - v)) - P(h * (v - u))
                      + P(-h * (u + v))) / (4 * h * h)


def _third_diag(P: Callable[[np.ndarray], np.ndarray], u: np.ndarray, h: float) -> np.ndarray:
    """C(u, u, u) = d³/ds³ P(s u) at 0, by the central stencil (−1, 2, 0, −2, 1)/(2h³) along
    the unit vector of u."""
    nu = float(np.linalg.norm(u))
    if nu == 0.0:
        return np.zeros(u.size)
    u = u / nu
    return nu ** 3 * (P(2 * h * u) - 2 * P(h * u) + 2 * P(-h * u)
                      - P(-2 * h * u)) / (2 * h ** 3)


def torus_coefficient(P: PoincareMap, A: np.ndarray, h: float = 1e-3) -> TorusNormalForm:
    """The criticality coefficient d of the fixed point ξ = 0 of ``P`` with Jacobian ``A``
    (see the module docstring); ``h`` is the difference step in the coordinates ξ."""
    w, vecs = np.linalg.eig(A)
    upper = np.nonzero(w.imag > 1e-12)[0]
    if upper.size == 0:
        raise ValueError("the Poincaré map has no complex pair of multipliers")
    k = int(upper[np.argmin(np.abs(np.abs(w[upper]) - 1.0))])
    lam = w[k]
    theta = float(np.angle(lam))
    q = vecs[:, k] / np.linalg.norm(vecs[:, k])
    wt, vt = np.linalg.eig(A.T)
    p = vt[:, int(np.argmin(np.abs(wt - np.conj(lam))))]
    p = p / np.conj(np.vdot(p, q))
    a, b = q.real, q.imag
    m = A.shape[0]
    Baa, Bbb, Bab = _second(P, a, a, h), _second(P, b, b, h), _second(P, a, b, h)
    Bqq = Baa - Bbb + 2j * Bab
    Bqqb = Baa + Bbb

    def B(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Complex-bilinear extension of the second derivative, by polarisation."""
        out = np.zeros(m, dtype=complex)
        for x_part, y_part, coef in ((u.real, v.real, 1), (u.imag, v.imag, -1),
                                     (u.real, v.imag, 1j), (u.imag, v.real, 1j)):
            if np.any(x_part) and np.any(y_part):
                out += coef * _second(P, x_part, y_part, h)
        return out

    # C(q, q, q̄) = C(a,a,a) + C(a,b,b) + i (C(a,a,b) + C(b,b,b)); the mixed terms from
    # diagonal third derivatives along a ± b (polarisation of a symmetric trilinear form)
    Caaa, Cbbb = _third_diag(P, a, h), _third_diag(P, b, h)
    Cp, Cm = _third_diag(P, a + b, h), _third_diag(P, a - b, h)
    Caab = (Cp - Cm - 2 * Cbbb) / 6.0
    Cabb = (Cp + Cm - 2 * Caaa) / 6.0
    Cqqqb = Caaa + Cabb + 1j * (Caab + Cbbb)
    eye = np.eye(m)
    h11 = np.linalg.solve(eye - A, Bqqb)
    h20 = np.linalg.solve(np.exp(2j * theta) * eye - A, Bqq)
    c1 = 0.5 * np.vdot(p, Cqqqb + 2 * B(q, h11) + B(np.conj(q), h20))
    return TorusNormalForm(float((np.exp(-1j * theta) * c1).real), theta, P.period)


def torus_coefficient_at(model: Model, p: np.ndarray, x0: np.ndarray, period: float,
                         scale: np.ndarray, h: float = 1e-3, rtol: float = 1e-13
                         ) -> TorusNormalForm:
    """Criticality of a torus bifurcation of the model's periodic orbit through ``x0``
    (period in s, parameters SI), in states scaled by ``scale`` (e.g. the orbit's largest
    value of each state); ``h`` is the difference step, a fraction of that size.

    The ~60 returns of P are integrations of the state alone (the compiled DOP853 at
    ``rtol``), the monodromy matrix of DP one of the variational equations.  Measured along
    the torus curves of Fig. 3 (134 points), d from the states at 1e-13 and from the states
    with their variational equations at 1e-12 agree to 2e-5 of d's largest value (median
    1.4e-5 relative, the difference noise of the stencils) at 0.65 times the cost."""
    from shimmylab.numerics.shooting import flow_with_monodromy, orbit_states

    c = model.compiled()
    pp = np.asarray(p, dtype=float)

    def flow(x: np.ndarray, t: float) -> np.ndarray:
        return orbit_states(model, pp, x, [0.0, t], rtol=rtol)[-1]

    P = PoincareMap(flow, lambda x: c.rhs(x, pp), x0, period,
                    np.maximum(np.asarray(scale, dtype=float), 1e-9))
    _, phi = flow_with_monodromy(model, pp, x0, period, rtol=rtol)
    return torus_coefficient(P, P.jacobian(phi), h)
