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
instead: ``jaw.offset``, ``jaw.pad_angles``, ``jaw.pad_rates`` (optional).
"""

import dataclasses
import shutil
import tempfile
import weakref
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial
from pydrake.visualization import ApplyVisualizationConfig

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


def _knots(task: TaskSpec, key: str):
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
        the exported input ports ``jaw.offset`` (1,) m, ``jaw.pad_angles`` (2,) rad and the
        optional ``jaw.pad_rates`` (2,) rad/s (e.g. from a closed-loop exploration
        controller).

    Returns
    -------
    Diagram
        Named ``dxgrip_station``; its subsystems are named ``plant``, ``scene_graph``,
        ``{upper,lower}_ft``, ``{upper,lower}_tactile``, ``grasp``, ``jaw``, ``offset``,
        ``pads``.
    """
    validate_station_scenario(scenario)
    start = grasp_start(scenario)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    parser = Parser(plant)
    X_WF = RigidTransform(RollPitchYaw(np.radians(scenario.R_WF_rpy_deg)), np.zeros(3))
    gripper = AddDxGrip(plant, parser, X_WF)
    # Start at the grasp's start separation and the task's initial offset, so that nothing
    # moves (or loads the sensors) before the controller does.
    offset0 = scenario.task.offset[0] if scenario.task.offset else 0.0
    q0 = crank_angles_for(start.separation, offset0)
    for side, q in zip(SIDES, q0):
        plant.GetJointByName(f"{side}_crank_joint", gripper).set_default_angle(q)
        plant.GetJointByName(f"{side}_jaw_joint", gripper).set_default_angle(-q)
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
    g = dxgrip_geometry()
    q_u = plant.GetJointByName("upper_crank_joint", gripper).get_default_angle()
    q_l = plant.GetJointByName("lower_crank_joint", gripper).get_default_angle()
    p_FPu, p_FPl = jaw_positions(q_u, q_l)
    X_FO = RigidTransform(RollPitchYaw(np.radians(scenario.R_FO_rpy_deg)),
                          0.5 * (p_FPu + p_FPl) + [0.0, 0.0, start.offset_z])
    plant.SetDefaultFloatingBaseBodyPose(object_body, X_WF @ X_FO)

    for k, side in enumerate(SIDES):
        weld = plant.GetJointByName(f"{side}_ft_weld", gripper)
        tare = _tare(plant, gripper, side)
        fs = scenario.ft_sensor
        noise = [fs.noise_std_torque] * 3 + [fs.noise_std_force] * 3
        ft = builder.AddNamedSystem(f"{side}_ft", ForceTorqueSensor(
            plant, weld, bias=-tare + np.asarray(fs.bias, float), noise_std=noise,
            seed=fs.seed + k, period_s=scenario.plant_config.time_step))
        builder.Connect(plant.get_reaction_forces_output_port(),
                        ft.get_reaction_forces_input_port())
        tactile = builder.AddNamedSystem(f"{side}_tactile",
                                         IntrinsicTactileSensor(g.sensor_height))
        builder.Connect(ft.get_wrench_output_port(), tactile.get_wrench_input_port())
        builder.ExportOutput(ft.get_wrench_output_port(), f"{side}_ft.wrench_S")
        for port in ("centroid_S", "normal_force", "tangential_force_S", "torsion",
                     "in_contact"):
            builder.ExportOutput(tactile.GetOutputPort(port), f"{side}_tactile.{port}")

    grasp = builder.AddNamedSystem("grasp", GraspForceController(
        dataclasses.replace(scenario.grasp, initial_separation=start.separation)))
    squeeze = builder.AddNamedSystem("squeeze", SqueezeForce())
    for side in SIDES:
        builder.Connect(builder.GetSubsystemByName(f"{side}_tactile").GetOutputPort("normal_force"),
                        squeeze.GetInputPort(f"{side}_normal_force"))
    builder.Connect(squeeze.get_output_port(), grasp.get_normal_force_input_port())
    builder.ExportOutput(squeeze.get_output_port(), "grasp.squeeze")
    jaw = builder.AddNamedSystem("jaw", JawCommand())
    builder.Connect(grasp.get_separation_output_port(), jaw.GetInputPort("separation"))
    if external_task:
        for port in ("offset", "pad_angles", "pad_rates"):
            builder.ExportInput(jaw.GetInputPort(port), f"jaw.{port}")
    else:
        offset = builder.AddNamedSystem("offset",
                                        TrajectorySource(_knots(scenario.task, "offset")))
        pads = builder.AddNamedSystem("pads", PadTrajectory(_knots(scenario.task, "upper_pad"),
                                                             _knots(scenario.task, "lower_pad")))
        builder.Connect(offset.get_output_port(), jaw.GetInputPort("offset"))
        builder.Connect(pads.GetOutputPort("angles"), jaw.GetInputPort("pad_angles"))
        builder.Connect(pads.GetOutputPort("rates"), jaw.GetInputPort("pad_rates"))
        builder.ExportOutput(offset.get_output_port(), "jaw.offset")
    builder.Connect(jaw.GetOutputPort("desired_state"),
                    plant.get_desired_state_input_port(gripper))
    builder.ExportOutput(jaw.GetOutputPort("beyond_limits"), "jaw.beyond_limits")
    for port in ("separation", "mode", "grasp_lost", "grasp_failed", "established_at",
                 "failed_at"):
        builder.ExportOutput(grasp.GetOutputPort(port), f"grasp.{port}")
    builder.ExportOutput(plant.get_state_output_port(), "plant.state")
    builder.ExportOutput(plant.get_contact_results_output_port(), "plant.contact_results")
    builder.ExportOutput(plant.get_body_poses_output_port(), "plant.body_poses")
    if meshcat is not None:
        ApplyVisualizationConfig(scenario.visualization, builder, meshcat=meshcat)
    diagram = builder.Build()
    diagram.set_name("dxgrip_station")
    if owned is not None:
        weakref.finalize(diagram, shutil.rmtree, str(owned), ignore_errors=True)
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
    centroids), and the reconstructor's start time, degree, smoothness, regularization and
    weighting.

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
    recon = AddShapeReconstructor(
        builder, station, sink, use_tactile=e.contacts == "tactile", period=period,
        start_time=e.start_time, degree=e.degree, smoothness_order=e.smoothness_order,
        regularization=check_regularization(e.regularization), weighting=e.weighting)
    export_all_outputs(builder, station)
    export_all_outputs(builder, recon, "reconstructor.")
    diagram = builder.Build()
    diagram.set_name("dxgrip_exploration")
    return diagram
