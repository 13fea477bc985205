"""Parameter sweeps: grids and Monte Carlo samples of any parameters, one analysis per point.

A sweep is defined by a TOML file (:func:`~shimmylab.sweep.spec.load_spec`), runs its points
in chunks on ``dask.distributed`` — an embedded ``LocalCluster`` by default, or any
scheduler (:func:`~shimmylab.sweep.run.run_sweep`) — stores each finished chunk at once,
and resumes an interrupted run from what was stored.  The result is an xarray Dataset with
the sweep definition in its attributes.
"""

from shimmylab.sweep.analyses import ANALYSES, PointAnalysis
from shimmylab.sweep.run import SweepOutcome, run_sweep
from shimmylab.sweep.spec import SweepSpec, load_spec, parse_spec

__all__ = ["ANALYSES", "PointAnalysis", "SweepOutcome", "SweepSpec", "load_spec", "parse_spec",
           "run_sweep"]
