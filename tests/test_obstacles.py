"""Obstacles: walls, ceiling, boxes and workspace against spheres, ellipsoids and meshes."""

import math

import numpy as np
import pytest
from drake_dxgrip.planners.obstacles import (
    SEARCH_DIRECTIONS,
    Obstacles,
    box_signed_distance,
    min_quadratic_over_box,
)
from drake_dxgrip.planners.scenario import PoseSpec, load_scenario
from pydrake.math import RigidTransform, RotationMatrix
from scipy.optimize import lsq_linear
from scipy.spatial.transform import Rotation

from drake_dxgrip.errors import PlanningError, ScenarioError
from drake_dxgrip.geometry import Ellipsoid, Sphere, SphericalHarmonicSurface
from drake_dxgrip.geometry.surfaces import Surface

ELLIPSOID = Ellipsoid(0.15, 0.12, 0.10)


class MeshOnly(Surface):
    """A surface that Obstacles can only see through its mesh (same radial function)."""

    def __init__(self, inner):
        super().__init__()
        self.inner = inner
        self.is_convex = inner.is_convex

    def radial(self, d, derivatives=2):
        return self.inner.radial(d, derivatives)

    def support_point(self, w_O):
        return self.inner.support_point(w_O)


def _rest(surface, R, xy=(0.0, 0.0)):
    """(R, p) of ``surface`` resting on the floor at ``xy`` with orientation R."""
    p_OC = surface.support_point(R.T @ np.array([0.0, 0.0, -1.0]))
    return R, np.array([xy[0], xy[1], 0.0]) - R @ p_OC


def _rest_centred(surface, R):
    """(R, p) of ``surface`` resting on the floor with its centre above the x axis."""
    R, p = _rest(surface, R)
    p[1] = 0.0
    return R, p


def _X(R, p):
    return RigidTransform(RotationMatrix(R), p)


def _rotations(n, seed=0):
    return Rotation.random(n, random_state=seed).as_matrix()


def _surface_points(semi_axes, n=400_000):
    """Near-uniform points of the ellipsoid surface in O (n, 3)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (1.0 + 5.0**0.5) * i
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1) * semi_axes


# -- walls and ceiling --------------------------------------------------------------------------


def test_extents_match_a_fine_mesh():
    # The wall and ceiling distances are exact support-function extents; a fine mesh (its
    # vertices on the surface) reaches them from inside, to within its sagitta.
    width, height = 2.0, 1.0
    obstacles = Obstacles(ELLIPSOID, corridor=(width, height))
    verts = ELLIPSOID.to_trimesh(6).vertices  # 40962 vertices, edges ~3 mm
    for R in _rotations(20):
        p = np.array([0.1, -0.05, 0.3])
        sd = obstacles.signed_distances_Rp(R, p)
        exact = {
            "left wall": 0.5 * width - sd["left wall"],  # max y
            "right wall": 0.5 * width - sd["right wall"],  # max -y
            "ceiling": height - sd["ceiling"],  # max z
        }
        W = verts @ R.T + p
        mesh = {"left wall": W[:, 1].max(), "right wall": -W[:, 1].min(),
                "ceiling": W[:, 2].max()}
        for name in exact:
            assert 0.0 <= exact[name] - mesh[name] < 3e-5, name


def test_ceiling_penetration_of_an_upright_ellipsoid():
    surface = Ellipsoid(0.15, 0.15, 0.10)  # 30 x 30 x 20 cm
    X = _X(*_rest(surface, np.eye(3)))
    assert X.translation()[2] == pytest.approx(0.10)
    low = Obstacles(surface, corridor=(0.55, 0.18))
    assert low.penetrations(X) == [("ceiling", pytest.approx(0.02, abs=1e-12))]
    assert low.clearance(X) == pytest.approx(-0.02, abs=1e-12)
    assert not low.is_free(X)
    with pytest.raises(PlanningError, match="goal pose intersects the ceiling by 20 mm"):
        low.require_free(X, "goal pose")
    high = Obstacles(surface, corridor=(0.55, 0.25))
    assert high.penetrations(X) == []
    assert high.clearance(X) == pytest.approx(0.05, abs=1e-12)  # ceiling 0.05, walls 0.125
    assert high.is_free(X) and high.is_free(X, margin=0.0499)
    assert not high.is_free(X, margin=0.0501)
    high.require_free(X)


def test_wall_penetrations_closed_form():
    surface = Ellipsoid(0.15, 0.12, 0.10)
    obstacles = Obstacles(surface, corridor=(0.55, 0.25))
    # Upright at y = +0.2: the b = 0.12 semi-axis reaches y = 0.32, 0.045 m through the left
    # wall y = 0.275.
    X = _X(*_rest(surface, np.eye(3), (0.3, 0.2)))
    assert obstacles.penetrations(X) == [("left wall", pytest.approx(0.045, abs=1e-12))]
    X = _X(*_rest(surface, np.eye(3), (0.3, -0.2)))
    assert obstacles.penetrations(X) == [("right wall", pytest.approx(0.045, abs=1e-12))]
    # Rolled by theta about x: the half-width is sqrt(b^2 cos^2 + c^2 sin^2) and the height
    # sqrt(b^2 sin^2 + c^2 cos^2) (closed forms of the support function).
    b, c = 0.12, 0.10
    for theta in (0.3, 1.0, math.pi / 2):
        R = RotationMatrix.MakeXRotation(theta).matrix()
        half_width = math.sqrt((b * math.cos(theta)) ** 2 + (c * math.sin(theta)) ** 2)
        half_height = math.sqrt((b * math.sin(theta)) ** 2 + (c * math.cos(theta)) ** 2)
        R_, p = _rest(surface, R)
        assert p[2] == pytest.approx(half_height, abs=1e-12)
        p[:2] = (0.3, 0.2)  # the centre (not the contact) at y = 0.2
        sd = obstacles.signed_distances_Rp(R_, p)
        assert sd["left wall"] == pytest.approx(0.275 - (0.2 + half_width), abs=1e-12)
        assert sd["right wall"] == pytest.approx(0.275 - (half_width - 0.2), abs=1e-12)
        assert sd["ceiling"] == pytest.approx(0.25 - 2 * half_height, abs=1e-12)
        assert obstacles.is_free_Rp(R_, p) == (0.2 + half_width <= 0.275)


def test_workspace():
    obstacles = Obstacles(ELLIPSOID, workspace=([0.5, 0.0], 0.3))
    assert obstacles.contact_in_workspace([0.7, 0.1])
    assert not obstacles.contact_in_workspace([0.9, 0.0])
    assert obstacles.workspace_distance([0.9, 0.0]) == pytest.approx(-0.1)
    rpy = (35, -50, 10)
    for xy, inside in (((0.6, 0.1), True), ((0.5, -0.45), False)):
        X = PoseSpec(list(xy), list(rpy)).pose(ELLIPSOID)
        np.testing.assert_allclose(
            obstacles.contact_point_Rp(X.rotation().matrix(), X.translation()), [*xy, 0.0],
            atol=1e-12)
        assert obstacles.is_free(X) == inside
        pen = obstacles.penetrations(X)
        assert pen == ([] if inside else [("workspace", pytest.approx(0.15, abs=1e-12))])
    # A given contact point is used as is.
    X = PoseSpec([0.6, 0.1], list(rpy)).pose(ELLIPSOID)
    assert not obstacles.is_free(X, p_xy=[0.0, 0.0])
    assert obstacles.penetrations(X, p_xy=[0.0, 0.0]) == [("workspace", pytest.approx(0.2))]
    assert obstacles.is_free(X, margin=0.05) and not obstacles.is_free(X, margin=0.2)


def test_poses_as_rigid_transforms_or_arrays():
    obstacles = Obstacles(Sphere(0.05), corridor=(0.3, 0.2), boxes=[([0.3, 0, 0.05], [.1] * 3)])
    R, p = _rest(obstacles.surface, _rotations(1)[0], (0.27, 0.0))
    X = _X(R, p)
    assert obstacles.penetrations(X) == obstacles.penetrations(X.GetAsMatrix4())
    assert obstacles.is_free(X) == obstacles.is_free(X.GetAsMatrix4()) \
        == obstacles.is_free_Rp(R, p) == obstacles.is_free_Rp(R.tolist(), p.tolist())
    # The sphere reaches x = 0.32, 0.07 m into the box (its other ways out are longer).
    assert obstacles.penetrations(X) == [("box 0", pytest.approx(0.07, abs=1e-9))]


# -- boxes ---------------------------------------------------------------------------------


def test_min_quadratic_over_box_is_exact():
    rng = np.random.default_rng(3)
    for k in range(300):
        a = rng.uniform(0.02, 0.3, 3)
        R = Rotation.random(random_state=k).as_matrix()
        G, M = (R / a**2) @ R.T, (R * a**2) @ R.T
        lower = rng.uniform(-0.4, 0.3, 3)
        upper = lower + rng.uniform(0.001, 0.5, 3)
        value = min_quadratic_over_box(G, M, lower, upper)
        # The same problem as bounded least squares: min |A^-1 R^T y|^2 over the box.
        ref = lsq_linear((R / a).T, np.zeros(3), bounds=(lower, upper), tol=1e-15)
        assert value == pytest.approx(2.0 * ref.cost, rel=1e-9, abs=1e-12)


def test_ellipsoid_box_test_against_surface_sampling():
    # Exact verdicts against dense sampling: the solid ellipsoid meets the box iff one of its
    # surface points is in the box, or the box lies inside it.  Configurations within 5 % of
    # touching (in the scale of the ellipsoid) are left out: sampling cannot decide them.
    semi_axes = ELLIPSOID.semi_axes
    points_O = _surface_points(semi_axes, 200_000)  # ~1 mm apart
    rng = np.random.default_rng(7)
    verdicts, checked = [], 0
    for k in range(40):
        R = Rotation.random(random_state=100 + k).as_matrix()
        p = np.array([0.0, 0.0, 0.2])
        lower = p + rng.uniform(-0.3, 0.2, 3)
        upper = lower + rng.uniform(0.01, 0.25, 3)
        G, M = (R / semi_axes**2) @ R.T, (R * semi_axes**2) @ R.T
        q = min_quadratic_over_box(G, M, lower - p, upper - p)
        if abs(math.sqrt(q) - 1.0) < 0.05:
            continue
        obstacles = Obstacles(ELLIPSOID, boxes=[(0.5 * (lower + upper), upper - lower)])
        exact = not obstacles.is_free_Rp(R, p)
        W = points_O @ R.T + p
        hit = np.any(np.all((W > lower) & (W < upper), axis=1))
        corners = np.array([np.where(bits, upper, lower) for bits in np.ndindex(2, 2, 2)])
        y = (corners - p) @ R / semi_axes
        brute = hit or np.any(np.einsum("ij,ij->i", y, y) < 1.0)
        assert exact == brute, (k, q)
        assert exact == (obstacles.clearance(_X(R, p)) < 0.0)
        verdicts.append(exact)
        checked += 1
    assert checked > 20 and 0 < sum(verdicts) < checked  # both outcomes were exercised


def test_box_just_touching():
    surface = Ellipsoid(0.15, 0.12, 0.10)
    R = Rotation.from_euler("xyz", [0.4, -0.7, 1.1]).as_matrix()
    R, p = _rest(surface, R)
    eps = 1e-9  # (exact touching is decided by rounding)
    # A face touching the object's extreme point along +x.
    top_x = p[0] + surface.support_function(R.T @ np.array([1.0, 0.0, 0.0]))
    for shift, free in ((eps, True), (-eps, False)):
        box = ([top_x + shift + 0.05, 0.0, 0.1], [0.1, 1.0, 1.0])
        obstacles = Obstacles(surface, boxes=[box])
        assert obstacles.is_free_Rp(R, p) == free, shift
        assert obstacles.clearance(_X(R, p)) == pytest.approx(shift, abs=1e-11)
    # A corner touching the surface where its normal has all components positive: the box
    # [s, s + size] lies beyond the tangent plane at s.
    n_P = np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])
    s = p + R @ surface.support_point(R.T @ n_P)
    for shift, free in ((eps, True), (-eps, False)):
        corner = s + shift * np.ones(3)
        obstacles = Obstacles(surface, boxes=[(corner + 0.05, [0.1, 0.1, 0.1])])
        assert obstacles.is_free_Rp(R, p) == free, shift


def test_box_penetration_depth_closed_form():
    surface = Ellipsoid(0.15, 0.15, 0.10)
    X = _X(*_rest(surface, np.eye(3)))  # top at z = 0.2
    for delta in (0.001, 0.01, 0.03):
        slab = ([0.0, 0.0, 0.2 - delta + 0.05], [2.0, 2.0, 0.1])  # wide slab above
        obstacles = Obstacles(surface, boxes=[slab])
        assert obstacles.penetrations(X) == [("box 0", pytest.approx(delta, abs=1e-9))]
    # Apart by 0.02 m beside the object (the support point along +x is (0.15, 0, 0.1)).
    obstacles = Obstacles(surface, boxes=[([0.22, 0.0, 0.1], [0.1, 0.1, 0.1])])
    assert obstacles.clearance(X) == pytest.approx(0.02, abs=1e-9)


def test_box_signed_distance_against_brute_force():
    semi_axes = ELLIPSOID.semi_axes
    points_O = _surface_points(semi_axes, 200_000)
    rng = np.random.default_rng(11)
    dense = Rotation.random(200_000, random_state=5).apply([0.0, 0.0, 1.0])
    apart = overlapping = 0
    for k in range(12):
        R = Rotation.random(random_state=200 + k).as_matrix()
        p = np.array([0.0, 0.0, 0.15])
        center = p + rng.uniform(-0.25, 0.25, 3) * (0.5 if k % 2 else 1.0)
        size = rng.uniform(0.02, 0.2, 3)
        lo, hi = center - size / 2, center + size / 2
        M = (R * semi_axes**2) @ R.T

        def support(N, M=M):
            return np.sqrt(np.einsum("ij,jk,ik->i", N, M, N))

        sd, n = box_signed_distance(support, center - p, size)
        assert abs(np.linalg.norm(n) - 1.0) < 1e-12
        # Any direction gives a lower bound: sd is at least the best of a dense set.
        sep = dense @ (center - p) - np.abs(dense) @ (size / 2) - support(dense)
        assert sd >= sep.max() - 1e-12
        if sd > 0:
            apart += 1
            W = points_O @ R.T + p
            dist = np.linalg.norm(np.maximum(np.maximum(lo - W, 0.0), W - hi), axis=1).min()
            assert sd <= dist + 1e-9 and dist - sd < 2e-4
        else:
            overlapping += 1
            # Translating by the depth along -n separates them (just), by less does not.
            obstacles = Obstacles(ELLIPSOID, boxes=[(center, size)])
            assert obstacles.is_free_Rp(R, p - (-sd + 1e-7) * n)
            assert not obstacles.is_free_Rp(R, p - (-sd - 1e-5) * n)
    assert apart >= 3 and overlapping >= 3


def test_is_free_agrees_with_penetrations_and_margins():
    s = load_scenario(text="""
object: ellipsoid:0.15,0.12,0.10
obstacles:
  corridor: {width: 0.6, height: 0.3}
  boxes: [{center: [0.4, 0.15, 0.05], size: [0.1, 0.1, 0.1]},
          {center: [0.8, -0.1, 0.25], size: [0.3, 0.1, 0.1]}]
  workspace: {center: [0.5, 0], radius: 0.6}
goal: {}
""")
    surface = s.make_surface()
    obstacles = s.make_obstacles(surface)
    rng = np.random.default_rng(2)
    seen = set()
    for k, R in enumerate(_rotations(80, seed=9)):
        R, p = _rest(surface, R, (rng.uniform(0.0, 1.1), rng.uniform(-0.25, 0.25)))
        X = _X(R, p)
        sd = obstacles.signed_distances(X)
        pen = obstacles.penetrations(X)
        assert all(depth > 0 for _, depth in pen)
        assert [name for name, _ in pen] == [name for name, d in sd.items() if d < 0]
        clearance = obstacles.clearance(X)
        if abs(clearance) > 1e-8:
            assert obstacles.is_free(X) == (not pen), k
            seen.update(name for name, _ in pen)
        for margin in (-0.01, 0.01):
            if abs(clearance - margin) > 1e-8:
                assert obstacles.is_free(X, margin=margin) == (clearance >= margin), (k, margin)
    assert {"left wall", "right wall", "box 0", "box 1", "workspace"} <= seen


def test_bad_obstacles_are_refused():
    with pytest.raises(ScenarioError, match="corridor width must be a positive"):
        Obstacles(ELLIPSOID, corridor=(0.0, 1.0))
    with pytest.raises(ScenarioError, match="box 1 size must be 3 positive"):
        Obstacles(ELLIPSOID, boxes=[([0, 0, 0], [1, 1, 1]), ([0, 0, 0], [1, -1, 1])])
    with pytest.raises(ScenarioError, match="workspace radius"):
        Obstacles(ELLIPSOID, workspace=([0, 0], -1.0))


# -- general surfaces through their mesh ------------------------------------------------------


@pytest.mark.parametrize("exact, general", [
    (ELLIPSOID, MeshOnly(ELLIPSOID)),
    (Sphere(0.1), SphericalHarmonicSurface([0.1 * math.sqrt(4 * math.pi)])),
], ids=["ellipsoid", "harmonic sphere"])
def test_mesh_surfaces_agree_with_the_exact_answer(exact, general):
    spec = dict(corridor=(0.6, 0.28), boxes=[([0.4, 0.12, 0.05], [0.1, 0.1, 0.1])],
                workspace=([0.3, 0.0], 0.5))
    a, b = Obstacles(exact, **spec), Obstacles(general, **spec)
    assert a.exact and not b.exact
    rng = np.random.default_rng(4)
    agreed = 0
    for k, R in enumerate(_rotations(40, seed=21)):
        R, p = _rest(exact, R, (rng.uniform(0.1, 0.7), rng.uniform(-0.2, 0.2)))
        sd_a, sd_b = a.signed_distances_Rp(R, p), b.signed_distances_Rp(R, p)
        for name in sd_a:  # the mesh is inside the surface: distances a little larger
            if name == "workspace":  # the contact point from a fit to the mesh
                assert abs(sd_b[name] - sd_a[name]) < 1e-3
            else:
                assert -1e-9 <= sd_b[name] - sd_a[name] < 1.5e-3, (k, name)
        clearance = min(sd_a.values())
        if abs(clearance) > 2e-3:
            assert a.is_free_Rp(R, p) == b.is_free_Rp(R, p), k
            agreed += 1
    assert agreed > 20
    for corridor, fits in (((0.55, 0.25), True), ((0.55, 0.19), False)):
        assert Obstacles(general, corridor=corridor).fits_corridor_somehow()[0] == \
            Obstacles(exact, corridor=corridor).fits_corridor_somehow()[0] == fits


def test_mesh_contact_point():
    general = Obstacles(MeshOnly(ELLIPSOID), workspace=([0, 0], 1.0))
    exact = Obstacles(ELLIPSOID, workspace=([0, 0], 1.0))
    for R in _rotations(10, seed=3):
        R, p = _rest(ELLIPSOID, R, (0.2, 0.1))
        err = general.contact_point_Rp(R, p) - exact.contact_point_Rp(R, p)
        assert np.linalg.norm(err[:2]) < 1e-3 and abs(err[2]) < 5e-4


# -- does it fit the corridor at all? --------------------------------------------------------


def test_fits_corridor_somehow():
    surface = Ellipsoid(0.15, 0.15, 0.10)  # 30 x 30 x 20 cm
    fits, message = Obstacles(surface, corridor=(0.55, 0.25)).fits_corridor_somehow()
    assert fits, message
    fits, message = Obstacles(surface, corridor=(0.55, 0.19)).fits_corridor_somehow()
    assert not fits
    assert "0.1 m" in message and "0.2 m high" in message and "0.19 m high" in message
    assert Obstacles(surface).fits_corridor_somehow() == (True, "no corridor")
    assert not Obstacles(Sphere(0.1), corridor=(0.19, 1.0)).fits_corridor_somehow()[0]


def _best_tilt(a1, a2, W, H):
    """The largest ratio (half-extent / half-size) of the best tilt phi of an ellipsoid whose
    axes a1, a2 lie in the y-z plane."""
    phi = np.linspace(0.0, np.pi, 20001)
    wy = np.sqrt((a1 * np.cos(phi)) ** 2 + (a2 * np.sin(phi)) ** 2)
    hz = np.sqrt((a1 * np.sin(phi)) ** 2 + (a2 * np.cos(phi)) ** 2)
    ratio = np.maximum(wy / W, hz / H)
    return ratio.min(), phi[np.argmin(ratio)]


@pytest.mark.parametrize("semi_axes, corridor, fits", [
    ((0.08, 0.12, 0.5), (0.22, 0.20), True),  # only tilted: neither axis-aligned way fits
    ((0.08, 0.12, 0.5), (0.20, 0.20), False),  # a1^2 + a2^2 > W^2 + H^2
    ((0.08, 0.12, 0.5), (0.30, 0.18), True),
    ((0.10, 0.12, 0.13), (0.40, 0.19), False),  # a1 > H
])
def test_fits_corridor_condition_against_tilted_poses(semi_axes, corridor, fits):
    surface = Ellipsoid(*semi_axes)
    obstacles = Obstacles(surface, corridor=corridor)
    got, message = obstacles.fits_corridor_somehow()
    assert got == fits, message
    ratio, phi = _best_tilt(semi_axes[0], semi_axes[1], corridor[0] / 2, corridor[1] / 2)
    assert (ratio <= 1.0) == fits
    if fits:
        # The tilted pose is free in the corridor: O's x, y axes in the y-z plane of P.
        R = np.array([[0.0, 0.0, 1.0],
                      [math.cos(phi), math.sin(phi), 0.0],
                      [-math.sin(phi), math.cos(phi), 0.0]])
        assert obstacles.is_free_Rp(*_rest_centred(surface, R))
    else:  # no sampled orientation is free either
        for R in _rotations(500, seed=8):
            assert not obstacles.is_free_Rp(*_rest_centred(surface, R))


def test_search_directions_are_unit():
    np.testing.assert_allclose(np.linalg.norm(SEARCH_DIRECTIONS, axis=1), 1.0, atol=1e-15)
