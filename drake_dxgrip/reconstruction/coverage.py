"""Coverage of the sphere of directions by samples: the cells of a Fibonacci lattice, the
coverage angle of a harmonic degree and the covered fraction."""

from __future__ import annotations

import functools
import math

import numpy as np

from drake_dxgrip.errors import ReconstructionError
from drake_dxgrip.geometry.harmonics import check_degree
from drake_dxgrip.geometry.lattice import fibonacci_directions

#: Number of near-uniform (Fibonacci) directions on which coverage is measured.
COVERAGE_DIRECTIONS = 2000
#: Coverage angle, in units of the mean spacing ``sqrt(4 pi) / (L + 1)`` of degree ``L``.
COVERAGE_FACTOR = 1.5
#: Resolution (z bands, azimuth bins) of the table mapping a direction to its lattice cell.
_LOOKUP_SHAPE = (256, 512)


def coverage_angle(degree: int) -> float:
    """Coverage angle ``theta_c = 1.5 sqrt(4 pi) / (L + 1)`` (radians, at most pi)."""
    degree = check_degree(degree, error=ReconstructionError)
    return min(math.pi, COVERAGE_FACTOR * math.sqrt(4.0 * math.pi) / (degree + 1))


@functools.lru_cache(maxsize=1)
def _lookup_table() -> np.ndarray:
    """Lattice index nearest to the centre of each cell of an equal-area (z, azimuth) grid."""
    from scipy.spatial import cKDTree

    nz, nu = _LOOKUP_SHAPE
    z = -1.0 + (np.arange(nz) + 0.5) * (2.0 / nz)
    u = -np.pi + (np.arange(nu) + 0.5) * (2.0 * np.pi / nu)
    zz, uu = np.meshgrid(z, u, indexing="ij")
    r = np.sqrt(1.0 - zz * zz)
    centres = np.stack([r * np.cos(uu), r * np.sin(uu), zz], axis=-1).reshape(-1, 3)
    _, index = cKDTree(fibonacci_directions(COVERAGE_DIRECTIONS)).query(centres)
    table = index.astype(np.int16)
    table.setflags(write=False)
    return table


def _nearest_direction(d: np.ndarray) -> np.ndarray:
    """Coverage cell (a lattice index, through the lookup table) of unit directions (n, 3)."""
    nz, nu = _LOOKUP_SHAPE
    iz = np.minimum(((d[:, 2] + 1.0) * (0.5 * nz)).astype(np.intp), nz - 1)
    iu = np.arctan2(d[:, 1], d[:, 0])
    iu = np.minimum(((iu + np.pi) * (nu / (2.0 * np.pi))).astype(np.intp), nu - 1)
    return _lookup_table()[iz * nu + iu]


def _coverage_from_cells(occupied: np.ndarray, cos_angle: float) -> float:
    """Fraction of lattice directions within the coverage angle of an occupied cell."""
    dirs = fibonacci_directions(COVERAGE_DIRECTIONS)
    occ = dirs[occupied]
    if len(occ) == 0:
        return 0.0
    covered = np.zeros(len(dirs), dtype=bool)
    for start in range(0, len(occ), 256):
        covered |= (occ[start:start + 256] @ dirs.T >= cos_angle).any(axis=0)
    return float(np.count_nonzero(covered)) / len(dirs)


@functools.lru_cache(maxsize=1)
def _positivity_directions() -> np.ndarray:
    """The 10242 icosphere directions on which `SphericalHarmonicSurface` checks rho > 0."""
    import trimesh

    d = np.asarray(trimesh.creation.icosphere(subdivisions=5).vertices, dtype=float)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    d.setflags(write=False)
    return d

