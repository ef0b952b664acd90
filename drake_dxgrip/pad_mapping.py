"""From a rolling plan to DxGrip-II's jaw offset and pad angles (paper mode D): the mapping.

Kinematics only; :mod:`drake_dxgrip.execution` plays the result in the station.

Frames
------
``G``, the grasp frame, is fixed to the flange: origin at the centre of the lower pad's
surface, z the lower pad's outward normal (towards the object), x the offset direction.  ``L``,
the lower pad's surface frame, turns with the lower pad by ``phi_L`` about G's z.  The planning
plane is L's xy-plane.  The plan fixes the object's motion relative to L, ``X_LO(t)``: rolling
without slip or spin (MATH.md section 2).

Derivation
----------
*The object's twist in L.*  The object's material point at the lower contact ``c`` is at rest
(no slip) and ``omega_z = 0`` (no spin about the pad normal).  So the object's velocity field
is a rotation about ``c``: ``v(r) = omega x (r - c)``.  The contact point moves on the plane
with the plan's velocity ``x_dot`` and on the object with ``w_O = R_LO^T x_dot`` (the
derivative of ``p_LO + R_LO f(u)`` with the no-slip condition).  The object's normal at the
contact stays ``-z_L``.  Differentiating ``R_LO n_O(u(t)) = -z_L`` gives
``omega x (-z_L) = -R_LO dN(w_O)``, where ``dN`` is the derivative of the unit normal (the
shape operator).  So::

    omega_x = -(R_LO dN(w_O))_y,   omega_y = (R_LO dN(w_O))_x,   omega_z = 0.

(A sphere of radius r gives ``dN(w) = w / r`` and ``|omega| = |x_dot| / r``.)

*The upper contact.*  The upper pad touches the object at ``q``, the object's support point
along ``+z_L``.  The separation is ``q_z``: the object's width along the pad normal.
No slip at ``q`` fixes the upper pad's in-plane velocity there::

    v_U(q) = (omega x (q - c))_xy.

The spin about the upper normal is free (the hard finger).

*The upper pad's planar motion in L.*  The upper pad's centre in L is
``c_U = R(-phi_L) [d, 0]``, and its angle relative to L is ``theta = phi_U - phi_L``.  For a
chosen ``Omega = theta_dot``, rigidity gives::

    c_U_dot = v_U(q) - Omega z x (q - c_U).

This is the one free degree of freedom.  The contact's position on the upper pad, in the pad's
coordinates, is ``rho = R(-theta) (q - c_U)``, and ``rho_dot = R(-theta) u`` with
``u = q_dot - v_U(q)``: ``Omega`` cannot change how fast the contact moves on the pad, only in
which direction (by turning the pad).  With ``Omega = 0`` the contact's path on the upper pad
is nearly the mirror image of the plan's path on the lower pad (exactly so for a sphere, where
``u = -x_dot``), so a plan that stays within the lower pad's disk also fits the upper pad if
the contact starts in the right place on it.

*Why turn as little as possible.*  The soft finger is not perfect: in Drake's hydroelastic
contact the upper patch's friction drags the object when the upper pad spins relative to it,
by about 1.5 % of that turn at up to 3 rad/s (8.5 % at 10 rad/s), while both pads turning
together leave it in place (tests/test_execution.py).  And a turn about a contact point that
is a little off where the model puts it rolls the object.  So the mapping turns the upper pad
(relative to L) only where it must: :func:`map_plan` chooses one turn before the first segment
(at rest, about the contact: it sets where the contact's path lies on the pad) and one per
segment (in step with the rolling, ``theta = theta0 + alpha s``), all at once, minimising
``sum alpha^2`` subject to the contact within ``upper_pad_radius`` of the pad's centre, the
offset within ``[min_offset, max_offset]`` at every sample and, before a final turn, the
contact far enough from the pad's centre (a Simpson propagation of ``rho`` with its exact
Jacobian; a feasible point by a quadratic penalty with continuation, Levenberg-Marquardt,
then SLSQP from it; then the exact pass integrates ``c_U`` by RK4 and checks).

*Actuators.*  From ``c_U`` and ``theta``:

- ``d = +-|c_U|`` and ``phi_L = atan2(-c_U_y, c_U_x)``, the sign chosen so that both are
  continuous: ``d`` passes through 0 without ``phi_L`` jumping by pi;
- ``phi_U = theta + phi_L``;
- ``d_dot = c_U_dot . e`` and ``phi_L_dot = -(c_U_dot . e_perp) / d``, with
  ``e = (cos phi_L, -sin phi_L)`` and ``e_perp = (sin phi_L, cos phi_L)``;
- ``phi_U_dot = Omega + phi_L_dot``.

``phi_L_dot`` grows as ``1 / d`` near a zero offset (the pad axes aligned, where ``phi_L`` is
undetermined).  ``min_offset`` (1 mm) keeps ``c_U`` off the lower pad's axis by turning where
it must; close to it the lower pad whirls (harmless to the object: both pads turn together,
``Omega = 0``) and the time scaling slows the motion down to the pads' limits.

*The final turn.*  A goal in G leaves the turn about the pad normal free: at the end the
object, at rest on the lower pad, turns with it to the lower pad angle asked for while the
upper pad spins about the upper contact (``c_U`` on a circle about ``q``, which must enclose
L's origin).

*Time.*  Every segment of the plan's polyline (the direct planner's are 1-15 mm long and
turn by a median 22 deg at the vertices) is traversed with a smoothstep law, at rest at the
vertices, where the direction of rolling jumps: every commanded rate is continuous.
:func:`time_scale` then re-times the whole path as fast as the joints' velocity and
acceleration limits, the contact speed and the upper pad's spin relative to the object allow:
a time-optimal path parameterization (TOPP-RA's two reachability passes), its path parameter
the smoothstep's own time, in which the path is continuously differentiable through the
vertices.  Drake's ``Toppra`` (``pydrake.multibody.optimization``) solves that problem for
limits on the plant's joints and on frames' velocities in the world; the contact speed and
the pads' relative spin are neither, so the passes are done here (tests/test_pad_mapping.py
checks them against ``Toppra`` on the joint limits alone).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from drake_dxgrip.errors import PlanningError
from drake_dxgrip.geometry.rotations import exp_so3_many
from drake_dxgrip.geometry.surfaces import Sphere
from drake_dxgrip.rolling import poses_from_states, roll_from_state, state_from_pose

__all__ = ["PadTrajectories", "joint_path", "map_plan", "plan_kinematics", "time_scale",
           "turn_free_constraints"]

_Z = np.array([0.0, 0.0, 1.0])


def _perp(r):
    """``z x r`` of planar vectors (..., 2)."""
    return np.stack([-r[..., 1], r[..., 0]], axis=-1)


def _rot2(a, r):
    """``R(a) r`` of planar vectors (..., 2)."""
    c, s = np.cos(a), np.sin(a)
    return np.stack([c * r[..., 0] - s * r[..., 1], s * r[..., 0] + c * r[..., 1]], axis=-1)


@dataclass
class PlanKinematics:
    """The plan sampled in time (SI units, frame L): ``t`` (n,), the object's pose ``R_LO``
    (n, 3, 3) and ``p_LO`` (n, 3), the lower contact ``c_L`` (n, 3), the upper contact
    ``q_L`` (n, 3), the velocity ``c_dot`` (n, 3) of the lower contact point on the plane (the
    plan's, exact), the object's angular velocity ``omega_L`` (n, 3), the material velocity
    ``v_q`` (n, 3) of the object at ``q`` and the geometric velocity ``q_dot`` (n, 3) of the
    upper contact point (second-order differences: the turns' optimisation and the
    separation's rate only; the mapping's own integration uses ``v_q``)."""

    t: np.ndarray
    R_LO: np.ndarray
    p_LO: np.ndarray
    c_L: np.ndarray
    q_L: np.ndarray
    c_dot: np.ndarray
    omega_L: np.ndarray
    v_q: np.ndarray
    q_dot: np.ndarray


def _smoothstep_samples(lengths, speed, step):
    """Per segment, sample times and arclength fractions: smoothstep ``s = 3 tau^2 - 2
    tau^3`` over ``T = 1.5 l / speed`` (peak contact speed ``speed``), with an odd number of
    samples at least every ``step`` metres (so that RK4 has its midpoints)."""
    out, t0 = [], 0.0
    for length in lengths:
        T = 1.5 * length / speed
        n = 2 * max(1, int(np.ceil(length / step / 2.0)))
        tau = np.linspace(0.0, 1.0, n + 1)
        frac = 3.0 * tau**2 - 2.0 * tau**3
        rate = (6.0 * tau - 6.0 * tau**2) / T  # d frac / dt
        out.append((t0 + tau * T, frac, rate))
        t0 += T
    return out


def plan_kinematics(surface, X_LO_start, plane_path, *, speed: float = 0.02,
                    step: float = 1e-4) -> PlanKinematics:
    """The plan's motion sampled in time (see the module docstring): the polyline
    ``plane_path`` (n, 2) rolled from ``X_LO_start`` at up to ``speed`` m/s, sampled at least
    every ``step`` metres of rolling."""
    path = np.asarray(plane_path, dtype=float)
    seg = np.diff(path, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    keep = lengths > 0.0
    path = np.vstack([path[:1], path[1:][keep]])
    seg, lengths = seg[keep], lengths[keep]
    samples = _smoothstep_samples(lengths, speed, step)
    dense, times, x_dot = [path[:1]], [np.zeros(1)], [np.zeros((1, 2))]
    for i, (t, frac, rate) in enumerate(samples):
        dense.append(path[i] + np.outer(frac[1:], seg[i]))
        times.append(t[1:])
        x_dot.append(np.outer(rate[1:] * lengths[i], seg[i] / lengths[i]))
    dense, t, x_dot = np.vstack(dense), np.concatenate(times), np.vstack(x_dot)
    start = state_from_pose(surface, X_LO_start, resting_tolerance=1e-6)  # it rests on L
    if isinstance(surface, Sphere):
        return _sphere_kinematics(surface.r, X_LO_start, dense, t, x_dot)
    rolled = roll_from_state(surface, start, dense, rtol=1e-11, atol=1e-13)
    states = rolled.states
    charts = np.array([s.chart for s in states])
    u = np.array([s.u for s in states])
    x = np.array([s.x for s in states])
    psi = np.array([s.psi for s in states])
    R, p = poses_from_states(surface, charts, u, x, psi)
    c = np.column_stack([x, np.zeros(len(x))])
    omega = np.zeros((len(t), 3))
    for k in range(len(t)):
        geo = surface.local_geometry(int(charts[k]), u[k, 0], u[k, 1])
        N = np.cross(geo.f_u, geo.f_v)
        nN = np.linalg.norm(N)
        n = N / nN
        N_u = np.cross(geo.f_uu, geo.f_v) + np.cross(geo.f_u, geo.f_uv)
        N_v = np.cross(geo.f_uv, geo.f_v) + np.cross(geo.f_u, geo.f_vv)
        n_u, n_v = (N_u - n * (n @ N_u)) / nN, (N_v - n * (n @ N_v)) / nN
        w_O = R[k].T @ np.r_[x_dot[k], 0.0]
        F = np.column_stack([geo.f_u, geo.f_v])
        du, dv = np.linalg.solve(F.T @ F, F.T @ w_O)
        dN = R[k] @ (n_u * du + n_v * dv)
        omega[k] = [-dN[1], dN[0], 0.0]
    q = np.array([p[k] + R[k] @ surface.support_point(R[k].T @ _Z) for k in range(len(t))])
    v_q = np.cross(omega, q - c)
    q_dot = np.gradient(q, t, axis=0)
    c_dot = np.column_stack([x_dot, np.zeros(len(t))])
    return PlanKinematics(t, R, p, c, q, c_dot, omega, v_q, q_dot)


def _sphere_kinematics(r: float, X_LO_start, dense, t, x_dot) -> PlanKinematics:
    """:func:`plan_kinematics` for a sphere of radius ``r`` about O's origin, in closed form:
    its centre stays ``r`` above the contact, and each step of a straight segment turns it by
    ``z x dx / r`` (turns about one axis compose exactly, and the vertices are samples), so
    ``omega = z x x_dot / r`` and the upper contact is ``r`` above the centre."""
    dx = np.diff(dense, axis=0)
    steps = exp_so3_many(np.column_stack([-dx[:, 1], dx[:, 0], np.zeros(len(dx))]) / r)
    R = np.empty((len(t), 3, 3))
    R[0] = X_LO_start.rotation().matrix()
    for k, step in enumerate(steps):
        R[k + 1] = step @ R[k]
    zeros = np.zeros(len(t))
    c = np.column_stack([dense, zeros])
    p = c + [0.0, 0.0, r]
    q = p + [0.0, 0.0, r]
    omega = np.column_stack([-x_dot[:, 1], x_dot[:, 0], zeros]) / r
    return PlanKinematics(t, R, p, c, q, np.column_stack([x_dot, zeros]), omega,
                          np.cross(omega, q - c), np.gradient(q, t, axis=0))


@dataclass
class PadTrajectories:
    """The mapped commands: ``offset`` ``d`` (m), ``lower_pad`` ``phi_L`` and ``upper_pad``
    ``phi_U`` (rad, about G's z) and ``separation`` (m), each a cubic Hermite
    PiecewisePolynomial in time; at the samples ``times`` (n,): ``contact_on_upper_pad``
    (n, 2) the upper contact in the upper pad's coordinates, ``upper_pad_centre_L`` (n, 2)
    the upper pad's centre in L, and ``kinematics`` (the plan's motion at the same times;
    at rest during the turns); ``phases`` the ``(first sample, last sample, kind)`` of every
    phase, ``kind`` ``"roll"`` (a segment of the plan's polyline) or ``"turn"`` (the object at
    rest on the lower pad, the upper pad spinning about the upper contact)."""

    offset: PiecewisePolynomial
    lower_pad: PiecewisePolynomial
    upper_pad: PiecewisePolynomial
    separation: PiecewisePolynomial
    times: np.ndarray
    contact_on_upper_pad: np.ndarray
    upper_pad_centre_L: np.ndarray
    kinematics: PlanKinematics
    phases: list

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def values(self, t) -> np.ndarray:
        """``(offset, upper pad, lower pad)`` at time ``t`` (held outside the time span)."""
        t = float(np.clip(t, self.times[0], self.times[-1]))
        return np.array([float(pp.value(t)[0, 0])
                         for pp in (self.offset, self.upper_pad, self.lower_pad)])

    def rates(self, t) -> np.ndarray:
        """Their time derivatives at ``t`` (zero outside the time span)."""
        if not self.times[0] <= t <= self.times[-1]:
            return np.zeros(3)
        return np.array([float(pp.EvalDerivative(float(t), 1)[0, 0])
                         for pp in (self.offset, self.upper_pad, self.lower_pad)])


def _cumulative_simpson(t, f):
    """``int_t0^t f`` at the even samples of ``t`` (an odd number of samples; each odd one
    the midpoint of its neighbours), by Simpson's rule: exact for cubics."""
    h = t[2::2] - t[:-2:2]
    inc = h[:, None] / 6.0 * (f[:-2:2] + 4.0 * f[1::2] + f[2::2])
    return np.vstack([np.zeros((1, f.shape[1])), np.cumsum(inc, axis=0)])


def _segment_fractions(kin: PlanKinematics, vertices):
    """Per segment ``(a, b)`` of the plan: the arclength fraction of every sample (0 to 1)
    and its rate (1/s)."""
    out = []
    for a, b in zip(vertices[:-1], vertices[1:]):
        c = kin.c_L[a:b + 1, :2]
        chord = c[-1] - c[0]
        length = float(np.linalg.norm(chord))
        frac = np.clip((c - c[0]) @ chord / length**2, 0.0, 1.0)
        rate = np.linalg.norm(kin.c_dot[a:b + 1, :2], axis=1) / length
        out.append((frac, rate))
    return out


class _TurnsProblem:
    """The turns' constraints as functions of the turns ``alpha`` (see :func:`_plan_turns`).

    The pad's angle relative to L is ``theta = theta0 + A alpha`` at every sample, with
    ``A[k, 0] = 1`` (the start turn) and, for segment ``s`` (samples ``v_s + 1 .. v_s+1``),
    ``A[k, s + 1]`` 0 before it, the arclength fraction within it and 1 after it.  The
    contact on the pad ``rho = rho0 + int R(-theta) u dt`` by Simpson's rule at the even
    samples, the pad's centre ``c_U = q - R(theta) rho``.  Constraints at the even samples
    ``keep`` (every vertex and about eight per segment), scaled to be of order one.
    """

    def __init__(self, kin, vertices, fractions, rho0, theta0, q_end_need, *, rho_max, d_min,
                 d_max):
        t = kin.t
        self.t, self.rho0, self.theta0, self.q_end_need = t, rho0, theta0, q_end_need
        self.rho_max, self.d_min, self.d_max = rho_max, d_min, d_max
        self.q = kin.q_L[:, :2]
        self.u = kin.q_dot[:, :2] - kin.v_q[:, :2]
        vertices = np.asarray(vertices)
        self.n = len(vertices)  # n_seg + 1 turns
        seg_of = np.zeros(len(t), int)
        frac_all = np.zeros(len(t))
        for i, (a, b, (frac, _)) in enumerate(zip(vertices[:-1], vertices[1:], fractions)):
            seg_of[a + 1:b + 1] = i
            frac_all[a + 1:b + 1] = frac[1:]
        self.frac = frac_all
        self.B, self.E = vertices[:-1] + 1, vertices[1:] + 1  # segment s: samples B_s..E_s-1
        self.even = np.arange(0, len(t), 2)
        # Simpson's weights: w_k (full, per sample) and, at an even sample 2i, the share of
        # the interval ending there (the cumulative integral up to 2i takes only that share).
        h = t[2::2] - t[:-2:2]
        self.weight = np.zeros(len(t))
        self.weight[1::2] = 4.0 * h / 6.0
        self.weight[:-2:2] += h / 6.0
        self.weight[2::2] += h / 6.0
        self._share = np.r_[0.0, h / 6.0]
        self.A_all = self._A(np.arange(len(t)))
        self.keep = np.array([], int)
        self.add_samples(np.r_[vertices // 2, np.linspace(0, len(self.even) - 1,
                                                          8 * (self.n - 1) + 1).astype(int)])

    def add_samples(self, keep):
        """Constrain also the even samples ``keep`` (indices into the even samples)."""
        self.keep = np.unique(np.r_[self.keep, np.asarray(keep, int)])
        self.M = self.even[self.keep]
        self.tail = self._share[self.keep]
        self.A_M = self._A(self.M)

    def violated_samples(self, alpha, tolerance=1e-6):
        """The even samples, constrained or not, where a constraint fails by more than
        ``tolerance``: the worst of every run of them."""
        rho, c_U = self.state(alpha)
        r2, d2 = np.sum(rho**2, axis=1), np.sum(c_U**2, axis=1)
        g = np.minimum.reduce([(self.rho_max**2 - r2) / self.rho_max**2,
                               (d2 - self.d_min**2) / self.d_max**2,
                               (self.d_max**2 - d2) / self.d_max**2])
        bad = np.flatnonzero(g < -tolerance)
        runs = np.split(bad, np.flatnonzero(np.diff(bad) > 1) + 1) if len(bad) else []
        return np.array([run[np.argmin(g[run])] for run in runs], int)

    def near_axis_samples(self, alpha, factor=3.0):
        """The even samples where the pad's centre is within ``factor * d_min`` of L's
        origin: where the offset can dip fastest between constrained samples."""
        _, c_U = self.state(alpha)
        return np.flatnonzero(np.sum(c_U**2, axis=1) < (factor * self.d_min) ** 2)

    def _A(self, k):
        k = np.asarray(k)[:, None]
        A = np.where(k >= self.E[None, :], 1.0,
                     np.where(k >= self.B[None, :], self.frac[k], 0.0))
        return np.column_stack([np.ones(len(k)), A])

    def theta(self, alpha):
        return self.theta0 + self.A_all @ alpha

    def state(self, alpha):
        """``rho`` and ``c_U`` at the even samples."""
        theta = self.theta(alpha)
        rho = self.rho0 + _cumulative_simpson(self.t, _rot2(-theta, self.u))
        return rho, self.q[self.even] - _rot2(theta[self.even], rho)

    def constraints(self, alpha):
        """Every constraint, ``>= 0`` when it holds."""
        rho, c_U = self.state(alpha)
        r2 = np.sum(rho[self.keep] ** 2, axis=1)
        d2 = np.sum(c_U[self.keep] ** 2, axis=1)
        g = [(self.rho_max**2 - r2) / self.rho_max**2, (d2 - self.d_min**2) / self.d_max**2,
             (self.d_max**2 - d2) / self.d_max**2]
        if self.q_end_need > 0.0:
            g.append(np.atleast_1d((np.sum(rho[-1] ** 2) - self.q_end_need**2)
                                   / self.rho_max**2))
        return np.concatenate(g)

    def _drho(self, w, m, tail, A_m):
        """``d rho / d alpha`` (len(m), n, 2) at the even samples ``m``: with ``P = d w / d
        theta = -z x w`` and ``d theta_k / d alpha_j = A_kj``, prefix sums over the samples
        (each segment's columns are a difference of two of them)."""
        P = -_perp(w) * self.weight[:, None]
        S = np.vstack([np.zeros((1, 2)), np.cumsum(P, axis=0)])
        SF = np.vstack([np.zeros((1, 2)), np.cumsum(P * self.frac[:, None], axis=0)])
        mm = m[:, None]
        segs = (S[np.maximum(mm, self.E[None, :])] - S[self.E][None, :]
                + SF[np.minimum(mm, self.E[None, :])] - SF[np.minimum(mm, self.B[None, :])])
        drho = np.concatenate([S[m][:, None, :], segs], axis=1)
        own = -_perp(w[m]) * tail[:, None]  # the sample's own share
        return drho + own[:, None, :] * A_m[:, :, None]

    def jacobian(self, alpha):
        theta = self.theta(alpha)
        w = _rot2(-theta, self.u)
        rho = (self.rho0 + _cumulative_simpson(self.t, w))[self.keep]
        drho = self._drho(w, self.M, self.tail, self.A_M)
        th = theta[self.M]
        Rrho = _rot2(th, rho)
        c_U = self.q[self.M] - Rrho
        c, sn = np.cos(th)[:, None], np.sin(th)[:, None]
        R_drho = np.stack([c * drho[..., 0] - sn * drho[..., 1],
                           sn * drho[..., 0] + c * drho[..., 1]], axis=-1)
        dc_U = -R_drho - _perp(Rrho)[:, None, :] * self.A_M[:, :, None]
        J = [-2.0 * np.einsum("ki,kji->kj", rho, drho) / self.rho_max**2,
             2.0 * np.einsum("ki,kji->kj", c_U, dc_U) / self.d_max**2]
        J.append(-J[1])
        if self.q_end_need > 0.0:
            last = len(self.t) - 1
            rho_end = self.rho0 + _cumulative_simpson(self.t, w)[-1]
            drho_end = self._drho(w, np.array([last]), np.array([self.t[-1] - self.t[-3]])
                                  / 6.0, self._A([last]))[0]
            J.append((2.0 * drho_end @ rho_end / self.rho_max**2)[None, :])
        return np.vstack(J)


def _feasible_turns(problem, x0, *, margin=0.02, max_step=0.2, max_iterations=400):
    """Small turns that satisfy every constraint, from ``x0``, by a quadratic penalty with
    continuation: Levenberg-Marquardt on the constraints' shortfalls below ``margin`` and
    ``weight * alpha``, the weight falling from 1 by a factor of 3 each time the iteration
    has converged while still infeasible.  Each is a least-squares problem that always has a
    step (where a sequential QP from an infeasible point may have none), and the weight keeps
    the turns from growing along directions no shortfall sees.  Steps of at most
    ``max_step`` rad in any turn.  Returns the first feasible iterate, or ``None``."""
    x, lam, weight = np.array(x0, dtype=float), 1e-3, 1.0

    def penalty(x):
        g = problem.constraints(x)
        r = np.minimum(g - margin, 0.0)
        return g, r, float(r @ r + weight**2 * (x @ x))

    g, r, cost = penalty(x)
    for _ in range(max_iterations):
        if g.min() >= 0.0:
            return x
        active = r < 0.0
        J = problem.jacobian(x)[active]
        H = J.T @ J + weight**2 * np.eye(len(x))
        grad = J.T @ r[active] + weight**2 * x
        damping = np.diag(H)
        converged = True
        while lam < 1e10:
            step = np.linalg.solve(H + lam * np.diag(damping), -grad)
            step *= min(1.0, max_step / max(np.abs(step).max(), 1e-300))
            g_new, r_new, cost_new = penalty(x + step)
            if np.isfinite(cost_new) and cost_new < cost:
                converged = cost - cost_new < 1e-4 * cost
                x, g, r, cost, lam = x + step, g_new, r_new, cost_new, max(lam / 3.0, 1e-9)
                break
            lam *= 4.0
        if converged:
            if weight < 1e-5:
                return None
            weight /= 3.0
            g, r, cost = penalty(x)
            lam = 1e-3
    return x if g.min() >= 0.0 else None


def _polished_turns(problem, x):
    """``sum alpha^2`` decreased by SLSQP from the feasible turns ``x``, kept only if it stays
    feasible.  It sees the constraints within 0.25 of active at ``x`` (a third of them on an
    0.8 m plan: 3x faster, the same optimum)."""
    from scipy.optimize import minimize

    near = problem.constraints(x) < 0.25
    with np.errstate(all="ignore"):
        res = minimize(lambda z: float(z @ z), x, jac=lambda z: 2.0 * z, method="SLSQP",
                       constraints=[{"type": "ineq",
                                     "fun": lambda z: problem.constraints(z)[near],
                                     "jac": lambda z: problem.jacobian(z)[near]}],
                       options={"maxiter": 500, "ftol": 1e-10})
    if (np.all(np.isfinite(res.x)) and res.x @ res.x < x @ x
            and problem.constraints(res.x).min() >= -1e-6):
        return res.x
    return x


def _plan_turns(kin, vertices, fractions, rho0, theta0, q_end_need, *, rho_max, rho_limit,
                d_min, d_max):
    """The upper pad's turns relative to L: one before the first segment (at rest) and one
    per segment (in step with the rolling), all chosen at once.

    With the turns ``alpha``, the pad's angle relative to L is ``theta(t)``, the contact on
    the pad ``rho(t) = rho0 + int R(-theta) u dt`` and the pad's centre ``c_U = q -
    R(theta) rho`` (:class:`_TurnsProblem`).  Minimise ``sum alpha^2`` (the object slips in
    spin on the lower pad by about 1.5 % of the upper pad's turn: measured in the station,
    drake_dxgrip.execution) subject to ``|rho| <= rho_max``, ``d_min <= |c_U| <= d_max`` at
    every sample and, for the final turn, ``|rho_end| >= q_end_need``.

    First the start turn alone (with the pad not turning relative to L, the contact's path
    on the upper pad is nearly the mirror image of the plan's: it fits if it starts in the
    right place).  Else two phases: a feasible point by least squares on the constraints'
    shortfalls (:func:`_feasible_turns`), from the start turn with the largest margin; then
    SLSQP on ``sum alpha^2`` from it, kept if it stays feasible.  SLSQP alone from an
    infeasible start failed on an 0.8 m plan ("inequality constraints incompatible") that
    has feasible turns: a sequential QP's linearised constraints can be inconsistent far
    from the feasible set, a least-squares step always exists.  The constraints are imposed
    at a subset of the samples; where the result fails between them (the offset can dip
    quickly where the pad's centre passes close to L's origin), those samples join the
    constrained ones, with every sample where the centre comes within 3 ``d_min`` of the
    origin, and the solve goes on from there, up to four rounds; the result is the cheapest
    that holds at every sample.
    """
    problem = _TurnsProblem(kin, vertices, fractions, rho0, theta0, q_end_need,
                            rho_max=rho_max, d_min=d_min, d_max=d_max)
    grid = np.radians(np.arange(-180.0, 180.0, 1.0))
    grid = grid[np.argsort(np.abs(grid), kind="stable")]
    x0 = np.zeros(problem.n)
    margins = []
    for a in grid:
        x0[0] = a
        margins.append(problem.constraints(x0).min())
        if margins[-1] >= 0.0 and len(problem.violated_samples(x0)) == 0:
            return x0
    x0[0] = grid[int(np.argmax(margins))]
    x, best, message = x0, None, "no feasible point found by least squares on the " \
        "constraints' shortfalls"
    for rounds in range(1, 5):  # more constrained samples where a result fails between
        problem.add_samples(problem.near_axis_samples(x))
        found = _feasible_turns(problem, x)
        if found is None:
            break
        for candidate in (found, _polished_turns(problem, found)):
            extra = problem.violated_samples(candidate)
            if len(extra) == 0 and (best is None or candidate @ candidate < best @ best):
                best = candidate
        if len(extra) == 0:
            break
        problem.add_samples(np.r_[extra, problem.near_axis_samples(candidate)])
        x = candidate
        message = f"still failing between the constrained samples after {rounds} rounds"
    x = x if best is None else best
    # The solve works with a margin (rho_max is below the pad's radius rho_limit); refuse
    # only what the exact pass would.
    rho, c_U = problem.state(x)
    far, d = np.linalg.norm(rho, axis=1), np.linalg.norm(c_U, axis=1)
    if far.max() > rho_limit or d.min() < 0.5 * d_min or d.max() > d_max + 0.002:
        k = int(np.argmax(far))
        raise PlanningError(
            f"no turns of the upper pad keep its contact within {rho_limit * 1e3:.3g} mm of "
            f"its centre and the offset within [{d_min * 1e3:.3g}, {d_max * 1e3:.3g}] mm "
            f"along this plan ({message}): the contact reaches "
            f"{far[k] * 1e3:.3g} mm "
            f"from it at t = {problem.t[problem.even][k]:.3g} s, the offset spans "
            f"{d.min() * 1e3:.3g} to {d.max() * 1e3:.3g} mm")
    return x


def centrally_symmetric(surface) -> bool:
    """Whether ``surface`` is symmetric about its frame's origin (a sphere, an ellipsoid),
    as :func:`turn_free_constraints` needs."""
    from drake_dxgrip.geometry import Ellipsoid, Sphere

    return isinstance(surface, (Sphere, Ellipsoid))


def turn_free_constraints(surface, X_LO_start, c_U0, *, rho_max: float, d_min: float,
                          d_max: float):
    """The gripper's constraints on a plan that the mapping can follow without turning the
    upper pad relative to L, for a centrally symmetric object (a sphere, an ellipsoid): a
    ``state_constraints`` callback for :func:`drake_dxgrip.planners.rolling_planner.
    plan_rolling`, or ``None`` for any other surface.

    Without turns (``Omega = 0``, ``theta`` constant) ``c_U_dot = v_U(q)``: the upper pad's
    centre moves with the object's material point at ``q``, so ``c_U = c_U0 + int v_q dt``.
    For an object symmetric about its centre ``p`` the upper contact is the lower one's
    antipode, ``q - p = p - c``, so ``v_q = omega x (q - c) = 2 omega x (p - c) = 2 p_dot``
    and, exactly, ``c_U = c_U0 + 2 (p - p0)`` (in-plane parts).  The contact on the upper
    pad follows: ``R(theta) rho = q - c_U = (q0 - c_U0) + (c - c0)`` (with ``q = 2 p - c``),
    so ``|rho| = |c - (c0 + q0 - c_U0)|``.  Both are functions of the state alone, which is
    what the planner's callback sees.  Returned constraints, metres, ``>= 0`` where they hold
    (``c`` the lower contact, ``p`` the object's centre, both in L):

    - ``"upper contact in its pad"``: ``rho_max - |c - (c0 + q0 - c_U0)|``;
    - ``"offset within reach"``: ``d_max - |c_U0 + 2 (p - p0)|``;
    - ``"offset off the lower pad's axis"``: ``|c_U0 + 2 (p - p0)| - d_min``.

    For a sphere (``p`` above ``c``) they are disks of the lower contact, returned as
    :class:`~drake_dxgrip.planners.transcription.ContactDisks` (the offset's values halved),
    which the transcription planner also takes.
    """
    from drake_dxgrip.geometry import Sphere

    if not centrally_symmetric(surface):
        return None
    if isinstance(surface, Sphere):  # the centre above the contact: disks of the contact
        return _turn_free_disks(surface, X_LO_start, c_U0, rho_max=rho_max, d_min=d_min,
                                d_max=d_max)
    R0 = X_LO_start.rotation().matrix()
    p0 = X_LO_start.translation()
    c0 = p0 + R0 @ surface.support_point(-(R0.T @ _Z))
    q0 = p0 + R0 @ surface.support_point(R0.T @ _Z)
    k_rho = c0[:2] + q0[:2] - np.asarray(c_U0, float)
    names = ["upper contact in its pad", "offset within reach",
             "offset off the lower pad's axis"]

    if d_min <= 0.0:
        names = names[:2]

    def constraints(R_PO, p_PO, p_xy):
        centre = np.asarray(c_U0, float) + 2.0 * (np.asarray(p_PO)[:, :2] - p0[:2])
        offset = np.hypot(centre[:, 0], centre[:, 1])
        rho = np.hypot(*(np.asarray(p_xy) - k_rho).T)
        values = [rho_max - rho, d_max - offset] + ([offset - d_min] if d_min > 0.0 else [])
        return names, np.column_stack(values)

    return constraints


def _turn_free_disks(surface, X_LO_start, c_U0, *, rho_max, d_min, d_max):
    """:func:`turn_free_constraints` for a sphere, as disks of the lower contact ``c``: its
    centre is above ``c`` and the upper contact above that, so ``k_rho = 2 c0 - c_U0`` and
    ``|c_U0 + 2 (c - c0)| = 2 |c - (c0 - c_U0 / 2)|``.  The same constraints (the offset's
    values halved, in metres of contact), from the callable
    :class:`~drake_dxgrip.planners.transcription.ContactDisks`, which the transcription
    planner also takes into its program."""
    from drake_dxgrip.planners.transcription import ContactDisks

    c0 = np.asarray(X_LO_start.translation(), float)[:2]
    c_U0 = np.asarray(c_U0, float)
    disks = [("upper contact in its pad", 2.0 * c0 - c_U0, rho_max, True),
             ("offset within reach", c0 - 0.5 * c_U0, 0.5 * d_max, True)]
    if d_min > 0.0:
        disks.append(("offset off the lower pad's axis", c0 - 0.5 * c_U0, 0.5 * d_min, False))
    return ContactDisks(disks)


def _upper_pad_centres(t, q, v_q, Omega, c_U0):
    """The upper pad's centre at the even samples: ``c_U_dot = v_q - Omega z x (q - c_U)``
    (no slip at the upper contact ``q``, the pad turning at ``Omega``) integrated by RK4
    over sample pairs, each odd sample the midpoint (fourth order in the step)."""
    Y = np.zeros((len(t[::2]), 2))
    Y[0] = c_U0

    def f(m, y):
        return v_q[m] - Omega[m] * _perp(q[m] - y)

    for j, k in enumerate(range(0, len(t) - 1, 2)):
        h = t[k + 2] - t[k]
        k1 = f(k, Y[j])
        k2 = f(k + 1, Y[j] + 0.5 * h * k1)
        k3 = f(k + 1, Y[j] + 0.5 * h * k2)
        k4 = f(k + 2, Y[j] + h * k3)
        Y[j + 1] = Y[j] + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return Y


#: The jaw offset the mapping keeps (m): off the lower pad's axis, where the lower pad's rate
#: grows as 1 / offset, and within the linkage's reach.
MIN_OFFSET, MAX_OFFSET = 0.001, 0.028


def map_plan(surface, X_LO_start, plane_path, *, offset0: float, lower_pad0: float = 0.0,
             upper_pad0: float = 0.0, speed: float = 0.02, step: float = 1e-4,
             turn_rate: float = 2.0, upper_pad_radius: float = 0.018,
             min_offset: float = MIN_OFFSET, max_offset: float = MAX_OFFSET,
             final_lower_pad: float | None = None,
             final_turn_room: bool = True) -> PadTrajectories:
    """Map a rolling plan (its polyline ``plane_path`` in L, from ``X_LO_start``) onto the
    gripper's offset and pad angles, from the offset ``offset0`` and pad angles
    ``lower_pad0``, ``upper_pad0`` (see the module docstring).  ``offset0`` may be negative
    (where an earlier mapping took the offset through 0): the commands continue from it
    without a jump.

    Each segment of the polyline is rolled at up to ``speed`` m/s of contact speed
    (smoothstep: at rest at the vertices).  The upper pad turns relative to L (the hard
    finger's free spin about the upper contact) as little as keeps the contact within
    ``upper_pad_radius`` of its centre and the offset within ``[min_offset, max_offset]``
    (the lower pad's rate grows as 1 / offset near 0): once at rest before the first segment
    (at ``turn_rate`` rad/s, nominally) and in step with the rolling of each segment, all the
    turns chosen at once (module docstring).  :func:`time_scale` then times the result.

    ``final_lower_pad`` (rad, optional) appends the *final turn*: the object, at rest on the
    lower pad, turns with it about the pad normal until the lower pad's angle is
    ``final_lower_pad`` (to the nearest multiple of 2 pi), the upper pad spinning about the
    upper contact.  It changes ``R_GO`` by a rotation about G's z without any rolling.  With
    ``final_turn_room`` (the default) the turns leave the upper pad's centre farther from the
    upper contact than the lower pad's axis is, so that the final turn could take the lower
    pad anywhere (its circle about the contact encloses the axis); without it they do not
    (that can cost radians of turns where the upper contact ends off the axis), and the
    final turn goes the short way to ``final_lower_pad`` if it can without the offset
    falling below ``min_offset``; if it cannot, the mapping is made with the room after all.
    Corrections that end a few degrees from the lower pad's angle need no room
    (drake_dxgrip.execution, closed loop).

    Raises :class:`PlanningError` if the upper contact would leave the upper pad (where and
    when), or the offset pass through 0.
    """
    # The turns are chosen with the contact within a margin of the radius (the optimisation's
    # Simpson propagation against the exact pass's RK4); where the exact pass still finds it
    # beyond, the turns are chosen again with the contact kept closer to the centre.
    error = None
    rooms = [True] if final_turn_room or final_lower_pad is None else [False, True]
    for room in rooms:
        for margin in _RHO_MARGINS:
            try:
                return _map_plan(surface, X_LO_start, plane_path, offset0=offset0,
                                 lower_pad0=lower_pad0, upper_pad0=upper_pad0, speed=speed,
                                 step=step, turn_rate=turn_rate,
                                 upper_pad_radius=upper_pad_radius, min_offset=min_offset,
                                 max_offset=max_offset, final_lower_pad=final_lower_pad,
                                 rho_margin=margin, room=room)
            except _UpperContactOffPad as exc:
                error = exc
            except _NoShortFinalTurn as exc:
                error = exc
                break
    raise error


#: The fractions of the upper pad's radius the turns keep the contact within, tried in turn.
_RHO_MARGINS = (0.97, 0.93, 0.89)


class _UpperContactOffPad(PlanningError):
    """The exact pass found the upper contact beyond the pad's radius."""


class _NoShortFinalTurn(PlanningError):
    """Without room for it, the final turn cannot reach the lower pad's angle."""


def _map_plan(surface, X_LO_start, plane_path, *, offset0, lower_pad0, upper_pad0, speed, step,
              turn_rate, upper_pad_radius, min_offset, max_offset, final_lower_pad,
              rho_margin, room) -> PadTrajectories:
    if not abs(offset0) > 0.0:
        raise PlanningError(f"the initial offset must not be 0 (m), got {offset0!r}: at 0 "
                            "the lower pad's angle is undetermined")
    kin = plan_kinematics(surface, X_LO_start, plane_path, speed=speed, step=step)
    t_all = kin.t
    # Segment boundaries (the vertices): where the plane speed is 0.
    speed_k = np.linalg.norm(kin.c_dot[:, :2], axis=1)
    vertices = [0] + [k for k in range(1, len(t_all) - 1)
                      if speed_k[k] == 0.0] + [len(t_all) - 1]
    c_U = _rot2(-lower_pad0, np.array([offset0, 0.0]))
    theta = upper_pad0 - lower_pad0
    T_, C_, CD_, TH_, OM_, K_, phases = [], [], [], [], [], [], []
    t_now = 0.0

    def add(t_local, cU, cdot, th, om, idx, kind):
        nonlocal t_now
        n0 = sum(len(x) for x in T_)
        T_.append(t_now + t_local)
        C_.append(cU)
        CD_.append(cdot)
        TH_.append(th)
        OM_.append(om)
        K_.append(idx)
        phases.append((max(n0 - 1, 0), n0 + len(t_local) - 1, kind))
        t_now = float(T_[-1][-1])

    def turn(alpha, k, q0):
        nonlocal c_U, theta
        T = 1.5 * abs(alpha) / turn_rate
        r0 = c_U - q0
        n = 2 * max(1, int(np.ceil(abs(alpha) * max(np.linalg.norm(r0), 1e-3) / step / 2.0)))
        tau = np.linspace(0.0, 1.0, n + 1)[1:]
        a = alpha * (3.0 * tau**2 - 2.0 * tau**3)
        om = alpha * (6.0 * tau - 6.0 * tau**2) / T
        cU = q0 + _rot2(a, r0)
        add(tau * T, cU, om[:, None] * _perp(cU - q0), theta + a, om,
            np.full(len(tau), k), "turn")
        c_U, theta = cU[-1].copy(), float(theta + alpha)

    add(np.zeros(1), c_U[None], np.zeros((1, 2)), np.array([theta]), np.zeros(1),
        np.zeros(1, int), "start")
    phases.clear()
    fractions = _segment_fractions(kin, vertices)
    need = (np.linalg.norm(kin.q_L[-1, :2]) + 0.003) if final_lower_pad is not None and room \
        else 0.0
    alphas = _plan_turns(kin, vertices, fractions, _rot2(-theta, kin.q_L[0, :2] - c_U), theta,
                         need, rho_max=rho_margin * upper_pad_radius,
                         rho_limit=upper_pad_radius, d_min=min_offset,
                         d_max=max_offset)
    if abs(alphas[0]) > np.radians(0.1):
        turn(float(alphas[0]), 0, kin.q_L[0, :2])
    for (a, b), (frac, rate), alpha in zip(zip(vertices[:-1], vertices[1:]), fractions,
                                           alphas[1:]):
        idx = np.arange(a, b + 1)
        q, v_q, t_seg = kin.q_L[idx, :2], kin.v_q[idx, :2], t_all[idx]
        ev = slice(None, None, 2)
        Om = alpha * rate
        Y = _upper_pad_centres(t_seg, q, v_q, Om, c_U)
        cdot = v_q[ev] - Om[ev, None] * _perp(q[ev] - Y)
        add(t_seg[ev][1:] - t_seg[0], Y[1:], cdot[1:], theta + alpha * frac[ev][1:],
            Om[ev][1:], idx[ev][1:], "roll")
        c_U, theta = Y[-1].copy(), float(theta + alpha)
    if final_lower_pad is not None:
        q0 = kin.q_L[-1, :2]
        d, phi = _offset_and_lower_pad(np.vstack(C_), lower_pad0, offset0)
        alpha = (_final_turn(q0, c_U, phi[-1], float(final_lower_pad), np.sign(d[-1])) if room
                 else _short_final_turn(q0, c_U, phi[-1], float(final_lower_pad),
                                        np.sign(d[-1]), min_offset))
        if abs(alpha) > 1e-9:
            turn(alpha, len(t_all) - 1, q0)
    t = np.concatenate(T_)
    c_U, c_dot = np.vstack(C_), np.vstack(CD_)
    theta, Om, K = np.concatenate(TH_), np.concatenate(OM_), np.concatenate(K_)
    kin_t = _resampled(kin, K, t)
    d, phi = _offset_and_lower_pad(c_U, lower_pad0, offset0)
    if np.abs(d).min() < 1e-6:
        k = int(np.argmin(np.abs(d)))
        raise PlanningError(f"the offset passes through 0 (|d| = {abs(d[k]):.2e} m at "
                            f"t = {t[k]:.3g} s), where the lower pad's angle is undetermined")
    e = np.column_stack([np.cos(phi), -np.sin(phi)])
    e_perp = np.column_stack([np.sin(phi), np.cos(phi)])
    d_dot = np.sum(c_dot * e, axis=1)
    phi_dot = -np.sum(c_dot * e_perp, axis=1) / d
    rho = _rot2(-theta, kin_t.q_L[:, :2] - c_U)
    far = np.linalg.norm(rho, axis=1)
    if far.max() > upper_pad_radius:
        k = int(np.argmax(far))
        raise _UpperContactOffPad(
            f"the plan needs the upper contact {far[k] * 1e3:.3g} mm from the upper pad's "
            f"centre at t = {t[k]:.3g} s (contact at {np.round(kin_t.q_L[k, :2] * 1e3, 2).tolist()}"
            f" mm in L), beyond its {upper_pad_radius * 1e3:.3g} mm")
    return _trajectories(t, d, d_dot, phi, phi_dot, theta + phi, Om + phi_dot,
                         kin_t.q_L[:, 2], kin_t.q_dot[:, 2], rho, c_U, kin_t, phases)


def _trajectories(t, d, d_dot, phi, phi_dot, phi_U, phi_U_dot, sep, sep_dot, rho, c_U, kin,
                  phases):
    def hermite(y, ydot):
        return PiecewisePolynomial.CubicHermite(t, y[None, :], ydot[None, :])

    return PadTrajectories(hermite(d, d_dot), hermite(phi, phi_dot), hermite(phi_U, phi_U_dot),
                           hermite(sep, sep_dot), t, rho, c_U, kin, phases)


def _resampled(kin: PlanKinematics, K, t) -> PlanKinematics:
    """``kin`` at the sample indices ``K`` (repeated during turns, at rest there), at times
    ``t``."""
    rest = np.r_[False, K[1:] == K[:-1]]

    def take(a):
        out = a[K].copy()
        out[rest] = 0.0
        return out

    return PlanKinematics(t, kin.R_LO[K], kin.p_LO[K], kin.c_L[K], kin.q_L[K], take(kin.c_dot),
                          take(kin.omega_L), take(kin.v_q), take(kin.q_dot))


def _offset_and_lower_pad(c_U, lower_pad0, offset0):
    """The signed offset ``d`` and a continuous lower pad angle ``phi`` with
    ``c_U = R(-phi) [d, 0]`` (rows of ``c_U``), ``phi[0]`` and ``d[0]`` the start
    (``lower_pad0``, ``offset0``): ``d`` changes sign, rather than ``phi`` jumping by pi, where
    ``c_U`` passes through 0."""
    d = np.hypot(c_U[:, 0], c_U[:, 1])
    phi = np.arctan2(-c_U[:, 1], c_U[:, 0])
    phi[0], d[0] = lower_pad0, offset0
    for k in range(1, len(c_U)):
        base = np.arctan2(-c_U[k, 1], c_U[k, 0])
        m = np.round((phi[k - 1] - base) / np.pi)
        phi[k], d[k] = base + m * np.pi, d[k] if m % 2 == 0 else -d[k]
    return d, phi


def _short_final_turn(q, c_U0, phi0, phi_goal, sign, min_offset):
    """The least turn ``alpha`` of the upper pad about the upper contact ``q`` (in L) that
    brings the lower pad's angle from ``phi0`` to ``phi_goal`` (mod 2 pi) with the upper pad's
    centre never nearer the lower pad's axis than ``min_offset`` on the way."""
    from scipy.optimize import brentq

    r0 = c_U0 - q
    goal = phi_goal + 2.0 * np.pi * np.round((phi0 - phi_goal) / (2.0 * np.pi))

    def centre(alpha):
        return q + _rot2(np.asarray(alpha, float), r0)

    def phi_of(alpha):
        c = centre(alpha)
        return np.arctan2(-c[..., 1], c[..., 0]) + (0.0 if sign > 0 else np.pi)

    best = None
    for direction in (1.0, -1.0):
        alphas = direction * np.linspace(0.0, np.pi, 3001)
        c = centre(alphas)
        clear = np.hypot(c[:, 0], c[:, 1]) >= min_offset
        n_clear = len(alphas) if clear.all() else int(np.argmin(clear))
        phis = np.unwrap(phi_of(alphas[:n_clear]))
        phis += phi0 - phis[0]
        hit = np.flatnonzero(np.diff(np.sign(phis - goal)) != 0)
        if len(hit) == 0:
            continue
        a0, a1 = alphas[hit[0]], alphas[hit[0] + 1]
        p0 = phis[hit[0]]

        def f(alpha, p0=p0, a0=a0):
            value = phi_of(alpha)
            return value + 2.0 * np.pi * np.round((p0 - value) / (2.0 * np.pi)) - goal

        alpha = float(brentq(f, min(a0, a1), max(a0, a1), xtol=1e-14))
        if best is None or abs(alpha) < abs(best):
            best = alpha
    if best is None:
        raise _NoShortFinalTurn(
            f"the final turn cannot take the lower pad from {phi0:.3g} to {phi_goal:.3g} rad "
            f"without its room (the upper contact {np.linalg.norm(q) * 1e3:.3g} mm from the "
            f"lower pad's axis, the upper pad's centre {np.linalg.norm(r0) * 1e3:.3g} mm from "
            "the contact)")
    return best


def _final_turn(q, c_U0, phi0, phi_goal, sign):
    """The turn ``alpha`` of the upper pad about the upper contact ``q`` (in L, the object at
    rest) that brings the lower pad's angle from ``phi0`` to ``phi_goal`` (mod 2 pi)."""
    r0 = c_U0 - q
    if np.linalg.norm(q) >= np.linalg.norm(r0) - 1e-3:
        raise PlanningError(
            f"cannot turn the lower pad at the end of the plan: the upper contact is "
            f"{np.linalg.norm(q) * 1e3:.3g} mm from the lower pad's axis and the upper pad's "
            f"centre {np.linalg.norm(r0) * 1e3:.3g} mm from the contact; turning about the "
            "contact would take the offset through 0")

    def phi_of(alpha):
        c = q + _rot2(alpha, r0)
        return np.arctan2(-c[..., 1], c[..., 0]) + (0.0 if sign > 0 else np.pi)

    # The circle encloses L's origin: phi(alpha) falls by exactly 2 pi per turn of alpha.
    alphas = np.linspace(-3.0 * np.pi, 3.0 * np.pi, 6001)
    phis = np.unwrap(phi_of(alphas))
    phis += phi0 - np.interp(0.0, alphas, phis)
    goal = phi_goal + 2.0 * np.pi * np.round((phi0 - phi_goal) / (2.0 * np.pi))
    lo = int(np.searchsorted(-phis, -goal))
    a0, a1 = alphas[max(lo - 1, 0)], alphas[min(lo, len(alphas) - 1)]
    from scipy.optimize import brentq

    def f(alpha):
        value = phi_of(alpha)
        near = np.interp(alpha, alphas, phis)
        return value + 2.0 * np.pi * np.round((near - value) / (2.0 * np.pi)) - goal

    return float(brentq(f, a0, a1, xtol=1e-14)) if a0 != a1 else float(a0)


#: Limits of the time scaling: the model's velocity limits (cranks 3 rad/s, pads 20 rad/s in
#: models/dxgrip2.sdf) and these accelerations (rad/s^2).
CRANK_ACCELERATION = 30.0
PAD_ACCELERATION = 200.0
#: The upper pad's largest spin rate relative to the object (rad/s): the object slips in spin on
#: the lower pad by about 1.5 % of that spin at up to 3 rad/s, 8.5 % at 10 rad/s (measured in
#: the station: tests/test_execution.py).
RELATIVE_SPIN_RATE = 2.0


@functools.cache
def _gripper_plant():
    """The gripper alone, flange welded to the world, continuous time: its six positions are
    (upper crank, upper jaw, upper pad, lower crank, lower jaw, lower pad).  Parsed once
    (it is read, never changed: :func:`time_scale` reads its velocity limits)."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    from drake_dxgrip.gripper import MODEL_URL, PACKAGE_NAME
    from drake_dxgrip.resources import models_root

    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    parser.package_map().Add(PACKAGE_NAME, str(models_root()))
    (model,) = parser.AddModels(url=MODEL_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetBodyByName("flange", model).body_frame())
    plant.Finalize()
    return plant


def joint_path(traj: PadTrajectories):
    """The gripper plant's positions at the trajectories' samples: cranks from (separation,
    offset) (:func:`drake_dxgrip.gripper.crank_angles_for`; the separation fed forward is the
    object's width), jaws ``-crank`` (the parallelograms), lower pad ``phi_L``, upper pad
    ``-phi_U`` (the upper side is built turned by pi about x).  Returns ``(times, Q (6, n))``."""
    from drake_dxgrip.gripper import crank_angles_for

    times = traj.times
    sep = traj.separation.vector_values(times)[0]
    d = traj.offset.vector_values(times)[0]
    Q = np.zeros((6, len(times)))
    for k in range(len(times)):
        q_u, q_l = crank_angles_for(float(sep[k]), float(d[k]))
        Q[:3, k] = [q_u, -q_u, 0.0]
        Q[3:5, k] = [q_l, -q_l]
    Q[2] = -traj.upper_pad.vector_values(times)[0]
    Q[5] = traj.lower_pad.vector_values(times)[0]
    return times, Q


def time_scale(traj: PadTrajectories, *, crank_acceleration: float = CRANK_ACCELERATION,
               pad_acceleration: float = PAD_ACCELERATION,
               max_contact_speed: float = 0.05,
               relative_spin_rate: float = RELATIVE_SPIN_RATE) -> PadTrajectories:
    """The same path, re-timed as fast as every joint's velocity limit (the model's) and
    acceleration limit (these), the contact speed ``max_contact_speed`` (m/s) and the upper
    pad's spin relative to the object ``relative_spin_rate`` (rad/s) allow: a time-optimal
    path parameterization (TOPP-RA: Pham and Pham, IEEE T-RO 2018) of the joint path.

    The path parameter is the mapping's own time ``s`` (the samples ``traj.times``), in which
    the path is continuously differentiable: every phase (a roll or a turn) starts and ends
    at rest (``q'(s) = 0``), so the joints stop at the plan's vertices whatever ``s_dot`` is
    there, and the plan's changes of direction need no special case.  With ``x = s_dot^2``
    and ``u = s_ddot`` every limit is linear at each sample: ``|q'_j| sqrt(x) <= v_j``
    (likewise the contact speed and the relative spin rate, linear combinations of the
    path's derivatives) and ``|q''_j x + q'_j u| <= a_j``; and ``x`` changes by ``2 u ds``
    between samples.  A backward pass bounds the largest ``x`` at each sample from which the
    rest of the path can still meet the limits; a forward pass takes the largest ``u``
    within them.  Each sample's admissible set is an interval found in closed form, so the
    passes are exact for these constraints (velocities by differences of the joint path,
    accelerations by differences of them, within each phase).

    (Drake's ``Toppra`` solves the same problem but only for limits on the plant's own joint
    velocities, accelerations and torques or on frames' velocities in the world: the contact
    speed and the pads' relative spin are neither.)
    """
    plant = _gripper_plant()
    v_max = plant.GetVelocityUpperLimits()[[0, 2, 3, 5]]
    a_max = np.array([crank_acceleration, pad_acceleration] * 2)
    times, Q = joint_path(traj)
    Q = Q[[0, 2, 3, 5]]
    speed = np.linalg.norm(traj.kinematics.c_dot[:, :2], axis=1)
    n = len(times)
    hi = np.full(n, np.inf)  # the largest x at each sample, by the limits at that sample
    # Per stage k (samples k -> k + 1, in one phase): u within [-a + b x, a + b x] for every
    # joint at both ends of the stage (TOPP-RA's interpolation discretization: at k + 1 the
    # state is x + 2 u ds); a = inf where a joint is at rest on the path (its bound is on x).
    rows = 8
    lim = np.concatenate([a_max, a_max])[:, None]
    a, b = np.full((n, rows), np.inf), np.zeros((n, rows))
    ds = np.diff(times)
    for first, last, _kind in traj.phases:
        sl = slice(first, last + 1)
        order = 2 if last - first >= 2 else 1
        qp = np.gradient(Q[:, sl], times[sl], axis=1, edge_order=order)
        qpp = np.gradient(qp, times[sl], axis=1, edge_order=order)
        rates = np.vstack([np.abs(qp) / v_max[:, None],
                           np.abs(qp[1] + qp[3]) / relative_spin_rate,
                           speed[sl] / max_contact_speed]).max(axis=0)
        with np.errstate(divide="ignore"):
            hi[sl] = np.minimum(hi[sl], 1.0 / rates**2)
        # Coefficients (of u, of x) of each joint's acceleration at the stage's two ends.
        two_ds = 2.0 * ds[first:last]
        cu = np.vstack([qp[:, :-1], qp[:, 1:] + two_ds * qpp[:, 1:]])
        cx = np.vstack([qpp[:, :-1], qpp[:, 1:]])
        moving = np.abs(cu) > 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            stages = slice(first, last)  # the phase's stages: its samples but the last
            hi[stages] = np.minimum(hi[stages],
                                    np.where(moving, np.inf, lim / np.abs(cx)).min(axis=0))
            a[stages] = np.where(moving, lim / np.abs(cu), np.inf).T
            b[stages] = np.where(moving, -cx / cu, 0.0).T
    two = np.append(2.0 * ds, np.inf)
    # The limits' bounds on x that do not depend on the next sample: every lower bound on u
    # below every upper one, and u >= -x / (2 ds) (x stays >= 0) below every upper bound.
    with np.errstate(invalid="ignore", divide="ignore"):
        for j in range(rows):
            for i in range(rows):
                coef = b[:, j] - b[:, i]
                hi = np.minimum(hi, np.where(coef > 0.0, (a[:, i] + a[:, j]) / coef, np.inf))
            coef = -1.0 / two - b[:, j]
            hi = np.minimum(hi, np.where(coef > 0.0, a[:, j] / coef, np.inf))
    hi = np.maximum(hi, 0.0)
    # Backward: the largest x at sample k from which x_{k+1} = x_k + 2 u ds <= K[k + 1] with
    # an admissible u (the joints' lower bounds on u are the binding ones).
    K = np.empty(n)
    K[-1] = hi[-1]
    c_lo = b + 1.0 / two[:, None]
    for k in range(n - 2, -1, -1):
        bound = hi[k]
        for j in range(rows):
            if c_lo[k, j] > 0.0 and np.isfinite(a[k, j]):
                bound = min(bound, (K[k + 1] / two[k] + a[k, j]) / c_lo[k, j])
        K[k] = max(bound, 0.0)
    # Forward: the largest admissible u at every sample, from rest.
    x = np.zeros(n)
    for k in range(n - 1):
        u = min(float(np.min(a[k] + b[k] * x[k])), (K[k + 1] - x[k]) / two[k])
        x[k + 1] = min(max(x[k] + two[k] * u, 0.0), K[k + 1])
    root = np.sqrt(x)
    dt = 2.0 * ds / (root[:-1] + root[1:])
    if not np.all(np.isfinite(dt)):
        k = int(np.argmin(np.isfinite(dt)))
        raise PlanningError(f"the time scaling stops the path at s = {times[k]:.4g} s (no "
                            "admissible speed there)")
    new_t = times[0] + np.concatenate([[0.0], np.cumsum(dt)])
    scale = root  # d s / d t at each sample

    def rescaled(pp):
        y = pp.vector_values(times)[0]
        dy = np.array([float(pp.EvalDerivative(t, 1)[0, 0]) for t in times]) * scale
        return y, dy

    kin = traj.kinematics
    kin = PlanKinematics(new_t, kin.R_LO, kin.p_LO, kin.c_L, kin.q_L, kin.c_dot * scale[:, None],
                         kin.omega_L * scale[:, None], kin.v_q * scale[:, None],
                         kin.q_dot * scale[:, None])
    d, d_dot = rescaled(traj.offset)
    phi, phi_dot = rescaled(traj.lower_pad)
    phi_U, phi_U_dot = rescaled(traj.upper_pad)
    sep, sep_dot = rescaled(traj.separation)
    return _trajectories(new_t, d, d_dot, phi, phi_dot, phi_U, phi_U_dot, sep, sep_dot,
                         traj.contact_on_upper_pad, traj.upper_pad_centre_L, kin, traj.phases)
