"""The transcription planner for spheres (planners.transcription) against closed forms and the
project's integrator of Montana's equations (drake_dxgrip.rolling)."""

import numpy as np
import pytest
from drake_dxgrip.planners.obstacles import Obstacles
from drake_dxgrip.planners.rolling_planner import PlannerSettings, plan_rolling
from drake_dxgrip.planners.sampling import rotation_angle, tilt_angle
from drake_dxgrip.planners.scenario import (
    CorridorSpec,
    ObstaclesSpec,
    PlannerSpec,
    WorkspaceSpec,
    validate_planner_spec,
)
from drake_dxgrip.planners.transcription import _StepDefect, step_quaternion
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RollPitchYaw, RotationMatrix

from drake_dxgrip.errors import PlanningError, ScenarioError
from drake_dxgrip.geometry.rotations import quaternion_product
from drake_dxgrip.geometry.surfaces import Ellipsoid, Sphere
from drake_dxgrip.rolling import resting_pose, roll_on_plane

R = 0.022  # the sphere of execute_sphere
DISK = 0.018  # the lower pad's disk of the execution


def _disk(surface, radius=DISK):
    return Obstacles.from_spec(surface, ObstaclesSpec(workspace=WorkspaceSpec(
        center=[0.0, 0.0], radius=radius)))


def _settings(**kw):
    return PlannerSettings(method="transcription", time_limit=kw.pop("time_limit", 120.0),
                           **kw)


def _matrix(q):
    from pydrake.common.eigen_geometry import Quaternion

    return RotationMatrix(Quaternion(np.asarray(q) / np.linalg.norm(q))).matrix()


def test_step_quaternion_is_the_straight_roll():
    # The closed form of one straight step against the rotation by |v| / r about z x v, and
    # against the project's integrator rolling the sphere along that step.
    rng = np.random.default_rng(0)
    sphere = Sphere(R)
    X_PO = resting_pose(sphere, [0.0, 0.0], RotationMatrix())
    for v in [np.zeros(2), np.array([R, 0.0]), *rng.normal(0.0, 0.4 * R, (5, 2))]:
        q = step_quaternion(v, R)
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
        angle = np.linalg.norm(v) / R
        axis = np.array([-v[1], v[0], 0.0]) / max(np.linalg.norm(v), 1e-300)
        expected = (AngleAxis(angle, axis).rotation() if angle > 0 else np.eye(3))
        assert np.abs(_matrix(q) - expected).max() < 1e-14
        rolled = roll_on_plane(sphere, X_PO, np.array([[0.0, 0.0], v]))
        assert rotation_angle(rolled.X_PO.rotation().matrix(), _matrix(q)) < 1e-8


def test_step_defect_jacobian_matches_finite_differences():
    defect = _StepDefect(22.0)
    rng = np.random.default_rng(3)
    for _ in range(4):
        z = rng.normal(size=10)
        z[8:] *= 10.0  # steps of some 10 mm on a sphere of 22 mm
        value, J = defect.value_and_jacobian(z)
        assert np.allclose(value, z[4:8] - quaternion_product(step_quaternion(z[8:], 22.0), z[:4]),
                           atol=1e-15)
        numeric = np.zeros_like(J)
        for k in range(10):
            dz = np.zeros(10)
            dz[k] = 1e-6
            numeric[:, k] = (defect(z + dz) - defect(z - dz)) / 2e-6
        assert np.abs(J - numeric).max() < 1e-8


def test_a_goal_one_straight_roll_away_gets_the_straight_roll():
    # The shortest path between two contacts 12 mm apart whose orientations differ by the
    # straight roll between them is that roll (the contact's track on the sphere is as long
    # as on the plane, and 12 mm / r is the angle between the two material contact points).
    sphere = Sphere(R)
    start = resting_pose(sphere, [-0.006, 0.001], RotationMatrix(RollPitchYaw(0.3, -0.2, 0.1)))
    goal = roll_on_plane(sphere, start, np.array([[-0.006, 0.001], [0.006, 0.001]])).X_PO
    plan = plan_rolling(sphere, start, goal, _disk(sphere), position_tolerance=1e-6,
                        angle_tolerance=1e-6, settings=_settings(transcription_nodes=20))
    assert plan.method == "transcription"
    # SNOPT stops at its optimality tolerance (1e-4: planners.transcription), within some
    # 1e-5 of the optimum's length.
    assert plan.rolling_length_m == pytest.approx(0.012, rel=1e-5)
    assert np.abs(plan.plane_path[:, 1] - 0.001).max() < 2e-5  # on the straight line
    # Feasible to the transcription's 1e-6 in the quaternion's components: 2e-6 rad.
    assert plan.angle_error_rad < 2e-6 and plan.position_error_m < 1e-9


@pytest.mark.slow
def test_random_goals_are_reached_inside_the_disk():
    # Seeded random starts and goals (tilts of 30-120 deg, contacts anywhere in the disk):
    # the plan, rolled by the adaptive integrator, ends on the goal to 2e-6 rad (the program's
    # rolling is exact, and its constraints hold to 1e-6 in the quaternion's components; the
    # Cayley steps of benchmarks/bench_shortest_sphere.py end 0.01-0.3 deg off with 150 of
    # them), every node in the disk, and the same seed gives the same plan.
    sphere = Sphere(R)
    rng = np.random.default_rng(11)
    lengths = []
    for case in range(3):
        c_start, c_goal = (rng.uniform(-0.6, 0.6, 2) * DISK / np.sqrt(2) for _ in range(2))
        R_start = RotationMatrix(RollPitchYaw(*rng.uniform(-np.pi, np.pi, 3)))
        axis = np.r_[rng.normal(size=2), 0.0]
        tilt = np.radians(rng.uniform(30.0, 120.0))
        R_goal = RotationMatrix(AngleAxis(tilt, axis / np.linalg.norm(axis)).rotation()) \
            @ R_start
        start = resting_pose(sphere, c_start, R_start)
        goal = resting_pose(sphere, c_goal, R_goal)
        free_yaw = case == 2
        plan = plan_rolling(sphere, start, goal, _disk(sphere), position_tolerance=1e-6,
                            angle_tolerance=1e-6, settings=_settings(seed=case),
                            free_goal_yaw=free_yaw)
        rolled = roll_on_plane(sphere, start, plan.plane_path)
        R_end = rolled.X_PO.rotation().matrix()
        if free_yaw:
            assert tilt_angle(R_end, R_goal.matrix()) < 2e-6
        else:
            assert rotation_angle(R_end, R_goal.matrix()) < 2e-6
        assert np.abs(plan.plane_path[-1] - c_goal).max() < 1e-9
        assert np.linalg.norm(plan.plane_path, axis=1).max() <= DISK
        lengths.append(plan.rolling_length_m)
        if case == 0:
            again = plan_rolling(sphere, start, goal, _disk(sphere), position_tolerance=1e-6,
                                 angle_tolerance=1e-6, settings=_settings(seed=case))
            assert np.array_equal(again.plane_path, plan.plane_path)
    # Tilting inside the 18 mm disk costs some 4.8 mm of rolling per degree
    # (benchmarks/bench_shortest_sphere.py): plans are loops, far longer than r * tilt.
    assert min(lengths) > 0.1


@pytest.mark.slow
def test_contact_disks_are_kept_by_the_plan():
    # ContactDisks (what the gripper's reach comes to for a sphere without turns) in the
    # program: a 30 deg tilt kept inside a 9 mm disk off the pad's centre, and the plan, rolled
    # by the integrator, inside it at every sample, not only at its nodes.
    from drake_dxgrip.planners.transcription import ContactDisks

    sphere = Sphere(R)
    disks = ContactDisks([("room", [0.003, 0.0], 0.009, True)])
    start = resting_pose(sphere, [0.0, 0.0], RotationMatrix())
    goal = resting_pose(sphere, [0.0, 0.0], RotationMatrix(RollPitchYaw(np.radians(30), 0, 0)))
    plan = plan_rolling(sphere, start, goal, _disk(sphere), position_tolerance=1e-6,
                        angle_tolerance=1e-6, settings=_settings(transcription_nodes=40),
                        state_constraints=disks, free_goal_yaw=True)
    rolled = roll_on_plane(sphere, start, plan.plane_path)
    assert np.linalg.norm(rolled.x - [0.003, 0.0], axis=1).max() <= 0.009
    assert tilt_angle(rolled.X_PO.rotation().matrix(), goal.rotation().matrix()) < 2e-6
    # A smaller room costs more rolling (loops in it tilt less): against the pad's disk alone.
    free = plan_rolling(sphere, start, goal, _disk(sphere), position_tolerance=1e-6,
                        angle_tolerance=1e-6, settings=_settings(transcription_nodes=40),
                        free_goal_yaw=True)
    assert plan.rolling_length_m > 1.2 * free.rolling_length_m
    # A start outside a disk is refused, naming it.
    with pytest.raises(PlanningError, match="the start violates the state constraint 'room'"):
        plan_rolling(sphere, start, goal, _disk(sphere), position_tolerance=1e-6,
                     angle_tolerance=1e-6, settings=_settings(),
                     state_constraints=ContactDisks([("room", [0.01, 0.0], 0.009, True)]))


def test_bad_input_is_refused_with_the_reason():
    sphere = Sphere(R)
    start = resting_pose(sphere, [0.0, 0.0], RotationMatrix())
    goal = resting_pose(sphere, [0.0, 0.0], RotationMatrix(RollPitchYaw(1.0, 0.0, 0.0)))
    kw = dict(position_tolerance=1e-4, angle_tolerance=1e-3, settings=_settings())
    ellipsoid = Ellipsoid(0.03, 0.025, 0.022)
    with pytest.raises(PlanningError, match="spheres only"):
        plan_rolling(ellipsoid, resting_pose(ellipsoid, [0, 0], RotationMatrix()),
                     resting_pose(ellipsoid, [0, 0], RotationMatrix()), _disk(ellipsoid), **kw)
    corridor = Obstacles.from_spec(sphere, ObstaclesSpec(corridor=CorridorSpec(width=0.1)))
    with pytest.raises(PlanningError, match="workspace disk only"):
        plan_rolling(sphere, start, goal, corridor, **kw)
    outside = resting_pose(sphere, [0.0179, 0.0], RotationMatrix(RollPitchYaw(1, 0, 0)))
    with pytest.raises(PlanningError, match=r"goal contact .* 17.9 mm from the workspace"):
        plan_rolling(sphere, start, outside, _disk(sphere), **kw)
    with pytest.raises(PlanningError, match="state_constraints"):
        plan_rolling(sphere, start, goal, _disk(sphere), state_constraints=lambda *a: None,
                     **kw)
    # The time limit reached before any start: said, with how many starts were tried.
    with pytest.raises(PlanningError, match=r"no feasible plan from \d of 4 starts with 60 steps"):
        plan_rolling(sphere, start, goal, _disk(sphere), position_tolerance=1e-4,
                     angle_tolerance=1e-3, settings=_settings(time_limit=1e-3))


def test_scenario_accepts_the_method():
    validate_planner_spec(PlannerSpec(method="transcription"))
    validate_planner_spec(PlannerSpec(method="transcription", objective="feasible"))
    assert PlannerSpec(method="transcription").effective_objective == "shortest"
    with pytest.raises(ScenarioError, match="must be one of"):
        validate_planner_spec(PlannerSpec(method="transcribed"))


def test_dxgrip_plan_takes_the_method(dxgrip):
    # pad_reorient's 90 deg turn in the 18 mm disk, on a sphere, from the command line.
    rc, stdout, err = dxgrip("plan", "--scenario", "pad_reorient", "--quiet", "--scenario-text",
                             "object: sphere:0.022\n"
                             "planner: {method: transcription, time_limit: 120.0}")
    assert rc == 0, err
    assert "moves (transcription)" in stdout and "final error 0.000 mm, 0.0000 deg" in stdout
    # An ellipsoid is refused with the reason.
    rc, _, err = dxgrip("plan", "--scenario", "pad_reorient", "--quiet", "--scenario-text",
                        "planner: {method: transcription}")
    assert rc != 0 and "plans spheres only" in err
