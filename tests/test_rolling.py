"""Rolling on a plane: geodesics become straight lines, loops produce Gauss--Bonnet holonomy,
charts do not matter, velocities match finite differences of poses, bad input is refused; the
angular velocity of an object from two no-slip contacts."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_dxgrip.errors import RollingError
from drake_dxgrip.geometry import (
    DEFAULT_CHARTS,
    Ellipsoid,
    Sphere,
    SphericalHarmonicSurface,
    geodesic,
    geodesics,
)
from drake_dxgrip.geometry.harmonics import degree_order, n_coefficients
from drake_dxgrip.geometry.rotations import wrap_angle
from drake_dxgrip.rolling import (
    RollingState,
    angular_velocity,
    change_chart,
    geodesic_polygon_plane_path,
    pose_from_state,
    resting_pose,
    roll_from_state,
    roll_on_plane,
    solve_angular_velocity,
    spatial_velocity,
    state_from_pose,
)

Y00 = 1.0 / np.sqrt(4.0 * np.pi)


def bumpy_surface(seed=3, degree=4, scale=0.02):
    """A convex spherical-harmonic surface, mean radius 5 cm, radii from about 4 to 6 cm."""
    rng = np.random.default_rng(seed)
    degrees, _ = degree_order(degree)
    coefficients = scale * rng.standard_normal(n_coefficients(degree)) / (1 + degrees) ** 2
    coefficients[0] = 0.05 / Y00
    return SphericalHarmonicSurface(coefficients)


def rotation_angle(R_a, R_b):
    return RotationMatrix(R_a.matrix().T @ R_b.matrix()).ToAngleAxis().angle()


def rest(surface, rpy, contact_xy=(0.0, 0.0)):
    """X_PO with orientation ``rpy`` (rad) resting on the plane at ``contact_xy``."""
    return resting_pose(surface, contact_xy, RotationMatrix(RollPitchYaw(rpy)))


SURFACES = [Sphere(0.05), Ellipsoid(0.15, 0.12, 0.08), bumpy_surface()]


# -- state <-> pose ---------------------------------------------------------------------------


@pytest.mark.parametrize("surface", SURFACES, ids=repr)
def test_pose_and_state_round_trip(surface):
    rng = np.random.default_rng(0)
    for _ in range(10):
        X_PO = rest(surface, rng.uniform(-np.pi, np.pi, 3), rng.normal(size=2))
        state = state_from_pose(surface, X_PO)
        X_back = pose_from_state(surface, state)
        assert np.allclose(X_back.GetAsMatrix4(), X_PO.GetAsMatrix4(), atol=1e-10)
        for chart in range(3):
            other = change_chart(surface, state, chart)
            assert other.chart == chart
            assert np.allclose(pose_from_state(surface, other).GetAsMatrix4(),
                               X_PO.GetAsMatrix4(), atol=1e-10)
        # The pose accepts a 4x4 array too.
        assert state_from_pose(surface, X_PO.GetAsMatrix4()).x == pytest.approx(state.x)


def test_pose_from_state_rests_on_the_plane_with_contact_at_x():
    surface = Ellipsoid(0.15, 0.12, 0.08)
    state = RollingState(1, [0.4, -0.3], [0.2, -0.1], 0.7)
    X_PO = pose_from_state(surface, state)
    mesh = surface.to_trimesh(subdivisions=5)
    p_P = X_PO.multiply(mesh.vertices.T).T
    assert p_P[:, 2].min() > -1e-12  # nothing below the plane
    p_PC = X_PO.multiply(surface.point(1, 0.4, -0.3))
    assert np.allclose(p_PC, [0.2, -0.1, 0.0], atol=1e-14)


# -- geodesics are straight lines ------------------------------------------------------------


@pytest.mark.parametrize("surface", SURFACES, ids=repr)
def test_rolling_along_a_straight_line_traces_the_geodesic(surface):
    rng = np.random.default_rng(1)
    for _ in range(4):
        X_PO = rest(surface, rng.uniform(-np.pi, np.pi, 3))
        heading = rng.uniform(-np.pi, np.pi)
        length = 0.12
        end = length * np.array([np.cos(heading), np.sin(heading)])
        result = roll_on_plane(surface, X_PO, [[0.0, 0.0], end])
        # The object's tangent whose image on the plane is the heading.
        R_PO = X_PO.rotation().matrix()
        t_O = R_PO.T @ [np.cos(heading), np.sin(heading), 0.0]
        p_OC = R_PO.T @ (-X_PO.translation())
        g = geodesic(surface, p_OC, t_O, length)
        assert np.allclose(result.contact_points_O[-1], g.points_O[-1], atol=1e-8)
        # Intermediate contacts lie on the same geodesic, at the same arclength.
        ends, _ = geodesics(surface, np.tile(p_OC, (len(result.s), 1)),
                            np.tile(t_O, (len(result.s), 1)), result.s)
        assert np.allclose(result.contact_points_O, ends, atol=1e-8)
        # The final pose still rests on the plane with its contact at the path's end.
        assert np.allclose(result.X_PO.multiply(result.contact_points_O[-1]),
                           [end[0], end[1], 0.0], atol=1e-12)
        state_from_pose(surface, result.X_PO, resting_tolerance=1e-9)


# -- holonomy: Gauss--Bonnet ------------------------------------------------------------------


def solid_angle_of_curve(normals):
    """Solid angle (sr) enclosed by a closed curve on the unit sphere given by dense samples,
    left of the direction of travel: fan of Van Oosterom--Strackee triangles from the centroid
    direction, Richardson-extrapolated over two sample densities (error O(h^2))."""

    def fan(n):
        c = n.mean(axis=0)
        c /= np.linalg.norm(c)
        a, b = n, np.roll(n, -1, axis=0)
        num = np.einsum("ij,ij->i", a, np.cross(b, np.broadcast_to(c, a.shape)))
        den = 1 + a @ c + b @ c + np.einsum("ij,ij->i", a, b)
        return 2 * np.sum(np.arctan2(num, den))

    return (4 * fan(normals) - fan(normals[::2])) / 3


def gauss_image_quadrature(surface, sides, samples_per_side=2000):
    """Integral of K dA over the region left of the polygon: the solid angle of the Gauss image
    of its boundary (for a convex surface), by dense sampling of each side."""
    normals = []
    for side in sides:
        s = np.linspace(0, side.length, samples_per_side, endpoint=False)
        p0 = np.tile(side.points_O[0], (len(s), 1))
        t0 = np.tile(side.tangents_O[0], (len(s), 1))
        ends, _ = geodesics(surface, p0, t0, s)
        normals.extend(surface.geometry_at(ends).normal)
    return solid_angle_of_curve(np.array(normals))


def spherical_polygon_area(vertices_unit):
    """Area of a geodesic polygon on the unit sphere (fan from vertex 0, closed form)."""
    total = 0.0
    a = vertices_unit[0]
    for b, c in zip(vertices_unit[1:-1], vertices_unit[2:]):
        num = a @ np.cross(b, c)
        den = 1 + a @ b + b @ c + c @ a
        total += 2 * np.arctan2(num, den)
    return total


def roll_around(surface, X_PO, vertices_O):
    polygon = geodesic_polygon_plane_path(surface, X_PO, vertices_O)
    sides, turning = polygon.sides, polygon.turning_angles
    result = roll_on_plane(surface, X_PO, polygon.plane_path)
    start = state_from_pose(surface, X_PO)
    end = change_chart(surface, result.final_state, start.chart)
    assert np.allclose(end.u, start.u, atol=1e-8), "the contact did not come back"
    return wrap_angle(end.psi - start.psi), sides, turning, result


def test_sphere_holonomy_equals_enclosed_area_over_r_squared():
    r = 0.05
    surface = Sphere(r)
    X_PO = rest(surface, [0.3, -0.2, 0.5])
    p_OC = X_PO.rotation().matrix().T @ (-X_PO.translation())
    e1 = surface.geometry_at(p_OC).gauss_frame[:, 0]
    for size, sides in ((0.02, 3), (0.03, 4), (0.04, 5)):
        # A polygon turning left about the outward normal, starting at the contact.
        angles = np.linspace(0, 2 * np.pi, sides, endpoint=False)
        centre = geodesic(surface, p_OC, e1, size).points_O[-1]
        cu = centre / r
        a = np.cross(cu, np.cross(p_OC / r, cu))
        a /= np.linalg.norm(a)
        b = np.cross(cu, a)
        rad = np.arccos(np.clip(cu @ p_OC / r, -1, 1))
        verts = [r * (np.cos(rad) * cu + np.sin(rad) * (np.cos(t) * a + np.sin(t) * b))
                 for t in angles]
        if np.cross(verts[1] - verts[0], verts[2] - verts[1]) @ cu < 0:
            verts = verts[:1] + verts[1:][::-1]
        dpsi, _, turning, _ = roll_around(surface, X_PO, np.array(verts))
        area = spherical_polygon_area(np.array(verts) / r)
        assert area > 0
        assert dpsi == pytest.approx(area, abs=1e-6)  # integral of K dA = area / r^2
        assert dpsi == pytest.approx(2 * np.pi - turning.sum(), abs=1e-6)
        # Reversed, the holonomy changes sign.
        dpsi_rev, *_ = roll_around(surface, X_PO, np.array(verts[:1] + verts[1:][::-1]))
        assert dpsi_rev == pytest.approx(-area, abs=1e-6)


@pytest.mark.parametrize(
    "axes, rpy",
    [((0.15, 0.15, 0.10), (0.2, 0.4, 0.1)), ((0.15, 0.12, 0.08), (1.1, -0.3, 2.0)),
     ((0.06, 0.05, 0.04), (-0.5, 1.2, 0.3))],
)
def test_ellipsoid_holonomy_equals_integral_of_gaussian_curvature(axes, rpy):
    surface = Ellipsoid(*axes)
    X_PO = rest(surface, rpy)
    p_OC = X_PO.rotation().matrix().T @ (-X_PO.translation())
    rng = np.random.default_rng(int(1000 * axes[2]))
    geo = surface.geometry_at(p_OC)
    scale = 0.35 * min(axes)
    # A convex quadrilateral around a point near the contact, turning left about n.
    verts = [p_OC]
    base = rng.uniform(0, 2 * np.pi)
    for k, t in enumerate(base + np.array([0.5, 1.9, 3.6])):
        direction = np.cos(t) * geo.gauss_frame[:, 0] + np.sin(t) * geo.gauss_frame[:, 1]
        verts.append(geodesic(surface, p_OC, direction, scale * (1 + 0.2 * k)).points_O[-1])
    verts = np.array(verts)
    # Make it a loop that turns left about the outward normal.
    if geodesic_polygon_plane_path(surface, X_PO, verts).turning_angles.sum() < 0:
        verts = np.array([verts[0]] + list(verts[1:][::-1]))
    dpsi, sides, turning, result = roll_around(surface, X_PO, verts)
    quadrature = gauss_image_quadrature(surface, sides)
    assert quadrature > 0.05  # a loop enclosing real curvature
    assert dpsi == pytest.approx(quadrature, abs=1e-6)
    assert dpsi == pytest.approx(2 * np.pi - turning.sum(), abs=1e-6)


# -- charts and poles -------------------------------------------------------------------------


def test_rolling_across_a_pole_does_not_depend_on_the_charts():
    axes = (0.15, 0.12, 0.08)
    default = Ellipsoid(*axes)
    other = Ellipsoid(*axes, charts=[DEFAULT_CHARTS[1], DEFAULT_CHARTS[2]])
    # O's z axis horizontal, along the plane's x: rolling along x passes over O's +-z poles.
    X_PO = rest(default, [np.pi / 2, 0.0, np.pi / 2 + 0.05])
    state = change_chart(default, state_from_pose(default, X_PO), 0)
    path = [[0, 0], [0.25, 0.01], [0.5, -0.02], [0.3, 0.05]]
    a = roll_from_state(default, state, path)
    b = roll_on_plane(other, X_PO, path)
    assert a.chart_switches > 0
    assert np.max(np.abs(a.u[:, 1])) < np.deg2rad(61)  # it never went near a pole
    assert b.chart_switches == 0
    assert rotation_angle(a.X_PO.rotation(), b.X_PO.rotation()) < 1e-8
    assert np.allclose(a.X_PO.translation(), b.X_PO.translation(), atol=1e-8)


# -- velocities -------------------------------------------------------------------------------


@pytest.mark.parametrize("surface", SURFACES, ids=repr)
def test_angular_velocity_matches_finite_differences_of_poses(surface):
    X_PO = rest(surface, [0.4, 0.9, -0.2])
    state = state_from_pose(surface, X_PO)
    v_P = np.array([0.6, -0.8])
    h = 1e-5
    plus = roll_from_state(surface, state, [state.x, state.x + h * v_P]).X_PO
    minus = roll_from_state(surface, state, [state.x, state.x - h * v_P]).X_PO
    R_rel = plus.rotation().matrix() @ minus.rotation().matrix().T
    aa = RotationMatrix(R_rel).ToAngleAxis()
    w_fd = aa.axis() * aa.angle() / (2 * h)
    w_PO_P, v_PO_P = spatial_velocity(surface, state, v_P)
    assert np.allclose(w_PO_P, w_fd, rtol=1e-6, atol=1e-6)
    assert abs(w_PO_P[2]) < 1e-12  # no spin
    assert np.allclose(angular_velocity(surface, state, v_P), w_PO_P)
    v_fd = (plus.translation() - minus.translation()) / (2 * h)
    assert np.allclose(v_PO_P, v_fd, rtol=1e-6, atol=1e-8)


def test_sphere_roll_closed_form():
    r = 0.05
    result = roll_on_plane(Sphere(r), RigidTransform([0, 0, r]), [[0, 0], [0.1, 0], [0.1, 0.07]])
    R_expected = (RotationMatrix.MakeXRotation(-0.07 / r) @ RotationMatrix.MakeYRotation(0.1 / r))
    assert rotation_angle(result.X_PO.rotation(), R_expected) < 1e-9
    assert np.allclose(result.X_PO.translation(), [0.1, 0.07, r], atol=1e-12)


# -- bad input --------------------------------------------------------------------------------


def test_bad_rolling_input_is_refused_with_the_numbers():
    surface = Ellipsoid(0.15, 0.12, 0.08)
    X_PO = RigidTransform([0.0, 0.0, 0.08])
    with pytest.raises(RollingError, match=r"does not start at the contact.*10 mm"):
        roll_on_plane(surface, X_PO, [[0.01, 0.0], [0.1, 0.0]])
    with pytest.raises(RollingError, match=r"non-finite entries in rows \[1\]"):
        roll_on_plane(surface, X_PO, [[0.0, 0.0], [np.nan, 0.0]])
    with pytest.raises(RollingError, match=r"shape \(n, 2\)"):
        roll_on_plane(surface, X_PO, [0.0, 0.0, 1.0])
    with pytest.raises(RollingError, match=r"not resting on the plane.*1 mm above"):
        roll_on_plane(surface, RigidTransform([0.0, 0.0, 0.081]), [[0.0, 0.0]])
    with pytest.raises(RollingError, match=r"not resting on the plane.*2 mm below"):
        roll_on_plane(surface, RigidTransform([0.0, 0.0, 0.078]), [[0.0, 0.0]])
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(RollingError, match="not a proper rotation"):
        roll_on_plane(surface, bad, [[0.0, 0.0]])
    nan_pose = np.eye(4)
    nan_pose[2, 3] = np.nan
    with pytest.raises(RollingError, match="non-finite"):
        roll_on_plane(surface, nan_pose, [[0.0, 0.0]])
    # A path of one point is no motion at all.
    still = roll_on_plane(surface, X_PO, [[0.0, 0.0]])
    assert np.allclose(still.X_PO.GetAsMatrix4(), X_PO.GetAsMatrix4(), atol=1e-12)


def test_non_convex_object_that_would_touch_elsewhere_is_refused():
    rng = np.random.default_rng(3)
    coefficients = 0.006 * rng.standard_normal(n_coefficients(4))
    coefficients[0] = 0.05 / Y00
    surface = SphericalHarmonicSurface(coefficients)
    assert not surface.is_convex
    X_PO = rest(surface, [0.0, 0.0, 0.0])
    path = [[0, 0], [0.15, 0], [0.15, 0.1]]
    with pytest.raises(RollingError, match=r"stopped resting.*by s = .* m.* mm below the plane"):
        roll_on_plane(surface, X_PO, path)
    # Unchecked, the same motion sinks into the plane: the check is what catches it.
    sunk = roll_on_plane(surface, X_PO, path, check_resting=False)
    with pytest.raises(RollingError, match="below z = 0"):
        state_from_pose(surface, sunk.X_PO)
    assert bumpy_surface().is_convex and Ellipsoid(0.1, 0.2, 0.3).is_convex


def test_angular_velocity_from_two_no_slip_contacts_and_the_soft_finger():
    rng = np.random.default_rng(1)
    for _ in range(20):
        w = rng.normal(size=3)
        o = rng.normal(size=3) * 0.01
        v_o = rng.normal(size=3) * 0.01
        c1, c2 = o + [0, 0, 0.02], o + rng.normal(size=3) * 0.005 - [0, 0, 0.02]
        n = np.array([0.0, 0.1, 1.0]) / np.linalg.norm([0.0, 0.1, 1.0])
        v1, v2 = (v_o + np.cross(w, c - o) for c in (c1, c2))
        got = solve_angular_velocity(c1, c2, v1, v2, n, w @ n)
        np.testing.assert_allclose(got, w, atol=1e-9)
    # Where well posed the normal equations give the SVD least squares' answer, for data no
    # rigid motion fits too.
    from drake_dxgrip.geometry.rotations import skew

    for _ in range(50):
        c1, c2, v1, v2 = rng.normal(size=(4, 3)) * [[0.01], [0.01], [0.02], [0.02]]
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        e = (c2 - c1) / np.linalg.norm(c2 - c1)
        if abs(e @ n) < 0.1:
            continue
        spin = float(rng.normal())
        s = np.linalg.norm(c2 - c1)
        A = np.vstack([-skew(c2 - c1), s * n[None]])
        expected = np.linalg.lstsq(A, np.r_[v2 - v1, s * spin], rcond=1e-8)[0]
        np.testing.assert_allclose(solve_angular_velocity(c1, c2, v1, v2, n, spin), expected,
                                   rtol=1e-9, atol=1e-12)
    # Degenerate (n perpendicular to c2 - c1): finite, and still right perpendicular to d.
    got = solve_angular_velocity([0, 0, 0], [0, 0, 0.04], [0, 0, 0], [0.004, 0, 0],
                                 [1.0, 0, 0], 0.0)
    np.testing.assert_allclose(np.cross(got, [0, 0, 0.04]), [0.004, 0, 0], atol=1e-12)
