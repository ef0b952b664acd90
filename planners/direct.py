"""Direct rolling plans (``planner.method: direct``): short pieces solved for directly.

1. The collision-free configuration path (RRTConnect, as for the local-local planner:
   :func:`planners.rolling_planner._endpoints_and_waypoints`), cut into waypoints at most
   ``inner radius`` metres and ``PIECE_STEP_RAD`` apart.  Each waypoint is a resting pose.
2. Every piece, from one waypoint's rolling state to the next, is a plane path solved for by
   least squares under the rolling constraint (:mod:`planners.optimization`): all pieces at
   once, since given the waypoints they are independent.  A piece's initial guess is three
   loops (figure-eights along the piece when it translates, circles about its contact when it
   only turns) sized by the room: ``LOOP_FRACTION_WORKSPACE`` of the workspace radius, or
   ``LOOP_FRACTION_INNER`` of the object's inner radius.  Loops are what turn and translate a
   rolling object where a straight roll cannot (MATH.md section 4); the solver sizes and places
   them.  Pieces not solved are tried again from jittered guesses (seeded), up to ``ROUNDS``.
3. With the objective ``shortest`` (the default for this method; ``PlannerSpec.objective``),
   the shortening stage (:func:`planners.optimization.shorten_pieces`) runs for up to
   ``optimisation_time_limit`` seconds.  The solved pieces are joined into one piece from the
   start to the goal, so the waypoints' states become free chunk states, and the length is
   decreased by trust-region steps.  Each step is a convex QP: the length's second-order
   model under the linearised defects and constraints.  A Newton projection then restores
   exact feasibility, and a step is kept only if the path is feasible and shorter.  A stalled
   stage is refitted with fewer control points per piece, which is how loops are removed.
   ``RollingPlan.length_history`` records the length against planning time.
   With ``free_goal_yaw`` the goal's turn about the plane's normal is free (a plane that
   turns about its normal itself, as the gripper's lower pad): the configuration path heads
   for the goal turned to the nearest the start, and the goal's defect in psi is dropped, so
   the plan need only reach the goal's contact on the plane and on the object.
4. The plane path is rolled from the start pose with the adaptive integrator of
   :mod:`drake_dxgrip.rolling`.  Every sampled pose is checked against every obstacle and
   the final pose against the goal and its tolerances.  A plan that fails either is never
   returned.  If the shortened plan fails its check, the plan from before shortening is
   checked and returned with a warning that says why.

Measured (``benchmarks/bench_planner.py``, one run, this machine):

- the paper's corridor: 13.6 m of rolling in 8 s, shortened to 11.2 m in 30 s (the
  local-local planner: 126 m in 2 s);
- ``pad_reorient`` (a 90 degree turn inside an 18 mm disk, where the local-local planner
  fails): 1.27 m in 5 s, shortened to 0.80 m in 24 s;
- a 5 cm sphere rolled straight 0.1 m: 0.60 m, shortened to 0.103 m (the straight roll,
  0.1 m, is the shortest).

The shortening is local.  It shrinks, moves and merges the loops of the first plan but does
not change their number much: the corridor's 30 loops stay.  The shortened plans press
against the constraint that binds them: the corridor's ceiling (which caps the tilt at 42
degrees) for 41 % of the rolling, the pad's edge for 43 %.  With more room they are much
shorter: 9.4 m under a 26 cm ceiling, 0.47 m in a 27 mm disk (``bench_planner.py --room``).
What the ceiling allows at best is bounded by :mod:`planners.length_bound`: no corridor plan
within 1 % of the goal rolls less than 9.78 m (0.1 %: 10.01 m), so the corridor's 11.2 m is
within 15 % of it; with more room the plans are further from their bound (26 cm: 9.4 m
against 7.0 m).
"""

from __future__ import annotations

import time
import warnings

import numpy as np

__all__ = ["plan_direct"]
from drake_dxgrip.planners.optimization import (
    PathShape,
    _choose_charts,
    _PieceSet,
    rolled_length,
    shorten_pieces,
    solve_pieces,
)
from drake_dxgrip.planners.sampling import nearest_turn_about_z, rotation_angle
from pydrake.math import RigidTransform, RotationMatrix

from drake_dxgrip.errors import GeometryError, PlanningError, RollingError
from drake_dxgrip.rolling import (
    poses_from_states,
    resting_pose,
    roll_from_state,
    state_from_pose,
)

#: Largest orientation change of a piece, radians.
PIECE_STEP_RAD = 0.2
#: Loops per piece in the initial guess.
LOOPS = 3
#: Loop radius: this fraction of the workspace disk's radius, or of the object's inner radius.
LOOP_FRACTION_WORKSPACE = 0.6
LOOP_FRACTION_INNER = 0.4
#: Clearance (in units of the inner radius) the solver keeps from every obstacle.
MARGIN = 1e-3
#: Rounds of jittered guesses for the pieces not solved.
ROUNDS = 4
#: Solver evaluations per round (80 were too few for some goals: see bench_planner --pad-goals).
MAX_EVALUATIONS = 200


def _guess(surface, start, goal, shape, rho, rng, jitter):
    """Control points (K, 2) and chunk states for one piece (see the module docstring)."""
    K = shape.control_points
    t = np.linspace(0.0, 1.0, K)
    p0, p1 = start.x, goal.x
    d = p1 - p0
    length = float(np.linalg.norm(d))
    if length > rho:  # figure-eights along the piece
        e = d / length
        n = np.array([-e[1], e[0]])
        phase = 2.0 * np.pi * LOOPS * t
        side = np.where(np.floor(LOOPS * t) % 2 == 0, 1.0, -1.0)
        C = (p0 + np.outer(t, d) + np.outer(rho * np.sin(phase), e)
             + np.outer(rho * side * (1.0 - np.cos(phase)), n))
    else:  # circles about the contact
        angle = 2.0 * np.pi * LOOPS * t + rng.uniform(0.0, 2.0 * np.pi)
        C = p0 + np.outer(t, d) + rho * np.column_stack([np.cos(angle), np.sin(angle)])
    C = C + rng.normal(size=C.shape) * jitter
    C[0], C[-1] = p0, p1
    rolled = roll_from_state(surface, start, shape.sampling_matrix() @ C, rtol=1e-6,
                             atol=1e-8, check_resting=False)
    states = [rolled.states[g * shape.segments] for g in range(1, shape.chunks)]
    return C, _choose_charts(surface, states)


def _joined(surface, obstacles, shape, states, solved, state_constraints=None,
            free_goal_yaw=False):
    """The solved pieces as one piece (:meth:`PathShape.joined`) from the start to the goal:
    the waypoints' states become chunk states, free to move.  Returns ``(pieces, z)``."""
    n = len(solved)
    C = np.vstack([solved[0][1]] + [solved[i][1][1:] for i in range(1, n)])
    S, charts = [], []
    for i in range(n):
        if i:
            S.append(np.r_[states[i].u, states[i].psi])
        S.extend(solved[i][2])
        charts.extend(solved[i][3])
    pieces = _PieceSet(surface, obstacles, shape.joined(n), [states[0]], [states[-1]],
                       [charts], margin=MARGIN * surface.inner_radius,
                       scale=surface.inner_radius, state_constraints=state_constraints,
                       free_goal_psi=[free_goal_yaw])
    return pieces, pieces.pack([C], [S])


def _check_rolled(surface, obstacles, start, path, X_goal, position_tolerance,
                  angle_tolerance, state_constraints=None, free_yaw=False,
                  what="the direct plan"):
    """Step 3 of the module docstring: roll ``path`` from ``start`` (adaptive, 1e-10) and
    check every sample and the end (:func:`~planners.rolling_planner._pose_error`); returns
    ``(X_final, position error m, angle error rad)`` or raises PlanningError."""
    from drake_dxgrip.planners.rolling_planner import _pose_error

    rolled = roll_from_state(surface, start, path, rtol=1e-10, atol=1e-12)
    R, p = poses_from_states(surface, rolled.chart, rolled.u, rolled.x, rolled.psi)
    for i in range(len(R)):
        if not obstacles.is_free_Rp(R[i], p[i], rolled.x[i]):
            X = RigidTransform(RotationMatrix(R[i]), p[i])
            raise PlanningError(
                f"{what}, rolled from the start, leaves free space: " +
                obstacles.describe_penetrations(
                    f"its pose at {rolled.s[i]:.4g} m of rolling (contact "
                    f"{np.round(rolled.x[i], 4).tolist()} m)",
                    obstacles.penetrations(X, rolled.x[i])))
    if state_constraints is not None:
        why = violated_state_constraints(state_constraints, R, p, rolled.x,
                                         f"{what}, rolled from the start,")
        if why:
            raise PlanningError(why)
    X_final = rolled.X_PO
    pos_err, ang_err = _pose_error(surface, X_final, X_goal, free_yaw)
    if pos_err > position_tolerance or ang_err > angle_tolerance:
        raise PlanningError(
            f"{what}, rolled from the start, ends {pos_err * 1e3:.3g} mm and "
            f"{np.rad2deg(ang_err):.3g} deg{' of tilt' if free_yaw else ''} from the goal, "
            "outside the tolerance "
            f"({position_tolerance * 1e3:.3g} mm, {np.rad2deg(angle_tolerance):.3g} deg)")
    return X_final, pos_err, ang_err


def violated_state_constraints(state_constraints, R, p, xy, what):
    """PlanningError text for the samples where ``state_constraints`` (see
    :func:`~planners.rolling_planner.plan_rolling`) is violated, or None."""
    names, values = state_constraints(np.asarray(R), np.asarray(p), np.asarray(xy))
    values = np.asarray(values, dtype=float).reshape(len(R), -1)
    if values.size == 0 or values.min() >= 0.0:
        return None
    i, k = np.unravel_index(int(np.argmin(values)), values.shape)
    return (f"{what} violates the state constraint '{names[k]}' by {-values[i, k]:.4g} at its "
            f"sample {i} of {len(R)} (contact {np.round(np.asarray(xy)[i], 4).tolist()} m)")


def plan_direct(surface, X_PO_start, X_PO_goal, obstacles, *, position_tolerance: float,
                angle_tolerance: float, settings, progress=None, state_constraints=None,
                free_goal_yaw=False):
    """A :class:`~planners.rolling_planner.RollingPlan` made as the module docstring says
    (``method`` ``"direct"``).  With ``free_goal_yaw`` the goal's turn about the plane's
    normal is free: the configuration path heads for the goal turned to the nearest the start
    about that normal (which keeps its contact point), and the goal's last defect in psi is
    dropped.  ``settings`` is the scenario's ``planner`` (its
    ``time_limit`` and ``seed`` are used).  Raises :class:`PlanningError` naming the cause:
    the checks of :func:`~planners.rolling_planner.plan_rolling` (tolerances, start and goal,
    no collision-free path), pieces not solved in the time limit or the rounds (with their
    waypoints), or a rolled plan that fails its check."""
    from drake_dxgrip.planners.rolling_planner import RollingPlan, _endpoints_and_waypoints

    t0 = time.perf_counter()
    deadline = t0 + settings.time_limit
    if free_goal_yaw:  # the goal turned about the plane's normal to the nearest the start
        R_goal = X_PO_goal.rotation().matrix()
        theta = nearest_turn_about_z(X_PO_start.rotation().matrix(), R_goal)
        X_PO_goal = RigidTransform(RotationMatrix.MakeZRotation(theta) @
                                   RotationMatrix(R_goal), X_PO_goal.translation())
    start, goal, X_start, X_goal, waypoints = _endpoints_and_waypoints(
        surface, X_PO_start, X_PO_goal, obstacles, position_tolerance, angle_tolerance,
        settings, (surface.inner_radius, PIECE_STEP_RAD), t0, progress)
    if state_constraints is not None:
        for name, X, state in (("the start pose", X_start, start),
                               ("the goal pose", X_goal, goal)):
            why = violated_state_constraints(
                state_constraints, X.rotation().matrix()[None], X.translation()[None],
                state.x[None], name)
            if why:
                raise PlanningError(why)
    states = [start] + [state_from_pose(surface, resting_pose(surface, p, R),
                                        resting_tolerance=1e-6)
                        for p, R in waypoints[1:-1]] + [goal]
    states = [start] + _choose_charts(surface, states[1:])
    n_pieces = len(states) - 1
    ws = obstacles.workspace
    rho = (LOOP_FRACTION_WORKSPACE * ws.radius if ws is not None and np.isfinite(ws.radius)
           else LOOP_FRACTION_INNER * surface.inner_radius)
    K = 4 * LOOPS + 4
    shape = PathShape(control_points=K, chunks=K // 2, segments=3)
    rng = np.random.default_rng(settings.seed)
    solved, todo, blocking = {}, list(range(n_pieces)), {}
    for rnd in range(ROUNDS):
        if time.perf_counter() > deadline:
            break
        if progress:
            progress(n_pieces - len(todo), n_pieces,
                     f"round {rnd + 1}: solving {len(todo)} of {n_pieces} pieces")
        try:
            guesses = [_guess(surface, states[i], states[i + 1], shape, rho, rng,
                              0.01 * rho * rnd) for i in todo]
        except (GeometryError, RollingError) as exc:
            raise PlanningError(f"an initial guess could not be rolled: {exc}") from exc
        charts = [[states[i].chart] + [s.chart for s in st] for i, (_, st) in zip(todo, guesses)]
        pieces = _PieceSet(surface, obstacles, shape, [states[i] for i in todo],
                           [states[i + 1] for i in todo], charts,
                           margin=MARGIN * surface.inner_radius, scale=surface.inner_radius,
                           state_constraints=state_constraints,
                           free_goal_psi=[free_goal_yaw and i == n_pieces - 1 for i in todo])
        z0 = pieces.pack([C for C, _ in guesses],
                         [[np.r_[s.u, s.psi] for s in st] for _, st in guesses])
        try:
            z, ok = solve_pieces(pieces, z0, max_evaluations=MAX_EVALUATIONS,
                                 deadline=deadline)
        except GeometryError as exc:
            raise PlanningError(f"rolling a piece failed: {exc}") from exc
        for i, V, (C, S), ch, good in zip(todo, pieces.vertices(z), pieces.unpack(z),
                                          pieces.charts, ok):
            if good:
                solved[i] = (V, C, S, ch)
        blocking = {i: pieces.blocking(z, j) for j, (i, good) in enumerate(zip(todo, ok))
                    if not good}
        todo = [i for i, good in zip(todo, ok) if not good]
        if not todo:
            break
    if todo:
        why = ("the time limit of "
               f"{settings.time_limit:g} s" if time.perf_counter() > deadline else
               f"{ROUNDS} round{'s' if ROUNDS != 1 else ''} of guesses")
        first = todo[0]
        raise PlanningError(
            f"the direct planner solved {n_pieces - len(todo)} of {n_pieces} pieces in {why}; "
            f"not solved: pieces {todo[:10]} (the first from contact "
            f"{np.round(states[first].x, 4).tolist()} m to "
            f"{np.round(states[first + 1].x, 4).tolist()} m, turning "
            f"{np.rad2deg(rotation_angle(waypoints[first][1], waypoints[first + 1][1])):.3g} "
            f"deg; blocking it after the last round: "
            f"{blocking.get(first, 'not tried, no time left')})")
    path = np.vstack([start.x[None]] + [solved[i][0][1:] for i in range(n_pieces)])
    history = [(time.perf_counter() - t0, rolled_length(path))]
    initial = None
    if settings.effective_objective == "shortest" and settings.optimisation_time_limit > 0:
        pieces, z = _joined(surface, obstacles, shape, states, solved, state_constraints,
                            free_goal_yaw)

        def on_step(length):
            history.append((time.perf_counter() - t0, length))
            if progress:
                progress(n_pieces, n_pieces, f"shortening: {length:.4g} m")

        pieces, z = shorten_pieces(
            pieces, z, on_step=on_step, max_steps=settings.optimisation_steps,
            deadline=time.perf_counter() + settings.optimisation_time_limit)
        shortened = pieces.vertices(z)[0]
        try:
            checked = _check_rolled(surface, obstacles, start, shortened, X_goal,
                                    position_tolerance, angle_tolerance, state_constraints,
                                    free_goal_yaw)
            if len(history) > 1:  # a step was kept: the plan changed
                path, initial = shortened, path
        except PlanningError as exc:
            warnings.warn(f"the shortened plan ({rolled_length(shortened):.4g} m) failed its "
                          f"check, {exc}; returning the plan before shortening "
                          f"({rolled_length(path):.4g} m)", stacklevel=3)
            history.append((time.perf_counter() - t0, rolled_length(path)))
            checked = None
    else:
        checked = None
    if progress:
        progress(n_pieces, n_pieces, f"{n_pieces} pieces, {rolled_length(path):.3g} m: "
                                     "rolling the plan to check it")
    if checked is None:
        checked = _check_rolled(surface, obstacles, start, path, X_goal, position_tolerance,
                                angle_tolerance, state_constraints, free_goal_yaw)
    X_final, pos_err, ang_err = checked
    return RollingPlan(
        surface=surface, start_pose=X_start, goal_pose=X_goal, plane_path=path,
        predicted_final_pose=X_final, planning_time_s=time.perf_counter() - t0,
        move_bound=len(path) - 1, waypoints=waypoints, position_error_m=pos_err,
        angle_error_rad=ang_err, method="direct", length_history=history,
        initial_plane_path=initial,
    )

