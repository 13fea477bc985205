"""The one output path of the ``shimmylab`` commands: :func:`emit`.

With ``--json`` a command's result is printed as standard JSON (:func:`shimmylab._json.dumps`:
no NaN or Infinity, a non-finite number is ``null`` with a ``<key>_nonfinite`` note), with
every value in SI units and every dimensional number under a key that ends with its unit:
``V_m_s``, ``Fz_N``, ``frequency_Hz``, ``t_end_s``, ``von_mises_max_Pa``, ``M_t_N_m``.
The suffix is the SI unit with ``_`` for ``*``, ``/`` and powers dropped (:func:`suffix`:
``N*m*s/rad`` → ``N_m_s_rad``, ``m/s**2`` → ``m_s2``), ``per_s`` for a rate, ``1`` for a
parameter without unit.  Three shapes carry the unit elsewhere:

- a mapping of names to values of one unit carries it on its own key
  (``"frequency_Hz": {"psi": 11.0}``);
- a record of a quantity of varying unit states it beside the value
  (``{"unit": "N*m*s/rad", "value_SI": 300.0}``, ``dV_dp_SI`` with ``dV_dp_unit``);
- the dimensionless numbers of :data:`DIMENSIONLESS` (counts, ratios, shares and
  coefficients) need no suffix, nor do the entries of a mapping named there.

Without ``--json`` the command's own ``show`` function prints text for people.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from shimmylab.units import key_suffix as suffix

__all__ = ["DIMENSIONLESS", "console", "emit", "parameter_key", "suffix", "unit_key",
           "with_units"]

DIMENSIONLESS = frozenset({
    # counts
    "nfev", "points", "index", "branch", "rank", "n_V", "n_Fz", "n_points", "computed",
    "reused", "failed", "workers", "fit_points", "bistable_points", "reused_curves",
    # signs, ratios, shares and coefficients
    "crossing", "precision_arclength", "stable_fraction", "damping_ratio", "participation",
    "outcome_shares", "share", "r_squared", "r_squared_min", "elasticity", "condition",
    "residual", "damage",
    "envelope_change", "l1", "l2", "l1_on_Hopf_curve", "l1_sides", "rotation_number",
    "MS_yield", "MS_ultimate", "smallest_MS_yield", "multipliers", "scatter",
    "regions",
    # identifiers
    "port",
})
"""Keys of dimensionless numbers in ``--json`` output (no unit suffix needed)."""


def unit_key(name: str, unit: str) -> str:
    """``name`` with the suffix of ``unit``: ``unit_key("M_t", "N*m") == "M_t_N_m"``."""
    return f"{name}_{suffix(unit)}"


def parameter_key(model: Any, name: str, stem: str | None = None) -> str:
    """``stem`` (default ``name``) with the suffix of the SI unit of the parameter ``name``
    of ``model`` (V, Fz or a gear parameter): ``parameter_key(m, "V", "V_range")`` is
    ``"V_range_m_s"``; ``SI`` for a parameter without a declared unit."""
    from shimmylab.model.params import OPERATING_SPECS

    spec = OPERATING_SPECS.get(name) or getattr(model, "param_specs", {}).get(name)
    return unit_key(stem or name, spec.unit) if spec is not None else f"{stem or name}_SI"


def with_units(values: Mapping[str, Any], units: Mapping[str, str]) -> dict[str, Any]:
    """``values`` with each key suffixed by its unit in ``units`` (a key without a known
    unit is suffixed ``SI``)."""
    return {unit_key(k, units[k]) if k in units else f"{k}_SI": v for k, v in values.items()}


def console(stderr: bool = False) -> Any:
    """A rich console that prints every string literally: no markup, emoji codes or
    highlighting are interpreted, so user strings (gear names, paths) are shown as given."""
    from rich.console import Console

    return Console(stderr=stderr, markup=False, emoji=False, highlight=False)


def emit(result: Any, as_json: bool, show: Callable[[Any], None] | None = None) -> None:
    """Print a command's ``result``: standard JSON with ``as_json`` (see the module
    docstring for its keys), else ``show(result)`` (nothing without ``show``)."""
    if as_json:
        import typer

        from shimmylab._json import dumps

        typer.echo(dumps(result))
    elif show is not None:
        show(result)
