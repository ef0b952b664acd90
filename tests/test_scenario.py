"""Planning scenarios: YAML loading, merging, field-naming errors, resting poses."""

import math

import numpy as np
import pytest
from drake_dxgrip.planners.obstacles import Obstacles
from drake_dxgrip.planners.scenario import (
    BoxSpec,
    CorridorSpec,
    PlanningScenario,
    WorkspaceSpec,
    load_scenario,
    resting_pose,
)
from pydrake.common.yaml import yaml_dump_typed

from drake_dxgrip.errors import ScenarioError
from drake_dxgrip.geometry import Ellipsoid, Sphere, SphericalHarmonicSurface

EXAMPLE = """
object: {ellipsoid: [0.15, 0.15, 0.10]}
obstacles:
  corridor: {width: 0.55, height: 0.25}
  boxes: []
  workspace: {center: [0, 0], radius: 0.5}
start: {contact: [0.0, 0.0], rpy_deg: [0, 0, 0]}
goal: {contact: [1.0, 0.0], rpy_deg: [0, 20, 90]}
tolerance: {position: 0.005, angle_deg: 1.0}
planner: {time_limit_s: 10.0, seed: 0, max_moves: 20000}
"""


def test_example_loads():
    s = load_scenario(text=EXAMPLE)
    assert isinstance(s, PlanningScenario)
    assert s.object.ellipsoid == [0.15, 0.15, 0.10]
    assert s.object.sphere is None and s.object.harmonics is None
    assert s.obstacles.corridor == CorridorSpec(width=0.55, height=0.25)
    assert s.obstacles.boxes == []
    assert s.obstacles.workspace == WorkspaceSpec(center=[0.0, 0.0], radius=0.5)
    assert s.start.contact == [0.0, 0.0] and s.start.rpy_deg == [0.0, 0.0, 0.0]
    assert s.goal.contact == [1.0, 0.0] and s.goal.rpy_deg == [0.0, 20.0, 90.0]
    assert s.tolerance.position == 0.005
    assert s.tolerance.angle_rad == pytest.approx(math.radians(1.0))
    assert (s.planner.time_limit_s, s.planner.seed, s.planner.max_moves) == (10.0, 0, 20000)
    assert isinstance(s.planner.seed, int)


def test_example_loads_from_a_file(tmp_path):
    path = tmp_path / "scenario.yaml"
    path.write_text(EXAMPLE)
    assert load_scenario(path) == load_scenario(text=EXAMPLE)


def test_defaults_apply():
    s = load_scenario(text="object: {sphere: 0.05}\ngoal: {contact: [1, 0]}")
    assert s.object.sphere == 0.05
    assert s.obstacles.corridor is None and s.obstacles.boxes == []
    assert s.obstacles.workspace is None
    assert s.start.contact == [0.0, 0.0] and s.start.rpy_deg == [0.0, 0.0, 0.0]
    assert s.goal.contact == [1.0, 0.0] and s.goal.rpy_deg == [0.0, 0.0, 0.0]
    assert (s.tolerance.position, s.tolerance.angle_deg) == (0.005, 1.0)
    assert (s.planner.time_limit_s, s.planner.seed, s.planner.max_moves) == (10.0, 0, 20000)
    # A partly given corridor or workspace: the rest is unbounded.
    s = load_scenario(
        text="object: {sphere: 0.05}\ngoal: {}\nobstacles: {corridor: {height: 0.2}, "
        "workspace: {radius: 2}}"
    )
    assert s.obstacles.corridor == CorridorSpec(width=math.inf, height=0.2)
    assert s.obstacles.workspace == WorkspaceSpec(center=[0.0, 0.0], radius=2.0)
    # YAML 1.1 reads 1e-3 as a string; Drake's loader (and ours) take it as a number.
    s = load_scenario(text="object: {sphere: 5e-2}\ngoal: {}\ntolerance: {position: 1e-3}")
    assert (s.object.sphere, s.tolerance.position) == (0.05, 0.001)


def test_file_and_text_merge(tmp_path):
    path = tmp_path / "scenario.yaml"
    path.write_text(EXAMPLE)
    s = load_scenario(
        path,
        text="""
object: {sphere: 0.05}                  # replaces the ellipsoid (not a second object kind)
obstacles:
  corridor: {height: 0.3}               # merges: the width stays
  boxes: [{center: [0.5, 0, 0.05], size: [0.1, 0.1, 0.1]}]
goal: {contact: [2.0, 0.5]}             # the list is replaced, rpy_deg stays
tolerance: {position: 0.01}
""",
    )
    assert s.object.sphere == 0.05 and s.object.ellipsoid is None
    assert s.obstacles.corridor == CorridorSpec(width=0.55, height=0.3)
    assert s.obstacles.boxes == [BoxSpec(center=[0.5, 0.0, 0.05], size=[0.1, 0.1, 0.1])]
    assert s.obstacles.workspace.radius == 0.5
    assert s.goal.contact == [2.0, 0.5] and s.goal.rpy_deg == [0.0, 20.0, 90.0]
    assert (s.tolerance.position, s.tolerance.angle_deg) == (0.01, 1.0)
    # A text that does not mention the object keeps the file's.
    s = load_scenario(path, text="planner: {seed: 7}")
    assert s.object.ellipsoid == [0.15, 0.15, 0.10] and s.planner.seed == 7


def test_several_texts_merge_in_order():
    s = load_scenario(text=[EXAMPLE, "object: {sphere: 0.05}", "tolerance: {position: 0.02}"])
    assert s.object.sphere == 0.05 and s.tolerance.position == 0.02
    assert s.obstacles.corridor.width == 0.55
    with pytest.raises(ScenarioError, match=r"unknown key 'x' in 'goal'.*in scenario text 2"):
        load_scenario(text=[EXAMPLE, "", "goal: {x: 1}"])


def test_duplicate_keys_warn():
    # YAML readers keep the last of duplicate keys; the loader says so.
    with pytest.warns(UserWarning, match="duplicate key 'obstacles' on lines 3 and 11 of"):
        s = load_scenario(text=EXAMPLE + "obstacles: {boxes: []}")
    assert s.obstacles.corridor is None
    with pytest.warns(UserWarning, match="duplicate key 'sphere' on lines 1 and 1"):
        s = load_scenario(text="object: {sphere: 0.05, sphere: 0.06}\ngoal: {}")
    assert s.object.sphere == 0.06


def test_named_scenario_in_a_file(tmp_path):
    path = tmp_path / "scenarios.yaml"
    path.write_text(
        "Small:\n  object: {sphere: 0.04}\n  goal: {contact: [0.3, 0]}\n"
        "Large:\n  object: {sphere: 0.08}\n  goal: {contact: [0.6, 0]}\n"
    )
    assert load_scenario(path, scenario_name="Large").object.sphere == 0.08
    with pytest.raises(ScenarioError, match="no scenario named 'Medium'.*Large, Small"):
        load_scenario(path, scenario_name="Medium")


def test_dump_and_load_round_trip():
    s = load_scenario(
        text=EXAMPLE.replace("boxes: []", "boxes: [{center: [0.5, 0, 0.05], size: [1, 1, 1]}]")
    )
    assert len(s.obstacles.boxes) == 1
    assert load_scenario(text=yaml_dump_typed(s)) == s


# Each malformed override is merged over the valid example; the message names the field.
MALFORMED = [
    ("object: {ellipsoid: [0.1, 0.1, 0.1], colour: red}",
     r"unknown key 'colour' in 'object' \(known keys: sphere, ellipsoid, harmonics\)"),
    ("obstacles: {boxes: [{center: [0, 0, 0], size: [1, 1, 1], color: 1}]}",
     r"unknown key 'color' in 'obstacles.boxes\[0\]'"),
    ("planer: {seed: 1}", r"unknown key 'planer' in the scenario"),
    ("tolerance: {position: fast}",
     r"scenario field 'tolerance.position' must be a number, got a string 'fast'"),
    ("tolerance: {angle_deg: true}", r"'tolerance.angle_deg' must be a number, got a boolean"),
    ("planner: {seed: 1.5}", r"'planner.seed' must be an integer, got a number 1.5"),
    ("goal: {contact: 3}", r"'goal.contact' must be a list, got a number 3"),
    ("tolerance: [1, 2]", r"'tolerance' must be a mapping"),
    ("tolerance: {position: -0.1}",
     r"scenario field 'tolerance.position' must be a positive number of metres, got -0.1"),
    ("tolerance: {position: .nan}", r"'tolerance.position' must be a positive number"),
    ("tolerance: {angle_deg: 0}", r"'tolerance.angle_deg' must be a positive angle"),
    ("tolerance: {angle_deg: 200}", r"'tolerance.angle_deg' must be at most 180"),
    ("object: {sphere: 0.05, ellipsoid: [0.1, 0.1, 0.1]}",
     r"'object' must set exactly one of .*got 'sphere' and 'ellipsoid'"),
    ("object: {}", r"'object' must set exactly one of .*got none"),
    ("object: {sphere: 0}", r"'object.sphere' must be a positive radius in metres, got 0.0"),
    ("object: {ellipsoid: [0.1, 0.1]}", r"'object.ellipsoid' must be a list of 3 positive"),
    ("object: {ellipsoid: [0.1, -0.1, 0.1]}", r"'object.ellipsoid' must be a list of 3 positive"),
    ("object: {harmonics: {coefficients: [1, 2]}}",
     r"'object.harmonics.coefficients' must be \(degree \+ 1\)\*\*2 finite numbers"),
    ("goal: {contact: [1, 0, 0]}", r"'goal.contact' must be a list of 2 finite numbers"),
    ("start: {rpy_deg: [0, 0]}", r"'start.rpy_deg' must be a list of 3 finite numbers"),
    ("obstacles: {corridor: {width: -1}}", r"'obstacles.corridor.width' must be a positive"),
    ("obstacles: {corridor: {height: 0}}", r"'obstacles.corridor.height' must be a positive"),
    ("obstacles: {boxes: [{center: [0, 0, 0], size: [1, 1, 1]}, "
     "{center: [0, 0, 0], size: [1, 0, 1]}]}",
     r"'obstacles.boxes\[1\].size' must be a list of 3 positive edge lengths"),
    ("obstacles: {boxes: [{center: [0, 0], size: [1, 1, 1]}]}",
     r"'obstacles.boxes\[0\].center' must be a list of 3"),
    ("obstacles: {workspace: {center: [0, 0], radius: -2}}",
     r"'obstacles.workspace.radius' must be a positive"),
    ("obstacles: {workspace: {center: [0, 0, 0]}}",
     r"'obstacles.workspace.center' must be a list of 2"),
    ("planner: {time_limit_s: 0}", r"'planner.time_limit_s' must be a positive number of sec"),
    ("planner: {max_moves: 0}", r"'planner.max_moves' must be an integer >= 1, got 0"),
    ("planner: {seed: -1}", r"'planner.seed' must be an integer >= 0"),
    ("object: !Sphere {sphere: 0.1}", r"YAML tag '!Sphere' is not allowed on 'object'"),
]


@pytest.mark.parametrize("override, message", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_scenarios_name_the_field(tmp_path, override, message):
    path = tmp_path / "scenario.yaml"
    path.write_text(EXAMPLE)
    with pytest.raises(ScenarioError, match=message):
        load_scenario(path, text=override)


def test_structural_errors_name_the_source(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(EXAMPLE + "colour: red\n")
    with pytest.raises(ScenarioError, match=r"unknown key 'colour'.*in scenario file '.*bad"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match=r"in scenario text\)"):
        load_scenario(text="colour: red")


def test_unreadable_and_invalid_input():
    with pytest.raises(ScenarioError, match="cannot read scenario file"):
        load_scenario("/nonexistent/scenario.yaml")
    with pytest.raises(ScenarioError, match="scenario text is not valid YAML"):
        load_scenario(text="goal: [")
    with pytest.raises(ScenarioError, match="must be a YAML mapping"):
        load_scenario(text="- object")
    with pytest.raises(ScenarioError, match="needs a scenario file path, a scenario text"):
        load_scenario()
    with pytest.raises(ScenarioError, match="'goal' is required"):
        load_scenario(text="object: {sphere: 0.05}")


def test_make_surface():
    s = load_scenario(text=EXAMPLE)
    surface = s.make_surface()
    assert isinstance(surface, Ellipsoid)
    np.testing.assert_array_equal(surface.semi_axes, [0.15, 0.15, 0.10])
    sphere = load_scenario(text="object: {sphere: 0.05}\ngoal: {}").make_surface()
    assert isinstance(sphere, Sphere) and sphere.r == 0.05
    r = 0.05
    harm = load_scenario(
        text=f"object: {{harmonics: {{coefficients: [{r * math.sqrt(4 * math.pi)!r}]}}}}\n"
        "goal: {}"
    ).make_surface()
    assert isinstance(harm, SphericalHarmonicSurface)
    assert harm.radius(0.3, 0.2) == pytest.approx(r, rel=1e-12)
    bad = load_scenario(text="object: {harmonics: {coefficients: [-1]}}\ngoal: {}")
    with pytest.raises(ScenarioError, match="'object.harmonics' is not a valid surface"):
        bad.make_surface()


def test_make_obstacles():
    s = load_scenario(
        text=EXAMPLE.replace("boxes: []", "boxes: [{center: [0.5, 0, 0.05], size: [.1, .2, .1]}]")
    )
    obstacles = s.make_obstacles()
    assert isinstance(obstacles, Obstacles) and obstacles.exact
    assert (obstacles.corridor.width, obstacles.corridor.height) == (0.55, 0.25)
    np.testing.assert_array_equal(obstacles.boxes[0].size, [0.1, 0.2, 0.1])
    assert obstacles.workspace.radius == 0.5


def _lowest_point_P(surface, X):
    """The lowest point of ``surface`` at pose X, in P, from the exact support function."""
    R, p = X.rotation().matrix(), X.translation()
    return p + R @ surface.support_point(R.T @ np.array([0.0, 0.0, -1.0]))


RPYS = [(0, 0, 0), (0, 20, 90), (35, -50, 10), (90, 0, 0), (-120, 75, 200)]


@pytest.mark.parametrize("rpy", RPYS)
def test_ellipsoid_poses_rest_on_the_floor_at_the_contact(rpy):
    surface = Ellipsoid(0.15, 0.12, 0.10)
    contact = [0.7, -0.2]
    X = resting_pose(surface, contact, rpy)
    R, p = X.rotation().matrix(), X.translation()
    # Independent closed form: with M = R A^2 R^T, the height of the centre is sqrt(M_zz) and
    # the lowest point is p - M e_z / sqrt(M_zz).
    M = R @ np.diag(surface.semi_axes**2) @ R.T
    assert p[2] == pytest.approx(math.sqrt(M[2, 2]), abs=1e-12)
    lowest = p - M[:, 2] / math.sqrt(M[2, 2])
    assert abs(lowest[2]) < 1e-9
    np.testing.assert_allclose(lowest[:2], contact, atol=1e-12)
    # No vertex of a fine mesh (vertices on the surface) is below the floor.
    verts = surface.to_trimesh(5).vertices @ R.T + p
    assert verts[:, 2].min() > -1e-9
    assert verts[:, 2].min() < 2e-4


def test_start_and_goal_poses_of_the_example():
    s = load_scenario(text=EXAMPLE)
    surface = s.make_surface()
    for X, pose in ((s.start_pose(surface), s.start), (s.goal_pose(), s.goal)):
        low = _lowest_point_P(surface, X)
        assert abs(low[2]) < 1e-9
        np.testing.assert_allclose(low[:2], pose.contact, atol=1e-12)
        np.testing.assert_allclose(
            X.rotation().matrix(), pose.rotation().matrix(), atol=1e-15
        )
    # The start is the upright ellipsoid: centre 0.10 m above the origin.
    np.testing.assert_allclose(s.start_pose().translation(), [0.0, 0.0, 0.10], atol=1e-15)


@pytest.mark.parametrize("rpy", [(0, 0, 0), (30, 40, -60)])
def test_general_surface_pose_rests_on_the_floor(rpy):
    # An egg-like spherical-harmonic surface (convex); its lowest point must touch the floor
    # with the outward normal pointing straight down.
    coefficients = np.zeros(9)
    coefficients[0] = 0.1 * math.sqrt(4 * math.pi)
    coefficients[2] = 0.01  # Y_10 ~ z: egg-shaped along z
    coefficients[6] = 0.008  # Y_20
    surface = SphericalHarmonicSurface(coefficients)
    contact = [0.3, 0.4]
    X = resting_pose(surface, contact, rpy)
    R, p = X.rotation().matrix(), X.translation()
    p_OC = R.T @ (np.array([*contact, 0.0]) - p)  # the contact point in O
    normal_P = R @ surface.geometry_at(p_OC).normal
    np.testing.assert_allclose(normal_P, [0.0, 0.0, -1.0], atol=1e-7)
    assert np.linalg.norm(surface.point_in_direction(p_OC) - p_OC) < 1e-9  # on the surface
    verts = surface.to_trimesh(5).vertices @ R.T + p
    assert verts[:, 2].min() > -1e-9
