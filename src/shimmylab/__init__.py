"""shimmylab: aircraft nose-landing-gear shimmy — model, simulation, stability analysis.

The public API is re-exported here; heavy dependencies (sympy, xarray, matplotlib) load only
when the functions that need them are called.

>>> import shimmylab as sl
>>> traj = sl.simulate(40.0, 150e3)                       # doctest: +SKIP
>>> traj.summary().motion                                 # doctest: +SKIP
'torsional shimmy'
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from shimmylab.errors import InputError

if TYPE_CHECKING:
    from shimmylab.model import MODELS, get_model
    from shimmylab.model.params import PRESETS, Gear, preset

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
    """Lazy access to the models, gears and analyses, so that ``import shimmylab`` (and the
    command line's start-up) loads neither numpy nor pydantic."""
    if name == "__version__":  # read from the package metadata only when asked
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("shimmylab")
        except PackageNotFoundError:  # pragma: no cover - running from a source tree
            return "0+unknown"
    if name in ("MODELS", "get_model"):
        from shimmylab import model

        return getattr(model, name)
    if name in ("PRESETS", "Gear", "preset"):
        from shimmylab.model import params

        return getattr(params, name)
    if name == "simulate":
        from shimmylab.analyses.simulation import simulate

        return simulate
    if name in ("modes", "stability_map", "linear_hopf_points", "double_hopf_points"):
        from shimmylab.analyses import stability

        return getattr(stability, name)
    raise AttributeError(f"module 'shimmylab' has no attribute {name!r}")
