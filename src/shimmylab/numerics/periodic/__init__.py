"""Periodic orbits: orthogonal collocation on an adaptive mesh, Floquet multipliers."""

from shimmylab.numerics.periodic.collocation import ConvergenceError, PeriodicProblem
from shimmylab.numerics.periodic.tables import (
    CollocationTables,
    collocation_tables,
    lagrange_basis,
)

__all__ = [
    "CollocationTables",
    "ConvergenceError",
    "PeriodicProblem",
    "collocation_tables",
    "lagrange_basis",
]
