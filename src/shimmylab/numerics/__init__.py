"""Numerical building blocks: compiled ODE integration and related tools."""
