"""Curves of bifurcations of periodic orbits in two parameters, by single shooting.

Unknowns u = (x0, T, a, b) — a point of the orbit, its period and the two free parameters —
and n + 2 equations

    φ(T; x0, p) − x0 = 0,   ⟨f(x_ref), x0 − x_ref⟩ = 0,   g(Φ(T)) = 0,

with φ the flow, Φ(T) its monodromy matrix and g a smooth function of the Floquet
multipliers that vanishes on the bifurcation:

``"torus"`` (Neimark–Sacker, TR)
    g = μ₁ μ₂ − 1 for the pair (μ₁, μ₂) of non-trivial multipliers followed from the start.
    The product of a pair is smooth as long as the pair stays apart from the other
    multipliers, also where it turns real with product 1 (a "neutral saddle" cycle, not a
    bifurcation: reported through κ = (μ₁ + μ₂)/2 leaving [−1, 1]).  Strong resonances are
    the points where κ = cos θ passes 1 (1:1), −1 (1:2), −1/2 (1:3) and 0 (1:4).
``"fold"`` (fold of cycles, saddle-node of limit cycles, SL)
    g = μ_a + μ_b − 2 for the two multipliers closest to 1 (one of them is the trivial
    multiplier).  Their sum — the trace of Φ on its invariant subspace near 1 — is smooth
    through the fold, where the two form a Jordan block and each alone is not.

``"grazing"`` (the orbit touches a switching surface h_k = 0 of a nonsmooth model)
    The phase condition and g are replaced by the two conditions of a tangency at x0,
    h_k(x0) = 0 and dh_k/dt = ∇h_k(x0) · f(x0) = 0: the orbit's extremum of h_k is put on the
    surface.  Where the vector field is continuous across the surface and only its
    derivative jumps (freeplay, the tyre's kink) the grazing orbits of a branch are its
    nonsmooth turning points (di Bernardo, Budd, Champneys & Kowalczyk,
    *Piecewise-smooth Dynamical Systems*, Springer 2008), with no multiplier 1,
    and this curve takes the place of the fold curve there.

(Kuznetsov, *Elements of Applied Bifurcation Theory*, 3rd ed., Sects. 9.5, 10.3.3; Seydel,
*Practical Bifurcation and Stability Analysis*, 3rd ed., Sect. 7.6.)  Shooting keeps the
system small — 8 unknowns for a 5-state model — and makes these curves independent of the
collocation that computes the one-parameter orbit branches; the SL curves are also available
by collocation (:mod:`shimmylab.numerics.periodic.fold_curve`), and the two agree.  The
columns of x0 and T in the Jacobian are exact (Φ − I and f(φ)); the parameter columns and
the row of g are central differences of the compiled flow (step 1e-6 of each unknown's
scale).

Near a double-Hopf (torus) or degenerate-Hopf (fold) point the curve ends as the orbit
shrinks onto the equilibrium; the system is singular at zero amplitude, so the caller
continues only as far as the corrector converges and takes the point itself, the vanishing
orbit, as the curve's end (:func:`~shimmylab.analyses.two_param.cycle_curve`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from shimmylab.numerics.shooting import ShootingError, flow_with_monodromy, orbit_states

if TYPE_CHECKING:
    from shimmylab.model.base import Model


def nontrivial(multipliers: np.ndarray) -> np.ndarray:
    """The multipliers without the one closest to 1 (the trivial multiplier)."""
    k = int(np.argmin(np.abs(multipliers - 1.0)))
    return np.delete(multipliers, k)


def closest_pair(multipliers: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    """The pair of non-trivial multipliers matching ``previous`` best (with no previous
    pair: the complex pair nearest to the unit circle).  (Plain Python complex arithmetic:
    on a handful of multipliers it is several times quicker than numpy's.)"""
    rest = [complex(z) for z in nontrivial(multipliers)]
    prev = None if previous is None else (complex(previous[0]), complex(previous[1]))
    best, cost = None, np.inf
    for i, a in enumerate(rest):
        for b in rest[i + 1:]:
            if prev is None:
                if abs(a.imag) < 1e-12 or abs(a - b.conjugate()) > 1e-8 * abs(a):
                    continue
                c = abs(abs(a) - 1.0)
            else:
                c = min(abs(a - prev[0]) + abs(b - prev[1]), abs(b - prev[0]) + abs(a - prev[1]))
            if c < cost:
                best, cost = (a, b), c
    if best is None:
        raise ValueError("the orbit has no complex pair of multipliers")
    return np.array(best)


CONDITIONS = ("torus", "fold", "grazing")


class CycleCurveProblem:
    """Bifurcations of periodic orbits in parameters a = p[indices[0]], b = p[indices[1]].

    Parameters
    ----------
    model
        The model (its compiled flow and variational equations are used).
    p
        Parameter vector (SI); entries ``indices`` are replaced by the unknowns a and b.
    indices
        Indices of the two free parameters; b is the core's continued parameter.
    x_scale
        Typical size of each state along the orbit (state units): finite-difference steps
        and the weights of x0 in the arclength.
    a_scale
        Size of one display unit of a (its arclength weight is 1/a_scale²).
    condition
        ``"torus"``, ``"fold"`` or ``"grazing"`` (see the module docstring).
    switch
        For ``"grazing"``: the index k of the model's switching function h_k the orbit
        touches (:meth:`~shimmylab.model._codegen.CompiledModel.switching`).
    rtol
        Relative tolerance of the integration of the flow and its variational equations.
    """

    def __init__(self, model: Model, p: np.ndarray, indices: tuple[int, int],
                 x_scale: np.ndarray, a_scale: float = 1.0, condition: str = "torus",
                 rtol: float = 1e-11, switch: int = 0) -> None:
        if condition not in CONDITIONS:
            raise ValueError(f"condition must be one of {CONDITIONS}, not {condition!r}")
        self.condition = condition
        self.model = model
        self.n = model.n_states
        self.p = np.asarray(p, dtype=float).copy()
        self.indices = indices
        self.x_scale = np.maximum(np.asarray(x_scale, dtype=float), 1e-9)
        self.a_scale = a_scale
        self.rtol = rtol
        self.f = model.compiled().rhs
        self.h = model.compiled().switching
        self.switch = switch
        self.x_ref = np.zeros(self.n)
        self.f_ref = np.zeros(self.n)
        self.pair: np.ndarray | None = None
        self.T_scale = 1.0
        self._memo: tuple[bytes, tuple[np.ndarray, np.ndarray]] | None = None

    # ------------------------------------------------------------------ layout
    def params(self, u: np.ndarray) -> np.ndarray:
        p = self.p.copy()
        p[self.indices[0]], p[self.indices[1]] = u[self.n + 1], u[self.n + 2]
        return p

    def flow(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x(T) and Φ(T) from x0 = u[:n] at the parameters of u (memoised for the last u)."""
        key = u.tobytes()
        if self._memo is not None and self._memo[0] == key:
            return self._memo[1]
        n = self.n
        if not 0.2 * self.T_scale < u[n] < 5.0 * self.T_scale:
            raise ShootingError(f"period {u[n]:.4g} s is far from the start's "
                                f"{self.T_scale:.4g} s")
        if self.condition == "grazing":
            out = self._difference_flow(self.params(u), u[:n], float(u[n]))
        else:
            out = flow_with_monodromy(self.model, self.params(u), u[:n], float(u[n]),
                                      rtol=self.rtol)
        self._memo = (key, out)
        return out

    def _difference_flow(self, p: np.ndarray, x0: np.ndarray, T: float
                         ) -> tuple[np.ndarray, np.ndarray]:
        """x(T) and Φ(T) by central differences of the state's flow (steps 1e-6 of the state
        scale).  A grazing orbit crosses or touches the switching surface at a vanishing
        speed, where the variational equations — whose right side jumps with f_x — would
        need steps below the resolution of the state; the flow itself is continuous there."""
        def at(x: np.ndarray) -> np.ndarray:
            return orbit_states(self.model, p, x, [0.0, T], rtol=self.rtol)[-1]

        phi = np.empty((self.n, self.n))
        for j in range(self.n):
            step = np.zeros(self.n)
            step[j] = 1e-6 * self.x_scale[j]
            phi[:, j] = (at(x0 + step) - at(x0 - step)) / (2 * step[j])
        return at(x0), phi

    def _state_at(self, u: np.ndarray) -> np.ndarray:
        n = self.n
        return orbit_states(self.model, self.params(u), u[:n], [0.0, float(u[n])],
                            rtol=self.rtol)[-1]

    def start(self, x0: np.ndarray, T: float, a: float, b: float) -> np.ndarray:
        """u at a point of an orbit near the bifurcation (for a torus: follows the complex
        pair of multipliers nearest to the unit circle)."""
        u = np.concatenate([np.asarray(x0, dtype=float), [T, a, b]])
        self.T_scale = T
        self.pair = None
        self._set_reference(u)
        self._start = (u[:self.n].copy(), float(T), float(a), float(b))
        return u

    def reset(self) -> None:
        """Back to the references of the last :meth:`start`."""
        self.start(*self._start)

    def layout(self) -> dict[str, slice]:
        n = self.n
        return {"state": slice(0, n), "period": slice(n, n + 1), "a": slice(n + 1, n + 2),
                "parameters": slice(n + 1, n + 3)}

    def _set_reference(self, u: np.ndarray) -> None:
        n = self.n
        self.x_ref = u[:n].copy()
        fr = self.f(self.x_ref, self.params(u))
        self.f_ref = fr / np.linalg.norm(fr / self.x_scale) / self.x_scale ** 2
        if self.condition == "torus":
            _, phi = self.flow(u)
            self.pair = closest_pair(np.linalg.eigvals(phi), self.pair)

    def pair_of(self, u: np.ndarray) -> np.ndarray:
        """The followed pair of multipliers at u (torus) or the two closest to 1 (fold)."""
        return self._pair(self.flow(u)[1])

    def _pair(self, phi: np.ndarray) -> np.ndarray:
        mult = np.linalg.eigvals(phi)
        if self.condition == "torus":
            return closest_pair(mult, self.pair)
        return mult[np.argsort(np.abs(mult - 1.0))[:2]]

    def _g(self, phi: np.ndarray) -> float:
        pair = self._pair(phi)
        if self.condition == "torus":
            return float((pair[0] * pair[1]).real - 1.0)
        return float((pair[0] + pair[1]).real - 2.0)

    def _steps(self, u: np.ndarray) -> np.ndarray:
        n = self.n
        scale = np.concatenate([self.x_scale, [self.T_scale],
                                np.maximum(np.abs(u[n + 1:]), 1.0)])
        return 1e-6 * scale

    # ------------------------------------------------------------------ Problem protocol
    def tangency(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """(h_k, dh_k/dt) at the state x: the switching function and its rate along the flow
        (a central difference along f, step 1e-6 of the state scale)."""
        h = self.h(x, p)[self.switch]
        f = self.f(x, p)
        eps = 1e-6 / max(float(np.linalg.norm(f / self.x_scale)), 1e-300)
        rate = (self.h(x + eps * f, p)[self.switch] - self.h(x - eps * f, p)[self.switch]
                ) / (2 * eps)
        return np.array([h, rate])

    def residual(self, u: np.ndarray) -> np.ndarray:
        n = self.n
        xT, phi = self.flow(u)
        if self.condition == "grazing":
            return np.concatenate([xT - u[:n], self.tangency(u[:n], self.params(u))])
        return np.concatenate([xT - u[:n], [self.f_ref @ (u[:n] - self.x_ref), self._g(phi)]])

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        n = self.n
        xT, phi = self.flow(u)
        p = self.params(u)
        out = np.zeros((n + 2, n + 3))
        out[:n, :n] = phi - np.eye(n)
        out[:n, n] = self.f(xT, p)
        steps = self._steps(u)
        if self.condition == "grazing":  # flows only for the parameter columns
            for j in range(n + 3):
                up, um = u.copy(), u.copy()
                up[j] += steps[j]
                um[j] -= steps[j]
                if j > n:
                    out[:n, j] = (self._state_at(up) - self._state_at(um)) / (2 * steps[j])
                out[n:, j] = (self.tangency(up[:n], self.params(up))
                              - self.tangency(um[:n], self.params(um))) / (2 * steps[j])
            return out
        out[n, :n] = self.f_ref
        for j in range(n + 3):
            up, um = u.copy(), u.copy()
            up[j] += steps[j]
            um[j] -= steps[j]
            xp, php = self.flow(up)
            xm, phm = self.flow(um)
            if j > n:  # parameter columns of the flow
                out[:n, j] = (xp - xm) / (2 * steps[j])
            out[n + 1, j] = (self._g(php) - self._g(phm)) / (2 * steps[j])
        return out

    def weights(self) -> np.ndarray:
        n = self.n
        w = np.ones(n + 3)
        w[:n] = 1e-2 / n / self.x_scale ** 2
        w[n] = 1e-2 / self.T_scale ** 2
        w[n + 1] = 1.0 / self.a_scale ** 2
        return w

    def accept(self, u: np.ndarray, tangent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._set_reference(u)
        return u, tangent
