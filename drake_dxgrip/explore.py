"""Explore an object in the simulated DxGrip-II and reconstruct its shape (``dxgrip explore``).

:func:`run_exploration` simulates a :class:`~drake_dxgrip.station.StationScenario` whose
``exploration`` settings choose the contact source (exact contact results or tactile sensing),
the figure-eight gait (:class:`~drake_dxgrip.explorer.ExplorationController`) and the fit; the
:class:`~drake_dxgrip.exploration.ShapeReconstructor` accumulates the online fit of its
body-frame samples in its Context and hands them to a :class:`SampleRecorder`, which keeps
them for evaluation.  A lost grasp stops
the simulation; the samples taken until then are kept and fitted.

:func:`evaluate_reconstruction` compares a fit with the true object.  The fit lives in the
estimate's frame E, which the robot chose; the evaluation (not the robot) aligns it with the
object's frame O through the true pose at the estimate's start, ``X_OE = X_WO(t0)^-1
X_WE(t0)``.  Errors are measured along 2000 near-uniform rays from O's origin: the true radius
against the distance at which the ray leaves the reconstruction, rms over the rays, relative
to the true mean radius; the Hausdorff distance is the symmetric one between those two point
sets on 10242 rays.

Units are SI (metres, radians, seconds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from drake_dxgrip.errors import ExplorationError
from drake_dxgrip.objects import cone_sphere_radius, object_surface, parse_object_spec
from drake_dxgrip.reconstruction import FitResult, fibonacci_directions


class SampleRecorder:
    """A :class:`~drake_dxgrip.exploration.ShapeReconstructor` sink that keeps every sample
    (in the estimate's frame E, metres), for evaluation and re-fitting; the reconstructor's
    own online fit lives in its Context."""

    def __init__(self):
        self._chunks = []

    def add(self, points_E) -> None:
        self._chunks.append(np.array(points_E, dtype=float).reshape(-1, 3))

    @property
    def points_E(self) -> np.ndarray:
        """(n, 3) float: every sample so far."""
        return np.concatenate(self._chunks) if self._chunks else np.zeros((0, 3))


def parse_regularization(text):
    """``"gcv"`` or a number ``lambda >= 0`` (given as a number or a string)."""
    if isinstance(text, str) and text.strip().lower() == "gcv":
        return "gcv"
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ExplorationError(
            f"regularization must be 'gcv' or a number >= 0, got {text!r}") from None
    if not value >= 0:
        raise ExplorationError(f"regularization must be 'gcv' or a number >= 0, got {value}")
    return value


def true_radius(spec, directions_O) -> np.ndarray:
    """The object's radius (m) along unit directions (n, 3) from O's origin.

    Raises
    ------
    ExplorationError
        ``mesh`` objects, which have no radial function to compare with.
    """
    spec = parse_object_spec(spec) if isinstance(spec, str) else spec
    d = np.asarray(directions_O, float)
    if spec.kind == "cone_sphere":
        return np.asarray(cone_sphere_radius(d, *spec.parameters), float)
    surface = object_surface(spec)
    if surface is None:
        raise ExplorationError(f"no radial function to evaluate a {spec.kind!r} object against")
    azimuth = np.arctan2(d[:, 1], d[:, 0])
    elevation = np.arcsin(np.clip(d[:, 2], -1.0, 1.0))
    return np.asarray(surface.radius(azimuth, elevation), float)


def _fit_radius_along(fit: FitResult, p_E: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(p_E, axis=1)
    u = np.arctan2(p_E[:, 1], p_E[:, 0])
    v = np.arcsin(np.clip(p_E[:, 2] / np.maximum(n, 1e-300), -1.0, 1.0))
    return fit.radius(u, v)


def ray_exit(fit: FitResult, X_OE: RigidTransform, directions_O) -> np.ndarray:
    """Distance (m) from O's origin along each unit direction (n, 3) at which the ray leaves
    the fitted surface (given in E), by bisection on ``|x_E| - rho_E(x_E / |x_E|)``.

    Raises
    ------
    ExplorationError
        If O's origin is not inside the fitted surface.
    """
    d_O = np.asarray(directions_O, float)
    X_EO = X_OE.inverse()
    o_E = X_EO.translation()
    d_E = d_O @ X_EO.rotation().matrix().T
    inside = np.linalg.norm(o_E) - _fit_radius_along(fit, o_E[None, :])[0]
    if not inside < 0:
        raise ExplorationError(f"O's origin lies {inside * 1e3:.2f} mm outside the "
                               f"reconstruction: the frames are not aligned")
    lo = np.zeros(len(d_O))
    hi = np.full(len(d_O), 4.0 * float(np.max(np.abs(fit.coefficients[0]))) + 1.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        x = o_E + mid[:, None] * d_E
        outside = np.linalg.norm(x, axis=1) > _fit_radius_along(fit, x)
        hi = np.where(outside, mid, hi)
        lo = np.where(outside, lo, mid)
    return 0.5 * (lo + hi)


def evaluate_reconstruction(fit: FitResult, X_OE: RigidTransform, spec) -> dict:
    """Accuracy of a fit (in E) against the true object (in O); see the module docstring.

    Returns
    -------
    dict
        ``mean_radius`` (m), ``rms_radial_error`` (m), ``rms_radial_error_rel``,
        ``max_radial_error`` (m), ``hausdorff`` (m), ``hausdorff_rel``.
    """
    from scipy.spatial import cKDTree

    d = fibonacci_directions(2000)
    rho = true_radius(spec, d)
    error = ray_exit(fit, X_OE, d) - rho
    dense = fibonacci_directions(10242)
    true_points = true_radius(spec, dense)[:, None] * dense
    fit_points = ray_exit(fit, X_OE, dense)[:, None] * dense
    h = max(cKDTree(true_points).query(fit_points)[0].max(),
            cKDTree(fit_points).query(true_points)[0].max())
    mean = float(np.mean(rho))
    rms = float(np.sqrt(np.mean(error**2)))
    return {"mean_radius": mean, "rms_radial_error": rms, "rms_radial_error_rel": rms / mean,
            "max_radial_error": float(np.max(np.abs(error))), "hausdorff": float(h),
            "hausdorff_rel": float(h) / mean}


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
        Its ``exploration`` settings are used; ``duration`` overrides ``duration_s``.
    meshcat : Meshcat, optional
    progress : callable(done_s, total_s), optional

    Returns
    -------
    ExplorationResult
    """
    import time

    from drake_dxgrip.exploration import MakeExplorationDiagram

    e = scenario.exploration
    total = float(scenario.duration_s if duration is None else duration)
    if not total > e.start_time:
        raise ExplorationError(f"duration {total} s must exceed the exploration's start "
                               f"{e.start_time} s")
    regularization = parse_regularization(e.regularization)
    recorder = SampleRecorder()
    diagram = MakeExplorationDiagram(
        scenario, recorder, use_tactile=e.contacts == "tactile", meshcat=meshcat,
        closed_loop=True, seed=e.seed, start_time=e.start_time, degree=e.degree,
        smoothness_order=e.smoothness_order, regularization=regularization,
        weighting=e.weighting,
        controller_options={"speed": e.speed, "sweep_radius": e.sweep_radius,
                            "loops_per_sweep": e.loops_per_sweep,
                            "turn_rate": e.turn_rate,
                            "turn_acceleration": e.turn_acceleration,
                            "start_time": e.start_time})
    context = diagram.CreateDefaultContext()
    simulator = Simulator(diagram, context)
    station = diagram.GetSubsystemByName("station")
    plant = station.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)
    recon = diagram.GetSubsystemByName("reconstructor")
    recon_context = recon.GetMyContextFromRoot(context)
    body = plant.GetBodyByName("object")
    lost_port = diagram.GetOutputPort("grasp.grasp_lost")
    limits_port = diagram.GetOutputPort("jaw.beyond_limits")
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

    simulator.set_monitor(monitor)
    if meshcat is not None:
        meshcat.StartRecording()
    start = time.perf_counter()
    t = 0.0
    while t < total - 1e-12 and not lost:
        t = min(total, t + 0.5)
        simulator.AdvanceTo(t)
        t = context.get_time()
        history.append((t, int(recon.GetOutputPort("sample_count").Eval(recon_context)[0])))
        if progress is not None:
            progress(t, total)
    wall = time.perf_counter() - start
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()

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
    except Exception as exc:  # ReconstructionError: too few samples or too little coverage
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


def reconstruction_mesh(fit: FitResult, X_OE: RigidTransform, subdivisions: int = 5):
    """The reconstruction as a trimesh in the object's frame O (metres): an icosphere's
    directions (in E) scaled by the fitted radius, moved by ``X_OE``."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    d = np.asarray(sphere.vertices, float)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p_E = _fit_radius_along(fit, d)[:, None] * d
    p_O = p_E @ X_OE.rotation().matrix().T + X_OE.translation()
    return trimesh.Trimesh(vertices=p_O, faces=np.asarray(sphere.faces), process=False)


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
    import dataclasses
    import json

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
