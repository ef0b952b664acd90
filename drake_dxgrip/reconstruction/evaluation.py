"""A reconstruction against the true object: radial error along near-uniform rays, Hausdorff
distance, and the fitted surface as a mesh.

The fit lives in the estimate's frame E, which the robot chose; the evaluation (not the robot)
aligns it with the object's frame O through the true pose at the estimate's start,
``X_OE = X_WO(t0)^-1 X_WE(t0)``.  Errors are measured along 2000 near-uniform rays from O's
origin: the true radius against the distance at which the ray leaves the reconstruction, rms
over the rays, relative to the true mean radius; the Hausdorff distance is the symmetric one
between those two point sets on 10242 rays.  Units are SI (metres)."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform

from drake_dxgrip.errors import ExplorationError
from drake_dxgrip.geometry.lattice import fibonacci_directions
from drake_dxgrip.objects import cone_sphere_radius, object_surface, parse_object_spec
from drake_dxgrip.reconstruction.fit import FitResult


def true_radius(spec, directions_O) -> np.ndarray:
    """The object's radius (m) along unit directions (n, 3) from O's origin.

    Raises
    ------
    ExplorationError
        ``mesh`` objects, which have no radial function to compare with.
    """
    spec = parse_object_spec(spec) if isinstance(spec, str) else spec
    d = np.asarray(directions_O, float)
    if spec.kind == "cone_sphere":
        return np.asarray(cone_sphere_radius(d, *spec.parameters), float)
    surface = object_surface(spec)
    if surface is None:
        raise ExplorationError(f"no radial function to evaluate a {spec.kind!r} object against")
    azimuth = np.arctan2(d[:, 1], d[:, 0])
    elevation = np.arcsin(np.clip(d[:, 2], -1.0, 1.0))
    return np.asarray(surface.radius(azimuth, elevation), float)


def _fit_radius_along(fit: FitResult, p_E: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(p_E, axis=1)
    u = np.arctan2(p_E[:, 1], p_E[:, 0])
    v = np.arcsin(np.clip(p_E[:, 2] / np.maximum(n, 1e-300), -1.0, 1.0))
    return fit.radius(u, v)


def ray_exit(fit: FitResult, X_OE: RigidTransform, directions_O) -> np.ndarray:
    """Distance (m) from O's origin along each unit direction (n, 3) at which the ray leaves
    the fitted surface (given in E), by bisection on ``|x_E| - rho_E(x_E / |x_E|)``.

    Raises
    ------
    ExplorationError
        If O's origin is not inside the fitted surface.
    """
    d_O = np.asarray(directions_O, float)
    X_EO = X_OE.inverse()
    o_E = X_EO.translation()
    d_E = d_O @ X_EO.rotation().matrix().T
    inside = np.linalg.norm(o_E) - _fit_radius_along(fit, o_E[None, :])[0]
    if not inside < 0:
        raise ExplorationError(f"O's origin lies {inside * 1e3:.2f} mm outside the "
                               f"reconstruction: the frames are not aligned")
    lo = np.zeros(len(d_O))
    hi = np.full(len(d_O), 4.0 * float(np.max(np.abs(fit.coefficients[0]))) + 1.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        x = o_E + mid[:, None] * d_E
        outside = np.linalg.norm(x, axis=1) > _fit_radius_along(fit, x)
        hi = np.where(outside, mid, hi)
        lo = np.where(outside, lo, mid)
    return 0.5 * (lo + hi)


def radial_errors(fit: FitResult, X_OE: RigidTransform, spec) -> tuple[np.ndarray, np.ndarray]:
    """The fit's radial error (m) along 2000 Fibonacci directions from O's origin (its ray exit
    less the true radius), and the true radii (m) there: :func:`evaluate_reconstruction`'s
    ``rms_radial_error`` is the first's rms, ``mean_radius`` the second's mean."""
    d = fibonacci_directions(2000)
    rho = true_radius(spec, d)
    return ray_exit(fit, X_OE, d) - rho, rho


def evaluate_reconstruction(fit: FitResult, X_OE: RigidTransform, spec) -> dict:
    """Accuracy of a fit (in E) against the true object (in O); see the module docstring.

    Returns
    -------
    dict
        ``mean_radius`` (m), ``rms_radial_error`` (m), ``rms_radial_error_rel``,
        ``max_radial_error`` (m), ``hausdorff`` (m), ``hausdorff_rel``.
    """
    from scipy.spatial import cKDTree

    error, rho = radial_errors(fit, X_OE, spec)
    dense = fibonacci_directions(10242)
    true_points = true_radius(spec, dense)[:, None] * dense
    fit_points = ray_exit(fit, X_OE, dense)[:, None] * dense
    h = max(cKDTree(true_points).query(fit_points)[0].max(),
            cKDTree(fit_points).query(true_points)[0].max())
    mean = float(np.mean(rho))
    rms = float(np.sqrt(np.mean(error**2)))
    return {"mean_radius": mean, "rms_radial_error": rms, "rms_radial_error_rel": rms / mean,
            "max_radial_error": float(np.max(np.abs(error))), "hausdorff": float(h),
            "hausdorff_rel": float(h) / mean}




def reconstruction_mesh(fit: FitResult, X_OE: RigidTransform, subdivisions: int = 5):
    """The reconstruction as a trimesh in the object's frame O (metres): an icosphere's
    directions (in E) scaled by the fitted radius, moved by ``X_OE``."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    d = np.asarray(sphere.vertices, float)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p_E = _fit_radius_along(fit, d)[:, None] * d
    p_O = p_E @ X_OE.rotation().matrix().T + X_OE.translation()
    return trimesh.Trimesh(vertices=p_O, faces=np.asarray(sphere.faces), process=False)

