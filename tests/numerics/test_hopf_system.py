"""The compiled extended Hopf system equals its numpy route; l1 by the kernel equals
lyapunov_at; the test functions and batched names equal their single-point versions."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab.analyses.stability import point_name, point_names
from shimmylab.model.params import preset
from shimmylab.model.thota2009 import Thota2009
from shimmylab.model.thota2010 import Thota2010
from shimmylab.numerics._lyapunov_kernel import first_lyapunov_k
from shimmylab.numerics.continuation.core import factorize
from shimmylab.numerics.continuation.hopf_curve import (
    HopfCurveProblem,
    compiled_system,
    remaining_tests,
)
from shimmylab.numerics.normal_forms import lyapunov_at

MODELS = [(Thota2009, "thota2009", 60.0, 300e3), (Thota2010, "thota2010", 40.0, 200e3)]


def _problems(model, p, compiled):
    c = model.compiled()
    fast = c.fast
    i = (model.param_index("V"), model.param_index("Fz"))
    args = (fast.rhs, fast.jac, fast.jac_p, fast.d2, fast.jac_xp, p, i, model.n_states,
            (1.0, 1e3))
    system = compiled_system(c.kernel_module) if compiled else None
    return HopfCurveProblem(*args, system=system), i


@pytest.mark.parametrize(("cls", "name", "V", "Fz"), MODELS)
def test_compiled_residual_jacobian_and_bordered_solve_equal_numpy(cls, name, V, Fz):
    model = cls()
    p = model.param_vector(preset(name), V, Fz)
    x0 = model.straight_rolling(p)  # (a bent strut for thota2010: x* ≠ 0)
    w, v = np.linalg.eig(model.compiled().jac(x0, p))
    k = int(np.argmax(w.imag))
    ref, i = _problems(model, p, compiled=False)
    fast, _ = _problems(model, p, compiled=True)
    rng = np.random.default_rng(3)
    for _ in range(5):
        u = ref.start(x0, float(w[k].imag), v[:, k], p[i[0]], p[i[1]])
        fast.c = ref.c
        u = u + 0.05 * rng.standard_normal(u.size) * np.maximum(1.0, np.abs(u))
        r0, r1 = ref.residual(u), fast.residual(u)
        j0, j1 = ref.jacobian(u), fast.jacobian(u)
        assert np.max(np.abs(r1 - r0)) <= 1e-12 * np.max(np.abs(r0))
        assert np.max(np.abs(j1 - j0)) <= 1e-12 * np.max(np.abs(j0))
        row, b = rng.standard_normal(u.size), rng.standard_normal(u.size)
        x_ref = factorize(j0, row)(b)
        x_fast = fast.bordered_solver(u, row)(b)
        assert np.max(np.abs(x_fast - x_ref)) <= 1e-10 * np.max(np.abs(x_ref))
        a = np.vstack([j0, row])
        assert np.max(np.abs(a @ x_fast - b)) <= 1e-12 * np.max(np.abs(a)) * np.max(
            np.abs(x_fast))


def test_a_singular_bordered_matrix_is_refused():
    model = Thota2009()
    p = model.param_vector(preset("thota2009"), 60.0, 300e3)
    prob, _ = _problems(model, p, compiled=True)
    u = np.zeros(3 * model.n_states + 3)
    u[-2:] = p[0], p[1]
    with pytest.raises(np.linalg.LinAlgError):
        prob.bordered_solver(u, np.zeros(u.size))  # c = 0 and v = 0: zero rows


@pytest.mark.parametrize(("V", "Fz"), [(60.0, 300e3), (10.0, 500e3), (150.0, 100e3)])
def test_lyapunov_kernel_equals_lyapunov_at(V, Fz):
    model = Thota2009()
    p = model.param_vector(preset("thota2009"), V, Fz)
    x = model.straight_rolling(p)
    fast = model.compiled().fast
    jac = fast.jac(x, p)
    w, v = np.linalg.eig(jac)
    k = int(np.argmax(w.imag))
    nf = lyapunov_at(model, p, x, float(w[k].imag))
    l1, scale = first_lyapunov_k(jac, fast.d2(x, p), fast.d3(x, p), v[:, k] * (2 - 1j), w[k])
    assert abs(l1 - nf.l1) <= 1e-12 * scale
    system = compiled_system(model.compiled().kernel_module)
    assert system.lyapunov(x, p, np.ascontiguousarray(v[:, k]), w[k])[0] == pytest.approx(
        nf.l1, rel=1e-11)


def test_remaining_tests_are_the_products_over_the_other_eigenvalues():
    lam = np.array([-1.0 + 3j, -1.0 - 3j, 0.2j, -0.2j, -0.5])
    got = remaining_tests(lam, 0.2)
    rest = [-1.0 + 3j, -1.0 - 3j, -0.5]
    hh = (rest[0] + rest[1]) * (rest[0] + rest[2]) * (rest[1] + rest[2])
    assert got["hh"] == pytest.approx(hh.real, rel=1e-15) and got["hh"] == pytest.approx(-22.5)
    assert got["zh"] == pytest.approx(-5.0, rel=1e-15)
    assert got["bt"] == 0.2
    assert remaining_tests(np.array([0.3j, -0.3j]), 0.3) == {"hh": 1.0, "zh": 1.0, "bt": 0.3}


def test_point_names_equal_point_name_point_by_point():
    model = Thota2009()
    gear = preset("thota2009")
    rows = []
    for V in (2.0, 5.0, 30.0, 80.0, 160.0):
        for Fz in (50e3, 300e3, 550e3):
            p = model.param_vector(gear, V, Fz)
            w, v = np.linalg.eig(model.compiled().jac(model.straight_rolling(p), p))
            for k in range(w.size):
                rows.append((w, v, p, k))
    batched = point_names(model, *(list(col) for col in zip(*rows, strict=True)))
    single = [point_name(model, w, v, p, k) for w, v, p, k in rows]
    assert batched == single
    assert {name for _, name in single} >= {"torsional", "lateral", "unnamed"}


@pytest.mark.parametrize(("cls", "name", "V", "Fz"), MODELS)
def test_compiled_point_measurements_equal_eig_lyapunov_at_and_remaining_tests(cls, name, V,
                                                                              Fz):
    from scipy.linalg.lapack import dgeev

    model = cls()
    p = model.param_vector(preset(name), V, Fz)
    x = model.straight_rolling(p)
    n = model.n_states
    c = model.compiled()
    system = compiled_system(c.kernel_module)
    jac = np.empty((n, n))
    system.state_jacobian(x, p, jac)
    assert np.array_equal(jac, c.fast.jac(x, p))
    w, v = np.linalg.eig(jac)
    om = float(np.max(w.imag))
    wr, wi, _, vr, info = dgeev(jac, compute_vl=0)
    lam, vec = np.empty(n, dtype=complex), np.empty((n, n), dtype=complex)
    k, l1, hh, zh = system.point(x, p, om, wr, wi, vr, lam, vec)
    assert info == 0 and k == int(np.argmin(np.abs(w - 1j * om)))
    assert np.allclose(lam, w, rtol=1e-13, atol=0) and np.allclose(vec, v, rtol=1e-12, atol=1e-14)
    ref = remaining_tests(w, om)
    assert hh == pytest.approx(ref["hh"], rel=1e-12) and zh == pytest.approx(ref["zh"], rel=1e-12)
    assert l1 == pytest.approx(lyapunov_at(model, p, x, om).l1, rel=1e-11)
