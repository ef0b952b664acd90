"""The grasp-force controller against a closed-form compliant object (a spring): guarded
closing, force regulation, when the grasp is established, a grasp that never forms, a lost
grasp."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import VectorLogSink

from drake_dxgrip.systems.controllers import (
    CLOSING,
    FAILED,
    HOLDING,
    LOST,
    STATE_FIELDS,
    ControllerError,
    GraspForceController,
    GraspForceParams,
)

WIDTH, STIFFNESS = 0.05, 2000.0  # a 5 cm object that pushes back 2 N per mm of squeeze


class SpringObject(LeafSystem):
    """force = k * max(0, width - separation), until ``gone_at`` seconds (then 0)."""

    def __init__(self, gone_at=np.inf, width=WIDTH):
        super().__init__()
        self._sep = self.DeclareVectorInputPort("separation", 1)
        self.gone_at, self.width = gone_at, width
        self.DeclareVectorOutputPort("force", 1, self._calc)

    def _calc(self, context, out):
        sep = self._sep.Eval(context)[0]
        gone = context.get_time() >= self.gone_at
        out.SetFromVector([0.0 if gone else STIFFNESS * max(0.0, self.width - sep)])


def run(duration, gone_at=np.inf, width=WIDTH, **params):
    """Simulate the controller on the spring object; returns the log times, the state log
    (len(STATE_FIELDS), n) and the force log (n,).  The jaws start at 80 mm (contact at 0.6 s
    at 5 cm/s), with 1 s to establish the grasp, unless ``params`` say otherwise."""
    params = {"initial_separation": 0.08, "establish_time_limit": 1.0, **params}
    builder = DiagramBuilder()
    ctrl = builder.AddSystem(GraspForceController(GraspForceParams(**params)))
    obj = builder.AddSystem(SpringObject(gone_at, width))
    builder.Connect(ctrl.get_separation_output_port(), obj.get_input_port())
    # A zero-order hold breaks the algebraic loop the way a sampled sensor does.
    from pydrake.systems.primitives import ZeroOrderHold

    zoh = builder.AddSystem(ZeroOrderHold(1e-3, 1))
    builder.Connect(obj.get_output_port(), zoh.get_input_port())
    builder.Connect(zoh.get_output_port(), ctrl.get_normal_force_input_port())
    log = builder.AddSystem(VectorLogSink(len(STATE_FIELDS), publish_period=1e-3))
    builder.Connect(ctrl.GetOutputPort("state"), log.get_input_port())
    force_log = builder.AddSystem(VectorLogSink(1, publish_period=1e-3))
    builder.Connect(obj.get_output_port(), force_log.get_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(duration)
    ctx = sim.get_context()
    return (log.FindLog(ctx).sample_times(), log.FindLog(ctx).data(),
            force_log.FindLog(ctx).data()[0])


def test_guarded_closing_stops_at_the_threshold_then_holds_the_grasp_force():
    t, x, force = run(1.5, initial_separation=0.08, closing_speed=0.05, force_threshold=0.5,
                      grasp_force=5.0, admittance=5e-3)
    sep, mode = x[0], x[1]
    switch = np.flatnonzero(mode == HOLDING)[0]
    assert np.all(mode[:switch] == CLOSING)
    # Contact starts at t = (0.08 - 0.05) / 0.05 = 0.6 s; the threshold (0.5 N = 0.25 mm of
    # squeeze) is reached within one closing step (50 um = 0.1 N) plus the sensor's and the
    # controller's sample delays (1 ms each).
    assert t[switch] == pytest.approx(0.6 + 0.25e-3 / 0.05, abs=4e-3)
    assert force[switch] == pytest.approx(0.5, abs=0.25)
    # Then the force converges to the grasp force: separation = width - F / k.
    assert force[-1] == pytest.approx(5.0, rel=1e-3)
    assert sep[-1] == pytest.approx(WIDTH - 5.0 / STIFFNESS, abs=1e-6)
    assert np.all(mode[switch:] == HOLDING)


def test_a_lost_grasp_is_detected_and_reported():
    t, x, _ = run(1.5, gone_at=1.2, grasp_force=5.0, admittance=5e-3, loss_duration=0.05)
    mode = x[1]
    lost = np.flatnonzero(mode == LOST)
    assert lost.size and t[lost[0]] == pytest.approx(1.25, abs=5e-3)
    assert np.all(np.diff(x[0][lost]) == 0)  # the separation is frozen once lost


def test_bad_parameters_name_the_field():
    with pytest.raises(ControllerError, match="grasp_force = 0.1"):
        GraspForceController(GraspForceParams(grasp_force=0.1, force_threshold=0.5))
    with pytest.raises(ControllerError, match="closing_speed = -1"):
        GraspForceController(GraspForceParams(closing_speed=-1))
    with pytest.raises(ControllerError, match="establish_time_limit = 0"):
        GraspForceController(GraspForceParams(initial_separation=0.05, establish_time_limit=0))
    with pytest.raises(ControllerError, match="needs a number for initial_separation"):
        GraspForceController(GraspForceParams())  # None: automatic, which the station computes


ESTABLISHED_AT, FAILED_AT = STATE_FIELDS.index("established_at"), STATE_FIELDS.index("failed_at")


def test_the_grasp_is_established_when_the_force_reaches_the_loss_level():
    """Closed form: contact at (0.08 - 0.05) / 0.05 = 0.6 s; the guard stops at 0.5 N (0.25 mm
    of squeeze), and the admittance law then closes at 5e-3 * (5 - F) m/s, i.e. the squeeze
    e (m) follows de/dt = 5e-3 (5 - k e): from 0.25 mm to the loss level 1 N = 0.5 mm takes
    ln((5 - 0.5) / (5 - 1)) / (5e-3 k) = 11.8 ms.  Established there, not at first contact."""
    t, x, force = run(1.0, admittance=5e-3)
    mode, established_at = x[1], x[ESTABLISHED_AT]
    switch = t[np.flatnonzero(mode == HOLDING)[0]]
    expected = switch + np.log(4.5 / 4.0) / (5e-3 * STIFFNESS)
    assert np.isnan(established_at[t < switch]).all()
    assert established_at[-1] == pytest.approx(expected, abs=4e-3)
    k = np.flatnonzero(~np.isnan(established_at))[0]
    assert force[k] >= 1.0 and np.all(force[t < expected - 4e-3] < 1.0)
    assert np.isnan(x[FAILED_AT]).all() and not np.any(mode == FAILED)


def test_a_grasp_that_never_forms_is_reported_at_the_time_limit():
    """The jaws start at 80 mm on a 50 mm object but must establish the grasp within 0.4 s:
    at 5 cm/s they would touch only at 0.6 s.  The closing fails at 0.4 s, at 60 mm, and the
    separation stays there."""
    t, x, force = run(1.0, establish_time_limit=0.4)
    sep, mode, failed_at = x[0], x[1], x[FAILED_AT]
    failed = np.flatnonzero(mode == FAILED)
    assert failed.size and t[failed[0]] == pytest.approx(0.4, abs=4e-3)
    assert failed_at[-1] == pytest.approx(0.4, abs=4e-3)
    assert np.all(mode[failed[0]:] == FAILED)  # it stays failed
    # ... and the jaws frozen at 60 mm (to two 3 ms closing steps of 0.15 mm).
    assert sep[-1] == pytest.approx(0.08 - 0.05 * 0.4, abs=3e-4)
    assert np.all(np.diff(sep[failed]) == 0)
    assert np.isnan(x[ESTABLISHED_AT]).all() and np.all(force == 0.0)


def test_jaws_that_close_to_min_separation_on_nothing_fail_after_the_loss_duration():
    """A 30 mm object, min_separation 40 mm: the jaws reach 40 mm at 0.8 s, wait there the
    loss duration (50 ms) below the threshold, and the closing fails; the time limit (2 s) is
    not what ends it."""
    t, x, _ = run(1.5, width=0.03, min_separation=0.04, establish_time_limit=2.0)
    mode, sep = x[1], x[0]
    at_min = t[np.flatnonzero(sep <= 0.04 + 1e-12)[0]]
    assert at_min == pytest.approx(0.8, abs=4e-3)
    assert x[FAILED_AT][-1] == pytest.approx(at_min + 0.05, abs=5e-3)
    assert mode[-1] == FAILED and not np.any(mode == HOLDING)


def test_a_grasp_that_touches_but_never_reaches_the_loss_level_fails():
    """The object goes away just after the guard saw the threshold, before the squeeze reached
    the 1 N loss level (an object that slips out as the pads touch it): the controller used to
    sit in HOLDING, never armed, never reporting anything.  Now the grasp is not established
    and fails once the force has stayed below the threshold for the loss duration, long before
    the time limit."""
    gone_at = 0.6 + 0.25e-3 / 0.05 + 2e-3
    t, x, _ = run(1.2, gone_at=gone_at, admittance=5e-3)
    mode = x[1]
    assert np.any(mode == HOLDING)  # the guard did see the threshold
    assert np.isnan(x[ESTABLISHED_AT]).all()
    assert mode[-1] == FAILED
    assert x[FAILED_AT][-1] == pytest.approx(gone_at + 0.05, abs=8e-3)
