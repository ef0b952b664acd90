"""The mapping from a rolling plan to DxGrip-II's offset and pad angles
(drake_dxgrip.pad_mapping), checked against the kinematics: the object rolled between two
planes that move as the mapped trajectories say (both contacts without slip, the lower one
without spin) follows the plan's X_LO(t)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from drake_dxgrip.errors import PlanningError
from drake_dxgrip.geometry import Ellipsoid, Sphere
from drake_dxgrip.pad_mapping import (
    CRANK_ACCELERATION,
    PAD_ACCELERATION,
    _gripper_plant,
    joint_path,
    map_plan,
    plan_kinematics,
    time_scale,
)
from drake_dxgrip.rolling import resting_pose

Z = np.array([0.0, 0.0, 1.0])


def _between_planes(surface, X_LO_start, traj, times):
    """Integrate the object's pose from the pads' trajectories alone: the upper plane's
    in-plane velocity at the upper contact fixes omega_x, omega_y (no slip there), the lower
    plane fixes omega_z = 0 and the velocity field (no spin, no slip).

    The trajectories are piecewise polynomials whose derivatives jump at their breaks
    (``times``): one DOP853 run per piece keeps the integrator off those kinks, where a run
    across them crawled at rtol 1e-12 (8x the time, to the same figures)."""

    def value(pp, t, order=0):
        return float(pp.EvalDerivative(t, order)[0, 0]) if order else float(pp.value(t)[0, 0])

    def f(t, y):
        R, p = y[:9].reshape(3, 3), y[9:]
        c = p + R @ surface.support_point(-(R.T @ Z))
        q = p + R @ surface.support_point(R.T @ Z)
        d, phi_L = value(traj.offset, t), value(traj.lower_pad, t)
        d_dot, phi_L_dot = value(traj.offset, t, 1), value(traj.lower_pad, t, 1)
        theta_dot = value(traj.upper_pad, t, 1) - phi_L_dot
        e = np.array([np.cos(phi_L), -np.sin(phi_L)])
        c_U = d * e
        c_U_dot = d_dot * e + d * phi_L_dot * np.array([-np.sin(phi_L), -np.cos(phi_L)])
        r_U = q[:2] - c_U
        v_U = c_U_dot + theta_dot * np.array([-r_U[1], r_U[0]])
        r = q - c
        omega = np.array([-v_U[1] / r[2], v_U[0] / r[2], 0.0])
        W = np.array([[0, -omega[2], omega[1]], [omega[2], 0, -omega[0]],
                      [-omega[1], omega[0], 0]])
        return np.r_[(W @ R).ravel(), W @ (p - c)]

    y = np.r_[X_LO_start.rotation().matrix().ravel(), X_LO_start.translation()]
    states = [y]
    for t0, t1 in zip(times[:-1], times[1:]):
        sol = solve_ivp(f, (t0, t1), y, method="DOP853", rtol=1e-12, atol=1e-14)
        assert sol.success, sol.message
        y = sol.y[:, -1]
        states.append(y)
    states = np.array(states)
    return states[:, :9].reshape(-1, 3, 3), states[:, 9:]


def _check_follows(surface, X_LO, traj, tol=1e-6):
    R, p = _between_planes(surface, X_LO, traj, traj.times)
    kin = traj.kinematics
    assert np.allclose(kin.t, traj.times)
    assert np.abs(R - kin.R_LO).max() < tol
    assert np.abs(p - kin.p_LO).max() < tol
    return R, p


@pytest.mark.parametrize("final_lower_pad", [None, 0.7])
def test_object_between_the_mapped_pads_follows_the_plan(final_lower_pad):
    surface = Ellipsoid(0.030, 0.025, 0.022)
    X_LO = resting_pose(surface, [0.0, 0.0], np.eye(3))
    path = [[0.0, 0.0], [0.012, 0.0], [0.018, 0.009], [0.006, 0.014], [0.0, 0.004]]
    traj = map_plan(surface, X_LO, path, offset0=0.012, speed=0.02, step=1e-4,
                    final_lower_pad=final_lower_pad)
    _check_follows(surface, X_LO, traj)
    # The separation is the object's height along the pad normal.
    assert np.abs(traj.separation.vector_values(traj.times)[0]
                  - traj.kinematics.q_L[:, 2]).max() < 1e-12
    # The final turn leaves the object where the plan ends, the lower pad at the angle
    # asked for (to a whole turn), and changes nothing else.
    phi = traj.lower_pad.vector_values(traj.times)[0]
    kinds = [kind for *_, kind in traj.phases]
    if final_lower_pad is None:
        assert kinds[-1] == "roll"
    else:
        assert kinds[-1] == "turn"
        assert abs((phi[-1] - final_lower_pad + np.pi) % (2 * np.pi) - np.pi) < 1e-9
        first, last, _ = traj.phases[-1]
        assert np.abs(traj.kinematics.p_LO[first:last + 1] - traj.kinematics.p_LO[last]).max() \
            == 0.0


@pytest.mark.parametrize("seed", range(3))
def test_a_spheres_plan_in_closed_form_is_the_integrated_rolling(seed):
    """plan_kinematics's closed form for a Sphere against the general path (Montana's
    equations integrated, on the same sphere as an Ellipsoid with equal axes), from random
    orientations along a random polyline; and the sphere mapped onto the pads follows its
    plan between the planes (the independent integration above)."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.015, 0.03)
    c0 = rng.uniform(-0.003, 0.003, 2)
    X_LO = RigidTransform(RotationMatrix(Rotation.random(random_state=seed).as_matrix()),
                          [*c0, r])
    path = np.vstack([c0, c0 + np.cumsum(rng.uniform(-0.006, 0.006, (4, 2)), axis=0)])
    closed = plan_kinematics(Sphere(r), X_LO, path, speed=0.03, step=2e-4)
    rolled = plan_kinematics(Ellipsoid(r, r, r), X_LO, path, speed=0.03, step=2e-4)
    for name in ("t", "R_LO", "p_LO", "c_L", "q_L", "c_dot", "omega_L", "v_q", "q_dot"):
        np.testing.assert_allclose(getattr(closed, name), getattr(rolled, name), rtol=0,
                                   atol=1e-9, err_msg=name)
    traj = map_plan(Sphere(r), X_LO, path, offset0=0.012, speed=0.03, step=1e-4)
    _check_follows(Sphere(r), X_LO, traj)


def _loop(radius=0.012, corners=13):
    angles = np.linspace(0.0, 2.0 * np.pi, corners)
    return np.column_stack([radius * np.sin(angles), radius * (1 - np.cos(angles))])


def test_object_between_the_mapped_pads_follows_loops():
    # Two 12 mm loops: the upper pad turns with the rolling to keep its contact on it.
    surface = Ellipsoid(0.030, 0.025, 0.022)
    X_LO = resting_pose(surface, [0.0, 0.0], np.eye(3))
    path = np.vstack([_loop(), _loop()[1:]])
    traj = map_plan(surface, X_LO, path, offset0=0.012, step=5e-5)
    _check_follows(surface, X_LO, traj)
    rho = np.linalg.norm(traj.contact_on_upper_pad, axis=1)
    assert rho.max() < 0.018
    theta = (traj.upper_pad.vector_values(traj.times)[0]
             - traj.lower_pad.vector_values(traj.times)[0])
    assert np.abs(np.diff(theta)).sum() > 0.5  # it did turn (1.27 rad)


def test_the_offset_is_kept_within_its_bounds_by_turning_the_upper_pad():
    # The lower pad's angle is undetermined at a zero offset (its rate grows as 1 / offset).
    # Rolled back 8.5 mm with the upper pad not turning, this grasp's offset falls from 10 to
    # 0.6 mm; min_offset keeps the upper pad's centre off the lower pad's axis by turning the
    # upper pad relative to the object, no more than needed (which costs spin slip).
    surface = Ellipsoid(0.030, 0.025, 0.022)
    X_LO = resting_pose(surface, [0.0, 0.0], np.eye(3))
    spin, closest = {}, {}
    for min_offset in (0.0005, 0.001, 0.004):
        traj = map_plan(surface, X_LO, [[0.0, 0.0], [-0.0085, 0.0]], offset0=0.010,
                        min_offset=min_offset)
        d = traj.offset.vector_values(traj.times)[0]
        closest[min_offset] = np.abs(d).min()
        theta = (traj.upper_pad.vector_values(traj.times)[0]
                 - traj.lower_pad.vector_values(traj.times)[0])
        spin[min_offset] = np.abs(np.diff(theta)).sum()
    assert spin[0.0005] == 0.0 and closest[0.0005] < 0.001  # not needed: no turn
    for min_offset in (0.001, 0.004):
        assert 0.97 * min_offset < closest[min_offset] < 1.1 * min_offset  # active, held
    assert 0.0 < spin[0.001] < spin[0.004] < 1.0


def test_a_contact_beyond_the_upper_pad_is_refused_with_where():
    # A 15 mm roll moves the contact some 15 mm on the upper pad: no turns keep it within
    # 3 mm of the pad's centre.
    surface = Ellipsoid(0.030, 0.025, 0.022)
    X_LO = resting_pose(surface, [0.0, 0.0], np.eye(3))
    with pytest.raises(PlanningError, match=r"no turns of the upper pad keep its contact "
                                            r"within 3 mm of its centre .* the contact "
                                            r"reaches \d+(\.\d+)? mm from it at t = "):
        map_plan(surface, X_LO, [[0.0, 0.0], [0.015, 0.0]], offset0=0.012,
                 upper_pad_radius=0.003)


def _random_walk(seed, segments, radius=0.014):
    """A polyline of ``segments`` segments of 4-15 mm in random directions, every vertex
    within ``radius`` of the lower pad's centre: a long plan in a pad-sized workspace."""
    rng = np.random.default_rng(seed)
    path = [np.zeros(2)]
    while len(path) <= segments:
        length = rng.uniform(0.004, 0.015)
        angle = rng.uniform(0.0, 2.0 * np.pi)
        vertex = path[-1] + length * np.array([np.cos(angle), np.sin(angle)])
        if np.linalg.norm(vertex) < radius:
            path.append(vertex)
    return np.array(path)


def test_turns_jacobian_is_the_derivative_of_the_constraints():
    # The turns' constraints and their Jacobian (prefix sums over the samples) against
    # central differences, at random turns.
    from drake_dxgrip.pad_mapping import _segment_fractions, _TurnsProblem

    surface = Ellipsoid(0.030, 0.025, 0.022)
    X_LO = resting_pose(surface, [0.0, 0.0], np.eye(3))
    kin = plan_kinematics(surface, X_LO, _random_walk(1, 6), step=2e-4)
    speed = np.linalg.norm(kin.c_dot[:, :2], axis=1)
    vertices = [0] + [k for k in range(1, len(kin.t) - 1) if speed[k] == 0.0] \
        + [len(kin.t) - 1]
    assert len(vertices) == 7
    problem = _TurnsProblem(kin, vertices, _segment_fractions(kin, vertices),
                            np.array([0.002, -0.001]), 0.3, 0.01, rho_max=0.017,
                            d_min=0.001, d_max=0.028)
    problem.add_samples([3, 5, 8])  # samples that are not vertices
    alpha = np.random.default_rng(0).normal(0.0, 0.3, problem.n)
    J = problem.jacobian(alpha)
    eps = 1e-6
    for j in range(problem.n):
        e = np.zeros(problem.n)
        e[j] = eps
        fd = (problem.constraints(alpha + e) - problem.constraints(alpha - e)) / (2 * eps)
        assert np.abs(fd - J[:, j]).max() < 1e-6 * max(1.0, np.abs(J).max())
    assert np.abs(J[:, 1:]).max() > 0.1  # the segments' turns do act


@pytest.mark.slow
@pytest.mark.parametrize(("shape", "seed"), [("ellipsoid", 0), ("ellipsoid", 4),
                                             ("ellipsoid", 7), ("sphere", 303)])
def test_long_plans_get_turns_that_keep_the_upper_contact_on_its_pad(shape, seed):
    # 40 random segments (0.33-0.38 m of rolling) within 14 mm of the pad's centre: the
    # upper contact's path drifts off the upper pad, or the offset out of its range, unless
    # the pad turns along the way.  SLSQP from the infeasible start refused the three
    # ellipsoid seeds ("positive directional derivative", "inequality constraints
    # incompatible") although turns exist; the least-squares phase finds them.  On the
    # sphere the offset dipped below its bound between the constrained samples until the
    # samples near the lower pad's axis were constrained too.  The mapping's exact pass (RK4
    # of the pad's centre, not the optimisation's Simpson propagation) confirms them, and
    # for one seed the object rolled between the mapped pads (an independent integration)
    # follows the plan.
    surface = Ellipsoid(0.030, 0.025, 0.022) if shape == "ellipsoid" else Sphere(0.022)
    X_LO = resting_pose(surface, [0.0, 0.0], np.eye(3))
    traj = map_plan(surface, X_LO, _random_walk(seed, 40), offset0=0.012, step=1e-4,
                    final_lower_pad=0.5)
    if (shape, seed) == ("ellipsoid", 0):
        _check_follows(surface, X_LO, traj)
    assert np.linalg.norm(traj.contact_on_upper_pad, axis=1).max() < 0.018
    assert np.abs(traj.offset.vector_values(traj.times)[0]).min() > 0.0005
    theta = (traj.upper_pad.vector_values(traj.times)[0]
             - traj.lower_pad.vector_values(traj.times)[0])
    assert np.abs(np.diff(theta)).sum() > 0.5  # it had to turn (0.81-9.0 rad)


def _check_turn_free_values(surface, X_LO, traj, offset_scale):
    # turn_free_constraints' values along a mapped trajectory against the mapping's own
    # upper contact and offset (the offset's values scaled by offset_scale); returns them.
    from drake_dxgrip.pad_mapping import turn_free_constraints

    constraints = turn_free_constraints(surface, X_LO, traj.upper_pad_centre_L[0],
                                        rho_max=0.018, d_min=0.001, d_max=0.028)
    kin = traj.kinematics
    names, values = constraints(kin.R_LO, kin.p_LO, kin.c_L[:, :2])
    assert names == ["upper contact in its pad", "offset within reach",
                     "offset off the lower pad's axis"]
    rho = np.linalg.norm(traj.contact_on_upper_pad, axis=1)
    offset = np.abs(traj.offset.vector_values(traj.times)[0])
    assert np.abs(0.018 - values[:, 0] - rho).max() < 1e-9
    assert np.abs(0.028 - values[:, 1] / offset_scale - offset).max() < 1e-9
    assert np.abs(values[:, 2] / offset_scale + 0.001 - offset).max() < 1e-9
    assert np.ptp(offset) > 0.005 and np.ptp(rho) > 0.005  # they did move
    return constraints


def test_turn_free_constraints_are_the_mappings_closed_form():
    # Without turns the upper pad's centre moves with the object's material point at the
    # upper contact: for an ellipsoid (symmetric about its centre) c_U = c_U0 + 2 (p - p0)
    # and the contact on the pad |c - (c0 + q0 - c_U0)| from the start, exactly.  Checked
    # against the mapping's own RK4 integration, on a tilted start away from the centre,
    # with limits wide enough that it does not turn.
    from pydrake.math import RollPitchYaw

    from drake_dxgrip.pad_mapping import turn_free_constraints

    surface = Ellipsoid(0.030, 0.025, 0.022)
    X_LO = resting_pose(surface, [0.002, -0.001],
                        RollPitchYaw(0.3, 0.2, 0.1).ToRotationMatrix().matrix())
    path = [[0.002, -0.001], [0.010, 0.0], [0.012, 0.008], [0.004, 0.010], [0.0, 0.002]]
    traj = map_plan(surface, X_LO, path, offset0=0.012, lower_pad0=0.3, step=1e-4,
                    upper_pad_radius=0.1, min_offset=1e-4, max_offset=0.1)
    theta = (traj.upper_pad.vector_values(traj.times)[0]
             - traj.lower_pad.vector_values(traj.times)[0])
    assert np.abs(np.diff(theta)).sum() < 1e-12
    _check_turn_free_values(surface, X_LO, traj, offset_scale=1.0)
    # A sphere's are disks of the lower contact (the transcription planner takes them into
    # its program), the offset's values halved: the same closed form, from the mapping again.
    from drake_dxgrip.planners.transcription import ContactDisks

    from drake_dxgrip.geometry import Sphere

    sphere = Sphere(0.022)
    X_LO = resting_pose(sphere, [0.002, -0.001],
                        RollPitchYaw(0.3, 0.2, 0.1).ToRotationMatrix().matrix())
    traj = map_plan(sphere, X_LO, path, offset0=0.012, lower_pad0=0.3, step=1e-4,
                    upper_pad_radius=0.1, min_offset=1e-4, max_offset=0.1)
    assert isinstance(_check_turn_free_values(sphere, X_LO, traj, offset_scale=0.5),
                      ContactDisks)
    # Only for objects symmetric about their centre (a degree-1 harmonic surface is a
    # sphere moved off O's origin).
    from drake_dxgrip.geometry import SphericalHarmonicSurface

    off_centre = SphericalHarmonicSurface([0.03, 0.001, -0.002, 0.0015])
    assert turn_free_constraints(off_centre, X_LO, [0.01, 0.0], rho_max=0.018, d_min=0.001,
                                 d_max=0.028) is None


def test_time_scaling_matches_drakes_toppra_on_the_joint_limits_alone():
    """The time-optimal timing against Drake's own TOPP-RA (``Toppra``) on the same joint
    path with the joint limits alone (the contact speed and the relative spin, which
    ``Toppra`` cannot express, out of the way): the same optimum, to the differences of
    their path derivatives (measured 1.77 s against 1.72 s, the safe side; the uniform
    stretch of each phase that it replaced took 1.94 s)."""
    from pydrake.multibody.optimization import Toppra
    from pydrake.trajectories import PiecewisePolynomial

    surface = Ellipsoid(0.030, 0.025, 0.022)
    X_LO = resting_pose(surface, [0.0, 0.0], np.eye(3))
    traj = map_plan(surface, X_LO, _loop(), offset0=0.012, step=2e-4, speed=0.05,
                    final_lower_pad=1.0)
    ours = time_scale(traj, max_contact_speed=1e3, relative_spin_rate=1e3).duration
    times, Q = joint_path(traj)
    Q_dot = np.zeros_like(Q)
    for first, last, _ in traj.phases:  # at rest at both ends of every phase
        sl = slice(first, last + 1)
        Q_dot[:, sl] = np.gradient(Q[:, sl], times[sl], axis=1,
                                   edge_order=2 if last - first >= 2 else 1)
    plant = _gripper_plant()
    v_max = plant.GetVelocityUpperLimits()
    a_max = np.array([CRANK_ACCELERATION, CRANK_ACCELERATION, PAD_ACCELERATION] * 2)
    path = PiecewisePolynomial.CubicHermite(times, Q, Q_dot)  # Toppra keeps a reference
    toppra = Toppra(path, plant, times)
    toppra.AddJointVelocityLimit(-v_max, v_max)
    toppra.AddJointAccelerationLimit(-a_max, a_max)
    s = toppra.SolvePathParameterization()
    theirs = s.end_time() - s.start_time()
    assert theirs * 0.99 < ours < theirs * 1.05


def test_offset_must_start_off_zero():
    surface = Sphere(0.02)
    with pytest.raises(PlanningError, match="initial offset must not be 0"):
        map_plan(surface, RigidTransform([0, 0, 0.02]), [[0, 0], [0.01, 0]], offset0=0.0)


def test_a_mapping_continues_from_a_negative_offset_without_a_jump():
    # Closed loop maps each correction from the commands the gripper holds, and an earlier
    # mapping may have taken the offset through 0.  The same plan mapped from (-d, phi)
    # and from (d, phi + pi), the same pad centre, moves the pads alike: the offsets are
    # opposite, the lower pad angles pi apart, and each starts at its own commands.
    surface = Ellipsoid(0.030, 0.025, 0.022)
    X_LO = resting_pose(surface, [0.0, 0.0], np.eye(3))
    path = [[0.0, 0.0], [0.010, 0.0], [0.012, 0.008], [0.002, 0.006]]
    neg = map_plan(surface, X_LO, path, offset0=-0.012, lower_pad0=0.4, upper_pad0=-0.2,
                   step=1e-4, final_lower_pad=1.0)
    pos = map_plan(surface, X_LO, path, offset0=0.012, lower_pad0=0.4 + np.pi,
                   upper_pad0=-0.2 + np.pi, step=1e-4, final_lower_pad=1.0 + np.pi)
    assert neg.values(0.0) == pytest.approx([-0.012, -0.2, 0.4], abs=1e-12)
    d_neg, d_pos = (t.offset.vector_values(t.times)[0] for t in (neg, pos))
    phi_neg, phi_pos = (t.lower_pad.vector_values(t.times)[0] for t in (neg, pos))
    assert len(d_neg) == len(d_pos) > 100
    assert np.abs(d_neg + d_pos).max() < 1e-9
    assert np.abs(phi_pos - phi_neg - np.pi).max() < 1e-9
    assert np.abs(np.diff(d_neg)).max() < 1e-3  # continuous: no flip of sign
    _check_follows(surface, X_LO, neg)


def test_time_scaling_keeps_the_path_and_the_limits():
    surface = Ellipsoid(0.030, 0.025, 0.022)
    X_LO = resting_pose(surface, [0.0, 0.0], np.eye(3))
    traj = map_plan(surface, X_LO, _loop(), offset0=0.012, step=1e-4, speed=0.01,
                    final_lower_pad=1.0)
    fast = time_scale(traj, max_contact_speed=0.05)
    assert fast.duration < traj.duration
    # The joints along the new timing, by differences of the re-sampled path, within the
    # model's velocity limits and the acceleration limits (10 %: differences of differences).
    times, Q = joint_path(fast)
    dt = np.diff(times)
    v = np.diff(Q, axis=1) / dt
    a = np.diff(v, axis=1) / (0.5 * (dt[1:] + dt[:-1]))
    v_max = _gripper_plant().GetVelocityUpperLimits()
    limits = {0: CRANK_ACCELERATION, 3: CRANK_ACCELERATION, 2: PAD_ACCELERATION,
              5: PAD_ACCELERATION}
    ratios = []
    for first, last, _ in fast.phases:
        if last - first < 3:
            continue
        r = [np.abs(v[j, first:last]).max() / v_max[j] for j in limits]
        r += [np.abs(a[j, first:last - 1]).max() / lim for j, lim in limits.items()]
        ratios.append(max(r))
    speed = np.linalg.norm(fast.kinematics.c_dot[:, :2], axis=1)
    assert max(ratios) <= 1.10 and speed.max() <= 0.05 * (1 + 1e-9)
    # Same path: rolled between the re-timed pads the object follows the plan.
    _check_follows(surface, X_LO, fast, tol=1e-6)


def test_a_short_final_turn_needs_no_room_for_a_whole_turn():
    # The ellipsoid tilted 0.4 rad about x and y: its upper contact is 11.5 mm off the lower
    # pad's axis, and room for
    # a final turn to any angle (the upper pad's centre farther from the contact than the
    # axis) costs turns along the way.  A final turn of 0.1 rad needs none of that: without
    # the room the mapping turns less, the object still follows the plan (an independent
    # integration) and the lower pad ends at the angle asked for.
    from pydrake.math import RollPitchYaw

    surface = Ellipsoid(0.030, 0.025, 0.022)
    X_LO = resting_pose(surface, [0.001, 0.0],
                        RollPitchYaw(0.4, 0.4, 0.2).ToRotationMatrix().matrix())
    path = [[0.001, 0.0], [-0.004, 0.003], [-0.006, -0.002], [0.0, -0.001]]
    # The upper pad's centre 4 mm from the upper contact, on the side of the axis.
    R = X_LO.rotation().matrix()
    q = (X_LO.translation() + R @ surface.support_point(R.T @ [0.0, 0.0, 1.0]))[:2]
    assert np.linalg.norm(q) > 0.011
    c_U = q * (1.0 - 0.004 / np.linalg.norm(q))
    offset0, lower0 = np.linalg.norm(c_U), np.arctan2(-c_U[1], c_U[0])
    spins = {}
    for room in (True, False):
        traj = map_plan(surface, X_LO, path, offset0=offset0, lower_pad0=lower0,
                        step=1e-4, final_lower_pad=lower0 + 0.1, final_turn_room=room)
        phi = traj.lower_pad.vector_values(traj.times)[0]
        assert abs((phi[-1] - lower0 - 0.1 + np.pi) % (2 * np.pi) - np.pi) < 1e-9
        theta = traj.upper_pad.vector_values(traj.times)[0] - phi
        spins[room] = np.abs(np.diff(theta)).sum()
        assert np.abs(traj.offset.vector_values(traj.times)[0]).min() > 0.0009
    assert spins[False] < 0.5 * spins[True], spins
    _check_follows(surface, X_LO, traj)
