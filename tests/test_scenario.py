"""Scenarios of both kinds -- planning (drake_dxgrip.planners.scenario) and station
(drake_dxgrip.scenario) -- through the one YAML loader (drake_dxgrip.yaml_loading): loading,
merging, field-naming errors, the object language, deprecated keys and forms, the test
scenarios (Defaults, OneOfEverything), resting poses."""

import dataclasses
import math
import re
import types
import typing
from pathlib import Path

import numpy as np
import pytest
from drake_dxgrip.planners.obstacles import Obstacles
from drake_dxgrip.planners.rolling_planner import PlannerSettings
from drake_dxgrip.planners.scenario import (
    BoxSpec,
    CorridorSpec,
    PlannerSpec,
    PlanningScenario,
    PoseSpec,
    WorkspaceSpec,
    load_named_scenario,
    load_scenario,
    named_scenarios,
)
from pydrake.common.schema import Transform
from pydrake.common.yaml import yaml_dump_typed
from pydrake.math import RollPitchYaw, RotationMatrix

from drake_dxgrip.errors import ScenarioError
from drake_dxgrip.geometry import Ellipsoid, Sphere, SphericalHarmonicSurface
from drake_dxgrip.objects import object_surface
from drake_dxgrip.rolling import resting_pose
from drake_dxgrip.scenario import (
    ConveyorSpec,
    StationScenario,
    load_named_station_scenario,
    load_station_scenario,
    named_station_scenarios,
)
from drake_dxgrip.yaml_loading import load_typed

TESTS = Path(__file__).resolve().parent
STATION_TESTS = TESTS / "scenarios.yaml"
PLANNING_TESTS = TESTS / "planning_scenarios.yaml"

EXAMPLE = """
object: ellipsoid:0.15,0.15,0.10
obstacles:
  corridor: {width: 0.55, height: 0.25}
  boxes: []
  workspace: {center: [0, 0], radius: 0.5}
start: {contact: [0.0, 0.0], rpy_deg: [0, 0, 0]}
goal: {contact: [1.0, 0.0], rpy_deg: [0, 20, 90]}
tolerance: {position: 0.005, angle_deg: 1.0}
planner: {time_limit: 10.0, seed: 0, max_moves: 20000}
"""

# The paper's corridor problem as models/scenarios/paper_corridor.yaml wrote it before the
# object language and the unit-suffix rule: a user's file like it must still load.
OLD_CORRIDOR = """
object: {ellipsoid: [0.15, 0.15, 0.10]}
obstacles:
  corridor: {width: 0.55, height: 0.25}
start: {contact: [0.0, 0.0], rpy_deg: [0, 0, 0]}
goal: {contact: [1.0, 0.0], rpy_deg: [0, 20, 90]}
tolerance: {position: 0.01, angle_deg: 3.6}   # 1 % of 1 m and of a full turn
planner: {time_limit_s: 30.0, seed: 0}
"""


def sphere_coefficient(r):
    """The one harmonic coefficient f_00 of a sphere of radius r (metres)."""
    return r * math.sqrt(4 * math.pi)


# -- planning scenarios -------------------------------------------------------------------------
def test_example_loads():
    s = load_scenario(text=EXAMPLE)
    assert isinstance(s, PlanningScenario)
    assert s.object == "ellipsoid:0.15,0.15,0.10"
    assert s.obstacles.corridor == CorridorSpec(width=0.55, height=0.25)
    assert s.obstacles.boxes == []
    assert s.obstacles.workspace == WorkspaceSpec(center=[0.0, 0.0], radius=0.5)
    assert s.start.contact == [0.0, 0.0] and s.start.rpy_deg == [0.0, 0.0, 0.0]
    assert s.goal.contact == [1.0, 0.0] and s.goal.rpy_deg == [0.0, 20.0, 90.0]
    assert s.tolerance.position == 0.005
    assert s.tolerance.angle_rad == pytest.approx(math.radians(1.0))
    assert s.planner == PlannerSpec(time_limit=10.0, seed=0, max_moves=20000)
    assert isinstance(s.planner.seed, int)


def test_example_loads_from_a_file(tmp_path):
    path = tmp_path / "scenario.yaml"
    path.write_text(EXAMPLE)
    assert load_scenario(path) == load_scenario(text=EXAMPLE)


def test_defaults_apply():
    s = load_scenario(text="object: sphere:0.05\ngoal: {contact: [1, 0]}")
    assert s.object == "sphere:0.05"
    assert s.obstacles.corridor is None and s.obstacles.boxes == []
    assert s.obstacles.workspace is None
    assert s.start.contact == [0.0, 0.0] and s.start.rpy_deg == [0.0, 0.0, 0.0]
    assert s.goal.contact == [1.0, 0.0] and s.goal.rpy_deg == [0.0, 0.0, 0.0]
    assert (s.tolerance.position, s.tolerance.angle_deg) == (0.005, 1.0)
    assert s.planner == PlannerSpec() == PlannerSpec(time_limit=10.0, seed=0, max_moves=20000)
    # A partly given corridor or workspace: the rest is unbounded.
    s = load_scenario(
        text="object: sphere:0.05\ngoal: {}\nobstacles: {corridor: {height: 0.2}, "
        "workspace: {radius: 2}}"
    )
    assert s.obstacles.corridor == CorridorSpec(width=math.inf, height=0.2)
    assert s.obstacles.workspace == WorkspaceSpec(center=[0.0, 0.0], radius=2.0)
    # YAML 1.1 reads 1e-3 as a string; Drake's loader (and ours) take it as a number.
    s = load_scenario(text="object: sphere:5e-2\ngoal: {}\ntolerance: {position: 1e-3}")
    assert s.tolerance.position == 0.001
    assert s.make_surface().r == 0.05


def test_file_and_text_merge(tmp_path):
    path = tmp_path / "scenario.yaml"
    path.write_text(EXAMPLE)
    s = load_scenario(
        path,
        text="""
object: sphere:0.05                     # replaces the ellipsoid
obstacles:
  corridor: {height: 0.3}               # merges: the width stays
  boxes: [{center: [0.5, 0, 0.05], size: [0.1, 0.1, 0.1]}]
goal: {contact: [2.0, 0.5]}             # the list is replaced, rpy_deg stays
tolerance: {position: 0.01}
""",
    )
    assert s.object == "sphere:0.05"
    assert s.obstacles.corridor == CorridorSpec(width=0.55, height=0.3)
    assert s.obstacles.boxes == [BoxSpec(center=[0.5, 0.0, 0.05], size=[0.1, 0.1, 0.1])]
    assert s.obstacles.workspace.radius == 0.5
    assert s.goal.contact == [2.0, 0.5] and s.goal.rpy_deg == [0.0, 20.0, 90.0]
    assert (s.tolerance.position, s.tolerance.angle_deg) == (0.01, 1.0)
    # A text that does not mention the object keeps the file's.
    s = load_scenario(path, text="planner: {seed: 7}")
    assert s.object == "ellipsoid:0.15,0.15,0.10" and s.planner.seed == 7


def test_several_texts_merge_in_order():
    s = load_scenario(text=[EXAMPLE, "object: sphere:0.05", "tolerance: {position: 0.02}"])
    assert s.object == "sphere:0.05" and s.tolerance.position == 0.02
    assert s.obstacles.corridor.width == 0.55
    with pytest.raises(ScenarioError, match=r"unknown key 'x' in 'goal'.*in scenario text 2"):
        load_scenario(text=[EXAMPLE, "", "goal: {x: 1}"])
    # A named layer is called by its name.
    with pytest.raises(ScenarioError, match=r"unknown key 'x' in 'goal'.*in --scenario-text\)"):
        load_scenario(text=[EXAMPLE, ("--scenario-text", "goal: {x: 1}")])


def test_duplicate_keys_warn():
    # YAML readers keep the last of duplicate keys; the loader says so.
    with pytest.warns(UserWarning, match="duplicate key 'obstacles' on lines 3 and 11 of"):
        s = load_scenario(text=EXAMPLE + "obstacles: {boxes: []}")
    assert s.obstacles.corridor is None
    with pytest.warns(UserWarning, match="duplicate key 'contact' on lines 2 and 2"):
        s = load_scenario(text="object: sphere:0.05\ngoal: {contact: [1, 0], contact: [2, 0]}")
    assert s.goal.contact == [2.0, 0.0]


def test_named_scenario_in_a_file(tmp_path):
    path = tmp_path / "scenarios.yaml"
    path.write_text(
        "Small:\n  object: sphere:0.04\n  goal: {contact: [0.3, 0]}\n"
        "Large:\n  object: sphere:0.08\n  goal: {contact: [0.6, 0]}\n"
    )
    assert load_scenario(path, scenario_name="Large").object == "sphere:0.08"
    with pytest.raises(ScenarioError, match="no scenario named 'Medium'.*Large, Small"):
        load_scenario(path, scenario_name="Medium")
    # Errors in an entry name the entry.
    path.write_text("Small:\n  object: sphere:0.04\n  goal: {x: 1}\n")
    with pytest.raises(ScenarioError, match=r"unknown key 'x' in 'goal'.*\(in scenario 'Small' "
                                            r"of scenario file '.*scenarios.yaml'\)"):
        load_scenario(path, scenario_name="Small")


def test_the_repository_names_its_planning_scenarios():
    assert named_scenarios() == ["paper_corridor", "pad_reorient"]
    corridor = load_named_scenario("paper_corridor")
    assert corridor.object == "ellipsoid:0.15,0.15,0.10"
    assert corridor.planner.time_limit == 30.0
    assert corridor == load_named_scenario("paper_corridor", text="planner: {seed: 0}")
    with pytest.raises(ScenarioError, match="no planning scenario named 'corridor'"):
        load_named_scenario("corridor")


def test_dump_and_load_round_trip():
    s = load_scenario(
        text=EXAMPLE.replace("boxes: []", "boxes: [{center: [0.5, 0, 0.05], size: [1, 1, 1]}]")
    )
    assert len(s.obstacles.boxes) == 1
    assert load_scenario(text=yaml_dump_typed(s)) == s


# Each malformed override is merged over the valid example; the message names the field.  The
# object entries with mappings are the deprecated form, refused before it is rewritten.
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
    ("object: !Sphere {sphere: 0.1}", r"YAML tag '!Sphere' is not allowed on 'object'"),
    ("object: cube:0.1", r"scenario field 'object': unknown object kind 'cube'"),
    ("object: sphere:0", r"scenario field 'object': sphere radius must be positive, got 0.0"),
    ("object: ellipsoid:0.1,0.1", r"'object': ellipsoid takes 3 number\(s\).*got 2"),
    ("object: harmonics:1,2",
     r"'object': harmonics takes \(degree \+ 1\)\*\*2 coefficients \(1, 4, 9, 16, ...\), got 2"),
    ("object: harmonics:/no/such/c.npz", r"'object': harmonics file '/no/such/c.npz' does not"),
    ("object: cone_sphere", r"'object' is 'cone_sphere', which has no analytic surface to plan"),
    ("object: 0.05", r"scenario field 'object' must be a string, got a number 0.05"),
    ("object: ''", r"scenario field 'object' is required: sphere:R, ellipsoid:A,B,C"),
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
    ("planner: {time_limit: 0}", r"'planner.time_limit' must be a positive number of sec"),
    ("planner: {time_limit: 5, time_limit_s: 5}",
     r"'planner.time_limit' is given twice, as 'planner.time_limit' and under its deprecated "
     r"name 'planner.time_limit_s'"),
    ("planner: {max_moves: 0}", r"'planner.max_moves' must be an integer >= 1, got 0"),
    ("planner: {seed: -1}", r"'planner.seed' must be an integer >= 0"),
    ("planner: {method: direct, objective: quickest}",
     r"'planner.objective' must be one of \['shortest', 'feasible'\], got 'quickest'"),
    ("planner: {objective: shortest}",
     r"'planner.objective' is 'shortest' but 'planner.method' is 'local_local': only methods "
     r"'direct' and 'transcription' shorten their plans"),
    ("planner: {method: direct, optimisation_time_limit: -1}",
     r"'planner.optimisation_time_limit' must be a number of seconds >= 0, got -1"),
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
    with pytest.raises(ScenarioError,
                       match="scenario file '/nonexistent/scenario.yaml' does not exist$"):
        load_scenario("/nonexistent/scenario.yaml")
    with pytest.raises(ScenarioError, match="scenario text is not valid YAML"):
        load_scenario(text="goal: [")
    with pytest.raises(ScenarioError, match="must be a YAML mapping"):
        load_scenario(text="- object")
    with pytest.raises(ScenarioError, match="needs a scenario file path, a scenario text"):
        load_scenario()
    with pytest.raises(ScenarioError, match="'goal' is required"):
        load_scenario(text="object: sphere:0.05")
    with pytest.raises(ScenarioError, match="scenario name 'Large' needs a scenario file"):
        load_scenario(text="object: sphere:0.05", scenario_name="Large")


def test_make_surface(tmp_path):
    s = load_scenario(text=EXAMPLE)
    surface = s.make_surface()
    assert isinstance(surface, Ellipsoid)
    np.testing.assert_array_equal(surface.semi_axes, [0.15, 0.15, 0.10])
    sphere = load_scenario(text="object: sphere:0.05\ngoal: {}").make_surface()
    assert isinstance(sphere, Sphere) and sphere.r == 0.05
    r = 0.05
    harm = load_scenario(text=f"object: harmonics:{sphere_coefficient(r)!r}\ngoal: {{}}")
    harm = harm.make_surface()
    assert isinstance(harm, SphericalHarmonicSurface)
    assert harm.radius(0.3, 0.2) == pytest.approx(r, rel=1e-12)
    bad = load_scenario(text="object: harmonics:-1\ngoal: {}")
    with pytest.raises(ScenarioError, match=r"scenario field 'object' is not a valid surface: "
                                            r"harmonics: spherical-harmonic radius is not "
                                            r"positive everywhere: rho = -0.2821 m"):
        bad.make_surface()
    # Objects without an analytic surface are refused for planning, with what to use instead.
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.icosphere(2, radius=0.05).export(tmp_path / "ball.obj")
    for text in ("cone_sphere:0.02,0.015,30", f"mesh:{tmp_path / 'ball.obj'}"):
        with pytest.raises(ScenarioError, match=r"which has no analytic surface to plan on; the "
                                                r"planner takes sphere:R, ellipsoid:A,B,C"):
            load_scenario(text=f"object: {text}\ngoal: {{}}")
    unchecked = PlanningScenario(object="cone_sphere", goal=PoseSpec())  # not through the loader
    with pytest.raises(ScenarioError, match="'cone_sphere', which has no analytic surface"):
        unchecked.make_surface()


def test_inline_harmonics_equal_the_npz_ones(tmp_path):
    coefficients = np.zeros(9)
    coefficients[0] = sphere_coefficient(0.1)
    coefficients[2] = 0.01 + 1e-17 * math.pi  # every digit must survive the text
    coefficients[6] = -0.008 / 3
    np.savez(tmp_path / "egg.npz", coefficients=coefficients)
    inline = "harmonics:" + ",".join(repr(float(c)) for c in coefficients)
    from_file = load_scenario(text=f"object: harmonics:{tmp_path / 'egg.npz'}\ngoal: {{}}")
    from_text = load_scenario(text=f"object: {inline}\ngoal: {{}}")
    a, b = from_file.make_surface(), from_text.make_surface()
    np.testing.assert_array_equal(a.coefficients, coefficients)
    np.testing.assert_array_equal(b.coefficients, coefficients)
    assert a.radius(0.3, -0.4) == b.radius(0.3, -0.4)
    # The same in a station scenario.
    station = load_station_scenario(text=f"object: {inline}")
    np.testing.assert_array_equal(object_surface(station.object).coefficients, coefficients)


def test_make_obstacles():
    s = load_scenario(
        text=EXAMPLE.replace("boxes: []", "boxes: [{center: [0.5, 0, 0.05], size: [.1, .2, .1]}]")
    )
    obstacles = s.make_obstacles()
    assert isinstance(obstacles, Obstacles) and obstacles.exact
    assert (obstacles.corridor.width, obstacles.corridor.height) == (0.55, 0.25)
    np.testing.assert_array_equal(obstacles.boxes[0].size, [0.1, 0.2, 0.1])
    assert obstacles.workspace.radius == 0.5


def test_the_planner_takes_the_scenario_budget_as_it_is():
    spec = load_scenario(text=EXAMPLE).planner
    assert type(spec) is PlannerSpec
    settings = PlannerSettings(time_limit=3.0, max_moves=50)
    assert isinstance(settings, PlannerSpec) and settings.seed == 0
    assert settings.waypoint_step_m == 0.35  # the tuning knobs on top of the budget


# -- deprecated planning forms ------------------------------------------------------------------
MAPPING_OBJECTS = [
    ("{ellipsoid: [0.15, 0.15, 0.10]}", "ellipsoid:0.15,0.15,0.1"),
    ("{sphere: 0.05}", "sphere:0.05"),
    ("{sphere: 5e-2}", "sphere:0.05"),
    (f"{{harmonics: {{coefficients: [{sphere_coefficient(0.05)!r}]}}}}",
     f"harmonics:{sphere_coefficient(0.05)!r}"),
]


@pytest.mark.parametrize("mapping, spec", MAPPING_OBJECTS, ids=[m[1] for m in MAPPING_OBJECTS])
def test_mapping_objects_load_with_a_deprecation_saying_what_to_write(mapping, spec):
    with pytest.warns(DeprecationWarning, match=re.escape(
            f"scenario field 'object' as a mapping is deprecated: write the object spec, "
            f"'object: {spec}' (in scenario text)")):
        old = load_scenario(text=f"object: {mapping}\ngoal: {{}}")
    assert old.object == spec
    assert old == load_scenario(text=f"object: {spec}\ngoal: {{}}")


def test_an_object_of_a_later_layer_replaces_the_earlier_one_in_either_form():
    with pytest.warns(DeprecationWarning, match="'object: sphere:0.05'"):
        s = load_scenario(text=[EXAMPLE, "object: {sphere: 0.05}"])
    assert s.object == "sphere:0.05"
    with pytest.warns(DeprecationWarning):
        s = load_scenario(text=[OLD_CORRIDOR, "object: sphere:0.05"])
    assert s.object == "sphere:0.05" and isinstance(s.make_surface(), Sphere)


def test_the_old_corridor_file_loads_with_deprecations_naming_the_new_forms(tmp_path):
    path = tmp_path / "paper_corridor.yaml"
    path.write_text(OLD_CORRIDOR)
    with pytest.warns(DeprecationWarning) as caught:
        old = load_scenario(path)
    messages = [str(w.message) for w in caught]
    assert any("'object: ellipsoid:0.15,0.15,0.1'" in m for m in messages)
    assert any("scenario key 'planner.time_limit_s' is deprecated: write 'planner.time_limit'"
               in m for m in messages)
    assert all(f"(in scenario file '{path}')" in m for m in messages)
    assert old.planner.time_limit == 30.0
    assert old.make_surface().semi_axes.tolist() == [0.15, 0.15, 0.10]
    new = load_named_scenario("paper_corridor")
    assert dataclasses.replace(old, object=new.object) == new


def test_the_old_attribute_name_of_the_time_limit_warns():
    spec = PlannerSpec(time_limit=4.0)
    with pytest.warns(DeprecationWarning, match="PlannerSpec.time_limit_s is deprecated: use "
                                                "time_limit"):
        assert spec.time_limit_s == 4.0
    with pytest.warns(DeprecationWarning):
        spec.time_limit_s = 5.0
    assert spec.time_limit == 5.0


# -- station scenarios --------------------------------------------------------------------------
def dumped(value):
    """A comparable form of a scenario or any part of it (Drake's config structs have no ==)."""
    return yaml_dump_typed(value) if hasattr(value, "__fields__") or dataclasses.is_dataclass(
        value) else value


def test_station_defaults_entry_is_the_schema_defaults():
    defaults = load_station_scenario(STATION_TESTS, name="Defaults")
    assert dumped(defaults) == dumped(StationScenario())
    # Without a file, the layers merge over StationScenario().
    assert dumped(load_station_scenario(text="")) == dumped(StationScenario())


def _optional_inner(schema):
    if typing.get_origin(schema) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(schema) if a is not type(None)]
        return args[0] if len(args) == 1 else schema
    return schema


def fields_not_set(every, default, schema, path=""):
    """Dotted names of the fields of ``schema`` where ``every`` equals ``default``: recursively
    into dataclasses (a None or empty list in ``default`` compared with the inner type's
    defaults); a Drake config struct (``__fields__``) must differ in at least three fields."""
    missing = []
    hints = typing.get_type_hints(schema)
    for f in dataclasses.fields(schema):
        name = f"{path}{f.name}"
        a, b = getattr(every, f.name), getattr(default, f.name)
        kind = _optional_inner(hints[f.name])
        item = typing.get_args(kind)[0] if typing.get_origin(kind) is list else None
        if dataclasses.is_dataclass(kind):
            if a is None:
                missing.append(name)
            else:
                missing += fields_not_set(a, kind() if b is None else b, kind, f"{name}.")
        elif item is not None and dataclasses.is_dataclass(item):
            if not a:
                missing.append(name)
            else:
                missing += fields_not_set(a[0], item(), item, f"{name}[0].")
        elif hasattr(kind, "__fields__"):
            differ = [g.name for g in kind.__fields__
                      if dumped(getattr(a, g.name)) != dumped(getattr(b, g.name))]
            if len(differ) < 3:
                missing.append(f"{name} (only {differ} differ)")
        elif a == b:
            missing.append(name)
    return missing


def test_one_of_everything_sets_every_field_of_the_station_schema():
    """OneOfEverything every field but the conveyor (a run of another kind, mode C, which
    its grasp cannot hold) and execution.turn_free and execution.free_turn (they need the
    direct planner, and OneOfEverything's execution planner is the local-local one, not the
    default; tested in tests/test_execution.py), ModeC every field of the conveyor."""
    defaults = load_station_scenario(STATION_TESTS, name="Defaults")
    every = load_station_scenario(STATION_TESTS, name="OneOfEverything")
    assert fields_not_set(every, defaults, StationScenario) == [
        "execution.turn_free", "execution.free_turn", "conveyor"]
    mode_c = load_station_scenario(STATION_TESTS, name="ModeC")
    assert fields_not_set(mode_c.conveyor, ConveyorSpec(), ConveyorSpec) == []
    # The walk sees a field left at its default.
    every.exploration.seed = defaults.exploration.seed
    every.R_WF_rpy_deg = list(defaults.R_WF_rpy_deg)
    assert fields_not_set(every, defaults, StationScenario) == [
        "R_WF_rpy_deg", "exploration.seed", "execution.turn_free", "execution.free_turn",
        "conveyor"]


def test_one_of_everything_sets_every_field_of_the_planning_schema():
    every = load_scenario(PLANNING_TESTS, scenario_name="OneOfEverything")
    assert fields_not_set(every, PlanningScenario(), PlanningScenario) == []
    surface = every.make_surface()
    obstacles = every.make_obstacles(surface)
    assert obstacles.is_free(every.start_pose(surface)) and obstacles.is_free(every.goal_pose())


@pytest.mark.parametrize("name", ["Defaults", "OneOfEverything", "ModeC"])
def test_the_test_scenarios_simulate_briefly(name):
    from drake_dxgrip.runs import make_simulator
    from drake_dxgrip.station import MakeConveyorStation, MakeDxGripStation

    scenario = load_station_scenario(STATION_TESTS, name=name)
    build = MakeDxGripStation if scenario.conveyor is None else MakeConveyorStation
    diagram = build(scenario)
    simulator = make_simulator(diagram, scenario)
    simulator.AdvanceTo(0.05)
    state = diagram.GetOutputPort("plant.state").Eval(simulator.get_context())
    assert np.all(np.isfinite(state))


def test_the_repository_names_its_station_scenarios():
    names = named_station_scenarios()
    assert "roll_sphere" in names and "explore" in names
    assert "Defaults" not in names and "OneOfEverything" not in names  # they are the tests'
    with pytest.raises(ScenarioError, match=r"no station scenario named 'juggle'; the named "
                                            r"ones are \['hold_sphere'"):
        load_named_station_scenario("juggle")


STATION_MALFORMED = [
    ("object_mas: 0.1",
     r"unknown key 'object_mas' in the scenario \(known keys: plant_config, simulator_config, "
     r"visualization, object, object_mass"),
    ("plant_config: {time_stpe: 0.001}",
     r"unknown key 'time_stpe' in 'plant_config' \(known keys: time_step, "
     r"use_sampled_output_ports"),
    ("plant_config: {time_step: fast}",
     r"scenario field 'plant_config.time_step' must be a number, got a string 'fast'"),
    ("simulator_config: [1]", r"scenario field 'simulator_config' must be a mapping"),
    ("visualization: {publish_contacts: 3}",
     r"'visualization.publish_contacts' must be true or false, got a number 3"),
    ("visualization: {default_illustration_color: {rgba: [1, x, 0, 1]}}",
     r"'visualization.default_illustration_color.rgba\[1\]' must be a number, got a string"),
    ("grasp: {grasp_force: [1]}", r"'grasp.grasp_force' must be a number, got a list \[1\]"),
    ("grasp: {grasp_force: 0.1}", r"scenario field 'grasp': bad grasp-force parameters: "
                                  r"grasp_force = 0.1"),
    ("task: {times: 0.5}", r"'task.times' must be a list, got a number 0.5"),
    ("task: {times: [0.1, 0.2], offset: [0.0]}",
     r"'task.offset' has 1 knots but 'task.times' has 2"),
    ("exploration: {degree: 4.5}", r"'exploration.degree' must be an integer, got a number 4.5"),
    ("exploration: {regularization: 0.001}",
     r"'exploration.regularization' must be a string, got a number 0.001"),
    ("duration: 0", r"scenario field 'duration' must be a positive number of seconds, got 0.0"),
    ("R_WF_rpy_deg: [0, 0]", r"'R_WF_rpy_deg' needs 3 finite angles \[roll, pitch, yaw\] in "
                             r"degrees, got \[0.0, 0.0\]"),
    ("object: cube:0.02", r"scenario field 'object': unknown object kind 'cube'"),
    ("object: sphere:25", r"scenario field 'object': sphere radius = 25 m is larger than 1.0 m"),
    ("duration: 1\nduration_s: 1",
     r"'duration' is given twice, as 'duration' and under its deprecated name 'duration_s'"),
]


@pytest.mark.parametrize("text, message", STATION_MALFORMED, ids=[m[0] for m in STATION_MALFORMED])
def test_malformed_station_scenarios_name_the_field(text, message):
    with pytest.raises(ScenarioError, match=message):
        load_station_scenario(text=text)


def test_station_errors_name_the_layer(tmp_path):
    with pytest.raises(ScenarioError, match=r"'object_mas'.*\(in --scenario-text\)"):
        load_station_scenario(text=[("--object", "object: sphere:0.02"),
                                    ("--scenario-text", "object_mas: 1")])
    with pytest.raises(ScenarioError, match=r"scenario file '.*scenarios.yaml' has no scenario "
                                            r"named 'Nope' \(top-level keys: Defaults, "
                                            r"ModeC, OneOfEverything\)"):
        load_station_scenario(STATION_TESTS, name="Nope")
    path = tmp_path / "s.yaml"
    path.write_text("A:\n  grasp: {grasp_forse: 1}\n")
    with pytest.raises(ScenarioError, match=r"unknown key 'grasp_forse' in 'grasp'.*\(in "
                                            r"scenario 'A' of scenario file '.*s.yaml'\)"):
        load_station_scenario(path, name="A")


@pytest.mark.parametrize("old, new, value", [
    ("duration_s", "duration", 1.5),
    ("object_rpy_deg", "R_FO_rpy_deg", [10.0, 20.0, 30.0]),
    ("flange_rpy_deg", "R_WF_rpy_deg", [0.0, 0.0, 0.0]),
])
def test_old_station_keys_load_with_a_deprecation_naming_the_new_key(old, new, value):
    with pytest.warns(DeprecationWarning, match=re.escape(
            f"scenario key '{old}' is deprecated: write '{new}' (same value and units) "
            f"(in scenario text)")):
        s = load_station_scenario(text=f"{old}: {value}")
    assert getattr(s, new) == value
    assert dumped(s) == dumped(load_station_scenario(text=f"{new}: {value}"))
    with pytest.warns(DeprecationWarning, match=f"StationScenario.{old} is deprecated: use "
                                                f"{new}"):
        assert getattr(s, old) == value


def test_the_named_scenarios_use_the_new_keys_only(recwarn):
    for name in named_station_scenarios():
        load_named_station_scenario(name)
    load_named_scenario("paper_corridor")
    assert not [w for w in recwarn if issubclass(w.category, DeprecationWarning)]


def test_drake_variants_are_checked_by_drake_and_name_the_field():
    @dataclasses.dataclass
    class WithPose:
        X_WF: Transform = dataclasses.field(default_factory=Transform)

    pose = load_typed(WithPose, texts="X_WF: {rotation: !Rpy {deg: [0, 0, 90]}}")
    np.testing.assert_allclose(pose.X_WF.GetDeterministicValue().rotation().matrix(),
                               RotationMatrix(RollPitchYaw(0, 0, math.pi / 2)).matrix())
    with pytest.raises(ScenarioError, match=r"scenario field 'X_WF.rotation': The fields "
                                            r"\['degs'\] were unknown"):
        load_typed(WithPose, texts="X_WF: {rotation: !Rpy {degs: [0, 0, 90]}}")


# -- resting poses ------------------------------------------------------------------------------
def test_pose_spec_rests_the_surface_with_the_rolling_resting_pose():
    surface = Ellipsoid(0.15, 0.12, 0.10)
    pose = PoseSpec([0.7, -0.2], [35, -50, 10])
    expected = resting_pose(surface, [0.7, -0.2],
                            RotationMatrix(RollPitchYaw(np.radians([35, -50, 10]))))
    np.testing.assert_array_equal(pose.pose(surface).GetAsMatrix4(), expected.GetAsMatrix4())


def _lowest_point_P(surface, X):
    """The lowest point of ``surface`` at pose X, in P, from the exact support function."""
    R, p = X.rotation().matrix(), X.translation()
    return p + R @ surface.support_point(R.T @ np.array([0.0, 0.0, -1.0]))


RPYS = [(0, 0, 0), (0, 20, 90), (35, -50, 10), (90, 0, 0), (-120, 75, 200)]


@pytest.mark.parametrize("rpy", RPYS)
def test_ellipsoid_poses_rest_on_the_floor_at_the_contact(rpy):
    surface = Ellipsoid(0.15, 0.12, 0.10)
    contact = [0.7, -0.2]
    X = PoseSpec(contact, list(rpy)).pose(surface)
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
    X = PoseSpec(contact, list(rpy)).pose(surface)
    R, p = X.rotation().matrix(), X.translation()
    p_OC = R.T @ (np.array([*contact, 0.0]) - p)  # the contact point in O
    normal_P = R @ surface.geometry_at(p_OC).normal
    np.testing.assert_allclose(normal_P, [0.0, 0.0, -1.0], atol=1e-7)
    assert np.linalg.norm(surface.point_in_direction(p_OC) - p_OC) < 1e-9  # on the surface
    verts = surface.to_trimesh(5).vertices @ R.T + p
    assert verts[:, 2].min() > -1e-9
