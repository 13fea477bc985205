"""Parameters in their display units: the range specification of a parameter and the size
of one display unit (:func:`mu_scale`), in which continuation steps are measured."""

from __future__ import annotations

from typing import Any


def parameter_spec(name: str) -> Any:
    """The range specification of an operating or gear parameter, or None."""
    from shimmylab.model.params import OPERATING_SPECS, PARAM_SPECS

    return OPERATING_SPECS.get(name) or PARAM_SPECS.get(name)


def mu_scale(name: str) -> float:
    """Size of one display unit of a parameter in SI (1 kN for Fz, 1° for angles, else 1):
    continuation steps are measured in display units."""
    from shimmylab.units import display_scale

    return display_scale(getattr(parameter_spec(name), "display_unit", None))
