"""The straight tilt correction (planners.straight): the one straight roll that sets an object's
tilt, against the sphere's closed form and against straight rolls made first (the inverse
problem) on an ellipsoid and a spherical-harmonic surface, seeded."""

import numpy as np
import pytest
from drake_dxgrip.planners.obstacles import Obstacles
from drake_dxgrip.planners.sampling import tilt_angle
from drake_dxgrip.planners.scenario import ObstaclesSpec, WorkspaceSpec
from drake_dxgrip.planners.straight import plan_straight_tilt
from pydrake.math import RotationMatrix
from scipy.spatial.transform import Rotation

from drake_dxgrip.errors import PlanningError
from drake_dxgrip.geometry import Ellipsoid, Sphere, SphericalHarmonicSurface
from drake_dxgrip.rolling import resting_pose, roll_on_plane

ANGLE_TOLERANCE = 1e-6  # rad


def _pad(surface, radius=0.018):
    return Obstacles.from_spec(surface, ObstaclesSpec(workspace=WorkspaceSpec(
        center=[0.0, 0.0], radius=radius)))


def _Rz(a):
    return RotationMatrix.MakeZRotation(a).matrix()


@pytest.mark.parametrize("seed", range(4))
def test_a_sphere_rolls_straight_by_its_radius_times_the_tilt(seed):
    """A sphere of radius r rolled by s turns by exp((z x s) / r): the roll found for a goal
    made that way (and turned about the normal at random: the turn is free) is s."""
    rng = np.random.default_rng(seed)
    r = 0.012
    surface = Sphere(r)
    R_start = Rotation.random(random_state=seed).as_matrix()
    X_start = resting_pose(surface, rng.uniform(-0.003, 0.003, 2), R_start)
    s_true = rng.uniform(-0.004, 0.004, 2)
    R_goal = _Rz(rng.uniform(-np.pi, np.pi)) @ Rotation.from_rotvec(
        np.cross([0.0, 0.0, 1.0], np.r_[s_true, 0.0]) / r).as_matrix() @ R_start
    plan = plan_straight_tilt(surface, X_start, R_goal, _pad(surface),
                              angle_tolerance=ANGLE_TOLERANCE, max_length=0.02)
    s = plan.plane_path[-1] - plan.plane_path[0]
    assert plan.method == "straight" and plan.moves == 1
    np.testing.assert_allclose(s, s_true, atol=1e-9)
    assert plan.rolling_length_m == pytest.approx(np.linalg.norm(s_true), abs=1e-9)


@pytest.mark.parametrize("surface", [
    Ellipsoid(0.015, 0.0125, 0.011),
    SphericalHarmonicSurface([0.012 / 0.28209479177387814, 0.0, 0.0008, 0.0004, 0.0, 0.0003,
                              -0.0005, 0.0, 0.0002])], ids=["ellipsoid", "harmonics"])
@pytest.mark.parametrize("seed", range(3))
def test_the_roll_that_made_a_tilt_is_found_again(surface, seed):
    """The inverse problem: roll straight by a seeded s (roll_on_plane), turn the end about the
    normal at random, and ask for that tilt: the roll found is s, and rolled again
    independently it ends at the goal's tilt (its turn about the normal not asked for)."""
    rng = np.random.default_rng(seed)
    c0 = rng.uniform(-0.003, 0.003, 2)
    X_start = resting_pose(surface, c0, Rotation.random(random_state=10 + seed).as_matrix())
    s_true = rng.uniform(-0.003, 0.003, 2)
    made = roll_on_plane(surface, X_start, np.vstack([c0, c0 + s_true]))
    R_goal = _Rz(rng.uniform(-np.pi, np.pi)) @ made.X_PO.rotation().matrix()
    plan = plan_straight_tilt(surface, X_start, R_goal, _pad(surface),
                              angle_tolerance=ANGLE_TOLERANCE, max_length=0.02)
    np.testing.assert_allclose(plan.plane_path[0], c0, atol=1e-9)
    np.testing.assert_allclose(plan.plane_path[-1] - c0, s_true, atol=1e-8)
    again = roll_on_plane(surface, X_start, plan.plane_path)
    assert tilt_angle(again.X_PO.rotation().matrix(), R_goal) <= ANGLE_TOLERANCE
    assert tilt_angle(X_start.rotation().matrix(), R_goal) > 100 * ANGLE_TOLERANCE


def test_a_tilt_that_needs_a_long_roll_is_refused_with_the_numbers():
    surface = Sphere(0.012)
    X_start = resting_pose(surface, [0.0, 0.0], np.eye(3))
    R_goal = Rotation.from_rotvec([0.0, 0.5, 0.0]).as_matrix()  # 28.6 deg: a 6 mm roll
    with pytest.raises(PlanningError, match=r"tilt of 28.6 deg needs a straight roll longer "
                                            r"than 2 mm \(at least 6"):
        plan_straight_tilt(surface, X_start, R_goal, _pad(surface), angle_tolerance=1e-6,
                           max_length=0.002)
    with pytest.raises(PlanningError, match="needs a positive angle tolerance"):
        plan_straight_tilt(surface, X_start, R_goal, _pad(surface), angle_tolerance=0.0,
                           max_length=0.01)


def test_a_roll_off_the_workspace_is_refused():
    """The same check as the direct planner's: the rolled samples stay in free space."""
    surface = Sphere(0.012)
    X_start = resting_pose(surface, [0.0, 0.0], np.eye(3))
    R_goal = Rotation.from_rotvec([0.0, 0.5, 0.0]).as_matrix()  # the contact to x = 6 mm
    with pytest.raises(PlanningError, match="leaves free space"):
        plan_straight_tilt(surface, X_start, R_goal, _pad(surface, radius=0.004),
                           angle_tolerance=1e-6, max_length=0.02)


def test_a_correction_is_the_straight_roll_when_it_ends_within_the_budget():
    """The closed loop's choice (execution._correction_in_budget), on a sphere of radius r
    whose straight roll s for a tilt is known (r times the tilt): taken when it ends within
    the loop's tolerance of the goal contact; otherwise no plan, and the goal contact moved
    by the budget towards the roll's end."""
    from drake_dxgrip.execution import _correction_in_budget

    r, budget, tolerance = 0.012, 0.0003, 0.0005
    surface = Sphere(r)
    obstacles = _pad(surface)
    goal = np.zeros(2)
    R_goal = _Rz(0.3)

    def case(contact, s):  # start at `contact`, tilted so that the roll s sets the goal's tilt
        R_start = Rotation.from_rotvec(-np.cross([0.0, 0.0, 1.0], np.r_[s, 0.0]) / r
                                       ).as_matrix() @ _Rz(-0.2)
        return _correction_in_budget(surface, resting_pose(surface, contact, R_start),
                                     R_goal, goal, obstacles, budget, tolerance, 1e-6)

    # 0.1 mm off, a tilt of 0.2 mm of rolling towards the goal: ends 0.1 mm the other side.
    plan, target = case([0.0001, 0.0], [-0.0002, 0.0])
    assert plan.method == "straight" and np.array_equal(target, goal)
    np.testing.assert_allclose(plan.plane_path[-1], [-0.0001, 0.0], atol=1e-9)
    # 0.45 mm off, the tilt moving it 0.03 mm farther: inside the tolerance, taken.
    plan, _ = case([0.00045, 0.0], [0.00003, 0.0])
    assert plan is not None and np.linalg.norm(plan.plane_path[-1]) == pytest.approx(
        0.00048, abs=1e-9)
    # The same, the tilt moving it 0.1 mm farther: not taken; the goal moved by the budget
    # towards the roll's end (0.55 mm along +x).
    plan, target = case([0.00045, 0.0], [0.0001, 0.0])
    assert plan is None
    np.testing.assert_allclose(target, [budget, 0.0], atol=1e-9)
    # 0.2 mm off, a tilt of 2 mm of rolling: ends 1.8 mm off, outside both.
    plan, target = case([0.0002, 0.0], [-0.002, 0.0])
    assert plan is None
    np.testing.assert_allclose(target, [-budget, 0.0], atol=1e-9)
