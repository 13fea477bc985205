"""One-parameter continuation of equilibria and periodic orbits of a model (paper Figs. 2, 4).

:func:`equilibrium_branch` follows an equilibrium (straight rolling by default) in any
parameter and labels its Hopf points (with frequency, mode and first Lyapunov coefficient),
folds and branch points (:mod:`~shimmylab.analyses.one_param.equilibria`).
:func:`orbit_branch` follows the periodic orbits born at a Hopf point, or through any given
orbit, by orthogonal collocation, and labels folds of cycles (SL), torus (TR) and
period-doubling (PD) points from the Floquet multipliers
(:mod:`~shimmylab.analyses.one_param.orbits`; its first orbit:
:mod:`~shimmylab.analyses.one_param.starts`).  :func:`diagram` collects every branch that
passes through a window (:mod:`~shimmylab.analyses.one_param.diagrams`): those born inside
it, those born outside and followed into it
(:mod:`~shimmylab.analyses.one_param.windows`), and those no Hopf point reaches
(:mod:`~shimmylab.analyses.one_param.search`).  What the modules share: the checks and
units of the input (:mod:`~shimmylab.analyses.one_param.inputs`), the labels and stability
changes of special points (:mod:`~shimmylab.analyses.one_param.special`), and the joining
and recognition of branches (:mod:`~shimmylab.analyses.one_param.branches`).
"""

from shimmylab.analyses.one_param.branches import duplicate, join_branches, on_known
from shimmylab.analyses.one_param.diagrams import diagram
from shimmylab.analyses.one_param.equilibria import equilibrium_branch
from shimmylab.analyses.one_param.inputs import (
    check_mesh,
    check_parameter,
    check_range,
    describe,
    followed,
    mu_scale,
    parameter_spec,
    si_key,
)
from shimmylab.analyses.one_param.orbits import amplitude_columns, orbit_branch
from shimmylab.analyses.one_param.search import attractor_branches, isolated_branches
from shimmylab.analyses.one_param.special import (
    next_label,
    nontrivial_multipliers,
    operating_values,
    previous_regular,
    stability_change,
    turns_back,
    without_nearest,
)
from shimmylab.analyses.one_param.starts import (
    last_period,
    orbit_start,
    periodic_problem,
    start_value,
)
from shimmylab.analyses.one_param.windows import (
    both_ways,
    search_range,
    window_orbits,
    window_parts,
)

__all__ = [
    "amplitude_columns",
    "attractor_branches",
    "both_ways",
    "check_mesh",
    "check_parameter",
    "check_range",
    "describe",
    "diagram",
    "duplicate",
    "equilibrium_branch",
    "followed",
    "isolated_branches",
    "join_branches",
    "last_period",
    "mu_scale",
    "next_label",
    "nontrivial_multipliers",
    "on_known",
    "operating_values",
    "orbit_branch",
    "orbit_start",
    "parameter_spec",
    "periodic_problem",
    "previous_regular",
    "search_range",
    "si_key",
    "stability_change",
    "start_value",
    "turns_back",
    "window_orbits",
    "window_parts",
    "without_nearest",
]
