"""Runs of the station: the one place where a ``Simulator`` is made and the scenario's
``simulator_config`` applied (:func:`make_simulator`, :func:`advance`).

- :func:`simulate`: the station as the scenario says (``dxgrip simulate``);
- :func:`measure_roll`: a sphere rolled by the jaw offset, against the kinematics;
- :func:`run_exploration`: closed-loop exploration and the shape fit (``dxgrip explore``),
  evaluated against the true object.

Both runs promise a grasp: they refuse a scenario whose grasp cannot form before simulating
(:func:`~drake_dxgrip.scenario.check_grasp_can_form`, a ScenarioError), and report when it
was established, and a grasp that did not form (``grasp_failure``, naming the object's width
and the jaw opening; the run stops there).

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

from drake_dxgrip.errors import (
    ExplorationError,
    GripperError,
    ReconstructionError,
    ScenarioError,
)
from drake_dxgrip.objects import parse_object_spec
from drake_dxgrip.outputs import write_atomically
from drake_dxgrip.reconstruction import (
    FitResult,
    check_regularization,
    fit_spherical_harmonics,
)
from drake_dxgrip.reconstruction.evaluation import (
    evaluate_reconstruction,
    radial_errors,
    reconstruction_mesh,
)
from drake_dxgrip.scenario import GraspStart, StationScenario, check_grasp_can_form
from drake_dxgrip.station import MakeDxGripStation, MakeExplorationDiagram, station_plant
from drake_dxgrip.systems.shape_reconstructor import SampleRecorder
from drake_dxgrip.visualization import frame_station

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


class _MeshcatSession:
    """A run shown in ``meshcat`` (if given): the camera framed on the gripper and the object
    at the start (:func:`~drake_dxgrip.visualization.frame_station`), and, when ``record``,
    the run recorded and published as an animation (for the live viewer's replay controls
    and ``StaticHtml()``)."""

    def __init__(self, meshcat, plant, plant_context, *, record: bool = True):
        self.meshcat = meshcat
        self.record = record and meshcat is not None
        if meshcat is not None:
            frame_station(meshcat, plant, plant_context)

    def __enter__(self):
        if self.record:
            self.meshcat.StartRecording()
        return self

    def __exit__(self, *exc):
        if self.record:
            self.meshcat.StopRecording()
            self.meshcat.PublishRecording()
        return False


def _world_poses(plant, plant_context) -> dict:
    return {b: plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName(b))
            for b in REPORTED_BODIES}


class _EstimateLog:
    """The pose estimate at every sampling, for :func:`true_pose_error`: call it from a
    simulator monitor (every step; a reconstructor samples at most once per step)."""

    def __init__(self, recon, recon_context):
        self._recon, self._context = recon, recon_context
        self._count = recon.GetOutputPort("sample_count")
        self._pose = recon.GetOutputPort("estimated_pose")
        self._last = 0
        #: (samples so far, the estimate's time s, X_WE) after every sampling.
        self.entries: list[tuple[int, float, RigidTransform]] = []

    def __call__(self) -> None:
        count = int(self._count.Eval(self._context)[0])
        if count != self._last:
            self._last = count
            # A copy: Eval gives the output's cached value, which the next update overwrites.
            self.entries.append((count, self._recon.estimate_time(self._context),
                                 RigidTransform(self._pose.Eval(self._context))))


def true_pose_error(scenario, recorder: SampleRecorder, estimates: _EstimateLog,
                    poses: dict, X_OE: RigidTransform) -> float | None:
    """The rms radial error (relative) of the same fit of the same samples, each placed in
    E by the object's true pose at its time instead of the estimate's
    (``X_EO X_WO(t)^-1 X_WE(t) p_E``): what the exploration's coverage alone leaves, the
    rest of the error being the pose estimate's drift.  None when it cannot be told (a
    sampling the monitor did not see, no fit)."""
    e = scenario.exploration
    boundaries = np.cumsum(recorder.chunk_sizes).tolist()
    if not boundaries or boundaries != [n for n, _, _ in estimates.entries]:
        return None
    X_EO = X_OE.inverse()
    points = recorder.points_E
    placed, start = [], 0
    for stop, t, X_WE in estimates.entries:
        X_WO = poses.get(round(t, 9))
        if X_WO is None:
            return None
        X = X_EO @ X_WO.inverse() @ X_WE
        placed.append(points[start:stop] @ X.rotation().matrix().T + X.translation())
        start = stop
    try:
        fit = fit_spherical_harmonics(np.concatenate(placed), e.degree,
                                      check_regularization(e.regularization),
                                      e.smoothness_order, weighting=e.weighting)
        error, rho = radial_errors(fit, X_OE, scenario.object)
    except (ReconstructionError, ExplorationError):
        return None
    return float(np.sqrt(np.mean(error**2)) / np.mean(rho))


class _GraspWatch:
    """Watches the grasp from a simulator monitor: when it was established, failed (the run
    then stops) and was lost (the run stops there when ``stop_when_lost``); :meth:`failure`
    words a grasp that did not form.

    Lost means the controller's loss (the squeeze low for ``grasp.loss_duration``) or, once
    established, the object out of contact with a pad for as long (checked every
    :attr:`CONTACT_PERIOD` s): an object that slips out lets the jaws close on each other,
    and the pads then squeeze each other with the grasp force, which the force sensors
    cannot tell from a held object."""

    #: How often (s of simulated time) the contacts are checked.
    CONTACT_PERIOD = 0.01

    def __init__(self, diagram, plant, scenario: StationScenario, start: GraspStart, *,
                 stop_when_lost: bool):
        self.diagram, self.plant, self.scenario, self.start = diagram, plant, scenario, start
        self.stop_when_lost = stop_when_lost
        self._ports = {name: diagram.GetOutputPort(f"grasp.{name}") for name in (
            "established_at", "failed_at", "grasp_lost", "separation")}
        geometries = {name: set(plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name)))
                      for name in REPORTED_BODIES}
        self._object = geometries.pop("object")
        self._pads = {name.split("_")[0]: ids for name, ids in geometries.items()}
        self._next_check = -math.inf
        self._untouched_since = {side: None for side in self._pads}
        self.lost_at = None
        self.lost_reason = ""
        self.closed_to = None  # the commanded separation when the closing failed, m
        # Whether the object touched both pads when the controller saw the grasp
        # established (None: not yet seen), and when it did not (the pads met each other).
        self._confirmed = None
        self._unconfirmed_since = None
        self.empty_at = None

    def _value(self, name, root_context) -> float:
        return float(self._ports[name].Eval(root_context)[0])

    def _touched_pads(self, root_context) -> set:
        """The pads ("upper", "lower") the object is in contact with."""
        results = self.plant.get_contact_results_output_port().Eval(
            self.plant.GetMyContextFromRoot(root_context))
        pairs = [(c.contact_surface().id_M(), c.contact_surface().id_N()) for c in (
            results.hydroelastic_contact_info(i)
            for i in range(results.num_hydroelastic_contacts()))]
        pairs += [(c.point_pair().id_A, c.point_pair().id_B) for c in (
            results.point_pair_contact_info(i)
            for i in range(results.num_point_pair_contacts()))]
        touched = set()
        for a, b in pairs:
            for side, pad in self._pads.items():
                if (a in self._object and b in pad) or (b in self._object and a in pad):
                    touched.add(side)
        return touched

    def _lose(self, t: float, reason: str) -> None:
        if self.lost_at is None:
            self.lost_at, self.lost_reason = t, reason

    def __call__(self, root_context) -> EventStatus:
        t = root_context.get_time()
        if not math.isnan(self._value("failed_at", root_context)):
            self.closed_to = self._value("separation", root_context)
            return EventStatus.ReachedTermination(self.diagram, "grasp not established")
        if self._confirmed is None and not math.isnan(self._value("established_at",
                                                                   root_context)):
            # The squeeze reached the loss level: from the object, or from the pads closing
            # on each other without it?  The contacts are checked until the object touches
            # both pads, for up to grasp.loss_duration: a noisy squeeze (tactile sensing) can
            # reach the level a step before the plant's sampled contact results show both
            # contacts (they are those of the step before).
            if self._touched_pads(root_context) == set(self._pads):
                self._confirmed = True
            elif self._unconfirmed_since is None:
                self._unconfirmed_since = t
            elif t - self._unconfirmed_since >= self.scenario.grasp.loss_duration - 1e-9:
                self._confirmed = False
                self.empty_at = self._unconfirmed_since
                self.closed_to = self._value("separation", root_context)
                return EventStatus.ReachedTermination(self.diagram, "pads closed on nothing")
        grasp = self.scenario.grasp
        if self.lost_at is None and self._value("grasp_lost", root_context) > 0.5:
            self._lose(t, f"the squeeze stayed below {grasp.established_force:g} N for "
                          f"grasp.loss_duration {grasp.loss_duration:g} s")
        if (self.lost_at is None and t >= self._next_check
                and self.established_at(root_context) is not None):
            self._next_check = t + self.CONTACT_PERIOD
            touched = self._touched_pads(root_context)
            for side, since in self._untouched_since.items():
                if side in touched:
                    self._untouched_since[side] = None
                elif since is None:
                    self._untouched_since[side] = t
                elif t - since >= grasp.loss_duration - 1e-9:
                    self._lose(since, f"the object left the jaws (out of contact with the "
                                      f"{side} pad from t = {since:.3f} s)")
        if self.lost_at is not None and self.stop_when_lost:
            return EventStatus.ReachedTermination(self.diagram, "grasp lost")
        return EventStatus.Succeeded()

    def established_at(self, root_context) -> float | None:
        """When the grasp was established (the squeeze at the loss level, the object
        touching both pads), None if never."""
        t = self._value("established_at", root_context)
        return None if math.isnan(t) or self.empty_at is not None else t

    def failure(self, root_context) -> str:
        """Why the grasp did not form (one line), or "" if it did: the controller's failure,
        pads that closed on each other, or a run that ended before the grasp was
        established."""
        grasp, start = self.scenario.grasp, self.start
        failed_at = self._value("failed_at", root_context)
        level = f"{grasp.established_force:g} N"
        squeeze = f"the squeeze did not reach {level}"
        if self.empty_at is not None:
            closed_to = self.closed_to
            what = f"the grasp was not established (t = {self.empty_at:.3f} s)"
            why = (f"the pads closed on each other without the object between them (their "
                   f"squeeze reached {level})")
        elif math.isnan(failed_at):
            if self.established_at(root_context) is not None:
                return ""
            t = root_context.get_time()
            closed_to = self._value("separation", root_context)
            what = f"the grasp was not established by the end of the run (t = {t:.3f} s)"
            why = squeeze
        else:
            closed_to = self._value("separation", root_context) if self.closed_to is None \
                else self.closed_to
            what = f"the grasp was not established (t = {failed_at:.3f} s)"
            if closed_to <= grasp.min_separation + 1e-12:
                why = (f"the jaws reached grasp.min_separation "
                       f"{grasp.min_separation * 1e3:.1f} mm without touching it")
            elif failed_at < grasp.establish_time_limit - grasp.period:
                why = (f"the pads touched it, but it slipped away before the squeeze reached "
                       f"{level} (below grasp.force_threshold {grasp.force_threshold:g} N for "
                       f"grasp.loss_duration {grasp.loss_duration:g} s)")
            else:
                why = (f"within grasp.establish_time_limit {grasp.establish_time_limit:g} s "
                       f"{squeeze}")
        return (f"{what}: {why}; the object ({self.scenario.object}) is "
                f"{start.width * 1e3:.1f} mm wide along the pad normal, the jaws opened to "
                f"{start.separation * 1e3:.1f} mm and closed to {closed_to * 1e3:.1f} mm")


# --------------------------------------------------------------------------- simulate


@dataclass(kw_only=True)
class GraspOutcome:
    """How the grasp of a run went (SI units); :class:`SimulationResult` and
    :class:`ExplorationResult` hold it."""

    # When the grasp was established (the squeeze reached grasp.established_force), None if
    # never.
    grasp_established_at: float | None = None
    # When the grasp was first reported lost, None if never, and why (the squeeze, or the
    # object out of contact with a pad), or "".
    grasp_lost_at: float | None = None
    grasp_lost_reason: str = ""
    # Why the grasp did not form (one line naming the object's width and the jaw opening;
    # the run stopped there), or "".
    grasp_failure: str = ""
    # The object's width along the pad normal and the jaws' start separation, m.
    object_width: float = math.nan
    initial_separation: float = math.nan

    def grasp_summary(self) -> dict:
        """The grasp's figures as ``--json`` gives them."""
        return {"grasp_established_at_s": self.grasp_established_at,
                "grasp_lost_at_s": self.grasp_lost_at,
                "grasp_lost_reason": self.grasp_lost_reason or None,
                "grasp_failure": self.grasp_failure or None,
                "object_width_m": self.object_width,
                "initial_separation_m": self.initial_separation}


@dataclass(kw_only=True)
class SimulationResult(GraspOutcome):
    """What :func:`simulate` measured (SI units)."""

    # Simulated and wall-clock seconds.
    sim_time: float
    wall_time: float
    # The grasp controller's mode at the end (0 closing, 1 holding, 2 lost, 3 failed).
    grasp_mode: float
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
    ``meshcat`` for a replay when ``record``); a grasp that does not form stops the run
    (``grasp_failure`` says why), a lost one does not.

    Raises
    ------
    ScenarioError
        Before simulating, for a grasp that cannot form
        (:func:`~drake_dxgrip.scenario.check_grasp_can_form`).
    """
    start = check_grasp_can_form(scenario)
    diagram = MakeDxGripStation(scenario, meshcat)
    simulator = make_simulator(diagram, scenario)
    context = simulator.get_context()
    plant = station_plant(diagram)
    plant_context = plant.GetMyContextFromRoot(context)
    initial = _world_poses(plant, plant_context)
    watch = _GraspWatch(diagram, plant, scenario, start, stop_when_lost=False)
    simulator.set_monitor(watch)

    wall = time.perf_counter()
    with _MeshcatSession(meshcat, plant, plant_context, record=record):
        advance(simulator, scenario.duration, progress=progress)
    wall = time.perf_counter() - wall
    return SimulationResult(
        sim_time=context.get_time(), wall_time=wall,
        grasp_mode=float(diagram.GetOutputPort("grasp.mode").Eval(context)[0]),
        grasp_lost_at=watch.lost_at,
        grasp_force=float(diagram.GetOutputPort("lower_tactile.normal_force").Eval(context)[0]),
        initial_poses=initial, final_poses=_world_poses(plant, plant_context),
        grasp_established_at=watch.established_at(context),
        grasp_failure=watch.failure(context), object_width=start.width,
        initial_separation=start.separation, grasp_lost_reason=watch.lost_reason)


def measure_roll(scenario: StationScenario) -> dict:
    """Simulate a rolling scenario (a sphere, pads shifted by the task's offset knots) and
    measure it against the kinematics: the relative pad displacement ``d`` (m, as it really
    happened), the sphere's rotation (rad) and ``d / (2 r)``, and the real-time rate.

    The rotation and ``d`` are taken from ``task.times[0] - 0.05`` s (grasped, before the
    shift) to ``duration``.  A grasp that does not form, or is lost, raises
    :class:`~drake_dxgrip.errors.GripperError`: there is no roll to measure.
    """
    spec = parse_object_spec(scenario.object)
    if spec.kind != "sphere" or not scenario.task.times:
        raise ScenarioError("measure_roll needs a sphere and task knots for the jaw offset, got "
                            f"object {scenario.object!r} and {len(scenario.task.times)} knots")
    start = check_grasp_can_form(scenario)
    diagram = MakeDxGripStation(scenario)
    simulator = make_simulator(diagram, scenario)
    plant = station_plant(diagram)
    root = simulator.get_context()
    context = plant.GetMyContextFromRoot(root)
    watch = _GraspWatch(diagram, plant, scenario, start, stop_when_lost=True)
    simulator.set_monitor(watch)

    def poses():
        return list(_world_poses(plant, context).values())

    def held():  # a roll measured without a grasp would be a wrong figure, not a measurement
        failure = watch.failure(root)
        if failure:
            raise GripperError(f"measure_roll: {failure}")
        if watch.lost_at is not None:
            raise GripperError(f"measure_roll: the grasp was lost at t = {watch.lost_at:.3f} s: "
                               f"{watch.lost_reason}")

    wall = time.perf_counter()
    simulator.AdvanceTo(scenario.task.times[0] - 0.05)
    held()
    a = poses()
    simulator.AdvanceTo(scenario.duration)
    wall = time.perf_counter() - wall
    held()
    b = poses()
    d = float(np.linalg.norm((b[1].translation() - a[1].translation())
                             - (b[2].translation() - a[2].translation())))
    angle = float((a[0].rotation().inverse() @ b[0].rotation()).ToAngleAxis().angle())
    return {"pad_shift_m": d, "rotation_rad": angle,
            "expected_rotation_rad": d / (2.0 * spec.parameters[0]),
            "realtime_rate": scenario.duration / wall}



# --------------------------------------------------------------------------- explore


@dataclass(kw_only=True)
class ExplorationResult(GraspOutcome):
    """What :func:`run_exploration` measured (SI units)."""

    # The fit in the estimate's frame E (None if it could not be fitted: see fit_error).
    fit: FitResult | None
    # Why there is no fit (too few samples, too little coverage), or "".
    fit_error: str
    # Every sample, in E, metres (n, 3).
    points_E: np.ndarray
    # The estimate's frame in the object's, from the true pose at the estimate's start.
    X_OE: RigidTransform | None
    # Simulated seconds.
    duration: float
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
    # The planned gait (drake_dxgrip.planned_exploration): every roll chosen (its time, the
    # start and end of E's origin and the lower contact's predicted end in L, m, its value,
    # whether it rolled back, its duration and the upper pad's spin) or why the gait
    # stopped, and the wall-clock seconds spent choosing and mapping them.  The directed
    # gait: every figure-eight's orientation chosen (its time, theta_rad in L, its value,
    # the unknown-ness's kind), and the seconds spent choosing them.
    planned_moves: list = field(default_factory=list)
    planning_time: float = 0.0
    # The rms radial error (relative) of the same samples placed by the true pose instead of
    # the estimate (true_pose_error): the coverage's share of accuracy["rms_radial_error_rel"].
    true_pose_error: float | None = None

    @property
    def samples(self) -> int:
        return len(self.points_E)

    def summary(self) -> dict:
        """A JSON-ready summary."""
        out = {"samples": self.samples, "coverage": self.coverage,
               "duration_s": self.duration, **self.grasp_summary(),
               "jaw_beyond_limits_at_s": self.jaw_beyond_limits_at,
               "pose_drift_position_m": self.drift_position,
               "pose_drift_angle_rad": self.drift_angle,
               "wall_time_s": self.wall_time,
               "realtime_rate": self.duration / self.wall_time if self.wall_time else None,
               "fit_error": self.fit_error or None}
        if self.planned_moves:
            out.update({"planned_moves": len([m for m in self.planned_moves
                                              if "stopped" not in m]),
                        "planning_time_s": self.planning_time,
                        "planned_stop": next((m["stopped"] for m in self.planned_moves
                                              if "stopped" in m), None)})
        if self.fit is not None:
            out.update({"degree": self.fit.degree, "regularization": self.fit.regularization,
                        "weighting": self.fit.weighting, "fit_count": self.fit.count,
                        "residual_rms_m": self.fit.residual_rms,
                        "fit_warnings": list(self.fit.warnings) or None})
        out.update(self.accuracy)
        out["true_pose_rms_radial_error_rel"] = self.true_pose_error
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
    if e.gait == "planned":
        from drake_dxgrip.planned_exploration import run_planned_exploration

        return run_planned_exploration(scenario, duration=duration, meshcat=meshcat,
                                       progress=progress)
    total = float(scenario.duration if duration is None else duration)
    if not total > e.start_time:
        raise ExplorationError(f"duration {total} s must exceed the exploration's start "
                               f"{e.start_time} s")
    check_regularization(e.regularization)  # a bad one fails before simulating
    grasp = check_grasp_can_form(scenario)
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
    limits_port = diagram.GetOutputPort("jaw.beyond_limits")
    count_port = recon.GetOutputPort("sample_count")
    poses = {}
    beyond = []
    history = []
    watch = _GraspWatch(diagram, plant, scenario, grasp, stop_when_lost=True)
    estimates = _EstimateLog(recon, recon_context)

    def monitor(root):
        # The object's pose at every step: the estimate's start and end (and every sampling:
        # true_pose_error) are compared with the poses at their own times.
        poses[round(root.get_time(), 9)] = plant.EvalBodyPoseInWorld(plant_context, body)
        estimates()
        if not beyond and limits_port.Eval(root)[0] > 0.5:
            beyond.append(root.get_time())
        return watch(root)

    def record_history(t):
        history.append((t, int(count_port.Eval(recon_context)[0])))
        return False

    simulator.set_monitor(monitor)
    start = time.perf_counter()
    with _MeshcatSession(meshcat, plant, plant_context):
        advance(simulator, total, chunk=0.5, progress=progress, after_chunk=record_history)
    wall = time.perf_counter() - start
    result = finish_exploration(scenario, simulator, recon, recorder, poses, watch, grasp,
                                wall=wall, history=history,
                                beyond_at=beyond[0] if beyond else None, estimates=estimates)
    if e.gait == "directed":  # the figure-eights' orientations, as chosen
        planner = diagram.GetSubsystemByName("sweep_planner")
        result.planned_moves, result.planning_time = planner.choices, planner.planning_time
    return result


def finish_exploration(scenario, simulator, recon, recorder, poses: dict, watch, grasp, *,
                       wall: float, history: list, beyond_at: float | None,
                       estimates: _EstimateLog | None = None) -> ExplorationResult:
    """The fit of an exploration that has run (any gait), evaluated against the true
    object: ``poses`` maps simulated times (rounded to 1e-9 s) to the object's true world
    pose, for the estimate's start and end (and with ``estimates``, every sampling:
    :func:`true_pose_error`) to be compared with the poses at their own times."""
    e = scenario.exploration
    context = simulator.get_context()
    recon_context = recon.GetMyContextFromRoot(context)
    t0 = recon.initial_time(recon_context)
    X_OE = None
    drift = (float("nan"), float("nan"))
    X_WE = None
    if not math.isnan(t0):
        X_OE = poses[round(t0, 9)].inverse() @ recon.GetOutputPort(
            "initial_estimate").Eval(recon_context)
        X_WE = RigidTransform(recon.GetOutputPort("estimated_pose").Eval(recon_context))
        X_WE_true = poses[round(recon.estimate_time(recon_context), 9)] @ X_OE
        drift = (float(np.linalg.norm(X_WE.translation() - X_WE_true.translation())),
                 float((X_WE_true.rotation().inverse() @ X_WE.rotation()).ToAngleAxis()
                       .angle()))
    fit, fit_error, accuracy = None, "", {}
    online = recon.get_fit(recon_context)
    try:
        fit = online.solve(check_regularization(e.regularization), weighting=e.weighting)
    except ReconstructionError as exc:  # too few samples or too little coverage
        fit_error = str(exc)
    if fit is not None and X_OE is not None:
        try:
            accuracy = evaluate_reconstruction(fit, X_OE, scenario.object)
        except ExplorationError as exc:
            fit_error = str(exc)
    true_error = None
    if estimates is not None and X_OE is not None and accuracy:
        true_error = true_pose_error(scenario, recorder, estimates, poses, X_OE)
    return ExplorationResult(fit=fit, fit_error=fit_error, points_E=recorder.points_E,
                             X_OE=X_OE, X_WE=X_WE, duration=context.get_time(),
                             grasp_lost_at=watch.lost_at,
                             coverage=online.coverage(), drift_position=drift[0],
                             drift_angle=drift[1], accuracy=accuracy, wall_time=wall,
                             sample_history=history,
                             jaw_beyond_limits_at=beyond_at,
                             grasp_established_at=watch.established_at(context),
                             grasp_failure=watch.failure(context),
                             object_width=grasp.width,
                             initial_separation=grasp.separation,
                             grasp_lost_reason=watch.lost_reason,
                             true_pose_error=true_error)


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
    coverage, ``X_OE`` (4 x 4), the samples in E, and the exploration settings.

    Written atomically (:func:`drake_dxgrip.outputs.write_atomically`: a failure leaves the
    old file, or none, never half of one) at exactly ``path`` (numpy's ``savez`` would add
    ``.npz`` to a name without it)."""
    if result.fit is None:
        raise ExplorationError(f"nothing to save: {result.fit_error}")
    arrays = dict(
        coefficients=result.fit.coefficients, degree=result.fit.degree,
        regularization=result.fit.regularization,
        smoothness_order=result.fit.smoothness_order, coverage=result.fit.coverage,
        X_OE=result.X_OE.GetAsMatrix4() if result.X_OE is not None else np.full((4, 4), np.nan),
        points_E=result.points_E,
        settings=json.dumps({"object": scenario.object,
                             **dataclasses.asdict(scenario.exploration)}))

    def write(tmp):
        with open(tmp, "wb") as f:  # a file object: savez adds no suffix
            np.savez(f, **arrays)

    write_atomically(path, write)
