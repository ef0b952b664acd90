"""The exploration gait: how the jaws and pads move for the contacts to sweep the object.

While both pads turn together the object only rolls relative to the lower (soft-finger) pad,
driven by the upper pad's translation relative to it, ``Delta = Rot(-phi) (d, 0)`` (``d`` the
jaw offset, ``phi`` the pad angle); for a sphere the lower contact sits at ``Delta / 2``, so the
pad radius bounds the path.  Within that disk the contact on the object gets far only through
holonomy.  A figure-eight of two circular lobes of radius ``a`` through the pad centre,
traversed with opposite senses, has no net turn about the pad normal (the lobes' holonomies
cancel) and a net rotation about an axis in the pad plane (to second order ``~ a^3 / r^2``), so
repeated figure-eights roll the object steadily about that axis and the contacts sweep a band
around a great circle; between figure-eights the contacts are at the pad centres
(``Delta = 0``), where turning both pads turns the grasp rigidly and re-orients the next sweep
at no rolling cost.  Random smooth paths inside the disk gain little: their loops' holonomies
nearly cancel.  What the gait cannot do (vertices and developable parts, the paper's Fig. 16
``cone_sphere``) and the figures are in the README and ``benchmarks/bench_exploration.py``.

:class:`ExplorationController` drives the station's external jaw offset and pad inputs with
this gait.  It knows nothing of the object: the tactile centroids give the contacts, whose
offset from a sphere's symmetric placement is estimated on line and added to ``Delta``, so that
both contacts stay near the pads' centres.  The sweeps' orientations carry seeded jitter.

Units are SI (metres, radians, seconds).  Frames: ``F`` the flange (x the offset direction, z
the lower pad's normal), ``P`` the lower pad's turned frame (``R_FP = Rz(phi)``).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_dxgrip.errors import ExplorationError
from drake_dxgrip.geometry.rotations import rot2
from drake_dxgrip.gripper import SIDES, dxgrip_geometry

# Layout of the controller's discrete state.
_PHASE, _S, _K, _THETA, _PHI, _D, _BIAS, _TARGET, _PATH, _T0, _THETA0 = (
    0, 1, 2, 3, 4, 5, slice(6, 8), 8, slice(9, 11), 11, 12)
_NX = 13
_WAIT, _TURN, _LOOP = 0.0, 1.0, 2.0


def figure_eight(s: float, lobe_radius: float):
    """Point and unit tangent of the figure-eight at arc length ``s`` from its start.

    Lobe one is the circle of radius ``a`` through the origin centred at ``(a, 0)`` traversed
    clockwise, lobe two its mirror image in the y axis, counter-clockwise; both leave the origin
    heading along +y, so the curve is C1 there.  Length ``4 pi a``; ``s`` is clipped to it.

    Returns
    -------
    p : (2,) float, metres
    tangent : (2,) float
    """
    a = float(lobe_radius)
    s = min(max(float(s), 0.0), 4.0 * math.pi * a)
    sign = 1.0 if s < 2.0 * math.pi * a else -1.0
    t = (s if sign > 0 else s - 2.0 * math.pi * a) / a
    p = np.array([sign * a * (1.0 - math.cos(t)), a * math.sin(t)])
    tangent = np.array([sign * math.sin(t), math.cos(t)])
    return p, tangent


def offset_and_angle(Delta_P, phi_previous: float):
    """Jaw offset ``d`` and pad angle ``phi`` with ``Rot(-phi) (d, 0) = Delta_P``.

    ``phi`` is chosen among the solutions ``-atan2(Delta_y, Delta_x) + n pi`` nearest to
    ``phi_previous`` (so that the pads turn continuously and ``d`` changes sign instead when
    the path crosses the pad centre); at ``Delta = 0`` it stays at ``phi_previous``.
    """
    dx, dy = float(Delta_P[0]), float(Delta_P[1])
    if math.hypot(dx, dy) < 1e-9:
        return 0.0, float(phi_previous)
    base = -math.atan2(dy, dx)
    n = round((phi_previous - base) / math.pi)
    phi = base + n * math.pi
    d = dx * math.cos(phi) - dy * math.sin(phi)
    return d, phi


def _clip(value: float, low: float, high: float) -> float:
    """``value`` within ``[low, high]`` (``numpy.clip`` costs microseconds on a scalar)."""
    return float(min(max(value, low), high))


class ExplorationController(LeafSystem):
    """Closed-loop exploration by figure-eight sweeps (see the module docstring).

    .. pydrake_system::

        name: ExplorationController
        input_ports:
        - upper_centroid_S
        - lower_centroid_S
        - sweep_orientation (optional)
        output_ports:
        - offset
        - pad_angles
        - pad_rates
        - path_point_P

    ``{upper,lower}_centroid_S`` (3,): the tactile centroids in the sensor frames (metres,
    NaN without contact).  The sensors are fixed to the jaws: the lower one's x and y are the
    flange's, the upper one's are ``(x, -y)`` (it faces down), and both origins lie on their
    pad's axis.  ``offset`` (1,) m and ``pad_angles`` (2,) rad (both pads equal, about the
    flange's z axis), ``pad_rates`` (2,) rad/s: the station's ``jaw.*`` inputs.
    ``path_point_P`` (2,): the desired contact offset ``p`` in the lower pad's frame, metres.

    Before ``start_time`` (the grasp closing and settling) it commands offset 0 and pads still.
    Then, for each figure-eight ``k``: the pads turn (with ``Delta = 0``) to the orientation
    ``theta_k``, and the figure-eight is traversed at ``speed`` (the contact's speed on the
    lower pad; the first second ramps up).  ``theta_k = theta_0 + (k // loops_per_sweep) pi/2 +
    jitter``, with ``theta_0`` and the jitter (standard deviation ``jitter``) drawn from
    generators keyed by ``(seed, k)`` (nothing random is kept in the Context).  If
    ``sweep_orientation`` (1,) rad is connected, it is evaluated as each figure-eight but the
    first begins, and where it is finite it is ``theta_k`` instead (the figure-eights directed
    by a planner: :class:`~drake_dxgrip.systems.sweep_planner.SweepPlanner`).

    Each period the contacts measured in the lower pad's frame give ``q = (c_lower - c_upper) /
    2`` (each relative to its own pad axis; ``q = Delta / 2`` for a sphere) and the object's
    asymmetry ``s = Delta - 2 q``, low-pass filtered over ``bias_time_constant``; the command
    is ``Delta = 2 p + s``, which keeps the contacts at ``p`` and ``p - s`` about their pads'
    axes as for a sphere.

    Parameters
    ----------
    period : float
        Seconds.
    seed : int
    start_time : float
        Seconds.
    speed : float
        m/s (the jaw offset then moves at up to twice this).
    sweep_radius : float
        Largest contact excursion from a pad's centre along the path, metres (the figure-eight
        spans ``2 * sweep_radius``; lobe radius ``sweep_radius / 2``).
    loops_per_sweep : int
    jitter : float
        Radians.
    turn_rate : float
        Largest pad rate, rad/s (re-orienting, and near the centre).
    turn_acceleration : float
        Largest change of the pad rate, rad/s^2: the grasp's torsional friction has to turn
        the object with the pads, and the reconstructor assumes it does without slip.
    bias_time_constant : float
        Seconds.
    max_offset : float
        Saturation of the offset command, metres (the jaws' reach at the grasp separations
        of the objects it fits; at least ``2 * sweep_radius``).
    pad_radius : float, optional
        Metres (the model's by default): ``sweep_radius`` must be smaller.
    """

    def __init__(self, *, period: float = 3e-3, seed: int = 0, start_time: float = 0.6,
                 speed: float = 0.05, sweep_radius: float = 0.015, loops_per_sweep: int = 12,
                 jitter: float = math.radians(10.0), turn_rate: float = 8.0,
                 turn_acceleration: float = 200.0,
                 bias_time_constant: float = 0.1, max_offset: float = 0.034,
                 pad_radius: float | None = None):
        super().__init__()
        radius = dxgrip_geometry().pad_radius if pad_radius is None else float(pad_radius)
        checks = [(period > 0, f"period {period} s must be positive"),
                  (speed > 0, f"speed {speed} m/s must be positive"),
                  (0 < sweep_radius < radius,
                   f"sweep_radius {sweep_radius} m must lie in (0, pad radius {radius} m)"),
                  (int(loops_per_sweep) >= 1, f"loops_per_sweep {loops_per_sweep} must be >= 1"),
                  (turn_rate > 0, f"turn_rate {turn_rate} rad/s must be positive"),
                  (turn_acceleration > 0,
                   f"turn_acceleration {turn_acceleration} rad/s^2 must be positive"),
                  (bias_time_constant > 0,
                   f"bias_time_constant {bias_time_constant} s must be positive"),
                  (jitter >= 0, f"jitter {jitter} rad must be >= 0"),
                  (max_offset >= 2 * sweep_radius,
                   f"max_offset {max_offset} m must be at least 2 * sweep_radius "
                   f"({2 * sweep_radius} m)")]
        for ok, message in checks:
            if not ok:
                raise ExplorationError(message)
        self._period, self._start = float(period), float(start_time)
        self._speed, self._a = float(speed), 0.5 * float(sweep_radius)
        self._loops_per_sweep = int(loops_per_sweep)
        self._jitter, self._turn_rate = float(jitter), float(turn_rate)
        self._turn_acceleration = float(turn_acceleration)
        self._tau = float(bias_time_constant)
        self._max_offset = float(max_offset)
        self._seed = int(seed)
        self._ports = [self.DeclareVectorInputPort(f"{s}_centroid_S", 3) for s in SIDES]
        self._orientation_port = self.DeclareVectorInputPort("sweep_orientation", 1)
        x0 = np.zeros(_NX)
        x0[_T0] = np.nan
        self._x = self.DeclareDiscreteState(x0)
        self._rate = self.DeclareDiscreteState(1)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        ticket = {self.xd_ticket()}
        self.DeclareVectorOutputPort(
            "offset", 1, lambda c, o: o.SetFromVector([self._xv(c)[_D]]),
            prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "pad_angles", 2, lambda c, o: o.SetFromVector([self._xv(c)[_PHI]] * 2),
            prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "pad_rates", 2,
            lambda c, o: o.SetFromVector([c.get_discrete_state(self._rate).value()[0]] * 2),
            prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "path_point_P", 2, lambda c, o: o.SetFromVector(self._xv(c)[_PATH]),
            prerequisites_of_calc=ticket)

    def _xv(self, context) -> np.ndarray:
        return context.get_discrete_state(self._x).value()

    @property
    def loop_length(self) -> float:
        """Path length of one figure-eight, metres."""
        return 4.0 * math.pi * self._a

    def _random(self, k: int) -> np.random.Generator:
        # Figure-eight k's draws: keyed by (seed, k), so nothing random lives in the Context
        # (a generator there would be deep-copied at every update).
        return np.random.default_rng([self._seed, k])

    def _next_theta(self, context, k: int, theta0: float) -> float:
        if self._orientation_port.HasValue(context):
            chosen = float(self._orientation_port.Eval(context)[0])
            if math.isfinite(chosen):
                return chosen
        return (theta0 + (k // self._loops_per_sweep) * 0.5 * math.pi
                + self._jitter * float(self._random(k).normal()))

    @staticmethod
    def _phi_for(theta: float, phi_previous: float) -> float:
        # Leaving the centre along the figure-eight's tangent R(theta) (0, 1): the pad angle
        # at which Delta points that way (or opposite), nearest the present one.
        _, phi = offset_and_angle(rot2(theta) @ np.array([0.0, 1.0]), phi_previous)
        return phi

    def _update(self, context, state):
        t = context.get_time()
        if t < self._start - 1e-12:
            return
        x = self._xv(context).copy()
        dt = self._period
        phi_old = x[_PHI]
        if x[_PHASE] == _WAIT:
            x[_T0] = t
            x[_THETA0] = x[_THETA] = float(self._random(0).uniform(0.0, 2.0 * math.pi))
            x[_TARGET] = self._phi_for(x[_THETA], phi_old)
            x[_PHASE], x[_K] = _TURN, 0.0
        # The object's asymmetry h (both contacts seen), in the lower pad's frame.
        c_l, c_u = self._ports[1].Eval(context), self._ports[0].Eval(context)
        R_PF = rot2(-phi_old)
        if np.all(np.isfinite(c_l[:2])) and np.all(np.isfinite(c_u[:2])):
            q = 0.5 * (R_PF @ c_l[:2] - R_PF @ np.array([c_u[0], -c_u[1]]))
            h = q - 0.5 * (R_PF @ np.array([x[_D], 0.0]))
            x[_BIAS] += (dt / self._tau) * (h - x[_BIAS])
        if x[_PHASE] == _LOOP:
            x[_S] += self._speed * min(1.0, (t - x[_T0]) / 1.0) * dt
            if x[_S] >= self.loop_length:
                x[_K] += 1.0
                x[_THETA] = self._next_theta(context, int(x[_K]), x[_THETA0])
                x[_TARGET] = self._phi_for(x[_THETA], phi_old)
                x[_PHASE], x[_S] = _TURN, 0.0
        if x[_PHASE] == _LOOP:
            p0, _ = figure_eight(x[_S], self._a)
            x[_PATH] = rot2(x[_THETA]) @ p0
            Delta = 2.0 * (x[_PATH] - x[_BIAS])
            _, phi_target = offset_and_angle(Delta, phi_old)
        else:  # turning the grasp about the pad centres
            x[_PATH] = 0.0
            Delta = -2.0 * x[_BIAS]
            phi_target = x[_TARGET]
        # Rate-limited pads; the offset is Delta's component along the pads' present direction
        # (near the centre, where Delta's direction turns fastest, Delta is smallest).
        rate_old = context.get_discrete_state(self._rate).value()[0]
        rate = _clip((phi_target - phi_old) / dt, -self._turn_rate, self._turn_rate)
        dv = self._turn_acceleration * dt
        # Brake in time for the target (v^2 <= 2 a |error|), then limit the acceleration.
        v_stop = math.sqrt(2.0 * self._turn_acceleration * abs(phi_target - phi_old))
        rate = _clip(rate, -v_stop, v_stop)
        rate = _clip(rate, rate_old - dv, rate_old + dv)
        phi = phi_old + rate * dt
        d = Delta[0] * math.cos(phi) - Delta[1] * math.sin(phi)
        # Saturated at the jaws' reach (an estimate gone wild, e.g. once the grasp is lost).
        d = min(max(d, -self._max_offset), self._max_offset)
        if x[_PHASE] == _TURN and abs(x[_TARGET] - phi) < 1e-4 and abs(rate) < 2 * dv:
            x[_PHASE], x[_S] = _LOOP, 0.0
        x[_PHI], x[_D] = phi, d
        state.get_mutable_discrete_state(self._x).SetFromVector(x)
        state.get_mutable_discrete_state(self._rate).SetFromVector([(phi - phi_old) / dt])
