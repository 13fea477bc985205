"""Criticality of the torus bifurcations along a torus curve (beyond the paper).

:func:`torus_criticality` evaluates the coefficient d of
:mod:`~shimmylab.numerics.neimark_sacker` along a torus curve and places the points where
it changes sign (CH), each located by Brent's method on the shooting system.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from shimmylab.analyses.one_param import mu_scale
from shimmylab.analyses.simulation import default_model
from shimmylab.analyses.two_param.plane import END_RADIUS, ends_of
from shimmylab.errors import InputError
from shimmylab.kinds import PointKind, point_label
from shimmylab.model.params import Gear, default_gear
from shimmylab.numerics.continuation.core import Settings
from shimmylab.results import Branch, SpecialPoint

if TYPE_CHECKING:
    from shimmylab.model.base import Model


def torus_criticality(model: Model | None, gear: Gear | None, curve: Branch, *,
                      every: int = 1, resonance_gap: float = 0.05) -> Branch:
    """Criticality of the torus bifurcations along a torus curve (beyond the paper, which
    leaves it open): the coefficient d of :mod:`~shimmylab.numerics.neimark_sacker` at
    every ``every``-th point, in states scaled by the orbit's size (only its sign is
    intrinsic; d < 0 supercritical).  Points within ``resonance_gap`` of a strong resonance
    in κ = cos θ (where the normal form does not apply) or within two ``END_RADIUS`` of an
    end at a codimension-two point (orbits too small to difference) are skipped.  Where d
    changes sign between two evaluated points a special point ``CH`` is placed by linear
    interpolation — unless a third multiplier passes 1 between them (the torus curve
    crossing a fold of the same orbits, an LPNS point, where d has a pole; points with
    that multiplier within 1e-3 of 1 are skipped too).  Returns the curve with the column
    ``torus_d`` (NaN where skipped).
    """
    from shimmylab.numerics.neimark_sacker import torus_coefficient_at

    model = model or default_model()
    gear = gear or default_gear(model)
    if curve.kind != "torus":
        raise InputError("curve", curve.kind, "a torus curve from torus_curve()")
    p1, p2 = (str(x) for x in curve.attrs["params"])  # type: ignore[attr-defined]
    d = np.full(len(curve), np.nan)
    kappa = np.asarray(curve["kappa"])
    far = np.array([all(np.hypot((curve[p1][k] - e[p1]) / mu_scale(p1),
                                 (curve[p2][k] - e[p2]) / mu_scale(p2)) > 2 * END_RADIUS
                        for e in ends_of(curve)) for k in range(len(curve))])
    gap = np.min(np.abs(kappa[:, None] - np.array([1.0, -1.0, -0.5, 0.0])[None, :]), axis=1)
    fold = np.asarray(curve["fold_multiplier_minus_1"])
    for k in range(0, len(curve), max(1, every)):
        if not far[k] or gap[k] < resonance_gap or abs(fold[k]) < 1e-3:
            continue
        p = model.param_vector(gear, curve["V"][k], curve["Fz"][k],
                               **{q: float(curve[q][k]) for q in (p1, p2)
                                  if q not in ("V", "Fz")})
        try:
            d[k] = torus_coefficient_at(model, p, curve["x0"][k], curve["period_s"][k],
                                        curve["max_abs"][k]).d
        except (ValueError, RuntimeError):
            continue
    cols = dict(curve.columns)
    cols["torus_d"] = d
    specials = [sp for sp in curve.special_points if sp.kind != "CH"]
    done = np.nonzero(np.isfinite(d))[0]
    counts: dict[str, int] = {}
    for i, j in zip(done[:-1], done[1:], strict=False):
        # a sign change across a fold (another multiplier through 1, an LPNS point) is a
        # pole of d, not a change of criticality
        if d[i] * d[j] < 0 and fold[i] * fold[j] > 0:
            values, period, d0 = _locate_criticality_change(model, gear, curve, int(i),
                                                            int(j), d[i], d[j])
            specials.append(SpecialPoint(PointKind.CH, point_label("CH", counts), int(i),
                                         values, period, data={"d_before": float(d[i]),
                                                               "d_after": float(d[j]),
                                                               "d": d0}))
    specials.sort(key=lambda sp: sp.index)
    return dataclasses.replace(curve, columns=cols, special_points=specials)


def _locate_criticality_change(model: Model, gear: Gear, curve: Branch, i: int, j: int,
                               d_i: float, d_j: float) -> tuple[dict[str, float], float,
                                                                float]:
    """The point between curve points i and j where the torus coefficient d vanishes: Brent's
    method (scipy) on the chord parameter w ∈ [0, 1], each trial point corrected onto the
    curve by Newton's method on the shooting system normal to the chord.  Falls back to
    linear interpolation (with d = NaN) if a correction fails."""
    from scipy.optimize import brentq

    from shimmylab.numerics.continuation.core import NewtonFailure, correct
    from shimmylab.numerics.continuation.cycle_curve import CycleCurveProblem
    from shimmylab.numerics.neimark_sacker import torus_coefficient_at

    p1, p2 = (str(x) for x in curve.attrs["params"])  # type: ignore[attr-defined]
    n = model.n_states
    i1, i2 = model.param_index(p1), model.param_index(p2)
    p = model.param_vector(gear, curve["V"][i], curve["Fz"][i],
                           **{q: float(curve[q][i]) for q in (p1, p2)
                              if q not in ("V", "Fz")})
    prob = CycleCurveProblem(model, p, (i1, i2), curve["max_abs"][i], mu_scale(p1), "torus")

    def point(k: int) -> np.ndarray:
        return np.concatenate([curve["x0"][k], [curve["period_s"][k], curve[p1][k],
                                                 curve[p2][k]]])

    ui, uj = point(i), point(j)
    prob.start(ui[:n], float(ui[n]), float(ui[n + 1]), float(ui[n + 2]))
    settings = Settings(newton_tol=1e-10, mu_scale=mu_scale(p2))
    chord = uj - ui

    def d_at(w: float) -> tuple[float, np.ndarray]:
        u, _, _ = correct(prob, ui + w * chord, chord, settings)
        pp = prob.params(u)
        return torus_coefficient_at(model, pp, u[:n], float(u[n]),
                                    curve["max_abs"][i]).d, u

    # the ends are known (no correction there); scipy's Brent method on w, each value once
    memo: dict[float, tuple[float, np.ndarray]] = {0.0: (d_i, ui), 1.0: (d_j, uj)}

    def d_of(w: float) -> float:
        if w not in memo:
            memo[w] = d_at(w)
        return memo[w][0]

    try:
        w = float(brentq(d_of, 0.0, 1.0, xtol=1e-6))
        d0, u = memo[w] if w in memo else d_at(w)
    except (NewtonFailure, ValueError, RuntimeError):
        w = d_i / (d_i - d_j)
        u, d0 = ui + w * chord, np.nan
    values = {"V": float(prob.params(u)[model.param_index("V")]),
              "Fz": float(prob.params(u)[model.param_index("Fz")]),
              p1: float(u[n + 1]), p2: float(u[n + 2])}
    return values, float(u[n]), float(d0)
