"""Planning rolling motions among obstacles (paper section IV-A).

1. A collision-free path of configurations (contact point on the plane, object orientation)
   that ignores the rolling constraint, from OMPL's RRTConnect (:mod:`planners.sampling`),
   interpolated into waypoints.
2. The local-local planner (:mod:`planners.local`) from waypoint to waypoint.  Each local plan
   is rolled (:func:`drake_dxgrip.rolling.roll_from_state`) and every sampled pose checked
   against the obstacles: a plan that leaves free space is replanned with loops half the size
   (the local-local property: smaller loops, a thinner tube around the path), so each piece
   stays in a free tube around the path.  The next piece starts from the state the loops'
   exact effects predict (geodesics to 1e-10; over the paper's corridor plan the prediction
   and a full roll of the plane path differ by about 1e-7 rad, and the tests roll it).
3. The last piece goes to the goal with the requested tolerance.

The result is a plane path (a polyline of contact points) that alone reproduces the motion:
rolled from the start pose without slip or spin it ends at the predicted final pose.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from drake_dxgrip.planners.local import plan_local
from drake_dxgrip.planners.loops import plane_map
from drake_dxgrip.planners.obstacles import Obstacles
from drake_dxgrip.planners.sampling import (
    NoConfigurationPath,
    plan_configuration_path,
    rotation_angle,
    tilt_angle,
)
from drake_dxgrip.planners.scenario import PlannerSpec
from pydrake.math import RigidTransform, RotationMatrix

from drake_dxgrip.errors import GeometryError, PlanningError, RollingError
from drake_dxgrip.geometry.geodesics import geodesic_between
from drake_dxgrip.geometry.surfaces import Surface
from drake_dxgrip.rolling import (
    RollingState,
    pose_from_state,
    poses_from_states,
    resting_pose,
    roll_from_state,
    state_from_pose,
)


@dataclass
class PlannerSettings(PlannerSpec):
    """Knobs of :func:`plan_rolling` (SI units): the scenario's budget (the
    :class:`~drake_dxgrip.planners.scenario.PlannerSpec` fields ``time_limit`` in seconds,
    ``seed``, ``max_moves``) and the planner's tuning, which scenarios leave at these
    defaults."""

    #: Largest contact travel between waypoints of the configuration path, metres.
    waypoint_step_m: float = 0.35
    #: Largest orientation change between waypoints, radians.
    waypoint_step_rad: float = 0.6
    #: Largest loop on the object, metres (default: half the object's inner radius).
    loop_size_m: float | None = None
    #: Tolerances at intermediate waypoints (metres, radians): loose, the path is only a guide.
    waypoint_position_tolerance_m: float = 0.02
    waypoint_angle_tolerance_rad: float = 0.05
    #: Halvings of the loop size tried before a piece is declared blocked.
    max_shrink: int = 4
    #: Integration tolerance used to roll and check each piece.
    rtol: float = 1e-8
    #: Straight steps of a transcribed plan (method "transcription").
    transcription_nodes: int = 60


@dataclass
class RollingPlan:
    """A rolling plan.  Poses are ``X_PO``: the object frame O in the plane frame P."""

    surface: Surface
    start_pose: RigidTransform
    goal_pose: RigidTransform
    plane_path: np.ndarray
    predicted_final_pose: RigidTransform
    planning_time_s: float
    move_bound: int
    waypoints: list
    position_error_m: float
    angle_error_rad: float
    pieces: list = field(default_factory=list)
    #: How it was made: "local_local" or "direct" (PlannerSpec.method).  A direct plan has no
    #: a-priori bound on its moves: its ``move_bound`` is its number of moves.
    method: str = "local_local"
    #: The rolled length as the planner went: ``(seconds since the planner started, metres)``,
    #: the first feasible plan's first; the shortening stage (objective "shortest") adds one
    #: entry per kept step, and a last one with the first plan's length if the shortened plan
    #: failed its check (then the first plan is returned, with a warning).
    length_history: list = field(default_factory=list)
    #: The first feasible plan's plane path when the shortening stage changed it, else None.
    initial_plane_path: np.ndarray | None = None

    @property
    def moves(self) -> int:
        return len(self.plane_path) - 1

    @property
    def rolling_length_m(self) -> float:
        """Length of the plane path, metres: also the length of the contact's path on the
        object (rolling has no slip)."""
        return float(np.linalg.norm(np.diff(self.plane_path, axis=0), axis=1).sum())

    @property
    def path_length_m(self) -> float:
        """:attr:`rolling_length_m` under its former name (kept for compatibility)."""
        return self.rolling_length_m

    @cached_property
    def _lower_bound_terms(self) -> tuple[float, float, str]:
        return rolling_lower_bound_terms(self.surface, self.start_pose, self.goal_pose)

    @property
    def lower_bound_m(self) -> float:
        """:func:`rolling_lower_bound` of the start and goal poses, metres (computed once)."""
        plane_m, object_m, _ = self._lower_bound_terms
        return max(plane_m, object_m)

    @property
    def lower_bound_kind(self) -> str:
        """The distance on the object that entered :attr:`lower_bound_m`: ``"geodesic"`` or
        ``"chord"`` (see :func:`rolling_lower_bound_terms`)."""
        return self._lower_bound_terms[2]

    def to_dict(self) -> dict:
        """The plan as JSON-able data (4x4 lists for poses, n x 2 list for the path)."""
        return {
            "start_pose": self.start_pose.GetAsMatrix4().tolist(),
            "goal_pose": self.goal_pose.GetAsMatrix4().tolist(),
            "plane_path": self.plane_path.tolist(),
            "predicted_final_pose": self.predicted_final_pose.GetAsMatrix4().tolist(),
            "planning_time_s": self.planning_time_s,
            "move_bound": int(self.move_bound),
            "moves": int(self.moves),
            "rolling_length_m": self.rolling_length_m,
            "path_length_m": self.path_length_m,
            "lower_bound_m": self.lower_bound_m,
            "lower_bound_kind": self.lower_bound_kind,
            "position_error_m": self.position_error_m,
            "angle_error_deg": float(np.rad2deg(self.angle_error_rad)),
            "waypoints": len(self.waypoints),
            "method": self.method,
            "length_history": [[float(t), float(m)] for t, m in self.length_history],
        }


def rolling_lower_bound_terms(surface: Surface, X_PO_start,
                              X_PO_goal) -> tuple[float, float, str]:
    """The two terms of :func:`rolling_lower_bound`: ``(plane_m, object_m, object_kind)``.

    ``plane_m`` is the distance on the plane between the start and goal contact points;
    ``object_m`` a lower bound on the distance along the object's surface between its start
    and goal contact points: the geodesic distance (``object_kind`` ``"geodesic"``, from
    :func:`~drake_dxgrip.geometry.geodesic_between`) or, where that fails (goal contact far
    from the start's: beyond the injectivity radius, near-antipodal) or its geodesic passes a
    conjugate point (so is not the shortest), the chord, the straight-line distance in O
    (``"chord"``: never more than the geodesic distance).
    """
    a = state_from_pose(surface, X_PO_start, resting_tolerance=1e-6)
    b = state_from_pose(surface, X_PO_goal, resting_tolerance=1e-6)
    plane_m = float(np.linalg.norm(b.x - a.x))
    try:
        g = geodesic_between(surface, a.contact, b.contact)
    except GeometryError:
        g = None
    if g is not None and not np.any(g.jacobi[1:] < 0.0):  # no conjugate point passed
        return plane_m, g.length, "geodesic"
    p_a = surface.point(a.chart, *a.u)
    p_b = surface.point(b.chart, *b.u)
    return plane_m, float(np.linalg.norm(p_b - p_a)), "chord"


def rolling_lower_bound(surface: Surface, X_PO_start, X_PO_goal) -> float:
    """A lower bound (metres) on the rolling length of any motion of ``surface`` from pose
    ``X_PO_start`` to ``X_PO_goal`` (``X_PO``, resting on the plane z = 0): the larger of the
    plane displacement between the start and goal contact points and the distance on the
    object between its start and goal contact points (the geodesic distance, else the chord:
    :func:`rolling_lower_bound_terms`).  Both hold since rolling has no slip: the plane path
    and the contact's path on the object have the same length.

    It bounds motions that reach the goal exactly; a plan that stops inside its tolerance may
    be shorter than it by about that tolerance.
    """
    plane_m, object_m, _ = rolling_lower_bound_terms(surface, X_PO_start, X_PO_goal)
    return max(plane_m, object_m)


#: Largest wall-clock time (s) of the collision-free sampling phase (RRTConnect, which ignores
#: the rolling constraint): it gets half the time left of the planner's time limit, at most
#: this (and at least MIN_SAMPLING_TIME), so that the rest goes to the rolling pieces.
MAX_SAMPLING_TIME = 2.0
MIN_SAMPLING_TIME = 0.05


def _no_path_message(exc: NoConfigurationPath, sampling_time: float, time_limit: float) -> str:
    """The sampler's failure with the limits the planner really gave it."""
    head = (f"no collision-free path from the start ({exc.start}) to the goal ({exc.goal}): "
            f"RRTConnect searched for {sampling_time:.3g} s")
    if sampling_time >= MAX_SAMPLING_TIME:
        return (f"{head}, its cap (half the time left of the time_limit of {time_limit:g} s, "
                f"at most {MAX_SAMPLING_TIME:g} s: a longer time_limit does not extend it); the "
                "goal is unreachable through free space (a box or wall across the way), or "
                "only through a passage too narrow to be found in that time")
    share = (f"half the time left of the time_limit of {time_limit:g} s"
             if sampling_time > MIN_SAMPLING_TIME else
             f"its minimum (little was left of the time_limit of {time_limit:g} s)")
    return (f"{head}, {share}; the goal may "
            f"be unreachable through free space, or a time_limit of "
            f"{2 * MAX_SAMPLING_TIME:g} s or more gives the search its full "
            f"{MAX_SAMPLING_TIME:g} s")


def _pose_error(surface, X_a: RigidTransform, X_b: RigidTransform, free_yaw: bool = False):
    """Contact-point distance on the plane (m) and orientation geodesic angle (rad); with
    ``free_yaw``, the least angle over turns about the plane's normal, which is the angle
    between the normal's directions in the two object frames."""
    c_a = state_from_pose(surface, X_a, resting_tolerance=1e-6).x
    c_b = state_from_pose(surface, X_b, resting_tolerance=1e-6).x
    R_a, R_b = X_a.rotation().matrix(), X_b.rotation().matrix()
    if free_yaw:
        return float(np.linalg.norm(c_a - c_b)), tilt_angle(R_a, R_b)
    return float(np.linalg.norm(c_a - c_b)), rotation_angle(R_a, R_b)


def _xy_bounds(obstacles: Obstacles, p_start, p_goal, margin):
    lo = np.minimum(p_start, p_goal) - margin
    hi = np.maximum(p_start, p_goal) + margin
    if obstacles.corridor is not None and np.isfinite(obstacles.corridor.width):
        half = 0.5 * obstacles.corridor.width
        lo[1], hi[1] = -half, half
    if obstacles.workspace is not None and np.isfinite(obstacles.workspace.radius):
        c, r = np.asarray(obstacles.workspace.center, float), obstacles.workspace.radius
        lo, hi = np.maximum(lo, c - r), np.minimum(hi, c + r)
    return (tuple(lo), tuple(hi))


def _endpoints_and_waypoints(surface, X_PO_start, X_PO_goal, obstacles, position_tolerance,
                             angle_tolerance, budget, waypoint_step, t0, progress):
    """What every method starts from: the start and goal states and poses, checked, and the
    collision-free configuration path as waypoints ``[(p_xy, R_PO), ...]`` at most
    ``waypoint_step`` (m, rad) apart.  Raises :class:`PlanningError` as :func:`plan_rolling`
    documents."""
    if not (position_tolerance > 0 and angle_tolerance > 0):
        raise PlanningError(
            f"tolerances must be positive: position {position_tolerance} m, angle "
            f"{angle_tolerance} rad"
        )
    fits, why = obstacles.fits_corridor_somehow()
    if not fits:
        raise PlanningError(why)
    try:
        start = state_from_pose(surface, X_PO_start)
        goal = state_from_pose(surface, X_PO_goal)
    except RollingError as exc:
        raise PlanningError(f"start or goal pose: {exc}") from exc
    X_start, X_goal = pose_from_state(surface, start), pose_from_state(surface, goal)
    for what, X in (("start pose", X_start), ("goal pose", X_goal)):
        pen = obstacles.penetrations(X)
        if pen:
            raise PlanningError(obstacles.describe_penetrations(what, pen))

    def is_valid(p_xy, R):
        X = resting_pose(surface, p_xy, R)
        return obstacles.is_free_Rp(X.rotation().matrix(), X.translation(), p_xy)

    R_s, R_g = X_start.rotation().matrix(), X_goal.rotation().matrix()
    bounds = _xy_bounds(obstacles, start.x, goal.x, 2.0 * surface.bounding_radius)
    if progress:
        progress(0, 1, "sampling a collision-free configuration path")
    remaining = budget.time_limit - (time.perf_counter() - t0)
    sampling_time = max(MIN_SAMPLING_TIME, min(0.5 * remaining, MAX_SAMPLING_TIME))
    try:
        waypoints = plan_configuration_path(
            is_valid, (start.x, R_s), (goal.x, R_g), bounds,
            time_limit=sampling_time, seed=budget.seed,
            resolution=0.005, max_waypoint_step=waypoint_step,
        )
    except NoConfigurationPath as exc:
        raise PlanningError(_no_path_message(exc, sampling_time, budget.time_limit)) from exc
    return start, goal, X_start, X_goal, waypoints


def plan_rolling(
    surface: Surface,
    X_PO_start,
    X_PO_goal,
    obstacles: Obstacles,
    *,
    position_tolerance: float,
    angle_tolerance: float,
    settings: PlannerSpec | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    state_constraints: Callable | None = None,
    free_goal_yaw: bool = False,
) -> RollingPlan:
    """Plan a rolling motion of ``surface`` from ``X_PO_start`` to ``X_PO_goal`` among
    ``obstacles``: the final contact point within ``position_tolerance`` metres of the goal's
    and the orientation within ``angle_tolerance`` radians (geodesic angle on SO(3)).

    ``settings`` is the budget: a scenario's ``planner`` (a
    :class:`~drake_dxgrip.planners.scenario.PlannerSpec`, the tuning at the
    :class:`PlannerSettings` defaults) or a :class:`PlannerSettings` (budget and tuning);
    default ``PlannerSettings()``.  With ``settings.method == "direct"`` the problem goes to
    :func:`drake_dxgrip.planners.direct.plan_direct` instead (short pieces solved directly;
    no a-priori bound), and with ``"transcription"`` (spheres in a workspace disk) to
    :func:`drake_dxgrip.planners.transcription.plan_transcription` (the whole plan as one
    nonlinear program).  ``progress(done, total, message)`` is called as pieces are planned.

    ``state_constraints`` (method ``direct``; ``transcription`` takes
    :class:`~drake_dxgrip.planners.transcription.ContactDisks` only) adds constraints on every
    sampled state,
    ``state_constraints(R_PO (n, 3, 3), p_PO (n, 3), p_xy (n, 2)) -> (names, values (n, k))``,
    feasible where every value is >= 0.  Give the values in metres (they are scaled like
    the obstacles' signed distances).  The planner enforces them on every integration step
    of the solve, and the returned plan is checked against them at every sample, with the
    start and the goal.  For example the upper pad's reach of the execution issue.

    ``free_goal_yaw`` (methods ``direct`` and ``transcription``): any turn of the goal about
    the plane's normal will do (the angle tolerance is then on the angle between the normal's
    directions in O, the tilt); ``X_PO_goal``'s own turn only seeds the search.  For a plane
    that can turn about its normal itself, as the gripper's lower pad.

    Raises :class:`PlanningError` naming the cause and the numbers: start or goal in
    collision or violating a state constraint, an object that fits the corridor in no
    orientation, no collision-free path, a tolerance beyond the move budget, or the time
    limit.
    """
    budget = PlannerSettings() if settings is None else settings
    tuning = budget if isinstance(budget, PlannerSettings) else PlannerSettings()
    t0 = time.perf_counter()
    if budget.method == "transcription":
        from drake_dxgrip.planners.transcription import plan_transcription

        return plan_transcription(surface, X_PO_start, X_PO_goal, obstacles,
                                  position_tolerance=position_tolerance,
                                  angle_tolerance=angle_tolerance, settings=budget,
                                  progress=progress, state_constraints=state_constraints,
                                  free_goal_yaw=free_goal_yaw)
    if budget.method == "direct":
        from drake_dxgrip.planners.direct import plan_direct

        return plan_direct(surface, X_PO_start, X_PO_goal, obstacles,
                           position_tolerance=position_tolerance,
                           angle_tolerance=angle_tolerance, settings=budget, progress=progress,
                           state_constraints=state_constraints,
                           free_goal_yaw=free_goal_yaw)
    if free_goal_yaw:
        raise PlanningError("free_goal_yaw needs planner.method 'direct' or 'transcription'; "
                            f"the method is {budget.method!r}")
    if budget.effective_objective == "shortest":
        raise PlanningError("objective 'shortest' needs planner.method 'direct' (only it has a "
                            f"shortening stage); the method is {budget.method!r}")
    if state_constraints is not None:
        raise PlanningError("state_constraints need planner.method 'direct' (the local-local "
                            f"planner's loops cannot take them); the method is {budget.method!r}")
    start, goal, X_start, X_goal, waypoints = _endpoints_and_waypoints(
        surface, X_PO_start, X_PO_goal, obstacles, position_tolerance, angle_tolerance,
        budget, (tuning.waypoint_step_m, tuning.waypoint_step_rad), t0, progress)
    rho0 = tuning.loop_size_m or 0.5 * surface.inner_radius
    state, pieces, paths, bound = start, [], [start.x[None]], 0
    total = len(waypoints) - 1
    for j in range(1, total + 1):
        last = j == total
        target = goal if last else state_from_pose(
            surface, resting_pose(surface, *waypoints[j]), resting_tolerance=1e-6)
        tol_p = position_tolerance if last else max(position_tolerance,
                                                    tuning.waypoint_position_tolerance_m)
        tol_a = angle_tolerance if last else max(angle_tolerance,
                                                 tuning.waypoint_angle_tolerance_rad)
        rho, piece, blocked = rho0, None, None
        for _ in range(tuning.max_shrink + 1):
            if time.perf_counter() - t0 > budget.time_limit:
                raise PlanningError(
                    f"planning exceeded its time limit of {budget.time_limit:g} s at "
                    f"waypoint {j} of {total}"
                )
            try:
                piece = plan_local(surface, state, target, position_tolerance=tol_p,
                                   angle_tolerance=tol_a, rho_max=rho,
                                   max_moves=budget.max_moves - bound)
                blocked = _piece_collision(surface, obstacles, piece, state, tuning.rtol)
            except (GeometryError, RollingError) as exc:
                blocked = str(exc)
            if blocked is None:
                break
            rho *= 0.5
        else:
            raise PlanningError(
                f"no collision-free rolling motion to waypoint {j} of {total} (contact "
                f"{np.round(target.x, 4).tolist()} m) with loops from {rho0 * 1e3:.3g} mm down "
                f"to {2 * rho * 1e3:.3g} mm: {blocked}"
            )
        bound += piece.move_bound
        if bound > budget.max_moves:
            raise PlanningError(
                f"the plan needs up to {bound} elementary moves by waypoint {j} of {total}, "
                f"over the budget of {budget.max_moves}"
            )
        state = piece.predicted
        pieces.append(piece)
        paths.append(piece.plane_path[1:])
        if progress:
            progress(j, total, f"piece {j}/{total}: {len(piece.moves)} moves, loops "
                               f"{rho * 1e3:.3g} mm")
    X_final = pose_from_state(surface, state)
    pos_err, ang_err = _pose_error(surface, X_final, X_goal)
    if pos_err > position_tolerance or ang_err > angle_tolerance:
        raise PlanningError(
            f"the plan ends {pos_err * 1e3:.3g} mm and {np.rad2deg(ang_err):.3g} deg from the "
            f"goal, outside the tolerance ({position_tolerance * 1e3:.3g} mm, "
            f"{np.rad2deg(angle_tolerance):.3g} deg)"
        )
    return RollingPlan(
        surface=surface,
        start_pose=X_start,
        goal_pose=X_goal,
        plane_path=np.vstack(paths),
        predicted_final_pose=X_final,
        planning_time_s=time.perf_counter() - t0,
        move_bound=bound,
        waypoints=waypoints,
        position_error_m=pos_err,
        angle_error_rad=ang_err,
        pieces=pieces,
    )


def _piece_collision(surface, obstacles: Obstacles, piece, start, rtol) -> str | None:
    """None if the rolled piece stays in free space, else a description of the first hit.

    Rolling commutes with rotations about the plane normal and translations of the plane: a
    loop executed from ``(b, x, psi + a)`` passes through the poses of its execution from
    ``(b, x0, psi)`` rotated by ``a`` about the vertical through the contact and moved by
    ``x - x0``.  So each distinct loop is rolled once and its sampled poses are moved to every
    execution; the step-1 geodesic is rolled as it is.
    """
    checks = []  # (R (m, 3, 3), p (m, 3), contact xy (m, 2), s (m,))
    if piece.moves and piece.moves[0].step == 1:
        seg = roll_from_state(surface, start, [piece.moves[0].start, piece.moves[0].end],
                              rtol=rtol, atol=rtol * 1e-2)
        R, p = poses_from_states(surface, seg.chart, seg.u, seg.x, seg.psi)
        checks.append((R, p, seg.x, "the step-1 geodesic"))
    rolled = {}
    base = piece.after_geodesic
    for loop, x_e, psi_e in piece.executions:
        key = id(loop)
        if key not in rolled:
            first = RollingState(base.chart, base.u, x_e, psi_e)
            path = x_e + np.cumsum(np.vstack([[0.0, 0.0], loop.segments]), axis=0) @ \
                plane_map(psi_e).T
            r = roll_from_state(surface, first, path, rtol=rtol, atol=rtol * 1e-2)
            R, p = poses_from_states(surface, r.chart, r.u, r.x, r.psi)
            rolled[key] = (R, p, r.x, x_e, psi_e)
        R0, p0, xy0, x0, psi0 = rolled[key]
        a = psi_e - psi0
        Rz = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0, 0, 1]])
        c0, c_e = np.append(x0, 0.0), np.append(x_e, 0.0)
        checks.append((Rz @ R0, (p0 - c0) @ Rz.T + c_e, (xy0 - x0) @ Rz[:2, :2].T + x_e,
                       f"a loop of step {'2' if loop.moves == 4 else '3'}"))
    for R, p, xy, what in checks:
        for i in range(len(R)):
            if not obstacles.is_free_Rp(R[i], p[i], xy[i]):
                X = RigidTransform(RotationMatrix(R[i]), p[i])
                return obstacles.describe_penetrations(
                    f"{what} (contact {np.round(xy[i], 3).tolist()} m)",
                    obstacles.penetrations(X, xy[i]))
    return None
