"""Controllers of the DxGrip-II station that are not stock Drake systems.

The jaw separation is force-regulated (MATH.md section 4: the distance degree of freedom keeps
the grasp force that prevents slip): :class:`GraspForceController` closes in guarded mode until
the measured normal force reaches a threshold, then adjusts the commanded separation so that
the measured force tracks the commanded grasp force (an admittance law), and reports a lost
grasp when the force stays low.  Crank and pad joints are tracked by Drake's
``PidController``; trajectories come from ``TrajectorySource`` of ``PiecewisePolynomial``.
"""

# No ``from __future__ import annotations``: GraspForceParams is loaded by yaml_load_typed,
# which reads the field types at run time.

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_dxgrip.errors import ControllerError

#: Modes of :class:`GraspForceController` (the ``mode`` output).
CLOSING, HOLDING, LOST = 0.0, 1.0, 2.0


@dataclass
class GraspForceParams:
    """Parameters of :class:`GraspForceController` (SI units)."""

    # Separation of the pad surfaces at the start, metres.
    initial_separation: float = 0.08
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
    # The grasp is lost when the force stays below this fraction of the grasp force ...
    loss_fraction: float = 0.2
    # ... for this long, seconds.
    loss_duration: float = 0.05
    # Update period, seconds: the station's plant step (3 ms).  A faster controller than the
    # plant buys nothing and costs a contact solve per update (the force it reads comes from
    # the plant's reaction forces).
    period: float = 3e-3

    def validate(self):
        checks = {
            "closing_speed": self.closing_speed > 0, "force_threshold": self.force_threshold > 0,
            "grasp_force": self.grasp_force >= self.force_threshold,
            "admittance": self.admittance > 0, "period": self.period > 0,
            "loss_fraction": 0 < self.loss_fraction < 1, "loss_duration": self.loss_duration > 0,
            "max_separation": self.max_separation > self.min_separation,
            "initial_separation":
                self.min_separation <= self.initial_separation <= self.max_separation,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ControllerError(
                "bad grasp-force parameters: " + ", ".join(f"{k} = {getattr(self, k)!r}"
                                                           for k in bad)
                + f" (need closing_speed, force_threshold, admittance, period, loss_duration > 0;"
                f" grasp_force >= force_threshold = {self.force_threshold}; 0 < loss_fraction"
                f" < 1; min_separation <= initial_separation <= max_separation)"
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

    ``normal_force`` (1,) N: the measured grasp force (e.g. the intrinsic tactile sensor's
    normal force on the soft-finger pad).  ``separation`` (1,) m: the commanded distance
    between the pad surfaces.  ``mode`` (1,): 0 closing, 1 holding, 2 lost.  ``grasp_lost``
    (1,): 1 once the force, having risen above ``loss_fraction * grasp_force`` while holding,
    has stayed below it for ``loss_duration``; the separation is then frozen.

    State (discrete, in the Context): ``[separation, mode, time_below, armed]``.
    """

    def __init__(self, params: "GraspForceParams | None" = None):
        super().__init__()
        self.params = params or GraspForceParams()
        self.params.validate()
        p = self.params
        self._force = self.DeclareVectorInputPort("normal_force", 1)
        self._state = self.DeclareDiscreteState(np.array([p.initial_separation, CLOSING, 0.0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(p.period, 0.0, self._update)
        self.DeclareStateOutputPort("state", self._state)
        self._sep = self.DeclareVectorOutputPort(
            "separation", 1, lambda c, out: out.SetFromVector(self._x(c)[:1]),
            prerequisites_of_calc={self.xd_ticket()})
        self._mode = self.DeclareVectorOutputPort(
            "mode", 1, lambda c, out: out.SetFromVector(self._x(c)[1:2]),
            prerequisites_of_calc={self.xd_ticket()})
        self._lost = self.DeclareVectorOutputPort(
            "grasp_lost", 1, lambda c, out: out.SetFromVector([float(self._x(c)[1] == LOST)]),
            prerequisites_of_calc={self.xd_ticket()})

    def _x(self, context):
        return context.get_discrete_state(self._state).get_value()

    def _update(self, context, discrete_state) -> EventStatus:
        p = self.params
        sep, mode, below, armed = self._x(context)
        force = float(self._force.Eval(context)[0])
        if mode == CLOSING:
            if force >= p.force_threshold:
                mode = HOLDING
            else:
                sep -= p.closing_speed * p.period
        elif mode == HOLDING:
            sep -= p.admittance * (p.grasp_force - force) * p.period
            low = force < p.loss_fraction * p.grasp_force
            armed = armed or not low
            below = below + p.period if (armed and low) else 0.0
            if below >= p.loss_duration:
                mode = LOST
        sep = float(np.clip(sep, p.min_separation, p.max_separation))
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            [sep, mode, below, float(armed)])
        return EventStatus.Succeeded()

    def get_normal_force_input_port(self):
        return self._force

    def get_separation_output_port(self):
        return self._sep

    def get_mode_output_port(self):
        return self._mode

    def get_grasp_lost_output_port(self):
        return self._lost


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
