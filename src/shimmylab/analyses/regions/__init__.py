"""Regions of the (V, Fz) plane by the attractors they hold, and their check by simulation.

Two-parameter bifurcation curves — Hopf curves of straight rolling, folds of cycles (SL),
torus curves — divide the operating plane into regions in which the set of stable
attractors does not change.  :func:`region_map` finds these regions on a pixel grid and
names each by its attractors:

1. every curve is drawn into a *barrier* mask and the *faces* are the 4-connected
   components of the remaining pixels, so that a face cannot leak through a curve
   (:mod:`~shimmylab.analyses.regions.geometry`);
2. one-parameter diagrams in V (*rows*) tell which attractors are stable at each speed of
   their pixel row (:mod:`~shimmylab.analyses.regions.rows`);
3. each face takes the attractor set its row pixels vote for; a face whose row pixels
   disagree is a *conflict* — a bifurcation curve that should bound it is missing
   (:mod:`~shimmylab.analyses.regions.classification`), the sets named by the codes of a
   :class:`RegionTable` (:mod:`~shimmylab.analyses.regions.table`).

:func:`check_by_simulation` compares the map with what long simulations from several
initial conditions settle into at random operating points
(:mod:`~shimmylab.analyses.regions.check`, :mod:`~shimmylab.analyses.regions.settling`).
"""

from shimmylab.analyses.regions.check import (
    KICK_FRACTION,
    PointCheck,
    SimulationCheck,
    check_by_simulation,
    initial_conditions,
)
from shimmylab.analyses.regions.classification import classify, conflicts, face_table, region_map
from shimmylab.analyses.regions.geometry import (
    DEFAULT_WINDOW,
    DISTANCE_SCALE,
    Faces,
    Grid,
    curve_polylines,
    distance_to_curves,
    faces,
    rasterize,
)
from shimmylab.analyses.regions.rows import attractors_along, duplicate_branches, row_force
from shimmylab.analyses.regions.settling import NAMINGS, Settled, settled_motion, shimmy_name
from shimmylab.analyses.regions.table import (
    DEFAULT_TABLE,
    LATERAL,
    REGION_LABELS,
    REGIONS,
    TORSIONAL,
    UNRESOLVED,
    Region,
    RegionTable,
    attractor_set,
    shimmy_label,
    table_of,
)

__all__ = [
    "DEFAULT_TABLE",
    "DEFAULT_WINDOW",
    "DISTANCE_SCALE",
    "KICK_FRACTION",
    "LATERAL",
    "NAMINGS",
    "REGIONS",
    "REGION_LABELS",
    "TORSIONAL",
    "UNRESOLVED",
    "Faces",
    "Grid",
    "PointCheck",
    "Region",
    "RegionTable",
    "Settled",
    "SimulationCheck",
    "attractor_set",
    "attractors_along",
    "check_by_simulation",
    "classify",
    "conflicts",
    "curve_polylines",
    "distance_to_curves",
    "duplicate_branches",
    "face_table",
    "faces",
    "initial_conditions",
    "rasterize",
    "region_map",
    "row_force",
    "settled_motion",
    "shimmy_label",
    "shimmy_name",
    "table_of",
]
