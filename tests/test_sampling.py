"""The OMPL configuration planner (RRTConnect in R^2 x SO(3)): exact endpoints, valid and
finely interpolated waypoints, determinism, gaps found, orientation constraints kept, and
clear errors for invalid or unreachable configurations."""

import logging
import time

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

pytest.importorskip("ompl")

from drake_dxgrip.planners.sampling import (
    ompl_log_captured,
    plan_configuration_path,
    quaternion_from_rotation,
    rotation_angle,
    rotation_from_quaternion,
)

from drake_dxgrip.errors import PlanningError  # noqa: E402

BOUNDS = ((-1.0, -1.0), (1.0, 1.0))
I3 = np.eye(3)
RZ90 = RotationMatrix.MakeZRotation(np.pi / 2).matrix()
MAX_STEP = (0.03, 0.15)


def free(p_xy, R):
    return True


def wall_with_gap(p_xy, R):
    """A slab |x| < 5 cm across the floor, open only where |y - 0.5| < 0.1."""
    return not (abs(p_xy[0]) < 0.05 and abs(p_xy[1] - 0.5) >= 0.1)


def tilt_deg(R):
    return np.degrees(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))


def steps(waypoints):
    dp = [np.linalg.norm(b[0] - a[0]) for a, b in zip(waypoints[:-1], waypoints[1:])]
    da = [rotation_angle(a[1], b[1]) for a, b in zip(waypoints[:-1], waypoints[1:])]
    return np.array(dp), np.array(da)


def check_path(waypoints, start, goal, is_valid):
    assert len(waypoints) >= 2
    p0, R0 = waypoints[0]
    p1, R1 = waypoints[-1]
    assert np.array_equal(p0, start[0]) and np.array_equal(R0, start[1])
    assert np.array_equal(p1, goal[0]) and np.array_equal(R1, goal[1])
    for p, R in waypoints:
        assert p.shape == (2,) and R.shape == (3, 3)
        assert np.abs(R.T @ R - I3).max() < 1e-9 and np.linalg.det(R) > 0
        assert is_valid(p, R)
        assert np.all(p >= BOUNDS[0]) and np.all(p <= BOUNDS[1])
    dp, da = steps(waypoints)
    assert dp.max() <= MAX_STEP[0] + 1e-9
    assert da.max() <= MAX_STEP[1] + 1e-9


def test_quaternion_round_trip():
    R = RotationMatrix(RollPitchYaw(0.3, -1.1, 2.5)).matrix()
    q = quaternion_from_rotation(R)
    assert q.shape == (4,) and abs(np.linalg.norm(q) - 1) < 1e-12
    np.testing.assert_allclose(rotation_from_quaternion(q), R, atol=1e-12)
    np.testing.assert_allclose(rotation_from_quaternion(-q), R, atol=1e-12)
    assert rotation_angle(I3, RZ90) == pytest.approx(np.pi / 2)
    with pytest.raises(PlanningError, match="not a proper rotation"):
        quaternion_from_rotation(np.diag([1.0, 1.0, -1.0]))


def test_free_space_endpoints_steps_and_determinism():
    start = (np.array([-0.6, -0.2]), I3)
    goal = (np.array([0.5, 0.4]), RotationMatrix(RollPitchYaw(0.4, 0.2, 1.5)).matrix())
    a = plan_configuration_path(free, start, goal, BOUNDS, seed=11)
    check_path(a, start, goal, free)
    # the steps bind: the path is at least as long as the straight line
    dp, da = steps(a)
    assert dp.sum() >= np.linalg.norm(goal[0] - start[0]) - 1e-9
    assert len(a) >= np.ceil(np.linalg.norm(goal[0] - start[0]) / MAX_STEP[0]) + 1
    b = plan_configuration_path(free, start, goal, BOUNDS, seed=11)
    assert len(a) == len(b)
    for (pa, Ra), (pb, Rb) in zip(a, b):
        assert np.array_equal(pa, pb) and np.array_equal(Ra, Rb)


def test_other_step_limits_are_kept():
    start, goal = (np.array([0.0, 0.0]), I3), (np.array([0.2, 0.0]), RZ90)
    waypoints = plan_configuration_path(
        free, start, goal, BOUNDS, seed=1, max_waypoint_step=(0.05, 0.02)
    )
    dp, da = steps(waypoints)
    assert da.max() <= 0.02 + 1e-9 and dp.max() <= 0.05 + 1e-9
    assert len(waypoints) >= np.ceil((np.pi / 2) / 0.02) + 1  # the angle limit binds


def test_path_goes_through_the_gap():
    start, goal = (np.array([-0.5, 0.0]), I3), (np.array([0.5, 0.0]), RZ90)
    waypoints = plan_configuration_path(wall_with_gap, start, goal, BOUNDS, seed=2)
    check_path(waypoints, start, goal, wall_with_gap)
    p = np.array([w[0] for w in waypoints])
    inside = np.abs(p[:, 0]) < 0.05
    assert inside.any()  # steps of 3 cm cannot jump a 10 cm slab
    assert np.all(np.abs(p[inside, 1] - 0.5) < 0.1)
    # and every crossing of x = 0 between waypoints is in the gap
    for a, b in zip(p[:-1], p[1:]):
        if a[0] * b[0] < 0:
            y = a[1] + (b[1] - a[1]) * (-a[0]) / (b[0] - a[0])
            assert abs(y - 0.5) < 0.1


def test_orientation_constraint_is_kept():
    def upright(p_xy, R):
        return tilt_deg(R) <= 40.0 and wall_with_gap(p_xy, R)

    tilted = RotationMatrix(RollPitchYaw(np.radians(30), 0.0, 0.0)).matrix()
    start = (np.array([-0.5, 0.0]), tilted)
    goal = (np.array([0.5, -0.2]), RZ90 @ tilted)  # turned 90 degrees about vertical
    waypoints = plan_configuration_path(upright, start, goal, BOUNDS, seed=4, time_limit=3.0)
    check_path(waypoints, start, goal, upright)
    assert max(tilt_deg(R) for _, R in waypoints) <= 40.0


def test_invalid_start_and_goal_are_named():
    start, goal = (np.array([0.0, 0.0]), I3), (np.array([0.5, 0.0]), I3)
    with pytest.raises(PlanningError, match="start configuration is invalid"):
        plan_configuration_path(lambda p, R: p[0] > 0.1, start, goal, BOUNDS)
    with pytest.raises(PlanningError, match="goal configuration is invalid"):
        plan_configuration_path(lambda p, R: p[0] < 0.1, start, goal, BOUNDS)
    with pytest.raises(PlanningError, match=r"goal contact point .* outside xy_bounds"):
        plan_configuration_path(free, start, (np.array([1.5, 0.0]), I3), BOUNDS)
    with pytest.raises(PlanningError, match="not a proper rotation"):
        plan_configuration_path(free, start, (goal[0], 2 * I3), BOUNDS)


def test_enclosed_goal_fails_within_time_limit():
    centre = np.array([0.5, 0.0])

    def ring(p_xy, R):  # a closed ring of obstacles around the goal
        return not (0.1 <= np.linalg.norm(p_xy - centre) <= 0.2)

    start, goal = (np.array([-0.5, 0.0]), I3), (centre, RZ90)
    t0 = time.perf_counter()
    with pytest.raises(PlanningError, match=r"within time_limit = 0.5 s.*unreachable"):
        plan_configuration_path(ring, start, goal, BOUNDS, time_limit=0.5)
    assert time.perf_counter() - t0 < 0.5 + 1.0


def test_ompl_log_is_captured(capfd, caplog):
    start, goal = (np.array([0.0, 0.0]), I3), (np.array([0.5, 0.0]), I3)
    with caplog.at_level(logging.DEBUG, logger="drake_dxgrip.planners.sampling"):
        plan_configuration_path(free, start, goal, BOUNDS)
    assert any("RRTConnect" in r.getMessage() for r in caplog.records)
    with ompl_log_captured() as lines:
        plan_configuration_path(free, start, goal, BOUNDS, seed=5)
    assert lines == []  # the planner captured its own output
    out, err = capfd.readouterr()
    assert "RRTConnect" not in out + err
