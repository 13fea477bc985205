"""Pseudo-arclength continuation of solution branches of F(u) = 0, u = (unknowns, μ)."""
