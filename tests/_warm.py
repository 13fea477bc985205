"""Build the compiled kernels the tests use into the cache folder (``python _warm.py PART``).

Run by ``conftest.py`` in two processes before the test workers start: ``thota2009`` builds
that model's kernel and its DOP853, variational and scenario integrators and its compiled
Hopf-curve system; ``others`` does the same for ``torsion_only`` and builds the collocation
kernels and the collocation loops compiled with the Thota kernels (a few orbits).  Nothing
is asserted here: a failure shows up in the tests that use the kernel.
"""

from __future__ import annotations

import sys

import numpy as np


def warm(part: str) -> None:
    from shimmylab.analyses.scenario import run_scenario, taxi
    from shimmylab.analyses.simulation import simulate
    from shimmylab.model.params import preset
    from shimmylab.model.thota2009 import Thota2009
    from shimmylab.model.torsion_only import TorsionOnly
    from shimmylab.numerics.shooting import monodromy

    gear = preset("thota2009")
    model = Thota2009() if part == "thota2009" else TorsionOnly()
    simulate(10.0, 150e3, gear=gear, model=model, t_end=0.01)
    monodromy(model, model.param_vector(gear, 10.0, 150e3), np.full(model.n_states, 1e-3), 0.01)
    run_scenario(taxi(duration=0.01), gear=gear, model=model)
    if part == "thota2009":
        hopf_system(model, gear)
    else:
        collocation(Thota2009(), gear)


def hopf_system(model, gear) -> None:  # type: ignore[no-untyped-def]
    """A few points of a Hopf curve: each kernel of the compiled system with the argument
    types of the continuation."""
    from shimmylab.analyses.stability import linear_hopf_points
    from shimmylab.analyses.two_param import hopf_curve
    from shimmylab.numerics.continuation.core import Settings

    h = linear_hopf_points(model, gear, 300e3)[0]
    hopf_curve(model, gear, h, settings=Settings(ds=1.0, ds_max=2.0, max_points=3))


def collocation(model, gear) -> None:  # type: ignore[no-untyped-def]
    """A few points of an orbit branch of a model with kinks: the collocation kernels, the
    condensed solver and the model's compiled collocation loops with the argument types of
    the continuation."""
    from shimmylab.analyses.one_param import equilibrium_branch, orbit_branch
    from shimmylab.numerics.continuation.core import Settings

    eq = equilibrium_branch(model, gear, "V", 0.5, 180.0, Fz=150e3)
    h = next(sp for sp in eq.special_points if sp.kind == "H")
    orbit_branch(model, gear, h, settings=Settings(ds=0.02, ds_max=0.5, max_points=3))


if __name__ == "__main__":
    try:
        warm(sys.argv[1])
    except Exception as exc:  # the tests report it properly
        print(f"warm-up of {sys.argv[1]} failed: {exc}", file=sys.stderr)
