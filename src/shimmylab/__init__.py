"""shimmylab: aircraft nose-landing-gear shimmy — model, simulation, stability analysis.

The public API is re-exported here; heavy dependencies (sympy, xarray, matplotlib) load only
when the functions that need them are called.

>>> import shimmylab as sl
>>> traj = sl.simulate(40.0, 150e3)                       # doctest: +SKIP
>>> traj.summary().motion                                 # doctest: +SKIP
'torsional shimmy'
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from shimmylab.errors import InputError
from shimmylab.model import MODELS, get_model
from shimmylab.model.params import PRESETS, Gear, preset

try:
    __version__ = version("shimmylab")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "MODELS",
    "PRESETS",
    "Gear",
    "InputError",
    "__version__",
    "get_model",
    "double_hopf_points",
    "linear_hopf_points",
    "modes",
    "preset",
    "simulate",
    "stability_map",
]


def __getattr__(name: str) -> object:
    """Lazy access to the analyses, so that ``import shimmylab`` stays fast."""
    if name == "simulate":
        from shimmylab.analyses.simulation import simulate

        return simulate
    if name in ("modes", "stability_map", "linear_hopf_points", "double_hopf_points"):
        from shimmylab.analyses import stability

        return getattr(stability, name)
    raise AttributeError(f"module 'shimmylab' has no attribute {name!r}")
