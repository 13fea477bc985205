"""Strut materials: elastic modulus, static strengths and Basquin fatigue constants.

The shipped table is ``materials.toml`` next to this module; a gear file may add its own
materials in ``[material.NAME]`` tables of the same form (see :func:`parse_material`).

=========================================  =======  ==========  ==========  ========  =======
name                                       E        σ_y         σ_u         σ'_f      b
=========================================  =======  ==========  ==========  ========  =======
AISI 4340, aircraft quality (Dowling ¹)    200 GPa  1103 MPa    1172 MPa    1758 MPa  −0.0977
Ti-6Al-4V, solution treated and aged (¹)   114 GPa² 1185 MPa    1233 MPa    2030 MPa  −0.104
300M (AMS 6417 minimum strengths)          200 GPa  ≥ 1517 MPa  ≥ 1862 MPa  —         —
=========================================  =======  ==========  ==========  ========  =======

¹ Dowling, *Mechanical Behavior of Materials*, 4th ed., Table 9.1.
² a typical handbook value (about 16.5e6 psi), not taken from Dowling's Table 9.1.

The fatigue constants of 300M are left empty: they are to be supplied by the user
(:meth:`Material.require_fatigue` says so).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import cache
from importlib import resources
from typing import Any

from shimmylab.errors import InputError
from shimmylab.model.params import ParamSpec
from shimmylab.units import parse_quantity

__all__ = ["MATERIAL_SPECS", "Material", "material", "materials", "parse_material"]

_KEYS = ("E", "sigma_y", "sigma_u", "sigma_f", "b", "source")


@dataclass(frozen=True)
class Material:
    """An isotropic strut material (SI).

    Attributes
    ----------
    name
        Identifier used in gear files, e.g. ``"AISI 4340"``.
    E_Pa
        Young's modulus, Pa.
    sigma_y_Pa, sigma_u_Pa
        Yield (0.2 % offset) and ultimate tensile strength, Pa.
    sigma_f_Pa, b
        Basquin constants σ_a = σ'_f (2N)^b: fatigue strength coefficient, Pa, and exponent
        (negative); ``None`` where the source gives none.
    source
        Where the values come from.
    """

    name: str
    E_Pa: float
    sigma_y_Pa: float
    sigma_u_Pa: float
    sigma_f_Pa: float | None
    b: float | None
    source: str

    def require_fatigue(self) -> tuple[float, float]:
        """The Basquin constants ``(sigma_f_Pa, b)``.

        Raises
        ------
        InputError
            Naming the material and the missing constants.
        """
        missing = [k for k, v in (("sigma_f", self.sigma_f_Pa), ("b", self.b)) if v is None]
        if missing:
            raise InputError(f"material {self.name!r}", self.source,
                             f"has no fatigue constant{'s' if len(missing) > 1 else ''} "
                             f"{' and '.join(missing)}; supply them in a [material.NAME] table "
                             "of the gear file")
        assert self.sigma_f_Pa is not None and self.b is not None
        return self.sigma_f_Pa, self.b


MATERIAL_SPECS: dict[str, ParamSpec] = {
    s.name: s for s in (
        ParamSpec("E", "E", "Young's modulus", "Pa", display_unit="GPa", lower=10e9,
                  upper=500e9, reason="glass-fibre legs of about 40 GPa to steels of "
                  "about 210 GPa, with margin"),
        ParamSpec("sigma_y", "σ_y", "yield strength", "Pa", display_unit="MPa", lower=50e6,
                  upper=3e9, reason="soft aluminium alloys of about 100 MPa to the "
                  "strongest gear steels, about 1.7 GPa, with margin"),
        ParamSpec("sigma_u", "σ_u", "ultimate tensile strength", "Pa", display_unit="MPa",
                  lower=50e6, upper=3.5e9, reason="soft aluminium alloys to the strongest "
                  "gear steels, about 2 GPa, with margin; and σ_u >= σ_y"),
        ParamSpec("sigma_f", "σ'_f", "fatigue strength coefficient", "Pa",
                  display_unit="MPa", lower=50e6, upper=6e9, reason="σ'_f of metals is of "
                  "the order of their σ_u, 1.5 σ_u for AISI 4340 in Dowling's Table 9.1"),
        ParamSpec("b", "b", "Basquin exponent", "1", lower=-0.3, upper=-0.02,
                  reason="Basquin exponents of metals are about −0.05 to −0.15, −0.0977 for "
                  "AISI 4340 in Dowling's Table 9.1; N falls as σ rises, so b < 0"),
    )
}
"""Ranges of the material constants of ``[material.NAME]`` tables (SI)."""


def _stress(value: Any, where: str, key: str) -> float:
    try:
        number = parse_quantity(value, "Pa", where)
    except InputError as err:
        detail = err.allowed[err.allowed.find("(got"):] if "(got" in err.allowed else ""
        raise InputError(where, value, f"expected a stress, e.g. '1103 MPa' or '200 GPa' "
                                       f"{detail}".strip()) from None
    try:
        return MATERIAL_SPECS[key].check(number)
    except InputError as err:
        raise InputError(where, err.value, err.allowed) from None


def parse_material(name: str, table: Any, where: str) -> Material:
    """Build a :class:`Material` from a TOML table.

    Parameters
    ----------
    name
        The material's name (the table's key).
    table
        Mapping with ``E``, ``sigma_y``, ``sigma_u`` (stresses: numbers in Pa or strings with
        units, ``"1103 MPa"``), optional ``sigma_f`` (stress) and ``b`` (a negative number),
        and ``source`` (text); the ranges are in :data:`MATERIAL_SPECS`.
    where
        Prefix for error messages, e.g. ``"gear.toml: [material.X]"``.

    Raises
    ------
    InputError
        Naming ``where`` and the key, for unknown or missing keys and bad values
        (σ_u < σ_y, b ≥ 0, non-positive stresses, …).
    """
    if not isinstance(table, dict):
        raise InputError(where, table, "must be a table with E, sigma_y, sigma_u, sigma_f, b, "
                                       "source")
    for key in table:
        if key not in _KEYS:
            raise InputError(f"{where} {key}", table[key],
                             f"unknown key; allowed: {', '.join(_KEYS)}")
    for key in ("E", "sigma_y", "sigma_u", "source"):
        if key not in table:
            raise InputError(f"{where} {key}", None, "is required")
    E = _stress(table["E"], f"{where} E", "E")
    sy = _stress(table["sigma_y"], f"{where} sigma_y", "sigma_y")
    su = _stress(table["sigma_u"], f"{where} sigma_u", "sigma_u")
    if su < sy:
        raise InputError(f"{where} sigma_u", table["sigma_u"],
                         f"must be >= sigma_y ({table['sigma_y']})")
    sf = (_stress(table["sigma_f"], f"{where} sigma_f", "sigma_f") if "sigma_f" in table
          else None)
    b: float | None = None
    if "b" in table:
        raw = table["b"]
        if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
            raise InputError(f"{where} b", raw, "must be a number (Basquin exponent)")
        try:
            b = MATERIAL_SPECS["b"].check(float(raw))
        except InputError as err:
            raise InputError(f"{where} b", raw, err.allowed) from None
    source = table["source"]
    if not isinstance(source, str) or not source.strip():
        raise InputError(f"{where} source", source, "must be a non-empty string")
    return Material(name, E, sy, su, sf, b, source)


@cache
def _table() -> dict[str, Material]:
    text = resources.files("shimmylab.structures").joinpath("materials.toml").read_text("utf-8")
    data = tomllib.loads(text)["material"]
    return {name: parse_material(name, tab, f"materials.toml: [material.{name}]")
            for name, tab in data.items()}


def materials() -> dict[str, Material]:
    """The shipped materials by name (a new dict each call)."""
    return dict(_table())


def material(name: str) -> Material:
    """A shipped material by name (case and spaces/hyphens are not significant).

    Raises
    ------
    InputError
        For an unknown name; the message lists the known ones.
    """
    table = _table()
    if isinstance(name, str):
        if name in table:
            return table[name]
        key = _fold(name)
        for known, mat in table.items():
            if _fold(known) == key:
                return mat
    raise InputError("material", name, f"unknown material; known: {', '.join(table)}")


def _fold(name: str) -> str:
    return "".join(ch for ch in name.lower() if ch.isalnum())
