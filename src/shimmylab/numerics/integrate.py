"""Model-agnostic front end of the compiled DOP853 integrator.

A model kernel ``rhs(t, x, p, out)`` (time ``t`` in s; ``x``, ``p``, ``out`` float64 arrays;
writes dx/dt into ``out``) lives as a global numba function in an importable module, usually
one generated with :func:`shimmylab._cache.load_generated`.  :func:`build_solver` combines the
integrator template with an import of that kernel, so that the compiled integration loop is
cached on disk, and :func:`integrate` validates the arguments, runs the loop and wraps the
outcome in an :class:`IntegrationResult`.

Example
-------
>>> kernel = load_generated("model", kernel_source)  # doctest: +SKIP
>>> solver = build_solver(kernel.__name__, "rhs")  # doctest: +SKIP
>>> res = integrate(solver, x0, p, (0.0, 20.0), rtol=1e-8)  # doctest: +SKIP
"""

from __future__ import annotations

import enum
import importlib
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shimmylab._cache import fill_template, load_generated
from shimmylab.errors import InputError

__all__ = [
    "Dop853Tableau",
    "IntegrationResult",
    "SolverStatus",
    "build_solver",
    "dop853_tableau",
    "integrate",
]

_TEMPLATE = "_dop853_template.py"
_DOTTED = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_SOLVERS: dict[tuple[str, str], Callable[..., Any]] = {}

RTOL_MIN = 1e-13
RTOL_MAX = 1e-1
DEFAULT_ATOL = 1e-12
DEFAULT_N_EVAL = 1001


class SolverStatus(enum.Enum):
    """Outcome of an integration; ``message`` says what to change when it failed."""

    SUCCESS = 0
    MAX_STEPS = 1
    STEP_TOO_SMALL = 2
    NOT_FINITE = 3

    @property
    def message(self) -> str:
        """A one-line explanation with the remedy."""
        return _MESSAGES[self]


_MESSAGES = {
    SolverStatus.SUCCESS: "the integration reached the end of t_span",
    SolverStatus.MAX_STEPS: (
        "the integrator took max_steps steps before the end of t_span; "
        "increase max_steps or loosen rtol/atol"
    ),
    SolverStatus.STEP_TOO_SMALL: (
        "the step size fell below 10*eps*|t|: the solution probably blows up or the model is "
        "discontinuous there; check the model and parameters near t_reached, or loosen rtol/atol"
    ),
    SolverStatus.NOT_FINITE: (
        "the state or its derivative became NaN or infinite; check the initial state, the "
        "parameters and the model equations near t_reached"
    ),
}


@dataclass(frozen=True, eq=False)
class IntegrationResult:
    """Result of :func:`integrate`.

    Attributes
    ----------
    t : ndarray, shape (m,)
        Output times in s.
    y : ndarray, shape (m, n)
        State at ``t``; rows after ``t_reached`` are NaN when the integration failed.
    status : SolverStatus
        Outcome.
    t_reached : float
        Time in s up to which the integration got (the end of ``t_span`` on success).
    y_end : ndarray, shape (n,)
        State at ``t_reached``.
    nfev : int
        Number of right-hand-side evaluations.
    n_accept, n_reject : int
        Numbers of accepted and rejected steps.
    """

    t: NDArray[np.float64]
    y: NDArray[np.float64]
    status: SolverStatus
    t_reached: float
    y_end: NDArray[np.float64]
    nfev: int
    n_accept: int
    n_reject: int

    @property
    def success(self) -> bool:
        """Whether the integration reached the end of ``t_span``."""
        return self.status is SolverStatus.SUCCESS

    @property
    def message(self) -> str:
        """The status message; for failures it includes ``t_reached``."""
        if self.success:
            return self.status.message
        return f"{self.status.message} (stopped at t = {self.t_reached:.9g} s)"


@dataclass(frozen=True, eq=False)
class Dop853Tableau:
    """Coefficients of DOP853 as compiled into the integrator (1-based stage i is index i-1).

    Attributes
    ----------
    c : ndarray, shape (16,)
        Nodes; stages 13-16 are the FSAL stage ``f(t + h, y1)`` and the three extra stages of
        the dense output.
    a : ndarray, shape (16, 16)
        Stage coefficients (strictly lower triangular); row 13 equals ``b``.
    b : ndarray, shape (12,)
        Weights of the 8th-order solution.
    e5, e3 : ndarray, shape (12,)
        Weights of the 5th- and 3rd-order error estimates (differences of two solutions).
    d : ndarray, shape (4, 16)
        Dense-output coefficients (rows 4-7 of DOP853's CONTD8).
    """

    c: NDArray[np.float64]
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    e5: NDArray[np.float64]
    e3: NDArray[np.float64]
    d: NDArray[np.float64]


def dop853_tableau() -> Dop853Tableau:
    """Return the DOP853 coefficients exactly as the compiled integrator uses them."""
    tpl = importlib.import_module("shimmylab.numerics._dop853_template")
    names = vars(tpl)
    c = np.zeros(16)
    a = np.zeros((16, 16))
    b = np.zeros(12)
    e5 = np.zeros(12)
    e3 = np.zeros(12)
    d = np.zeros((4, 16))
    for name, value in names.items():
        if m := re.fullmatch(r"C(\d+)", name):
            c[int(m[1]) - 1] = value
        elif m := re.fullmatch(r"A(\d+)_(\d+)", name):
            a[int(m[1]) - 1, int(m[2]) - 1] = value
        elif m := re.fullmatch(r"B(\d+)", name):
            b[int(m[1]) - 1] = value
        elif m := re.fullmatch(r"E([53])_(\d+)", name):
            (e5 if m[1] == "5" else e3)[int(m[2]) - 1] = value
        elif m := re.fullmatch(r"D([4-7])_(\d+)", name):
            d[int(m[1]) - 4, int(m[2]) - 1] = value
    a[12, :12] = b
    return Dop853Tableau(c=c, a=a, b=b, e5=e5, e3=e3, d=d)


def solver_source(kernel_module: str, rhs_name: str = "rhs") -> str:
    """The source of the integrator module for a kernel ``kernel_module.rhs_name``."""
    return fill_template("shimmylab.numerics", _TEMPLATE, "rhs",
                         f"from {kernel_module} import {rhs_name} as _rhs\n")


def build_solver(kernel_module: str, rhs_name: str = "rhs") -> Callable[..., Any]:
    """Return the compiled ``dop853_solve`` for the kernel ``kernel_module.rhs_name``.

    The integrator template is combined with ``from kernel_module import rhs_name as _rhs``,
    written to the cache folder and imported, so its machine code is cached on disk by numba.
    The result is memoised per ``(kernel_module, rhs_name)``.

    Parameters
    ----------
    kernel_module
        Importable module name holding the kernel, e.g. the ``__name__`` of a module returned by
        :func:`shimmylab._cache.load_generated` (it must be loaded before this call).
    rhs_name
        Name of the ``@njit(cache=True)`` kernel ``rhs(t, x, p, out)`` in that module.

    Returns
    -------
    callable
        The numba dispatcher ``dop853_solve``; pass it to :func:`integrate`.
    """
    key = (kernel_module, rhs_name)
    if key in _SOLVERS:
        return _SOLVERS[key]
    if not _DOTTED.fullmatch(kernel_module):
        raise InputError("kernel_module", kernel_module, "a dotted Python module name")
    if not _IDENT.fullmatch(rhs_name):
        raise InputError("rhs_name", rhs_name, "a Python identifier")
    try:
        module = importlib.import_module(kernel_module)
    except ImportError as exc:
        raise InputError(
            "kernel_module", kernel_module, f"an importable (already loaded) module ({exc})"
        ) from exc
    if not callable(getattr(module, rhs_name, None)):
        raise InputError("rhs_name", rhs_name, f"a function defined in {kernel_module}")
    generated = load_generated(f"dop853_{rhs_name}", solver_source(kernel_module, rhs_name))
    solver: Callable[..., Any] = generated.dop853_solve
    _SOLVERS[key] = solver
    return solver


def _float_vector(name: str, value: ArrayLike, *, allow_empty: bool) -> NDArray[np.float64]:
    try:
        arr = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(name, value, "a 1-D array of real numbers") from exc
    if arr.ndim != 1 or (arr.size == 0 and not allow_empty):
        raise InputError(name, value, "a 1-D array" if allow_empty else "a non-empty 1-D array")
    if not np.isfinite(arr).all():
        raise InputError(name, value, "finite values (no NaN or inf)")
    return arr


def integrate(
    solver: Callable[..., Any],
    x0: ArrayLike,
    p: ArrayLike,
    t_span: Sequence[float],
    t_eval: ArrayLike | None = None,
    rtol: float = 1e-8,
    atol: float | ArrayLike | None = None,
    h0: float = 0.0,
    max_steps: int = 1_000_000,
) -> IntegrationResult:
    """Integrate ``dx/dt = rhs(t, x, p)`` over ``t_span`` with a solver from :func:`build_solver`.

    Parameters
    ----------
    solver
        The compiled integrator returned by :func:`build_solver`.
    x0
        Initial state, shape (n,).
    p
        Parameter vector passed to the kernel, shape (k,) (may be empty).
    t_span
        ``(t0, t1)`` in s with ``t1 > t0``.
    t_eval
        Output times in s, non-decreasing within ``[t0, t1]``.  Values between steps come from
        the 7th-order dense output.  Default: 1001 equally spaced times from ``t0`` to ``t1``.
        Pass ``[t1]`` if only the final state is wanted (cheapest).
    rtol
        Relative tolerance in ``[1e-13, 1e-1]``.
    atol
        Absolute tolerance, a positive scalar or one positive value per state component, in the
        units of the state.  Default ``1e-12`` for every component.
    h0
        First step in s; ``h0 <= 0`` (default) chooses it automatically.
    max_steps
        Largest number of attempted steps (accepted plus rejected), at least 1.

    Returns
    -------
    IntegrationResult
        Check ``result.success``; on failure ``result.message`` says what to change.

    Raises
    ------
    InputError
        If an argument is out of range.
    """
    x0_arr = _float_vector("x0", x0, allow_empty=False)
    p_arr = _float_vector("p", p, allow_empty=True)
    n = x0_arr.size

    try:
        t0, t1 = (float(v) for v in t_span)
    except (TypeError, ValueError) as exc:
        raise InputError("t_span", t_span, "a pair (t0, t1) of times in s") from exc
    if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
        raise InputError("t_span", t_span, "finite times (t0, t1) in s with t1 > t0")

    if t_eval is None:
        t_eval_arr = np.linspace(t0, t1, DEFAULT_N_EVAL)
    else:
        t_eval_arr = _float_vector("t_eval", t_eval, allow_empty=True)
        if t_eval_arr.size and (
            t_eval_arr[0] < t0 or t_eval_arr[-1] > t1
            or (t_eval_arr.size > 1 and (t_eval_arr[1:] < t_eval_arr[:-1]).any())
        ):
            raise InputError("t_eval", t_eval, f"non-decreasing times within [{t0}, {t1}] s")

    try:
        rtol_f = float(rtol)
    except (TypeError, ValueError) as exc:
        raise InputError("rtol", rtol, f"a number in [{RTOL_MIN:g}, {RTOL_MAX:g}]") from exc
    if not RTOL_MIN <= rtol_f <= RTOL_MAX:
        raise InputError("rtol", rtol, f"a number in [{RTOL_MIN:g}, {RTOL_MAX:g}]")

    atol_value = DEFAULT_ATOL if atol is None else atol
    atol_arr = _float_vector("atol", np.atleast_1d(atol_value), allow_empty=False)
    if atol_arr.size == 1:
        atol_arr = np.full(n, atol_arr[0])
    if atol_arr.size != n or (atol_arr <= 0).any():
        raise InputError("atol", atol, f"a positive scalar or {n} positive values")

    try:
        h0_f = float(h0)
    except (TypeError, ValueError) as exc:
        raise InputError("h0", h0, "a step in s (<= 0 for automatic)") from exc
    if not np.isfinite(h0_f):
        raise InputError("h0", h0, "a finite step in s (<= 0 for automatic)")

    if isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer):
        raise InputError("max_steps", max_steps, "an integer >= 1")
    if max_steps < 1:
        raise InputError("max_steps", max_steps, "an integer >= 1")

    y, status, t_reached, y_end, nfev, n_accept, n_reject = solver(
        x0_arr, p_arr, t0, t1, t_eval_arr, rtol_f, atol_arr, h0_f, int(max_steps)
    )
    return IntegrationResult(
        t=t_eval_arr,
        y=y,
        status=SolverStatus(int(status)),
        t_reached=float(t_reached),
        y_end=y_end,
        nfev=int(nfev),
        n_accept=int(n_accept),
        n_reject=int(n_reject),
    )
