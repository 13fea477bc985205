"""Two-parameter continuation: curves of Hopf points and of orbit bifurcations (paper
Figs. 3, 6).

:func:`hopf_curve` follows a Hopf point of straight rolling in two parameters and labels
its codimension-two points (HH, DH, ZH, BT) and extremes; :func:`hopf_curves` finds every
Hopf curve crossing a window (:mod:`~shimmylab.analyses.two_param.hopf`).
:func:`hopf_extremum_curve` continues an extremal point of a Hopf curve in a third
parameter and :func:`extremum_fit` fits a line to it
(:mod:`~shimmylab.analyses.two_param.extremum`).  Curves of bifurcations of periodic
orbits: folds of cycles by collocation, torus, fold and grazing curves by shooting
(:mod:`~shimmylab.analyses.two_param.cycles`), the grazing of a switching surface
(:mod:`~shimmylab.analyses.two_param.grazing`), and the curves born at degenerate and
double-Hopf points (:mod:`~shimmylab.analyses.two_param.codim2`).  The criticality of the
torus bifurcations along a torus curve is :func:`torus_criticality`
(:mod:`~shimmylab.analyses.two_param.criticality`); the window of the plane, the ends of
curves and distances in it are in :mod:`~shimmylab.analyses.two_param.plane`.
"""

from shimmylab.analyses.two_param.codim2 import (
    fold_curve_from_dh,
    local_orbit_branch,
    torus_curves_from_hh,
)
from shimmylab.analyses.two_param.criticality import torus_criticality
from shimmylab.analyses.two_param.cycles import cycle_curve, fold_of_cycles_curve, torus_curve
from shimmylab.analyses.two_param.extremum import R2_MIN, extremum_fit, hopf_extremum_curve
from shimmylab.analyses.two_param.grazing import GRAZING_TOL, grazed_surface, grazing_turn
from shimmylab.analyses.two_param.hopf import codim2_points, hopf_curve, hopf_curves, hopf_seed
from shimmylab.analyses.two_param.plane import (
    DEFAULT_WINDOW,
    END_RADIUS,
    curve_distance,
    curve_window,
    ends_of,
)

__all__ = [
    "DEFAULT_WINDOW",
    "END_RADIUS",
    "GRAZING_TOL",
    "R2_MIN",
    "codim2_points",
    "curve_distance",
    "curve_window",
    "cycle_curve",
    "ends_of",
    "extremum_fit",
    "fold_curve_from_dh",
    "fold_of_cycles_curve",
    "grazed_surface",
    "grazing_turn",
    "hopf_curve",
    "hopf_curves",
    "hopf_extremum_curve",
    "hopf_seed",
    "local_orbit_branch",
    "torus_criticality",
    "torus_curve",
    "torus_curves_from_hh",
]
