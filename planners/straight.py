"""The shortest tilt correction: one straight roll (``method`` ``"straight"``).

An object resting on a plane has five degrees of freedom in rolling: its contact point on the
plane (two), the plane's normal's direction in the object, its *tilt* (two), and its turn about
the normal (one).  A straight roll by a plane vector ``s`` moves the contact by ``s`` and, to
first order, the tilt by the shape operator applied to ``s`` (a sphere of radius ``r`` by
``|s| / r``, about the horizontal axis perpendicular to ``s``), without spin.  So two of the
five (the tilt) can be set by a roll as short as the tilt asks for, and the contact then ends
where that roll takes it.  Moving the contact as well, at the same tilt, takes a third-order
manoeuvre (roll out by ``a``, a loop of area ``A`` that turns the object by about ``A / r^2``
about the normal, roll back: the tilt moves by about ``a A / r^3``), whose length grows like
``(e r^2)^(1/3)`` for a contact error ``e``: the direct planner's corrections of 0.2-1 mm at
about 1 deg on the ``execute`` ellipsoid measured 2-3 cm.

A closed-loop correction on the gripper rarely needs more than the tilt: the turn about the
normal is free (the lower pad turns the object about the pad's centre at the end, see
:mod:`drake_dxgrip.execution`), and the contact may end anywhere within the loop's tolerance of
the goal.  :func:`plan_straight_tilt` finds that roll, by Newton's method on the two components
of ``s`` with the Jacobian by finite differences of exact rolls (any smooth convex surface, no
closed form needed), and checks it as the direct planner checks its plans (rolled again from
the start, every sample in free space, the tilt within tolerance).
"""

from __future__ import annotations

import time

import numpy as np
from drake_dxgrip.planners.direct import _check_rolled
from drake_dxgrip.planners.obstacles import Obstacles
from drake_dxgrip.planners.sampling import tilt_angle
from pydrake.math import RigidTransform, RotationMatrix

from drake_dxgrip.errors import PlanningError
from drake_dxgrip.rolling import resting_pose, roll_from_state, state_from_pose

__all__ = ["plan_straight_tilt"]

#: Newton iterations before the roll is declared not found, and halvings of a step that does
#: not reduce the residual.
MAX_ITERATIONS = 20
MAX_HALVINGS = 5
#: Finite-difference step of the Jacobian, as a fraction of the surface's inner radius.
FD_STEP = 1e-5
#: Integration tolerances of the rolls (relative, absolute in metres).
ROLL_RTOL, ROLL_ATOL = 1e-11, 1e-13


def _tangent_basis(n: np.ndarray) -> np.ndarray:
    """Two orthonormal columns (3, 2) perpendicular to the unit vector ``n``."""
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = a - n * (n @ a)
    t1 /= np.linalg.norm(t1)
    return np.column_stack([t1, np.cross(n, t1)])


def plan_straight_tilt(surface, X_PO_start, R_PO_goal, obstacles: Obstacles, *,
                       angle_tolerance: float, max_length: float):
    """The straight roll from ``X_PO_start`` (resting on the plane) after which the plane's
    normal has the direction in the object that it has at ``R_PO_goal`` (rotation (3, 3) or
    RotationMatrix): the goal's tilt, to ``angle_tolerance`` radians; the turn about the normal
    and the contact point are whatever the roll gives.  Returns a
    :class:`~planners.rolling_planner.RollingPlan` of one move (``method`` ``"straight"``) whose
    ``goal_pose`` is the goal's orientation resting at the roll's end.

    Raises :class:`PlanningError` when the roll would be longer than ``max_length`` metres,
    Newton's method does not converge (a flat part of the surface has no tilt to give), or the
    rolled check fails (the roll leaves free space)."""
    from drake_dxgrip.planners.rolling_planner import RollingPlan

    t0 = time.perf_counter()
    if not (angle_tolerance > 0 and max_length > 0):
        raise PlanningError(f"plan_straight_tilt needs a positive angle tolerance and maximum "
                            f"length, got {angle_tolerance} rad and {max_length} m")
    R_goal = R_PO_goal.matrix() if isinstance(R_PO_goal, RotationMatrix) else np.asarray(
        R_PO_goal, dtype=float)
    start = state_from_pose(surface, X_PO_start, resting_tolerance=1e-6)
    n_goal = R_goal[2]
    B = _tangent_basis(n_goal)

    def rolled(s):
        if not np.any(s):
            return X_PO_start.rotation().matrix()
        path = np.vstack([start.x, start.x + s])
        return roll_from_state(surface, start, path, rtol=ROLL_RTOL,
                               atol=ROLL_ATOL).X_PO.rotation().matrix()

    def residual(s):
        return B.T @ (rolled(s)[2] - n_goal)

    h = FD_STEP * surface.inner_radius
    s = np.zeros(2)
    r = residual(s)
    for _ in range(MAX_ITERATIONS):
        J = np.column_stack([(residual(s + h * e) - r) / h for e in np.eye(2)])
        try:
            step = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            step = None
        if step is None or not np.all(np.isfinite(step)):
            raise PlanningError(
                f"no straight roll sets the tilt: the tilt does not change with the roll at "
                f"contact {np.round(start.x + s, 5).tolist()} m (a flat part of the surface); "
                f"{np.degrees(tilt_angle(rolled(s), R_goal)):.3g} deg of tilt left")
        for _ in range(MAX_HALVINGS + 1):  # damped: the residual must fall
            if np.linalg.norm(s + step) > max_length:
                raise PlanningError(
                    f"the tilt of "
                    f"{np.degrees(tilt_angle(X_PO_start.rotation().matrix(), R_goal)):.3g} deg "
                    f"needs a straight roll longer than {max_length * 1e3:.3g} mm (at least "
                    f"{np.linalg.norm(s + step) * 1e3:.3g} mm)")
            r_new = residual(s + step)
            if np.linalg.norm(r_new) < np.linalg.norm(r):
                break
            step = 0.5 * step
        s, r = s + step, r_new
        if np.linalg.norm(r) <= 1e-3 * angle_tolerance:
            break
    path = np.vstack([start.x, start.x + s])
    X_goal = resting_pose(surface, path[-1], R_goal)
    # Checked as the direct planner checks its plans: rolled again, in free space, the tilt.
    X_final, pos_err, ang_err = _check_rolled(surface, obstacles, start, path, X_goal,
                                              np.inf, angle_tolerance, free_yaw=True)
    return RollingPlan(
        surface=surface, start_pose=RigidTransform(X_PO_start), goal_pose=X_goal,
        plane_path=path, predicted_final_pose=X_final,
        planning_time_s=time.perf_counter() - t0, move_bound=1, waypoints=[],
        position_error_m=pos_err, angle_error_rad=ang_err, method="straight",
        length_history=[(time.perf_counter() - t0, float(np.linalg.norm(s)))])
