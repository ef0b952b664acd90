"""Test helpers for exploration: a random open-loop task, an open-loop exploration diagram
(the station driven by its task knots, with a shape reconstructor attached), a simulation of
it or of the library's closed-loop diagram (:class:`Run`) and the ellipsoid it explores.

Random smooth paths sweep an object poorly (see :mod:`drake_dxgrip.systems.exploration_gait`),
so the library explores with the closed-loop figure-eight gait; the tests use these to check
the reconstructor on simple, known motions."""

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus

from drake_dxgrip.errors import ExplorationError
from drake_dxgrip.gripper import dxgrip_geometry
from drake_dxgrip.scenario import TaskSpec, load_named_station_scenario
from drake_dxgrip.station import (
    AddShapeReconstructor,
    MakeDxGripStation,
    MakeExplorationDiagram,
    export_all_outputs,
)

#: Semi-axes (m) of the ``spin_ellipsoid`` scenario's object.
ELLIPSOID = (0.03, 0.025, 0.022)


def make_exploration_task(duration: float, seed: int = 0, *, start: float = 0.6,
                          knot_period: float = 0.1, margin: float = 0.006,
                          offset_speed: float = 0.02, pad_rate: float = 0.8,
                          max_pad_angle: float = 1.2,
                          geometry=None) -> TaskSpec:
    """Random, smooth, seeded jaw-offset and pad-angle knots for the station.

    The offset is a random walk with reflection at ``±(pad_radius - margin)``, its rate
    smoothed (a first-order filter of white noise, capped at ``offset_speed``).  A contact
    moves about half the offset change relative to its pad (exactly half for a sphere), so the
    contacts stay within about ``(pad_radius - margin) / 2`` of the pad centres plus what the
    pad rotations add; this is open loop (see :class:`ExplorationController` for the
    closed-loop re-centring the station cannot take yet).  The pad angles are smoothed random
    walks too (rates up to ``pad_rate``), pulled back towards zero beyond ``max_pad_angle``.
    Nothing happens before ``start`` (the grasp closes and settles).

    Parameters
    ----------
    duration : float
        Seconds (the task's last knot).
    seed : int
        Same seed, same task.
    start : float
        Seconds.
    knot_period : float
        Seconds between knots (first-order hold between them).
    margin : float
        Metres kept between a contact and the pad's edge.
    offset_speed, pad_rate : float
        m/s and rad/s.
    max_pad_angle : float
        Radians.
    geometry : DxGripGeometry, optional

    Returns
    -------
    TaskSpec
    """
    if not duration > start:
        raise ExplorationError(f"duration ({duration} s) must exceed the start ({start} s)")
    g = dxgrip_geometry() if geometry is None else geometry
    limit = g.pad_radius - margin
    if not limit > 0:
        raise ExplorationError(f"margin {margin} m leaves no room on a {g.pad_radius} m pad")
    rng = np.random.default_rng(seed)
    times = np.arange(start, duration + 1e-9, knot_period)
    offset, pads = [0.0], [np.zeros(2)]
    rate, pad_w = 0.0, np.zeros(2)
    alpha = 0.3  # smoothing of the rates per knot
    for _ in times[1:]:
        rate = (1 - alpha) * rate + alpha * offset_speed * rng.uniform(-1.0, 1.0) * 2.0
        rate = float(np.clip(rate, -offset_speed, offset_speed))
        nxt = offset[-1] + rate * knot_period
        if abs(nxt) > limit:  # reflect
            nxt = np.sign(nxt) * (2 * limit - abs(nxt))
            rate = -rate
        offset.append(float(nxt))
        pad_w = (1 - alpha) * pad_w + alpha * pad_rate * rng.uniform(-1.0, 1.0, 2) * 2.0
        pad_w = np.clip(pad_w, -pad_rate, pad_rate)
        angles = pads[-1] + pad_w * knot_period
        over = np.abs(angles) > max_pad_angle
        pad_w[over] = -pad_w[over]
        angles = np.clip(angles, -max_pad_angle, max_pad_angle)
        pads.append(angles)
    pads = np.array(pads)
    return TaskSpec(times=[float(t) for t in times], offset=offset,
                    upper_pad=[float(a) for a in pads[:, 0]],
                    lower_pad=[float(a) for a in pads[:, 1]])


# --------------------------------------------------------------------------- diagram


def open_loop_exploration_diagram(scenario, sink, *, use_tactile=False, **options):
    """The station following ``scenario.task``, with a shape reconstructor (``options``)."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeDxGripStation(scenario))
    recon = AddShapeReconstructor(builder, station, sink, use_tactile=use_tactile, **options)
    export_all_outputs(builder, station)
    export_all_outputs(builder, recon, "reconstructor.")
    return builder.Build()


# --------------------------------------------------------------------------- runs


class ListSink:
    """Stand-in for the reconstruction accumulator: keeps what it is given."""

    def __init__(self):
        self.batches = []

    def add(self, points_O):
        self.batches.append(np.array(points_O, dtype=float))

    @property
    def points(self):
        return np.concatenate(self.batches) if self.batches else np.zeros((0, 3))


class Run:
    """A station-plus-reconstructor simulation; the estimate starts at ``start`` s, and the
    true object pose of the state it started from is kept for the evaluation's alignment."""

    def __init__(self, scenario, *, use_tactile=False, closed_loop=False, start=0.5, **options):
        self.sink = ListSink()
        if closed_loop:  # the library's exploration diagram, as the scenario says
            scenario.exploration.start_time = start
            self.diagram = MakeExplorationDiagram(scenario, self.sink)
        else:
            self.diagram = open_loop_exploration_diagram(
                scenario, self.sink, use_tactile=use_tactile, start_time=start, **options)
        self.context = self.diagram.CreateDefaultContext()
        self.simulator = Simulator(self.diagram, self.context)
        self.plant = self.diagram.GetSubsystemByName("station").GetSubsystemByName("plant")
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self.reconstructor = self.diagram.GetSubsystemByName("reconstructor")
        self.reconstructor_context = self.reconstructor.GetMyMutableContextFromRoot(
            self.context)
        self.body = self.plant.GetBodyByName("object")
        # The true pose of every state the estimate may start from (an update at t reads the
        # state the step ending at t left, which the monitor sees).
        self._poses = {}
        self.simulator.set_monitor(self._monitor)
        self.simulator.AdvanceTo(start)
        assert self.port("reconstructor.sample_count")[0] == 0

    def _monitor(self, context):
        if np.isnan(self.reconstructor.initial_time(self.reconstructor_context)):
            self._poses[round(context.get_time(), 9)] = self.true_pose()
        return EventStatus.Succeeded()

    @property
    def X_WO0(self):
        """The true object pose at the estimate's start."""
        t0 = self.reconstructor.initial_time(self.reconstructor_context)
        return self._poses[round(t0, 9)]

    def advance(self, t):
        self.simulator.AdvanceTo(t)

    def port(self, name):
        return self.diagram.GetOutputPort(name).Eval(self.context)

    def true_pose(self):
        return self.plant.EvalBodyPoseInWorld(self.plant_context, self.body)

    def X_OE(self):
        """The estimated frame in the object's: ``X_WO(t0)^-1 X_WE(t0)``."""
        return self.X_WO0.inverse() @ self.port("reconstructor.initial_estimate")

    def points_O(self):
        """The sink's samples in the object's frame (n, 3)."""
        return (self.X_OE() @ self.sink.points.T).T

    def drift(self):
        """Position (m) and angle (rad) of the estimate's error, frames aligned."""
        X_WE_true = self.true_pose() @ self.X_OE()
        X_WE = self.port("reconstructor.estimated_pose")
        angle = (X_WE_true.rotation().inverse() @ X_WE.rotation()).ToAngleAxis().angle()
        return np.linalg.norm(X_WE.translation() - X_WE_true.translation()), angle


def ellipsoid_scenario(duration, seed):
    scenario = load_named_station_scenario("spin_ellipsoid")
    scenario.task = make_exploration_task(duration, seed)
    scenario.duration = duration
    return scenario


def ellipsoid_error(p_O, axes=ELLIPSOID):
    """Radial distance (m) of body-frame points from the ellipsoid (negative: inside)."""
    F = np.sqrt(np.sum((p_O / np.asarray(axes)) ** 2, axis=1))
    return np.linalg.norm(p_O, axis=1) * (1.0 - 1.0 / F)
