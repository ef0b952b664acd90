"""The direct planning method (planner.method: direct): plans re-rolled independently and
checked against the obstacles at every sample, on the gripper's small workspace (where the
local-local planner fails) for several goals, and on the paper's corridor."""

import numpy as np
import pytest
from drake_dxgrip.planners.rolling_planner import plan_rolling
from drake_dxgrip.planners.sampling import rotation_angle
from drake_dxgrip.planners.scenario import load_named_scenario, load_scenario
from pydrake.math import RotationMatrix
from scipy.spatial.transform import Rotation

from drake_dxgrip.errors import PlanningError, ScenarioError
from drake_dxgrip.rolling import roll_on_plane, state_from_pose


def _plan(scenario):
    surface = scenario.make_surface()
    obstacles = scenario.make_obstacles(surface)
    plan = plan_rolling(surface, scenario.start_pose(surface), scenario.goal_pose(surface),
                        obstacles, position_tolerance=scenario.tolerance.position,
                        angle_tolerance=scenario.tolerance.angle_rad,
                        settings=scenario.planner)
    return surface, obstacles, plan


def _check_by_rolling(scenario, surface, obstacles, plan):
    """Roll the plane path alone from the start pose (the default, tighter integration) and
    check the end against the goal and every sample against every obstacle."""
    rolled = roll_on_plane(surface, scenario.start_pose(surface), plan.plane_path)
    X_goal = scenario.goal_pose(surface)
    contact = state_from_pose(surface, rolled.X_PO, resting_tolerance=1e-6).x
    assert np.linalg.norm(contact - np.asarray(scenario.goal.contact)) <= \
        scenario.tolerance.position
    assert rotation_angle(rolled.X_PO.rotation().matrix(), X_goal.rotation().matrix()) <= \
        scenario.tolerance.angle_rad
    for X, xy in zip(rolled.poses(), rolled.x):
        assert obstacles.is_free(X, p_xy=xy), obstacles.penetrations(X, xy)
    return rolled


@pytest.mark.slow
def test_pad_reorient_plans_inside_the_pad():
    scenario = load_named_scenario("pad_reorient")
    surface, obstacles, plan = _plan(scenario)
    rolled = _check_by_rolling(scenario, surface, obstacles, plan)
    # The contact never leaves the pad (18 mm), measured on the rolled samples.
    assert np.max(np.linalg.norm(rolled.x, axis=1)) <= 0.018 + 1e-12
    assert plan.method == "direct" and plan.to_dict()["method"] == "direct"
    # Far longer than the quarter meridian it must cover, far shorter than the local-local
    # planner's pieces of ~10^4 moves (~100 m).
    assert plan.lower_bound_m == pytest.approx(0.0370, abs=5e-4)
    assert plan.lower_bound_m < plan.rolling_length_m < 3.0


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_direct_plans_other_large_turns_in_the_pad(seed):
    # Goals drawn at random (seeded) among turns of 60 degrees or more.
    rng = np.random.default_rng(seed)
    while True:
        R = Rotation.random(random_state=rng).as_matrix()
        if rotation_angle(np.eye(3), R) >= np.radians(60):
            break
    rpy = np.degrees(RotationMatrix(R).ToRollPitchYaw().vector()).round(3).tolist()
    scenario = load_named_scenario("pad_reorient",
                                   f"goal: {{contact: [0, 0], rpy_deg: {rpy}}}")
    surface, obstacles, plan = _plan(scenario)
    rolled = _check_by_rolling(scenario, surface, obstacles, plan)
    assert np.max(np.linalg.norm(rolled.x, axis=1)) <= 0.018 + 1e-12
    assert plan.rolling_length_m < 4.0


@pytest.mark.slow
def test_direct_corridor_plan_is_an_order_of_magnitude_shorter():
    scenario = load_named_scenario("paper_corridor", "planner: {method: direct}")
    surface, obstacles, plan = _plan(scenario)
    _check_by_rolling(scenario, surface, obstacles, plan)
    # The local-local plan of the same problem rolls 126 m (test_rolling_planner).
    assert 1.0 <= plan.lower_bound_m < plan.rolling_length_m < 20.0


def test_unknown_method_is_refused(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("object: sphere:0.05\ngoal: {contact: [0.1, 0], rpy_deg: [0, 0, 0]}\n"
                    "planner: {method: fast}\n")
    with pytest.raises(ScenarioError, match=r"planner\.method.*local_local.*direct.*'fast'"):
        load_scenario(path)


def test_direct_time_limit_too_small_is_a_clear_error():
    scenario = load_named_scenario("pad_reorient", "planner: {time_limit: 0.3}")
    with pytest.raises(PlanningError, match=r"time limit of 0.3 s|time_limit of 0.3 s"):
        _plan(scenario)


def test_direct_start_in_collision_is_refused_before_solving():
    scenario = load_named_scenario("pad_reorient",
                                   "start: {contact: [0.03, 0], rpy_deg: [0, 0, 0]}")
    with pytest.raises(PlanningError, match="start pose .*outside the workspace"):
        _plan(scenario)


def test_jet_in_mixed_charts_is_each_charts_jet():
    from drake_dxgrip.geometry import Ellipsoid, SphericalHarmonicSurface

    rng = np.random.default_rng(0)
    for surface in (Ellipsoid(0.03, 0.025, 0.022),
                    SphericalHarmonicSurface([0.03, 0.001, -0.002, 0.0015])):
        charts = rng.integers(0, 3, 40)
        u, v = rng.uniform(-3, 3, 40), rng.uniform(-1.0, 1.0, 40)
        mixed = surface.surface_jet_in_charts(charts, u, v)
        for i in range(40):
            one = surface.surface_jet(int(charts[i]), u[i], v[i])
            for a, b in zip(mixed, one):
                assert np.allclose([c[i] for c in a], b, rtol=1e-12, atol=1e-15)


def test_batched_signed_distances_are_the_per_pose_ones():
    from drake_dxgrip.planners.obstacles import Obstacles

    from drake_dxgrip.geometry import Ellipsoid
    from drake_dxgrip.rolling import resting_pose

    surface = Ellipsoid(0.15, 0.12, 0.10)
    obstacles = Obstacles(surface, corridor=(0.6, 0.3),
                          boxes=[([0.4, 0.25, 0.05], [0.1, 0.1, 0.1])])
    rng = np.random.default_rng(3)
    R = Rotation.random(30, random_state=rng).as_matrix()
    poses = [resting_pose(surface, rng.uniform([-0.1, -0.2], [0.6, 0.2]), R_i) for R_i in R]
    names, sd = obstacles.signed_distances_batch(
        np.array([X.rotation().matrix() for X in poses]),
        np.array([X.translation() for X in poses]), near=np.inf)
    for X, row in zip(poses, sd):
        one = obstacles.signed_distances(X)
        assert row == pytest.approx([one[name] for name in names], abs=1e-9)


def test_piece_jacobian_is_the_derivative_of_the_residual():
    from drake_dxgrip.planners import direct, optimization
    from drake_dxgrip.planners.obstacles import Obstacles

    from drake_dxgrip.geometry import Ellipsoid
    from drake_dxgrip.rolling import resting_pose

    surface = Ellipsoid(0.15, 0.15, 0.10)
    obstacles = Obstacles(surface, corridor=(0.55, 0.25))
    a = state_from_pose(surface, resting_pose(surface, [0.0, 0.0], np.eye(3)))
    b = state_from_pose(surface, resting_pose(
        surface, [0.1, 0.0], RotationMatrix.MakeZRotation(0.15).matrix()))
    shape = optimization.PathShape(control_points=8, chunks=4, segments=3)
    C, states = direct._guess(surface, a, b, shape, 0.04, np.random.default_rng(0), 0.0)
    pieces = optimization._PieceSet(surface, obstacles, shape, [a], [b],
                                    [[a.chart] + [s.chart for s in states]], margin=0.0,
                                    scale=surface.inner_radius)
    z = pieces.pack([C], [[np.r_[s.u, s.psi] for s in states]])
    J = pieces.jacobian(z).toarray()
    rows = 3 * shape.chunks  # the defects (the hinges switch with the sign)
    r0 = pieces.residual(z)[:rows]
    h = 1e-6
    numeric = np.column_stack([(pieces.residual(z + h * e)[:rows] - r0) / h
                               for e in np.eye(len(z))])
    assert np.abs(J[:rows] - numeric).max() < 1e-4 * max(1.0, np.abs(numeric).max())
