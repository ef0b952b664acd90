"""Paper mode C run: a flat part moved on a conveyor by the pads' rims, measured against the
rim-contact kinematics (``dxgrip simulate`` of a scenario with a ``conveyor``; SI units).

:func:`run_non_grasping` simulates :func:`~drake_dxgrip.station.MakeConveyorStation`, records
the pads' angles and the part's pose at every step, and compares the part's planar motion in
the contact frame M from the end of the press (``conveyor.press_time`` plus a settling tenth
of a second) to the end of the run with :func:`~drake_dxgrip.rim_rolling.rim_motion` along
the pads' **measured** angles (the servo's lag under the load is the pads' business, not the
kinematics'; both the commanded and the achieved turns are reported).  The rolling radius is
measured at the start of the motion: the distance from the pads' axes to the part's top face,
the pads' radius less the squeeze of their covers.

A run that ends physically wrong fails loudly: a rim whose contact line's centre runs off the
part's top face, a rim out of contact with the part for 50 ms, or a part that leaves the belt,
stops the run (``lost_at_s``, ``lost_reason``), and a part that ends farther than
:data:`SLIP_TOLERANCE` from the kinematics was not moved by the rims but slid under them
(``slipped``); the CLI exits 1 for either.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus

from drake_dxgrip.conveyor import parse_part_spec
from drake_dxgrip.errors import ScenarioError
from drake_dxgrip.gripper import SIDES
from drake_dxgrip.rim_rolling import rim_motion
from drake_dxgrip.runs import _MeshcatSession, advance, make_simulator
from drake_dxgrip.scenario import StationScenario
from drake_dxgrip.station import (
    MakeConveyorStation,
    conveyor_layout,
    station_plant,
    task_trajectory,
)

#: How long the part settles on the rims after the press has ramped up, before the motion is
#: measured from (s).
SETTLE_AFTER_PRESS = 0.1
#: How long a rim may be out of contact with the part before the run stops (s), and how
#: often the contacts are checked.
LOSS_DURATION = 0.05
CONTACT_PERIOD = 0.01
#: How far (a fraction of the rim kinematics' motion) the part may end from it before the run
#: counts as the rims slipping on it (the kinematics itself is good to a few per cent:
#: tests/test_mode_c.py).
SLIP_TOLERANCE = 0.2
#: How often the pads' angles and the part's pose are recorded (s; the kinematics takes the
#: angles as linear in between, which the pads' smooth motion is to well below 1e-4 rad).
RECORD_PERIOD = 0.005


@dataclass
class NonGraspingResult:
    """What :func:`run_non_grasping` measured (SI units; planar poses ``(x, y, θ)`` in the
    contact frame M of :mod:`drake_dxgrip.rim_rolling`)."""

    # The part's pose in the world at the start of the motion and at the end (4 x 4).
    X_WP_start: RigidTransform
    X_WP_final: RigidTransform
    # The contact frame M in the world.
    X_WM: RigidTransform
    # Planar poses in M: measured at the start and the end, and predicted for the end by the
    # rim kinematics from the pads' measured angles.
    pose_start: np.ndarray
    pose_final: np.ndarray
    pose_predicted: np.ndarray
    # The measured rolling radius, the contact lines' spacing (m) and the rims' total
    # normal force on the part at the start of the motion (N).
    rim_radius: float
    contact_spacing: float
    press_force: float
    # The pads' turns (upper, lower) over the measured motion, commanded and achieved (rad).
    pad_turns_commanded: np.ndarray
    pad_turns_achieved: np.ndarray
    # Simulated and wall-clock seconds; when the motion's measurement starts (s).
    sim_time: float
    wall_time: float
    motion_start: float
    # When a rim lost the part or the part left the belt (s), and what happened; None / "".
    lost_at: float | None = None
    lost_reason: str = ""
    # Every RECORD_PERIOD: time, the pads' measured angles, the part's planar pose in M.
    history: dict = field(default_factory=dict)

    @property
    def realtime_rate(self) -> float | None:
        return self.sim_time / self.wall_time if self.wall_time > 0 else None

    @property
    def displacement(self) -> tuple[float, float]:
        """Measured and predicted displacement of the part's centre (m)."""
        return (float(np.hypot(*(self.pose_final[:2] - self.pose_start[:2]))),
                float(np.hypot(*(self.pose_predicted[:2] - self.pose_start[:2]))))

    @property
    def rotation(self) -> tuple[float, float]:
        """Measured and predicted rotation about the vertical (rad)."""
        return (float(self.pose_final[2] - self.pose_start[2]),
                float(self.pose_predicted[2] - self.pose_start[2]))

    @property
    def position_error(self) -> float:
        """Distance between the measured and predicted final positions (m)."""
        return float(np.hypot(*(self.pose_final[:2] - self.pose_predicted[:2])))

    @property
    def angle_error(self) -> float:
        """Measured minus predicted final angle (rad)."""
        return float(self.pose_final[2] - self.pose_predicted[2])

    def relative_errors(self, min_displacement: float = 1e-3,
                        min_rotation: float = math.radians(2.0)) -> tuple[float, float]:
        """Position and angle errors as fractions of the predicted displacement and rotation
        (NaN where the prediction is below ``min_displacement`` m / ``min_rotation`` rad: a
        fraction of nothing is no figure)."""
        moved, turned = self.displacement[1], abs(self.rotation[1])
        return (self.position_error / moved if moved >= min_displacement else math.nan,
                abs(self.angle_error) / turned if turned >= min_rotation else math.nan)

    def slipped(self, tolerance: float = SLIP_TOLERANCE) -> str:
        """Why the part did not follow the rims (the position off the kinematics by more than
        ``tolerance`` of the larger of the predicted displacement and the rims' travel, or
        the angle by more than ``tolerance`` of the predicted rotation), or "" if it did."""
        moved = self.displacement[1]
        travel = self.rim_radius * float(np.abs(self.pad_turns_achieved).max())
        scale = max(moved, travel)
        _, rel_a = self.relative_errors()
        why = []
        if scale >= 1e-3 and self.position_error > tolerance * scale:
            why.append(f"its position {self.position_error * 1e3:.2f} mm off (the rims moved "
                       f"{travel * 1e3:.2f} mm)")
        if not math.isnan(rel_a) and rel_a > tolerance:
            why.append(f"its angle {math.degrees(abs(self.angle_error)):.2f} deg off "
                       f"({100 * rel_a:.0f} % of the {math.degrees(abs(self.rotation[1])):.2f}"
                       f" deg predicted)")
        if not why:
            return ""
        return (f"the part did not follow the rims: {' and '.join(why)}, beyond "
                f"{100 * tolerance:.0f} % of the rim kinematics: the rims slipped on it")

    def to_dict(self) -> dict:
        """The figures as ``dxgrip simulate --json`` gives them."""
        rel_p, rel_a = self.relative_errors()
        moved, turned = self.displacement, self.rotation
        return {
            "mode": "C (non-grasping: the pads' rims on a part on a conveyor)",
            "X_WP_start": self.X_WP_start.GetAsMatrix4().tolist(),
            "X_WP_final": self.X_WP_final.GetAsMatrix4().tolist(),
            "X_WM": self.X_WM.GetAsMatrix4().tolist(),
            "pose_M_start": _pose_dict(self.pose_start),
            "pose_M_final": _pose_dict(self.pose_final),
            "pose_M_predicted": _pose_dict(self.pose_predicted),
            "displacement_m": {"measured": moved[0], "predicted": moved[1]},
            "rotation_deg": {"measured": math.degrees(turned[0]),
                             "predicted": math.degrees(turned[1])},
            "error": {"position_m": self.position_error,
                      "angle_deg": math.degrees(self.angle_error),
                      "position_relative": rel_p, "angle_relative": rel_a},
            "rim_radius_m": self.rim_radius,
            "contact_spacing_m": self.contact_spacing,
            "press_force_n": self.press_force,
            "pad_turns_rad": {"commanded": self.pad_turns_commanded.tolist(),
                              "achieved": self.pad_turns_achieved.tolist()},
            "motion_start_s": self.motion_start,
            "sim_time_s": self.sim_time,
            "wall_time_s": self.wall_time,
            "realtime_rate": self.realtime_rate,
            "lost_at_s": self.lost_at,
            "lost_reason": self.lost_reason or None,
            "slipped": self.slipped() or None,
        }


def _pose_dict(pose) -> dict:
    return {"x_m": float(pose[0]), "y_m": float(pose[1]), "theta_deg": math.degrees(pose[2])}


class _Recorder:
    """A simulator monitor: records the pads' angles and the part's planar pose in M every
    :data:`RECORD_PERIOD` s (and on demand, :meth:`record`), and stops the run when a rim
    loses the part or the part leaves the belt."""

    def __init__(self, diagram, plant, X_WM: RigidTransform, motion_start: float, *,
                 part_spec, contact_spacing: float):
        self.diagram, self.plant = diagram, plant
        self.part_spec = part_spec
        # The contact lines' centres in M.
        self.p_MC = {"upper": np.array([0.5 * contact_spacing, 0.0, 0.0]),
                     "lower": np.array([-0.5 * contact_spacing, 0.0, 0.0])}
        self.X_WM, self.X_MW = X_WM, X_WM.inverse()
        self.motion_start = motion_start
        self.part = plant.GetBodyByName("part")
        self.joints = [plant.GetJointByName(f"{side}_pad_joint") for side in SIDES]
        # The upper pad's joint axis is reversed: its angle about the flange's z is -q.
        self.signs = (-1.0, 1.0)
        self.part_geometries = set(plant.GetCollisionGeometriesForBody(self.part))
        self.rims = {side: set(plant.GetCollisionGeometriesForBody(
            plant.GetBodyByName(f"{side}_pad"))) for side in SIDES}
        self.belt = set(plant.GetCollisionGeometriesForBody(plant.GetBodyByName("belt")))
        self.times, self.angles, self.poses = [], [], []
        self._untouched_since = {}
        self._next_check = self._next_record = -math.inf
        self.lost_at, self.lost_reason = None, ""

    def planar_pose(self, plant_context) -> np.ndarray:
        X_MP = self.X_MW @ self.plant.EvalBodyPoseInWorld(plant_context, self.part)
        R = X_MP.rotation().matrix()
        return np.array([*X_MP.translation()[:2], math.atan2(R[1, 0], R[0, 0])])

    def touching(self, plant_context) -> set:
        """What the part touches: "upper", "lower" (the rims) and "belt"."""
        results = self.plant.get_contact_results_output_port().Eval(plant_context)
        touched = set()
        for i in range(results.num_hydroelastic_contacts()):
            surface = results.hydroelastic_contact_info(i).contact_surface()
            ids = {surface.id_M(), surface.id_N()}
            if not ids & self.part_geometries:
                continue
            touched |= {side for side, rim in self.rims.items() if ids & rim}
            if ids & self.belt:
                touched.add("belt")
        return touched

    def record(self, root_context) -> None:
        """Record the current time, pad angles and planar pose (once per time)."""
        t = root_context.get_time()
        if self.times and t <= self.times[-1]:
            return
        plant_context = self.plant.GetMyContextFromRoot(root_context)
        self.times.append(t)
        self.angles.append([s * j.get_angle(plant_context) for s, j in zip(self.signs,
                                                                           self.joints)])
        self.poses.append(self.planar_pose(plant_context))

    def __call__(self, root_context) -> EventStatus:
        plant_context = self.plant.GetMyContextFromRoot(root_context)
        t = root_context.get_time()
        if t >= self._next_record - 1e-9:
            self._next_record = t + RECORD_PERIOD
            self.record(root_context)
        if t < self.motion_start - SETTLE_AFTER_PRESS or t < self._next_check:
            return EventStatus.Succeeded()
        self._next_check = t + CONTACT_PERIOD
        X_PM = self.plant.EvalBodyPoseInWorld(plant_context, self.part).inverse() @ self.X_WM
        for side, p_MC in self.p_MC.items():
            if not _on_top_face(self.part_spec, X_PM @ p_MC):
                self.lost_at = t
                self.lost_reason = (f"the {side} pad's rim ran off the part's top face at "
                                    f"t = {t:.3f} s")
                return EventStatus.ReachedTermination(self.diagram, self.lost_reason)
        touched = self.touching(plant_context)
        for what in ("upper", "lower", "belt"):
            if what in touched:
                self._untouched_since.pop(what, None)
                continue
            since = self._untouched_since.setdefault(what, t)
            if t - since >= LOSS_DURATION - 1e-9:
                self.lost_at = since
                self.lost_reason = (f"the part left the belt at t = {since:.3f} s" if
                                    what == "belt" else
                                    f"the {what} pad's rim lost the part at t = {since:.3f} s")
                return EventStatus.ReachedTermination(self.diagram, self.lost_reason)
        return EventStatus.Succeeded()


def _on_top_face(spec, p_PC) -> bool:
    """Whether the point (in the part's frame P) lies over the part's top face."""
    if spec.kind == "box":
        return abs(p_PC[0]) <= 0.5 * spec.dimensions[0] and \
            abs(p_PC[1]) <= 0.5 * spec.dimensions[1]
    return math.hypot(p_PC[0], p_PC[1]) <= spec.dimensions[0]


def _rim_radius_and_force(plant, plant_context, part_spec, rims) -> tuple[float, float]:
    """The distance from the pads' axes to the part's top face (m, mean of both pads), and the
    rims' total normal force on the part (N); ``rims`` are the pads' collision geometries."""
    X_WP = plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName("part"))
    n_W = X_WP.rotation().matrix()[:, 2]
    p_Wtop = X_WP.translation() + 0.5 * part_spec.thickness * n_W
    radii = [float(n_W @ (plant.EvalBodyPoseInWorld(
        plant_context, plant.GetBodyByName(f"{side}_pad")).translation() - p_Wtop))
        for side in SIDES]
    results = plant.get_contact_results_output_port().Eval(plant_context)
    force = 0.0
    for i in range(results.num_hydroelastic_contacts()):
        info = results.hydroelastic_contact_info(i)
        ids = {info.contact_surface().id_M(), info.contact_surface().id_N()}
        if ids & rims:
            force += abs(float(n_W @ info.F_Ac_W().translational()))
    return float(np.mean(radii)), force


def run_non_grasping(scenario: StationScenario, meshcat=None, *, record: bool = False,
                     progress: Callable[[float, float], None] | None = None
                     ) -> NonGraspingResult:
    """Simulate the mode C station of ``scenario`` for ``scenario.duration`` s and measure the
    part's motion against the rim kinematics (module docstring).

    Raises
    ------
    ScenarioError
        For a scenario without a conveyor, a layout whose contacts miss the part, or a run
        too short to reach the end of the press and settle.
    """
    if scenario.conveyor is None:
        raise ScenarioError("the scenario has no conveyor (mode C): give a 'conveyor' entry, "
                            "e.g. dxgrip simulate --scenario mode_c")
    c = scenario.conveyor
    motion_start = c.press_time + SETTLE_AFTER_PRESS
    if scenario.duration <= motion_start:
        raise ScenarioError(f"scenario field 'duration' {scenario.duration:g} s ends before "
                            f"the press has ramped up and settled ({motion_start:g} s)")
    layout = conveyor_layout(scenario)
    diagram = MakeConveyorStation(scenario, meshcat)
    simulator = make_simulator(diagram, scenario)
    context = simulator.get_context()
    plant = station_plant(diagram)
    plant_context = plant.GetMyContextFromRoot(context)
    part_spec = parse_part_spec(c.part)
    recorder = _Recorder(diagram, plant, layout.X_WM, motion_start, part_spec=part_spec,
                         contact_spacing=layout.contact_spacing)
    simulator.set_monitor(recorder)
    command = [task_trajectory(scenario.task, key) for key in ("upper_pad", "lower_pad")]

    def commanded(t):
        return np.array([float(trajectory.value(t)[0, 0]) for trajectory in command])

    bar = None if progress is None else (lambda t, _: progress(t, scenario.duration))
    wall = time.perf_counter()
    with _MeshcatSession(meshcat, plant, plant_context, record=record):
        advance(simulator, motion_start, progress=bar)
        recorder.record(context)
        X_WP_start = plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName("part"))
        rim_radius, press_force = _rim_radius_and_force(
            plant, plant_context, part_spec, set().union(*recorder.rims.values()))
        k0 = len(recorder.times) - 1
        if recorder.lost_at is None:
            advance(simulator, scenario.duration, progress=bar)
        recorder.record(context)
    wall = time.perf_counter() - wall
    t_end = context.get_time()
    angles = np.asarray(recorder.angles)
    poses = np.asarray(recorder.poses)
    predicted = rim_motion(angles[k0:], rim_radius, layout.contact_spacing, poses[k0])[-1]
    return NonGraspingResult(
        X_WP_start=X_WP_start,
        X_WP_final=plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName("part")),
        X_WM=layout.X_WM, pose_start=poses[k0], pose_final=poses[-1],
        pose_predicted=predicted, rim_radius=rim_radius,
        contact_spacing=layout.contact_spacing, press_force=press_force,
        pad_turns_commanded=commanded(t_end) - commanded(recorder.times[k0]),
        pad_turns_achieved=angles[-1] - angles[k0], sim_time=t_end, wall_time=wall,
        motion_start=recorder.times[k0], lost_at=recorder.lost_at,
        lost_reason=recorder.lost_reason,
        history={"t": np.asarray(recorder.times), "pad_angles": angles, "pose_M": poses})
