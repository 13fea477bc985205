"""Central differences for checking generated derivatives in the tests."""

from __future__ import annotations

import numpy as np


def central_differences(f, z, h):
    """Central differences of f with respect to each component of z (last axis); the step
    is h relative to each component (absolute below 1)."""
    cols = []
    for k in range(z.size):
        dz = np.zeros_like(z)
        dz[k] = h * max(1.0, abs(z[k]))
        cols.append((f(z + dz) - f(z - dz)) / (2 * dz[k]))
    return np.stack(cols, axis=-1)
