"""Builders of the DxGrip-II station: the gripper, an object, sensors and controllers in one
Drake Diagram (:func:`MakeDxGripStation`), and the exploration diagram around it
(:func:`MakeExplorationDiagram`).

:func:`MakeDxGripStation` builds, from a :class:`StationScenario`, a Diagram holding

- the MultibodyPlant (discrete, SAP) and SceneGraph of the gripper (``models/dxgrip2.sdf``,
  flange welded at ``R_WF_rpy_deg``) and a free object (:mod:`drake_dxgrip.objects`), the
  jaws open to the scenario's start separation and the object between them, equally far from
  both pads (:func:`~drake_dxgrip.scenario.grasp_start`: automatic from the object's extent
  along the pad normal unless ``grasp.initial_separation`` is given);
- a :class:`~drake_dxgrip.sensors.ForceTorqueSensor` and an
  :class:`~drake_dxgrip.sensors.IntrinsicTactileSensor` per jaw, tared for the weight of the
  pad side (constant: the jaws never turn);
- the :class:`~drake_dxgrip.controllers.GraspForceController` closing the jaws in guarded mode
  and holding the grasp force (and reporting when the grasp is established, fails to form or
  is lost), the smaller of the two pads' normal forces
  (:class:`~drake_dxgrip.controllers.SqueezeForce`: the lower pad also carries the weight when
  the jaw normals are vertical);
- ``TrajectorySource``s of ``PiecewisePolynomial``s for the jaw offset and the pad angles (the
  scenario's task knots);
- the jaw kinematics (separation, offset) -> crank angles, feeding the plant's own PD-controlled
  actuators (``drake:controller_gains`` in the model, implicit in SAP) through its desired-state
  input;
- visualization from the scenario's ``VisualizationConfig`` (Meshcat illustration, proximity
  toggle, contact forces) when a Meshcat is given.

Exported ports (``"{system}.{port}"``): ``plant.state``, ``plant.contact_results``,
``plant.body_poses``, ``{upper,lower}_ft.wrench_S``, ``{upper,lower}_tactile.centroid_S`` /
``.normal_force`` / ``.tangential_force_S`` / ``.torsion`` / ``.in_contact``,
``grasp.separation``, ``grasp.mode``, ``grasp.grasp_lost``, ``grasp.grasp_failed``,
``grasp.established_at``, ``grasp.failed_at``, ``grasp.squeeze``, ``jaw.offset``,
``jaw.beyond_limits``.  With ``external_task=True`` the jaw offset and pad angles are inputs
instead: ``jaw.offset``, ``jaw.pad_angles``, ``jaw.pad_rates`` and ``jaw.offset_rate``
(optional).
"""

import dataclasses
import shutil
import tempfile
import weakref
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import ProximityProperties, RoleAssign
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial
from pydrake.visualization import ApplyVisualizationConfig

from drake_dxgrip.conveyor import AddConveyor, AddFlatPart, parse_part_spec
from drake_dxgrip.errors import ScenarioError
from drake_dxgrip.gripper import SIDES, AddDxGrip, crank_angles_for, dxgrip_geometry, jaw_positions
from drake_dxgrip.object_models import AddObject
from drake_dxgrip.objects import parse_object_spec
from drake_dxgrip.reconstruction import check_regularization
from drake_dxgrip.scenario import (
    StationScenario,
    TaskSpec,
    grasp_start,
    validate_station_scenario,
)
from drake_dxgrip.systems.controllers import GraspForceController, SqueezeForce
from drake_dxgrip.systems.exploration_gait import ExplorationController
from drake_dxgrip.systems.jaw_command import JawCommand, PadTrajectory
from drake_dxgrip.systems.sensors import ForceTorqueSensor, IntrinsicTactileSensor
from drake_dxgrip.systems.shape_reconstructor import ShapeReconstructor
from drake_dxgrip.systems.sweep_planner import SweepPlanner


def task_trajectory(task: TaskSpec, key: str) -> PiecewisePolynomial:
    """The task's knots of ``key`` (``"offset"``, ``"upper_pad"``, ``"lower_pad"``) as a
    first-order hold (1 x 1; zero without knots, constant with one)."""
    values = getattr(task, key)
    if not task.times or not values:
        return PiecewisePolynomial(np.zeros((1, 1)))
    times = np.asarray(task.times, float)
    if len(times) == 1:
        return PiecewisePolynomial(np.array([[values[0]]]))
    return PiecewisePolynomial.FirstOrderHold(times, np.asarray(values, float)[None, :])



def MakeDxGripStation(scenario: StationScenario, meshcat=None, *, object_directory=None,
                      external_task: bool = False):
    """Build the station Diagram (see the module docstring for its ports).

    Parameters
    ----------
    scenario : StationScenario
    meshcat : pydrake.geometry.Meshcat, optional
        Visualize there, following ``scenario.visualization``.
    object_directory : str or Path, optional
        Where the object's generated model files go (a temporary directory by default).
    external_task : bool
        Instead of the scenario's task knots, take the jaw offset and the pad angles from
        the exported input ports ``jaw.offset`` (1,) m, ``jaw.pad_angles`` (2,) rad, the
        optional ``jaw.pad_rates`` (2,) rad/s (e.g. from a closed-loop exploration
        controller) and the optional ``jaw.offset_rate`` (1,) m/s (fed forward to the
        cranks: :class:`~drake_dxgrip.systems.jaw_command.JawCommand`).

    Returns
    -------
    Diagram
        Named ``dxgrip_station``; its subsystems are named ``plant``, ``scene_graph``,
        ``{upper,lower}_ft``, ``{upper,lower}_tactile``, ``grasp``, ``jaw``, ``offset``,
        ``pads``.
    """
    validate_station_scenario(scenario)
    if scenario.conveyor is not None:
        raise ScenarioError("the scenario has a conveyor (paper mode C: no grasp, the pads' "
                            "rims on a flat part), which only dxgrip simulate runs "
                            "(run_non_grasping on MakeConveyorStation)")
    start = grasp_start(scenario)
    builder = DiagramBuilder()
    # Start at the grasp's start separation and the task's initial offset, so that nothing
    # moves (or loads the sensors) before the controller does.
    offset0 = scenario.task.offset[0] if scenario.task.offset else 0.0
    plant, _, gripper, X_WF = _AddGripper(builder, scenario, start.separation, offset0)
    if object_directory is None:
        # The object's model files must outlive the build (Meshcat reads the meshes when it
        # first draws them): the directory lives as long as the Diagram and goes with it
        # (weakref.finalize below).  pydrake 1.51 never collects a Diagram that holds Python
        # LeafSystems (measured; cf. drake #22515), so today that is when the interpreter
        # exits (finalize runs at exit too); pass object_directory to manage the files yourself.
        directory = Path(tempfile.mkdtemp(prefix="dxgrip_object_"))
        owned = directory
    else:
        directory, owned = Path(object_directory), None
    spec = parse_object_spec(scenario.object)
    # The object's own SAP relaxation time is 0: the pads' (2 ms) is the pair's dissipation.
    # Left unset, Drake's 0.1 s default would be added to it and damp rolling (a 4-5 %
    # tangential couple and a millimetre of centre-of-pressure shift, found by notebook 03).
    obj = AddObject(plant, spec, directory, mass=scenario.object_mass,
                     resolution_hint=scenario.object_resolution_hint,
                     rigid=scenario.object_compliance == "rigid", relaxation_time=0.0)
    plant.Finalize()
    object_body = plant.GetBodyByName("object", obj)
    # Start the object between the pads at the default (open) jaw configuration, its extent
    # along the pad normal z_F centred between them (equal gaps to both pads).
    q_u = plant.GetJointByName("upper_crank_joint", gripper).get_default_angle()
    q_l = plant.GetJointByName("lower_crank_joint", gripper).get_default_angle()
    p_FPu, p_FPl = jaw_positions(q_u, q_l)
    X_FO = RigidTransform(RollPitchYaw(np.radians(scenario.R_FO_rpy_deg)),
                          0.5 * (p_FPu + p_FPl) + [0.0, 0.0, start.offset_z])
    plant.SetDefaultFloatingBaseBodyPose(object_body, X_WF @ X_FO)

    _AddForceTorqueSensors(builder, plant, gripper, scenario, tactile=True)
    grasp = builder.AddNamedSystem("grasp", GraspForceController(
        dataclasses.replace(scenario.grasp, initial_separation=start.separation)))
    squeeze = builder.AddNamedSystem("squeeze", SqueezeForce())
    for side in SIDES:
        builder.Connect(builder.GetSubsystemByName(f"{side}_tactile").GetOutputPort("normal_force"),
                        squeeze.GetInputPort(f"{side}_normal_force"))
    builder.Connect(squeeze.get_output_port(), grasp.get_normal_force_input_port())
    builder.ExportOutput(squeeze.get_output_port(), "grasp.squeeze")
    jaw = _AddJawCommand(builder, plant, gripper, scenario, external_task=external_task)
    builder.Connect(grasp.get_separation_output_port(), jaw.GetInputPort("separation"))
    for port in ("separation", "mode", "grasp_lost", "grasp_failed", "established_at",
                 "failed_at"):
        builder.ExportOutput(grasp.GetOutputPort(port), f"grasp.{port}")
    _ExportPlantOutputs(builder, plant)
    if meshcat is not None:
        ApplyVisualizationConfig(scenario.visualization, builder, meshcat=meshcat)
    diagram = builder.Build()
    diagram.set_name("dxgrip_station")
    if owned is not None:
        weakref.finalize(diagram, shutil.rmtree, str(owned), ignore_errors=True)
    return diagram


def _AddGripper(builder, scenario: StationScenario, separation: float, offset: float):
    """The scenario's plant in ``builder`` with the gripper welded at ``R_WF_rpy_deg``, its
    jaws at ``separation`` and ``offset`` by default.  Returns (plant, parser, gripper,
    X_WF)."""
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    parser = Parser(plant)
    X_WF = RigidTransform(RollPitchYaw(np.radians(scenario.R_WF_rpy_deg)), np.zeros(3))
    gripper = AddDxGrip(plant, parser, X_WF)
    _ApplyPadContact(plant, scene_graph, gripper, scenario.pad_contact)
    q0 = crank_angles_for(separation, offset)
    for side, q in zip(SIDES, q0):
        plant.GetJointByName(f"{side}_crank_joint", gripper).set_default_angle(q)
        plant.GetJointByName(f"{side}_jaw_joint", gripper).set_default_angle(-q)
    return plant, parser, gripper, X_WF


def _ApplyPadContact(plant, scene_graph, gripper, spec) -> None:
    """Scale the pads' covers' hydroelastic modulus and friction, and set their resolution
    hint, as ``spec`` (a :class:`~drake_dxgrip.scenario.PadContactSpec`) says (before
    ``Finalize``; nothing changes at its defaults)."""
    if spec.modulus_scale == 1.0 and spec.friction_scale == 1.0 and spec.resolution_hint is None:
        return
    inspector = scene_graph.model_inspector()
    for side in SIDES:
        for geometry in plant.GetCollisionGeometriesForBody(
                plant.GetBodyByName(f"{side}_pad", gripper)):
            props = ProximityProperties(inspector.GetProximityProperties(geometry))
            modulus = props.GetProperty("hydroelastic", "hydroelastic_modulus")
            props.UpdateProperty("hydroelastic", "hydroelastic_modulus",
                                 modulus * spec.modulus_scale)
            mu = props.GetProperty("material", "coulomb_friction")
            props.UpdateProperty("material", "coulomb_friction", CoulombFriction(
                mu.static_friction() * spec.friction_scale,
                mu.dynamic_friction() * spec.friction_scale))
            if spec.resolution_hint is not None:
                props.UpdateProperty("hydroelastic", "resolution_hint",
                                     float(spec.resolution_hint))
            scene_graph.AssignRole(plant.get_source_id(), geometry, props, RoleAssign.kReplace)


def _AddForceTorqueSensors(builder, plant, gripper, scenario: StationScenario, *,
                           tactile: bool) -> None:
    """A tared :class:`ForceTorqueSensor` per jaw (exported ``{side}_ft.wrench_S``) and, with
    ``tactile``, the :class:`IntrinsicTactileSensor` on it (``{side}_tactile.*``)."""
    g = dxgrip_geometry()
    fs = scenario.ft_sensor
    noise = [fs.noise_std_torque] * 3 + [fs.noise_std_force] * 3
    for k, side in enumerate(SIDES):
        weld = plant.GetJointByName(f"{side}_ft_weld", gripper)
        tare = _tare(plant, gripper, side)
        ft = builder.AddNamedSystem(f"{side}_ft", ForceTorqueSensor(
            plant, weld, bias=-tare + np.asarray(fs.bias, float), noise_std=noise,
            seed=fs.seed + k, period_s=scenario.plant_config.time_step))
        builder.Connect(plant.get_reaction_forces_output_port(),
                        ft.get_reaction_forces_input_port())
        builder.ExportOutput(ft.get_wrench_output_port(), f"{side}_ft.wrench_S")
        if not tactile:
            continue
        sensor = builder.AddNamedSystem(f"{side}_tactile",
                                        IntrinsicTactileSensor(g.sensor_height))
        builder.Connect(ft.get_wrench_output_port(), sensor.get_wrench_input_port())
        for port in ("centroid_S", "normal_force", "tangential_force_S", "torsion",
                     "in_contact"):
            builder.ExportOutput(sensor.GetOutputPort(port), f"{side}_tactile.{port}")


def _AddJawCommand(builder, plant, gripper, scenario: StationScenario, *,
                   external_task: bool) -> JawCommand:
    """The :class:`JawCommand` driving the gripper's desired state, its offset and pad angles
    from the scenario's task knots (or, with ``external_task``, exported inputs); its
    ``separation`` input is left to the caller."""
    jaw = builder.AddNamedSystem("jaw", JawCommand())
    if external_task:
        for port in ("offset", "pad_angles", "pad_rates", "offset_rate"):
            builder.ExportInput(jaw.GetInputPort(port), f"jaw.{port}")
    else:
        task = scenario.task
        offset = builder.AddNamedSystem("offset",
                                        TrajectorySource(task_trajectory(task, "offset")))
        pads = builder.AddNamedSystem("pads", PadTrajectory(task_trajectory(task, "upper_pad"),
                                                             task_trajectory(task, "lower_pad")))
        builder.Connect(offset.get_output_port(), jaw.GetInputPort("offset"))
        builder.Connect(pads.GetOutputPort("angles"), jaw.GetInputPort("pad_angles"))
        builder.Connect(pads.GetOutputPort("rates"), jaw.GetInputPort("pad_rates"))
        builder.ExportOutput(offset.get_output_port(), "jaw.offset")
    builder.Connect(jaw.GetOutputPort("desired_state"),
                    plant.get_desired_state_input_port(gripper))
    builder.ExportOutput(jaw.GetOutputPort("beyond_limits"), "jaw.beyond_limits")
    return jaw


def _ExportPlantOutputs(builder, plant) -> None:
    builder.ExportOutput(plant.get_state_output_port(), "plant.state")
    builder.ExportOutput(plant.get_contact_results_output_port(), "plant.contact_results")
    builder.ExportOutput(plant.get_body_poses_output_port(), "plant.body_poses")


@dataclass(frozen=True)
class ConveyorLayout:
    """Where mode C's contacts are, from the gripper's geometry (SI units, world frame W).

    Attributes
    ----------
    X_WM : RigidTransform
        The contact frame M of :mod:`drake_dxgrip.rim_rolling`: origin halfway between the
        centres of the two rims' contact lines, at the rims' lowest points; x along the pads'
        axis from the lower pad to the upper, z up.
    contact_spacing : float
        ``w``: between the contact lines' centres, the pads' separation plus a cover depth on
        each side (each rim's compliant collision cylinder is two cover depths wide, its
        centre one cover depth behind the pad's face; ``models/dxgrip2.sdf``).
    X_WP : RigidTransform
        The part's start pose: on the belt, its top face at the rims' lowest points.
    belt_top_z : float
        The belt's top surface at the start (the lift joint's default translation).
    """

    X_WM: RigidTransform
    contact_spacing: float
    X_WP: RigidTransform
    belt_top_z: float


def conveyor_layout(scenario: StationScenario) -> ConveyorLayout:
    """The mode C layout of ``scenario`` (which has a ``conveyor``).

    Raises
    ------
    ScenarioError
        If a contact line would not lie on the part's top face at the start (it must, whole),
        naming the line's reach and the part's.
    """
    c = scenario.conveyor
    g = dxgrip_geometry()
    R_WF = RollPitchYaw(np.radians(scenario.R_WF_rpy_deg)).ToRotationMatrix()
    p_FPu, p_FPl = jaw_positions(*crank_angles_for(c.separation, 0.0))
    x_F, z_F = R_WF.matrix()[:, 0], R_WF.matrix()[:, 2]
    depth = g.cover_thickness
    w = c.separation + 2.0 * depth
    # The lowest rim points of both pads, moved along the axis to the lines' centres.
    p_WU = R_WF @ p_FPu + g.pad_radius * x_F + depth * z_F
    p_WL = R_WF @ p_FPl + g.pad_radius * x_F - depth * z_F
    z_M = np.array([0.0, 0.0, 1.0])
    y_M = np.cross(z_M, z_F)
    R_WM = RotationMatrix(np.column_stack([z_F, y_M, z_M]))
    X_WM = RigidTransform(R_WM, 0.5 * (p_WU + p_WL))
    part = parse_part_spec(c.part)
    # Each line spans [w/2 - depth, w/2 + depth] along x_M from M's origin, at y = 0.
    yaw = np.radians(c.yaw_deg)
    p_MP = np.array([c.p_MP[0], c.p_MP[1], -0.5 * part.thickness])
    R_MP = RotationMatrix.MakeZRotation(yaw)
    for sign, side in ((1.0, "upper"), (-1.0, "lower")):
        for reach in (0.5 * w - depth, 0.5 * w + depth):
            p_Pend = R_MP.inverse() @ (np.array([sign * reach, 0.0, 0.0]) - p_MP)
            if part.kind == "box":
                inside = all(abs(p_Pend[i]) <= 0.5 * part.dimensions[i] for i in (0, 1))
            else:
                inside = np.hypot(p_Pend[0], p_Pend[1]) <= part.dimensions[0]
            if not inside:
                raise ScenarioError(
                    f"scenario field 'conveyor': the {side} pad's contact line reaches "
                    f"{reach * 1e3:.3g} mm from the middle along the pads' axis (separation "
                    f"{c.separation * 1e3:.3g} mm plus the {2 * depth * 1e3:.3g} mm wide rim), "
                    f"off the part {c.part} at p_MP {c.p_MP} m, yaw {c.yaw_deg} deg: give a "
                    f"longer part, a smaller separation or a centred part")
    X_WP = X_WM @ RigidTransform(R_MP, p_MP)
    return ConveyorLayout(X_WM=X_WM, contact_spacing=w, X_WP=X_WP,
                          belt_top_z=float(X_WM.translation()[2] - part.thickness))


def MakeConveyorStation(scenario: StationScenario, meshcat=None):
    """Build the mode C station Diagram: the gripper pointing down (jaws held at
    ``conveyor.separation``, no grasp controller; offset and pad angles from the task's knots),
    the conveyor (:func:`~drake_dxgrip.conveyor.AddConveyor`: the lift's force ramped up to
    the weights plus ``press_force`` over ``press_time``, the belt moving at ``belt_speed``
    from then on) and the part (:func:`~drake_dxgrip.conveyor.AddFlatPart`) on it, its top
    face touching both rims (:func:`conveyor_layout`).

    Exported ports: ``plant.state``, ``plant.contact_results``, ``plant.body_poses``,
    ``{upper,lower}_ft.wrench_S`` (the intrinsic tactile sensors are left out: they assume
    contact on the pads' faces, not their rims), ``jaw.offset``, ``jaw.beyond_limits``.

    Returns
    -------
    Diagram
        Named ``dxgrip_conveyor_station``; subsystems ``plant``, ``scene_graph``,
        ``{upper,lower}_ft``, ``jaw``, ``offset``, ``pads``, ``separation``, ``lift_force``,
        ``belt_motion``.

    Raises
    ------
    ScenarioError
        For a scenario without a conveyor, or a layout whose contacts miss the part.
    """
    validate_station_scenario(scenario)
    c = scenario.conveyor
    if c is None:
        raise ScenarioError("the scenario has no conveyor: build a grasp with MakeDxGripStation")
    layout = conveyor_layout(scenario)
    builder = DiagramBuilder()
    plant, parser, gripper, _ = _AddGripper(builder, scenario, c.separation, 0.0)
    conveyor = AddConveyor(plant, parser)
    part_instance = AddFlatPart(plant, c.part, mass=c.part_mass)
    plant.Finalize()
    plant.GetJointByName("lift_joint", conveyor).set_default_translation(layout.belt_top_z)
    part = plant.GetBodyByName("part", part_instance)
    plant.SetDefaultFloatingBaseBodyPose(part, layout.X_WP)

    _AddForceTorqueSensors(builder, plant, gripper, scenario, tactile=False)
    jaw = _AddJawCommand(builder, plant, gripper, scenario, external_task=False)
    separation = builder.AddNamedSystem("separation", ConstantVectorSource([c.separation]))
    builder.Connect(separation.get_output_port(), jaw.GetInputPort("separation"))
    # The lift's force: the weights it carries, plus the press force ramped up from 0.
    weight = -plant.gravity_field().gravity_vector()[2] * sum(
        plant.GetBodyByName(name).default_mass() for name in ("lift", "belt", "part"))
    end = max(scenario.duration, c.press_time) + 1.0
    force = PiecewisePolynomial.FirstOrderHold(
        [0.0, c.press_time, end], [[weight, weight + c.press_force, weight + c.press_force],
                                   [0.0, 0.0, 0.0]])
    lift = builder.AddNamedSystem("lift_force", TrajectorySource(force))
    builder.Connect(lift.get_output_port(), plant.get_actuation_input_port(conveyor))
    # The belt's position (and rate): still until press_time, then at belt_speed.
    belt = PiecewisePolynomial.FirstOrderHold(
        [0.0, c.press_time, end],
        [[0.0, 0.0, 0.0], [0.0, 0.0, c.belt_speed * (end - c.press_time)]])
    motion = builder.AddNamedSystem("belt_motion", TrajectorySource(
        belt, output_derivative_order=1))
    builder.Connect(motion.get_output_port(), plant.get_desired_state_input_port(conveyor))
    _ExportPlantOutputs(builder, plant)
    if meshcat is not None:
        ApplyVisualizationConfig(scenario.visualization, builder, meshcat=meshcat)
    diagram = builder.Build()
    diagram.set_name("dxgrip_conveyor_station")
    return diagram


def _tare(plant, gripper, side) -> np.ndarray:
    """The static wrench (at S, in S) of the bodies the ``side`` sensor carries (its tool
    side and the pad), at the default configuration: the sensor is tared for it.  Constant,
    since the jaws keep the flange's orientation and the pads' centres of mass lie on their
    axes."""
    context = plant.CreateDefaultContext()
    sensor = plant.GetBodyByName(f"{side}_ft_sensor", gripper)
    X_WS = plant.EvalBodyPoseInWorld(context, sensor)
    g_W = plant.gravity_field().gravity_vector()
    wrench = np.zeros(6)
    carried = [sensor] + [plant.get_body(b) for b in plant.GetBodiesKinematicallyAffectedBy(
        [plant.GetJointByName(f"{side}_pad_joint", gripper).index()])]
    for body in {b.index(): b for b in carried}.values():
        m = body.default_mass()
        p_WBcm = plant.EvalBodyPoseInWorld(context, body) @ \
            body.default_com()
        p_SBcm_S = X_WS.inverse() @ p_WBcm
        f_S = X_WS.rotation().inverse() @ (m * g_W)
        wrench += np.concatenate([np.cross(p_SBcm_S, f_S), f_S])
    return wrench


def station_plant(diagram):
    """The station's MultibodyPlant."""
    return diagram.GetSubsystemByName("plant")


def AddShapeReconstructor(builder, station, sink=None, *, use_tactile: bool = False,
                          **options) -> ShapeReconstructor:
    """Add a :class:`~drake_dxgrip.systems.shape_reconstructor.ShapeReconstructor` named
    ``reconstructor`` to ``builder`` and feed it from ``station`` (a station Diagram already
    added to ``builder``): the plant's state, and the contact results or, with
    ``use_tactile``, the tactile centroids and normal forces; the grasp force is the lower
    pad's tactile normal force.  ``options`` go to the reconstructor (``period`` defaults to
    the plant's time step)."""
    plant = station.GetSubsystemByName("plant")
    options.setdefault("period", plant.time_step() or 3e-3)
    recon = builder.AddNamedSystem("reconstructor", ShapeReconstructor(
        plant, sink, use_tactile=use_tactile, **options))
    builder.Connect(station.GetOutputPort("plant.state"), recon.get_state_input_port())
    if use_tactile:
        for side in SIDES:
            builder.Connect(station.GetOutputPort(f"{side}_tactile.centroid_S"),
                            recon.get_centroid_input_port(side))
            builder.Connect(station.GetOutputPort(f"{side}_tactile.normal_force"),
                            recon.GetInputPort(f"{side}_normal_force"))
    else:
        builder.Connect(station.GetOutputPort("plant.contact_results"),
                        recon.get_contact_results_input_port())
    builder.Connect(station.GetOutputPort("lower_tactile.normal_force"),
                    recon.get_normal_force_input_port())
    return recon


def export_all_outputs(builder, system, prefix: str = "") -> None:
    """Export every output port of ``system`` as ``prefix + name``."""
    for i in range(system.num_output_ports()):
        port = system.get_output_port(i)
        builder.ExportOutput(port, prefix + port.get_name())


def MakeExplorationDiagram(scenario: StationScenario, sink=None, meshcat=None):
    """The station explored by the figure-eight gait, with a shape reconstructor attached.

    Everything follows ``scenario.exploration``: the contact source (``contacts``), the gait
    (:class:`~drake_dxgrip.systems.exploration_gait.ExplorationController`, seeded with
    ``seed``, driving the station's external jaw offset and pad inputs from the tactile
    centroids; with ``gait: directed`` a
    :class:`~drake_dxgrip.systems.sweep_planner.SweepPlanner` named ``sweep_planner``, fed the
    plant's state and the reconstructor's pose estimate and samples, chooses every
    figure-eight's orientation), and the reconstructor's start time, degree, smoothness,
    regularization and weighting.

    Parameters
    ----------
    scenario : StationScenario
    sink : object with ``add(points_E)``, optional
        Receives the reconstructor's samples (e.g. a
        :class:`~drake_dxgrip.systems.shape_reconstructor.SampleRecorder`).
    meshcat : Meshcat, optional

    Returns
    -------
    Diagram
        Named ``dxgrip_exploration``; subsystems ``station``, ``explorer`` and
        ``reconstructor``.  The station's ports are exported under their own names, the
        reconstructor's as ``reconstructor.{port}``, the gait's path point as
        ``explorer.path_point_P``.
    """
    e = scenario.exploration
    period = scenario.plant_config.time_step or 3e-3
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeDxGripStation(
        scenario, meshcat, external_task=True))
    controller = builder.AddNamedSystem("explorer", ExplorationController(
        period=period, seed=e.seed, speed=e.speed, sweep_radius=e.sweep_radius,
        loops_per_sweep=e.loops_per_sweep, turn_rate=e.turn_rate,
        turn_acceleration=e.turn_acceleration, start_time=e.start_time))
    for side in SIDES:
        builder.Connect(station.GetOutputPort(f"{side}_tactile.centroid_S"),
                        controller.GetInputPort(f"{side}_centroid_S"))
    for port in ("offset", "pad_angles", "pad_rates"):
        builder.Connect(controller.GetOutputPort(port), station.GetInputPort(f"jaw.{port}"))
    builder.ExportOutput(controller.GetOutputPort("path_point_P"), "explorer.path_point_P")
    planner = None
    if e.gait == "directed":  # every figure-eight's orientation chosen from what is known
        planner = builder.AddNamedSystem("sweep_planner", SweepPlanner(
            station.GetSubsystemByName("plant"), sink, lobe_radius=0.5 * e.sweep_radius,
            degree=e.degree, smoothness_order=e.smoothness_order,
            regularization=check_regularization(e.regularization), weighting=e.weighting))
        builder.Connect(station.GetOutputPort("plant.state"), planner.GetInputPort("state"))
        builder.Connect(planner.GetOutputPort("sweep_orientation"),
                        controller.GetInputPort("sweep_orientation"))
        sink = planner
    recon = AddShapeReconstructor(
        builder, station, sink, use_tactile=e.contacts == "tactile",
        period=period * e.update_steps, sample_every=e.sample_steps,
        start_time=e.start_time, degree=e.degree, smoothness_order=e.smoothness_order,
        regularization=check_regularization(e.regularization), weighting=e.weighting,
        centre_correction=e.centre_correction)
    if planner is not None:
        builder.Connect(recon.GetOutputPort("estimated_pose"),
                        planner.GetInputPort("estimated_pose"))
    export_all_outputs(builder, station)
    export_all_outputs(builder, recon, "reconstructor.")
    diagram = builder.Build()
    diagram.set_name("dxgrip_exploration")
    return diagram
