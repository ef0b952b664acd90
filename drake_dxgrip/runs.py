"""Runs of the station: the one place where a ``Simulator`` is made and the scenario's
``simulator_config`` applied (:func:`make_simulator`, :func:`advance`).

- :func:`simulate`: the station as the scenario says (``dxgrip simulate``);
- :func:`measure_roll`: a sphere rolled by the jaw offset, against the kinematics;
- :func:`run_exploration`: closed-loop exploration and the shape fit (``dxgrip explore``),
  evaluated against the true object.

Units are SI (metres, radians, seconds).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import EventStatus

from drake_dxgrip.errors import ExplorationError, ReconstructionError, ScenarioError
from drake_dxgrip.objects import parse_object_spec
from drake_dxgrip.reconstruction import FitResult, check_regularization
from drake_dxgrip.reconstruction.evaluation import evaluate_reconstruction, reconstruction_mesh
from drake_dxgrip.scenario import StationScenario
from drake_dxgrip.station import MakeDxGripStation, MakeExplorationDiagram, station_plant
from drake_dxgrip.systems.shape_reconstructor import SampleRecorder

#: Bodies whose world poses :func:`simulate` reports.
REPORTED_BODIES = ("object", "upper_pad", "lower_pad")


def make_simulator(diagram, scenario: StationScenario, context=None) -> Simulator:
    """A ``Simulator`` of ``diagram`` (optionally on ``context``) with the scenario's
    ``simulator_config`` applied, initialised."""
    simulator = Simulator(diagram, context) if context is not None else Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    simulator.Initialize()
    return simulator


def advance(simulator: Simulator, until: float, *, chunk: float = 0.05,
            progress: Callable[[float, float], None] | None = None,
            after_chunk: Callable[[float], bool] | None = None) -> float:
    """Advance ``simulator`` to ``until`` seconds in chunks of ``chunk`` s, calling
    ``progress(t, until)`` and ``after_chunk(t)`` after each (which stops the run early by
    returning True); a monitor's termination also stops it.  Returns the time reached."""
    context = simulator.get_context()
    t = context.get_time()
    while t < until - 1e-12:
        status = simulator.AdvanceTo(min(until, t + chunk))
        t = context.get_time()
        if progress is not None:
            progress(t, until)
        stop = after_chunk is not None and after_chunk(t)
        if stop or status.reason() == status.ReturnReason.kReachedTerminationCondition:
            break
    return t


class _Recording:
    """Records the run in ``meshcat`` (if given) for an HTML replay."""

    def __init__(self, meshcat):
        self.meshcat = meshcat

    def __enter__(self):
        if self.meshcat is not None:
            self.meshcat.StartRecording()
        return self

    def __exit__(self, *exc):
        if self.meshcat is not None:
            self.meshcat.StopRecording()
            self.meshcat.PublishRecording()
        return False


def _world_poses(plant, plant_context) -> dict:
    return {b: plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName(b))
            for b in REPORTED_BODIES}


# --------------------------------------------------------------------------- simulate


@dataclass
class SimulationResult:
    """What :func:`simulate` measured (SI units)."""

    # Simulated and wall-clock seconds.
    sim_time: float
    wall_time: float
    # The grasp controller's mode at the end (0 closing, 1 holding, 2 lost).
    grasp_mode: float
    # When the grasp was first reported lost, None if never.
    grasp_lost_at: float | None
    # The lower pad's normal force at the end, N.
    grasp_force: float
    # World poses of REPORTED_BODIES at the start and the end.
    initial_poses: dict
    final_poses: dict

    @property
    def realtime_rate(self) -> float | None:
        return self.sim_time / self.wall_time if self.wall_time > 0 else None


def simulate(scenario: StationScenario, meshcat=None, *, record: bool = False,
             progress: Callable[[float, float], None] | None = None) -> SimulationResult:
    """Simulate the station of ``scenario`` for ``scenario.duration`` seconds (recorded in
    ``meshcat`` for a replay when ``record``)."""
    diagram = MakeDxGripStation(scenario, meshcat)
    simulator = make_simulator(diagram, scenario)
    context = simulator.get_context()
    plant = station_plant(diagram)
    plant_context = plant.GetMyContextFromRoot(context)
    initial = _world_poses(plant, plant_context)
    lost_port = diagram.GetOutputPort("grasp.grasp_lost")
    lost = []

    def check_lost(t):
        if not lost and lost_port.Eval(context)[0]:
            lost.append(t)
        return False

    wall = time.perf_counter()
    with _Recording(meshcat if record else None):
        advance(simulator, scenario.duration, progress=progress, after_chunk=check_lost)
    wall = time.perf_counter() - wall
    return SimulationResult(
        sim_time=context.get_time(), wall_time=wall,
        grasp_mode=float(diagram.GetOutputPort("grasp.mode").Eval(context)[0]),
        grasp_lost_at=lost[0] if lost else None,
        grasp_force=float(diagram.GetOutputPort("lower_tactile.normal_force").Eval(context)[0]),
        initial_poses=initial, final_poses=_world_poses(plant, plant_context))


def measure_roll(scenario: StationScenario) -> dict:
    """Simulate a rolling scenario (a sphere, pads shifted by the task's offset knots) and
    measure it against the kinematics: the relative pad displacement ``d`` (m, as it really
    happened), the sphere's rotation (rad) and ``d / (2 r)``, and the real-time rate.

    The rotation and ``d`` are taken from ``task.times[0] - 0.05`` s (grasped, before the
    shift) to ``duration``.
    """
    spec = parse_object_spec(scenario.object)
    if spec.kind != "sphere" or not scenario.task.times:
        raise ScenarioError("measure_roll needs a sphere and task knots for the jaw offset, got "
                            f"object {scenario.object!r} and {len(scenario.task.times)} knots")
    diagram = MakeDxGripStation(scenario)
    simulator = make_simulator(diagram, scenario)
    plant = station_plant(diagram)
    context = plant.GetMyContextFromRoot(simulator.get_context())

    def poses():
        return list(_world_poses(plant, context).values())

    wall = time.perf_counter()
    simulator.AdvanceTo(scenario.task.times[0] - 0.05)
    a = poses()
    simulator.AdvanceTo(scenario.duration)
    wall = time.perf_counter() - wall
    b = poses()
    d = float(np.linalg.norm((b[1].translation() - a[1].translation())
                             - (b[2].translation() - a[2].translation())))
    angle = float((a[0].rotation().inverse() @ b[0].rotation()).ToAngleAxis().angle())
    return {"pad_shift_m": d, "rotation_rad": angle,
            "expected_rotation_rad": d / (2.0 * spec.parameters[0]),
            "realtime_rate": scenario.duration / wall}



# --------------------------------------------------------------------------- explore


@dataclass
class ExplorationResult:
    """What :func:`run_exploration` measured (SI units)."""

    # The fit in the estimate's frame E (None if it could not be fitted: see fit_error).
    fit: FitResult | None
    # Why there is no fit (too few samples, too little coverage), or "".
    fit_error: str
    # Every sample, in E, metres (n, 3).
    points_E: np.ndarray
    # The estimate's frame in the object's, from the true pose at the estimate's start.
    X_OE: RigidTransform | None
    # Simulated seconds; the time the grasp was lost (None if it held).
    duration: float
    grasp_lost_at: float | None
    # Online coverage of the samples at the fit's degree.
    coverage: float
    # Final pose-estimate error, frames aligned: metres and radians.
    drift_position: float
    drift_angle: float
    # evaluate_reconstruction's figures ({} without a fit or a radial truth).
    accuracy: dict = field(default_factory=dict)
    # Wall-clock seconds and the real-time rate.
    wall_time: float = 0.0
    # The estimate's frame in the world at the end (where the robot believes the object is).
    X_WE: RigidTransform | None = None
    # (simulated time s, samples so far) every half second: samples per update vary (the
    # near-deepest contact-surface vertices), so a sample's index is not proportional to time.
    sample_history: list = field(default_factory=list)
    # When the jaw command first needed a crank beyond its joint range (held by the hard
    # stops, so the jaws lagged the command), None if never.
    jaw_beyond_limits_at: float | None = None

    @property
    def samples(self) -> int:
        return len(self.points_E)

    def summary(self) -> dict:
        """A JSON-ready summary."""
        out = {"samples": self.samples, "coverage": self.coverage,
               "duration_s": self.duration, "grasp_lost_at_s": self.grasp_lost_at,
               "jaw_beyond_limits_at_s": self.jaw_beyond_limits_at,
               "pose_drift_position_m": self.drift_position,
               "pose_drift_angle_rad": self.drift_angle,
               "wall_time_s": self.wall_time,
               "realtime_rate": self.duration / self.wall_time if self.wall_time else None,
               "fit_error": self.fit_error or None}
        if self.fit is not None:
            out.update({"degree": self.fit.degree, "regularization": self.fit.regularization,
                        "weighting": self.fit.weighting, "fit_count": self.fit.count,
                        "residual_rms_m": self.fit.residual_rms,
                        "fit_warnings": list(self.fit.warnings) or None})
        out.update(self.accuracy)
        return out



def run_exploration(scenario, *, duration: float | None = None, meshcat=None,
                    progress=None) -> ExplorationResult:
    """Simulate ``scenario`` with closed-loop exploration and fit the samples.

    Parameters
    ----------
    scenario : StationScenario
        Its ``exploration`` settings are used; ``duration`` overrides ``scenario.duration``.
    meshcat : Meshcat, optional
    progress : callable(done_s, total_s), optional

    Returns
    -------
    ExplorationResult
    """
    e = scenario.exploration
    total = float(scenario.duration if duration is None else duration)
    if not total > e.start_time:
        raise ExplorationError(f"duration {total} s must exceed the exploration's start "
                               f"{e.start_time} s")
    regularization = check_regularization(e.regularization)
    recorder = SampleRecorder()
    diagram = MakeExplorationDiagram(scenario, recorder, meshcat)
    simulator = make_simulator(diagram, scenario)
    context = simulator.get_context()
    station = diagram.GetSubsystemByName("station")
    plant = station.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)
    recon = diagram.GetSubsystemByName("reconstructor")
    recon_context = recon.GetMyContextFromRoot(context)
    body = plant.GetBodyByName("object")
    lost_port = diagram.GetOutputPort("grasp.grasp_lost")
    limits_port = diagram.GetOutputPort("jaw.beyond_limits")
    count_port = recon.GetOutputPort("sample_count")
    poses = {}
    lost = []
    beyond = []
    history = []

    def monitor(root):
        if math.isnan(recon.initial_time(recon_context)):
            poses[round(root.get_time(), 9)] = plant.EvalBodyPoseInWorld(plant_context, body)
        if not beyond and limits_port.Eval(root)[0] > 0.5:
            beyond.append(root.get_time())
        if lost_port.Eval(root)[0] > 0.5:
            lost.append(root.get_time())
            return EventStatus.ReachedTermination(diagram, "grasp lost")
        return EventStatus.Succeeded()

    def record_history(t):
        history.append((t, int(count_port.Eval(recon_context)[0])))
        return False

    simulator.set_monitor(monitor)
    start = time.perf_counter()
    with _Recording(meshcat):
        advance(simulator, total, chunk=0.5, progress=progress, after_chunk=record_history)
    wall = time.perf_counter() - start

    t0 = recon.initial_time(recon_context)
    X_OE = None
    drift = (float("nan"), float("nan"))
    X_WE = None
    if not math.isnan(t0):
        X_OE = poses[round(t0, 9)].inverse() @ recon.GetOutputPort(
            "initial_estimate").Eval(recon_context)
        X_WE = recon.GetOutputPort("estimated_pose").Eval(recon_context)
        X_WE_true = plant.EvalBodyPoseInWorld(plant_context, body) @ X_OE
        drift = (float(np.linalg.norm(X_WE.translation() - X_WE_true.translation())),
                 float((X_WE_true.rotation().inverse() @ X_WE.rotation()).ToAngleAxis()
                       .angle()))
    fit, fit_error, accuracy = None, "", {}
    online = recon.get_fit(recon_context)
    try:
        fit = online.solve(regularization, weighting=e.weighting)
    except ReconstructionError as exc:  # too few samples or too little coverage
        fit_error = str(exc)
    if fit is not None and X_OE is not None:
        try:
            accuracy = evaluate_reconstruction(fit, X_OE, scenario.object)
        except ExplorationError as exc:
            fit_error = str(exc)
    return ExplorationResult(fit=fit, fit_error=fit_error, points_E=recorder.points_E,
                             X_OE=X_OE, X_WE=X_WE, duration=context.get_time(),
                             grasp_lost_at=lost[0] if lost else None,
                             coverage=online.coverage(), drift_position=drift[0],
                             drift_angle=drift[1], accuracy=accuracy, wall_time=wall,
                             sample_history=history,
                             jaw_beyond_limits_at=beyond[0] if beyond else None)



def show_reconstruction(meshcat, result: ExplorationResult, path: str = "reconstruction"):
    """Draw the reconstruction in Meshcat where the robot believes the object is (at its
    final pose estimate ``X_WE X_EO``), translucent over the simulated object."""
    from pydrake.geometry import Rgba, SurfaceTriangle, TriangleSurfaceMesh

    if result.fit is None or result.X_OE is None or result.X_WE is None:
        raise ExplorationError(f"no reconstruction to show: {result.fit_error or 'no estimate'}")
    mesh = reconstruction_mesh(result.fit, result.X_OE, subdivisions=4)
    drake_mesh = TriangleSurfaceMesh([SurfaceTriangle(*map(int, f)) for f in mesh.faces],
                                     [np.asarray(v, float) for v in mesh.vertices])
    meshcat.SetObject(path, drake_mesh, Rgba(0.1, 0.5, 0.9, 0.45))
    meshcat.SetTransform(path, result.X_WE @ result.X_OE.inverse())


def save_reconstruction(path, result: ExplorationResult, scenario) -> None:
    """``.npz``: the fit's coefficients (in E), degree, regularization, smoothness order,
    coverage, ``X_OE`` (4 x 4), the samples in E, and the exploration settings."""
    if result.fit is None:
        raise ExplorationError(f"nothing to save: {result.fit_error}")
    np.savez(path, coefficients=result.fit.coefficients, degree=result.fit.degree,
             regularization=result.fit.regularization,
             smoothness_order=result.fit.smoothness_order, coverage=result.fit.coverage,
             X_OE=result.X_OE.GetAsMatrix4() if result.X_OE is not None else np.full((4, 4),
                                                                                     np.nan),
             points_E=result.points_E,
             settings=json.dumps({"object": scenario.object,
                                  **dataclasses.asdict(scenario.exploration)}))
