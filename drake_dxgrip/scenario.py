"""The DxGrip-II station scenario: typed dataclasses that nest Drake's own config structs,
loaded from YAML (a file or one named entry of it, then texts merged over it) by
:func:`drake_dxgrip.yaml_loading.load_typed`, the loader of every scenario kind, and checked
field by field; every problem is a :class:`~drake_dxgrip.errors.ScenarioError` naming the
field.  The comment on each dataclass field is its YAML documentation; the YAML rules (units,
pose keys, the object language, merging) are in :mod:`drake_dxgrip.yaml_loading`.  The named
scenarios are in ``models/scenarios/station.yaml`` (``dxgrip simulate --scenario NAME``).

Where the jaws start (:func:`grasp_start`): at ``grasp.initial_separation``, or, left null,
at the object's extent along the pad normal at its start orientation plus
``grasp.start_clearance``; the object starts with equal gaps to both pads.  An object that
does not fit between the jaws, or would start inside a pad, is a ScenarioError when the
station is built (loading checks the fields, not the physics: a scenario file may name an
object the jaws cannot take); :func:`check_grasp_can_form` adds the checks of a run that
promises a grasp (the jaws can reach the object in time and close on it).

Deprecated keys, still read with a :class:`DeprecationWarning` naming the new one:
``duration_s`` (now ``duration``), ``object_rpy_deg`` (``R_FO_rpy_deg``) and
``flange_rpy_deg`` (``R_WF_rpy_deg``).
"""

# No ``from __future__ import annotations``: yaml_load_typed reads field types at run time.

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RollPitchYaw
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig
from pydrake.visualization import VisualizationConfig

from drake_dxgrip.conveyor import parse_part_spec
from drake_dxgrip.errors import DxGripError, ObjectModelError, ScenarioError
from drake_dxgrip.gripper import dxgrip_geometry
from drake_dxgrip.objects import object_mesh, object_surface, parse_object_spec
from drake_dxgrip.planners.scenario import PlannerSpec, validate_planner_spec
from drake_dxgrip.reconstruction import check_regularization, check_weighting
from drake_dxgrip.resources import models_path
from drake_dxgrip.systems.controllers import GraspForceParams
from drake_dxgrip.yaml_loading import load_typed, named_entries, renamed_attribute

#: Deprecated keys of the station scenario and their new names.
RENAMED_KEYS = {
    "duration_s": "duration",
    "object_rpy_deg": "R_FO_rpy_deg",
    "flange_rpy_deg": "R_WF_rpy_deg",
}


def _default_plant_config():
    # 3 ms steps: the speed/accuracy trade-off against 1 ms is benchmarks/bench_station.py's
    # table (README, "Simulating DxGrip-II in Drake").
    return MultibodyPlantConfig(
        time_step=3e-3,
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
        # Contact results and reaction forces are read from the current state (sensors,
        # tests), not from the previous step's samples.
        use_sampled_output_ports=False,
    )


@dataclass
class TaskSpec:
    """Knots of the jaw offset and pad angles, first-order hold between them (SI units)."""

    # Knot times, seconds (increasing).  Empty: offset 0 and pads still throughout.
    times: list[float] = field(default_factory=list)
    # Upper pad centre minus lower pad centre along the flange's x axis at each knot, metres.
    offset: list[float] = field(default_factory=list)
    # Upper and lower pad angles at each knot, radians, both about the flange's z axis (the
    # lower pad's outward normal): equal values turn the pads the same way.
    upper_pad: list[float] = field(default_factory=list)
    lower_pad: list[float] = field(default_factory=list)


@dataclass
class ForceTorqueSpec:
    """The force/torque sensors' imperfections."""

    # Noise standard deviations: force (N) and torque (N m) components.
    noise_std_force: float = 0.0
    noise_std_torque: float = 0.0
    # Bias added on top of the tare, [m; f] (N m, N).
    bias: list[float] = field(default_factory=lambda: [0.0] * 6)
    # Seed of the noise (each sensor adds its index).
    seed: int = 0


@dataclass
class ExplorationSpec:
    """Exploration and reconstruction settings (``dxgrip explore``; ignored by the station)."""

    # Contacts from "contact_results" (exact hydroelastic contact surfaces) or "tactile"
    # (intrinsic tactile sensing from the force/torque sensors).
    contacts: str = "contact_results"
    # Harmonic degree L of the fit, its regularisation ("gcv" or a number lambda >= 0 as a
    # string) and smoothness order p of D = diag((l (l + 1))^p).
    degree: int = 9
    regularization: str = "gcv"
    smoothness_order: int = 1
    # "samples" (every sample counted once, the paper's eq. 9) or "directions" (every sampled
    # coverage cell once, through its mean point): see drake_dxgrip.reconstruction.
    weighting: str = "samples"
    # The figure-eight gait (drake_dxgrip.systems.exploration_gait): contact speed on
    # the pad (m/s), largest excursion from a pad's centre (m), figure-eights per sweep.
    speed: float = 0.05
    sweep_radius: float = 0.015
    loops_per_sweep: int = 12
    # The pads' largest rate (rad/s) and change of rate (rad/s^2).
    turn_rate: float = 8.0
    turn_acceleration: float = 200.0
    # Seed of the gait's random orientations.
    seed: int = 0
    # When the gait starts and the pose estimate and sampling begin (the grasp has settled), s.
    start_time: float = 0.7
    # The reconstructor samples the surface (the contacts' deepest points and near-deepest
    # vertices, the fit, the coverage) at every this many of its updates (an integer >= 1);
    # in between it only propagates the pose estimate, its contact points the contact
    # surfaces' centroids moved by the depth measured at the last sampling.
    sample_steps: int = 1
    # Plant steps per reconstructor update (an integer >= 1): the pose estimate is propagated
    # over each update's interval with the pads' average motion over it (exact for any number
    # of discrete plant steps, to second order: drake_dxgrip.systems.shape_reconstructor), and
    # sample_steps counts these updates.  The explore scenarios update every 4 steps and
    # sample every 2 updates (every update from tactile sensing, whose samples are cheap and
    # noisy): README, "Exploring an object".
    update_steps: int = 1
    # The reconstructor's centre correction, a gain in [0, 1] (0: off): at every sampling
    # where the fit of the samples so far is sure of the radius at both contacts, the pose
    # estimate's origin is moved along the line between them by this times half the
    # difference of their radial errors against it (its drift along that line moves one
    # contact's samples in and the other's out: ShapeReconstructor).
    centre_correction: float = 0.0
    # "figure_eight" (the gait above) or "planned": every roll chosen from the pose
    # estimate and the fit's posterior so far (drake_dxgrip.planned_exploration), within
    # planned_reach (m) of the lower pad's centre, with planned_hold (s) at rest after each,
    # until the time is up or no direction's posterior standard deviation of the radius
    # exceeds its median over the sampled directions by planned_std_threshold (m; 0: never).
    # "directed": the figure-eight gait with every figure-eight's orientation chosen from the
    # pose estimate and the posterior so far (drake_dxgrip.systems.sweep_planner.SweepPlanner).
    gait: str = "figure_eight"
    planned_reach: float = 0.012
    planned_hold: float = 0.05
    planned_std_threshold: float = 0.0


#: The exploration gaits (``exploration.gait``).
EXPLORATION_GAITS = ("figure_eight", "planned", "directed")

#: The sources of the measured pose ``execution.closed_loop.mode`` takes ("off": open loop).
CLOSED_LOOP_MODES = ("off", "mocap", "estimate")


def _execution_planner() -> PlannerSpec:
    # The default planner of plans and corrections: the direct one, its shortening stage
    # stopped after 40 steps (about 10 s here), so that a scenario plans the same on every
    # machine; the time limit is only a backstop.
    return PlannerSpec(method="direct", time_limit=120.0, optimisation_time_limit=60.0,
                       optimisation_steps=40)


@dataclass
class ClosedLoopSpec:
    """Closing the loop of ``dxgrip execute`` on the measured pose (drake_dxgrip.execution):
    after each plan's motion the object's pose relative to the lower pad is measured and, while
    it is farther from the goal than ``position_tolerance`` / ``angle_tolerance_deg``, a
    correction is planned from it to the goal and executed, at most ``max_replans`` times."""

    # "off" (open loop); "mocap": the plant's true pose of the object in G plus seeded
    # Gaussian noise (a motion-capture system), the noise's rms magnitude position_noise (m)
    # and angle_noise_deg (degrees; each axis carries a third of the variance); "estimate":
    # the ShapeReconstructor's pose estimate (drake_dxgrip.systems.shape_reconstructor), from
    # the contacts and the pads' motion, started at the settled pose and integrated through the
    # whole execution, its contacts from `contacts` ("tactile": the pads' intrinsic tactile
    # sensing; "exact": the plant's contact results).
    mode: str = "off"
    position_noise: float = 0.0002
    angle_noise_deg: float = 0.2
    contacts: str = "tactile"
    seed: int = 0
    # Replan while the measured pose is farther than these from the goal (m, degrees).  The
    # planned corrections aim at a quarter of them.  The contact's is 0.8 mm, not 0.5: a
    # correction of the contact alone takes centimetres of loops (three measured in
    # bench_execute.py left 1.2-2.9 deg of new error), more than a contact error under 1 mm is
    # worth.
    position_tolerance: float = 0.0008
    angle_tolerance_deg: float = 0.5
    max_replans: int = 6
    # Plan the corrections with the turn about the pad normal left free (the lower pad's final
    # turn takes it; execution.free_turn), where the goal contact is at the pad's centre.
    free_turn: bool = True
    # The planner of the corrections (drake_dxgrip.planners.scenario.PlannerSpec), the
    # direct one by default whatever execution.planner is: on execute_sphere, corrections by
    # the transcription planner rolled 22-32 mm each (its loops must end on the goal contact
    # exactly) and left it 1.2 deg off after six, where the direct planner's corrections,
    # handed to one straight roll when it suffices, end within the tolerance.
    planner: PlannerSpec = field(default_factory=_execution_planner)


@dataclass
class ExecutionSpec:
    """A rolling manoeuvre planned on the gripper and executed by it (``dxgrip execute``;
    ignored by the station).  Frames: G, fixed to the flange at the centre of the lower pad's
    surface, z the pad's outward normal, x the offset direction; L, the lower pad's surface
    frame, G turned by the lower pad's angle (drake_dxgrip.execution)."""

    # The goal orientation R_GO (Drake RollPitchYaw, degrees) and the goal contact point on
    # the lower pad, in G (m).
    goal_rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    goal_contact: list[float] = field(default_factory=lambda: [0.0, 0.0])
    # Tolerances of the plan (m, degrees).
    position_tolerance: float = 0.001
    angle_tolerance_deg: float = 1.0
    # Where the contacts may go: within this radius of each pad's centre (m; the pads'
    # covers are 22 mm in radius).
    lower_pad_radius: float = 0.018
    upper_pad_radius: float = 0.018
    # The jaw offset held while the grasp closes and settles (m; not 0, where the lower pad's
    # angle is undetermined), and how long it settles before the start pose is measured (s).
    initial_offset: float = 0.010
    settle_time: float = 0.8
    # The largest contact speed on the lower pad (m/s), and how long the motion settles at
    # the end before the final pose is measured (s).
    max_contact_speed: float = 0.05
    hold_time: float = 0.5
    # The surface the plan rolls: "penetrated" (the object's surface moved inward by the depth
    # the pads' covers are squeezed, measured at the start: the compliant contact rolls the
    # object on a smaller radius, about 30 deg of error per metre of rolling otherwise) or
    # "nominal" (the object's own surface; sphere and ellipsoid only for "penetrated").
    rolling_surface: str = "penetrated"
    # Plan within the set the mapping can follow without turning the upper pad relative to
    # the object (drake_dxgrip.pad_mapping.turn_free_constraints, spheres and ellipsoids: the
    # upper contact within its pad and the offset within reach, constraints on every state
    # of the plan; near the lower pad's axis the mapping still turns).  Measured on execute
    # and execute_sphere: the upper pad's turn relative to the object falls from 13.9 / 34.1
    # to 2.8 / 3.7 rad, but the plans are longer (0.94 m against 0.78 / 0.71 m) and end no
    # closer (13.7 / 22.7 deg against 8.8 / 20.4 deg), so it is off by default.  With the
    # transcription planner (spheres: the constraints are then disks of the contact, in its
    # program; SNOPT's default optimality tolerance) execute_sphere's plan was 0.95 m, found in
    # 160 s (no start was feasible with 60 steps, so it took 120), its motion 29.7 s with
    # 3.4 rad of turns, 13.7 deg off; without turn_free 0.57 m in 19 s, 21.9 s of motion,
    # 31.7 rad, 18.6 deg (one run each).
    turn_free: bool = False
    # Let the planner end the rolling at any turn about the pad normal (the final turn of the
    # lower pad takes whatever is left; planners.direct, free_goal_yaw), for goals at the pad's
    # centre only (elsewhere the goal contact would turn with the pad).  Measured
    # (bench_execute.py, two side by side): the plans are shorter (execute 0.78 -> 0.75 m,
    # execute_sphere 0.70 -> 0.67 m, a 60 deg turn 9.1 -> 6.3 cm) but not closer: the nine
    # goals' median 6.5 deg either way, the worst 25.5 -> 14.1 deg, the named scenarios'
    # contacts 1.7 / 3.9 -> 4.4 / 6.1 mm off, the -60 deg turn 3.3 -> 6.0 deg (its upper pad
    # turns 3.1 rad relative to the object instead of 1.0).  So it is off by default.
    free_turn: bool = False
    # A model error, to measure what it costs: the planner and the mapping assume the object
    # scaled by this about its origin (1 / 1.05: the object simulated is 5 % larger than the
    # one planned on).  Together with pad_contact (the simulated pads' friction and modulus,
    # which the planner does not see).
    planned_object_scale: float = 1.0
    # The planner (drake_dxgrip.planners.scenario.PlannerSpec: method "direct" plans in a
    # pad-sized workspace).  The shortening stage stops after 40 steps (about 10 s here), so
    # that a scenario plans the same on every machine; the time limit is only a backstop.
    planner: PlannerSpec = field(default_factory=lambda: _execution_planner())
    closed_loop: ClosedLoopSpec = field(default_factory=ClosedLoopSpec)


@dataclass
class PadContactSpec:
    """The pads' contact parameters relative to the model file's (``models/dxgrip2.sdf``: both
    covers' hydroelastic modulus 1 MPa and resolution hint 8 mm; friction static / dynamic
    0.9 / 0.8 on the upper pad, 1.1 / 1.0 on the lower), to study what they change or to
    simulate a gripper unlike its model: only the simulated pads change; the planner, the
    mapping and the shape reconstructor keep assuming the model's values.  1 and null: the
    model's own."""

    # Multiplies both covers' hydroelastic modulus (> 0).
    modulus_scale: float = 1.0
    # Multiplies both covers' static and dynamic friction coefficients (> 0).
    friction_scale: float = 1.0
    # Both covers' mesh resolution hint (m); null: the model's.
    resolution_hint: float | None = None


@dataclass
class ConveyorSpec:
    """Paper mode C (``dxgrip simulate`` of a scenario that has one): no grasp.  The gripper
    points down at a flat part lying on a conveyor belt (``models/conveyor.sdf``), the belt's
    lift presses the part up against both pads' rims, and the task's pad knots move it in the
    plane (drake_dxgrip.rim_rolling: equal pad turns translate it, opposite ones turn it).
    The flange must point down (x_F = -z_W, e.g. R_WF_rpy_deg [0, 90, yaw]) and the task's
    offset stay 0 (an offset lifts one rim off the part)."""

    # The part: box:LX,LY,LZ or disc:R,H (metres), lying flat on the belt.
    part: str = "box:0.040,0.030,0.005"
    # Its mass (kg).
    part_mass: float = 0.02
    # Where it starts: its centre's position in the contact frame M (m; M of
    # drake_dxgrip.rim_rolling: origin under the pads, halfway between their contact lines, x
    # along the pads' axis, y the direction the rims move it) and its yaw from M (degrees).
    p_MP: list[float] = field(default_factory=lambda: [0.0, 0.0])
    yaw_deg: float = 0.0
    # Distance between the pads' faces (m), held by the jaws (no grasp-force regulation).
    separation: float = 0.026
    # The lift's force on the part beyond the weights (N, shared by the two rims), ramped up
    # from 0 over press_time (s); start the task's motion after that.
    press_force: float = 4.0
    press_time: float = 0.4
    # The belt's speed along the world's y axis from press_time on (m/s; 0: a table).
    belt_speed: float = 0.0


@dataclass
class StationScenario:
    """A DxGrip-II simulation: Drake's configs under their own names, then the station's."""

    # The MultibodyPlant (discrete SAP: the linkages are closed by coupler constraints).
    plant_config: MultibodyPlantConfig = field(default_factory=_default_plant_config)
    # The Simulator (integration, target real-time rate, publishing).
    simulator_config: SimulatorConfig = field(default_factory=SimulatorConfig)
    # Meshcat visualization (used when a Meshcat is given).
    visualization: VisualizationConfig = field(default_factory=VisualizationConfig)
    # The object (metres): sphere:R, ellipsoid:A,B,C, cone_sphere[:R,H,ALPHA_DEG],
    # harmonics:C0,C1,... (coefficients inline), harmonics:PATH.npz or mesh:PATH.
    object: str = "sphere:0.025"
    # Object mass, kg.
    object_mass: float = 0.1
    # Edge length of the object's hydroelastic mesh (Drake's mesh_resolution_hint), metres;
    # coarser is faster (contact cost grows with the contact surface's faces; the trade-off is
    # benchmarks/bench_station.py's table).  None: a sixth of the object's bounding radius.
    object_resolution_hint: float | None = 0.006
    # The object's hydroelastic model: "rigid" (the default: only the rubber pads deform, as
    # with a plastic or metal part, and contact against a rigid surface mesh is cheaper) or
    # "compliant" (10 MPa).
    object_compliance: str = "rigid"
    # The object's orientation R_FO in the flange frame F at the start, as Drake RollPitchYaw
    # [roll, pitch, yaw] in degrees; the object starts between the pads, equally far from
    # both (grasp.initial_separation, grasp.start_clearance).
    R_FO_rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # The flange's orientation R_WF in the world (RollPitchYaw, degrees; the flange sits at the
    # world origin).  [90, 0, 0] turns the jaw normals horizontal, so that friction, not the
    # lower pad, holds the object up.
    R_WF_rpy_deg: list[float] = field(default_factory=lambda: [90.0, 0.0, 0.0])
    # The pads' contact parameters, as scales of the model's.
    pad_contact: PadContactSpec = field(default_factory=PadContactSpec)
    # Grasp-force regulation (where the jaws start, guarded closing, then the grasp force).
    grasp: GraspForceParams = field(default_factory=GraspForceParams)
    # Jaw offset and pad-angle knots.
    task: TaskSpec = field(default_factory=TaskSpec)
    # Force/torque sensor noise and bias.
    ft_sensor: ForceTorqueSpec = field(default_factory=ForceTorqueSpec)
    # Simulated time, seconds.
    duration: float = 2.0
    # Exploration and reconstruction (dxgrip explore).
    exploration: ExplorationSpec = field(default_factory=ExplorationSpec)
    # A manoeuvre planned and executed on the gripper (dxgrip execute).
    execution: ExecutionSpec = field(default_factory=ExecutionSpec)
    # Paper mode C instead of a grasp: the pads' rims on a flat part on a conveyor (null: a
    # grasped object, the station's usual run).
    conveyor: ConveyorSpec | None = None

    # Deprecated attribute names (the loader renames the YAML keys).
    duration_s = renamed_attribute("StationScenario", "duration_s", "duration")
    object_rpy_deg = renamed_attribute("StationScenario", "object_rpy_deg", "R_FO_rpy_deg")
    flange_rpy_deg = renamed_attribute("StationScenario", "flange_rpy_deg", "R_WF_rpy_deg")


def load_station_scenario(filename=None, *, name=None, text=None) -> StationScenario:
    """Load and check a :class:`StationScenario`.

    Parameters
    ----------
    filename : str or Path, optional
        A YAML file; without one the layers merge over ``StationScenario()``.
    name : str, optional
        Read the scenario from this top-level key of the file (a file of named scenarios).
    text : str or sequence of (str or (str, str)), optional
        YAML texts merged over it in order, as Drake's hardware_sim does; an item
        ``(name, text)`` is called ``name`` in messages.

    Returns
    -------
    StationScenario

    Raises
    ------
    ScenarioError
        Unreadable files, invalid YAML, unknown keys, wrong types, impossible values; the
        message names the field.

    Warns
    -----
    DeprecationWarning
        For a deprecated key (see the module docstring), naming the new one.
    """
    if filename is None and name is not None:
        raise ScenarioError(f"scenario name {name!r} needs a scenario file")
    scenario = load_typed(StationScenario, filename=filename, child_name=name, texts=text,
                          renamed_keys=RENAMED_KEYS)
    validate_station_scenario(scenario)
    return scenario


def named_station_scenarios() -> list:
    """Names of the scenarios in ``models/scenarios/station.yaml``."""
    return named_entries(models_path("scenarios", "station.yaml"))


def load_named_station_scenario(name: str, text=None) -> StationScenario:
    """A scenario of ``models/scenarios/station.yaml`` by name, with ``text`` merged over it."""
    names = named_station_scenarios()
    if name not in names:
        raise ScenarioError(f"no station scenario named {name!r}; the named ones are {names}")
    return load_station_scenario(models_path("scenarios", "station.yaml"), name=name, text=text)


def validate_station_scenario(s: StationScenario) -> None:
    """Check every field of ``s``; a :class:`ScenarioError` names the first that is wrong."""
    try:
        parse_object_spec(s.object)
    except ObjectModelError as exc:
        raise ScenarioError(f"scenario field 'object': {exc}") from exc
    if s.object_compliance not in ("compliant", "rigid"):
        raise ScenarioError(f"scenario field 'object_compliance' must be 'compliant' or "
                            f"'rigid', got {s.object_compliance!r}")
    if not s.object_mass > 0:
        raise ScenarioError(f"scenario field 'object_mass' must be positive kg, got "
                            f"{s.object_mass}")
    if not s.duration > 0:
        raise ScenarioError(f"scenario field 'duration' must be a positive number of seconds, "
                            f"got {s.duration}")
    for key in ("R_FO_rpy_deg", "R_WF_rpy_deg"):
        angles = getattr(s, key)
        if len(angles) != 3 or not all(np.isfinite(angles)):
            raise ScenarioError(f"scenario field '{key}' needs 3 finite angles [roll, pitch, "
                                f"yaw] in degrees, got {angles}")
    t = s.task
    n = len(t.times)
    for key in ("offset", "upper_pad", "lower_pad"):
        values = getattr(t, key)
        if values and len(values) != n:
            raise ScenarioError(f"scenario field 'task.{key}' has {len(values)} knots but "
                                f"'task.times' has {n}")
    if n and np.any(np.diff(t.times) <= 0):
        raise ScenarioError(f"scenario field 'task.times' must increase, got {t.times}")
    if len(s.ft_sensor.bias) != 6:
        raise ScenarioError(f"scenario field 'ft_sensor.bias' needs 6 numbers, got "
                            f"{s.ft_sensor.bias}")
    e = s.exploration
    if e.contacts not in ("contact_results", "tactile"):
        raise ScenarioError(f"scenario field 'exploration.contacts' must be 'contact_results' "
                            f"or 'tactile', got {e.contacts!r}")
    try:
        check_regularization(e.regularization)
    except DxGripError as exc:
        raise ScenarioError(f"scenario field 'exploration.regularization': {exc}") from exc
    try:
        check_weighting(e.weighting)
    except DxGripError as exc:
        raise ScenarioError(f"scenario field 'exploration.weighting': {exc}") from exc
    if not (isinstance(e.sample_steps, int) and e.sample_steps >= 1):
        raise ScenarioError(f"scenario field 'exploration.sample_steps' must be an integer "
                            f">= 1 (reconstructor updates per sampling), got "
                            f"{e.sample_steps!r}")
    if not (isinstance(e.update_steps, int) and e.update_steps >= 1):
        raise ScenarioError(f"scenario field 'exploration.update_steps' must be an integer "
                            f">= 1 (plant steps per reconstructor update), got "
                            f"{e.update_steps!r}")
    if not (e.speed > 0 and e.sweep_radius > 0 and e.loops_per_sweep >= 1
            and e.start_time >= 0 and e.degree >= 0 and e.turn_rate > 0
            and e.turn_acceleration > 0):
        raise ScenarioError(f"scenario field 'exploration' needs speed, sweep_radius, "
                            f"turn_rate, turn_acceleration > 0, loops_per_sweep >= 1, "
                            f"start_time >= 0, degree >= 0; got {e}")
    if e.gait not in EXPLORATION_GAITS:
        raise ScenarioError(f"scenario field 'exploration.gait' must be one of "
                            f"{', '.join(EXPLORATION_GAITS)}, got {e.gait!r}")
    pad = dxgrip_geometry().pad_radius
    if not 0.0 <= e.centre_correction <= 1.0:
        raise ScenarioError(f"scenario field 'exploration.centre_correction' must be a gain "
                            f"in [0, 1], got {e.centre_correction}")
    if not (0 < e.planned_reach < pad and e.planned_hold >= 0
            and e.planned_std_threshold >= 0):
        raise ScenarioError(f"scenario field 'exploration' needs 0 < planned_reach < the pad's "
                            f"radius {pad} m, planned_hold >= 0 s and planned_std_threshold "
                            f">= 0 m; got {e.planned_reach}, {e.planned_hold}, "
                            f"{e.planned_std_threshold}")
    x = s.execution
    for key, n in (("goal_rpy_deg", 3), ("goal_contact", 2)):
        value = getattr(x, key)
        if len(value) != n or not all(np.isfinite(value)):
            raise ScenarioError(f"scenario field 'execution.{key}' needs {n} finite numbers, "
                                f"got {value}")
    for key in ("position_tolerance", "angle_tolerance_deg", "lower_pad_radius",
                "upper_pad_radius", "initial_offset", "settle_time", "max_contact_speed",
                "planned_object_scale"):
        value = getattr(x, key)
        if not (np.isfinite(value) and value > 0):
            raise ScenarioError(f"scenario field 'execution.{key}' must be a positive number, "
                                f"got {value}")
    if not x.hold_time >= 0:
        raise ScenarioError(f"scenario field 'execution.hold_time' must be >= 0 s, got "
                            f"{x.hold_time}")
    if x.rolling_surface not in ("penetrated", "nominal"):
        raise ScenarioError(f"scenario field 'execution.rolling_surface' must be 'penetrated' "
                            f"or 'nominal', got {x.rolling_surface!r}")
    validate_planner_spec(x.planner, "execution.planner")
    validate_planner_spec(x.closed_loop.planner, "execution.closed_loop.planner")
    cl = x.closed_loop
    if cl.mode not in CLOSED_LOOP_MODES:
        raise ScenarioError(f"scenario field 'execution.closed_loop.mode' must be one of "
                            f"{', '.join(CLOSED_LOOP_MODES)}, got {cl.mode!r}")
    if cl.contacts not in ("tactile", "exact"):
        raise ScenarioError(f"scenario field 'execution.closed_loop.contacts' must be "
                            f"'tactile' or 'exact', got {cl.contacts!r}")
    for key in ("position_noise", "angle_noise_deg"):
        value = getattr(cl, key)
        if not (np.isfinite(value) and value >= 0):
            raise ScenarioError(f"scenario field 'execution.closed_loop.{key}' must be a "
                                f"number >= 0, got {value}")
    for key in ("position_tolerance", "angle_tolerance_deg"):
        value = getattr(cl, key)
        if not (np.isfinite(value) and value > 0):
            raise ScenarioError(f"scenario field 'execution.closed_loop.{key}' must be a "
                                f"positive number, got {value}")
    if not (isinstance(cl.max_replans, int) and cl.max_replans >= 0):
        raise ScenarioError(f"scenario field 'execution.closed_loop.max_replans' must be a "
                            f"whole number >= 0, got {cl.max_replans!r}")
    for where, planner in (("execution.planner", x.planner),
                           ("execution.closed_loop.planner", x.closed_loop.planner)):
        if x.turn_free and planner.method not in ("direct", "transcription"):
            raise ScenarioError(f"scenario field 'execution.turn_free' needs {where}.method "
                                f"'direct' or 'transcription' (its constraints are on every "
                                f"planned state; the local-local planner's loops cannot take "
                                f"them), got {planner.method!r}")
    radius = float(np.hypot(*x.goal_contact))
    if x.free_turn and x.planner.method not in ("direct", "transcription"):
        raise ScenarioError(f"scenario field 'execution.free_turn' needs execution.planner."
                            f"method 'direct' or 'transcription', got {x.planner.method!r}")
    if x.free_turn and radius > x.position_tolerance:
        raise ScenarioError(
            f"scenario field 'execution.free_turn' needs the goal contact at the pad's centre "
            f"(within execution.position_tolerance, {x.position_tolerance * 1e3:.3g} mm); "
            f"execution.goal_contact {x.goal_contact} m is {radius * 1e3:.3g} mm from it, and "
            "would turn with the lower pad")
    if radius > x.lower_pad_radius:
        raise ScenarioError(f"scenario field 'execution.goal_contact' {x.goal_contact} m is "
                            f"{radius * 1e3:.3g} mm from the lower pad's centre, beyond "
                            f"execution.lower_pad_radius {x.lower_pad_radius * 1e3:.3g} mm")
    try:
        s.grasp.validate()
    except DxGripError as exc:
        raise ScenarioError(f"scenario field 'grasp': {exc}") from exc
    pc = s.pad_contact
    if not (pc.modulus_scale > 0 and pc.friction_scale > 0 and np.isfinite(pc.modulus_scale)
            and np.isfinite(pc.friction_scale)) or \
            (pc.resolution_hint is not None and not (np.isfinite(pc.resolution_hint)
                                                     and pc.resolution_hint > 0)):
        raise ScenarioError(f"scenario field 'pad_contact' needs positive finite modulus_scale "
                            f"and friction_scale and a positive resolution_hint (m) or null; "
                            f"got {pc}")
    if s.conveyor is not None:
        _validate_conveyor(s)


def _validate_conveyor(s: StationScenario) -> None:
    c = s.conveyor
    try:
        parse_part_spec(c.part)
    except ObjectModelError as exc:
        raise ScenarioError(f"scenario field 'conveyor.part': {exc}") from exc
    for key in ("part_mass", "separation", "press_force", "press_time"):
        value = getattr(c, key)
        if not (np.isfinite(value) and value > 0):
            raise ScenarioError(f"scenario field 'conveyor.{key}' must be a positive number, "
                                f"got {value}")
    if len(c.p_MP) != 2 or not all(np.isfinite(c.p_MP)) or not np.isfinite(c.yaw_deg) \
            or not np.isfinite(c.belt_speed):
        raise ScenarioError(f"scenario field 'conveyor': p_MP needs 2 finite numbers (m), "
                            f"yaw_deg and belt_speed finite ones; got p_MP {c.p_MP}, yaw_deg "
                            f"{c.yaw_deg}, belt_speed {c.belt_speed}")
    x_F_W = RollPitchYaw(np.radians(s.R_WF_rpy_deg)).ToRotationMatrix().matrix()[:, 0]
    if x_F_W[2] > -1.0 + 1e-9:
        tilt = math.degrees(math.acos(float(np.clip(-x_F_W[2], -1.0, 1.0))))
        raise ScenarioError(
            f"scenario field 'R_WF_rpy_deg' {s.R_WF_rpy_deg}: with a conveyor (mode C) the "
            f"flange must point down (x_F = -z_W, e.g. [0, 90, 0]); it is {tilt:.3g} deg off")
    if any(abs(v) > 0.0 for v in s.task.offset):
        raise ScenarioError(
            f"scenario field 'task.offset' {s.task.offset}: with a conveyor (mode C) the offset "
            f"must stay 0 (it would lift one pad's rim off the part)")


# --------------------------------------------------------------------------- the grasp's start


@dataclass(frozen=True)
class GraspStart:
    """Where the jaws start and where the object sits between them (metres, frame F).

    The pad normal is the flange's z axis (the upper pad at +z_F).  The object starts with
    its origin ``offset_z`` above the middle between the pads, so that its gaps to the two
    pads are equal (``gap`` each).
    """

    # The object's extent along z_F at R_FO: from O's origin up to its top (above) and down
    # to its bottom (below), and their sum, the width the jaws must close on.
    above: float
    below: float
    # The pads' start separation, and whether it is automatic (width + start_clearance).
    separation: float
    automatic: bool
    # The widest separation the jaws reach: the linkage at the task's start offset, or
    # grasp.max_separation if smaller.
    opening: float

    @property
    def width(self) -> float:
        return self.above + self.below

    @property
    def gap(self) -> float:
        """Gap between the object and each pad at the start (m; negative: inside the pad)."""
        return 0.5 * (self.separation - self.width)

    @property
    def offset_z(self) -> float:
        """Height of O's origin above the middle between the pads (m)."""
        return 0.5 * (self.below - self.above)


@functools.lru_cache(maxsize=32)
def _support_source(spec_text: str, resolution_hint):
    """The analytic surface of the object or, for cone_sphere and mesh, the vertices of the
    mesh the station simulates (every vertex on the boundary)."""
    surface = object_surface(spec_text)
    if surface is not None:
        return surface
    return np.asarray(object_mesh(spec_text, resolution_hint).vertices, float)


def object_extent(spec, R_FO_rpy_deg, resolution_hint=None) -> tuple[float, float]:
    """The object's extent along the pad normal z_F at orientation ``R_FO_rpy_deg``: the
    support distances (m) from O's origin along +z_F and -z_F (its support function at
    ``R_FO^T z_F`` and at its opposite; for ``cone_sphere`` and ``mesh``, the farthest
    vertices of the mesh the station simulates)."""
    source = _support_source(str(parse_object_spec(spec)), resolution_hint)
    R_FO = RollPitchYaw(np.radians(np.asarray(R_FO_rpy_deg, float))).ToRotationMatrix()
    z_O = R_FO.inverse() @ np.array([0.0, 0.0, 1.0])
    if isinstance(source, np.ndarray):
        heights = source @ z_O
        return float(heights.max()), float(-heights.min())
    return float(source.support_function(z_O)), float(source.support_function(-z_O))


def widest_separation(offset: float = 0.0) -> float:
    """The widest pad separation (m) the DxGrip-II linkage reaches with the upper pad
    ``offset`` m ahead of the lower one: one crank at its upper limit and the other as far
    open as the offset lets it (0 if no separation reaches that offset)."""
    g = dxgrip_geometry()
    c = abs(offset) / g.crank_length + math.cos(g.crank_upper)
    if c > 1.0:
        return 0.0
    return g.closed_separation + g.crank_length * (math.sin(g.crank_upper)
                                                    + math.sqrt(1.0 - c * c))


def grasp_start(s: StationScenario) -> GraspStart:
    """Where the jaws of ``s`` start and where its object sits between them.

    Raises
    ------
    ScenarioError
        The object does not fit between the jaws (wider than they open, with the start
        clearance when automatic) or would start inside a pad (wider than an explicit
        ``grasp.initial_separation``); the message names the widths in mm.
    """
    grasp = s.grasp
    above, below = object_extent(s.object, s.R_FO_rpy_deg, s.object_resolution_hint)
    width = above + below
    offset0 = s.task.offset[0] if s.task.offset else 0.0
    linkage = widest_separation(offset0)
    opening = min(linkage, grasp.max_separation)
    limit = (f"the jaws open to at most {opening * 1e3:.1f} mm ("
             + ("grasp.max_separation" if grasp.max_separation < linkage else
                f"the linkage at the start offset {offset0 * 1e3:.1f} mm") + ")")
    where = (f"the object {s.object} is {width * 1e3:.1f} mm wide along the pad normal at "
             f"R_FO_rpy_deg {list(map(float, s.R_FO_rpy_deg))}")
    automatic = grasp.initial_separation is None
    if automatic:
        separation = width + grasp.start_clearance
        if separation > opening:
            clearance = (f" with the {grasp.start_clearance * 1e3:.1f} mm of "
                         f"grasp.start_clearance" if grasp.start_clearance > 0 else "")
            raise ScenarioError(f"{where}; {limit}: it does not fit between the jaws"
                                f"{clearance}")
    else:
        separation = float(grasp.initial_separation)
        if separation > linkage:
            raise ScenarioError(
                f"scenario field 'grasp.initial_separation': {separation * 1e3:.1f} mm is "
                f"beyond the jaws' reach, {linkage * 1e3:.1f} mm at the start offset "
                f"{offset0 * 1e3:.1f} mm")
        if width > separation:
            raise ScenarioError(
                f"{where}, wider than grasp.initial_separation {separation * 1e3:.1f} mm: it "
                f"would start {0.5 * (width - separation) * 1e3:.2f} mm inside each pad; "
                + (f"open the jaws wider or leave initial_separation null (automatic: "
                   f"{(width + grasp.start_clearance) * 1e3:.1f} mm)"
                   if width + grasp.start_clearance <= opening else
                   f"{limit}: it does not fit between the jaws"))
    return GraspStart(above=above, below=below, separation=separation, automatic=automatic,
                      opening=opening)


def check_grasp_can_form(s: StationScenario) -> GraspStart:
    """:func:`grasp_start`, and the checks of a run that promises a grasp: the closing jaws
    can meet the object within ``grasp.establish_time_limit`` and ``grasp.min_separation``
    lets them close on it.  (:func:`~drake_dxgrip.station.MakeDxGripStation` builds stations
    that hold an object without grasping it, as notebook 03's flat part; the runs of
    :mod:`drake_dxgrip.runs` call this first.)

    Raises
    ------
    ScenarioError
        Naming the object's width and the jaw opening in mm.
    """
    start = grasp_start(s)
    grasp = s.grasp
    width = start.width
    if grasp.min_separation >= width:
        raise ScenarioError(
            f"scenario field 'grasp.min_separation': {grasp.min_separation * 1e3:.1f} mm is not "
            f"below the object's width, {width * 1e3:.1f} mm along the pad normal ({s.object} "
            f"at R_FO_rpy_deg {list(map(float, s.R_FO_rpy_deg))}): the jaws cannot close on it")
    closing = (start.separation - width) / grasp.closing_speed
    if closing > grasp.establish_time_limit:
        raise ScenarioError(
            f"the jaws start at {start.separation * 1e3:.1f} mm (grasp.initial_separation), "
            f"{(start.separation - width) * 1e3:.1f} mm wider than the object ({width * 1e3:.1f}"
            f" mm along the pad normal): closing at {grasp.closing_speed} m/s they meet it "
            f"after {closing:.2f} s, later than grasp.establish_time_limit "
            f"{grasp.establish_time_limit} s; start them closer (initial_separation null: "
            f"automatic) or allow more time")
    return start
