"""Near-uniform directions on the unit sphere: the spherical Fibonacci lattice (used by the
reconstruction's coverage and the planners' signed-distance searches)."""

from __future__ import annotations

import functools

import numpy as np


@functools.lru_cache(maxsize=4)
def fibonacci_directions(n: int) -> np.ndarray:
    """``n`` near-uniform unit directions (a spherical Fibonacci lattice), (n, 3) in O.

    Point ``i`` has ``z = 1 - (2 i + 1) / n`` and azimuth ``i`` times the golden angle. The
    returned array is read-only and shared.
    """
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (3.0 - np.sqrt(5.0)) * np.arange(n)
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    d = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
    d.setflags(write=False)
    return d

