"""Physics of the landing gear: parameters, the model interface and the models.

Models are registered by name in :data:`MODELS` (``module:Class``) and imported on demand.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

from shimmylab.errors import InputError

if TYPE_CHECKING:
    from shimmylab.model.base import Model

MODELS: dict[str, str] = {
    "thota2009": "shimmylab.model.thota2009:Thota2009",
    "torsion_only": "shimmylab.model.torsion_only:TorsionOnly",
}


def get_model(name: str) -> Model:
    """An instance of the model registered under ``name``."""
    if name not in MODELS:
        raise InputError("model", name, f"one of {', '.join(MODELS)}")
    module, cls = MODELS[name].split(":")
    return getattr(import_module(module), cls)()
