"""Explore, reconstruct, plan, execute: ``dxgrip pipeline`` (the closed-loop issue, part 2).

:func:`run_pipeline` runs the whole loop on one object that the planner does not know:

1. **explore**: the station rolls the object between the pads with the figure-eight gait and
   the :class:`~drake_dxgrip.systems.shape_reconstructor.ShapeReconstructor` samples it
   (:func:`~drake_dxgrip.runs.run_exploration`, the ``explore`` scenario's settings);
2. **reconstruct**: the samples, in the estimate's frame E, are put in the object's frame O by
   the estimate's start (``X_OE``, from the pose the estimate started at: what a motion-capture
   marker frame, or the start of the estimate itself, defines) and fitted with the
   exploration's degree, smoothness and regularization.  The fit must be a surface the planner
   can roll: a positive radius, convex (Gaussian curvature > 0 at 10 242 directions), and
   covered (coverage at least
   :data:`PLANNING_MIN_COVERAGE`).  Where it is not convex, lambda is raised tenfold
   at a time, up to :data:`MAX_LAMBDA`, and the lambda used is reported; a reconstruction that
   stays non-convex, or does not cover enough, is a :class:`~drake_dxgrip.errors.PlanningError`
   naming why, before any planning;
3. **plan and execute**: :func:`~drake_dxgrip.execution.run_execution` with the reconstruction
   as the surface planned on and mapped, on the true object, open loop or closed
   (``execution.closed_loop``).

The result has the execution's figures, the reconstruction's (rms radial error and Hausdorff
distance against the true object) and every phase's wall time.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform

from drake_dxgrip.errors import ExplorationError, PlanningError, ReconstructionError
from drake_dxgrip.execution import ExecutionResult, run_execution
from drake_dxgrip.reconstruction import OnlineSphericalHarmonicFit, check_regularization
from drake_dxgrip.reconstruction.evaluation import evaluate_reconstruction
from drake_dxgrip.runs import run_exploration
from drake_dxgrip.scenario import StationScenario

__all__ = ["PipelineResult", "Reconstruction", "explore_and_reconstruct", "pipeline_scenarios",
           "plannable_reconstruction", "run_pipeline"]

#: The largest lambda tried to make a reconstruction convex.
MAX_LAMBDA = 1.0
#: The least coverage (the fraction of directions within the fit's coverage angle of a
#: sample, reconstruction.online) of a reconstruction planned on: the plans roll over the
#: whole object, and where nothing was sampled the fit extrapolates.
PLANNING_MIN_COVERAGE = 0.9


@dataclass(kw_only=True)
class PipelineResult:
    """What :func:`run_pipeline` measured (SI units)."""

    execution: ExecutionResult
    # The reconstruction planned on: degree, the lambda used (raised from the exploration's
    # where the fit was not convex), the exploration's own lambda, the samples' coverage.
    degree: int
    regularization: float
    exploration_regularization: float
    coverage: float
    # Against the true object (evaluate_reconstruction, in O): m and relative to its mean
    # radius ({} for an object without a radial truth).
    accuracy: dict = field(default_factory=dict)
    # The exploration's pose-estimate drift at its end (m, rad).
    drift_position: float = float("nan")
    drift_angle: float = float("nan")
    # Wall-clock seconds of each phase.
    phase_times: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {**self.execution.to_dict(),
                "reconstruction": {"degree": self.degree,
                                   "regularization": self.regularization,
                                   "exploration_regularization":
                                       self.exploration_regularization,
                                   "coverage": self.coverage,
                                   "pose_drift_position_m": self.drift_position,
                                   "pose_drift_angle_rad": self.drift_angle,
                                   **self.accuracy},
                "phase_times_s": self.phase_times}


def plannable_reconstruction(points_O, degree: int, smoothness_order: int, regularization,
                             weighting: str):
    """Fit ``points_O`` (n, 3, m) and return ``(fit, surface)``: the fit with the smallest
    lambda, from ``regularization`` up by tens to :data:`MAX_LAMBDA`, whose surface is convex
    (module docstring).

    Raises
    ------
    PlanningError
        Too few samples or too little coverage to fit, or no convex fit up to MAX_LAMBDA
        (naming the curvature and the lambdas tried).
    """
    online = OnlineSphericalHarmonicFit(degree, smoothness_order)
    online.add(np.asarray(points_O, float))
    try:
        fit = online.solve(regularization, weighting=weighting,
                           min_coverage=PLANNING_MIN_COVERAGE)
    except ReconstructionError as exc:
        raise PlanningError(f"the reconstruction cannot be planned on: {exc}") from exc
    tried = []
    while True:
        surface = fit.surface
        tried.append(fit.regularization)
        if surface is not None and surface.is_convex:
            return fit, surface
        lam = max(10.0 * fit.regularization, 1e-8)
        if lam > MAX_LAMBDA:
            why = ("its radius is not positive everywhere" if surface is None else
                   "it is not convex (negative Gaussian curvature)")
            raise PlanningError(
                f"the reconstruction cannot be planned on: {why} at every lambda tried "
                f"({', '.join(f'{v:.3g}' for v in tried)}); the rolling planner needs a "
                "convex surface")
        fit = online.solve(lam, weighting=weighting)


@dataclass(kw_only=True)
class Reconstruction:
    """A reconstruction to plan on (:func:`explore_and_reconstruct`), in the object's frame O."""

    fit: object  # the FitResult
    surface: object  # its SphericalHarmonicSurface, convex
    exploration_regularization: float
    accuracy: dict
    drift_position: float
    drift_angle: float
    phase_times: dict


def explore_and_reconstruct(explore: StationScenario, *, progress=None) -> Reconstruction:
    """Steps 1 and 2 of the module docstring: explore ``explore``'s object and fit a surface
    that can be planned on.

    Raises
    ------
    PlanningError
        The exploration lost the grasp or never estimated a pose, or the fit cannot be
        planned on (:func:`plannable_reconstruction`).
    """
    times = {}
    t0 = time.perf_counter()
    explored = run_exploration(explore, progress=progress)
    times["explore"] = time.perf_counter() - t0
    if explored.grasp_lost_at is not None:
        raise PlanningError(f"the exploration lost the grasp at t = "
                            f"{explored.grasp_lost_at:.3f} s ({explored.grasp_lost_reason}): "
                            "nothing to reconstruct")
    if explored.X_OE is None:
        raise PlanningError("the exploration never estimated the object's pose: nothing to "
                            "reconstruct")
    t0 = time.perf_counter()
    e = explore.exploration
    X_OE = explored.X_OE
    points_O = explored.points_E @ X_OE.rotation().matrix().T + X_OE.translation()
    fit, surface = plannable_reconstruction(points_O, e.degree, e.smoothness_order,
                                            check_regularization(e.regularization),
                                            e.weighting)
    try:  # the fit is in O already
        accuracy = evaluate_reconstruction(fit, RigidTransform(), explore.object)
    except ExplorationError:  # an object without a radial truth (a mesh)
        accuracy = {}
    times["reconstruct"] = time.perf_counter() - t0
    return Reconstruction(
        fit=fit, surface=surface, exploration_regularization=float(
            explored.fit.regularization if explored.fit is not None else np.nan),
        accuracy=accuracy, drift_position=explored.drift_position,
        drift_angle=explored.drift_angle, phase_times=times)


def run_pipeline(explore: StationScenario, execute: StationScenario, *, progress=None,
                 meshcat=None, reconstruction: Reconstruction | None = None) -> PipelineResult:
    """Explore ``explore``'s object, reconstruct it, plan ``execute``'s goal on the
    reconstruction and execute it on the true object (module docstring).  The two scenarios
    must hold the same object (``execute``'s is the one simulated).  ``reconstruction`` (from
    :func:`explore_and_reconstruct` of the same ``explore``) skips steps 1-2."""
    if explore.object != execute.object:
        raise PlanningError(f"the pipeline explores and executes one object; got "
                            f"{explore.object!r} and {execute.object!r}")
    r = reconstruction or explore_and_reconstruct(explore, progress=progress)
    t0 = time.perf_counter()
    result = run_execution(execute, meshcat, progress=progress, surface=r.surface)
    times = {**r.phase_times, "plan": result.preparation_time,
             "execute": time.perf_counter() - t0 - result.preparation_time}
    return PipelineResult(
        execution=result, degree=r.fit.degree, regularization=float(r.fit.regularization),
        exploration_regularization=r.exploration_regularization,
        coverage=float(r.fit.coverage), accuracy=r.accuracy,
        drift_position=r.drift_position, drift_angle=r.drift_angle, phase_times=times)


def pipeline_scenarios(object_spec: str, goal_rpy_deg, goal_contact=(0.0, 0.0), *,
                       closed_loop: str | None = None, explore_duration: float | None = None):
    """The named ``explore`` and ``execute`` scenarios with ``object_spec`` and the goal."""
    from drake_dxgrip.scenario import validate_station_scenario

    explore = dataclasses.replace(_named_scenario("explore"), object=object_spec)
    if explore_duration is not None:
        explore = dataclasses.replace(explore, duration=float(explore_duration))
    execute = _named_scenario("execute")
    x = dataclasses.replace(execute.execution, goal_rpy_deg=[float(v) for v in goal_rpy_deg],
                            goal_contact=[float(v) for v in goal_contact])
    if closed_loop is not None:
        x = dataclasses.replace(x, closed_loop=dataclasses.replace(x.closed_loop,
                                                                   mode=closed_loop))
    execute = dataclasses.replace(execute, object=object_spec, execution=x)
    for s in (explore, execute):
        validate_station_scenario(s)
    return explore, execute


@functools.cache
def _loaded_named_scenario(name: str) -> StationScenario:
    from drake_dxgrip.scenario import load_named_station_scenario

    return load_named_station_scenario(name)


def _named_scenario(name: str) -> StationScenario:
    # A copy of the named scenario, loaded once per process (0.14 s a load; a sweep builds two
    # for every cell it checks and runs).
    return copy.deepcopy(_loaded_named_scenario(name))
