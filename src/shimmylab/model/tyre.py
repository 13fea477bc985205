"""Tyre terms of the stretched-string model, symbolic (Thota et al. 2009, eqs. (8)-(10)).

All functions take and return sympy expressions; angles in rad, lengths in m, forces in N.
"""

from __future__ import annotations

import sympy as sp


def slip_angle(lam: sp.Expr, L: sp.Expr) -> sp.Expr:
    """Slip angle α = atan(λ / L), rad."""
    return sp.atan(lam / L)


def aligning_moment(alpha: sp.Expr, Fz: sp.Expr, k_alpha: sp.Expr, alpha_m: sp.Expr) -> sp.Expr:
    """Self-aligning moment M_Kα, N m (eq. 8): kα (αm/π) sin(απ/αm) Fz for |α| ≤ αm, else 0."""
    inside = k_alpha * alpha_m / sp.pi * sp.sin(alpha * sp.pi / alpha_m) * Fz
    return sp.Piecewise((inside, sp.Abs(alpha) <= alpha_m), (0, True))


def lateral_force(alpha: sp.Expr, Fz: sp.Expr, k_lambda: sp.Expr) -> sp.Expr:
    """Lateral restoring force F_Kλ, N (eq. 9): kλ atan(7 tan α) cos(0.95 atan(7 tan α)) Fz."""
    a7 = sp.atan(7 * sp.tan(alpha))
    return k_lambda * a7 * sp.cos(sp.Rational(19, 20) * a7) * Fz


def damping_moment(psi_dot: sp.Expr, phi: sp.Expr, c_lambda: sp.Expr, V: sp.Expr) -> sp.Expr:
    """Tread damping moment M_Dλ = cλ ψ̇ cos φ / V, N m (eq. 10)."""
    return c_lambda * psi_dot * sp.cos(phi) / V


def effective_caster(e: sp.Expr, R: sp.Expr, phi: sp.Expr) -> sp.Expr:
    """Effective caster length e_eff = e cos φ + (R + e sin φ) tan φ, m (eq. 1)."""
    return e * sp.cos(phi) + (R + e * sp.sin(phi)) * sp.tan(phi)
