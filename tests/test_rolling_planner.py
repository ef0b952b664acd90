"""The global rolling planner and ``dxgrip plan``: the plan's plane path alone, rolled from the
start pose by the independent-of-the-planner kinematics, reproduces the predicted motion,
stays in free space and ends inside the tolerance; bad problems are refused with numbers."""

from pathlib import Path

import numpy as np
import pytest
from drake_dxgrip.planners import rolling_planner
from drake_dxgrip.planners.rolling_planner import (
    PlannerSettings,
    plan_rolling,
    rolling_lower_bound,
    rolling_lower_bound_terms,
)
from drake_dxgrip.planners.sampling import rotation_angle
from drake_dxgrip.planners.scenario import load_scenario
from pydrake.math import RollPitchYaw, RotationMatrix
from scipy.integrate import quad

from drake_dxgrip.errors import GeometryError, PlanningError, ScenarioError
from drake_dxgrip.geometry import Ellipsoid, Sphere, geodesic, geodesic_between
from drake_dxgrip.rolling import resting_pose, roll_on_plane, state_from_pose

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
    # Its length and lower bound: the larger of the plane displacement and the great-circle
    # distance between the contacts (the object's downward normals in O at start and goal).
    segments = np.diff(plan.plane_path, axis=0)
    assert plan.rolling_length_m == pytest.approx(np.hypot(*segments.T).sum(), rel=1e-12)
    assert plan.path_length_m == plan.rolling_length_m
    n_a = _down_in_O(np.eye(3))
    n_b = _down_in_O(RollPitchYaw(np.radians([10, -20, 35])).ToRotationMatrix().matrix())
    expected = max(np.hypot(0.12, -0.05), 0.05 * np.arccos(n_a @ n_b))
    assert plan.lower_bound_m == pytest.approx(expected, abs=1e-9)
    assert plan.lower_bound_m <= plan.rolling_length_m
    data = plan.to_dict()
    assert data["rolling_length_m"] == data["path_length_m"] == plan.rolling_length_m
    assert data["lower_bound_m"] == plan.lower_bound_m and data["lower_bound_kind"] == "geodesic"


def _down_in_O(R_PO):
    """The plane's downward normal in O for an object at orientation ``R_PO`` (3x3): on a
    sphere, the direction of the contact point from the centre."""
    return np.asarray(R_PO).T @ np.array([0.0, 0.0, -1.0])


@pytest.mark.parametrize("d", [0.03, 0.1])
def test_lower_bound_of_a_straight_roll_of_a_sphere_is_its_length(d):
    R = 0.05
    sphere = Sphere(R)
    X_start = resting_pose(sphere, [0.0, 0.0], RotationMatrix())
    X_goal = roll_on_plane(sphere, X_start, [[0.0, 0.0], [d, 0.0]]).X_PO
    plane_m, object_m, kind = rolling_lower_bound_terms(sphere, X_start, X_goal)
    assert kind == "geodesic"
    assert plane_m == pytest.approx(d, abs=1e-6)
    # The great-circle distance from the contact points, independently of the geodesics.
    n_a = _down_in_O(X_start.rotation().matrix())
    n_b = _down_in_O(X_goal.rotation().matrix())
    great_circle = R * np.arccos(np.clip(n_a @ n_b, -1.0, 1.0))
    assert great_circle == pytest.approx(d, abs=1e-6)
    assert object_m == pytest.approx(great_circle, abs=1e-9)
    assert rolling_lower_bound(sphere, X_start, X_goal) == pytest.approx(d, abs=1e-6)


def test_lower_bound_of_a_turned_ellipsoid_is_the_quarter_meridian():
    a, b, c = 0.03, 0.025, 0.022
    ellipsoid = Ellipsoid(a, b, c)
    X_start = resting_pose(ellipsoid, [0.0, 0.0], RotationMatrix())  # on its pole (0, 0, -c)
    X_goal = resting_pose(ellipsoid, [0.0, 0.0],
                          RotationMatrix(RollPitchYaw(np.radians([90.0, 0.0, 0.0]))))
    goal = state_from_pose(ellipsoid, X_goal, resting_tolerance=1e-6).contact
    assert np.allclose(ellipsoid.point(goal.chart, *goal.u), [0.0, -b, 0.0], atol=1e-12)
    plane_m, object_m, kind = rolling_lower_bound_terms(ellipsoid, X_start, X_goal)
    # The meridian in the y-z plane (through two principal axes) is a geodesic: a quarter of
    # the ellipse with semi-axes b and c, by quadrature.
    quarter, _ = quad(lambda t: np.hypot(b * np.sin(t), c * np.cos(t)), 0.0, np.pi / 2,
                      epsabs=1e-14)
    assert plane_m < 1e-12 and kind == "geodesic"
    assert object_m == pytest.approx(quarter, abs=1e-9)
    assert rolling_lower_bound(ellipsoid, X_start, X_goal) == pytest.approx(quarter, abs=1e-9)


@pytest.mark.parametrize("roll_deg", [150.0, 179.0, 180.0])
def test_lower_bound_of_near_antipodal_contacts_stays_a_bound(roll_deg):
    R = 0.05
    sphere = Sphere(R)
    X_start = resting_pose(sphere, [0.0, 0.0], RotationMatrix())
    X_goal = resting_pose(sphere, [0.0, 0.0],
                          RotationMatrix(RollPitchYaw(np.radians([roll_deg, 0.0, 0.0]))))
    plane_m, object_m, kind = rolling_lower_bound_terms(sphere, X_start, X_goal)
    angle = np.radians(roll_deg)
    distance, chord = R * angle, 2 * R * np.sin(angle / 2)  # great circle, straight line
    assert plane_m < 1e-12
    assert chord - 1e-12 <= object_m <= distance + 1e-9
    assert object_m == pytest.approx(distance if kind == "geodesic" else chord, abs=1e-9)
    if roll_deg == 180.0:  # antipodal: no direction is preferred, geodesic_between fails
        assert kind == "chord"
        assert 2 * R - 1e-12 <= rolling_lower_bound(sphere, X_start, X_goal) <= np.pi * R


def test_lower_bound_falls_back_to_the_chord(monkeypatch):
    R = 0.05
    sphere = Sphere(R)
    X_start = resting_pose(sphere, [0.0, 0.0], RotationMatrix())
    X_goal = roll_on_plane(sphere, X_start, [[0.0, 0.0], [0.05, 0.0], [0.05, 0.1]]).X_PO
    chord = R * np.linalg.norm(_down_in_O(X_goal.rotation().matrix())
                               - _down_in_O(X_start.rotation().matrix()))
    # geodesic_between fails: the chord.
    def fail(*args, **kwargs):
        raise GeometryError("did not converge")

    with monkeypatch.context() as m:
        m.setattr(rolling_planner, "geodesic_between", fail)
        plane_m, object_m, kind = rolling_lower_bound_terms(sphere, X_start, X_goal)
    assert kind == "chord" and object_m == pytest.approx(chord, abs=1e-12)
    assert plane_m == pytest.approx(np.hypot(0.05, 0.1), abs=1e-6)
    # geodesic_between returns a geodesic past a conjugate point (the long way round the
    # great circle, longer than the distance): not used, the chord again.
    short = geodesic_between(sphere, state_from_pose(sphere, X_start).contact,
                             state_from_pose(sphere, X_goal).contact)
    long_way = geodesic(sphere, short.start, -short.tangent_at(0), 2 * np.pi * R - short.length)
    assert np.allclose(long_way.point_at(-1), short.point_at(-1), atol=1e-9)
    monkeypatch.setattr(rolling_planner, "geodesic_between", lambda *a, **k: long_way)
    _, object_m, kind = rolling_lower_bound_terms(sphere, X_start, X_goal)
    assert kind == "chord" and object_m == pytest.approx(chord, abs=1e-12)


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

