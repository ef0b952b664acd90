"""The DxGrip-II station: the gripper, an object, sensors and controllers in one Drake Diagram.

:func:`MakeDxGripStation` builds, from a :class:`StationScenario`, a Diagram holding

- the MultibodyPlant (discrete, SAP) and SceneGraph of the gripper (``models/dxgrip2.sdf``,
  flange welded at ``flange_rpy_deg``) and a free object (:mod:`drake_dxgrip.objects`);
- a :class:`~drake_dxgrip.sensors.ForceTorqueSensor` and an
  :class:`~drake_dxgrip.sensors.IntrinsicTactileSensor` per jaw, tared for the weight of the
  pad side (constant: the jaws never turn);
- the :class:`~drake_dxgrip.controllers.GraspForceController` closing the jaws in guarded mode
  and holding the grasp force, the smaller of the two pads' normal forces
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
``grasp.separation``, ``grasp.mode``, ``grasp.grasp_lost``, ``grasp.squeeze``, ``jaw.offset``,
``jaw.beyond_limits``.  With ``external_task=True`` the jaw offset and pad angles are inputs
instead: ``jaw.offset``, ``jaw.pad_angles``, ``jaw.pad_rates`` (optional).
"""

# No ``from __future__ import annotations``: yaml_load_typed reads field types at run time.

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial
from pydrake.visualization import ApplyVisualizationConfig, VisualizationConfig

from drake_dxgrip.controllers import GraspForceController, GraspForceParams, SqueezeForce
from drake_dxgrip.errors import DxGripError, ScenarioError
from drake_dxgrip.explore import parse_regularization
from drake_dxgrip.gripper import (
    SIDES,
    add_dxgrip,
    crank_angles_for,
    cranks_within_limits,
    dxgrip_geometry,
    jaw_positions,
)
from drake_dxgrip.objects import ObjectModelError, add_object, parse_object_spec
from drake_dxgrip.reconstruction import check_weighting
from drake_dxgrip.resources import models_path
from drake_dxgrip.sensors import ForceTorqueSensor, IntrinsicTactileSensor


def _default_plant_config():
    # 3 ms steps: with the pads' 8 mm meshes and a rigid object the station then runs at about
    # 3x real time while a rolled sphere turns within 1.1 % of d / (2 r) (measured in
    # benchmarks/bench_station.py; 1 ms is 0.4x at 0.4 %).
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
    # The figure-eight gait (drake_dxgrip.explorer.ExplorationController): contact speed on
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


@dataclass
class StationScenario:
    """A DxGrip-II simulation: Drake's configs under their own names, then the station's."""

    # The MultibodyPlant (discrete SAP: the linkages are closed by coupler constraints).
    plant_config: MultibodyPlantConfig = field(default_factory=_default_plant_config)
    # The Simulator (integration, target real-time rate, publishing).
    simulator_config: SimulatorConfig = field(default_factory=SimulatorConfig)
    # Meshcat visualization (used when a Meshcat is given).
    visualization: VisualizationConfig = field(default_factory=VisualizationConfig)
    # The object: sphere:R, ellipsoid:A,B,C, cone_sphere, harmonics:PATH.npz, mesh:PATH (m).
    object: str = "sphere:0.025"
    # Object mass, kg.
    object_mass: float = 0.1
    # Edge length of the object's hydroelastic mesh (Drake's mesh_resolution_hint), metres;
    # coarser is faster (contact cost grows with the contact surface's faces): 6 mm keeps a
    # 5 cm sphere's roll within about 1 % of the kinematics at about 3x real time.  None:
    # a sixth of the object's bounding radius.
    object_resolution_hint: float | None = 0.006
    # The object's hydroelastic model: "rigid" (the default: only the rubber pads deform, as
    # with a plastic or metal part, and contact against a rigid surface mesh is cheaper) or
    # "compliant" (10 MPa).
    object_compliance: str = "rigid"
    # Object orientation at the start (Drake RollPitchYaw of R_FO, degrees), centred
    # between the pads.
    object_rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Flange orientation in the world (RollPitchYaw, degrees).  [90, 0, 0] turns the jaw
    # normals horizontal, so that friction, not the lower pad, holds the object up.
    flange_rpy_deg: list[float] = field(default_factory=lambda: [90.0, 0.0, 0.0])
    # Grasp-force regulation (guarded closing, then the grasp force).
    grasp: GraspForceParams = field(default_factory=GraspForceParams)
    # Jaw offset and pad-angle knots.
    task: TaskSpec = field(default_factory=TaskSpec)
    # Force/torque sensor noise and bias.
    ft_sensor: ForceTorqueSpec = field(default_factory=ForceTorqueSpec)
    # Simulated time, seconds.
    duration_s: float = 2.0
    # Exploration and reconstruction (dxgrip explore).
    exploration: ExplorationSpec = field(default_factory=ExplorationSpec)


def load_station_scenario(filename=None, *, name=None, text=None) -> StationScenario:
    """Load a :class:`StationScenario` from a YAML file (optionally the entry ``name`` of a file
    of named scenarios) and/or YAML texts (a string or a list, applied in order) merged over
    it, as Drake's hardware_sim does; errors name the field."""
    scenario = StationScenario()
    texts = [text] if isinstance(text, str) else list(text or [])
    try:
        if filename is not None:
            scenario = yaml_load_typed(schema=StationScenario, filename=str(filename),
                                       child_name=name, defaults=scenario)
        for layer in texts:
            if layer:
                scenario = yaml_load_typed(schema=StationScenario, data=layer,
                                           defaults=scenario)
    except (RuntimeError, ValueError, TypeError, AssertionError) as exc:
        where = f"scenario {name!r} of {filename}" if name else (filename or "scenario text")
        raise ScenarioError(f"{where}: {exc}") from exc
    _validate(scenario)
    return scenario


def named_station_scenarios() -> list:
    """Names of the scenarios in ``models/scenarios/station.yaml``."""
    from pydrake.common.yaml import yaml_load

    return list(yaml_load(filename=str(models_path("scenarios", "station.yaml"))).keys())


def load_named_station_scenario(name: str, text=None) -> StationScenario:
    """A scenario of ``models/scenarios/station.yaml`` by name, with ``text`` merged over it."""
    names = named_station_scenarios()
    if name not in names:
        raise ScenarioError(f"no station scenario named {name!r}; the named ones are {names}")
    return load_station_scenario(models_path("scenarios", "station.yaml"), name=name, text=text)


def _validate(s: StationScenario):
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
    if not s.duration_s > 0:
        raise ScenarioError(f"scenario field 'duration_s' must be positive, got {s.duration_s}")
    for key in ("object_rpy_deg", "flange_rpy_deg"):
        if len(getattr(s, key)) != 3:
            raise ScenarioError(f"scenario field '{key}' needs 3 angles, got {getattr(s, key)}")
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
        parse_regularization(e.regularization)
    except DxGripError as exc:
        raise ScenarioError(f"scenario field 'exploration.regularization': {exc}") from exc
    try:
        check_weighting(e.weighting)
    except DxGripError as exc:
        raise ScenarioError(f"scenario field 'exploration.weighting': {exc}") from exc
    if not (e.speed > 0 and e.sweep_radius > 0 and e.loops_per_sweep >= 1
            and e.start_time >= 0 and e.degree >= 0 and e.turn_rate > 0
            and e.turn_acceleration > 0):
        raise ScenarioError(f"scenario field 'exploration' needs speed, sweep_radius, "
                            f"turn_rate, turn_acceleration > 0, loops_per_sweep >= 1, "
                            f"start_time >= 0, degree >= 0; got {e}")
    try:
        s.grasp.validate()
    except DxGripError as exc:
        raise ScenarioError(f"scenario field 'grasp': {exc}") from exc


def _knots(task: TaskSpec, key: str):
    values = getattr(task, key)
    if not task.times or not values:
        return PiecewisePolynomial(np.zeros((1, 1)))
    times = np.asarray(task.times, float)
    if len(times) == 1:
        return PiecewisePolynomial(np.array([[values[0]]]))
    return PiecewisePolynomial.FirstOrderHold(times, np.asarray(values, float)[None, :])


class JawCommand(LeafSystem):
    """Jaw separation and offset, and pad angles, to the gripper's desired state.

    .. pydrake_system::

        name: JawCommand
        input_ports:
        - separation
        - offset
        - pad_angles
        - pad_rates (optional)
        output_ports:
        - desired_state
        - beyond_limits

    ``separation`` (1,) and ``offset`` (1,) metres; ``pad_angles`` (2,) radians and
    ``pad_rates`` (2,) rad/s of the upper and lower pads, both about the flange's z axis (the
    lower pad's outward normal; the upper pad's joint axis is reversed, so its joint angle is
    the negated value); unconnected rates are zero.  ``desired_state`` (8,) in the order of
    :data:`drake_dxgrip.gripper.ACTUATOR_NAMES`, positions then velocities (crank rates 0:
    the actuators' PD then damps the cranks).  A separation and offset that need a crank
    outside its joint range (say, the squeeze closing the jaws at a large offset on an object
    that slipped out) are passed on as they are: the cranks' hard stops hold them, as on the
    real gripper, and ``beyond_limits`` (1,) is 1 while that lasts (0 otherwise).  A pair beyond
    the linkage's reach altogether raises :class:`~drake_dxgrip.errors.GripperError`.
    """

    def __init__(self):
        super().__init__()
        self._sep = self.DeclareVectorInputPort("separation", 1)
        self._off = self.DeclareVectorInputPort("offset", 1)
        self._angles = self.DeclareVectorInputPort("pad_angles", 2)
        self._rates = self.DeclareVectorInputPort("pad_rates", 2)
        self.DeclareVectorOutputPort("desired_state", 8, self._calc)
        self.DeclareVectorOutputPort(
            "beyond_limits", 1,
            lambda c, out: out.SetFromVector([float(not cranks_within_limits(*self._cranks(c)))]))

    def _cranks(self, context):
        return crank_angles_for(self._sep.Eval(context)[0], self._off.Eval(context)[0],
                                within_limits=False)

    def _calc(self, context, out):
        q_u, q_l = self._cranks(context)
        a_u, a_l = self._angles.Eval(context)
        w_u, w_l = self._rates.Eval(context) if self._rates.HasValue(context) else (0.0, 0.0)
        out.SetFromVector([q_u, q_l, -a_u, a_l, 0.0, 0.0, -w_u, w_l])


class _PadTrajectory(LeafSystem):
    """Pad angles (2,) and rates (2,) about the flange's z axis from two PiecewisePolynomials."""

    def __init__(self, upper, lower):
        super().__init__()
        angles, rates = (upper, lower), (upper.derivative(), lower.derivative())
        self.DeclareVectorOutputPort("angles", 2, lambda c, out: out.SetFromVector(
            [float(tr.value(c.get_time())[0, 0]) for tr in angles]))
        self.DeclareVectorOutputPort("rates", 2, lambda c, out: out.SetFromVector(
            [float(tr.value(c.get_time())[0, 0]) for tr in rates]))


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
    _validate(scenario)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    parser = Parser(plant)
    X_WF = RigidTransform(RollPitchYaw(np.radians(scenario.flange_rpy_deg)), np.zeros(3))
    gripper = add_dxgrip(plant, parser, X_WF)
    # Start at the grasp controller's initial separation and the task's initial offset, so
    # that nothing moves (or loads the sensors) before the controller does.
    offset0 = scenario.task.offset[0] if scenario.task.offset else 0.0
    q0 = crank_angles_for(scenario.grasp.initial_separation, offset0)
    for side, q in zip(SIDES, q0):
        plant.GetJointByName(f"{side}_crank_joint", gripper).set_default_angle(q)
        plant.GetJointByName(f"{side}_jaw_joint", gripper).set_default_angle(-q)
    directory = Path(object_directory or tempfile.mkdtemp(prefix="dxgrip_object_"))
    spec = parse_object_spec(scenario.object)
    # The object's own SAP relaxation time is 0: the pads' (2 ms) is the pair's dissipation.
    # Left unset, Drake's 0.1 s default would be added to it and damp rolling (a 4-5 %
    # tangential couple and a millimetre of centre-of-pressure shift, found by notebook 03).
    obj = add_object(plant, spec, directory, mass=scenario.object_mass,
                     resolution_hint=scenario.object_resolution_hint,
                     rigid=scenario.object_compliance == "rigid", relaxation_time=0.0)
    plant.Finalize()
    object_body = plant.GetBodyByName("object", obj)
    # Start the object centred between the pads at the default (open) jaw configuration.
    g = dxgrip_geometry()
    q_u = plant.GetJointByName("upper_crank_joint", gripper).get_default_angle()
    q_l = plant.GetJointByName("lower_crank_joint", gripper).get_default_angle()
    p_FPu, p_FPl = jaw_positions(q_u, q_l)
    X_FO = RigidTransform(RollPitchYaw(np.radians(scenario.object_rpy_deg)),
                          0.5 * (p_FPu + p_FPl))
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

    grasp = builder.AddNamedSystem("grasp", GraspForceController(scenario.grasp))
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
        pads = builder.AddNamedSystem("pads", _PadTrajectory(_knots(scenario.task, "upper_pad"),
                                                             _knots(scenario.task, "lower_pad")))
        builder.Connect(offset.get_output_port(), jaw.GetInputPort("offset"))
        builder.Connect(pads.GetOutputPort("angles"), jaw.GetInputPort("pad_angles"))
        builder.Connect(pads.GetOutputPort("rates"), jaw.GetInputPort("pad_rates"))
        builder.ExportOutput(offset.get_output_port(), "jaw.offset")
    builder.Connect(jaw.GetOutputPort("desired_state"),
                    plant.get_desired_state_input_port(gripper))
    builder.ExportOutput(jaw.GetOutputPort("beyond_limits"), "jaw.beyond_limits")
    for port in ("separation", "mode", "grasp_lost"):
        builder.ExportOutput(grasp.GetOutputPort(port), f"grasp.{port}")
    builder.ExportOutput(plant.get_state_output_port(), "plant.state")
    builder.ExportOutput(plant.get_contact_results_output_port(), "plant.contact_results")
    builder.ExportOutput(plant.get_body_poses_output_port(), "plant.body_poses")
    if meshcat is not None:
        ApplyVisualizationConfig(scenario.visualization, builder, meshcat=meshcat)
    diagram = builder.Build()
    diagram.set_name("dxgrip_station")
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


def measure_roll(scenario: StationScenario) -> dict:
    """Simulate a rolling scenario (a sphere, pads shifted by the task's offset knots) and
    measure it against the kinematics: the relative pad displacement ``d`` (m, as it really
    happened), the sphere's rotation (rad) and ``d / (2 r)``, and the real-time rate.

    The rotation and ``d`` are taken from ``task.times[0] - 0.05`` s (grasped, before the
    shift) to ``duration_s``.
    """
    import time

    from pydrake.systems.analysis import Simulator

    spec = parse_object_spec(scenario.object)
    if spec.kind != "sphere" or not scenario.task.times:
        raise ScenarioError("measure_roll needs a sphere and task knots for the jaw offset, got "
                            f"object {scenario.object!r} and {len(scenario.task.times)} knots")
    diagram = MakeDxGripStation(scenario)
    simulator = Simulator(diagram)
    plant = station_plant(diagram)
    context = plant.GetMyContextFromRoot(simulator.get_context())

    def poses():
        return [plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(b))
                for b in ("object", "upper_pad", "lower_pad")]

    wall = time.perf_counter()
    simulator.AdvanceTo(scenario.task.times[0] - 0.05)
    a = poses()
    simulator.AdvanceTo(scenario.duration_s)
    wall = time.perf_counter() - wall
    b = poses()
    d = float(np.linalg.norm((b[1].translation() - a[1].translation())
                             - (b[2].translation() - a[2].translation())))
    angle = float((a[0].rotation().inverse() @ b[0].rotation()).ToAngleAxis().angle())
    return {"pad_shift_m": d, "rotation_rad": angle,
            "expected_rotation_rad": d / (2.0 * spec.parameters[0]),
            "realtime_rate": scenario.duration_s / wall}

