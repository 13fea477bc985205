"""Periodic orbits and Floquet multipliers by single shooting.

An independent check of the multipliers computed elsewhere (e.g. by collocation): the
monodromy matrix of a periodic orbit ``x(t + T) = x(t)`` of ``dx/dt = f(x, p)`` is the
fundamental matrix ``Φ(T)`` of the variational equations

    dΦ/dt = f_x(x(t), p) Φ,   Φ(0) = I,

integrated together with the state (Hairer, Nørsett & Wanner, *Solving ODEs I*, Sect. I.14;
Seydel, *Practical Bifurcation and Stability Analysis*, 3rd ed., Sect. 7.1-7.3).  Its
eigenvalues are the Floquet multipliers; one of them is 1 (the flow direction ``f(x(0))``
is mapped to itself), the orbit is stable if all others lie inside the unit circle.

The augmented system of dimension ``n + n²`` is integrated by the compiled DOP853 integrator
of :mod:`shimmylab.numerics.integrate`.  Its kernel is generated once per model as a small
module that imports the model's scalar kernels ``rhs_k`` and ``jac_k`` and forms ``J Φ`` in
plain loops; numba caches the compiled kernel and integration loop on disk, so after the
first call a monodromy matrix of the 5-state model costs about a millisecond.  The state
``x`` and ``Φ`` are stored as ``y = (x, Φ.ravel())`` (``Φ`` row-major).  The same
tolerances apply to all components; ``Φ`` starts at ``I`` and its entries are O(1) or larger
along the orbit, so a pure relative tolerance with a tiny absolute floor is appropriate.

Periodic orbits are found by Newton's method on the ``n + 1`` unknowns ``(x0, T)``:

    x(T; x0) − x0 = 0,   <f(x_ref), x0 − x_ref> = 0,

where the second (phase) condition fixes the point on the orbit to the hyperplane through the
initial guess ``x_ref`` normal to the flow there.  The Newton matrix is the bordered matrix
``[[Φ(T) − I, f(x(T))], [f(x_ref)ᵀ, 0]]``, nonsingular when the trivial multiplier is simple.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shimmylab.errors import InputError

if TYPE_CHECKING:
    from shimmylab.model.base import Model

__all__ = [
    "ShootingError",
    "flow_with_monodromy",
    "orbit_states",
    "monodromy",
    "periodic_orbit_by_shooting",
    "shooting_multipliers",
]

DEFAULT_ATOL = 1e-14
"""Absolute tolerance floor for the augmented system (state units / dimensionless for Φ)."""

_SOLVERS: dict[str, Callable[..., Any]] = {}


class ShootingError(RuntimeError):
    """The integration failed or Newton's method did not converge; the message says why."""


def variational_source(kernel_module: str, n: int) -> str:
    """Source of the module holding the kernel ``variational(t, y, p, out)`` for a model
    whose scalar kernels ``rhs_k`` and ``jac_k`` live in ``kernel_module`` (n states)."""
    m = n + n * n
    return f'''"""Variational equations for the kernels of {kernel_module} (generated)."""

import numpy as np
from numba import njit

from {kernel_module} import jac_k as _jac
from {kernel_module} import rhs_k as _rhs


@njit(cache=True)
def variational(t, y, p, out):
    """y = (x, Phi.ravel()) with {n} states: dx/dt = f(x, p), dPhi/dt = f_x(x, p) Phi."""
    x = y[:{n}]
    _rhs(t, x, p, out[:{n}])
    jac = np.empty(({n}, {n}))
    _jac(t, x, p, jac)
    for i in range({n}):
        for k in range({n}):
            s = 0.0
            for j in range({n}):
                s += jac[i, j] * y[{n} + j * {n} + k]
            out[{n} + i * {n} + k] = s


N_STATES = {n}
N_AUGMENTED = {m}
'''


def _solver(model: Model) -> Callable[..., Any]:
    """The compiled DOP853 integrator of the model's augmented system (memoised)."""
    from shimmylab._cache import load_generated
    from shimmylab.numerics.integrate import build_solver

    kernel_module = model.compiled().kernel_module
    if kernel_module not in _SOLVERS:
        module = load_generated(f"variational_{model.ident}",
                                variational_source(kernel_module, model.n_states))
        _SOLVERS[kernel_module] = build_solver(module.__name__, "variational")
    return _SOLVERS[kernel_module]


def _check_inputs(model: Model, p: ArrayLike, x0: ArrayLike, T: float
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    n = model.n_states
    p_arr = np.asarray(p, dtype=float)
    if p_arr.shape != (model.n_params,) or not np.isfinite(p_arr).all():
        raise InputError("p", f"<array of shape {p_arr.shape}>",
                         f"one finite parameter vector of shape ({model.n_params},)")
    x_arr = np.asarray(x0, dtype=float)
    if x_arr.shape != (n,) or not np.isfinite(x_arr).all():
        raise InputError("x0", x0, f"{n} finite numbers")
    try:
        T_f = float(T)
    except (TypeError, ValueError) as exc:
        raise InputError("T", T, "a finite time > 0 s") from exc
    if not (np.isfinite(T_f) and T_f > 0):
        raise InputError("T", T, "a finite time > 0 s")
    return p_arr, x_arr, T_f


def flow_with_monodromy(
    model: Model,
    p: ArrayLike,
    x0: ArrayLike,
    T: float,
    rtol: float = 1e-11,
    atol: float = DEFAULT_ATOL,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The state ``x(T)`` and the fundamental matrix ``Φ(T) = ∂x(T)/∂x0``.

    Parameters are as in :func:`monodromy`.

    Returns
    -------
    xT : ndarray, shape (n,)
    Phi : ndarray, shape (n, n)

    Raises
    ------
    ShootingError
        If the integration does not reach ``T``.
    """
    from shimmylab.numerics.integrate import integrate

    p_arr, x_arr, T_f = _check_inputs(model, p, x0, T)
    n = model.n_states
    y0 = np.concatenate([x_arr, np.eye(n).ravel()])
    res = integrate(_solver(model), y0, p_arr, (0.0, T_f), t_eval=np.array([T_f]),
                    rtol=rtol, atol=atol)
    if not res.success:
        raise ShootingError(f"variational integration failed: {res.message}")
    y = res.y_end
    return y[:n].copy(), y[n:].reshape(n, n).copy()


def orbit_states(model: Model, p: ArrayLike, x0: ArrayLike, t: ArrayLike,
                 rtol: float = 1e-11) -> NDArray[np.float64]:
    """States at the times ``t`` (s, from 0, non-decreasing) of the solution from ``x0``,
    shape (len(t), n): e.g. one period of an orbit found by shooting, sampled."""
    from shimmylab.numerics.integrate import build_solver, integrate

    c = model.compiled()
    times = np.asarray(t, dtype=float)
    res = integrate(build_solver(c.kernel_module, "rhs_fast_k"), np.asarray(x0, dtype=float),
                    _extended(c, np.asarray(p, dtype=float)), (0.0, float(times[-1])),
                    t_eval=times, rtol=rtol)
    if not res.success:
        raise ShootingError(f"integration along the orbit failed: {res.message}")
    return np.asarray(res.y)


_EXTENDED: dict[str, tuple[bytes, NDArray[np.float64]]] = {}


def _extended(c: Any, p: NDArray[np.float64]) -> NDArray[np.float64]:
    """The compiled right-hand side's extended parameter vector of ``p``, remembered for the
    last ``p`` of each model (callers integrate many times at one parameter vector, and the
    extension costs as much as a short integration)."""
    key = p.tobytes()
    last = _EXTENDED.get(c.kernel_module)
    if last is None or last[0] != key:
        last = (key, np.asarray(c.module.rhs_extend(p), dtype=float))
        _EXTENDED[c.kernel_module] = last
    return last[1]


def monodromy(
    model: Model,
    p: ArrayLike,
    x0: ArrayLike,
    T: float,
    rtol: float = 1e-11,
    atol: float = DEFAULT_ATOL,
) -> NDArray[np.float64]:
    """Fundamental matrix ``Φ(T)`` of the variational equations along the orbit from ``x0``.

    For a periodic orbit through ``x0`` with period ``T`` this is the monodromy matrix.

    Parameters
    ----------
    model
        The model (its compiled kernels ``rhs_k`` and ``jac_k`` are used).
    p
        Parameter vector, shape (n_params,).
    x0
        Initial state, shape (n,).
    T
        Integration time (the period), s.
    rtol, atol
        Tolerances of DOP853 for the augmented ``n + n²`` system.

    Returns
    -------
    ndarray, shape (n, n)
    """
    return flow_with_monodromy(model, p, x0, T, rtol=rtol, atol=atol)[1]


def shooting_multipliers(
    model: Model,
    p: ArrayLike,
    x0: ArrayLike,
    T: float,
    rtol: float = 1e-11,
    atol: float = DEFAULT_ATOL,
) -> NDArray[np.complex128]:
    """Eigenvalues of :func:`monodromy`, sorted by decreasing modulus, shape (n,)."""
    w = np.linalg.eigvals(monodromy(model, p, x0, T, rtol=rtol, atol=atol)).astype(complex)
    return w[np.argsort(-np.abs(w), kind="stable")]


def periodic_orbit_by_shooting(
    model: Model,
    p: ArrayLike,
    x0_guess: ArrayLike,
    T_guess: float,
    tol: float = 1e-10,
    *,
    max_iter: int = 30,
    rtol: float = 1e-12,
    atol: float = DEFAULT_ATOL,
) -> tuple[NDArray[np.float64], float, NDArray[np.complex128]]:
    """A periodic orbit by Newton's method on ``x(T; x0) = x0`` with a phase condition.

    Parameters
    ----------
    model
        The model.
    p
        Parameter vector, shape (n_params,).
    x0_guess
        A point near the orbit, shape (n,), e.g. a state of a settled simulation.  It is also
        the reference point of the phase condition ``<f(x0_guess), x0 − x0_guess> = 0``.
    T_guess
        Estimate of the period, s.
    tol
        Convergence threshold on the residual: Newton stops when
        ``‖x(T) − x0‖∞ <= tol * ‖x0‖∞`` (maximum norm over the components, in the units of
        the state).  The phase condition holds exactly after the first step, and a small
        residual bounds the errors of ``T`` (through ``f``) and of ``x0`` (through
        ``Φ − I`` off the flow direction).  Because the integration is deterministic, the
        shooting map is resolved to near rounding and residuals of 1e-14 relative are
        typically reached; loosen ``tol`` if the orbit is very unstable.
    max_iter
        Largest number of Newton steps.
    rtol, atol
        Integration tolerances of the shooting (see :func:`monodromy`).

    Returns
    -------
    x0 : ndarray, shape (n,)
        A point of the orbit (on the phase hyperplane).
    T : float
        The period, s.
    multipliers : ndarray, complex, shape (n,)
        Floquet multipliers (eigenvalues of the monodromy matrix at the converged orbit),
        sorted by decreasing modulus.

    Raises
    ------
    ShootingError
        If Newton's method does not converge (e.g. the guess converges to an equilibrium, or
        the trivial multiplier is not simple), or an integration fails.
    """
    p_arr, x_ref, T = _check_inputs(model, p, x0_guess, T_guess)
    if not (np.isfinite(tol) and 0 < tol < 1):
        raise InputError("tol", tol, "a number in (0, 1)")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int | np.integer) or max_iter < 1:
        raise InputError("max_iter", max_iter, "an integer >= 1")
    n = model.n_states
    rhs = model.compiled().rhs
    f_ref = np.asarray(rhs(x_ref, p_arr), dtype=float)
    if not np.any(f_ref != 0):
        raise ShootingError("x0_guess is an equilibrium (f = 0): no phase condition can be set")
    x = x_ref.copy()
    last = "no Newton step taken"
    for it in range(int(max_iter) + 1):
        xT, Phi = flow_with_monodromy(model, p_arr, x, T, rtol=rtol, atol=atol)
        r = xT - x
        res_norm = float(np.max(np.abs(r)))
        if res_norm <= tol * float(np.max(np.abs(x))):
            break
        if it == max_iter:
            raise ShootingError(f"Newton's method did not converge in {max_iter} steps "
                                f"(residual {res_norm:.3g}; {last})")
        jac = np.zeros((n + 1, n + 1))
        jac[:n, :n] = Phi - np.eye(n)
        jac[:n, n] = rhs(xT, p_arr)
        jac[n, :n] = f_ref
        rhs_vec = -np.concatenate([r, [float(f_ref @ (x - x_ref))]])
        try:
            step = np.linalg.solve(jac, rhs_vec)
        except np.linalg.LinAlgError as exc:
            raise ShootingError("singular Newton matrix: the trivial multiplier is not simple "
                                "or the orbit collapsed to an equilibrium") from exc
        if not np.all(np.isfinite(step)):
            raise ShootingError("Newton step not finite")
        x = x + step[:n]
        T = T + float(step[n])
        if not T > 0:
            raise ShootingError(f"the period became non-positive ({T:g} s); improve T_guess")
        last = f"last correction {np.max(np.abs(step[:n])):.3g} (state), {step[n]:.3g} s"
    if float(np.max(np.abs(rhs(x, p_arr)))) <= 1e-8 * float(np.max(np.abs(f_ref))):
        raise ShootingError("converged to an equilibrium, not a periodic orbit")
    Phi = flow_with_monodromy(model, p_arr, x, T, rtol=rtol, atol=atol)[1]
    w = np.linalg.eigvals(Phi).astype(complex)
    return x, T, w[np.argsort(-np.abs(w), kind="stable")]
