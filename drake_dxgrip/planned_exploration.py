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
   within :data:`FOOTPRINT` and 0 elsewhere (:func:`unknown_ness`);
3. the *model* the rolls are predicted on: the centred ellipsoid fitted to the samples
   (ridge-regularised towards the sphere of the grasp's half-width; that sphere before there
   are enough samples), scaled so that its height over the lower pad is the measured
   half-separation (:class:`QuadricModel`);
4. candidate rolls (:func:`choose_roll`): E's origin moved straight to a point of a polar grid
   about the lower pad's centre, by translating the upper pad relative to the lower one by
   twice as much (both pads turning together: no turn about the pad normal).  For an object
   symmetric about its centre that rolls it without slip at either contact, whatever its
   shape, turning it at ``z x v / h`` (``v`` the centre's velocity, ``h`` its height), so the
   model gives the directions each roll brings into contact with both pads and where the
   contacts go (:func:`predicted_rolls`); a roll that would take the lower contact beyond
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
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_dxgrip.errors import ExplorationError, PlanningError, ReconstructionError
from drake_dxgrip.execution import _relative_spin, _Rz, add_commanded_station
from drake_dxgrip.geometry.lattice import fibonacci_directions
from drake_dxgrip.geometry.rotations import exp_so3_many
from drake_dxgrip.geometry.surfaces import Sphere
from drake_dxgrip.gripper import dxgrip_geometry, separation_and_offset
from drake_dxgrip.pad_mapping import map_plan, time_scale
from drake_dxgrip.reconstruction import check_regularization
from drake_dxgrip.reconstruction.online import OnlineSphericalHarmonicFit
from drake_dxgrip.runs import (
    ExplorationResult,
    _GraspWatch,
    _MeshcatSession,
    advance,
    finish_exploration,
    make_simulator,
)
from drake_dxgrip.scenario import check_grasp_can_form
from drake_dxgrip.station import AddShapeReconstructor, export_all_outputs
from drake_dxgrip.systems.exploration_gait import figure_eight
from drake_dxgrip.systems.shape_reconstructor import SampleRecorder

__all__ = ["QuadricModel", "SweepPlanner", "choose_roll", "path_values", "predicted_rolls",
           "rolled_along", "run_planned_exploration", "unknown_ness"]

#: Directions whose unknown-ness is scored (a Fibonacci set in E).
SCORED_DIRECTIONS = 600
#: Harmonic degree of the posterior that scores the directions (at least the fit's).  The
#: fit's own (degree 4 in the explore scenarios) is smooth and sure of itself: 6 s into the
#: 34 x 27 x 21 mm ellipsoid its standard deviation was 0.07 mm at directions 30 deg from every
#: sample, where the fit was off by some 0.5 mm; at degree 8 it was 0.73 mm there and 0.016 mm
#: at sampled ones.
PLANNING_DEGREE = 8
#: A contact samples the directions within this angle of it (rad): the patch and the fit's
#: own smoothing.
FOOTPRINT = math.radians(12.0)
#: The pull of the unknown on a roll's end: the unknown-ness near the contacts' directions
#: there, within about this angle (rad), weighted by FRONTIER_WEIGHT against what the roll
#: touches (so that rolls are drawn towards what no single roll reaches).
FRONTIER_ANGLE = math.radians(40.0)
FRONTIER_WEIGHT = 1.0
#: Every this many samples is a visited direction for the progress (choose_roll).
VISITED_STRIDE = 5
#: Candidate end points: rings of the lower pad's disk and points per ring.
RINGS, PER_RING = 5, 24
#: The grid of the centre's end points spans this times the reach (the contact may be
#: centimetres from the centre's foot on an elongated object).
GRID_SCALE = 1.5
#: Rolls shorter than this are not candidates (m).
MIN_ROLL = 0.005
#: Prediction step along a roll (m).
PREDICTION_STEP = 0.001
#: The model is an ellipsoid fitted to the samples once there are this many, with semi-axes
#: within this factor of the grasp's half-width (else a sphere of that radius).
MODEL_MIN_SAMPLES = 200
MODEL_AXES_RANGE = 2.0
#: Until then the rolls move the centre at most this far (m): on a flat object the contact
#: moves several times as far as the centre (the sphere's foot), 2.9 times on a 34 x 32 x 20 mm
#: ellipsoid resting on its flat side, whose first roll of 10 mm took the contact 19 mm out.
PRIOR_MAX_ROLL = 0.006
#: Weight of the sphere in the ellipsoid's fit, per sample (exact samples within 35 deg of
#: the ends of the short axis of a 34 x 32.2 x 20 mm ellipsoid give 32.9 x 31.0 x 20.3 mm).
MODEL_PRIOR = 0.01
#: A roll whose mapping turns the upper pad by more than this relative to the object (rad)
#: is not taken: the object slips in spin by about 1.5 % of such turns (drake_dxgrip.execution),
#: which the pose estimate does not see.
MAX_RELATIVE_SPIN = 0.3
#: Steps (s) at which the gait waits for the pose estimate to start after start_time.
ESTIMATE_WAIT = 0.01
#: Seconds a stop costs besides the roll (the rest-to-rest timing's acceleration and the hold).
STOP_COST = 0.5


@dataclass(frozen=True)
class QuadricModel:
    """The surface the gait predicts and maps its rolls on: the centred ellipsoid
    ``p^T B^-1 p = 1`` in E (``B`` (3, 3) symmetric positive definite, m^2), a sphere of radius
    ``r`` for ``B = r^2 I``.  The point with outward normal ``n`` is ``B n / sqrt(n^T B n)``."""

    B: np.ndarray

    @staticmethod
    def sphere(radius: float) -> QuadricModel:
        return QuadricModel(radius**2 * np.eye(3))

    @staticmethod
    def from_points(points_E: np.ndarray, radius: float) -> QuadricModel:
        """The centred ellipsoid fitted to ``points_E`` (n, 3) by linear least squares on
        ``p^T A p = 1`` (A symmetric, six unknowns; ridge-regularised towards the sphere by
        :data:`MODEL_PRIOR`), or the sphere of ``radius`` when there
        are fewer than :data:`MODEL_MIN_SAMPLES` points or the fit is not an ellipsoid with
        semi-axes within a factor :data:`MODEL_AXES_RANGE` of ``radius``."""
        p = np.asarray(points_E, float)
        if len(p) >= MODEL_MIN_SAMPLES:
            x, y, z = p.T
            rows = np.column_stack([x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z])
            # Ridge towards the sphere: what the samples leave undetermined (one roll's band
            # fixes the curvature along it only) stays the grasp's sphere.
            W = math.sqrt(MODEL_PRIOR * len(p)) * radius**2 * np.eye(6)
            prior = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]) / radius**2
            a = np.linalg.lstsq(np.vstack([rows, W]), np.concatenate([np.ones(len(p)),
                                                                     W @ prior]),
                                rcond=None)[0]
            A = np.array([[a[0], a[3], a[4]], [a[3], a[1], a[5]], [a[4], a[5], a[2]]])
            eigenvalues = np.linalg.eigvalsh(A)
            if np.all(eigenvalues > 0.0):
                axes = eigenvalues**-0.5
                if np.all((axes > radius / MODEL_AXES_RANGE) & (axes < radius * MODEL_AXES_RANGE)):
                    return QuadricModel(np.linalg.inv(A))
        return QuadricModel.sphere(radius)

    def contact_points(self, n_E: np.ndarray) -> np.ndarray:
        """The points (k, 3) of outward normals ``n_E`` (k, 3), in E."""
        Bn = n_E @ self.B
        return Bn / np.sqrt(np.einsum("ki,ki->k", n_E, Bn))[:, None]

    def scaled_to(self, n_E: np.ndarray, height: float) -> QuadricModel:
        """The model scaled about E's origin so that its support at the normal ``n_E`` (3,)
        (the origin's height above a plane it rests on with that normal) is ``height`` m."""
        return QuadricModel(self.B * (height**2 / float(n_E @ self.B @ n_E)))

    def heights(self, n_E: np.ndarray) -> np.ndarray:
        """E's origin's height (k,) above the plane the model rests on with normals ``n_E``."""
        return np.sqrt(np.einsum("ki,ij,kj->k", n_E, self.B, n_E))


def predicted_rolls(model: QuadricModel, R_LE: np.ndarray, s: np.ndarray,
                    steps: int) -> np.ndarray:
    """``R_LE`` (3, 3) along the rolls that move E's origin by the plane vectors ``s``
    (k, 2) m, straight, on ``model`` resting on the plane z = 0 of L between two parallel
    pads, without slip or spin: (k, steps + 1, 3, 3), the first the start.

    The upper pad translated relative to the lower one by ``2 s`` rolls any object symmetric
    about its centre that way, without slip at either contact: its centre moves by ``s`` and,
    the contact being the centre's height ``h(n)`` below it, it turns at ``z x v / h(n)``
    (``v`` the centre's velocity); so only the support ``h(n) = sqrt(n^T B n)`` of the model
    enters.  The Lie midpoint rule in ``steps`` equal steps (:func:`rolled_along`)."""
    s = np.atleast_2d(np.asarray(s, float))
    return rolled_along(model, R_LE, np.repeat((s / steps)[:, None, :], steps, axis=1))


def rolled_along(model: QuadricModel, R_LE: np.ndarray, steps_L: np.ndarray) -> np.ndarray:
    """``R_LE`` (3, 3) along paths of E's origin given by their steps ``steps_L`` (k, m, 2) m
    in L (each step straight), rolled as in :func:`predicted_rolls`: (k, m + 1, 3, 3), the
    first the start.  The Lie midpoint rule, one step per step of the path."""
    steps_L = np.asarray(steps_L, float)
    k = len(steps_L)
    R = np.repeat(np.asarray(R_LE, float)[None], k, axis=0)
    out = [R]
    for j in range(steps_L.shape[1]):
        ds = steps_L[:, j]
        turn = np.column_stack([-ds[:, 1], ds[:, 0], np.zeros(k)])  # z x ds

        def rate(R, turn=turn):
            return turn / model.heights(-R[:, 2, :])[:, None]

        R = exp_so3_many(rate(exp_so3_many(0.5 * rate(R)) @ R)) @ R
        out.append(R)
    return np.stack(out, axis=1)


def contact_offsets(model: QuadricModel, R_LE: np.ndarray) -> np.ndarray:
    """The lower contact point's offset (..., 2) in L from E's origin, horizontally, at the
    orientations ``R_LE`` (..., 3, 3) (the upper contact's is the opposite)."""
    n = -R_LE[..., 2, :]
    p = model.contact_points(n.reshape(-1, 3)).reshape(n.shape)
    return np.einsum("...ij,...j->...i", R_LE, p)[..., :2]


def unknown_ness(online, regularization, weighting: str, directions_E: np.ndarray,
                 points_E: np.ndarray) -> tuple[np.ndarray, str]:
    """The unknown-ness of ``directions_E`` (n, 3): by how much the posterior standard
    deviation of the fitted radius exceeds what sampling gives (m: its median over the
    directions within :data:`FOOTPRINT` of a sample of ``points_E``, so that touching a
    sampled direction again is worth about nothing), or, while the samples cannot be
    fitted, 1 where no sample lies within :data:`FOOTPRINT` (else 0).  Returns it and its
    kind (``"posterior"`` or ``"occupancy"``)."""
    if len(points_E) == 0:
        return np.ones(len(directions_E)), "occupancy"
    d = points_E / np.linalg.norm(points_E, axis=1, keepdims=True)
    near = (directions_E @ d.T).max(axis=1) > math.cos(FOOTPRINT)
    try:
        fit = online.solve(regularization, weighting=weighting, min_coverage=0.0)
    except ReconstructionError:
        fit = None
    if fit is not None:
        az = np.arctan2(directions_E[:, 1], directions_E[:, 0])
        el = np.arcsin(np.clip(directions_E[:, 2], -1.0, 1.0))
        std = fit.radius_std(az, el)
        if np.all(np.isfinite(std)):
            return np.maximum(std - np.median(std[near]), 0.0), "posterior"
    return (~near).astype(float), "occupancy"


def _within(distances: np.ndarray, limit: float) -> np.ndarray:
    """Which paths of ``distances`` (k, steps) from a pad's centre keep within ``limit`` or,
    starting beyond it (the last roll ended farther out than predicted), never go farther
    out than they start and end within it."""
    start = distances[:, 0]
    bound = np.maximum(start, limit)
    return (distances.max(axis=1) <= bound + 1e-12) & (distances[:, -1] <= limit)


def path_values(model: QuadricModel, R: np.ndarray, unknown: np.ndarray,
                directions_E: np.ndarray, visited_E: np.ndarray | None) -> np.ndarray:
    """What each of the paths of orientations ``R`` (k, m + 1, 3, 3) of E in L on ``model``
    between the pads is worth (:func:`choose_roll`): the unknown-ness (``unknown``, of
    ``directions_E`` (n, 3)) of the directions it brings within :data:`FOOTPRINT` of either
    contact, plus :data:`FRONTIER_WEIGHT` times its progress towards the unknown beyond it
    (how much more unknown-ness lies near the contacts' directions at its end than near any
    of ``visited_E`` (m', 3), unit, or its start); or, when no path has any of either, the
    unknown-ness near the contacts' directions at its end.  Returns (k,)."""
    n_lower = -R[:, :, 2, :]  # -z_L in E: the outward normal at the lower contact
    p = model.contact_points(n_lower.reshape(-1, 3)).reshape(n_lower.shape)
    d = p / np.linalg.norm(p, axis=2, keepdims=True)  # the lower sample's direction; the
    cos_footprint = math.cos(FOOTPRINT)               # upper's is -d (a centred model)
    spread = 1.0 - math.cos(FRONTIER_ANGLE)

    def pull(d_k):  # the unknown-ness near the contacts' directions d_k (m, 3), both contacts
        c = d_k @ directions_E.T
        return (np.exp((c - 1.0) / spread) + np.exp((-c - 1.0) / spread)) @ unknown

    visited = d[:1, 0] if visited_E is None else np.vstack([d[:1, 0], visited_E])
    record = pull(visited).max()
    pulls = np.maximum(pull(d[:, -1]) - record, 0.0)
    values = np.array([float(unknown[(np.abs(d[i] @ directions_E.T) > cos_footprint)
                                     .any(axis=0)].sum()) for i in range(len(R))])
    values = values + FRONTIER_WEIGHT * pulls
    if not values.max() > 0.0:  # nothing new within reach: as near the unknown as it goes
        values = pull(d[:, -1])
    return values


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


def lower_pad_frame(plant, plant_context) -> tuple[RigidTransform, float]:
    """The lower pad's turned frame L in W (origin the pad's centre on its surface, z its
    normal, x and y the flange's turned by the pad's angle) and that angle (rad), from the
    robot's own joints."""
    phi = float(plant.GetJointByName("lower_pad_joint").get_angle(plant_context))
    X_SG = RigidTransform([0.0, 0.0, dxgrip_geometry().sensor_height])
    X_WG = plant.GetBodyByName("lower_ft_sensor").EvalPoseInWorld(plant_context) @ X_SG
    return X_WG @ RigidTransform(_Rz(phi)), phi


def half_width_and_offset(plant, plant_context) -> tuple[float, float]:
    """Half the jaws' separation and their offset (m), from the cranks' angles."""
    separation, offset = separation_and_offset(
        plant.GetJointByName("upper_crank_joint").get_angle(plant_context),
        plant.GetJointByName("lower_crank_joint").get_angle(plant_context))
    return 0.5 * float(separation), float(offset)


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

    def monitor(root):
        poses[round(root.get_time(), 9)] = plant.EvalBodyPoseInWorld(plant_context, body)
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
                                wall=wall, history=history, beyond_at=None)
    result.planned_moves = moves
    result.planning_time = planning
    return result


#: Candidate orientations of a directed figure-eight (evenly over the full turn: the
#: figure-eight turned by pi rolls the object the opposite way).
SWEEP_CANDIDATES = 24
#: Figure-eights predicted ahead for each candidate (the net roll of one, some 13 deg on a
#: 25 mm sphere with 8.5 mm lobes, is what carries the contacts on; its lobes sweep about as
#: far again either side).
SWEEP_LOOKAHEAD = 2


class SweepPlanner(LeafSystem):
    """Chooses the orientation of every figure-eight of the exploration gait from what is
    known so far (``exploration.gait: directed``).

    .. pydrake_system::

        name: SweepPlanner
        input_ports:
        - state
        - estimated_pose
        output_ports:
        - sweep_orientation

    It is the reconstructor's sample sink (:meth:`add`, forwarding every sample to ``sink``)
    and keeps a degree-:data:`PLANNING_DEGREE` fit of them.  ``sweep_orientation`` (1,) rad:
    the orientation ``theta`` in the lower pad's turned frame L of the next figure-eight of an
    :class:`~drake_dxgrip.systems.exploration_gait.ExplorationController` (which evaluates
    it as each figure-eight begins), or NaN before there are samples.  Each of
    :data:`SWEEP_CANDIDATES` orientations is predicted on the :class:`QuadricModel` of the
    samples (:data:`SWEEP_LOOKAHEAD` figure-eights of E's origin, from the pose estimate
    ``estimated_pose`` X_WE and the lower pad's frame, both from ``state``, the plant's:
    :func:`rolled_along`) and valued as the planned gait values its rolls
    (:func:`path_values`: the unknown-ness the contacts touch, plus their progress towards the
    unknown).  Every choice is kept in :attr:`choices`, and the wall-clock seconds spent
    choosing in :attr:`planning_time`.

    The frame L turns with the pads, and while both turn together the object turns with
    them: the orientation the figure-eight begins from in L is the one it has when chosen.

    Its samples, fit and choices live in the system, not in a Context (as the
    reconstructor's sink does): a diagram with a planner is for one run
    (:func:`~drake_dxgrip.station.MakeExplorationDiagram` builds one per run).
    """

    def __init__(self, plant, sink=None, *, lobe_radius: float, degree: int = 4,
                 smoothness_order: int = 1, regularization=1e-6,
                 weighting: str = "directions"):
        super().__init__()
        if not lobe_radius > 0:
            raise ExplorationError(f"lobe_radius {lobe_radius} m must be positive")
        self._plant, self._sink = plant, sink
        self._scratch = plant.CreateDefaultContext()
        self._recorder = SampleRecorder()
        self._fit = OnlineSphericalHarmonicFit(max(PLANNING_DEGREE, degree), smoothness_order)
        self._regularization, self._weighting = regularization, weighting
        self._n_fitted = 0
        self._directions_E = fibonacci_directions(SCORED_DIRECTIONS)
        # The centre's steps along SWEEP_LOOKAHEAD figure-eights at theta = 0 (1 mm apart).
        length = 4.0 * math.pi * lobe_radius
        n = int(math.ceil(length / PREDICTION_STEP))
        loop = np.array([figure_eight(s, lobe_radius)[0]
                         for s in np.linspace(0.0, length, n + 1)])
        self._steps0 = np.tile(np.diff(loop, axis=0), (SWEEP_LOOKAHEAD, 1))
        self.choices: list[dict] = []
        self.planning_time = 0.0
        self._state_port = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self._pose_port = self.DeclareAbstractInputPort(
            "estimated_pose", AbstractValue.Make(RigidTransform()))
        self.DeclareVectorOutputPort("sweep_orientation", 1, self._calc_orientation)

    def add(self, points_E) -> None:
        """The reconstructor's samples (k, 3) in E, m."""
        self._recorder.add(points_E)
        if self._sink is not None:
            self._sink.add(points_E)

    def _calc_orientation(self, context, output) -> None:
        points = self._recorder.points_E
        if not len(points):
            output.SetFromVector([np.nan])
            return
        began = time.perf_counter()
        self._fit.add(points[self._n_fitted:])
        self._n_fitted = len(points)
        plant, scratch = self._plant, self._scratch
        plant.SetPositionsAndVelocities(scratch, self._state_port.Eval(context))
        X_WL, _ = lower_pad_frame(plant, scratch)
        height, _ = half_width_and_offset(plant, scratch)
        X_LE = X_WL.inverse() @ self._pose_port.Eval(context)
        R_LE = X_LE.rotation().matrix()
        model = QuadricModel.from_points(points, height).scaled_to(-R_LE[2], height)
        unknown, kind = unknown_ness(self._fit, self._regularization, self._weighting,
                                     self._directions_E, points)
        thetas = 2.0 * np.pi * np.arange(SWEEP_CANDIDATES) / SWEEP_CANDIDATES
        c, s = np.cos(thetas), np.sin(thetas)
        rot = np.stack([np.column_stack([c, -s]), np.column_stack([s, c])], axis=1)
        R = rolled_along(model, R_LE, np.einsum("kij,mj->kmi", rot, self._steps0))
        visited = points[::VISITED_STRIDE]
        values = path_values(model, R, unknown, self._directions_E,
                             visited / np.linalg.norm(visited, axis=1, keepdims=True))
        best = int(np.argmax(values))
        self.choices.append({"t_s": context.get_time(), "theta_rad": float(thetas[best]),
                             "value": float(values[best]), "unknown": kind})
        self.planning_time += time.perf_counter() - began
        output.SetFromVector([thetas[best]])
