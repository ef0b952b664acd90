"""Controllers of the DxGrip-II station that are not stock Drake systems.

The jaw separation is force-regulated (the distance degree of freedom keeps the grasp force
that prevents slip): :class:`GraspForceController` closes in guarded mode until the measured
normal force reaches a threshold, then adjusts the commanded separation so that the measured
force tracks the commanded grasp force (an admittance law).  It reports when the grasp is
established (the force has reached the level below which a drop counts as a loss), a grasp
that does not form in time (the closing failed), and a grasp lost after it was established.
Crank and pad joints are tracked by the plant's PD actuators; trajectories come from
``TrajectorySource`` of ``PiecewisePolynomial``.
"""

# No ``from __future__ import annotations``: GraspForceParams is loaded by yaml_load_typed,
# which reads the field types at run time.

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_dxgrip.errors import ControllerError

#: Modes of :class:`GraspForceController` (the ``mode`` output): closing in guarded mode,
#: holding the grasp force, lost after it was established, failed (never established).
CLOSING, HOLDING, LOST, FAILED = 0.0, 1.0, 2.0, 3.0

#: Indices of :class:`GraspForceController`'s state vector (its ``state`` output).
STATE_FIELDS = ("separation", "mode", "time_below", "armed", "time_unestablished",
                "established_at", "failed_at")


@dataclass
class GraspForceParams:
    """Parameters of :class:`GraspForceController` (SI units)."""

    # Separation of the pad surfaces at the start, metres.  None (the default): automatic,
    # the object's extent along the pad normal at its start orientation plus start_clearance
    # (drake_dxgrip.scenario.grasp_start); a number is used as it is, but an object that
    # does not fit between the pads at that separation is refused.
    initial_separation: float | None = None
    # The gap left between the object and the two pads together at an automatic start,
    # metres (half of it on each side).  0: the pads start touching the object, without
    # force (the pads' hydroelastic pressure is zero on their surface), and squeeze it at
    # once; a gap lets a free object fall further first (closing at 5 cm/s: 0.5 mm, 10 ms).
    start_clearance: float = 0.0
    # Closing speed in guarded mode, metres per second.
    closing_speed: float = 0.05
    # Guarded mode stops when the measured normal force reaches this, newtons.
    force_threshold: float = 0.5
    # Grasp force held after contact, newtons.
    grasp_force: float = 5.0
    # Admittance gain: separation rate per newton of force error, m/(s N).
    admittance: float = 2e-3
    # Smallest and largest commanded separation, metres (the mechanism's range).
    min_separation: float = 0.0
    max_separation: float = 0.1
    # The grasp is established when the force first reaches loss_fraction * grasp_force (and
    # the threshold); after that it is lost when the force stays below that level ...
    loss_fraction: float = 0.2
    # ... for this long, seconds.  Before it is established, a force below force_threshold
    # this long, at min_separation or after the guard saw the threshold, fails the grasp.
    loss_duration: float = 0.05
    # The grasp must be established within this many seconds of the start of the closing;
    # otherwise the closing has failed (mode FAILED, the separation frozen).
    establish_time_limit: float = 0.5
    # Update period, seconds: the station's plant step (3 ms).  A faster controller than the
    # plant buys nothing and costs a contact solve per update (the force it reads comes from
    # the plant's reaction forces).
    period: float = 3e-3

    @property
    def established_force(self) -> float:
        """The force (N) at which the grasp counts as established and loss detection starts:
        ``loss_fraction * grasp_force``, and at least ``force_threshold``."""
        return max(self.force_threshold, self.loss_fraction * self.grasp_force)

    def validate(self):
        initial = self.initial_separation
        checks = {
            "closing_speed": self.closing_speed > 0, "force_threshold": self.force_threshold > 0,
            "grasp_force": self.grasp_force >= self.force_threshold,
            "admittance": self.admittance > 0, "period": self.period > 0,
            "loss_fraction": 0 < self.loss_fraction < 1, "loss_duration": self.loss_duration > 0,
            "establish_time_limit": self.establish_time_limit > 0,
            "start_clearance": self.start_clearance >= 0,
            "max_separation": self.max_separation > self.min_separation,
            "initial_separation": initial is None or (
                math.isfinite(initial)
                and self.min_separation <= initial <= self.max_separation),
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ControllerError(
                "bad grasp-force parameters: " + ", ".join(f"{k} = {getattr(self, k)!r}"
                                                           for k in bad)
                + " (need closing_speed, force_threshold, admittance, period, loss_duration,"
                " establish_time_limit > 0; start_clearance >= 0; grasp_force >= "
                f"force_threshold = {self.force_threshold}; 0 < loss_fraction < 1; "
                "min_separation <= initial_separation <= max_separation, or initial_separation"
                " null for automatic)"
            )


class GraspForceController(LeafSystem):
    """Guarded closing, then grasp-force regulation of the jaw separation.

    .. pydrake_system::

        name: GraspForceController
        input_ports:
        - normal_force
        output_ports:
        - separation
        - mode
        - grasp_lost
        - grasp_failed
        - established_at
        - failed_at
        - state

    ``normal_force`` (1,) N: the measured grasp force (e.g. the smaller of the two pads'
    intrinsic tactile normal forces).  ``separation`` (1,) m: the commanded distance between
    the pad surfaces.  ``mode`` (1,): 0 closing, 1 holding, 2 lost, 3 failed.

    The grasp is *established* when, closing or holding, the force first reaches
    ``params.established_force`` (``loss_fraction * grasp_force``, at least the threshold);
    ``established_at`` (1,) s is that time, NaN before.  ``grasp_failed`` (1,) is 1 and
    ``failed_at`` (1,) s the time (NaN before) once the grasp was not established within
    ``establish_time_limit`` of closing, or earlier, while it was not, the force stayed below
    the threshold for ``loss_duration`` with the closing jaws at ``min_separation`` (nothing
    between the pads where the object should be) or after the guard had seen it (the object
    slipped away before the squeeze built up).  ``grasp_lost`` (1,) is 1 once the force,
    after the grasp was established, has stayed below ``established_force`` for
    ``loss_duration``.  Lost or failed, the separation is frozen.

    State (discrete, in the Context; the ``state`` output): :data:`STATE_FIELDS`,
    ``[separation, mode, time_below, armed, time_unestablished, established_at, failed_at]``.
    """

    def __init__(self, params: "GraspForceParams | None" = None):
        super().__init__()
        self.params = params or GraspForceParams()
        self.params.validate()
        p = self.params
        if p.initial_separation is None:
            raise ControllerError(
                "GraspForceController needs a number for initial_separation (None means "
                "automatic: MakeDxGripStation computes it from the object; built alone, the "
                "controller must be given it)")
        self._force = self.DeclareVectorInputPort("normal_force", 1)
        self._state = self.DeclareDiscreteState(np.array(
            [p.initial_separation, CLOSING, 0.0, 0.0, 0.0, np.nan, np.nan]))
        self.DeclarePeriodicDiscreteUpdateEvent(p.period, 0.0, self._update)
        self.DeclareStateOutputPort("state", self._state)

        def output(name, calc):
            return self.DeclareVectorOutputPort(
                name, 1, lambda c, out: out.SetFromVector([calc(self._x(c))]),
                prerequisites_of_calc={self.xd_ticket()})

        self._sep = output("separation", lambda x: x[0])
        self._mode = output("mode", lambda x: x[1])
        self._lost = output("grasp_lost", lambda x: float(x[1] == LOST))
        self._failed = output("grasp_failed", lambda x: float(x[1] == FAILED))
        self._established_at = output("established_at", lambda x: x[5])
        self._failed_at = output("failed_at", lambda x: x[6])

    def _x(self, context):
        return context.get_discrete_state(self._state).get_value()

    def _update(self, context, discrete_state) -> EventStatus:
        p = self.params
        sep, mode, below, armed, unestablished, established_at, failed_at = self._x(context)
        force = float(self._force.Eval(context)[0])
        t = context.get_time()
        if mode == CLOSING:
            if force >= p.force_threshold:
                mode = HOLDING
            else:
                sep -= p.closing_speed * p.period
        elif mode == HOLDING:
            sep -= p.admittance * (p.grasp_force - force) * p.period
        sep = float(np.clip(sep, p.min_separation, p.max_separation))
        if mode in (CLOSING, HOLDING) and not armed:
            if force >= p.established_force:
                armed, established_at, below = 1.0, t, 0.0
            elif (unestablished >= p.establish_time_limit - 1e-9
                  or below >= p.loss_duration - 1e-9):
                mode, failed_at = FAILED, t
            else:
                unestablished += p.period
                # Until the grasp is established, below counts the time the jaws wait at
                # min_separation (closing) or the force has fallen back below the threshold
                # (holding: the object slipped away before the squeeze built up).
                low = sep <= p.min_separation if mode == CLOSING else force < p.force_threshold
                below = below + p.period if low else 0.0
        elif mode == HOLDING:
            low = force < p.established_force
            below = below + p.period if low else 0.0
            if below >= p.loss_duration:
                mode = LOST
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            [sep, mode, below, armed, unestablished, established_at, failed_at])
        return EventStatus.Succeeded()

    def get_normal_force_input_port(self):
        return self._force

    def get_separation_output_port(self):
        return self._sep

    def get_mode_output_port(self):
        return self._mode

    def get_grasp_lost_output_port(self):
        return self._lost

    def get_grasp_failed_output_port(self):
        return self._failed

    def get_established_at_output_port(self):
        return self._established_at

    def get_failed_at_output_port(self):
        return self._failed_at


class SqueezeForce(LeafSystem):
    """The grasp's squeeze: the smaller of the two pads' normal forces.

    .. pydrake_system::

        name: SqueezeForce
        input_ports:
        - upper_normal_force
        - lower_normal_force
        output_ports:
        - squeeze

    With the jaw normals vertical the lower pad also carries the object's weight, and an
    object dropped onto it gives an impact spike before the upper pad touches; the smaller
    force is the one both pads press with, whatever the flange's orientation (newtons).
    """

    def __init__(self):
        super().__init__()
        self._ports = [self.DeclareVectorInputPort(f"{s}_normal_force", 1)
                       for s in ("upper", "lower")]
        self.DeclareVectorOutputPort("squeeze", 1, lambda c, out: out.SetFromVector(
            [min(float(p.Eval(c)[0]) for p in self._ports)]))
