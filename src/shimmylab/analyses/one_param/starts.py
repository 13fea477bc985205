"""The first orbit of an orbit branch and its collocation problem.

An orbit branch starts from a Hopf point of straight rolling (the small orbits born
there), from the last period of a trajectory (e.g. a settled shimmy), or from a point of a
stored orbit branch (:func:`orbit_start`); the collocation problem makes the crossings of a
model's switching surfaces mesh points (:func:`periodic_problem`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.results import SpecialPoint

if TYPE_CHECKING:
    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear


def start_value(start: Any, model: Model, parameter: str, V: float, Fz: float,
                fixed: dict[str, float]) -> float:
    """The value of ``parameter`` at ``start`` (as for :func:`orbit_start`), NaN where it
    is not known."""
    if isinstance(start, SpecialPoint):
        return float(start.values.get(parameter, {"V": V, "Fz": Fz}.get(parameter, 0.0)))
    if hasattr(start, "V") and hasattr(start, "Fz") and hasattr(start, "t"):
        return float({"V": start.V, "Fz": start.Fz}.get(parameter,
                     start.p[model.param_index(parameter)]))
    if isinstance(start, tuple):
        branch, key = start
        i = branch.special(key).index if isinstance(key, str) else int(key)
        return float(branch[parameter][i]) if parameter in branch.columns else float("nan")
    return {"V": V, "Fz": Fz}.get(parameter, fixed.get(parameter, float("nan")))


def orbit_start(model: Model, gear: Gear, c: Any, start: Any, idx: int, n: int,
                parameter: str, V: float, Fz: float, fixed: dict[str, float],
                mode: str | None, ntst: int, ncol: int, amplitude: float) -> tuple:
    """The first orbit of an orbit branch in the parameter of index ``idx``:
    ``(p, u0, direction, problem, mode)``, from a Hopf :class:`SpecialPoint` (a small
    orbit ``amplitude`` off it along the tangent), a trajectory (its last period) or a
    ``(Branch, label_or_index)`` pair of a stored orbit branch."""
    if isinstance(start, SpecialPoint):
        if start.kind != "H":
            raise InputError("start", start.label, "a Hopf point (kind 'H') of an "
                             "equilibrium branch")
        vals = {**{"V": V, "Fz": Fz}, **start.values}
        p = model.param_vector(gear, vals["V"], vals["Fz"],
                               **{k: v for k, v in {**fixed, **vals}.items()
                                  if k not in ("V", "Fz")})
        omega = float(start.data["omega_rad_s"])
        x0 = model.straight_rolling(p)  # the Hopf points are those of straight rolling
        w, vecs = np.linalg.eig(c.jac(x0, p))
        k = int(np.argmin(np.abs(w - 1j * omega)))
        prob = periodic_problem(c, p, idx, n, ntst, ncol, model.norm_weights())
        u0, t0 = prob.from_hopf(x0, omega, vecs[:, k], amplitude)
        return p, u0 + amplitude * t0, t0, prob, mode or start.data.get("mode")
    if hasattr(start, "t") and hasattr(start, "x") and hasattr(start, "p"):  # a Trajectory
        p = np.array(start.p, dtype=float)
        t, x = last_period(start.t, start.x, model)
        prob = periodic_problem(c, p, idx, n, ntst, ncol, model.norm_weights())
        u0 = _solved(prob, prob.from_orbit(t - t[0], x, t[-1] - t[0], p[idx]))
        direction = np.zeros(u0.size)
        direction[-1] = 1.0
        return p, u0, direction, prob, mode or _dominant_group(model, x, p)
    if isinstance(start, tuple) and len(start) == 2:  # (orbit Branch, label or row)
        branch, key = start
        if branch.kind != "periodic":
            raise InputError("start", key, "a point of a periodic-orbit branch")
        i = branch.special(key).index if isinstance(key, str) else int(key)
        # at a fold of cycles (SL) the orbit is singular at fixed parameter: if Newton
        # fails there, start from a neighbouring point of the branch
        rows = [i] + [j for j in (i - 1, i + 1) if 0 <= j < len(branch)]
        for attempt, row in enumerate(rows):
            p = np.array(branch.attrs["parameters"], dtype=float)
            for name in ("V", "Fz"):
                p[model.param_index(name)] = branch[name][row]
            p[model.param_index(branch.parameter)] = branch[branch.parameter][row]
            tau = branch["profile_tau"][row]
            ok = np.isfinite(tau)
            T = float(branch["period_s"][row])
            prob = periodic_problem(c, p, idx, n, ntst, ncol, model.norm_weights())
            try:
                u0 = _solved(prob, prob.from_orbit(tau[ok] * T, branch["profile_x"][row][ok],
                                                   T, p[idx]))
                break
            except InputError:
                if attempt == len(rows) - 1:
                    raise
        direction = np.zeros(u0.size)
        direction[-1] = 1.0
        return p, u0, direction, prob, mode or branch.attrs.get("mode") or None
    raise InputError("start", type(start).__name__, "a Hopf SpecialPoint, a Trajectory or a "
                     "(Branch, label) pair")


def _solved(prob: Any, u0: np.ndarray) -> np.ndarray:
    """The periodic orbit near ``u0`` at its parameter, or bad input if there is none."""
    from shimmylab.numerics.periodic.collocation import ConvergenceError

    try:
        return prob.solve_fixed_parameter(u0)
    except ConvergenceError as err:
        raise InputError("start", "the start orbit", "must be (near) a periodic orbit: "
                         f"Newton did not converge from it ({err})") from None


def periodic_problem(c: Any, p: np.ndarray, idx: int, n: int, ntst: int, ncol: int,
                     weights: np.ndarray | None = None) -> Any:
    """The collocation problem; for a model with kinks the orbit's crossings of the
    switching surfaces are made mesh points at every step, which keeps the order of the
    method and the accuracy of the multipliers (the kink, issue of the tyre model).
    ``weights`` are the model's :meth:`~shimmylab.model.base.Model.norm_weights`."""
    from shimmylab.numerics.periodic.collocation import PeriodicProblem, compiled_collocation

    fast = c.fast  # the compiled kernels: far less overhead per call on small batches
    n_switch = int(np.asarray(fast.switching(np.zeros((1, n)), p)).shape[-1])
    kink = {} if c.smooth else {"adapt_every": 1, "switching": fast.switching}
    return PeriodicProblem(fast.rhs, fast.jac, fast.jac_p, p, idx, n, ntst=ntst, ncol=ncol,
                           state_weights=weights, system=compiled_collocation(c.kernel_module),
                           n_switch=n_switch, **kink)


def last_period(t: np.ndarray, x: np.ndarray, model: Model) -> tuple[np.ndarray, np.ndarray]:
    """One period at the end of a trajectory, between upward zero crossings of the first
    coordinate (interpolated at both ends)."""
    y = x[:, 0] - x[len(x) // 2:, 0].mean()
    up = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    if up.size < 3:
        raise InputError("start", "trajectory", "a trajectory that oscillates: at least three "
                         "periods are needed to take one")
    i0, i1 = up[-2], up[-1]
    seg = slice(i0, i1 + 2)
    return t[seg], x[seg]


def _dominant_group(model: Model, x: np.ndarray, p: np.ndarray) -> str:
    w = model.energy_weights(p)
    energy = {g: float(np.sum(w[list(idx)] * x[:, list(idx)] ** 2))
              for g, idx in model.groups.items() if g in model.oscillatory_groups}
    return max(energy, key=lambda g: energy[g])
