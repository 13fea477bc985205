"""Tests of the compiled DOP853 integrator and its Python front end."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from math import prod
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

import shimmylab
from shimmylab._cache import load_generated
from shimmylab.errors import InputError
from shimmylab.numerics.integrate import (
    IntegrationResult,
    SolverStatus,
    build_solver,
    dop853_tableau,
    integrate,
)

KERNELS = '''\
"""Test problems for the DOP853 integrator, in one kernel so that the integrator is compiled
once for all of them: p[0] selects the problem, p[1:] are its parameters."""

from numba import njit


@njit(cache=True)
def problems(t, x, p, out):
    kind = int(p[0])
    if kind == 0:  # oscillator x'' + 2 zeta omega x' + omega^2 x = 0, p[1:] = (omega, zeta)
        out[0] = x[1]
        out[1] = -2.0 * p[2] * p[1] * x[1] - p[1] * p[1] * x[0]
    elif kind == 1:  # linear x' = M x, p[1:] = M.ravel()
        n = x.size
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += p[1 + i * n + j] * x[j]
            out[i] = s
    else:  # blowup x' = x^2: from x(0) = 1 the solution 1 / (1 - t) blows up at t = 1
        out[0] = x[0] * x[0]
'''

OMEGA = 2.0 * np.pi  # rad/s
ZETA = 0.05
OSC = [0.0, OMEGA, ZETA]  # p of the oscillator in the kernel of all problems
BLOWUP = [2.0]
M3 = np.array([[-0.1, 1.0, 0.2], [-1.0, -0.1, 0.3], [0.0, -0.5, -0.4]])
X3 = np.array([1.0, -0.5, 0.25])
RTOLS = (1e-6, 1e-8, 1e-10)
SRC_DIR = Path(shimmylab.__path__[0]).parent


@pytest.fixture(scope="module")
def kernels(tmp_path_factory: pytest.TempPathFactory):
    cache = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SHIMMYLAB_CACHE_DIR", str(cache))
        module = load_generated("test_dop853_kernels", KERNELS)
        solver = build_solver(module.__name__, "problems")
        yield {"oscillator": solver, "linear": solver, "blowup": solver, "module": module,
               "cache": cache}


@pytest.fixture(scope="module")
def blowup_solver(kernels):
    return kernels["blowup"]


def oscillator_exact(t: np.ndarray) -> np.ndarray:
    wd = OMEGA * np.sqrt(1.0 - ZETA**2)
    decay = np.exp(-ZETA * OMEGA * t)
    x = decay * (np.cos(wd * t) + ZETA * OMEGA / wd * np.sin(wd * t))
    v = -decay * OMEGA**2 / wd * np.sin(wd * t)
    return np.stack([x, v], axis=1)


def oscillator_numpy(t: float, x: np.ndarray) -> np.ndarray:
    return np.array([x[1], -2.0 * ZETA * OMEGA * x[1] - OMEGA**2 * x[0]])


def relative_error(y: np.ndarray, exact: np.ndarray) -> float:
    """Largest error per component, relative to that component's largest magnitude."""
    return float(np.max(np.abs(y - exact).max(axis=0) / np.abs(exact).max(axis=0)))


# --- tableau -------------------------------------------------------------------------------


def _canon(tree: tuple) -> tuple:
    return tuple(sorted(tree))


def _grow(tree: tuple):
    """All rooted trees obtained by attaching one leaf to a node of ``tree``."""
    yield _canon((*tree, ()))
    for i, child in enumerate(tree):
        for grown in _grow(child):
            yield _canon(tree[:i] + (grown,) + tree[i + 1 :])


def rooted_trees(max_order: int) -> dict[int, list[tuple]]:
    """Rooted trees (a tree is the sorted tuple of its subtrees) by number of nodes."""
    trees = {1: [()]}
    for n in range(2, max_order + 1):
        trees[n] = sorted({g for t in trees[n - 1] for g in _grow(t)})
    return trees


def _gamma(tree: tuple) -> int:
    def order(t: tuple) -> int:
        return 1 + sum(order(c) for c in t)

    return order(tree) * prod(_gamma(c) for c in tree)


def _phi(tree: tuple, a: np.ndarray) -> np.ndarray:
    """Stage vector of the elementary weight of ``tree`` (Butcher): Phi = b @ _phi."""
    v = np.ones(a.shape[0])
    for child in tree:
        v = v * (a @ _phi(child, a))
    return v


TREES = rooted_trees(8)


def test_tree_counts():
    assert [len(TREES[n]) for n in range(1, 9)] == [1, 1, 2, 4, 9, 20, 48, 115]


def test_tableau_shapes_and_row_sums():
    tb = dop853_tableau()
    assert tb.c.shape == (16,) and tb.a.shape == (16, 16) and tb.d.shape == (4, 16)
    assert np.all(np.triu(tb.a) == 0.0)
    np.testing.assert_allclose(tb.a.sum(axis=1), tb.c, rtol=0, atol=2e-15)
    assert tb.b.sum() == pytest.approx(1.0, abs=1e-15)
    assert abs(tb.e5.sum()) < 1e-15 and abs(tb.e3.sum()) < 1e-15
    np.testing.assert_allclose(tb.d.sum(axis=1), 0.0, atol=1e-13)


@pytest.mark.parametrize("order", range(1, 9))
def test_order_conditions_of_8th_order_solution(order):
    tb = dop853_tableau()
    a = tb.a[:12, :12]
    for tree in TREES[order]:
        assert tb.b @ _phi(tree, a) == pytest.approx(1.0 / _gamma(tree), abs=2e-15)


def test_error_estimators_have_orders_5_and_3():
    """e5 and e3 are differences between the 8th-order and a 5th/3rd-order solution."""
    tb = dop853_tableau()
    a = tb.a[:12, :12]
    for n, trees in TREES.items():
        r5 = max(abs(tb.e5 @ _phi(t, a)) for t in trees)
        r3 = max(abs(tb.e3 @ _phi(t, a)) for t in trees)
        assert (r5 < 2e-15) == (n <= 5), (n, r5)
        assert (r3 < 5e-15) == (n <= 3), (n, r3)


@pytest.mark.parametrize("theta", [0.13, 0.5, 0.87])
def test_dense_output_has_order_7(theta):
    """The interpolant's weights b(theta) satisfy b(theta) . Phi(t) = theta^|t| / gamma(t)."""
    tb = dop853_tableau()
    b16 = np.zeros(16)
    b16[:12] = tb.b
    e1, e13 = np.eye(16)[0], np.eye(16)[12]
    w = [b16, e1 - b16, 2.0 * b16 - e1 - e13, *tb.d]  # r_j = h * w_j . k, as compiled
    s, s1 = theta, 1.0 - theta
    weights = s * (
        w[0] + s1 * (w[1] + s * (w[2] + s1 * (w[3] + s * (w[4] + s1 * (w[5] + s * w[6])))))
    )
    residual = {
        n: max(abs(weights @ _phi(t, tb.a) - theta**n / _gamma(t)) for t in trees)
        for n, trees in TREES.items()
    }
    assert max(residual[n] for n in range(1, 8)) < 5e-15
    assert residual[8] > 1e-6  # order exactly 7


# --- accuracy ------------------------------------------------------------------------------


@pytest.mark.parametrize("rtol", RTOLS)
def test_oscillator_accuracy_with_dense_output(kernels, rtol):
    t = np.linspace(0.0, 10.0, 1237)  # mostly interior points of steps: dense output
    res = integrate(kernels["oscillator"], [1.0, 0.0], OSC, (0.0, 10.0), t, rtol=rtol)
    assert res.success and res.t_reached == 10.0
    # DOP853 reaches about 1.5 * rtol here (10 periods); allow a factor 2 on that.
    assert relative_error(res.y, oscillator_exact(t)) < 3.0 * rtol
    np.testing.assert_array_equal(res.y[-1], res.y_end)


def test_error_decreases_with_rtol(kernels):
    t = np.linspace(0.0, 10.0, 1237)
    errors = [
        relative_error(
            integrate(kernels["oscillator"], [1.0, 0.0], OSC, (0, 10), t, rtol=r).y,
            oscillator_exact(t),
        )
        for r in RTOLS
    ]
    assert errors[1] < errors[0] / 30 and errors[2] < errors[1] / 30


@pytest.mark.parametrize("rtol", RTOLS)
def test_linear_system_accuracy(kernels, rtol):
    t = np.linspace(0.0, 20.0, 501)
    exact = np.array([expm(M3 * ti) @ X3 for ti in t])
    res = integrate(kernels["linear"], X3, np.r_[1.0, M3.ravel()], (0.0, 20.0), t, rtol=rtol)
    assert res.success
    scale = np.abs(exact).max()
    assert np.abs(res.y - exact).max() < 3.0 * rtol * scale  # observed 1.2-1.4 * rtol


@pytest.mark.parametrize("rtol", RTOLS)
def test_agrees_with_scipy_dop853(kernels, rtol):
    t = np.linspace(0.0, 10.0, 1237)
    ours = integrate(kernels["oscillator"], [1.0, 0.0], OSC, (0, 10), t, rtol=rtol)
    ref = solve_ivp(oscillator_numpy, (0, 10), [1.0, 0.0], "DOP853", t, rtol=rtol, atol=1e-12)
    assert ref.success
    assert abs(ours.nfev - ref.nfev) <= 0.15 * ref.nfev
    assert relative_error(ours.y, ref.y.T) < 4.0 * rtol


def test_end_points_and_counts(kernels):
    x0 = np.array([1.0, 0.0])
    res = integrate(kernels["oscillator"], x0, OSC, (0.0, 2.0), [0.0, 2.0], rtol=1e-8)
    np.testing.assert_array_equal(res.y[0], x0)
    np.testing.assert_array_equal(res.y[1], res.y_end)
    # no dense output needed: f(t0), the starting-step probe, 11 stages per attempt, FSAL
    assert res.nfev == 2 + 12 * res.n_accept + 11 * res.n_reject
    dense = integrate(kernels["oscillator"], x0, OSC, (0.0, 2.0), rtol=1e-8)
    assert dense.t.shape == (1001,) and dense.y.shape == (1001, 2)
    extra = dense.nfev - (2 + 12 * dense.n_accept + 11 * dense.n_reject)
    # three extra stages on each step holding an interior output time (the first few steps
    # are shorter than the output spacing)
    assert extra % 3 == 0 and 3 * (dense.n_accept - 6) <= extra <= 3 * dense.n_accept


def test_given_first_step(kernels):
    res = integrate(kernels["oscillator"], [1.0, 0.0], OSC, (0, 10), [10.0], h0=1e-4)
    assert res.success
    assert relative_error(res.y, oscillator_exact(np.array([10.0]))) < 1e-6
    assert res.nfev == 1 + 12 * res.n_accept + 11 * res.n_reject


# --- failures ------------------------------------------------------------------------------


def test_max_steps(kernels):
    res = integrate(kernels["oscillator"], [1.0, 0.0], OSC, (0, 10), max_steps=10)
    assert res.status is SolverStatus.MAX_STEPS and not res.success
    assert res.n_accept + res.n_reject == 10
    assert 0.0 < res.t_reached < 10.0
    assert np.all(np.isnan(res.y[res.t > res.t_reached]))
    assert np.all(np.isfinite(res.y[res.t <= res.t_reached]))
    assert "increase max_steps" in res.message and "stopped at t" in res.message


@pytest.mark.parametrize("rtol", [1e-6, 1e-10])
def test_blowup_stops(blowup_solver, rtol):
    res = integrate(blowup_solver, [1.0], BLOWUP, (0.0, 2.0), [0.5, 1.5], rtol=rtol)
    assert res.status in (SolverStatus.STEP_TOO_SMALL, SolverStatus.NOT_FINITE)
    assert res.t_reached == pytest.approx(1.0, abs=1e-6)
    assert res.y[0, 0] == pytest.approx(2.0, rel=10 * rtol)
    assert np.isnan(res.y[1, 0])
    assert res.nfev < 20_000


def test_nonfinite_initial_state_derivative(blowup_solver):
    res = integrate(blowup_solver, [1e200], BLOWUP, (0.0, 1.0))
    assert res.status is SolverStatus.NOT_FINITE and res.nfev == 1 and res.t_reached == 0.0
    assert res.y[0, 0] == 1e200 and np.all(np.isnan(res.y[1:]))


def test_status_messages():
    assert SolverStatus(0) is SolverStatus.SUCCESS
    for status in SolverStatus:
        assert status.message and status.message == status.message.strip()
    assert "loosen rtol" in SolverStatus.MAX_STEPS.message


# --- front end -----------------------------------------------------------------------------


def test_build_solver_is_memoised(kernels):
    assert build_solver(kernels["module"].__name__, "problems") is kernels["oscillator"]


@pytest.mark.parametrize(
    ("module", "name", "parameter"),
    [("no_such_module_xyz", "rhs", "kernel_module"), ("os path", "rhs", "kernel_module")],
)
def test_build_solver_rejects_bad_names(module, name, parameter):
    with pytest.raises(InputError) as err:
        build_solver(module, name)
    assert err.value.parameter == parameter


def test_build_solver_rejects_missing_function(kernels):
    with pytest.raises(InputError, match="rhs_name"):
        build_solver(kernels["module"].__name__, "missing")


@pytest.mark.parametrize(
    ("kwargs", "parameter"),
    [
        ({"x0": [np.nan, 0.0]}, "x0"),
        ({"x0": [[1.0, 0.0]]}, "x0"),
        ({"p": [np.inf, 0.0]}, "p"),
        ({"t_span": (1.0, 1.0)}, "t_span"),
        ({"t_span": (0.0,)}, "t_span"),
        ({"t_eval": [0.0, 11.0]}, "t_eval"),
        ({"t_eval": [2.0, 1.0]}, "t_eval"),
        ({"rtol": 1e-14}, "rtol"),
        ({"rtol": 0.5}, "rtol"),
        ({"atol": [1e-9, 1e-9, 1e-9]}, "atol"),
        ({"atol": 0.0}, "atol"),
        ({"h0": np.nan}, "h0"),
        ({"max_steps": 0}, "max_steps"),
        ({"max_steps": 10.5}, "max_steps"),
    ],
)
def test_integrate_rejects_bad_input(kernels, kwargs, parameter):
    args = {"x0": [1.0, 0.0], "p": OSC, "t_span": (0.0, 10.0)} | kwargs
    with pytest.raises(InputError) as err:
        integrate(kernels["oscillator"], **args)
    assert err.value.parameter == parameter


def test_scalar_and_vector_atol_agree(kernels):
    args = ([1.0, 0.0], OSC, (0.0, 1.0), [1.0])
    a = integrate(kernels["oscillator"], *args, rtol=1e-6, atol=1e-9)
    b = integrate(kernels["oscillator"], *args, rtol=1e-6, atol=[1e-9, 1e-9])
    assert isinstance(a, IntegrationResult)
    np.testing.assert_array_equal(a.y, b.y)


# --- on-disk cache -------------------------------------------------------------------------

CHILD = """
import json, sys, warnings
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from shimmylab._cache import load_generated
    from shimmylab.numerics.integrate import build_solver, integrate
    module = load_generated("test_dop853_kernels", {source!r})
    solver = build_solver(module.__name__, "problems")
    res = integrate(solver, [1.0, 0.0], [0.0, 6.0, 0.05], (0.0, 1.0), [1.0])
print(json.dumps({{
    "hits": len(solver.stats.cache_hits),
    "misses": len(solver.stats.cache_misses),
    "warnings": [f"{{w.category.__name__}}: {{w.message}}" for w in caught],
    "y_end": res.y_end.tolist(),
}}))
"""


def test_compiled_solver_is_cached_across_processes(kernels, tmp_path):
    """Compiled in this process (a cache miss: the folder was empty), the solver's machine
    code is loaded, not compiled, by another process using the same cache folder."""
    here = integrate(kernels["oscillator"], [1.0, 0.0], [0.0, 6.0, 0.05], (0.0, 1.0), [1.0])
    assert len(kernels["oscillator"].stats.cache_misses) == 1
    env = dict(os.environ)
    env["SHIMMYLAB_CACHE_DIR"] = str(kernels["cache"])
    env["PYTHONPATH"] = os.pathsep.join([str(SRC_DIR), env.get("PYTHONPATH", "")])
    script = tmp_path / "child.py"
    script.write_text(textwrap.dedent(CHILD).format(source=KERNELS))
    out = subprocess.run(
        [sys.executable, str(script)], env=env, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr
    child = json.loads(out.stdout.strip().splitlines()[-1])
    assert child["hits"] == 1 and child["misses"] == 0
    assert child["warnings"] == []
    assert child["y_end"] == here.y_end.tolist()
