"""The ceiling's lower bound on rolling length (drake_dxgrip.planners.length_bound): its reduced
kinematics against the rolling integrator, and its calibration inequality along rolled paths."""

import numpy as np
import pytest
from drake_dxgrip.planners.length_bound import (
    axis_rate_matrix,
    ceiling_length_bound,
    ceiling_tilt_cap,
)
from pydrake.math import RollPitchYaw

from drake_dxgrip.errors import PlanningError
from drake_dxgrip.geometry import Ellipsoid
from drake_dxgrip.rolling import resting_pose, roll_on_plane

CORRIDOR_OBJECT = Ellipsoid(0.15, 0.15, 0.10)


def _rolled_walk(surface, rpy, seed, steps=1500, step=5e-4):
    """A seeded random walk of the contact, rolled from a tilted start by the project's
    integrator: contacts (n, 2), axes k_xy (n, 2) and the path length so far (n,)."""
    R = RollPitchYaw(*rpy).ToRotationMatrix().matrix()
    rng = np.random.default_rng(seed)
    path = np.cumsum(np.r_[[[0.0, 0.0]], rng.normal(0.0, step, (steps, 2))], axis=0)
    rolled = roll_on_plane(surface, resting_pose(surface, [0.0, 0.0], R), path, rtol=1e-10,
                           atol=1e-12)
    k = np.array([X.rotation().matrix()[:, 2] for X in rolled.poses()])
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(rolled.x, axis=0), axis=1))]
    return rolled.x, k[:, :2], s


@pytest.mark.parametrize(("surface", "rpy", "seed", "step"), [
    (CORRIDOR_OBJECT, (0.2, -0.1, 0.7), 1, 5e-4),
    (Ellipsoid(0.030, 0.030, 0.018), (-0.3, 0.25, 2.0), 2, 1e-4),
])
def test_axis_rate_is_the_rolling_kinematics(surface, rpy, seed, step):
    # k_xy' = J(k) v, stepped by the midpoint rule between the integrator's samples, against
    # the axis of the poses it rolled (no slip, no spin): the error is the midpoint rule's,
    # second order in the step (~3e-5 of the step here); a wrong sign, a transposed J or
    # a curvature radius where its inverse belongs is off by O(1).
    x, k, _ = _rolled_walk(surface, rpy, seed, step=step)
    dx = np.diff(x, axis=0)
    dk = np.einsum("nij,nj->ni", axis_rate_matrix(surface, 0.5 * (k[1:] + k[:-1])), dx)
    step = np.linalg.norm(dx, axis=1)
    moved = step > 1e-9
    error = np.linalg.norm(k[:-1] + dk - k[1:], axis=1)[moved] / step[moved]
    assert error.max() < 1e-3, error.max()
    assert np.linalg.norm(k - k[0], axis=1).max() > 0.1  # it did tilt


def test_slack_never_falls_along_rolled_walks():
    # The calibration inequality: s - mu e.p + F(k) does not decrease along any rolled path
    # inside the cap, checked on seeded random walks from tilted starts.
    bound = ceiling_length_bound(CORRIDOR_OBJECT, 0.25, np.eye(3), np.eye(3), [1.0, 0.0],
                                 sectors=32, rings=10)
    for seed, rpy in ((3, (0.3, 0.2, 0.0)), (4, (-0.2, 0.4, 1.0))):
        x, k, s = _rolled_walk(CORRIDOR_OBJECT, rpy, seed)
        slack = bound.slack(x, k)
        assert (np.maximum.accumulate(slack) - slack).max() < 1e-7
        assert slack[-1] > 0.1 * s[-1]  # a random walk advances far less than it rolls


def test_the_bound_rises_as_the_mesh_is_refined():
    # Nested meshes (both counts doubled): a finer mesh holds every function of the coarser,
    # so its bound is at least as high.  The distance (1 m) is the trivial bound (mu = 1,
    # F = 0); loops under the ceiling cost many times more.
    R_goal = RollPitchYaw(*np.radians([0.0, 20.0, 90.0])).ToRotationMatrix().matrix()
    lengths = [ceiling_length_bound(CORRIDOR_OBJECT, 0.25, np.eye(3), R_goal, [1.0, 0.0],
                                    sectors=m, rings=n).length_m
               for m, n in ((16, 5), (32, 10), (64, 20))]
    assert 5.0 < lengths[0] < lengths[1] < lengths[2], lengths
    # A higher ceiling caps less and bounds less.
    higher = ceiling_length_bound(CORRIDOR_OBJECT, 0.28, np.eye(3), R_goal, [1.0, 0.0],
                                  sectors=32, rings=10)
    assert 1.0 < higher.length_m < lengths[1]


def test_the_tilt_cap_is_where_the_object_touches_the_ceiling():
    beta = ceiling_tilt_cap(CORRIDOR_OBJECT, 0.25)
    assert np.degrees(beta) == pytest.approx(42.13, abs=0.01)
    a, c = 0.15, 0.10
    assert 2 * np.sqrt(a * a * np.sin(beta) ** 2 + c * c * np.cos(beta) ** 2) \
        == pytest.approx(0.25, abs=1e-12)


@pytest.mark.parametrize(("surface", "height", "rpy_deg", "match"), [
    (Ellipsoid(0.15, 0.12, 0.10), 0.25, (0, 0, 0), r"oblate spheroids.*0\.15, 0\.12, 0\.1 m"),
    (Ellipsoid(0.10, 0.10, 0.15), 0.25, (0, 0, 0), r"oblate spheroids"),
    (CORRIDOR_OBJECT, 0.31, (0, 0, 0), r"does not cap the tilt.*0\.3 m"),
    (CORRIDOR_OBJECT, 0.19, (0, 0, 0), r"height 0\.2 m upright.*0\.19 m"),
    (CORRIDOR_OBJECT, 0.25, (0, 50, 0), r"goal is tilted 50 deg, past the ceiling's cap of 42\.13"),
])
def test_bad_input_is_a_clear_error(surface, height, rpy_deg, match):
    R_goal = RollPitchYaw(*np.radians(rpy_deg)).ToRotationMatrix().matrix()
    with pytest.raises(PlanningError, match=match):
        ceiling_length_bound(surface, height, np.eye(3), R_goal, [1.0, 0.0], sectors=8,
                             rings=2)
