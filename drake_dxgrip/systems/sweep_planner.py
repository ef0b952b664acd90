"""The directed exploration gait's planner (``exploration.gait: directed``), and the model,
prediction and valuation of rolls it shares with the planned gait
(:mod:`drake_dxgrip.planned_exploration`).

:class:`SweepPlanner` chooses the orientation of every figure-eight of the
:class:`~drake_dxgrip.systems.exploration_gait.ExplorationController` from the samples so far
and the pose estimate.  Both gaits predict rolls on a :class:`QuadricModel` (the centred
ellipsoid fitted to the samples) by :func:`rolled_along` (the object turning at
``z x v / h(n)``, ``v`` its centre's velocity and ``h`` its height over the lower pad), score
the directions of the object by :func:`unknown_ness` (the posterior of a
degree-:data:`PLANNING_DEGREE` fit) and value a predicted path by :func:`path_values`.

Units are SI (metres, radians).  Frames: E the pose estimate's, L the lower pad's turned frame
(:func:`lower_pad_frame`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from drake_dxgrip.errors import ExplorationError, ReconstructionError
from drake_dxgrip.geometry.lattice import fibonacci_directions
from drake_dxgrip.geometry.rotations import exp_so3_many
from drake_dxgrip.gripper import dxgrip_geometry, separation_and_offset
from drake_dxgrip.reconstruction.online import OnlineSphericalHarmonicFit
from drake_dxgrip.systems.exploration_gait import figure_eight
from drake_dxgrip.systems.shape_reconstructor import SampleRecorder

__all__ = ["QuadricModel", "SweepPlanner", "contact_offsets", "half_width_and_offset",
           "lower_pad_frame", "path_values", "predicted_rolls", "rolled_along",
           "unknown_ness"]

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
#: Prediction step along a roll (m).
PREDICTION_STEP = 0.001
#: The model is an ellipsoid fitted to the samples once there are this many, with semi-axes
#: within this factor of the grasp's half-width (else a sphere of that radius).
MODEL_MIN_SAMPLES = 200
MODEL_AXES_RANGE = 2.0
#: Weight of the sphere in the ellipsoid's fit, per sample (exact samples within 35 deg of
#: the ends of the short axis of a 34 x 32.2 x 20 mm ellipsoid give 32.9 x 31.0 x 20.3 mm).
MODEL_PRIOR = 0.01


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


def path_values(model: QuadricModel, R: np.ndarray, unknown: np.ndarray,
                directions_E: np.ndarray, visited_E: np.ndarray | None) -> np.ndarray:
    """What each of the paths of orientations ``R`` (k, m + 1, 3, 3) of E in L on ``model``
    between the pads is worth (as in
    :func:`~drake_dxgrip.planned_exploration.choose_roll`): the unknown-ness (``unknown``, of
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


def lower_pad_frame(plant, plant_context) -> tuple[RigidTransform, float]:
    """The lower pad's turned frame L in W (origin the pad's centre on its surface, z its
    normal, x and y the flange's turned by the pad's angle) and that angle (rad), from the
    robot's own joints."""
    phi = float(plant.GetJointByName("lower_pad_joint").get_angle(plant_context))
    X_SG = RigidTransform([0.0, 0.0, dxgrip_geometry().sensor_height])
    X_WG = plant.GetBodyByName("lower_ft_sensor").EvalPoseInWorld(plant_context) @ X_SG
    return X_WG @ RigidTransform(RotationMatrix.MakeZRotation(phi)), phi


def half_width_and_offset(plant, plant_context) -> tuple[float, float]:
    """Half the jaws' separation and their offset (m), from the cranks' angles."""
    separation, offset = separation_and_offset(
        plant.GetJointByName("upper_crank_joint").get_angle(plant_context),
        plant.GetJointByName("lower_crank_joint").get_angle(plant_context))
    return 0.5 * float(separation), float(offset)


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
