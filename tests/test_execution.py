"""Rolling plans executed by DxGrip-II (drake_dxgrip.execution): the command source, the goal's
free turn about the pad normal, the spin slip the mapping is designed around (Drake physics
against the soft-finger model), and whole manoeuvres in the station."""

import numpy as np
import pytest
from drake_dxgrip.planners.sampling import rotation_angle
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator

from drake_dxgrip.errors import ScenarioError
from drake_dxgrip.execution import (
    TRACE_COLUMNS,
    PadCommandSource,
    best_lower_pad_angle,
    effective_surface,
    run_execution,
)
from drake_dxgrip.geometry import Ellipsoid, Sphere
from drake_dxgrip.pad_mapping import map_plan
from drake_dxgrip.rolling import resting_pose
from drake_dxgrip.runs import make_simulator
from drake_dxgrip.scenario import load_named_station_scenario
from drake_dxgrip.station import MakeDxGripStation, station_plant


def test_the_command_source_holds_then_plays_then_holds():
    surface = Ellipsoid(0.030, 0.025, 0.022)
    X_LO = resting_pose(surface, [0.0, 0.0], np.eye(3))
    traj = map_plan(surface, X_LO, [[0.0, 0.0], [0.006, 0.0]], offset0=0.01,
                    final_lower_pad=0.4)
    source = PadCommandSource(0.01)
    simulator = Simulator(source)
    context = simulator.get_mutable_context()

    def out(t):
        context.SetTime(t)
        return (source.GetOutputPort("offset").Eval(context),
                source.GetOutputPort("pad_angles").Eval(context),
                source.GetOutputPort("pad_rates").Eval(context))

    offset, angles, rates = out(5.0)
    assert offset[0] == 0.01 and np.all(angles == 0.0) and np.all(rates == 0.0)
    source.set_trajectories(context, traj, 1.0)
    offset, angles, rates = out(0.5)  # before the start: still held
    assert offset[0] == 0.01 and np.all(rates == 0.0)
    mid = 1.0 + 0.5 * traj.duration
    offset, angles, rates = out(mid)
    expected = traj.values(0.5 * traj.duration)
    assert offset[0] == expected[0] and np.all(angles == expected[1:])
    assert np.all(rates == traj.rates(0.5 * traj.duration)[1:])
    offset_rate = source.GetOutputPort("offset_rate").Eval(context)[0]
    assert offset_rate == traj.rates(0.5 * traj.duration)[0] and offset_rate != 0.0
    offset, angles, rates = out(1.0 + traj.duration + 3.0)  # after: the last values, at rest
    assert np.all(angles == traj.values(traj.duration)[1:]) and np.all(rates == 0.0)
    assert abs(angles[1] - 0.4) < 1e-9  # the final turn's lower pad angle


@pytest.mark.parametrize("psi, beta", [(0.5, 1.2), (-2.0, 0.3), (3.0, -1.0)])
def test_the_lower_pad_takes_the_turn_about_the_pad_normal(psi, beta):
    # R_GO = Rz(psi) Rx(beta) from R_LO = I: the lower pad turns by psi and the rolling is
    # the tilt beta alone (no other phi leaves less to roll).
    R_goal = (RotationMatrix.MakeZRotation(psi) @ RotationMatrix.MakeXRotation(beta)).matrix()
    phi = best_lower_pad_angle(np.eye(3), R_goal)
    assert abs((phi - psi + np.pi) % (2 * np.pi) - np.pi) < 1e-6
    left = rotation_angle(np.eye(3), RotationMatrix.MakeZRotation(-phi).matrix() @ R_goal)
    assert left == pytest.approx(abs(beta), abs=1e-9)


def test_the_effective_surface_is_the_object_shrunk_by_the_depth():
    assert effective_surface(Sphere(0.02), 5e-4).r == pytest.approx(0.0195)
    e = effective_surface(Ellipsoid(0.03, 0.025, 0.022), 5e-4)
    assert np.allclose(e.semi_axes, [0.0295, 0.0245, 0.0215])
    # A spherical-harmonic surface: the radius 0.5 mm shorter in every direction.
    from drake_dxgrip.geometry import SphericalHarmonicSurface

    h = SphericalHarmonicSurface([0.1, 0.0, 0.004, 0.002, 0.0, 0.001, -0.002, 0.0, 0.001])
    d = np.array([0.2, -0.7, 0.5])
    d /= np.linalg.norm(d)
    rho = h.function.evaluate(d[None])[0]
    assert effective_surface(h, 5e-4).function.evaluate(d[None])[0] == pytest.approx(
        rho - 5e-4, abs=1e-12)


def _spin_slip(lower_turn, upper_turn, offset, duration):
    """Turn the pads (from 0.8 s, over ``duration`` s) of the grasped ellipsoid and return
    the object's turn relative to the lower pad about its normal (rad)."""
    text = (f"{{task: {{times: [0.0, 0.8, {0.8 + duration}], "
            f"offset: [{offset}, {offset}, {offset}], upper_pad: [0, 0, {upper_turn}], "
            f"lower_pad: [0, 0, {lower_turn}]}}, duration: {1.2 + duration}}}")
    scenario = load_named_station_scenario("explore", text)
    diagram = MakeDxGripStation(scenario)
    simulator = make_simulator(diagram, scenario)
    plant = station_plant(diagram)
    context = plant.GetMyContextFromRoot(simulator.get_context())

    def yaw():
        R = (plant.GetBodyByName("lower_pad").EvalPoseInWorld(context).rotation().inverse()
             @ plant.GetBodyByName("object").EvalPoseInWorld(context).rotation()).matrix()
        return np.arctan2(R[1, 0], R[0, 0])

    simulator.AdvanceTo(0.79)
    before = yaw()
    simulator.AdvanceTo(1.2 + duration)
    return yaw() - before


@pytest.mark.slow
def test_the_object_slips_in_spin_only_when_the_upper_pad_spins_relative_to_it():
    """The soft-finger model (no spin relative to the lower pad) against Drake's hydroelastic
    contact: with both pads turning together (coaxial) the object keeps its place on the
    lower pad; with the lower pad turning under a still upper pad (its axis 10 mm off the
    contact), the upper patch's friction drags the object by about 1.5 % of the
    relative turn (the figure behind the mapping's least-turning objective and the limit on
    the relative spin rate)."""
    together = _spin_slip(3.0, 3.0, 0.0, 1.0)
    assert abs(together) < 2e-3 * 3.0
    alone = _spin_slip(3.0, 0.0, 0.01, 1.0)
    assert -0.03 * 3.0 < alone < -0.005 * 3.0  # dragged towards the upper pad (which is still)


def test_a_goal_contact_off_the_pad_is_refused_before_simulating():
    with pytest.raises(ScenarioError, match=r"execution.goal_contact.*25 mm from the lower "
                                            r"pad's centre, beyond execution.lower_pad_radius "
                                            r"18 mm"):
        load_named_station_scenario("execute", "execution: {goal_contact: [0.025, 0.0]}")


def test_a_free_turn_needs_the_goal_at_the_pad_centre_and_the_direct_planner():
    scenario = load_named_station_scenario("execute", "execution: {free_turn: true}")
    assert scenario.execution.free_turn
    with pytest.raises(ScenarioError, match=r"execution.free_turn' needs the goal contact at "
                                            r"the pad's centre .* is 3 mm from it"):
        load_named_station_scenario("execute", "execution: {free_turn: true, "
                                               "goal_contact: [0.003, 0.0]}")
    with pytest.raises(ScenarioError, match=r"execution.free_turn' needs execution.planner."
                                            r"method 'direct' or 'transcription', got "
                                            r"'local_local'"):
        load_named_station_scenario("execute", "execution: {free_turn: true, planner: "
                                               "{method: local_local, objective: feasible}}")


def test_a_turn_free_plan_needs_the_direct_planner():
    with pytest.raises(ScenarioError, match=r"execution.turn_free' needs execution.planner."
                                            r"method 'direct' .* got 'local_local'"):
        load_named_station_scenario("execute", "execution: {turn_free: true, planner: "
                                               "{method: local_local, objective: feasible}}")
    scenario = load_named_station_scenario("execute", "execution: {turn_free: true}")
    assert scenario.execution.turn_free and scenario.execution.planner.method == "direct"
    # And an object symmetric about its centre (the constraints' closed form), before any
    # simulation.
    off_centre = load_named_station_scenario(
        "execute", "object: harmonics:0.1,0.003,-0.005,0.004\n"
                   "execution: {turn_free: true, rolling_surface: nominal}")
    with pytest.raises(ScenarioError, match=r"execution.turn_free' needs an object symmetric "
                                            r"about its centre .* got 'harmonics:"):
        run_execution(off_centre)


def test_execute_needs_an_analytic_surface():
    scenario = load_named_station_scenario("execute", "object: cone_sphere")
    with pytest.raises(ScenarioError, match="analytic surface"):
        run_execution(scenario)


@pytest.mark.slow
@pytest.mark.parametrize("goal", [[0.0, 0.0, 60.0], [0.0, 0.0, -120.0]])
def test_a_turn_on_the_pad_is_executed(goal):
    """A goal mostly about the pad normal (plus whatever the settled start is off the pad's
    centre and upright: about 9 cm of rolling to correct it): planned, mapped and executed in
    the station with hydroelastic contact.  The plan ends within its tolerance of the goal;
    the achieved pose, read from the plant, within 8 deg and 3 mm of it (measured 6.5 deg and
    2.6 mm for the 60 deg turn, 2.9 deg / 1.4 mm with the turns of the earlier SLSQP solve of
    the same plan, 0.89 rad of turns against 0.69: open loop, the error is not a function of
    the planned turns alone; the execution issue's target of 3 deg / 2 mm is not met in
    general: README, "Plans executed by DxGrip-II").  A wrong sign anywhere in the mapping
    ends tens of degrees off."""
    scenario = load_named_station_scenario("execute", f"execution: {{goal_rpy_deg: {goal}}}")
    result = run_execution(scenario)
    assert result.grasp_lost_at is None
    R_goal = RollPitchYaw(np.radians(goal)).ToRotationMatrix().matrix()
    assert rotation_angle(result.X_GO_planned_final.rotation().matrix(), R_goal) \
        < np.radians(1.0 + 1e-6)
    assert rotation_angle(result.X_GO_final.rotation().matrix(), R_goal) == \
        pytest.approx(result.error_angle)
    assert np.degrees(result.error_angle) < 8.0 and result.error_contact < 0.003
    d = result.to_dict()
    for key in ("X_GO_start", "X_GO_goal", "X_GO_planned_final", "X_GO_final"):
        assert np.asarray(d[key]).shape == (4, 4)
    assert d["plan"]["rolling_length_m"] > 0 and d["realtime_rate"] > 0
    assert d["grasp_lost_at_s"] is None and len(d["history"]) > 10
    # The trace (what --plot draws): its last contact is the one the error was measured at,
    # its commanded joints are the trajectories' values.
    columns = {name: k for k, name in enumerate(TRACE_COLUMNS)}
    trace = result.trace
    end = trace[-1, [columns["contact_x"], columns["contact_y"]]]
    assert np.linalg.norm(end - scenario.execution.goal_contact) == \
        pytest.approx(result.error_contact, abs=1e-9)
    traj = result.trajectories
    for row in trace[:: max(1, len(trace) // 7)]:
        offset, upper, lower = traj.values(min(row[0], traj.duration))
        assert row[[columns["commanded_offset"], columns["commanded_upper_pad"],
                    columns["commanded_lower_pad"]]] == pytest.approx([offset, upper, lower])


def test_execute_on_the_command_line_refuses_bad_input_before_simulating(dxgrip):
    rc, out, err = dxgrip("execute", "--goal-contact", "0.02", "0.01", "--quiet")
    assert rc == 2 and out == ""
    assert "execution.goal_contact" in err and "22.4 mm from the lower pad's centre" in err
    rc, out, err = dxgrip("execute", "--duration", "3", "--quiet")
    assert rc == 2 and "--duration does not apply" in err


@pytest.mark.slow
def test_execute_on_the_command_line_reports_the_run(dxgrip, tmp_path):
    import json

    plot = tmp_path / "execute.png"
    rc, out, err = dxgrip("execute", "--goal-rpy-deg", "0", "0", "-60", "--json", "--quiet",
                          "--plot", plot)
    summary = json.loads(out)
    # --plot: planned against achieved (a PNG of three panels, 1760 x 528 at 110 dpi).
    assert summary["plot"] == str(plot) and plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for key in ("X_GO_start", "X_GO_goal", "X_GO_planned_final", "X_GO_final", "error",
                "plan", "sim_time_s", "wall_time_s", "realtime_rate", "grasp_lost_at_s"):
        assert key in summary, key
    angle, contact = summary["error"]["angle_deg"], summary["error"]["contact_m"]
    # Exit 0 within the targets (3 deg, 2 mm), 1 beyond, saying by how much.
    if angle <= 3.0 and contact <= 0.002:
        assert rc == 0, err
    else:
        assert rc == 1 and f"missed the goal: {angle:.2f} deg" in err
    assert summary["grasp_lost_at_s"] is None and angle < 5.0


def test_no_grasp_to_execute_from_is_an_execution_error():
    from drake_dxgrip.errors import ExecutionError

    # The jaws open 5 mm wider than the object: 0.1 s of closing, more than the settling.
    scenario = load_named_station_scenario(
        "execute", "{grasp: {start_clearance: 0.005}, execution: {settle_time: 0.05}}")
    with pytest.raises(ExecutionError, match="no grasp to execute from: the grasp was not "
                                             "established"):
        run_execution(scenario)


@pytest.mark.slow
def test_closed_loop_on_motion_capture_corrects_what_open_loop_misses():
    """Closed loop (execution.closed_loop, mode mocap: the true pose with 0.2 mm / 0.2 deg of
    seeded noise): after the plan's motion the measured pose is off the goal by several
    degrees (open loop: 5-9 deg on this tilt, README); corrections planned from it, each
    mapped from the commands the gripper holds, bring the true pose within the closed-loop
    issue's 1 deg and 1 mm (measured 0.35 deg / 0.25 mm after three corrections, two planned
    (centimetres) and one straight roll of under a millimetre that set the tilt before the
    final turn took the rest)."""
    scenario = load_named_station_scenario(
        "execute", "execution: {goal_rpy_deg: [20, 0, 30], closed_loop: {mode: mocap}}")
    result = run_execution(scenario)
    assert result.grasp_lost_at is None
    checks = result.replans
    assert checks[0]["replanned"] and checks[0]["measured_angle_deg"] > 2.0
    assert not checks[-1]["replanned"] and "failed" not in checks[-1]
    assert np.degrees(result.error_angle) <= 1.0 and result.error_contact <= 0.001
    # The last check measured the final pose, through the noise (0.2 deg rms).
    assert abs(checks[-1]["measured_angle_deg"] - np.degrees(result.error_angle)) < 0.8
    assert checks[-1]["measured_angle_deg"] <= 0.5 and checks[-1]["measured_contact_m"] <= 8e-4
    # A correction into the goal's tolerance set that one straight roll reaches is that roll.
    straight = [c for c in checks if c.get("method") == "straight"]
    assert straight and all(c["rolling_length_m"] < 0.001 for c in straight)
    # Every correction starts where the commands were: no jump at a splice.
    segments = result.segments
    assert len(segments) == 1 + sum(c["replanned"] for c in checks) >= 2
    for (t_a, a), (t_b, b) in zip(segments[:-1], segments[1:]):
        assert t_b >= t_a + a.duration
        assert b.values(0.0) == pytest.approx(a.values(a.duration), abs=1e-12)
    d = result.to_dict()
    assert d["closed_loop"] == "mocap" and d["replans"]["count"] == len(segments) - 1
    assert d["replans"]["times_s"] == sorted(d["replans"]["times_s"])
    assert d["history"][-1]["t_s"] > segments[-1][0] - segments[0][0]


@pytest.mark.slow
def test_closed_loop_reaches_a_goal_where_planned_corrections_alone_wandered():
    """Random goal 0 of bench_execute.py: with every correction planned by the direct
    planner (2-3 cm each, up to 3.3 rad of upper-pad spin relative to the object) the error
    wandered between 0.6 and 1.5 deg and the run ended 1.52 deg / 1.21 mm off after the six
    corrections; with the straight corrections it ends within 1 deg / 1 mm (measured 0.43 deg
    / 0.44 mm after two, one of them straight)."""
    scenario = load_named_station_scenario(
        "execute", "execution: {goal_rpy_deg: [-7.72, -8.88, -164.65], "
                   "closed_loop: {mode: mocap}}")
    result = run_execution(scenario)
    assert result.grasp_lost_at is None
    assert result.reached_goal, (np.degrees(result.error_angle), result.error_contact)
    assert any(c.get("method") == "straight" for c in result.replans)


def test_closed_loop_settings_are_checked():
    for text, match in (
            ("{mode: kalman}", "closed_loop.mode' must be one of off, mocap"),
            ("{position_noise: -0.001}", "closed_loop.position_noise' must be a number >= 0"),
            ("{angle_tolerance_deg: 0}", "closed_loop.angle_tolerance_deg' must be a positive"),
            ("{max_replans: 1.5}", "closed_loop.max_replans. must be an integer"),
            ("{max_replans: -1}", "closed_loop.max_replans. must be a whole number")):
        with pytest.raises(ScenarioError, match=match):
            load_named_station_scenario("execute", f"execution: {{closed_loop: {text}}}")
    with pytest.raises(ScenarioError, match="planned_object_scale' must be a positive"):
        load_named_station_scenario("execute", "execution: {planned_object_scale: 0}")


@pytest.mark.parametrize("surface", [Sphere(0.02), Ellipsoid(0.03, 0.025, 0.022)])
def test_a_scaled_surface_is_the_surface_scaled(surface):
    from drake_dxgrip.execution import scaled_surface
    from drake_dxgrip.geometry import SphericalHarmonicSurface

    d = np.array([0.3, -0.5, 0.81])
    d /= np.linalg.norm(d)
    for s in (surface, SphericalHarmonicSurface([0.03 / 0.28209479177387814, 0.0, 0.002,
                                                 0.0])):
        assert scaled_surface(s, 1.05).support_point(d) == pytest.approx(
            1.05 * s.support_point(d), rel=1e-9)


def test_a_bad_closed_loop_mode_is_refused_before_simulating(dxgrip):
    for command in (["execute"], ["pipeline", "--object", "sphere:0.022", "--goal-rpy-deg",
                                  "0", "0", "30"]):
        rc, out, err = dxgrip(*command, "--closed-loop", "kalman", "--quiet")
        assert rc == 2 and out == ""
        assert "closed_loop.mode' must be one of off, mocap, estimate, got 'kalman'" in err
