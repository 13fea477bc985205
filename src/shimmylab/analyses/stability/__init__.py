"""Linear stability of straight rolling (the equilibrium x*(p) of the model).

Eigenvalues of the Jacobian at the straight-rolling equilibrium x*(p), batched over any grid
of parameter points, each oscillatory eigenmode named by the group of coordinates that holds
most of its energy (:mod:`~shimmylab.analyses.stability.modes`); along a path or over a grid
names that follow their modes where the modes are strongly coupled
(:mod:`~shimmylab.analyses.stability.tracking`); the stability map over (V, Fz) with its
exceptional points (:mod:`~shimmylab.analyses.stability.maps`); and the linear Hopf and
double-Hopf points of straight rolling (:mod:`~shimmylab.analyses.stability.hopf`).
"""

from shimmylab.analyses.stability.hopf import (
    PER_DECADE,
    DoubleHopf,
    LinearHopf,
    double_hopf_points,
    hopf_mode,
    linear_hopf_points,
)
from shimmylab.analyses.stability.maps import stability_map
from shimmylab.analyses.stability.modes import (
    APERIODIC,
    SHARE_THRESHOLD,
    Modes,
    mode_eigenvalue,
    modes,
    order_modes,
    point_name,
    point_names,
    precise_eigenvalue,
    rest_jacobian,
)
from shimmylab.analyses.stability.tracking import CUT_PENALTY, ModeTracking, tracked_modes

__all__ = [
    "APERIODIC",
    "CUT_PENALTY",
    "PER_DECADE",
    "SHARE_THRESHOLD",
    "DoubleHopf",
    "LinearHopf",
    "ModeTracking",
    "Modes",
    "double_hopf_points",
    "hopf_mode",
    "linear_hopf_points",
    "mode_eigenvalue",
    "modes",
    "order_modes",
    "point_name",
    "point_names",
    "precise_eigenvalue",
    "rest_jacobian",
    "stability_map",
    "tracked_modes",
]
