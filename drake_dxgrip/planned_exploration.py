"""Exploration planned on the shape known so far (``exploration.gait: planned``).

The figure-eight gait (:mod:`drake_dxgrip.systems.exploration_gait`) rolls the object by a
fixed pattern, whatever has been sampled.  The planned gait chooses every roll from what the
robot knows.  After the grasp has settled and the pose estimate has started,
:func:`run_planned_exploration` repeats:

1. read the pose estimate ``X_WE`` from the
   :class:`~drake_dxgrip.systems.shape_reconstructor.ShapeReconstructor` and the samples so
   far (in the estimate's frame E: nothing here knows the true object), and the jaws'
   separation and offset (the robot's own joints);
2. the *unknown-ness* of every direction of a fixed set in E: the posterior standard
   deviation of the radius of a degree-:data:`PLANNING_DEGREE` fit of the samples
   (``FitResult.radius_std``), or, while they cannot be fitted yet, 1 where no sample lies
   within :data:`FOOTPRINT` and 0 elsewhere
   (:func:`~drake_dxgrip.systems.sweep_planner.unknown_ness`);
3. the *model* the rolls are predicted on: the centred ellipsoid fitted to the samples
   (ridge-regularised towards the sphere of the grasp's half-width; that sphere before there
   are enough samples), scaled so that its height over the lower pad is the measured
   half-separation (:class:`~drake_dxgrip.systems.sweep_planner.QuadricModel`);
4. candidate rolls (:func:`choose_roll`): E's origin moved straight to a point of a polar grid
   about the lower pad's centre, by translating the upper pad relative to the lower one by
   twice as much (both pads turning together: no turn about the pad normal).  For an object
   symmetric about its centre that rolls it without slip at either contact, whatever its
   shape, turning it at ``z x v / h`` (``v`` the centre's velocity, ``h`` its height), so the
   model gives the directions each roll brings into contact with both pads and where the
   contacts go (:func:`~drake_dxgrip.systems.sweep_planner.predicted_rolls`); a roll that
   would take the lower contact beyond
   ``exploration.planned_reach`` of the lower pad's centre or the upper one beyond
   ``execution.upper_pad_radius`` of the upper pad's is not a candidate;
5. the candidate worth most per second (the unknown-ness it brings within the footprint of a
   contact, plus its progress towards unknown directions no single roll reaches) is mapped
   onto the jaw offset and pad angles (:func:`~drake_dxgrip.pad_mapping.map_plan`, on the
   sphere of the half-width about E's origin, whose contact is the centre's foot: the
   mapping then translates the upper pad by twice the centre) from the commands the gripper
   holds, and timed (:func:`~drake_dxgrip.pad_mapping.time_scale`); one the mapping refuses,
   or whose mapping would spin the upper pad relative to the object by more than
   :data:`MAX_RELATIVE_SPIN`, is skipped for the next best;
6. it is played (:class:`~drake_dxgrip.execution.PadCommandSource`) while the reconstructor
   keeps estimating and sampling, and the loop repeats from where the object ends (a wrong
   model only makes a roll end somewhere else, which the next choice starts from).

It stops when the time is up, when no candidate can be executed, or when no direction's
unknown-ness (the posterior's excess over what sampling gives) reaches
``exploration.planned_std_threshold`` (m; 0: never).  The
result is :func:`~drake_dxgrip.runs.run_exploration`'s, with every roll chosen in
``planned_moves``.

Why spin matters: the pose estimate assumes that the object does not spin relative to the
lower pad (the soft finger), and the object slips in spin by about 1.5 % of every radian the
upper pad turns relative to it (:mod:`drake_dxgrip.execution`).  The mapping above needs no
such turns while the contacts stay on their pads, and a roll that needs them is refused.
"""

from __future__ import annotations

import math
import time

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder

from drake_dxgrip.errors import ExplorationError, PlanningError
from drake_dxgrip.execution import _relative_spin, _Rz, add_commanded_station
from drake_dxgrip.geometry.lattice import fibonacci_directions
from drake_dxgrip.geometry.surfaces import Sphere
from drake_dxgrip.pad_mapping import map_plan, time_scale
from drake_dxgrip.reconstruction import check_regularization
from drake_dxgrip.reconstruction.online import OnlineSphericalHarmonicFit
from drake_dxgrip.runs import (
    ExplorationResult,
    _EstimateLog,
    _GraspWatch,
    _MeshcatSession,
    advance,
    finish_exploration,
    make_simulator,
)
from drake_dxgrip.scenario import check_grasp_can_form
from drake_dxgrip.station import AddShapeReconstructor, export_all_outputs
from drake_dxgrip.systems.shape_reconstructor import SampleRecorder
from drake_dxgrip.systems.sweep_planner import (  # the model and valuation it shares
    MODEL_MIN_SAMPLES,
    PLANNING_DEGREE,
    PREDICTION_STEP,
    SCORED_DIRECTIONS,
    VISITED_STRIDE,
    QuadricModel,
    contact_offsets,
    half_width_and_offset,
    lower_pad_frame,
    path_values,
    predicted_rolls,
    unknown_ness,
)

__all__ = ["choose_roll", "run_planned_exploration"]

#: Candidate end points: rings of the lower pad's disk and points per ring.
RINGS, PER_RING = 5, 24
#: The grid of the centre's end points spans this times the reach (the contact may be
#: centimetres from the centre's foot on an elongated object).
GRID_SCALE = 1.5
#: Rolls shorter than this are not candidates (m).
MIN_ROLL = 0.005
#: Until then the rolls move the centre at most this far (m): on a flat object the contact
#: moves several times as far as the centre (the sphere's foot), 2.9 times on a 34 x 32 x 20 mm
#: ellipsoid resting on its flat side, whose first roll of 10 mm took the contact 19 mm out.
PRIOR_MAX_ROLL = 0.006
#: A roll whose mapping turns the upper pad by more than this relative to the object (rad)
#: is not taken: the object slips in spin by about 1.5 % of such turns (drake_dxgrip.execution),
#: which the pose estimate does not see.
MAX_RELATIVE_SPIN = 0.3
#: Steps (s) at which the gait waits for the pose estimate to start after start_time.
ESTIMATE_WAIT = 0.01
#: Seconds a stop costs besides the roll (the rest-to-rest timing's acceleration and the hold).
STOP_COST = 0.5


def _within(distances: np.ndarray, limit: float) -> np.ndarray:
    """Which paths of ``distances`` (k, steps) from a pad's centre keep within ``limit`` or,
    starting beyond it (the last roll ended farther out than predicted), never go farther
    out than they start and end within it."""
    start = distances[:, 0]
    bound = np.maximum(start, limit)
    return (distances.max(axis=1) <= bound + 1e-12) & (distances[:, -1] <= limit)


def choose_roll(R_LE: np.ndarray, x_L: np.ndarray, u_L: np.ndarray, model: QuadricModel,
                unknown: np.ndarray, directions_E: np.ndarray, *, reach: float,
                upper_reach: float, speed: float, visited_E: np.ndarray | None = None,
                contacts_L: np.ndarray | None = None, max_roll: float = np.inf):
    """The candidate rolls from the orientation ``R_LE`` and E's origin at ``x_L`` (2,) in L
    (horizontally), best first: E's origin moved straight to a point of a polar grid about
    the lower pad's centre (or ``max_roll`` m towards it, if that is nearer), by the upper
    pad's translation from ``u_L`` (2,, its centre in L) by twice as much
    (:func:`predicted_rolls`).

    A candidate is kept if, predicted on ``model``, the lower contact stays within ``reach``
    of the lower pad's centre and the upper one within ``upper_reach`` of the upper pad's (or,
    from beyond, comes back within: :func:`_within`; when none does, the candidates are the
    rolls back, nearest first, all of value 0).  With ``contacts_L`` (2, 2: the lower
    contact in L and the upper one from the upper pad's centre, measured) the predicted
    contacts start there and move as the model says; without, they start where the model
    puts them.
    Its value is the unknown-ness (``unknown``, of ``directions_E`` (n, 3)) of the directions
    it brings within :data:`FOOTPRINT` of either contact point (the samples' directions from
    E's origin), plus :data:`FRONTIER_WEIGHT` times its progress towards what no roll reaches:
    how much more unknown-ness lies near the contacts' directions at its end than near any
    of ``visited_E`` (unit directions (m, 3) of the samples so far) or its start (a record,
    so that going back and forth gains nothing); or, when no candidate has any of either, the
    unknown-ness near the contacts at its end; per second of the lower contact's path at
    ``speed`` m/s plus :data:`STOP_COST`.  Returns a list of ``(value, end (2,), lower
    contact's end (2,), whether it is a roll back)``, the best first."""
    rings = GRID_SCALE * reach * np.sqrt((np.arange(RINGS) + 0.5) / RINGS)
    angles = 2.0 * np.pi * (np.arange(PER_RING) + 0.5) / PER_RING
    ends = np.concatenate([np.column_stack([r * np.cos(angles + 0.37 * k),
                                            r * np.sin(angles + 0.37 * k)])
                           for k, r in enumerate(rings)] + [np.zeros((1, 2))])
    s = ends - np.asarray(x_L, float)
    lengths = np.linalg.norm(s, axis=1)
    shorten = np.minimum(1.0, max_roll / np.maximum(lengths, 1e-300))  # towards the point
    s, lengths = s * shorten[:, None], lengths * shorten
    ends = np.asarray(x_L, float) + s
    keep = lengths >= MIN_ROLL
    ends, s = ends[keep], s[keep]
    if not len(ends):
        return []
    steps = max(2, int(math.ceil(np.linalg.norm(s, axis=1).max() / PREDICTION_STEP)))
    R = predicted_rolls(model, R_LE, s, steps)  # (k, steps + 1, 3, 3)
    f = np.linspace(0.0, 1.0, steps + 1)[None, :, None]
    centre = np.asarray(x_L, float) + f * s[:, None, :]  # (k, steps + 1, 2)
    offset = contact_offsets(model, R)
    lower = centre + offset
    upper = centre - offset - (np.asarray(u_L, float) + 2.0 * f * s[:, None, :])
    if contacts_L is not None:  # anchored on the measured contacts
        lower = lower - lower[:, :1] + contacts_L[0]
        upper = upper - upper[:, :1] + contacts_L[1]
    inside = _within(np.linalg.norm(lower, axis=2), reach) \
        & _within(np.linalg.norm(upper, axis=2), upper_reach)
    if not inside.any():  # the contacts are out too far for any: the roll back nearest
        worst = np.maximum(np.linalg.norm(lower[:, -1], axis=1) / reach,
                           np.linalg.norm(upper[:, -1], axis=1) / upper_reach)
        return [(0.0, ends[i], lower[i, -1], True) for i in np.argsort(worst)]
    ends, s, R, lower = ends[inside], s[inside], R[inside], lower[inside]
    paths = np.linalg.norm(np.diff(lower, axis=1), axis=2).sum(axis=1)
    values = path_values(model, R, unknown, directions_E, visited_E)
    times = np.maximum(paths, lengths[keep][inside]) / speed + STOP_COST
    order = np.argsort(-values / times, kind="stable")
    return [(float(values[i] / times[i]), ends[i], lower[i, -1], False) for i in order]


def run_planned_exploration(scenario, *, duration: float | None = None, meshcat=None,
                            progress=None) -> ExplorationResult:
    """:func:`~drake_dxgrip.runs.run_exploration` with the planned gait (module docstring)."""
    e = scenario.exploration
    x = scenario.execution
    total = float(scenario.duration if duration is None else duration)
    if not total > e.start_time:
        raise ExplorationError(f"duration {total} s must exceed the exploration's start "
                               f"{e.start_time} s")
    regularization = check_regularization(e.regularization)
    grasp = check_grasp_can_form(scenario)
    recorder = SampleRecorder()
    builder = DiagramBuilder()
    station, source = add_commanded_station(builder, scenario, meshcat)
    plant = station.GetSubsystemByName("plant")
    period = plant.time_step() or 3e-3
    recon = AddShapeReconstructor(
        builder, station, recorder, use_tactile=e.contacts == "tactile",
        period=period * e.update_steps, sample_every=e.sample_steps, start_time=e.start_time,
        degree=e.degree, smoothness_order=e.smoothness_order,
        regularization=regularization, weighting=e.weighting,
        centre_correction=e.centre_correction)
    export_all_outputs(builder, station)
    export_all_outputs(builder, recon, "reconstructor.")
    diagram = builder.Build()
    diagram.set_name("dxgrip_planned_exploration")
    simulator = make_simulator(diagram, scenario)
    context = simulator.get_context()
    plant_context = plant.GetMyContextFromRoot(context)
    recon_context = recon.GetMyContextFromRoot(context)
    body = plant.GetBodyByName("object")
    count_port = recon.GetOutputPort("sample_count")
    directions_E = fibonacci_directions(SCORED_DIRECTIONS)
    poses, history, moves = {}, [], []
    watch = _GraspWatch(diagram, plant, scenario, grasp, stop_when_lost=True)
    estimates = _EstimateLog(recon, recon_context)

    def monitor(root):
        poses[round(root.get_time(), 9)] = plant.EvalBodyPoseInWorld(plant_context, body)
        estimates()
        return watch(root)

    def record_history(t):
        history.append((t, int(count_port.Eval(recon_context)[0])))
        return False

    simulator.set_monitor(monitor)
    start = time.perf_counter()
    commands = np.array([x.initial_offset, 0.0, 0.0])
    planning = 0.0
    planning_fit = OnlineSphericalHarmonicFit(max(PLANNING_DEGREE, e.degree),
                                              e.smoothness_order)
    n_added = 0
    with _MeshcatSession(meshcat, plant, plant_context):
        # Until the estimate has started (both contacts seen with the grasp force on).
        advance(simulator, e.start_time + 2.0 * period, chunk=0.5, progress=progress,
                after_chunk=record_history)
        while math.isnan(recon.initial_time(recon_context)) and watch.lost_at is None \
                and context.get_time() < total - 1e-9:
            advance(simulator, min(total, context.get_time() + ESTIMATE_WAIT), chunk=0.5,
                    progress=progress, after_chunk=record_history)
        while context.get_time() < total - 1e-9 and watch.lost_at is None \
                and watch.empty_at is None:
            began = time.perf_counter()
            X_WL, phi = lower_pad_frame(plant, plant_context)
            X_WE = recon.GetOutputPort("estimated_pose").Eval(recon_context)
            points = recorder.points_E
            planning_fit.add(points[n_added:])
            n_added = len(points)
            height, offset = half_width_and_offset(plant, plant_context)
            X_LE = X_WL.inverse() @ X_WE
            R_LE, x_L = X_LE.rotation().matrix(), X_LE.translation()[:2]
            model = QuadricModel.from_points(points, height).scaled_to(-R_LE[2], height)
            u_L = _Rz(-phi).matrix()[:2, :2] @ [offset, 0.0]  # the upper pad's centre
            # Mapped as the sphere of the grasp's half-width about E's origin: its contact is
            # the centre's foot, and the mapping translates the upper pad by twice the centre.
            sphere = Sphere(height)
            X_LS = RigidTransform(RotationMatrix(R_LE), [*x_L, height])
            unknown, kind = unknown_ness(planning_fit, regularization, e.weighting,
                                         directions_E, points)
            if e.planned_std_threshold > 0 and kind == "posterior" \
                    and unknown.max() < e.planned_std_threshold:
                moves.append({"t_s": context.get_time(), "stopped": "posterior below "
                              f"{e.planned_std_threshold} m"})
                break
            visited = points[::VISITED_STRIDE]
            latest = recon.GetOutputPort("points_E").Eval(recon_context)  # upper, lower
            contacts_L = None
            if np.all(np.isfinite(latest)):
                p_L = X_LE.multiply(np.reshape(latest, (2, 3)).T).T[:, :2]
                contacts_L = np.array([p_L[1], p_L[0] - u_L])
            candidates = choose_roll(R_LE, x_L, u_L, model, unknown, directions_E,
                                     reach=e.planned_reach, upper_reach=x.upper_pad_radius,
                                     speed=e.speed, visited_E=visited / np.linalg.norm(
                                         visited, axis=1, keepdims=True),
                                     contacts_L=contacts_L,
                                     max_roll=(np.inf if len(points) >= MODEL_MIN_SAMPLES
                                               else PRIOR_MAX_ROLL))
            chosen, refused = None, 0
            for value, end, contact_end, back in candidates:
                try:
                    traj = map_plan(sphere, X_LS, np.vstack([x_L, end]), offset0=commands[0],
                                    upper_pad0=commands[1], lower_pad0=commands[2],
                                    speed=e.speed, step=2e-4,
                                    upper_pad_radius=x.upper_pad_radius)
                except PlanningError:  # the upper contact would leave its pad
                    refused += 1
                    continue
                if _relative_spin(traj) > MAX_RELATIVE_SPIN:  # spin slip: the estimate drifts
                    refused += 1
                    continue
                chosen = (value, end, contact_end, back,
                          time_scale(traj, max_contact_speed=e.speed))
                break
            planning += time.perf_counter() - began
            if chosen is None:
                moves.append({"t_s": context.get_time(), "stopped": f"no roll the gripper can "
                              f"execute ({refused} refused of {len(candidates)})"})
                break
            value, end, contact_end, back, traj = chosen
            t0 = context.get_time()
            source.set_trajectories(source.GetMyMutableContextFromRoot(context), traj, t0)
            moves.append({"t_s": t0, "from_m": x_L.tolist(), "to_m": end.tolist(),
                          "contact_to_m": contact_end.tolist(), "back": back,
                          "value": value, "unknown": kind, "refused": refused,
                          "duration_s": traj.duration,
                          "relative_spin_rad": _relative_spin(traj)})
            advance(simulator, min(total, t0 + traj.duration + e.planned_hold), chunk=0.5,
                    progress=progress, after_chunk=record_history)
            commands = traj.values(traj.duration)
        if context.get_time() < total - 1e-9 and watch.lost_at is None:
            advance(simulator, total, chunk=0.5, progress=progress,
                    after_chunk=record_history)
    wall = time.perf_counter() - start
    result = finish_exploration(scenario, simulator, recon, recorder, poses, watch, grasp,
                                wall=wall, history=history, beyond_at=None,
                                estimates=estimates)
    result.planned_moves = moves
    result.planning_time = planning
    return result

