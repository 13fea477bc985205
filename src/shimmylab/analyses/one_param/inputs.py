"""The input of a one-parameter continuation, checked and described.

The continued parameter checked against the model and its allowed range, the collocation
mesh, a start that is no solution reported as bad input (:func:`followed`), and values of a
parameter in its display unit (:func:`mu_scale`), in words and as JSON keys.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.scales import mu_scale as mu_scale
from shimmylab.analyses.scales import parameter_spec
from shimmylab.errors import InputError
from shimmylab.numerics.continuation.core import Settings
from shimmylab.numerics.continuation.follow import Followed, StartFailure, follow

if TYPE_CHECKING:
    from shimmylab.model.base import Model


def check_parameter(model: Model, name: str) -> None:
    """Bad input unless ``name`` is a parameter of ``model``."""
    if name not in model.parameters:
        raise InputError("param", name, f"a parameter of model {model.name!r}: "
                         f"{', '.join(model.parameters)}")


def check_range(name: str, start: float, stop: float) -> tuple[float, float]:
    """``(start, stop)`` as floats, both inside the parameter's allowed range (finite if
    it has none) and different; bad input otherwise."""
    spec = parameter_spec(name)
    for value in (start, stop):
        if spec is not None:
            spec.check(value)
        elif not np.isfinite(value):
            raise InputError(name, value, "a finite number")
    if start == stop:
        raise InputError(name, f"{start}:{stop}", "a range with start != stop")
    return float(start), float(stop)


def check_mesh(ntst: int, ncol: int) -> None:
    """The collocation mesh: ntst in [2, MAX_NTST] (a work limit), ncol in [1, 7]."""
    from shimmylab.limits import MAX_NTST, check_count
    from shimmylab.numerics.periodic.collocation import MAX_NCOL

    check_count("ntst", ntst, 2, MAX_NTST, "mesh intervals")
    check_count("ncol", ncol, 1, MAX_NCOL, "collocation points per interval")


def si_key(parameter: str) -> str:
    """The JSON key of a value of ``parameter`` in SI units, e.g. ``V_m_s``."""
    from shimmylab.results import unit_suffix

    return f"{parameter}_{unit_suffix(parameter)}"


def describe(parameter: str, value: float) -> str:
    """``parameter = value`` in words, in the parameter's display unit (e.g.
    ``Fz = 150 kN``)."""
    spec = parameter_spec(parameter)
    return f"{parameter} = " + (spec.format(value, digits=6) if spec is not None
                                else f"{value:.6g}")


def followed(problem: Any, u0: np.ndarray, settings: Settings, observe: Any, *,
             name: str = "start", **options: Any) -> Followed:
    """:func:`~shimmylab.numerics.continuation.follow.follow`, with a start that is no
    solution reported as bad input of the argument ``name``, not as a crash."""
    try:
        return follow(problem, u0, settings, observe, **options)
    except StartFailure as err:
        raise InputError(name, "the start point", f"must be (near) a solution of the "
                         f"problem: the corrector did not converge there ({err})") from None
