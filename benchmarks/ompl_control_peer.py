"""OMPL's control-based planners as the peer of the rolling planner in a benchmark.

The *same rolling problem* is given to OMPL: roll a smooth object on the plane ``z = 0`` of
frame P (no slip, no spin) from a resting pose ``X_PO_start`` to a resting pose
``X_PO_goal``, the only input being the velocity of the contact point on the plane.

- State: R^2 x SO(3), the contact point ``(x, y)`` on the plane (metres in P) and the object's
  orientation ``R_PO`` (a resting pose is fixed by both: ``p_PO = [x, y, 0] - R_PO p_OC`` with
  ``p_OC`` the support point along ``-z_P``).  The distance is that of
  :func:`planners.sampling.make_configuration_space` (``|dp| + length_scale * angle``).
- Control: the contact velocity ``v`` (2,) on the plane, ``|v_i| <= max_speed`` m/s
  (``RealVectorControlSpace(2)`` with bounds), held for 1 to 20 propagation steps of
  ``step_size`` seconds.
- Propagation: the project's rolling kinematics, ``state_from_pose`` then ``roll_from_state``
  along the straight contact segment ``[x, x + v dt]`` (``rtol = 1e-8``).  OMPL calls the
  propagator once per step.
- Goal: a sampleable goal region (the goal state, for RRT's goal bias) with
  ``distanceGoal = max(e_p, (position_tolerance / angle_tolerance) e_a)`` metres, threshold
  ``position_tolerance``: it is reached iff the contact position error ``e_p`` (m) and the
  orientation error ``e_a`` (geodesic angle, rad) are both within tolerance.
- Planners: ``"RRT"``, ``"EST"``, ``"KPIECE1"`` (``ompl.control``; EST and KPIECE1 use the
  projection ``(x, y, tilt of O's z axis from vertical)``).  SST has no Python constructor
  in ompl 2.0.1.

The returned path is replayed with :func:`drake_dxgrip.rolling.roll_on_plane` at the default
(tight) tolerances, and the replay's errors are reported as well, so a benchmark can check
that the peer's answer holds up outside OMPL.

Run ``python benchmarks/ompl_control_peer.py`` for a small demonstration on a sphere.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from drake_dxgrip.planners.sampling import (
    configuration_from_state,
    make_configuration_space,
    ompl_log_captured,
    rotation_angle,
    seed_ompl,
    set_state_configuration,
)
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_dxgrip.errors import PlanningError, RollingError
from drake_dxgrip.geometry import Sphere
from drake_dxgrip.rolling import resting_pose, roll_from_state, roll_on_plane, state_from_pose

PLANNERS = ("RRT", "EST", "KPIECE1")

#: Integration tolerance of the propagator (``roll_from_state(..., rtol=...)``).
PROPAGATION_RTOL = 1e-8


def corridor_checker(
    surface, *, ceiling: float = 0.25, half_width: float = 0.275
) -> Callable[[np.ndarray, np.ndarray], bool]:
    """A validity check ``(p_xy, R) -> bool`` for a corridor along x: the top of the resting
    object (``p_PO_z`` + support function along ``+z_P``) at most ``ceiling`` metres high, and
    its extent in y within ``|y| <= half_width`` metres (walls at ``y = +-half_width``)."""

    def is_valid(p_xy, R):
        X_PO = resting_pose(surface, p_xy, R)
        R_PO, p_PO = X_PO.rotation().matrix(), X_PO.translation()
        top = p_PO[2] + R_PO[2] @ surface.support_point(R_PO[2])
        y_max = p_PO[1] + R_PO[1] @ surface.support_point(R_PO[1])
        y_min = p_PO[1] - R_PO[1] @ surface.support_point(-R_PO[1])
        return bool(top <= ceiling and y_max <= half_width and y_min >= -half_width)

    return is_valid


def _contact_and_rotation(surface, X_PO, what):
    try:
        state = state_from_pose(surface, X_PO)
    except RollingError as exc:
        raise PlanningError(f"{what}: {exc}") from exc
    if isinstance(X_PO, RigidTransform):
        R = X_PO.rotation().matrix()
    else:
        R = np.asarray(X_PO, dtype=float)[:3, :3]
    return state.x.copy(), R


def solve_with_ompl_control(
    surface,
    X_PO_start,
    X_PO_goal,
    *,
    planner: str = "RRT",
    time_budget: float = 1.0,
    position_tolerance: float,
    angle_tolerance: float,
    seed: int = 0,
    is_valid: Callable[[np.ndarray, np.ndarray], bool] | None = None,
    xy_bounds,
    step_size: float = 0.02,
    control_steps: tuple[int, int] = (1, 20),
    max_speed: float = 1.0,
    length_scale: float = 0.1,
) -> dict:
    """Roll ``surface`` from ``X_PO_start`` to ``X_PO_goal`` with an OMPL control planner.

    Parameters
    ----------
    surface : Surface
        The object's surface, in its frame O.
    X_PO_start, X_PO_goal : RigidTransform or (4, 4) float
        Resting poses of O in P (lowest point on z = 0 to 1e-7 m).
    planner : {"RRT", "EST", "KPIECE1"}
    time_budget : float
        Wall-clock seconds given to the planner.
    position_tolerance : float
        Largest accepted contact-point error at the goal, metres.
    angle_tolerance : float
        Largest accepted orientation error at the goal (geodesic angle), radians.
    seed : int
        Seed of OMPL's RNGs (the outcome still depends on how much is done in the budget).
    is_valid : callable ``(p_xy, R) -> bool``, optional
        Extra validity check of a configuration (contact point (2,) m in P, ``R_PO`` (3, 3)),
        e.g. :func:`corridor_checker`; the start and goal must pass it.
    xy_bounds : ((xmin, ymin), (xmax, ymax))
        Bounds of the contact point, metres in P.
    step_size, control_steps, max_speed, length_scale
        Propagation step (s), min and max number of steps a control is held, bound on each
        component of the contact velocity (m/s), and metres per radian in OMPL's distance.

    Returns
    -------
    dict
        ``planner``; ``solved`` (OMPL found an exact solution and its final errors are within
        both tolerances); ``status`` (OMPL's planner status); ``time_s`` (wall time of the
        solve); ``position_error_m``, ``angle_error_rad`` (final state of the returned path,
        exact or approximate, against the goal; NaN if no path at all); ``controls`` (number
        of controls in the path); ``duration_s`` and ``plane_path_length_m`` of the path;
        ``propagations`` (propagator calls, one per step; ``propagation_failures`` of them
        raised a RollingError and were rejected); ``replay_position_error_m`` and
        ``replay_angle_error_rad`` (the path's contact polyline replayed from the start with
        :func:`roll_on_plane` at its default tolerances).

    Raises
    ------
    PlanningError
        Unknown planner, bad numbers, start or goal not resting, outside ``xy_bounds`` or
        invalid.
    """
    import ompl.base as ob
    import ompl.control as oc

    if planner not in PLANNERS:
        raise PlanningError(f"planner must be one of {PLANNERS}, got {planner!r}")
    for name, value in (
        ("time_budget", time_budget),
        ("position_tolerance", position_tolerance),
        ("angle_tolerance", angle_tolerance),
        ("step_size", step_size),
        ("max_speed", max_speed),
    ):
        if not (np.isfinite(value) and value > 0):
            raise PlanningError(f"{name} must be a positive number, got {value}")
    lo_steps, hi_steps = (int(n) for n in control_steps)
    if not 1 <= lo_steps <= hi_steps:
        raise PlanningError(f"control_steps must be 1 <= min <= max, got {control_steps}")

    x_start, R_start = _contact_and_rotation(surface, X_PO_start, "X_PO_start")
    x_goal, R_goal = _contact_and_rotation(surface, X_PO_goal, "X_PO_goal")
    b = np.asarray(xy_bounds, dtype=float)
    for name, x in (("start", x_start), ("goal", x_goal)):
        if b.shape == (2, 2) and (np.any(x < b[0]) or np.any(x > b[1])):
            raise PlanningError(
                f"the {name} contact point ({x[0]:.6g}, {x[1]:.6g}) m is outside xy_bounds: "
                f"x in [{b[0, 0]:.6g}, {b[1, 0]:.6g}], y in [{b[0, 1]:.6g}, {b[1, 1]:.6g}] m"
            )
    if is_valid is not None:
        for name, x, R in (("start", x_start, R_start), ("goal", x_goal, R_goal)):
            if not is_valid(x.copy(), R.copy()):
                raise PlanningError(f"the {name} configuration is invalid (is_valid is False)")

    low, high = b[0], b[1]
    ratio = position_tolerance / angle_tolerance  # metres per radian in the goal distance
    counts = {"propagations": 0, "failures": 0}

    def errors(p_xy, R):
        return float(np.linalg.norm(p_xy - x_goal)), rotation_angle(R, R_goal)

    def check(state):
        p_xy, R = configuration_from_state(state)
        if not (np.all(np.isfinite(p_xy)) and np.all(p_xy >= low) and np.all(p_xy <= high)):
            return False
        return True if is_valid is None else bool(is_valid(p_xy, R))

    def propagate(start, control, duration, result):
        counts["propagations"] += 1
        p_xy, R = configuration_from_state(start)
        v = np.array([control[0], control[1]])
        try:
            state = state_from_pose(surface, resting_pose(surface, p_xy, R))
            roll = roll_from_state(
                surface, state, [state.x, state.x + v * duration], rtol=PROPAGATION_RTOL
            )
        except RollingError:
            counts["failures"] += 1
            set_state_configuration(result, (math.nan, math.nan), R)  # rejected by `check`
            return
        set_state_configuration(result, roll.final_state.x, roll.X_PO.rotation().matrix())

    class RollingGoal(ob.GoalSampleableRegion):
        """Both errors within tolerance; samples the goal state (RRT's goal bias)."""

        def __init__(self, si):
            super().__init__(si)
            self.setThreshold(float(position_tolerance))

        def distanceGoal(self, state):  # OMPL's method names
            e_p, e_a = errors(*configuration_from_state(state))
            return max(e_p, ratio * e_a)

        def sampleGoal(self, state):
            set_state_configuration(state, x_goal, R_goal)

        def maxSampleCount(self):
            return 1

    class ContactTiltProjection(ob.ProjectionEvaluator):
        """``(x, y, tilt)``: the contact point (m) and the angle of O's z axis from vertical
        (rad)."""

        def getDimension(self):
            return 3

        def project(self, state, projection):
            q = state[1]
            projection[0] = state[0][0]
            projection[1] = state[0][1]
            # R_zz = 1 - 2 (x^2 + y^2) for a unit quaternion
            projection[2] = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (q.x**2 + q.y**2))))

    with ompl_log_captured():
        seed_ompl(seed)
        space = make_configuration_space((low, high), length_scale)
        projection = ContactTiltProjection(space)
        space.registerDefaultProjection(projection)
        controls = oc.RealVectorControlSpace(space, 2)
        cbounds = ob.RealVectorBounds(2)
        cbounds.setLow(-float(max_speed))
        cbounds.setHigh(float(max_speed))
        controls.setBounds(cbounds)
        si = oc.SpaceInformation(space, controls)
        si.setStateValidityChecker(check)
        si.setStatePropagator(propagate)
        si.setPropagationStepSize(float(step_size))
        si.setMinMaxControlDuration(lo_steps, hi_steps)
        si.setup()
        cell = 0.5 * max_speed * step_size * hi_steps  # half the longest single control
        projection.setCellSizes(0, cell)
        projection.setCellSizes(1, cell)
        projection.setCellSizes(2, 0.1)
        start = si.allocState()
        set_state_configuration(start, x_start, R_start)
        pdef = ob.ProblemDefinition(si)
        pdef.addStartState(start)
        goal = RollingGoal(si)
        pdef.setGoal(goal)
        algorithm = getattr(oc, planner)(si)
        algorithm.setProblemDefinition(pdef)
        algorithm.setup()
        t0 = time.perf_counter()
        status = algorithm.solve(ob.timedPlannerTerminationCondition(float(time_budget)))
        elapsed = time.perf_counter() - t0
        exact = bool(pdef.hasExactSolution())
        out = {
            "planner": planner,
            "solved": False,
            "status": status.asString(),
            "time_s": elapsed,
            "position_error_m": math.nan,
            "angle_error_rad": math.nan,
            "controls": 0,
            "duration_s": 0.0,
            "plane_path_length_m": 0.0,
            "propagations": counts["propagations"],
            "propagation_failures": counts["failures"],
            "replay_position_error_m": math.nan,
            "replay_angle_error_rad": math.nan,
        }
        if pdef.hasSolution():
            path = pdef.getSolutionPath()
            states = [configuration_from_state(s) for s in path.getStates()]
            e_p, e_a = errors(*states[-1])
            plane_path = np.array([p for p, _ in states])
            out.update(
                position_error_m=e_p,
                angle_error_rad=e_a,
                controls=int(path.getControlCount()),
                duration_s=float(sum(path.getControlDurations())),
                plane_path_length_m=float(
                    np.linalg.norm(np.diff(plane_path, axis=0), axis=1).sum()
                ),
                solved=exact and e_p <= position_tolerance and e_a <= angle_tolerance,
            )
    if pdef.hasSolution():
        replay = roll_on_plane(surface, X_PO_start, plane_path)
        r_p, r_a = errors(replay.final_state.x, replay.X_PO.rotation().matrix())
        out.update(replay_position_error_m=r_p, replay_angle_error_rad=r_a)
    return out


def _format(row: dict) -> str:
    return (
        f"{row['planner']:>8}  solved={row['solved']!s:5}  t={row['time_s']:.2f} s  "
        f"e_p={row['position_error_m'] * 1e3:7.1f} mm  "
        f"e_a={math.degrees(row['angle_error_rad']):6.1f} deg  controls={row['controls']:3d}  "
        f"propagations={row['propagations']:5d}  replay e_p="
        f"{row['replay_position_error_m'] * 1e3:.1f} mm e_a="
        f"{math.degrees(row['replay_angle_error_rad']):.1f} deg"
    )


def main() -> None:
    """Demonstration: a 5 cm sphere from the identity at the origin to 0.2 m away, turned 30
    degrees about vertical, 1 s per planner."""
    surface = Sphere(0.05)
    X_start = RigidTransform([0.0, 0.0, 0.05])
    X_goal = RigidTransform(
        RotationMatrix(RollPitchYaw(0.0, 0.0, math.radians(30))), [0.2, 0.0, 0.05]
    )
    for name in PLANNERS:
        row = solve_with_ompl_control(
            surface,
            X_start,
            X_goal,
            planner=name,
            time_budget=1.0,
            position_tolerance=0.01,
            angle_tolerance=math.radians(3.6),
            xy_bounds=((-0.5, -0.5), (0.7, 0.5)),
        )
        print(_format(row))
        print("   ", row)


if __name__ == "__main__":
    main()
