"""Sampling-based planning of object configurations with OMPL (RRTConnect in R^2 x SO(3)).

A *configuration* of an object resting on the floor (the plane ``z = 0`` of frame P) is the
pair ``(p_xy, R)``:

- ``p_xy`` (2,): the contact point of the object on the floor, metres in P;
- ``R`` (3, 3): the object's orientation ``R_PO`` (a proper rotation matrix).

:func:`plan_configuration_path` searches this 5-dimensional space for a collision-free path
with OMPL's RRTConnect, *ignoring* the nonholonomic rolling constraint (the contact point and
the orientation are treated as independent), simplifies it and interpolates it finely.  The
result is a geometric guide for a rolling planner, not a rolling motion.

Metric.  OMPL's compound-space distance is the weighted *sum* of the sub-space distances, and
its SO(3) distance is ``acos(|q_a . q_b|)``, *half* the geodesic rotation angle.  The
orientation sub-space is weighted by ``2 * length_scale`` so that::

    d((p_a, R_a), (p_b, R_b)) = |p_a - p_b| + length_scale * angle(R_a^T R_b)

in metres: with the default ``length_scale = 0.1`` m/rad, turning the object by 0.1 rad costs
as much as moving its contact by 1 cm.  ``resolution`` is expressed in this metric.

OMPL's global state (its random seed and its console log) is handled here too:
:func:`seed_ompl` and :func:`ompl_log_captured` are used by every OMPL call of the project.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import tempfile
from collections.abc import Callable, Iterator

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix

from drake_dxgrip.errors import PlanningError

__all__ = [
    "NoConfigurationPath",
    "configuration_from_state",
    "make_configuration_space",
    "ompl_log_captured",
    "plan_configuration_path",
    "quaternion_from_rotation",
    "rotation_angle",
    "rotation_from_quaternion",
    "seed_ompl",
    "set_state_configuration",
]

_LOG = logging.getLogger(__name__)


class NoConfigurationPath(PlanningError):
    """RRTConnect found no collision-free path within its time limit.

    ``start`` and ``goal`` describe the two configurations in words and ``time_limit`` is
    the sampling time it had (s), so that a caller that chose that limit can say how.
    """

    def __init__(self, message: str, *, start: str, goal: str, time_limit: float):
        super().__init__(message)
        self.start, self.goal, self.time_limit = start, goal, time_limit


#: Tolerance on ``|R^T R - I|`` (max entry) for a matrix accepted as a rotation.
ROTATION_TOLERANCE = 1e-6


def _import_ompl():
    try:
        import ompl.base as ob
        import ompl.geometric as og
        import ompl.util as ou
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise PlanningError(
            f"the sampling planner needs OMPL's Python bindings (pip install ompl): {exc}"
        ) from exc
    return ob, og, ou


# --------------------------------------------------------------------------------------------
# Rotations and quaternions
# --------------------------------------------------------------------------------------------


def _check_rotation(R, what: str = "R") -> np.ndarray:
    try:
        R = np.array(R, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PlanningError(f"{what} must be a (3, 3) rotation matrix: {exc}") from None
    if R.shape != (3, 3):
        raise PlanningError(f"{what} must be a (3, 3) rotation matrix, got shape {R.shape}")
    if not np.all(np.isfinite(R)):
        raise PlanningError(f"{what} has non-finite entries: {R.tolist()}")
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    det = float(np.linalg.det(R))
    if err > ROTATION_TOLERANCE or det < 0:
        raise PlanningError(
            f"{what} is not a proper rotation matrix (|R^T R - I| = {err:.2e}, det = {det:.6f};"
            f" tolerance {ROTATION_TOLERANCE:.0e})"
        )
    return R


def quaternion_from_rotation(R) -> np.ndarray:
    """The unit quaternion ``(w, x, y, z)`` (4,) of the rotation matrix ``R`` (3, 3).

    The sign is Drake's (``w >= 0``); ``q`` and ``-q`` are the same rotation.
    """
    q = RotationMatrix(_check_rotation(R)).ToQuaternion()
    wxyz = np.array([q.w(), q.x(), q.y(), q.z()])
    return wxyz / np.linalg.norm(wxyz)


def rotation_from_quaternion(q) -> np.ndarray:
    """The rotation matrix (3, 3) of the quaternion ``q = (w, x, y, z)`` (4,), normalised
    first (it must not be zero)."""
    q = np.asarray(q, dtype=float).reshape(4)
    norm = float(np.linalg.norm(q))
    if not norm > 1e-12 or not np.isfinite(norm):
        raise PlanningError(f"cannot make a rotation from the quaternion {q.tolist()}")
    return RotationMatrix(Quaternion(q / norm)).matrix()


def rotation_angle(R_a, R_b) -> float:
    """The geodesic angle (radians, in ``[0, pi]``) between two rotation matrices (3, 3):
    the angle of the rotation ``R_a^T R_b``, as ``atan2(|axis part|, cos part)`` so that
    small angles keep their precision (``arccos`` of the trace loses everything below 1e-8)."""
    R = np.asarray(R_a).T @ np.asarray(R_b)
    sin_part = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    cos_part = 0.5 * (float(np.trace(R)) - 1.0)
    return float(np.arctan2(sin_part, cos_part))


def tilt_angle(R_a, R_b) -> float:
    """The least geodesic angle (radians) between ``R_a`` and ``R_b`` (rotations of an object in
    a frame whose z is a plane's normal) over turns about that normal: the angle between the
    normal's directions in the two object frames (rows 2), by ``atan2`` as
    :func:`rotation_angle`."""
    n_a, n_b = np.asarray(R_a)[2], np.asarray(R_b)[2]
    return float(np.arctan2(np.linalg.norm(np.cross(n_a, n_b)), n_a @ n_b))


def nearest_turn_about_z(R_from, R_to) -> float:
    """The angle ``theta`` (rad, in ``(-pi, pi]``) for which ``Rz(theta) R_to`` is nearest
    ``R_from`` (least geodesic angle): it maximises ``trace(R_from^T Rz(theta) R_to) =
    cos(theta) (M00 + M11) + sin(theta) (M01 - M10) + M22`` with ``M = R_to R_from^T``."""
    M = np.asarray(R_to) @ np.asarray(R_from).T
    return float(np.arctan2(M[0, 1] - M[1, 0], M[0, 0] + M[1, 1]))


# --------------------------------------------------------------------------------------------
# OMPL's global state: log and seed
# --------------------------------------------------------------------------------------------


@contextlib.contextmanager
def ompl_log_captured(logger: logging.Logger | None = None) -> Iterator[list[str]]:
    """Capture OMPL's console output for the duration of the ``with`` block.

    OMPL logs (at debug level by default) to stderr from C++.  Inside the block its output
    handler is a temporary file; on exit the previous handler is restored and every captured
    line is appended to the yielded list and sent to ``logger`` (default: this module's) at
    DEBUG level, so ``logging`` decides whether anyone sees it.
    """
    _, _, ou = _import_ompl()
    logger = logger or _LOG
    lines: list[str] = []
    fd, name = tempfile.mkstemp(prefix="ompl-", suffix=".log")
    os.close(fd)
    handler = ou.OutputHandlerFile(name)
    ou.useOutputHandler(handler)
    try:
        yield lines
    finally:
        ou.restorePreviousOutputHandler()
        del handler  # closes (and flushes) the file
        try:
            with open(name, encoding="utf-8", errors="replace") as f:
                lines.extend(line.rstrip("\n") for line in f)
        finally:
            os.unlink(name)
        for line in lines:
            logger.debug("OMPL: %s", line)


def seed_ompl(seed: int) -> None:
    """Seed OMPL's random number generators (``ompl.util.RNG.setSeed``).

    OMPL draws the seed of every RNG it creates (samplers, planners, simplifiers) from one
    global generator; this resets that generator, so that objects created *afterwards* sample
    the same numbers for the same ``seed``.  OMPL refuses seed 0, so ``seed + 1`` is passed.
    Call it (inside :func:`ompl_log_captured`: OMPL complains on a second call) before
    building the space and the planner.
    """
    _, _, ou = _import_ompl()
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise PlanningError(f"seed must be a non-negative integer, got {seed!r}")
    if seed + 1 >= 2**32:
        raise PlanningError(f"seed must be below 2**32 - 1, got {seed}")
    ou.RNG.setSeed(int(seed) + 1)


# --------------------------------------------------------------------------------------------
# The configuration space R^2 x SO(3)
# --------------------------------------------------------------------------------------------


def _check_bounds(xy_bounds) -> tuple[np.ndarray, np.ndarray]:
    try:
        b = np.array(xy_bounds, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PlanningError(
            f"xy_bounds must be ((xmin, ymin), (xmax, ymax)) in metres: {exc}"
        ) from None
    if b.shape != (2, 2) or not np.all(np.isfinite(b)):
        raise PlanningError(
            f"xy_bounds must be ((xmin, ymin), (xmax, ymax)) of finite numbers, got {b.tolist()}"
        )
    low, high = b[0], b[1]
    if not np.all(low < high):
        raise PlanningError(
            f"xy_bounds must have xmin < xmax and ymin < ymax, got x in [{low[0]}, {high[0]}], "
            f"y in [{low[1]}, {high[1]}]"
        )
    return low, high


def make_configuration_space(xy_bounds, length_scale: float = 0.1):
    """OMPL's ``CompoundStateSpace`` R^2 x SO(3) of object configurations.

    Parameters
    ----------
    xy_bounds : ((xmin, ymin), (xmax, ymax))
        Bounds of the contact point on the floor, metres in P.
    length_scale : float
        Metres per radian of rotation in the distance (see the module docstring): the SO(3)
        sub-space gets weight ``2 * length_scale`` (OMPL's SO(3) distance is half the angle).

    Returns
    -------
    ompl.base.CompoundStateSpace
        Sub-space 0 is ``RealVectorStateSpace(2)`` (the contact point), sub-space 1
        ``SO3StateSpace`` (the orientation ``R_PO``).
    """
    ob, _, _ = _import_ompl()
    low, high = _check_bounds(xy_bounds)
    if not (np.isfinite(length_scale) and length_scale > 0):
        raise PlanningError(f"length_scale must be a positive number of m/rad, got {length_scale}")
    r2 = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    for i in range(2):
        bounds.setLow(i, float(low[i]))
        bounds.setHigh(i, float(high[i]))
    r2.setBounds(bounds)
    space = ob.CompoundStateSpace()
    space.addSubspace(r2, 1.0)
    space.addSubspace(ob.SO3StateSpace(), 2.0 * float(length_scale))
    return space


def set_state_configuration(state, p_xy, R) -> None:
    """Write the configuration ``(p_xy (2,), R (3, 3))`` into an OMPL state of
    :func:`make_configuration_space`."""
    w, x, y, z = quaternion_from_rotation(R)
    state[0][0] = float(p_xy[0])
    state[0][1] = float(p_xy[1])
    q = state[1]
    q.w, q.x, q.y, q.z = float(w), float(x), float(y), float(z)


def configuration_from_state(state) -> tuple[np.ndarray, np.ndarray]:
    """``(p_xy (2,), R (3, 3))`` read from an OMPL state of :func:`make_configuration_space`
    (the quaternion is normalised)."""
    q = state[1]
    p_xy = np.array([state[0][0], state[0][1]])
    return p_xy, rotation_from_quaternion([q.w, q.x, q.y, q.z])


def _tilt_deg(R) -> float:
    return math.degrees(math.acos(float(np.clip(R[2, 2], -1.0, 1.0))))


def _describe(p_xy, R) -> str:
    x, y = (float(v) + 0.0 for v in np.round(p_xy, 9))  # no 6e-18 m of rounding noise
    return (
        f"p_xy = ({x:.6g}, {y:.6g}) m, tilt of the body z axis from vertical "
        f"{_tilt_deg(R):.4g} deg"
    )


# --------------------------------------------------------------------------------------------
# The planner
# --------------------------------------------------------------------------------------------


def _interpolate(space, states, max_step_position, max_step_angle):
    """Waypoints along the piecewise geodesic through OMPL ``states``: each segment is cut into
    the fewest equal parts that keep both step limits (straight line in R^2, slerp in SO(3),
    both at constant speed in the segment's parameter, so equal parts have equal steps)."""
    waypoints = [configuration_from_state(states[0])]
    scratch = space.allocState()
    for a, b in zip(states[:-1], states[1:]):
        p_a, R_a = configuration_from_state(a)
        p_b, R_b = configuration_from_state(b)
        dp = float(np.linalg.norm(p_b - p_a))
        da = rotation_angle(R_a, R_b)
        # ceil with a relative slack so that a step equal to the limit does not add a part
        n = max(1, math.ceil(dp / max_step_position - 1e-9), math.ceil(da / max_step_angle - 1e-9))
        for k in range(1, n):
            space.interpolate(a, b, k / n, scratch)
            waypoints.append(configuration_from_state(scratch))
        waypoints.append((p_b, R_b))
    return waypoints


def plan_configuration_path(
    is_valid: Callable[[np.ndarray, np.ndarray], bool],
    start,
    goal,
    xy_bounds,
    *,
    time_limit: float = 1.0,
    seed: int = 0,
    resolution: float = 0.01,
    max_waypoint_step=(0.03, 0.15),
    length_scale: float = 0.1,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """A collision-free path of object configurations from ``start`` to ``goal``.

    RRTConnect (OMPL) in R^2 x SO(3), ignoring the rolling (nonholonomic) constraint; the
    solution is simplified (``PathSimplifier.simplifyMax``: shortcutting, vertex reduction,
    B-spline smoothing, all collision-checked) and interpolated to ``max_waypoint_step``.

    Parameters
    ----------
    is_valid : callable ``(p_xy, R) -> bool``
        The collision checker: ``p_xy`` (2,) the contact point on the floor (metres in P),
        ``R`` (3, 3) the orientation ``R_PO``.  True for a free configuration.  Exceptions
        it raises propagate.
    start, goal : (p_xy, R)
        Configurations: ``p_xy`` (2,) metres in P, ``R`` (3, 3) a rotation matrix.
    xy_bounds : ((xmin, ymin), (xmax, ymax))
        Bounds of the contact point, metres in P; start and goal must lie within them.
    time_limit : float
        Wall-clock seconds for RRTConnect (simplification comes on top and is bounded by its
        own iteration limits).
    seed : int
        Seed of OMPL's random number generators (non-negative); the same seed gives the same
        path (as long as a path is found within ``time_limit``).
    resolution : float
        Longest step, in the metric of the module docstring (metres), between the states at
        which edges are collision-checked (OMPL's state validity checking resolution is this
        divided by the space's maximum extent).  Obstacles thinner than this may be missed.
    max_waypoint_step : (float, float)
        Largest change between consecutive returned waypoints: metres of contact position and
        radians of orientation (geodesic angle).
    length_scale : float
        Metres per radian weighting orientation against position in OMPL's distance.

    Returns
    -------
    list of (p_xy, R)
        Waypoints from start to goal, ``p_xy`` (2,) metres in P and ``R`` (3, 3) ``R_PO``;
        the first and last are (copies of) exactly the given ``start`` and ``goal``.  Every
        waypoint satisfies ``is_valid``.

    Raises
    ------
    PlanningError
        Malformed input; start or goal outside ``xy_bounds`` or invalid; no path found by
        RRTConnect within ``time_limit``; an interpolated waypoint invalid (an obstacle
        thinner than ``resolution`` between collision checks).
    """
    ob, og, _ = _import_ompl()
    low, high = _check_bounds(xy_bounds)
    if not (np.isfinite(time_limit) and time_limit > 0):
        raise PlanningError(f"time_limit must be a positive number of seconds, got {time_limit}")
    if not (np.isfinite(resolution) and resolution > 0):
        raise PlanningError(f"resolution must be a positive distance (m), got {resolution}")
    try:
        step_p, step_a = (float(s) for s in max_waypoint_step)
    except (TypeError, ValueError):
        raise PlanningError(
            f"max_waypoint_step must be (metres, radians), got {max_waypoint_step!r}"
        ) from None
    if not (step_p > 0 and step_a > 0 and np.isfinite(step_p) and np.isfinite(step_a)):
        raise PlanningError(
            f"max_waypoint_step must be two positive numbers (m, rad), got ({step_p}, {step_a})"
        )

    configs = {}
    for name, config in (("start", start), ("goal", goal)):
        try:
            p_xy, R = config
        except (TypeError, ValueError):
            raise PlanningError(f"{name} must be a pair (p_xy, R)") from None
        p_xy = np.array(p_xy, dtype=float)
        if p_xy.shape != (2,) or not np.all(np.isfinite(p_xy)):
            raise PlanningError(f"{name} p_xy must be 2 finite numbers (m), got {p_xy.tolist()}")
        R = _check_rotation(R, f"{name} R")
        if np.any(p_xy < low) or np.any(p_xy > high):
            raise PlanningError(
                f"the {name} contact point p_xy = ({p_xy[0]:.6g}, {p_xy[1]:.6g}) m is outside "
                f"xy_bounds: x in [{low[0]:.6g}, {high[0]:.6g}], y in [{low[1]:.6g}, "
                f"{high[1]:.6g}] m"
            )
        if not is_valid(p_xy.copy(), R.copy()):
            raise PlanningError(
                f"the {name} configuration is invalid (is_valid returned False): "
                f"{_describe(p_xy, R)}"
            )
        configs[name] = (p_xy, R)

    def check(state) -> bool:
        p_xy, R = configuration_from_state(state)
        return bool(is_valid(p_xy, R))

    with ompl_log_captured():
        seed_ompl(seed)
        space = make_configuration_space((low, high), length_scale)
        si = ob.SpaceInformation(space)
        si.setStateValidityChecker(check)
        fraction = min(1.0, float(resolution) / space.getMaximumExtent())
        si.setStateValidityCheckingResolution(fraction)
        si.setup()
        s_start, s_goal = si.allocState(), si.allocState()
        set_state_configuration(s_start, *configs["start"])
        set_state_configuration(s_goal, *configs["goal"])
        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(s_start, s_goal)
        planner = og.RRTConnect(si)
        planner.setProblemDefinition(pdef)
        planner.setup()
        planner.solve(float(time_limit))
        if not pdef.hasExactSolution():
            where = {k: _describe(*configs[k]) for k in ("start", "goal")}
            raise NoConfigurationPath(
                f"RRTConnect found no collision-free path from the start ({where['start']}) to "
                f"the goal ({where['goal']}) within time_limit = {time_limit:g} s; the goal may "
                "be unreachable through free space (or need a longer time limit)",
                start=where["start"], goal=where["goal"], time_limit=float(time_limit))
        path = og.PathGeometric(pdef.getSolutionPath())
        og.PathSimplifier(si).simplifyMax(path)
        waypoints = _interpolate(space, path.getStates(), step_p, step_a)

    waypoints[0] = (configs["start"][0].copy(), configs["start"][1].copy())
    waypoints[-1] = (configs["goal"][0].copy(), configs["goal"][1].copy())
    for i, (p_xy, R) in enumerate(waypoints[1:-1], start=1):
        if not is_valid(p_xy, R):
            raise PlanningError(
                f"waypoint {i} of {len(waypoints)} of the interpolated path is invalid "
                f"({_describe(p_xy, R)}): an obstacle thinner than the collision-checking "
                f"resolution {resolution:g} m was stepped over; use a smaller resolution"
            )
    return waypoints
