"""Branches of equilibria in one parameter (paper Fig. 2).

:func:`equilibrium_branch` follows an equilibrium (straight rolling by default) in any
parameter and labels its Hopf points (with frequency, mode and first Lyapunov coefficient),
folds and branch points.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.one_param.inputs import (
    check_parameter,
    check_range,
    followed,
    mu_scale,
)
from shimmylab.analyses.one_param.special import (
    next_label,
    operating_values,
    previous_regular,
    stability_change,
    without_nearest,
)
from shimmylab.analyses.simulation import default_model
from shimmylab.kinds import BranchKind, PointKind
from shimmylab.model.params import OPERATING_SPECS, Gear, default_gear
from shimmylab.numerics.continuation.core import Settings
from shimmylab.numerics.continuation.equilibria import EquilibriumProblem, equilibrium_tests
from shimmylab.numerics.continuation.problem import named_part
from shimmylab.progress import Progress
from shimmylab.results import Branch, SpecialPoint, mark_located

if TYPE_CHECKING:
    from shimmylab.model.base import Model


def equilibrium_branch(
    model: Model | None = None,
    gear: Gear | None = None,
    parameter: str = "V",
    start: float = 0.5,
    stop: float = 180.0,
    *,
    V: float = 40.0,
    Fz: float = 150e3,
    x0: np.ndarray | None = None,
    settings: Settings | None = None,
    on_progress: Progress | None = None,
    counts: dict[str, int] | None = None,
    fixed: dict[str, float] | None = None,
) -> Branch:
    """Continue an equilibrium in one parameter and label its special points.

    Parameters
    ----------
    model, gear
        Default: the Thota (2009) model with the Table 1 gear.
    parameter
        The continued parameter (any of ``model.parameters``), continued from ``start`` to
        ``stop`` (SI units).
    V, Fz
        Operating point, m/s and N (the continued one is overridden by ``start``).
    x0
        Equilibrium at the start; default straight rolling, solved for by the model
        (:meth:`~shimmylab.model.base.Model.straight_rolling`).
    fixed
        Other parameters to override, SI.
    """
    from shimmylab.analyses.stability import hopf_mode, order_modes
    from shimmylab.numerics.normal_forms import lyapunov_at

    model = model or default_model()
    gear = gear or default_gear(model)
    check_parameter(model, parameter)
    start, stop = check_range(parameter, start, stop)
    ops = {"V": V, "Fz": Fz}
    ops[parameter] = start
    overrides = dict(fixed or {})
    if parameter not in ("V", "Fz"):
        overrides[parameter] = start
    for k, v in ops.items():
        if k != parameter:
            OPERATING_SPECS[k].check(v)
    p0 = model.param_vector(gear, ops["V"], ops["Fz"], **overrides)
    c = model.compiled()
    idx = model.param_index(parameter)
    n = model.n_states
    fast = c.fast  # the compiled kernels (single points)
    problem = EquilibriumProblem(fast.rhs, fast.jac, fast.jac_p, p0, idx, n)
    x_start = model.straight_rolling(p0) if x0 is None else np.asarray(x0, float)
    u0 = np.concatenate([x_start, [start]])
    direction = np.zeros(n + 1)
    direction[-1] = np.sign(stop - start)

    def observe(u: np.ndarray, t: np.ndarray) -> dict[str, Any]:
        p = problem.params(named_part(problem, u, "parameters")[0])
        jx = fast.jac(named_part(problem, u, "state"), p)
        bordered = np.vstack([problem.jacobian(u), t[None, :]])
        lam = np.linalg.eigvals(jx)
        return {"tests": equilibrium_tests(jx, bordered), "eigenvalues": lam, "p": p,
                "stable": bool(np.all(lam.real < 0)), "n_unstable": int(np.sum(lam.real > 0))}

    run = followed(problem, u0, _default_settings(parameter, start, stop, settings), observe,
                   name="x0", direction=direction, both_sides=False, on_progress=on_progress,
                   what=parameter).forward
    points = run.points

    specials: list[SpecialPoint] = []
    counts = {} if counts is None else counts
    for i, pt in enumerate(points):
        event = pt.data.get("event")
        if event is None:
            continue
        p = pt.data["p"]
        before = bool(previous_regular(points, i).data["stable"])
        lam_all = pt.data["eigenvalues"]
        values = operating_values(model, p)
        values[parameter] = float(named_part(problem, pt.u, "parameters")[0])
        if event == "hopf":
            lam = pt.data["eigenvalues"]
            crit = int(np.argmin(np.abs(lam.real) + np.where(lam.imag > 0, 0.0, np.inf)))
            if not (lam[crit].imag > 0 and abs(lam[crit].real) < 1e-6 * abs(lam[crit])):
                continue  # a neutral saddle, not a Hopf point
            omega = float(lam[crit].imag)
            x_here = named_part(problem, pt.u, "state")
            if _on_straight_rolling(model, x_here, p):  # the name of the Hopf curve
                mode = hopf_mode(model, p, omega)[0]
            else:
                w_all, vecs = np.linalg.eig(fast.jac(named_part(problem, pt.u, "state"), p))
                named = order_modes(model, w_all, vecs, p)
                j = int(np.argmin(np.abs(named.eigenvalues - lam[crit])))
                mode = named.labels[named.codes[j]].rstrip("*")
            nf = lyapunov_at(model, p, named_part(problem, pt.u, "state"), omega)
            rest = without_nearest(lam_all, [1j * omega, -1j * omega])
            specials.append(SpecialPoint(
                PointKind.H, next_label("H", mode, counts), i, values, 2 * np.pi / omega,
                stability_change(before, bool(np.all(rest.real < 0))),
                {"mode": mode, "l1": nf.l1, "criticality": nf.criticality,
                 "omega_rad_s": omega}))
        elif event == "fold":
            if any(p2.data.get("event") == "bp" and abs(values[parameter] - float(
                    named_part(problem, p2.u, "parameters")[0]))
                   < 1e-6 * mu_scale(parameter) for p2 in points):
                continue  # det f_x vanishes at a branch point too: that one is the BP
            rest = without_nearest(lam_all, [0.0])
            specials.append(SpecialPoint(PointKind.LP, next_label("LP", None, counts), i, values,
                                         stability=stability_change(
                                             before, bool(np.all(rest.real < 0)))))
        elif event == "bp":
            rest = without_nearest(lam_all, [0.0])
            specials.append(SpecialPoint(PointKind.BP, next_label("BP", None, counts), i, values,
                                         stability=stability_change(
                                             before, bool(np.all(rest.real < 0)))))
    cols = {
        parameter: np.array([named_part(problem, pt.u, "parameters")[0] for pt in points]),
        "x": np.array([named_part(problem, pt.u, "state") for pt in points]),
        "eigenvalues": np.array([pt.data["eigenvalues"] for pt in points]),
        "stable": np.array([pt.data["stable"] for pt in points]),
        "n_unstable": np.array([pt.data["n_unstable"] for pt in points]),
        "arclength": np.cumsum([pt.ds for pt in points]),
    }
    for name in ("V", "Fz"):
        cols[name] = np.array([pt.data["p"][model.param_index(name)] for pt in points])
    assert run.stop is not None
    mark_located(specials, points)
    return Branch(BranchKind.EQUILIBRIUM, model.name, gear.name, parameter, cols, specials,
                  run.stop.value, run.stop.message)


def _on_straight_rolling(model: Model, x: np.ndarray, p: np.ndarray) -> bool:
    """Whether the equilibrium ``x`` at ``p`` is the model's straight rolling x*(p)."""
    if not np.any(x):
        return True  # x = 0 (straight rolling of the 2009 model) needs no solve
    try:
        rest = model.straight_rolling(p)
    except RuntimeError:
        return False
    return bool(np.all(np.abs(x - rest) <= 1e-8 * (1.0 + np.abs(rest))))


def _default_settings(name: str, start: float, stop: float,
                      settings: Settings | None) -> Settings:
    span = abs(stop - start) / mu_scale(name)
    base = settings or Settings(ds=span / 100, ds_max=span / 25, ds_min=span * 1e-9)
    return replace(base, mu_min=min(start, stop), mu_max=max(start, stop),
                   mu_scale=mu_scale(name))
