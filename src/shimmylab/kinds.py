"""The closed vocabularies of results: what a branch is, what a special point is, and the one
format of their labels.

Both enums are string enums: ``branch.kind == "hopf"`` and ``sp.kind == "SL"`` hold, and
JSON and netCDF store the plain value.  Every value is listed in ``docs/results.md`` with the
test function that defines it; a value outside the vocabulary is a programming error
(``ValueError`` when a result is built).
"""

from __future__ import annotations

import enum


class BranchKind(enum.StrEnum):
    """What a :class:`~shimmylab.results.Branch` holds (the zero set that was continued)."""

    EQUILIBRIUM = "equilibrium"
    """Equilibria f(x, p) = 0 in one parameter."""
    PERIODIC = "periodic"
    """Periodic orbits x(t + T) = x(t) in one parameter (orthogonal collocation)."""
    HOPF = "hopf"
    """Hopf points (f = 0, J v = iω v) in two parameters."""
    HOPF_EXTREMUM = "hopf_extremum"
    """Turning points of a Hopf curve in its first parameter, continued in a third."""
    SL = "sl"
    """Folds of cycles (a second Floquet multiplier at 1) in two parameters."""
    TORUS = "torus"
    """Torus (Neimark–Sacker) bifurcations (a complex pair of multipliers on |μ| = 1) in
    two parameters."""
    GRAZING = "grazing"
    """Orbits that touch a switching surface of the model (h = 0 and dh/dt = 0 at one point)
    in two parameters."""


class PointKind(enum.StrEnum):
    """What a :class:`~shimmylab.results.SpecialPoint` is, by the test function whose zero
    (or sign change) located it."""

    H = "H"
    """Hopf point of equilibria: a pair of eigenvalues ±iω (test: Re of the pair)."""
    LP = "LP"
    """Fold: of equilibria (det f_x = 0) or of a curve in its continued parameter (the
    tangent's parameter component is 0)."""
    BP = "BP"
    """Branch point: the bordered Jacobian [J; τᵀ] is singular."""
    SL = "SL"
    """Fold of cycles on an orbit branch (a second multiplier at 1)."""
    TR = "TR"
    """Torus bifurcation on an orbit branch (a complex pair of multipliers crosses |μ| = 1)."""
    PD = "PD"
    """Period doubling on an orbit branch (a multiplier at −1)."""
    HH = "HH"
    """Double Hopf point on a Hopf curve (a second pair ±iω₂)."""
    DH = "DH"
    """Degenerate (Bautin) Hopf point: the first Lyapunov coefficient l₁ changes sign."""
    ZH = "ZH"
    """Zero-Hopf point: an eigenvalue 0 besides ±iω."""
    BT = "BT"
    """Bogdanov–Takens point: ω → 0 on a Hopf curve."""
    EX = "EX"
    """Extremum of a Hopf or torus curve in one of its parameters (labels ``Vmin1``,
    ``Vmax1``, ``Fzmax1``, …; ``data["parameter"]`` names it)."""
    CH = "CH"
    """Change of criticality on a torus curve: the normal-form coefficient d of the torus
    bifurcation changes sign (sub- ↔ supercritical)."""
    LPNS = "LPNS"
    """Fold–Neimark–Sacker point on a torus curve (another multiplier through 1)."""
    R1 = "R1"
    """1:1 resonance on a torus curve (κ = cos θ = 1)."""
    R2 = "R2"
    """1:2 resonance on a torus curve (κ = −1)."""
    R3 = "R3"
    """1:3 resonance on a torus curve (κ = −1/2)."""
    R4 = "R4"
    """1:4 resonance on a torus curve (κ = 0)."""


class Located(enum.StrEnum):
    """How precisely a special point was found."""

    LOCATED = "located"
    """The test function's zero was bracketed in arclength to the locating tolerance."""
    APPROXIMATE = "approximate"
    """The nearest computed point: the bracket did not close (e.g. the corrector failed at
    the singular point itself); ``precision`` says how wide it stayed."""


def point_label(base: str, counts: dict[str, int]) -> str:
    """The next label of ``base`` (e.g. ``"SL"``, ``"Ht"``, ``"R1"``) on a result, counting
    in ``counts``: ``SL1``, ``SL2``, …; a base that ends in a digit gets a hyphen
    (``R1-1``) so that the number stays readable."""
    counts[base] = counts.get(base, 0) + 1
    sep = "-" if base[-1:].isdigit() else ""
    return f"{base}{sep}{counts[base]}"
