"""Surfaces, charts and geodesics against closed forms and independent computations; the
rotation exponential and the Fibonacci lattice of directions."""

import numpy as np
import pytest

from drake_dxgrip.errors import GeometryError
from drake_dxgrip.geometry import (
    DEFAULT_CHARTS,
    Ellipsoid,
    Sphere,
    SphericalChart,
    SphericalHarmonicSurface,
    SurfaceCoordinates,
    geodesic,
    geodesic_between,
    geodesics,
)
from drake_dxgrip.geometry.harmonics import n_coefficients
from drake_dxgrip.geometry.lattice import fibonacci_directions
from drake_dxgrip.geometry.rotations import exp_so3, log_so3

Y00 = 1.0 / np.sqrt(4.0 * np.pi)


def bumpy_surface(seed=3, degree=4, scale=0.006):
    """A smooth star-shaped surface of mean radius 5 cm with random harmonic bumps."""
    rng = np.random.default_rng(seed)
    coefficients = scale * rng.standard_normal(n_coefficients(degree))
    coefficients[0] = 0.05 / Y00
    return SphericalHarmonicSurface(coefficients)


def ellipsoid_curvatures(semi_axes, p):
    """Closed-form Gaussian and mean curvature of an ellipsoid at points p (n, 3)."""
    a2 = semi_axes**2
    h2 = np.sum(p**2 / a2**2, axis=-1)
    K = 1.0 / (np.prod(a2) * h2**2)
    H = (np.sum(a2) - np.sum(p**2, axis=-1)) / (2.0 * np.prod(a2) * h2**1.5)
    return K, H


def random_uv(rng, n, max_elevation=1.2):
    return rng.uniform(-np.pi, np.pi, n), rng.uniform(-max_elevation, max_elevation, n)


# -- charts -----------------------------------------------------------------------------------


def test_charts_round_trip_and_cover_every_direction():
    rng = np.random.default_rng(0)
    d = rng.standard_normal((2000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    for chart in DEFAULT_CHARTS:
        assert np.allclose(chart.R_OC.T @ chart.R_OC, np.eye(3))
        assert np.isclose(np.linalg.det(chart.R_OC), 1.0)
        u, v = chart.coordinates(d)
        assert np.allclose(chart.direction(u, v), d, atol=1e-12)
    axes = np.array([c.polar_axis_O for c in DEFAULT_CHARTS])
    best = np.min(np.abs(d @ axes.T), axis=1)
    assert best.max() <= 1 / np.sqrt(3) + 1e-12  # elevation <= 35.3 deg in the best chart


def test_chart_from_polar_axis_and_bad_rotations():
    chart = SphericalChart.from_polar_axis([1.0, 2.0, 2.0])
    assert np.allclose(chart.polar_axis_O, np.array([1, 2, 2]) / 3.0)
    assert np.allclose(chart.direction(0.3, np.pi / 2), chart.polar_axis_O)
    with pytest.raises(GeometryError, match="proper rotation"):
        SphericalChart(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(GeometryError, match="non-zero"):
        SphericalChart.from_polar_axis([0.0, 0.0, 0.0])
    with pytest.raises(GeometryError, match="parallel"):
        Sphere(0.1, charts=[DEFAULT_CHARTS[0], DEFAULT_CHARTS[0]])


# -- local geometry -----------------------------------------------------------------------------


def test_sphere_closed_forms():
    r = 0.05
    rng = np.random.default_rng(1)
    u, v = random_uv(rng, 50)
    geo = Sphere(r).local_geometry(0, u, v)
    d = DEFAULT_CHARTS[0].direction(u, v)
    assert np.allclose(geo.p, r * d, atol=1e-15)
    assert np.allclose(geo.normal, d)
    assert np.allclose(geo.gaussian_curvature, 1 / r**2)
    assert np.allclose(geo.mean_curvature, 1 / r)
    assert np.allclose(geo.principal_curvatures, 1 / r)
    assert np.allclose(geo.area_element, r**2 * np.cos(v))
    G = geo.christoffel  # Gamma[k, i, j]; k, i, j in (u, v)
    assert np.allclose(G[:, 0, 0, 1], -np.tan(v))
    assert np.allclose(G[:, 0, 1, 0], -np.tan(v))
    assert np.allclose(G[:, 1, 0, 0], np.sin(v) * np.cos(v))
    assert np.allclose(G[:, 0, 0, 0], 0) and np.allclose(G[:, 1, 1, 1], 0)
    assert np.allclose(G[:, 0, 1, 1], 0) and np.allclose(G[:, 1, 0, 1], 0)
    # Connection form of e1 = f_u/|f_u| on the sphere: omega = (sin v, 0).
    assert np.allclose(geo.connection_form, np.column_stack([np.sin(v), 0 * v]))
    R = geo.gauss_frame
    assert np.allclose(np.einsum("nji,njk->nik", R, R), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)


@pytest.mark.parametrize("chart", [0, 1, 2])
def test_ellipsoid_closed_forms(chart):
    axes = np.array([0.15, 0.12, 0.08])
    surface = Ellipsoid(*axes)
    rng = np.random.default_rng(2 + chart)
    u, v = random_uv(rng, 200)
    geo = surface.local_geometry(chart, u, v)
    p = geo.p
    assert np.allclose(np.sum(p**2 / axes**2, axis=1), 1.0)
    n = p / axes**2
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert np.allclose(geo.normal, n, atol=1e-13)
    K, H = ellipsoid_curvatures(axes, p)
    assert np.allclose(geo.gaussian_curvature, K, rtol=1e-11)
    assert np.allclose(geo.mean_curvature, H, rtol=1e-11)
    k1, k2 = geo.principal_curvatures.T
    assert np.allclose(k1 * k2, K, rtol=1e-9) and np.all(k1 > 0)


def test_second_derivatives_against_finite_differences():
    surface = bumpy_surface()
    rng = np.random.default_rng(4)
    for chart in range(3):
        u, v = random_uv(rng, 20)
        geo = surface.local_geometry(chart, u, v)
        h = 1e-5

        def f(du, dv, chart=chart, u=u, v=v):
            return surface.point(chart, u + du, v + dv)

        assert np.allclose(geo.f_u, (f(h, 0) - f(-h, 0)) / (2 * h), atol=1e-9)
        assert np.allclose(geo.f_v, (f(0, h) - f(0, -h)) / (2 * h), atol=1e-9)
        fuu = (f(h, 0) - 2 * f(0, 0) + f(-h, 0)) / h**2
        fuv = (f(h, h) - f(h, -h) - f(-h, h) + f(-h, -h)) / (4 * h**2)
        fvv = (f(0, h) - 2 * f(0, 0) + f(0, -h)) / h**2
        for analytic, numeric in ((geo.f_uu, fuu), (geo.f_uv, fuv), (geo.f_vv, fvv)):
            assert np.allclose(analytic, numeric, atol=2e-5)


def total_curvature(surface, n=400):
    """Gauss--Bonnet: integral of K dA over the surface by Gauss--Legendre in elevation."""
    x, w = np.polynomial.legendre.leggauss(n)
    v = x * np.pi / 2
    u = (np.arange(2 * n) + 0.5) * np.pi / n
    U, V = np.meshgrid(u, v)
    geo = surface.local_geometry(0, U, V)
    integrand = geo.gaussian_curvature * geo.area_element
    return np.sum(integrand * w[:, None]) * (np.pi / 2) * (np.pi / n)


@pytest.mark.parametrize(
    "surface", [Sphere(0.05), Ellipsoid(0.15, 0.12, 0.08), bumpy_surface()], ids=repr
)
def test_gauss_bonnet_total_curvature_is_4pi(surface):
    assert total_curvature(surface) == pytest.approx(4 * np.pi, abs=1e-8)


def test_harmonic_surface_of_degree_zero_is_a_sphere():
    surface = SphericalHarmonicSurface([0.07 / Y00])
    rng = np.random.default_rng(5)
    u, v = random_uv(rng, 30)
    geo = surface.local_geometry(1, u, v)
    assert np.allclose(np.linalg.norm(geo.p, axis=1), 0.07)
    assert np.allclose(geo.gaussian_curvature, 1 / 0.07**2)
    assert np.allclose(surface.radius(u, v), 0.07)


def test_harmonic_surface_rejects_non_positive_radius():
    coefficients = np.zeros(4)
    coefficients[0] = 0.01 / Y00
    coefficients[2] = 0.05  # a z-dipole larger than the mean radius
    with pytest.raises(GeometryError, match="not positive everywhere"):
        SphericalHarmonicSurface(coefficients)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: Sphere(0.0), "sphere radius"),
        (lambda: Sphere(-0.1), "sphere radius"),
        (lambda: Sphere(float("nan")), "sphere radius"),
        (lambda: Ellipsoid(0.1, -0.2, 0.1), "semi-axis b"),
        (lambda: Ellipsoid(0.1, 0.2, float("inf")), "semi-axis c"),
    ],
)
def test_bad_surface_parameters(make, match):
    with pytest.raises(GeometryError, match=match):
        make()


# -- support, mesh ------------------------------------------------------------------------------


def test_support_points_closed_form_and_generic_agree():
    from drake_dxgrip.geometry.surfaces import Surface

    surface = Ellipsoid(0.15, 0.12, 0.08)
    rng = np.random.default_rng(6)
    for w in rng.standard_normal((10, 3)):
        closed = surface.support_point(w)
        generic = Surface.support_point(surface, w)  # mesh + Newton, no closed form
        assert np.allclose(closed, generic, atol=1e-10)
        mesh = surface.to_trimesh(subdivisions=4)
        assert surface.support_function(w) >= np.max(mesh.vertices @ w) - 1e-12
    with pytest.raises(GeometryError, match="support direction"):
        surface.support_point([0.0, 0.0, 0.0])


def test_mesh_export_is_watertight_and_outward():
    surface = Ellipsoid(0.15, 0.12, 0.08)
    mesh = surface.to_trimesh(subdivisions=5)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0
    assert mesh.volume == pytest.approx(4 / 3 * np.pi * 0.15 * 0.12 * 0.08, rel=1e-3)
    bumpy = bumpy_surface().to_trimesh(subdivisions=4)
    assert bumpy.is_watertight and bumpy.volume > 0


# -- geodesics ----------------------------------------------------------------------------------


def great_circle(p0, t0, r, s):
    return np.cos(s / r) * p0 + r * np.sin(s / r) * t0


def test_sphere_geodesics_are_great_circles_even_through_poles():
    r = 0.05
    surface = Sphere(r)
    # Start on the equator of chart 0 heading north: passes through O's +z pole.
    start = SurfaceCoordinates(0, [0.4, 0.0])
    g = geodesic(surface, start, np.pi / 2, 2.5 * r)
    assert len(set(g.chart.tolist())) > 1  # it switched chart near the pole
    p0, t0 = g.points_O[0], g.tangents_O[0]
    assert np.allclose(t0, [0, 0, 1], atol=1e-12)
    for s, p in zip(g.s, g.points_O):
        assert np.allclose(p, great_circle(p0, t0, r, s), atol=1e-10)
    assert np.allclose(np.linalg.norm(g.tangents_O, axis=1), 1.0, atol=1e-9)
    # Normal Jacobi field on a sphere: m(s) = r sin(s / r).
    assert np.allclose(g.jacobi, r * np.sin(g.s / r), atol=1e-10)


def test_spheroid_geodesics_keep_clairauts_constant():
    surface = Ellipsoid(0.15, 0.15, 0.09)  # a surface of revolution about z
    g = geodesic(surface, SurfaceCoordinates(0, [0.2, 0.3]), 0.9, 0.6)
    p, t = g.points_O, g.tangents_O
    # Clairaut: the distance from the axis times the sine of the angle with the meridian,
    # i.e. the z-component of p x t, is constant along a geodesic.
    clairaut = np.cross(p, t)[:, 2]
    assert np.ptp(clairaut) < 1e-9


def test_geodesic_speed_and_batch_agree_with_single():
    surface = Ellipsoid(0.15, 0.12, 0.08)
    rng = np.random.default_rng(7)
    d = rng.standard_normal((40, 3))
    starts = surface.point_in_direction(d)
    directions = rng.standard_normal((40, 3))
    ends, tangents = geodesics(surface, starts, directions, 0.05)
    for i in range(0, 40, 7):
        geo = surface.geometry_at(starts[i])
        t = directions[i] - (directions[i] @ geo.normal) * geo.normal
        g = geodesic(surface, starts[i], t, 0.05)
        assert np.allclose(g.points_O[-1], ends[i], atol=1e-10)
        assert np.allclose(g.tangents_O[-1], tangents[i], atol=1e-9)
        # The curve really has length 0.05: sum of chords of the samples is below it.
        chords = np.linalg.norm(np.diff(g.points_O, axis=0), axis=1).sum()
        assert chords <= 0.05 + 1e-12 and chords > 0.05 * 0.99
    assert np.allclose(np.linalg.norm(tangents, axis=1), 1.0, atol=1e-9)


@pytest.mark.parametrize("surface", [Ellipsoid(0.15, 0.12, 0.08), bumpy_surface()], ids=repr)
def test_geodesic_between_hits_the_target(surface):
    rng = np.random.default_rng(8)
    for _ in range(5):
        a = surface.point_in_direction(rng.standard_normal(3))
        geo = surface.geometry_at(a)
        R = geo.gauss_frame
        theta = rng.uniform(0, 2 * np.pi)
        target = geodesic(surface, a, theta, 0.04).points_O[-1]
        g = geodesic_between(surface, a, target)
        assert np.allclose(g.points_O[-1], target, atol=1e-10)
        assert g.length == pytest.approx(0.04, abs=1e-9)  # it found the same short geodesic
        assert np.allclose(g.tangents_O[0], np.cos(theta) * R[:, 0] + np.sin(theta) * R[:, 1],
                           atol=1e-7)


def test_geodesic_between_on_sphere_is_the_arc():
    r = 0.05
    surface = Sphere(r)
    a = np.array([r, 0, 0])
    b = r * np.array([np.cos(0.7), 0.0, np.sin(0.7)])
    assert geodesic_between(surface, a, b).length == pytest.approx(0.7 * r, abs=1e-11)


def test_bad_geodesic_input():
    surface = Ellipsoid(0.15, 0.12, 0.08)
    start = SurfaceCoordinates(0, [0.1, 0.1])
    with pytest.raises(GeometryError, match="length"):
        geodesic(surface, start, 0.0, -0.1)
    with pytest.raises(GeometryError, match="not tangent"):
        geodesic(surface, start, [0.0, 0.0, 1.0], 0.1)
    with pytest.raises(GeometryError, match="angle must be finite"):
        geodesic(surface, start, float("nan"), 0.1)
    a = surface.point(0, 0.0, 0.0)
    b = surface.point(0, np.pi, 0.0)
    with pytest.raises(GeometryError, match="did not converge"):
        geodesic_between(surface, a, b)


@pytest.mark.parametrize(
    "surface", [Sphere(0.05), Ellipsoid(0.15, 0.12, 0.08), bumpy_surface()], ids=repr
)
def test_float_and_array_jets_agree_in_every_kind_of_chart(surface):
    import math

    tilted = SphericalChart.from_polar_axis([0.3, -0.5, 0.8], "tilted")
    surface.charts = surface.charts + (tilted,)  # a chart that is not an axis permutation
    rng = np.random.default_rng(9)
    u, v = random_uv(rng, 5)
    for chart in range(len(surface.charts)):
        arrays = surface.surface_jet(chart, u, v, np)
        for i in range(len(u)):
            floats = surface.surface_jet(chart, float(u[i]), float(v[i]), math)
            for a, f in zip(arrays, floats):
                assert np.allclose([np.broadcast_to(c, u.shape)[i] for c in a], f, atol=1e-14)
    geo = surface.local_geometry(3, u, v)
    assert np.allclose(geo.p, surface.point(3, u, v))


def test_exp_so3_and_fibonacci_directions():
    w = np.array([0.3, -0.2, 0.5])
    R = exp_so3(w, 0.7)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(R @ w, w, atol=1e-12)
    assert np.arccos((np.trace(R) - 1) / 2) == pytest.approx(np.linalg.norm(w) * 0.7)
    d = fibonacci_directions(2000)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.linalg.norm(d.mean(axis=0)) < 1e-3  # spread evenly


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-4, 0.3, 2.0, 3.1])
def test_log_so3_inverts_exp_so3_below_pi(angle):
    """The rotation vector of exp([w]x) is w (scipy's rotation vector independently), from
    the identity and the small angles of one reconstructor update to nearly a half turn."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(int(angle * 1e3))
    axis = rng.normal(size=3)
    w = angle * axis / np.linalg.norm(axis)
    R = exp_so3(w, 1.0)
    np.testing.assert_allclose(log_so3(R), w, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log_so3(R), Rotation.from_matrix(R).as_rotvec(), rtol=0,
                               atol=1e-10)
