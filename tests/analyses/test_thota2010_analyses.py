"""Analyses of the 7-state model (longitudinal bending): straight rolling is a bent strut,
β = β₀(Fz) ≠ 0, and every analysis must start from it.  Checks by independent methods:
eigenvalues at an equilibrium found by a bracketing root finder, the 5-state model in the
limit of a rigid strut, the continuation against the linear scan, and the Hopf period
against the first orbits of the branch born there."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from shimmylab.analyses.one_param import equilibrium_branch, orbit_branch
from shimmylab.analyses.stability import linear_hopf_points
from shimmylab.model import get_model
from shimmylab.model.params import Gear, preset
from shimmylab.numerics.continuation.core import Settings

FZ = 60e3


@pytest.fixture(scope="module")
def m7():
    return get_model("thota2010")


@pytest.fixture(scope="module")
def g7():
    return preset("thota2010")


@pytest.fixture(scope="module")
def hopf60(m7, g7):
    return linear_hopf_points(m7, g7, FZ, 0.5, 150.0)


def _rest(g, Fz):
    """Straight rolling by brentq on kβ β = Fz lg sin(φ + β), the other states zero."""
    b = brentq(lambda b: g.k_beta * b - Fz * g.lg * math.sin(g.phi + b), -0.5, 0.5,
               xtol=1e-15, rtol=4 * np.finfo(float).eps)
    x = np.zeros(7)
    x[4] = b
    return x


def _eigs(m7, g7, V):
    p = m7.param_vector(g7, V, FZ)
    return np.linalg.eigvals(m7.compiled().jac(_rest(g7, FZ), p))


def test_hopf_points_at_60kN_against_eigenvalues(m7, g7, hopf60):
    """Three Hopf points: lateral at low speed, the torsional instability interval; at each,
    the eigenvalues at the brentq equilibrium have one pair on the imaginary axis, and the
    number of unstable eigenvalues changes by two across it in the direction stated."""
    assert [h.mode for h in hopf60] == ["lateral", "torsional", "torsional"]
    assert [h.crossing for h in hopf60] == [-1, 1, -1]
    for h in hopf60:
        w = _eigs(m7, g7, h.V)
        k = int(np.argmin(np.abs(w - 1j * h.omega)))
        assert abs(w[k].real) <= 1e-7 * abs(w[k])
        assert w[k].imag == pytest.approx(h.omega, rel=1e-9)
        below = int((_eigs(m7, g7, h.V * (1 - 1e-4)).real > 0).sum())
        above = int((_eigs(m7, g7, h.V * (1 + 1e-4)).real > 0).sum())
        assert above - below == 2 * h.crossing


class _RigidStrut:
    """The published gear with kβ replaced by a value beyond the ParamSpec's range (duck-
    typed: the analyses only read the gear's values)."""

    name = "thota2010 rigid"

    def __init__(self, gear, k_beta):
        self.values = {**gear.as_dict(), "k_beta": k_beta}

    def as_dict(self):
        return dict(self.values)


def test_rigid_strut_limit_gives_the_5_state_hopf_points(m7, g7):
    """kβ → ∞: the Hopf points of the 5-state model with the same gear to 1e-6 relative
    (kβ = 1e14 N m/rad: β₀ ≈ 4e-10 rad; the differences fall as 1/kβ)."""
    m5 = get_model("thota2009")
    g5 = Gear(name="thota2010 without beta", model="thota2009",
              **{k: getattr(g7, k) for k in m5.gear_parameters})
    ref = linear_hopf_points(m5, g5, FZ, 0.5, 150.0)
    got = linear_hopf_points(m7, _RigidStrut(g7, 1e14), FZ, 0.5, 150.0)
    assert [h.mode for h in got] == [h.mode for h in ref]
    for h, r in zip(got, ref, strict=True):
        assert h.V == pytest.approx(r.V, rel=1e-6)
        assert h.omega == pytest.approx(r.omega, rel=1e-6)


def test_continuation_starts_at_bent_strut_and_finds_the_same_hopf_points(m7, g7, hopf60):
    eq = equilibrium_branch(m7, g7, "V", 0.5, 150.0, Fz=FZ)
    np.testing.assert_allclose(eq["x"][:, 4], _rest(g7, FZ)[4], rtol=1e-10)
    np.testing.assert_allclose(eq["x"][:, [0, 1, 2, 3, 5, 6]], 0.0, atol=1e-12)
    hs = eq.of_kind("H")
    assert [h.data["mode"] for h in hs] == [h.mode for h in hopf60]
    for h, ref in zip(hs, hopf60, strict=True):
        assert h.values["V"] == pytest.approx(ref.V, rel=1e-8)
        assert h.data["omega_rad_s"] == pytest.approx(ref.omega, rel=1e-8)


def test_orbit_branch_from_the_torsional_hopf_point(m7, g7):
    """The orbits born at the lower torsional Hopf point: the first ones have the Hopf
    period 2π/ω (to the amplitude's second order) and oscillate about the bent strut."""
    eq = equilibrium_branch(m7, g7, "V", 5.0, 20.0, Fz=FZ)
    (h,) = [s for s in eq.of_kind("H") if s.data["mode"] == "torsional"]
    ob = orbit_branch(m7, g7, h, parameter="V", Fz=FZ, ntst=20, ncol=4,
                      settings=Settings(ds=0.02, ds_max=0.5, ds_min=1e-8, max_points=12,
                                        newton_tol=1e-8))
    assert len(ob) >= 10
    T = ob["period_s"]
    assert T[0] == pytest.approx(2 * np.pi / h.data["omega_rad_s"], rel=1e-4)
    assert np.all(ob["max_abs"][:, 0] > 0)
    # the longitudinal coordinate oscillates about β₀ > 0, it is not zero
    assert np.all(ob["max_abs"][:, 4] >= 0.99 * _rest(g7, FZ)[4])
    assert "max_beta_deg" in ob.columns and "max_psi_deg" in ob.columns
