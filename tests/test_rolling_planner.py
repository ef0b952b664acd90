"""The global rolling planner and ``dxgrip plan``: the plan's plane path alone, rolled from the
start pose by the independent-of-the-planner kinematics, reproduces the predicted motion,
stays in free space and ends inside the tolerance; bad problems are refused with numbers."""

from pathlib import Path

import numpy as np
import pytest
from drake_dxgrip.planners.rolling_planner import PlannerSettings, plan_rolling
from drake_dxgrip.planners.sampling import rotation_angle
from drake_dxgrip.planners.scenario import load_scenario

from drake_dxgrip.errors import PlanningError, ScenarioError
from drake_dxgrip.rolling import roll_on_plane, state_from_pose

ROOT = Path(__file__).resolve().parents[1]
PLANNING = ROOT / "models" / "scenarios" / "planning.yaml"


def plan_scenario(scenario, **settings):
    surface = scenario.make_surface()
    obstacles = scenario.make_obstacles(surface)
    plan = plan_rolling(
        surface, scenario.start_pose(surface), scenario.goal_pose(surface), obstacles,
        position_tolerance=scenario.tolerance.position,
        angle_tolerance=scenario.tolerance.angle_rad,
        settings=PlannerSettings(**settings),
    )
    return surface, obstacles, plan


def check_plan_by_rolling(scenario, surface, obstacles, plan):
    rolled = roll_on_plane(surface, plan.start_pose, plan.plane_path)
    # It reproduces the predicted motion ...
    assert np.allclose(rolled.X_PO.translation(), plan.predicted_final_pose.translation(),
                       atol=1e-6)
    assert rotation_angle(rolled.X_PO.rotation().matrix(),
                          plan.predicted_final_pose.rotation().matrix()) < 1e-6
    # ... ends inside the tolerance ...
    contact = state_from_pose(surface, rolled.X_PO, resting_tolerance=1e-6).x
    assert np.linalg.norm(contact - np.asarray(scenario.goal.contact)) <= \
        scenario.tolerance.position
    goal = scenario.goal_pose(surface)
    assert rotation_angle(rolled.X_PO.rotation().matrix(), goal.rotation().matrix()) <= \
        scenario.tolerance.angle_rad
    # ... and never leaves free space.
    for X, xy in zip(rolled.poses(), rolled.x):
        assert obstacles.is_free_Rp(X.rotation().matrix(), X.translation(), xy), xy
    # The plan starts exactly at the scenario's start, and stays within its move bound.
    assert np.allclose(plan.start_pose.GetAsMatrix4(),
                       scenario.start_pose(surface).GetAsMatrix4(), atol=1e-12)
    assert np.allclose(plan.plane_path[0], scenario.start.contact, atol=1e-12)
    assert plan.moves <= plan.move_bound
    return rolled


@pytest.mark.slow
def test_paper_corridor_problem_is_planned_and_the_plane_path_reproduces_it():
    scenario = load_scenario(PLANNING, scenario_name="paper_corridor")
    surface, obstacles, plan = plan_scenario(scenario)
    rolled = check_plan_by_rolling(scenario, surface, obstacles, plan)
    # The object really had to reorient under the ceiling: its tilt got close to the limit.
    tilts = [np.degrees(np.arccos(X.rotation().matrix()[2, 2])) for X in rolled.poses()]
    assert max(tilts) > 20.0
    assert plan.waypoints and len(plan.pieces) == len(plan.waypoints) - 1


def test_free_space_sphere_plan_reaches_a_tight_tolerance():
    scenario = load_scenario(text="""
object: sphere:0.05
start: {contact: [0.0, 0.0], rpy_deg: [0, 0, 0]}
goal: {contact: [0.12, -0.05], rpy_deg: [10, -20, 35]}
tolerance: {position: 0.0005, angle_deg: 0.1}
""")
    surface, obstacles, plan = plan_scenario(scenario)
    check_plan_by_rolling(scenario, surface, obstacles, plan)


def _scenario(extra, start_rpy_deg=(0, 0, 0)):
    base = f"""
object: ellipsoid:0.15,0.15,0.10
start: {{contact: [0.0, 0.0], rpy_deg: {list(start_rpy_deg)}}}
goal: {{contact: [0.4, 0.0], rpy_deg: [0, 10, 30]}}
tolerance: {{position: 0.01, angle_deg: 3.6}}
"""
    return load_scenario(text=base + extra)


def test_start_in_collision_is_refused_with_the_depth():
    scenario = _scenario("obstacles: {corridor: {width: 0.55, height: 0.25}}",
                         start_rpy_deg=(0, 50, 0))
    # Tilted 50 degrees, the ellipsoid is 2 sqrt(c^2 cos^2 + a^2 sin^2) high.
    t = np.radians(50)
    depth_mm = (2 * np.sqrt((0.10 * np.cos(t)) ** 2 + (0.15 * np.sin(t)) ** 2) - 0.25) * 1e3
    with pytest.raises(PlanningError,
                       match=rf"start pose intersects the ceiling by {depth_mm:.3g} mm"):
        plan_scenario(scenario)


def test_goal_unreachable_through_free_space_is_refused():
    wall = "{center: [0.2, 0.0, 0.3], size: [0.05, 2.0, 0.6]}"
    scenario = _scenario(f"obstacles: {{corridor: {{width: 0.55, height: 0.25}}, "
                         f"boxes: [{wall}]}}")
    with pytest.raises(PlanningError, match="(?i)no path|unreachable"):
        plan_scenario(scenario, time_limit=3.0)


def test_object_that_fits_the_corridor_in_no_orientation_is_refused():
    scenario = _scenario("obstacles: {corridor: {width: 0.55, height: 0.18}}")
    with pytest.raises(PlanningError, match=r"(?i)fit.*0\.18|0\.2"):
        plan_scenario(scenario)


def test_tolerance_beyond_the_move_budget_is_refused():
    scenario = _scenario("")
    with pytest.raises(PlanningError, match=r"over the budget of 300"):
        plan_scenario(scenario, max_moves=300)


def test_malformed_scenarios_name_the_field():
    with pytest.raises(ScenarioError, match="colour"):
        load_scenario(text="object: sphere:0.05\ncolour: red\ngoal: {contact: [1, 0]}")
    with pytest.raises(ScenarioError, match="tolerance.position"):
        load_scenario(text="object: sphere:0.05\ngoal: {contact: [1, 0]}\n"
                           "tolerance: {position: -0.1}")

