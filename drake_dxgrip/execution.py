"""Rolling plans executed by DxGrip-II (paper mode D): ``dxgrip execute``.

:func:`run_execution` runs the whole manoeuvre of a station scenario's ``execution`` section:

1. the station (:func:`~drake_dxgrip.station.MakeDxGripStation`, hydroelastic contact) closes
   on the object at the offset ``execution.initial_offset`` and settles for
   ``execution.settle_time``; the object's pose relative to the lower pad, ``X_LO``, is
   measured in the simulation and projected onto the pad (resting on it);
2. the goal, stated in G (``goal_rpy_deg`` is ``R_GO``, ``goal_contact`` the contact point in G),
   is reached by rolling and by turning the lower pad: a turn about the pad normal costs no
   rolling, so the plan's goal in L is ``R_LO = Rz(-phi) R_GO`` for the final lower pad angle
   ``phi`` that leaves the least rotation to roll (the swing of ``R_LO_start^T R_GO`` about
   z is free); the planner (:func:`~drake_dxgrip.planners.rolling_planner.plan_rolling`,
   method ``direct``) plans in the lower pad's disk of ``lower_pad_radius``;
3. the plan is mapped onto the jaw offset and the pad angles
   (:func:`~drake_dxgrip.pad_mapping.map_plan`, ending with the turn of the lower pad to
   ``phi``) and timed under the joints' limits (:func:`~drake_dxgrip.pad_mapping.time_scale`);
   a plan that needs the upper contact off its pad is refused there, before it runs;
4. a :class:`PadCommandSource` plays the trajectories into the station's external task inputs;
   the run stops when the grasp is lost; after ``hold_time`` the final pose is measured;
5. closed loop (``execution.closed_loop``, the closed-loop issue): after each motion the pose
   is measured (``mocap``: the true pose with seeded noise; ``estimate``: the
   :class:`~drake_dxgrip.systems.shape_reconstructor.ShapeReconstructor`'s estimate from the
   contacts, started at the settled pose) and, while it is off the goal by more than the
   loop's tolerance, a correction is planned from it to the goal (steps 2-3, the turn about
   the pad normal left free for a goal at the pad's centre), mapped from the commands the
   gripper holds (so the commands continue without a jump: every plan starts and ends at
   rest) and played.  A correction may end anywhere within the loop's tolerance of the goal
   contact, so it is first sought as the one straight roll that sets the goal's tilt
   (:func:`~drake_dxgrip.planners.straight.plan_straight_tilt`; the final turn sets the rest
   of the orientation), a fraction of a millimetre; only when that roll ends outside the
   tolerance is it planned, to the goal contact moved by ``CORRECTION_CONTACT_BUDGET`` of the
   tolerance towards where the roll ends (centimetres: setting the contact at a given tilt
   takes loops).  A
   correction that cannot be planned or mapped ends the loop, with why, and the run keeps
   what it executed.

The result (:class:`ExecutionResult`) has the start, goal, planned and achieved ``X_GO`` and
the errors: the angle between achieved and goal ``R_GO``, and the distance between achieved
and goal contact points on the lower pad.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from drake_dxgrip.errors import ExecutionError, PlanningError, ScenarioError
from drake_dxgrip.geometry.rotations import exp_so3
from drake_dxgrip.geometry.surfaces import Sphere
from drake_dxgrip.gripper import dxgrip_geometry, separation_and_offset
from drake_dxgrip.objects import object_surface
from drake_dxgrip.pad_mapping import (
    MAX_OFFSET,
    PadTrajectories,
    centrally_symmetric,
    map_plan,
    time_scale,
    turn_free_constraints,
)
from drake_dxgrip.planners.obstacles import Obstacles
from drake_dxgrip.planners.rolling_planner import plan_rolling
from drake_dxgrip.planners.sampling import nearest_turn_about_z, rotation_angle, tilt_angle
from drake_dxgrip.planners.scenario import ObstaclesSpec, WorkspaceSpec
from drake_dxgrip.planners.straight import plan_straight_tilt
from drake_dxgrip.rolling import resting_pose
from drake_dxgrip.runs import _GraspWatch, _MeshcatSession, advance, make_simulator
from drake_dxgrip.scenario import StationScenario, check_grasp_can_form
from drake_dxgrip.station import (
    AddShapeReconstructor,
    MakeDxGripStation,
    export_all_outputs,
    station_plant,
)

__all__ = ["ExecutionResult", "PadCommandSource", "best_lower_pad_angle", "run_execution",
           "scaled_surface"]


@dataclass
class _Segment:
    plan: object  # the RollingPlan
    trajectories: PadTrajectories
    start_time: float  # s, simulated


@dataclass
class _Command:
    trajectories: PadTrajectories | None
    start_time: float
    hold: np.ndarray  # (offset, upper pad, lower pad) before any trajectory


class PadCommandSource(LeafSystem):
    """Plays :class:`~drake_dxgrip.pad_mapping.PadTrajectories` into the station's external
    task inputs: outputs ``offset`` (1,) m, ``pad_angles`` (2,: upper, lower) rad,
    ``pad_rates`` (2,) rad/s and ``offset_rate`` (1,) m/s (fed forward to the cranks).  The
    trajectories live in the context (an abstract parameter), set by
    :meth:`set_trajectories` to start at a given time; before it and without any the source
    holds ``offset0`` and the pad angles, after the end it holds the last values."""

    def __init__(self, offset0: float, upper_pad0: float = 0.0, lower_pad0: float = 0.0):
        super().__init__()
        self._index = self.DeclareAbstractParameter(AbstractValue.Make(
            _Command(None, 0.0, np.array([offset0, upper_pad0, lower_pad0], float))))
        self.DeclareVectorOutputPort("offset", 1, self._offset)
        self.DeclareVectorOutputPort("pad_angles", 2, self._angles)
        self.DeclareVectorOutputPort("pad_rates", 2, self._rates)
        self.DeclareVectorOutputPort("offset_rate", 1, self._offset_rate)

    def set_trajectories(self, context, trajectories: PadTrajectories,
                         start_time: float) -> None:
        """Play ``trajectories`` from ``start_time`` (s) on, in this system's ``context``."""
        command = context.get_abstract_parameter(self._index).get_value()
        context.get_mutable_abstract_parameter(self._index).set_value(
            _Command(trajectories, float(start_time), command.hold))

    def _values(self, context, rates: bool) -> np.ndarray:
        command = context.get_abstract_parameter(self._index).get_value()
        if command.trajectories is None:
            return np.zeros(3) if rates else command.hold
        t = context.get_time() - command.start_time
        if t < 0.0:
            return np.zeros(3) if rates else command.hold
        traj = command.trajectories
        return traj.rates(t) if rates else traj.values(t)

    def _offset(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._values(context, False)[:1])

    def _angles(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._values(context, False)[1:])

    def _rates(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._values(context, True)[1:])

    def _offset_rate(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._values(context, True)[:1])


def add_commanded_station(builder, scenario: StationScenario, meshcat=None):
    """Add the station (external task inputs) named ``station`` and a
    :class:`PadCommandSource` named ``commands`` holding ``execution.initial_offset``, wired
    to its jaw inputs, to ``builder``; returns both."""
    station = builder.AddNamedSystem("station", MakeDxGripStation(
        scenario, meshcat, external_task=True))
    source = builder.AddNamedSystem("commands",
                                    PadCommandSource(scenario.execution.initial_offset))
    for port in ("offset", "pad_angles", "pad_rates", "offset_rate"):
        builder.Connect(source.GetOutputPort(port), station.GetInputPort(f"jaw.{port}"))
    return station, source


def best_lower_pad_angle(R_LO_start, R_GO_goal) -> float:
    """The final lower pad angle ``phi`` (rad, in ``(-pi, pi]``) for which the rolling from
    ``R_LO_start`` to ``Rz(-phi) R_GO_goal`` is the least rotation (geodesic angle)."""
    phi = -nearest_turn_about_z(R_LO_start, R_GO_goal)
    return np.pi if phi <= -np.pi else phi


#: The turn-free plan keeps the upper contact within this fraction of the upper pad's radius
#: (the mapping's turns optimisation works at 0.97 of it: a plan inside needs no turn).
TURN_FREE_MARGIN = 0.95

#: Closed loop on the estimate: the reconstructor samples the surface every this many plant
#: steps (it estimates the pose at every one); the samples are not used.
ESTIMATE_SAMPLE_EVERY = 1000

#: The columns of :attr:`ExecutionResult.trace`.
TRACE_COLUMNS = ("t", "contact_x", "contact_y", "planned_contact_x", "planned_contact_y",
                 "offset", "lower_pad", "upper_pad", "commanded_offset", "commanded_lower_pad",
                 "commanded_upper_pad")


#: What an executed manoeuvre must reach to count as done, open loop (the execution issue's
#: targets) and closed (the closed-loop issue's): degrees and metres off the goal.
#: ``dxgrip execute`` exits 1 beyond them; a sweep's cell is "missed" beyond them.
EXECUTE_ANGLE_DEG = 3.0
EXECUTE_CONTACT_M = 0.002
CLOSED_LOOP_ANGLE_DEG = 1.0
CLOSED_LOOP_CONTACT_M = 0.001


#: The closed loop's corrections are planned to this fraction of its tolerances.  (Measured:
#: 0.6 instead gave the same plans on a random goal of bench_execute.py: the direct planner
#: ends well inside either, so the corrections' length is not set by it.)
CORRECTION_TOLERANCE_RATIO = 0.25
#: A closed-loop correction with the turn about the pad normal free is one straight roll
#: (planners.straight) when that roll ends within the loop's position tolerance of the goal
#: contact; otherwise it is planned to the goal contact moved by this fraction of the tolerance
#: towards where the roll ends (the rest of the tolerance left for the correction's own error
#: and the measurement's noise), which shortens the loops that carry the contact.
CORRECTION_CONTACT_BUDGET = 0.6


def _correction_in_budget(surface, X_LO_start, R_LO_goal, c_L_goal, obstacles, budget,
                          tolerance, angle_tolerance):
    """A correction into the goal's tolerance set, the turn about the normal being free:
    ``(plan, c_L_goal)``.  The straight roll that sets the goal's tilt
    (:func:`~drake_dxgrip.planners.straight.plan_straight_tilt`) when it ends within the loop's
    ``tolerance`` (m) of the goal contact ``c_L_goal``: a fraction of a millimetre of rolling,
    where a planned correction would be centimetres and leave about a degree of new error.
    Otherwise no plan, and the goal contact moved ``budget`` (m) towards where that roll ends,
    so that the planner's loops carry the contact only the rest of the way."""
    try:
        plan = plan_straight_tilt(surface, X_LO_start, R_LO_goal, obstacles,
                                  angle_tolerance=angle_tolerance,
                                  max_length=2.0 * obstacles.workspace.radius)
    except PlanningError:
        return None, c_L_goal
    miss = plan.plane_path[-1] - c_L_goal
    distance = float(np.linalg.norm(miss))
    if distance <= tolerance:
        return plan, c_L_goal
    return None, c_L_goal + budget * miss / distance


def goal_targets(closed_loop: str) -> tuple[float, float]:
    """(degrees, metres) an execution with ``closed_loop`` mode must end within."""
    if closed_loop == "off":
        return EXECUTE_ANGLE_DEG, EXECUTE_CONTACT_M
    return CLOSED_LOOP_ANGLE_DEG, CLOSED_LOOP_CONTACT_M


@dataclass(kw_only=True)
class ExecutionResult:
    """A manoeuvre planned on the gripper and executed (SI units; poses ``X_GO`` as
    RigidTransforms, G the grasp frame of the module docstring)."""

    X_GO_start: RigidTransform
    X_GO_goal: RigidTransform
    X_GO_planned_final: RigidTransform | None = None
    X_GO_final: RigidTransform | None = None
    # Angle between the achieved and the goal R_GO (rad), and distance between the
    # achieved and the goal contact point on the lower pad (m).
    error_angle: float = float("nan")
    error_contact: float = float("nan")
    # The same against the plan's own end (what open loop loses in execution).
    execution_error_angle: float = float("nan")
    execution_error_contact: float = float("nan")
    plan: dict = field(default_factory=dict)
    motion_time: float = 0.0  # the trajectories' duration, s
    final_lower_pad_angle: float = 0.0  # the planned lower pad angle at the end, rad
    lower_pad_turning: float = 0.0  # total |change| of the lower pad's angle, rad
    upper_contact_max: float = 0.0  # farthest upper contact from the upper pad's centre, m
    sim_time: float = 0.0
    wall_time: float = 0.0  # the whole run, s
    # Of it: simulating (settling, motion, hold), and planning, mapping and timing, s.
    simulation_wall_time: float = 0.0
    preparation_time: float = 0.0
    grasp_lost_at: float | None = None
    grasp_lost_reason: str = ""
    trajectories: PadTrajectories | None = None
    # (t from the motion's start (s), angle (rad) and contact (m) off the plan's X_LO(t)),
    # every 0.1 s of the motion.
    history: list = field(default_factory=list)
    relative_spin: float = 0.0  # total |turn| of the upper pad relative to L, rad
    penetration: float = 0.0  # the pads' covers squeezed by this much at the start, m
    # Achieved minus commanded offset (m) and pad angles (rad) at the end.
    final_tracking_error: dict = field(default_factory=dict)
    # Every 0.1 s of the motion, the columns TRACE_COLUMNS: the lower contact in G achieved
    # and planned (m), the offset (m) and the pad angles about G's z (rad) achieved and
    # commanded.
    trace: np.ndarray = field(default_factory=lambda: np.zeros((0, len(TRACE_COLUMNS))))
    # Closed loop (execution.closed_loop): its mode ("off": open loop), and every check of the
    # measured pose after a motion: its time (s), the measured error from the goal
    # (measured_angle_deg, measured_contact_m) and whether a correction was planned from it
    # (replanned, with its rolling_length_m and planning_time_s) or why not (failed).
    closed_loop: str = "off"
    replans: list = field(default_factory=list)
    # (start time (s), trajectories) of every plan played, the first and the corrections.
    segments: list = field(default_factory=list)
    # The surface the plans were made and mapped on (in O; moved in by the penetration when
    # execution.rolling_surface is "penetrated").
    surface_planned_on: object = None

    @property
    def reached_goal(self) -> bool:
        """Held the grasp and ended within :func:`goal_targets` of the goal."""
        angle, contact = goal_targets(self.closed_loop)
        return bool(self.grasp_lost_at is None and np.degrees(self.error_angle) <= angle
                    and self.error_contact <= contact)

    @property
    def realtime_rate(self) -> float:
        """Simulated over simulating time (the planning excluded)."""
        w = self.simulation_wall_time
        return self.sim_time / w if w > 0 else float("nan")

    def to_dict(self) -> dict:
        def pose(X):
            return None if X is None else np.round(X.GetAsMatrix4(), 9).tolist()

        return {
            "X_GO_start": pose(self.X_GO_start), "X_GO_goal": pose(self.X_GO_goal),
            "X_GO_planned_final": pose(self.X_GO_planned_final),
            "X_GO_final": pose(self.X_GO_final),
            "error": {"angle_deg": float(np.degrees(self.error_angle)),
                      "contact_m": float(self.error_contact)},
            "execution_error": {"angle_deg": float(np.degrees(self.execution_error_angle)),
                                "contact_m": float(self.execution_error_contact)},
            "plan": self.plan,
            "motion_time_s": self.motion_time,
            "final_lower_pad_angle_rad": self.final_lower_pad_angle,
            "lower_pad_turning_rad": self.lower_pad_turning,
            "upper_contact_max_m": self.upper_contact_max,
            "relative_spin_rad": self.relative_spin,
            "penetration_m": self.penetration,
            "final_tracking_error": self.final_tracking_error,
            "history": [{"t_s": round(t, 4), "angle_deg": float(np.degrees(a)),
                         "contact_m": float(c)} for t, a, c in self.history],
            "sim_time_s": self.sim_time, "wall_time_s": self.wall_time,
            "simulation_wall_time_s": self.simulation_wall_time,
            "preparation_time_s": self.preparation_time,
            "realtime_rate": self.realtime_rate,
            "grasp_lost_at_s": self.grasp_lost_at,
            "grasp_lost_reason": self.grasp_lost_reason,
            "closed_loop": self.closed_loop,
            "replans": {"count": sum(1 for r in self.replans if r["replanned"]),
                        "times_s": [r["t_s"] for r in self.replans if r["replanned"]],
                        "checks": self.replans},
        }


def _resting_on_pad(surface, X_LO: RigidTransform):
    """``X_LO`` projected onto the pad (the object resting on z = 0 with the same orientation
    and the same contact point in the plane), and that contact point (2,)."""
    R = X_LO.rotation().matrix()
    at_origin = resting_pose(surface, [0.0, 0.0], R)
    contact = X_LO.translation()[:2] - at_origin.translation()[:2]
    return resting_pose(surface, contact, R), contact


def scaled_surface(surface, scale: float):
    """``surface`` (a sphere, an ellipsoid or a spherical-harmonic surface) scaled by ``scale``
    about its origin."""
    from drake_dxgrip.geometry import Ellipsoid, Sphere, SphericalHarmonicSurface

    if scale == 1.0:
        return surface
    if isinstance(surface, Sphere):
        return Sphere(surface.r * scale)
    if isinstance(surface, Ellipsoid):
        return Ellipsoid(*(np.asarray(surface.semi_axes) * scale))
    if isinstance(surface, SphericalHarmonicSurface):
        return SphericalHarmonicSurface(surface.coefficients * scale, surface.degree)
    raise ScenarioError(f"execution.planned_object_scale cannot scale {surface!r}")


def effective_surface(surface, depth: float):
    """The surface the object rolls on between compliant pads: ``surface`` moved inward along
    its normal by ``depth`` metres (the pads' covers are squeezed by about that much).  A
    sphere or an ellipsoid keeps its kind (the ellipsoid's semi-axes each shorter by
    ``depth``: the inward offset surface to first order in ``depth`` times the curvature); a
    spherical-harmonic surface (a reconstruction) gets a radius shorter by ``depth`` (along its
    normal that is ``depth`` times the cosine between the normal and the radius, 0.96 at
    worst on the 30 x 25 x 22 mm ellipsoid)."""
    from drake_dxgrip.geometry import Ellipsoid, Sphere, SphericalHarmonicSurface

    if depth == 0.0:
        return surface
    if isinstance(surface, Sphere):
        return Sphere(surface.r - depth)
    if isinstance(surface, Ellipsoid):
        return Ellipsoid(*(np.asarray(surface.semi_axes) - depth))
    if isinstance(surface, SphericalHarmonicSurface):
        coefficients = np.array(surface.coefficients, float)
        coefficients[0] -= depth / _Y00
        return SphericalHarmonicSurface(coefficients, surface.degree)
    raise ScenarioError(f"execution.rolling_surface 'penetrated' needs a sphere, an "
                        f"ellipsoid or a spherical-harmonic surface (an offset surface of "
                        f"{surface!r} is not implemented); use 'nominal'")


#: The constant real spherical harmonic Y_00 = 1 / (2 sqrt(pi)).
_Y00 = 0.5 / np.sqrt(np.pi)


def _relative_spin(traj: PadTrajectories) -> float:
    """The upper pad's total turn relative to the lower pad (rad) along ``traj``."""
    lower = traj.lower_pad.vector_values(traj.times)[0]
    return float(np.abs(np.diff(traj.upper_pad.vector_values(traj.times)[0] - lower)).sum())


def _upper_contact_radius(surface, X_LO: RigidTransform, commands) -> float:
    """How far (m) the upper contact of the object at ``X_LO`` is from the upper pad's centre
    where the ``commands`` (offset, upper pad, lower pad) put it."""
    R = X_LO.rotation().matrix()
    q = X_LO.translation() + R @ surface.support_point(R.T @ _Z3)
    c_U = _Rz(-commands[2]).matrix()[:2, :2] @ [commands[0], 0.0]
    return float(np.linalg.norm(q[:2] - c_U))


def _Rz(phi) -> RotationMatrix:
    return RotationMatrix.MakeZRotation(float(phi))


def _penetration(surface, X_LO: RigidTransform, plant, plant_context, X_WG) -> float:
    """The mean depth (m) by which the object's surface sinks into the two pads' covers: at the
    lower pad, how far below its resting height the object sits; at the upper, how far its
    top reaches beyond the upper pad's face."""
    R = X_LO.rotation().matrix()
    z = _Z3 @ X_LO.translation()
    lower = resting_pose(surface, [0.0, 0.0], R).translation()[2] - z
    X_GU = X_WG.inverse() @ plant.GetBodyByName("upper_pad").EvalPoseInWorld(plant_context)
    top = z + _Z3 @ (R @ surface.support_point(R.T @ _Z3))
    upper = top - X_GU.translation()[2]
    return float(0.5 * (lower + upper))


_Z3 = np.array([0.0, 0.0, 1.0])


def run_execution(scenario: StationScenario, meshcat=None, *, progress=None,
                  surface=None) -> ExecutionResult:
    """Plan ``scenario.execution``'s goal on the gripper from the settled grasp, execute it in
    the station and measure the result (see the module docstring).

    ``surface`` (in the object's frame O, optional) is the surface planned on and mapped
    instead of the object's own analytic one: a reconstruction (drake_dxgrip.pipeline).

    Raises
    ------
    ScenarioError
        An object without an analytic surface (the planner needs one), ``turn_free`` with
        an object not symmetric about its centre, the transcription planner with an object
        that is not a sphere, or a grasp that cannot form (before
        simulating).
    ExecutionError
        No grasp to execute from (after the settling).
    PlanningError
        No plan, or a plan the gripper cannot execute (the upper contact off its pad), with
        the numbers; raised after the settling, before the motion.
    """
    x = scenario.execution
    surface = object_surface(scenario.object) if surface is None else surface
    if surface is None:
        raise ScenarioError(f"dxgrip execute plans on the object's analytic surface; "
                            f"{scenario.object!r} has none (use sphere:, ellipsoid: or "
                            "harmonics:)")
    surface = scaled_surface(surface, x.planned_object_scale)
    if x.turn_free and not centrally_symmetric(surface):
        raise ScenarioError(f"scenario field 'execution.turn_free' needs an object symmetric "
                            f"about its centre (sphere: or ellipsoid:), got "
                            f"{scenario.object!r}")
    if x.planner.method == "transcription" and not isinstance(surface, Sphere):
        raise ScenarioError(f"scenario field 'execution.planner.method' 'transcription' plans "
                            f"spheres only (drake_dxgrip.planners.transcription); the surface "
                            f"planned on is {surface!r} (object {scenario.object!r}): use "
                            "'direct'")
    start = check_grasp_can_form(scenario)

    builder = DiagramBuilder()
    station, source = add_commanded_station(builder, scenario, meshcat)
    cl = x.closed_loop
    recon = None
    if cl.mode == "estimate":  # the pose estimate alone: no samples, no fit
        recon = AddShapeReconstructor(builder, station, use_tactile=cl.contacts == "tactile",
                                      degree=None, sample_every=ESTIMATE_SAMPLE_EVERY)
    export_all_outputs(builder, station)
    diagram = builder.Build()
    diagram.set_name("dxgrip_execution")
    simulator = make_simulator(diagram, scenario)
    context = simulator.get_context()
    plant = station_plant(station)
    plant_context = plant.GetMyContextFromRoot(context)
    watch = _GraspWatch(diagram, plant, scenario, start, stop_when_lost=True)
    simulator.set_monitor(watch)
    g = dxgrip_geometry()
    obj = plant.GetBodyByName("object")
    lower_joint = plant.GetJointByName("lower_pad_joint")
    X_SG = RigidTransform([0.0, 0.0, g.sensor_height])

    def X_WG_now() -> RigidTransform:
        return plant.GetBodyByName("lower_ft_sensor").EvalPoseInWorld(plant_context) @ X_SG

    def _offset_now() -> float:
        return float(separation_and_offset(
            plant.GetJointByName("upper_crank_joint").get_angle(plant_context),
            plant.GetJointByName("lower_crank_joint").get_angle(plant_context))[1])

    def _upper_pad_now() -> float:  # about G's z: the upper joint's axis is reversed
        return -float(plant.GetJointByName("upper_pad_joint").get_angle(plant_context))

    def X_GO_now() -> tuple[RigidTransform, float]:
        return X_WG_now().inverse() @ obj.EvalPoseInWorld(plant_context), \
            float(lower_joint.get_angle(plant_context))

    noise = np.random.default_rng(cl.seed)
    R_GO_goal = RollPitchYaw(np.radians(x.goal_rpy_deg)).ToRotationMatrix().matrix()
    goal_contact = np.asarray(x.goal_contact, float)

    def measured_X_GO() -> RigidTransform:
        # What closed loop sees: the pose estimated from the contacts, or the true pose with
        # the motion capture's noise.
        if cl.mode == "estimate":
            return X_WG_now().inverse() @ recon.GetOutputPort("estimated_pose").Eval(
                recon.GetMyContextFromRoot(context))
        X_GO, _ = X_GO_now()
        if cl.mode == "off":
            return X_GO
        sigma_p, sigma_a = cl.position_noise / np.sqrt(3.0), np.radians(cl.angle_noise_deg) \
            / np.sqrt(3.0)
        dR = RotationMatrix(exp_so3(noise.normal(0.0, sigma_a, 3), 1.0))
        return RigidTransform(dR @ X_GO.rotation(),
                              X_GO.translation() + noise.normal(0.0, sigma_p, 3))

    def goal_error(X_GO: RigidTransform, phi: float) -> tuple[float, float]:
        # Angle (rad) and contact distance (m) of a pose in G from the goal.
        X_LO = RigidTransform(_Rz(-phi)) @ X_GO
        _, c_L = _resting_on_pad(surface, X_LO)
        c_G = _Rz(phi).matrix()[:2, :2] @ c_L
        return (rotation_angle(X_GO.rotation().matrix(), R_GO_goal),
                float(np.linalg.norm(c_G - goal_contact)))

    def plan_and_map(X_LO_start, commands, position_tolerance, angle_tolerance,
                     free_turn=x.free_turn, upper_pad_radius=x.upper_pad_radius,
                     final_turn_room=True, contact_budget=None, planner=x.planner):
        # A plan from X_LO_start (in L at the lower pad's commanded angle) to the goal, mapped
        # from the commands (offset, upper pad, lower pad) the gripper holds, and timed.
        # contact_budget (m; corrections with the turn free only): the straight roll that sets
        # the tilt when it ends within the loop's tolerance, else a plan to the goal contact
        # moved by the budget towards that roll's end (_correction_in_budget).
        offset0, upper0, phi0 = commands
        phi_goal = best_lower_pad_angle(X_LO_start.rotation().matrix(), R_GO_goal)
        R_LO_goal = _Rz(-phi_goal).matrix() @ R_GO_goal
        c_L_goal = _Rz(-phi_goal).matrix()[:2, :2] @ goal_contact
        obstacles = Obstacles.from_spec(surface, ObstaclesSpec(workspace=WorkspaceSpec(
            center=[0.0, 0.0], radius=x.lower_pad_radius)))
        plan = None
        if contact_budget is not None:
            plan, c_L_goal = _correction_in_budget(
                surface, X_LO_start, R_LO_goal, c_L_goal, obstacles, contact_budget,
                cl.position_tolerance, angle_tolerance)
        X_LO_goal = resting_pose(surface, c_L_goal, R_LO_goal)
        gripper = None
        if x.turn_free:  # no hole about the lower pad's axis: with one (2 mm), the direct
            # planner solved 0 of 11 pieces of execute_sphere, and the transcription's steps
            # cut across it between their nodes; the mapping turns there
            gripper = turn_free_constraints(
                surface, X_LO_start, _Rz(-phi0).matrix()[:2, :2] @ [offset0, 0.0],
                rho_max=TURN_FREE_MARGIN * x.upper_pad_radius,
                d_min=0.0, d_max=MAX_OFFSET - 0.001)
        # free_turn: a goal at the pad's centre stays there when the lower pad turns, so any
        # turn about its normal will do, and the lower pad's final turn makes up the rest.
        if plan is None:
            plan = plan_rolling(surface, X_LO_start, X_LO_goal, obstacles,
                                position_tolerance=position_tolerance,
                                angle_tolerance=angle_tolerance,
                                settings=planner, state_constraints=gripper,
                                free_goal_yaw=free_turn)
        if free_turn:
            phi_goal = best_lower_pad_angle(plan.predicted_final_pose.rotation().matrix(),
                                            R_GO_goal)
        traj = map_plan(surface, X_LO_start, plan.plane_path, offset0=offset0,
                        lower_pad0=phi0, upper_pad0=upper0, speed=x.max_contact_speed,
                        step=2e-4, upper_pad_radius=upper_pad_radius,
                        final_lower_pad=phi_goal, final_turn_room=final_turn_room)
        return plan, time_scale(traj, max_contact_speed=x.max_contact_speed)

    # A goal at the pad's centre stays there when the lower pad turns (free_turn's condition).
    centred = bool(np.hypot(*goal_contact) <= x.position_tolerance
                   and cl.planner.method in ("direct", "transcription"))
    wall = time.perf_counter()
    preparation = 0.0
    segments: list[_Segment] = []
    replans: list[dict] = []
    history, trace = [], []

    def record(t):
        # The achieved X_LO against the current plan's at the same time (its tube), and both
        # contacts in G and the joints, achieved and commanded.
        seg = segments[-1]
        kin, t_local = seg.trajectories.kinematics, t - seg.start_time
        k = min(int(np.searchsorted(kin.t, t_local)), len(kin.t) - 1)
        X_GO, phi = X_GO_now()
        X_LO = RigidTransform(_Rz(-phi)) @ X_GO
        _, c = _resting_on_pad(surface, X_LO)
        t_motion = t - segments[0].start_time
        history.append((t_motion, rotation_angle(X_LO.rotation().matrix(), kin.R_LO[k]),
                        float(np.linalg.norm(c - kin.c_L[k, :2]))))
        offset, upper_c, phi_c = seg.trajectories.values(min(t_local,
                                                             seg.trajectories.duration))
        trace.append([t_motion, *(_Rz(phi).matrix()[:2, :2] @ c),
                      *(_Rz(phi_c).matrix()[:2, :2] @ kin.c_L[k, :2]),
                      _offset_now(), phi, _upper_pad_now(), offset, phi_c, upper_c])
        return False

    def check(X_GO_meas, phi) -> dict:
        # A measured pose against the goal, and against the true pose (the estimate's drift).
        angle, contact = goal_error(X_GO_meas, phi)
        X_GO_true, phi_true = X_GO_now()
        true_angle, true_contact = goal_error(X_GO_true, phi_true)
        R_meas = X_GO_meas.rotation().matrix()
        return {"t_s": context.get_time(), "angle_deg": float(np.degrees(true_angle)),
                "contact_m": float(true_contact),
                "measured_angle_deg": float(np.degrees(angle)),
                "measured_tilt_deg": float(np.degrees(tilt_angle(R_meas, R_GO_goal))),
                "measured_contact_m": contact,
                "measurement_error_deg": float(np.degrees(rotation_angle(
                    R_meas, X_GO_true.rotation().matrix()))),
                "measurement_error_m": float(np.linalg.norm(
                    X_GO_meas.translation() - X_GO_true.translation()))}

    def play(plan, traj):
        t0 = context.get_time()
        source.set_trajectories(source.GetMyMutableContextFromRoot(context), traj, t0)
        segments.append(_Segment(plan, traj, t0))
        advance(simulator, t0 + traj.duration + x.hold_time, chunk=0.1,
                progress=progress, after_chunk=record)

    with _MeshcatSession(meshcat, plant, plant_context):
        advance(simulator, x.settle_time, progress=progress)
        settled = time.perf_counter()
        failure = watch.failure(context)
        if failure or watch.lost_at is not None:
            raise ExecutionError(f"no grasp to execute from: {failure or watch.lost_reason}")
        X_GO_meas, phi0 = X_GO_now()
        if recon is not None:  # the estimate starts from the settled pose
            recon.set_initial_estimate(recon.GetMyMutableContextFromRoot(context),
                                       obj.EvalPoseInWorld(plant_context))
        X_LO_meas = RigidTransform(_Rz(-phi0)) @ X_GO_meas
        depth = _penetration(surface, X_LO_meas, plant, plant_context, X_WG_now())
        if x.rolling_surface == "penetrated":
            surface = effective_surface(surface, depth)
        X_LO_start, _ = _resting_on_pad(surface, X_LO_meas)
        X_GO_start = RigidTransform(_Rz(phi0)) @ X_LO_start
        X_GO_goal = resting_pose(surface, goal_contact, R_GO_goal)
        if cl.mode != "off":  # closed loop starts from the measured pose as well
            X_LO_start, _ = _resting_on_pad(surface, RigidTransform(_Rz(-phi0))
                                            @ measured_X_GO())
        plan, traj = plan_and_map(X_LO_start, (x.initial_offset, 0.0, phi0),
                                  x.position_tolerance, np.radians(x.angle_tolerance_deg))
        preparation += time.perf_counter() - settled
        play(plan, traj)
        for k in range(cl.max_replans + 1 if cl.mode != "off" else 0):
            if watch.lost_at is not None:
                break
            X_GO_meas = measured_X_GO()
            commands = traj.values(traj.duration)
            event = check(X_GO_meas, commands[2])
            if (event["measured_angle_deg"] <= cl.angle_tolerance_deg
                    and event["measured_contact_m"] <= cl.position_tolerance):
                replans.append({**event, "replanned": False})
                break
            if k == cl.max_replans:
                replans.append({**event, "replanned": False,
                                "failed": f"off the goal after {k} corrections "
                                          "(execution.closed_loop.max_replans)"})
                break
            began = time.perf_counter()
            X_LO_meas, _ = _resting_on_pad(surface, RigidTransform(_Rz(-commands[2]))
                                           @ X_GO_meas)
            try:
                ratio = CORRECTION_TOLERANCE_RATIO
                plan, traj = plan_and_map(
                    X_LO_meas, commands, min(x.position_tolerance,
                                             ratio * cl.position_tolerance),
                    np.radians(min(x.angle_tolerance_deg, ratio * cl.angle_tolerance_deg)),
                    free_turn=x.free_turn or (cl.free_turn and centred),
                    # Where the last motion left the upper contact farther out than the plans
                    # keep it (its execution was off), the correction may start from there:
                    # the mapping's turns keep the contact within 0.97 of the radius, and a
                    # start beyond that costs turns of radians (spin slip) for nothing.
                    upper_pad_radius=min(max(x.upper_pad_radius, (_upper_contact_radius(
                        surface, X_LO_meas, commands) + 0.0003) / 0.97),
                        g.pad_radius - 0.0005),
                    # A correction's final turn is short: room for any turn would cost
                    # radians of turns (measured: 1.9 against 0.4 rad on one correction).
                    final_turn_room=False,
                    contact_budget=(CORRECTION_CONTACT_BUDGET * cl.position_tolerance
                                    if cl.free_turn and centred and not x.turn_free
                                    else None),
                    planner=cl.planner)
            except PlanningError as exc:  # keep what was executed, say why it stopped
                preparation += time.perf_counter() - began
                replans.append({**event, "replanned": False, "failed": str(exc)})
                break
            preparation += time.perf_counter() - began
            replans.append({**event, "replanned": True,
                            "method": plan.method,
                            "rolling_length_m": plan.rolling_length_m,
                            "planning_time_s": plan.planning_time_s,
                            "relative_spin_rad": _relative_spin(traj)})
            play(plan, traj)
    wall = time.perf_counter() - wall
    X_GO_final, phi_final = X_GO_now()
    commanded = traj.values(traj.duration)
    tracking = {"offset_m": float(_offset_now() - commanded[0]),
                "upper_pad_rad": float(_upper_pad_now() - commanded[1]),
                "lower_pad_rad": float(phi_final - commanded[2])}
    phi_end = float(commanded[2])
    X_GO_planned = RigidTransform(_Rz(phi_end)) @ RigidTransform(
        RotationMatrix(traj.kinematics.R_LO[-1]), traj.kinematics.p_LO[-1])
    X_LO_final = RigidTransform(_Rz(-phi_final)) @ X_GO_final
    _, c_L_final = _resting_on_pad(surface, X_LO_final)
    c_G_final = _Rz(phi_final).matrix()[:2, :2] @ c_L_final
    c_G_planned = _Rz(phi_end).matrix()[:2, :2] @ traj.kinematics.c_L[-1, :2]
    first = segments[0]
    lower = [s.trajectories.lower_pad.vector_values(s.trajectories.times)[0]
             for s in segments]
    return ExecutionResult(
        X_GO_start=X_GO_start, X_GO_goal=X_GO_goal, X_GO_planned_final=X_GO_planned,
        X_GO_final=X_GO_final,
        error_angle=rotation_angle(X_GO_final.rotation().matrix(), R_GO_goal),
        error_contact=float(np.linalg.norm(c_G_final - goal_contact)),
        execution_error_angle=rotation_angle(X_GO_final.rotation().matrix(),
                                             X_GO_planned.rotation().matrix()),
        execution_error_contact=float(np.linalg.norm(c_G_final - c_G_planned)),
        penetration=depth, final_tracking_error=tracking,
        plan={"rolling_length_m": first.plan.rolling_length_m, "moves": first.plan.moves,
              "planning_time_s": first.plan.planning_time_s,
              "lower_bound_m": first.plan.lower_bound_m},
        motion_time=context.get_time() - first.start_time - x.hold_time,
        final_lower_pad_angle=phi_end,
        lower_pad_turning=float(sum(np.abs(np.diff(p)).sum() for p in lower)),
        upper_contact_max=float(max(np.linalg.norm(s.trajectories.contact_on_upper_pad,
                                                   axis=1).max() for s in segments)),
        sim_time=context.get_time(), wall_time=wall,
        simulation_wall_time=wall - preparation, preparation_time=preparation,
        grasp_lost_at=watch.lost_at,
        grasp_lost_reason=watch.lost_reason, trajectories=traj, history=history,
        trace=np.asarray(trace, float).reshape(-1, len(TRACE_COLUMNS)),
        relative_spin=float(sum(_relative_spin(s.trajectories) for s in segments)),
        closed_loop=cl.mode, replans=replans, surface_planned_on=surface,
        segments=[(s.start_time, s.trajectories) for s in segments])
