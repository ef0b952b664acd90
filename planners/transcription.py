"""Transcribed rolling plans for a sphere (``planner.method: transcription``).

A sphere of radius ``r`` rolled without slip or spin by a straight step ``v`` of its contact on
the plane turns by the angle ``|v| / r`` about the horizontal axis ``z x v / |v|`` (MATH.md
section 2): its centre moves with the contact, and nothing else about the motion depends on
where it is.  So a plan of ``N`` straight steps is fixed by the steps alone, and the whole
problem can be written down at once and handed to a nonlinear program (a direct
transcription; ``benchmarks/bench_shortest_sphere.py`` measures the shortest plans with one
of Cayley steps):

- variables: the contact ``p_i`` at every node (in millimetres, so that everything is of order
  one), the steps ``v_i = p_{i+1} - p_i`` and the orientation as a unit quaternion ``q_i``;
- dynamics: ``q_{i+1} = exp(|v_i| / (2 r) (z x v_i) / |v_i|) q_i``, the exact rotation of the
  straight roll, written as two polynomials in ``|v_i|^2`` (the Taylor series of ``cos a`` and
  ``sin a / a`` in ``a^2``, ``a = |v_i| / 2r``, to ``a^14``; each component of a step is
  bounded by ``r``, where the first term left out is below 1e-15), so the plan rolls exactly
  as the program says and no step needs a square root at ``v = 0``;
- constraints: the start's contact and orientation, the goal's contact, and its orientation
  ``q_N = +-q_goal`` (the vector part of ``q_N q_goal^-1`` zero); with ``free_goal_yaw`` only
  its x and y components, so any turn about the plane's normal will do; the contact inside the
  workspace disk at every node, ``MARGIN_FRACTION`` of the radius in from its edge;
- cost: ``N sum |v_i|^2``, whose minimum over a path of a given length has equal steps, so it
  minimises the length and spreads the vertices evenly.

The program is not convex.  SNOPT (to ``OPTIMALITY_TOLERANCE``) solves it from up to
``TRANSCRIPTION_STARTS`` seeded starts, each one to four loops of random size and direction
about the start's contact with a bend towards the goal's, within the planner's
``time_limit``, and from as many again with twice the steps if none ended feasible (a
tight feasible set needs longer plans).  The shortest
feasible result (every constraint met to ``FEASIBILITY_TOLERANCE``) is rolled by the
project's integrator (:mod:`drake_dxgrip.rolling`) and checked against the workspace, the
state constraints and the goal's tolerances like every other plan
(:func:`planners.direct._check_rolled`).

Why for a sphere only: its rolling has this closed form, and its plans are what the gripper's
motion time is made of.  The direct planner's plans of ``execute_sphere`` are polylines of
264 vertices, where the timed motion comes to rest; a transcription's 60 even steps (chords
across the disk and arcs along its rim) are timed in about two thirds of the time
(``bench_execute.py --spheres``; the execution's README section has the figures).

Obstacles other than the workspace disk are refused, and so are ``state_constraints`` other
than :class:`ContactDisks`: disks the contact must stay in or out of, which for a sphere is
what the gripper's reach comes to without turns (:func:`drake_dxgrip.pad_mapping.
turn_free_constraints`).
"""

from __future__ import annotations

import math
import time

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.math import RotationMatrix

from drake_dxgrip.errors import PlanningError, RollingError
from drake_dxgrip.geometry.rotations import quaternion_product
from drake_dxgrip.rolling import pose_from_state, state_from_pose

__all__ = ["ContactDisks", "plan_transcription", "TRANSCRIPTION_STARTS"]

#: Seeded starts tried at most (the shortest feasible result is kept).
TRANSCRIPTION_STARTS = 4
#: A start's result is feasible when every constraint holds to this (millimetres or unit
#: quaternion components).
FEASIBILITY_TOLERANCE = 1e-6
#: The disk constraint's margin from the workspace's edge, as a fraction of its radius.
MARGIN_FRACTION = 0.01
#: ContactDisks are kept this far inside their feasible side in the program (millimetres), so
#: that the rolled check, which samples between the nodes, finds them met.
DISK_MARGIN_MM = 1e-3
#: SNOPT's major optimality tolerance.  Feasibility is not loosened (SNOPT's default, then
#: FEASIBILITY_TOLERANCE checked); at 1e-4 the 120 deg tilt of execute_sphere's sphere came
#: out 0.5919923 m long in 10 s, against 0.5919917 m in 17 s at 1e-5 and 27 s at SNOPT's
#: default, and a 60 deg tilt 0.28489 m against 0.28491 m.
OPTIMALITY_TOLERANCE = 1e-4
#: SNOPT's major iterations per start.
MAJOR_ITERATIONS = 3000
#: Terms of the series of cos a and sin a / a in a^2 (the first left out: a^16 / 16!).
_SERIES_TERMS = 8


def _quaternion(R) -> np.ndarray:
    q = RotationMatrix(np.asarray(R, float)).ToQuaternion()
    return np.array([q.w(), q.x(), q.y(), q.z()])


def _conjugate(q):
    return np.array([q[0], -q[1], -q[2], -q[3]])


def _initial_guess(rng, nodes, start_mm, goal_mm, center_mm, rho_mm, radius_mm):
    # One to four loops of random size and direction from the start's contact, a random bend,
    # and the straight way to the goal's contact, scaled into the disk about its centre.
    t = np.linspace(0.0, 1.0, nodes + 1)
    angle = 2.0 * np.pi * rng.integers(1, 5) * t
    room = min(rho_mm, 1.5 * radius_mm)
    size = rng.uniform(0.2, 0.5) * room
    p = size * np.stack([np.cos(angle) - 1.0, np.sin(angle)], axis=1) * rng.choice([-1, 1])
    p += np.outer(np.sin(np.pi * t), rng.normal(0.0, 0.25 * room, 2))
    p += start_mm + np.outer(t, goal_mm - start_mm)
    offset = p - center_mm
    far = np.linalg.norm(offset, axis=1).max()
    if far > 0.9 * rho_mm:  # shrink about the disk's centre, keeping the ends inside
        p = center_mm + offset * (0.9 * rho_mm / far)
        p += np.outer(1.0 - t, start_mm - p[0]) + np.outer(t, goal_mm - p[-1])
    return p


class ContactDisks:
    """State constraints that are disks of the contact point on the plane: each ``(name,
    centre (2,), radius, inside)`` requires ``|p_xy - centre| <= radius`` (``inside``) or
    ``>= radius``, metres.  Callable as the ``state_constraints`` of
    :func:`~planners.rolling_planner.plan_rolling` (values ``>= 0`` where they hold), so
    every method checks them; the transcription also puts them in its program (it takes no
    other state constraints)."""

    def __init__(self, disks):
        self.disks = [(str(name), np.asarray(centre, float).reshape(2), float(radius),
                       bool(inside)) for name, centre, radius, inside in disks]

    def __call__(self, R_PO, p_PO, p_xy):
        xy = np.asarray(p_xy, float).reshape(-1, 2)
        values = []
        for _, centre, radius, inside in self.disks:
            distance = np.hypot(*(xy - centre).T)
            values.append(radius - distance if inside else distance - radius)
        return [d[0] for d in self.disks], np.column_stack(values).reshape(len(xy), -1)

    def __repr__(self) -> str:
        return "ContactDisks(" + ", ".join(
            f"{name}: {'inside' if inside else 'outside'} {radius * 1e3:.3g} mm of "
            f"{np.round(centre, 4).tolist()}" for name, centre, radius, inside in self.disks) + ")"


def _series(radius):
    # Coefficients (highest first, for Horner's rule) of cos a and sin a / (2 r a) = sin a / |v|
    # as polynomials in s = |v|^2 (a = |v| / 2r), with those of their derivatives in s.
    c = [(-1.0 / (4.0 * radius * radius)) ** k / math.factorial(2 * k)
         for k in range(_SERIES_TERMS)]
    h = [(-1.0 / (4.0 * radius * radius)) ** k / math.factorial(2 * k + 1) / (2.0 * radius)
         for k in range(_SERIES_TERMS)]
    dc = [k * c[k] for k in range(1, _SERIES_TERMS)]
    dh = [k * h[k] for k in range(1, _SERIES_TERMS)]
    return c[::-1], h[::-1], dc[::-1], dh[::-1]


def _horner(coefficients, s):
    out = 0.0
    for a in coefficients:
        out = out * s + a
    return out


def step_quaternion(v, radius):
    """The unit quaternion (w, x, y, z) of the straight roll of a sphere of ``radius`` by the
    contact step ``v`` (2,) on the plane (same units): the turn ``|v| / r`` about ``z x v``."""
    c, h, _, _ = _series(radius)
    sigma = float(v[0]) ** 2 + float(v[1]) ** 2
    half = _horner(h, sigma)  # sin(a) / |v|
    return np.array([_horner(c, sigma), -v[1] * half, v[0] * half, 0.0])


def _right(b):
    # The matrix of . (x) b.
    w, x, y, z = b
    return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


class _StepDefect:
    """``q_{i+1} - step(v_i) q_i`` and its Jacobian in closed form, for one step: the
    constraint's variables are ``(q_i, q_{i+1}, v_i)``.  Called with floats or AutoDiffXd."""

    def __init__(self, radius):
        self.c, self.h, self.dc, self.dh = _series(radius)

    def value_and_jacobian(self, z):
        # Plain floats where numpy's per-call overhead would dominate: SNOPT calls this some
        # 25 000 times per start.
        w0, x0, y0, z0 = (float(t) for t in z[:4])
        vx, vy = float(z[8]), float(z[9])
        sigma = vx * vx + vy * vy
        C, H = _horner(self.c, sigma), _horner(self.h, sigma)
        dC, dH = 2.0 * _horner(self.dc, sigma), 2.0 * _horner(self.dh, sigma)
        sx, sy = -vy * H, vx * H  # the step quaternion (C, sx, sy, 0)
        value = np.array([
            z[4] - (C * w0 - sx * x0 - sy * y0),
            z[5] - (sx * w0 + C * x0 + sy * z0),
            z[6] - (sy * w0 + C * y0 - sx * z0),
            z[7] - (C * z0 - sy * x0 + sx * y0)], dtype=float)
        # d(step)/dv (rows w, x, y; z is 0), and d(step q0)/d(step) = R(q0) on those rows.
        D = ((vx * dC, vy * dC), (-vy * vx * dH, -H - vy * vy * dH),
             (H + vx * vx * dH, vx * vy * dH))
        Rq = ((w0, -x0, -y0), (x0, w0, z0), (y0, -z0, w0), (z0, y0, -x0))
        J = np.zeros((4, 10))
        J[:, :4] = -np.array([[C, -sx, -sy, 0.0], [sx, C, 0.0, sy], [sy, 0.0, C, -sx],
                              [0.0, -sy, sx, C]])
        J[0, 4] = J[1, 5] = J[2, 6] = J[3, 7] = 1.0
        for r in range(4):
            for col in range(2):
                J[r, 8 + col] = -(Rq[r][0] * D[0][col] + Rq[r][1] * D[1][col]
                                  + Rq[r][2] * D[2][col])
        return value, J

    def __call__(self, z):
        if z.dtype == object:
            x = ExtractValue(z).ravel()
            value, J = self.value_and_jacobian(x)
            return InitializeAutoDiff(value, J @ ExtractGradient(z))
        return self.value_and_jacobian(z)[0]


def _solve_one(radius_mm, q_start, q_goal, start_mm, goal_mm, center_mm, rho_mm, nodes,
               free_goal_yaw, seed, time_left, disks_mm=()):
    from pydrake.solvers import MathematicalProgram, SnoptSolver, SolverOptions

    prog = MathematicalProgram()
    p = prog.NewContinuousVariables(nodes + 1, 2, "p")
    q = prog.NewContinuousVariables(nodes + 1, 4, "q")
    v = prog.NewContinuousVariables(nodes, 2, "v")
    limit = (rho_mm * (1.0 - MARGIN_FRACTION)) ** 2
    defect = _StepDefect(radius_mm)
    # The goal: the vector part of q_N q_goal^-1 (linear in q_N) zero, or its x and y parts.
    rows = _right(_conjugate(q_goal))[[1, 2] if free_goal_yaw else [1, 2, 3]]
    prog.AddLinearEqualityConstraint(rows, np.zeros(len(rows)), q[nodes])
    # numpy flags "invalid value" on its object arrays of symbolic variables (no number is
    # computed here): the flag is noise while the program is built.
    with np.errstate(invalid="ignore"):
        prog.AddBoundingBoxConstraint(start_mm, start_mm, p[0])
        prog.AddBoundingBoxConstraint(goal_mm, goal_mm, p[nodes])
        prog.AddBoundingBoxConstraint(q_start, q_start, q[0])
        prog.AddBoundingBoxConstraint(-radius_mm, radius_mm, v.flatten())
        for i in range(nodes):
            prog.AddLinearEqualityConstraint(p[i + 1] - p[i] - v[i], np.zeros(2))
            prog.AddConstraint(defect, np.zeros(4), np.zeros(4),
                               np.concatenate([q[i], q[i + 1], v[i]]))
            d = p[i + 1] - center_mm
            prog.AddConstraint(d.dot(d) <= limit)
            for centre, radius, inside in disks_mm:  # DISK_MARGIN_MM inside the feasible set
                e = p[i + 1] - centre
                if inside:
                    prog.AddConstraint(e.dot(e) <= (radius - DISK_MARGIN_MM) ** 2)
                else:
                    prog.AddConstraint(e.dot(e) >= (radius + DISK_MARGIN_MM) ** 2)
            prog.AddQuadraticCost(nodes * v[i].dot(v[i]))
    rng = np.random.default_rng(seed)
    # The guess in the smallest disk the contact must stay in (the workspace or a disk of
    # ContactDisks), so that it starts near the feasible set.
    room_centre, room = min([(center_mm, rho_mm)] + [(c, r) for c, r, inside in disks_mm
                                                      if inside], key=lambda d: d[1])
    p0 = _initial_guess(rng, nodes, start_mm, goal_mm, room_centre, room, radius_mm)
    v0 = np.diff(p0, axis=0)
    q0 = [q_start]
    for vi in v0:
        q0.append(quaternion_product(step_quaternion(vi, radius_mm), q0[-1]))
    prog.SetInitialGuess(p, p0)
    prog.SetInitialGuess(v, v0)
    prog.SetInitialGuess(q, np.array(q0))
    options = SolverOptions()
    options.SetOption(SnoptSolver.id(), "Major iterations limit", MAJOR_ITERATIONS)
    options.SetOption(SnoptSolver.id(), "Major optimality tolerance", OPTIMALITY_TOLERANCE)
    options.SetOption(SnoptSolver.id(), "Time limit", max(1.0, time_left))
    result = SnoptSolver().Solve(prog, None, options)
    path, steps = result.GetSolution(p), result.GetSolution(v)
    # Feasibility checked on the path alone, rolled by the closed form (numbers, not the
    # solver's q).
    quat = np.array(q_start, float)
    for vi in np.diff(path, axis=0):
        quat = quaternion_product(step_quaternion(vi, radius_mm), quat)
    rel = quaternion_product(quat, _conjugate(q_goal))
    residuals = [np.abs(path[0] - start_mm).max(), np.abs(path[-1] - goal_mm).max(),
                 np.abs(np.diff(path, axis=0) - steps).max(),
                 np.abs(rel[1:3] if free_goal_yaw else rel[1:]).max(),
                 max(0.0, np.linalg.norm(path - center_mm, axis=1).max() - rho_mm)]
    for centre, radius, inside in disks_mm:
        distance = np.linalg.norm(path - centre, axis=1)
        residuals.append(max(0.0, (distance - radius).max() if inside
                             else (radius - distance).max()))
    return max(residuals) < FEASIBILITY_TOLERANCE, path, max(residuals)


def plan_transcription(surface, X_PO_start, X_PO_goal, obstacles, *, position_tolerance,
                       angle_tolerance, settings, progress=None, state_constraints=None,
                       free_goal_yaw=False):
    """A :class:`~planners.rolling_planner.RollingPlan` made as the module docstring says
    (``method`` ``"transcription"``).  ``settings`` is the scenario's ``planner`` (its
    ``time_limit`` and ``seed`` are used; a
    :class:`~planners.rolling_planner.PlannerSettings` also gives ``transcription_nodes``).

    Raises :class:`PlanningError`: a surface that is not a sphere, obstacles other than a
    workspace disk, ``state_constraints``, a start or goal contact outside the disk, or no
    start ending feasible in the time limit (with the smallest residual reached)."""
    from drake_dxgrip.planners.direct import _check_rolled
    from drake_dxgrip.planners.rolling_planner import PlannerSettings, RollingPlan

    from drake_dxgrip.geometry.surfaces import Sphere

    t0 = time.perf_counter()
    if not isinstance(surface, Sphere):
        raise PlanningError(f"planner.method 'transcription' plans spheres only (its rolling "
                            f"has a closed form); the object is {surface!r}: use 'direct'")
    if state_constraints is not None and not isinstance(state_constraints, ContactDisks):
        raise PlanningError("planner.method 'transcription' takes state_constraints only as "
                            "ContactDisks (disks of the contact point); use 'direct' for "
                            f"{state_constraints!r}")
    disks_mm = [] if state_constraints is None else [
        (centre * 1e3, radius * 1e3, inside)
        for _, centre, radius, inside in state_constraints.disks]
    if obstacles.corridor is not None or obstacles.boxes:
        raise PlanningError("planner.method 'transcription' takes a workspace disk only, no "
                            "corridor or boxes (use 'direct')")
    if not (position_tolerance > 0 and angle_tolerance > 0):
        raise PlanningError(f"tolerances must be positive: position {position_tolerance} m, "
                            f"angle {angle_tolerance} rad")
    try:
        start = state_from_pose(surface, X_PO_start)
        goal = state_from_pose(surface, X_PO_goal)
    except RollingError as exc:
        raise PlanningError(f"start or goal pose: {exc}") from exc
    ws = obstacles.workspace
    center = np.zeros(2) if ws is None else np.asarray(ws.center, float)
    rho = math.inf if ws is None else float(ws.radius)
    for what, x in (("start", start.x), ("goal", goal.x)):
        if np.linalg.norm(np.asarray(x) - center) > rho * (1.0 - MARGIN_FRACTION):
            raise PlanningError(
                f"the {what} contact {np.round(x, 4).tolist()} m is "
                f"{np.linalg.norm(np.asarray(x) - center) * 1e3:.3g} mm from the workspace's "
                f"centre, outside its disk of {rho * 1e3:.3g} mm less the margin "
                f"({MARGIN_FRACTION * rho * 1e3:.2g} mm)")
    if state_constraints is not None:
        from drake_dxgrip.planners.direct import violated_state_constraints

        for what, X, x in (("start", X_PO_start, start.x), ("goal", X_PO_goal, goal.x)):
            why = violated_state_constraints(state_constraints, [X.rotation().matrix()],
                                             [X.translation()], [x], f"the {what}")
            if why:
                raise PlanningError(why)
    nodes = (settings.transcription_nodes if isinstance(settings, PlannerSettings)
             else PlannerSettings().transcription_nodes)
    r_mm = surface.r * 1e3
    X_start, X_goal = pose_from_state(surface, start), pose_from_state(surface, goal)
    R_goal = X_goal.rotation().matrix()
    q_start, q_goal = _quaternion(X_start.rotation().matrix()), _quaternion(R_goal)
    rho_mm = rho * 1e3 if math.isfinite(rho) else 1e6
    best, residual, tried = None, math.inf, []
    deadline = t0 + settings.time_limit
    for n in (nodes, 2 * nodes):  # twice the steps when no start ends feasible with nodes
        tried.append(0)
        for k in range(TRANSCRIPTION_STARTS):
            left = deadline - time.perf_counter()
            if left <= 0.0:
                break
            if progress:
                progress(k, TRANSCRIPTION_STARTS, f"transcription: {n} steps, start {k + 1}")
            ok, path_mm, res = _solve_one(
                r_mm, q_start, q_goal, np.asarray(start.x) * 1e3, np.asarray(goal.x) * 1e3,
                center * 1e3, rho_mm, n, free_goal_yaw, settings.seed * 1000 + k, left,
                disks_mm)
            tried[-1] += 1
            residual = min(residual, res)
            if ok:
                length = np.linalg.norm(np.diff(path_mm, axis=0), axis=1).sum()
                if best is None or length < best[0]:
                    best = (length, path_mm * 1e-3)
                if settings.effective_objective == "feasible":
                    break
        if best is not None:
            break
    if best is None:
        raise PlanningError(
            "the transcription found no feasible plan from "
            + " and ".join(f"{t} of {TRANSCRIPTION_STARTS} starts with {n} steps"
                           for t, n in zip(tried, (nodes, 2 * nodes)))
            + f" in the time limit of {settings.time_limit:g} s (the smallest residual "
            f"{residual:.3g}, against {FEASIBILITY_TOLERANCE:g})")
    path = best[1]
    path[0], path[-1] = start.x, goal.x
    X_final, pos_err, ang_err = _check_rolled(surface, obstacles, start, path, X_goal,
                                              position_tolerance, angle_tolerance,
                                              state_constraints, free_yaw=free_goal_yaw,
                                              what="the transcribed plan")
    return RollingPlan(
        surface=surface, start_pose=X_start, goal_pose=X_goal, plane_path=path,
        predicted_final_pose=X_final, planning_time_s=time.perf_counter() - t0,
        move_bound=len(path) - 1, waypoints=[], position_error_m=pos_err,
        angle_error_rad=ang_err, method="transcription",
        length_history=[(time.perf_counter() - t0, float(best[0]) * 1e-3)])
