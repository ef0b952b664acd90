"""The DxGrip-II station: Drake physics against rolling kinematics, sensing against Drake's
contact results, the grasp controller's guards, and every named scenario."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from drake_dxgrip.errors import ScenarioError
from drake_dxgrip.scenario import (
    load_named_station_scenario,
    load_station_scenario,
    named_station_scenarios,
)
from drake_dxgrip.station import MakeConveyorStation, MakeDxGripStation, station_plant
from drake_dxgrip.systems.controllers import CLOSING, HOLDING, LOST


def log_index(log):
    """Index of the first HOLDING entry of a (mode, ...) log, or its length."""
    modes = [entry[0] for entry in log]
    return modes.index(HOLDING) if HOLDING in modes else len(log)


class Run:
    def __init__(self, scenario):
        # Mode C (a conveyor, no grasp) has its own builder.
        build = MakeDxGripStation if scenario.conveyor is None else MakeConveyorStation
        self.diagram = build(scenario)
        self.context = self.diagram.CreateDefaultContext()
        self.simulator = Simulator(self.diagram, self.context)
        self.plant = station_plant(self.diagram)
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)

    def advance(self, t):
        self.simulator.AdvanceTo(t)

    def port(self, name):
        return self.diagram.GetOutputPort(name).Eval(self.context)

    def pose(self, body):
        return self.plant.EvalBodyPoseInWorld(self.plant_context, self.plant.GetBodyByName(body))


@pytest.mark.parametrize("name", named_station_scenarios())
def test_every_named_scenario_loads_and_simulates_briefly(name):
    run = Run(load_named_station_scenario(name))
    run.advance(0.05)
    assert np.all(np.isfinite(run.port("plant.state")))


def test_malformed_scenarios_name_the_field():
    with pytest.raises(ScenarioError, match="object_mas"):
        load_station_scenario(text="object_mas: 0.1")
    with pytest.raises(ScenarioError, match="task.offset"):
        load_station_scenario(text="task: {times: [0.1, 0.2], offset: [0.0]}")
    with pytest.raises(ScenarioError, match="object"):
        load_station_scenario(text="object: cube:0.02")
    with pytest.raises(ScenarioError, match="no station scenario named"):
        load_named_station_scenario("juggle")


@pytest.mark.slow
def test_hold_a_sphere_against_gravity_for_5_s():
    scenario = load_named_station_scenario("hold_sphere")
    assert scenario.object_mass == pytest.approx(0.1)
    run = Run(scenario)
    run.advance(0.5)
    assert run.port("grasp.mode")[0] == HOLDING

    def relative():
        return run.pose("upper_pad").inverse() @ run.pose("object")

    a = relative()
    run.advance(5.5)
    b = relative()
    drift = np.linalg.norm(b.translation() - a.translation())
    assert drift < 1e-3, f"the object drifted {drift * 1e3:.3f} mm relative to the pad"
    assert run.port("grasp.grasp_lost")[0] == 0.0
    assert run.port("lower_tactile.normal_force")[0] == pytest.approx(
        scenario.grasp.grasp_force, rel=0.05)


@pytest.mark.slow
def test_rolling_a_sphere_between_the_pads_matches_the_kinematics():
    scenario = load_named_station_scenario("roll_sphere")
    r = float(scenario.object.split(":")[1])
    run = Run(scenario)
    run.advance(scenario.task.times[0] - 0.05)
    a = [run.pose(b) for b in ("object", "upper_pad", "lower_pad")]
    run.advance(scenario.duration)
    b = [run.pose(b) for b in ("object", "upper_pad", "lower_pad")]
    # The relative displacement of the pads, as it really happened (the jaws track the
    # offset command through their PD actuators).
    d_vec = (b[1].translation() - a[1].translation()) - (b[2].translation() - a[2].translation())
    d = np.linalg.norm(d_vec)
    assert d == pytest.approx(scenario.task.offset[-1], rel=0.03)
    angle = (a[0].rotation().inverse() @ b[0].rotation()).ToAngleAxis().angle()
    assert angle == pytest.approx(d / (2 * r), rel=0.02)
    # The centre moves by d/2 relative to the upper pad, opposite to it.
    moved = (b[0].translation() - a[0].translation()) - (b[1].translation() - a[1].translation())
    assert np.linalg.norm(moved) == pytest.approx(d / 2, rel=0.02)
    assert moved @ d_vec < 0


def test_tactile_centroid_matches_the_contact_results_centroid():
    run = Run(load_named_station_scenario("hold_sphere"))
    run.advance(0.4)
    results = run.port("plant.contact_results")
    X_WS = run.pose("lower_ft_sensor")
    pad_ids = run.plant.GetCollisionGeometriesForBody(run.plant.GetBodyByName("lower_pad"))
    infos = [results.hydroelastic_contact_info(i)
             for i in range(results.num_hydroelastic_contacts())]
    lower = [i for i in infos
             if i.contact_surface().id_M() in pad_ids or i.contact_surface().id_N() in pad_ids]
    assert len(lower) == 1
    p_SC = X_WS.inverse() @ lower[0].contact_surface().centroid()
    c_S = run.port("lower_tactile.centroid_S")
    assert np.linalg.norm(c_S[:2] - p_SC[:2]) < 1e-3


def test_guarded_closing_stops_at_its_threshold_and_a_lost_grasp_is_reported():
    scenario = load_named_station_scenario("hold_sphere")
    run = Run(scenario)
    threshold, speed = scenario.grasp.force_threshold, scenario.grasp.closing_speed
    dt = scenario.grasp.period
    log = []  # (mode, measured normal force, commanded separation) after every update
    while not log or log[-1][0] == CLOSING or len(log) < 5 + log_index(log):
        run.advance((len(log) + 1) * dt + 1e-9)  # just after each controller update
        log.append((run.port("grasp.mode")[0], run.port("lower_tactile.normal_force")[0],
                    run.port("grasp.separation")[0]))
        assert run.context.get_time() < 0.2, "guarded closing never met the object"
    mode, force, sep = np.array(log).T
    k = int(np.argmax(mode == HOLDING))
    # It closed at the closing speed while the force was below the threshold ...
    assert np.all(force[:k - 1] < threshold)
    assert np.allclose(np.diff(sep[:k - 1]), -speed * dt, rtol=1e-6)
    # ... and stopped closing as soon as the force reached it.
    assert force[k] >= threshold
    assert np.all(np.diff(sep[k:]) > -0.5 * speed * dt)
    run.advance(0.5)
    assert run.port("grasp.grasp_lost")[0] == 0.0
    # Established once the squeeze reached the loss level (1 N), after the guard's switch.
    established_at = run.port("grasp.established_at")[0]
    assert k * dt <= established_at < 0.1
    assert np.isnan(run.port("grasp.failed_at")[0]) and run.port("grasp.grasp_failed")[0] == 0
    # Take the object away: the controller notices within its loss duration.
    body = run.plant.GetBodyByName("object")
    run.plant.SetFreeBodyPose(run.plant_context, body, RigidTransform([0.0, 0.0, -1.0]))
    run.advance(0.5 + scenario.grasp.loss_duration + 0.02)
    assert run.port("grasp.mode")[0] == LOST
    assert run.port("grasp.grasp_lost")[0] == 1.0


def twist_about(R, n):
    """Twist angle (rad) of rotation R about unit axis n (swing-twist decomposition)."""
    q = R.ToQuaternion()
    return 2.0 * np.arctan2(np.dot([q.x(), q.y(), q.z()], n), q.w())


@pytest.mark.slow
def test_equal_and_opposite_pad_rotations_reorient_as_the_soft_hard_finger_model_predicts():
    scenario = load_named_station_scenario("spin_ellipsoid")
    times, up, low = scenario.task.times, scenario.task.upper_pad, scenario.task.lower_pad
    run = Run(scenario)

    def state():
        X_WS = run.pose("lower_ft_sensor")  # z: the pad axis (the lower pad's normal)
        R_SO = X_WS.rotation().inverse() @ run.pose("object").rotation()
        # Pad angles about the lower pad's axis (the upper joint's axis is reversed).
        pads = [-run.plant.GetJointByName("upper_pad_joint").get_angle(run.plant_context),
                run.plant.GetJointByName("lower_pad_joint").get_angle(run.plant_context)]
        return R_SO, np.array(pads)

    run.advance(times[0] - 0.05)
    R0, p0 = state()
    run.advance(times[1])
    R1, p1 = state()
    # Equal rotations: the grasp turns as a whole about the pad axis.
    turned = p1 - p0
    assert turned[0] == pytest.approx(turned[1], rel=0.01) and abs(turned[1]) > 0.3
    dR = R1 @ R0.inverse()
    assert twist_about(dR, [0, 0, 1]) == pytest.approx(turned[1], rel=0.02)
    assert dR.ToAngleAxis().angle() == pytest.approx(abs(turned[1]), rel=0.02)
    run.advance(scenario.duration)
    R2, p2 = state()
    # Opposite rotations: the soft-finger (higher-friction, lower) pad does not let the object
    # spin relative to it; the hard-finger upper pad slips in spin.
    turned = p2 - p1
    assert turned[0] * turned[1] < 0 and abs(turned[1]) > 0.2  # really opposite
    assert twist_about(R2 @ R1.inverse(), [0, 0, 1]) == pytest.approx(turned[1], rel=0.05)
    assert (up[2] - up[1]) * (low[2] - low[1]) < 0


@pytest.mark.slow
@pytest.mark.parametrize("offset, pivot", [(-0.034, "apex"), (0.034, "rim")])
def test_the_cone_pivots_over_its_apex_and_rim_as_the_rolling_kinematics_predict(offset, pivot):
    """Drake physics against kinematics over the Fig. 16 object's kinks.  Lying on a generator
    (its axis 45 deg from the pads' normal), the cone is dragged by the upper pad along the
    generator: it pivots without slip on the apex (drag towards the apex) or on the rim
    (towards the rim) while the cap rolls on the upper pad.  Both pivots sit R from the cap's
    centre, so at tilt ``e`` (the pad normal's angle from the cone's axis for the apex, from
    its equatorial plane for the rim) the cap's material point under the upper pad moves at
    ``R (1 + cos e) de/dt``: a drag ``|d|`` leaves ``e + sin e = e0 + sin e0 - |d| / R``
    (``e0 = 45 deg``).  Dragging back must return it to lying (no slip)."""
    from scipy.optimize import brentq

    from drake_dxgrip.objects import CONE_SPHERE_DEFAULT

    R = CONE_SPHERE_DEFAULT[0]
    e0 = np.radians(45.0)
    e_theory = brentq(lambda e: e + np.sin(e) - (e0 + np.sin(e0) - abs(offset) / R), 0.0, e0)
    scenario = load_named_station_scenario("explore_cone", text=(
        "{R_FO_rpy_deg: [0, 45, 0], "
        f"task: {{times: [1.0, 3.0, 4.0, 6.0], offset: [0.0, {offset}, {offset}, 0.0]}}}}"))
    run = Run(scenario)

    def tilt():  # angle (rad) between the upper pad's normal (world +z) and O's axis
        z_O = run.pose("object").rotation().matrix()[:, 2]
        return float(np.arccos(np.clip(z_O[2], -1.0, 1.0)))

    run.advance(1.0)
    assert np.degrees(tilt()) == pytest.approx(45.0, abs=0.5)  # lying on a generator
    run.advance(3.5)
    e = tilt() if pivot == "apex" else 0.5 * np.pi - tilt()
    assert np.degrees(e) == pytest.approx(np.degrees(e_theory), abs=2.0)
    assert np.degrees(e_theory) < 5.0  # nearly standing on the apex / on the rim
    run.advance(6.5)
    assert np.degrees(tilt()) == pytest.approx(45.0, abs=1.0)
    assert run.port("grasp.grasp_lost")[0] == 0.0


def test_a_jaw_command_beyond_the_crank_limits_is_held_by_the_hard_stops_and_flagged():
    """A 24 mm ball rolled to a 34 mm offset: at that separation the linkage needs the lower
    crank beyond its 75 deg stop (the reach there is about 30 mm).  The station must not fail:
    the stops hold the cranks, the offset falls short, and ``jaw.beyond_limits`` says so."""
    from drake_dxgrip.gripper import dxgrip_geometry, separation_and_offset

    scenario = load_named_station_scenario("explore", text=(  # jaw normals along gravity
        "{object: 'sphere:0.012', grasp: {initial_separation: 0.026}, "
        "task: {times: [0.6, 1.4], offset: [0.0, 0.034]}}"))
    run = Run(scenario)
    run.advance(0.6)
    assert run.port("jaw.beyond_limits")[0] == 0.0
    run.advance(2.0)
    assert run.port("jaw.beyond_limits")[0] == 1.0
    g = dxgrip_geometry()
    q = [run.plant.GetJointByName(f"{side}_crank_joint").get_angle(run.plant_context)
         for side in ("upper", "lower")]
    assert max(q) <= g.crank_upper + np.radians(1.0) and min(q) >= g.crank_lower - np.radians(1.0)
    assert max(abs(x) for x in q) > g.crank_upper - np.radians(1.0)  # at a stop
    separation, offset = separation_and_offset(*q)
    assert 0.025 < offset < 0.032  # short of the command (about 29.6 mm)
    assert separation == pytest.approx(0.022, abs=0.001)  # still squeezing the ball
    assert run.port("grasp.squeeze")[0] == pytest.approx(5.0, rel=0.1)

