"""Test helpers for exploration: a random open-loop task and an open-loop exploration diagram
(the station driven by its task knots, with a shape reconstructor attached).

Random smooth paths sweep an object poorly (see :mod:`drake_dxgrip.systems.exploration_gait`),
so the library explores with the closed-loop figure-eight gait; the tests use these to check
the reconstructor on simple, known motions."""

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from drake_dxgrip.errors import ExplorationError
from drake_dxgrip.gripper import dxgrip_geometry
from drake_dxgrip.scenario import TaskSpec
from drake_dxgrip.station import AddShapeReconstructor, MakeDxGripStation, export_all_outputs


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
