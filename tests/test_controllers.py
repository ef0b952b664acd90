"""The grasp-force controller against a closed-form compliant object (a spring)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import VectorLogSink

from drake_dxgrip.systems.controllers import (
    CLOSING,
    HOLDING,
    LOST,
    ControllerError,
    GraspForceController,
    GraspForceParams,
)

WIDTH, STIFFNESS = 0.05, 2000.0  # a 5 cm object that pushes back 2 N per mm of squeeze


class SpringObject(LeafSystem):
    """force = k * max(0, width - separation), until ``gone_at`` seconds (then 0)."""

    def __init__(self, gone_at=np.inf):
        super().__init__()
        self._sep = self.DeclareVectorInputPort("separation", 1)
        self.gone_at = gone_at
        self.DeclareVectorOutputPort("force", 1, self._calc)

    def _calc(self, context, out):
        sep = self._sep.Eval(context)[0]
        gone = context.get_time() >= self.gone_at
        out.SetFromVector([0.0 if gone else STIFFNESS * max(0.0, WIDTH - sep)])


def run(duration, gone_at=np.inf, **params):
    builder = DiagramBuilder()
    ctrl = builder.AddSystem(GraspForceController(GraspForceParams(**params)))
    obj = builder.AddSystem(SpringObject(gone_at))
    builder.Connect(ctrl.get_separation_output_port(), obj.get_input_port())
    # A zero-order hold breaks the algebraic loop the way a sampled sensor does.
    from pydrake.systems.primitives import ZeroOrderHold

    zoh = builder.AddSystem(ZeroOrderHold(1e-3, 1))
    builder.Connect(obj.get_output_port(), zoh.get_input_port())
    builder.Connect(zoh.get_output_port(), ctrl.get_normal_force_input_port())
    log = builder.AddSystem(VectorLogSink(4, publish_period=1e-3))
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
