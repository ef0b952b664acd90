"""The jaw command: separation, offset and pad angles to the gripper's desired state, and pad
angle trajectories (SI units)."""

from pydrake.systems.framework import LeafSystem

from drake_dxgrip.gripper import crank_angles_for, crank_rates_for, cranks_within_limits


class JawCommand(LeafSystem):
    """Jaw separation and offset, and pad angles, to the gripper's desired state.

    .. pydrake_system::

        name: JawCommand
        input_ports:
        - separation
        - offset
        - pad_angles
        - pad_rates (optional)
        - offset_rate (optional)
        output_ports:
        - desired_state
        - beyond_limits

    ``separation`` (1,) and ``offset`` (1,) metres; ``pad_angles`` (2,) radians and
    ``pad_rates`` (2,) rad/s of the upper and lower pads, both about the flange's z axis (the
    lower pad's outward normal; the upper pad's joint axis is reversed, so its joint angle is
    the negated value); unconnected rates are zero.  ``offset_rate`` (1,) m/s, optional: the
    crank rates that move the offset at that rate (the separation held), fed forward
    (:func:`~drake_dxgrip.gripper.crank_rates_for`); unconnected, the crank rates are 0 and
    the actuators' PD damps the cranks, which then lag a moving offset (about 0.35 mm,
    median, along the execution's plans).  ``desired_state`` (8,) in the order of
    :data:`drake_dxgrip.gripper.ACTUATOR_NAMES`, positions then velocities.  A separation and
    offset that need a crank outside its joint range (say, the squeeze closing the jaws at a
    large offset on an object that slipped out) are passed on as they are: the cranks' hard
    stops hold them, as on the real gripper, and ``beyond_limits`` (1,) is 1 while that
    lasts (0 otherwise).  A pair beyond the linkage's reach altogether raises
    :class:`~drake_dxgrip.errors.GripperError`.
    """

    def __init__(self):
        super().__init__()
        self._sep = self.DeclareVectorInputPort("separation", 1)
        self._off = self.DeclareVectorInputPort("offset", 1)
        self._angles = self.DeclareVectorInputPort("pad_angles", 2)
        self._rates = self.DeclareVectorInputPort("pad_rates", 2)
        self._offset_rate = self.DeclareVectorInputPort("offset_rate", 1)
        self.DeclareVectorOutputPort("desired_state", 8, self._calc)
        self.DeclareVectorOutputPort(
            "beyond_limits", 1,
            lambda c, out: out.SetFromVector([float(not cranks_within_limits(*self._cranks(c)))]))

    def _cranks(self, context):
        return crank_angles_for(self._sep.Eval(context)[0], self._off.Eval(context)[0],
                                within_limits=False)

    def _calc(self, context, out):
        q_u, q_l = self._cranks(context)
        a_u, a_l = self._angles.Eval(context)
        w_u, w_l = self._rates.Eval(context) if self._rates.HasValue(context) else (0.0, 0.0)
        v_u = v_l = 0.0
        if self._offset_rate.HasValue(context):
            v_u, v_l = crank_rates_for(self._sep.Eval(context)[0], self._off.Eval(context)[0],
                                       0.0, self._offset_rate.Eval(context)[0])
        out.SetFromVector([q_u, q_l, -a_u, a_l, v_u, v_l, -w_u, w_l])


class PadTrajectory(LeafSystem):
    """Pad angles (2,) and rates (2,) about the flange's z axis from two PiecewisePolynomials."""

    def __init__(self, upper, lower):
        super().__init__()
        angles, rates = (upper, lower), (upper.derivative(), lower.derivative())
        self.DeclareVectorOutputPort("angles", 2, lambda c, out: out.SetFromVector(
            [float(tr.value(c.get_time())[0, 0]) for tr in angles]))
        self.DeclareVectorOutputPort("rates", 2, lambda c, out: out.SetFromVector(
            [float(tr.value(c.get_time())[0, 0]) for tr in rates]))

