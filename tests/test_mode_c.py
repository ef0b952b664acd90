"""Paper mode C: the rim-contact kinematics (drake_dxgrip.rim_rolling) against an independent
integration, and Drake's hydroelastic physics (drake_dxgrip.non_grasping) against the
kinematics, within 5 % (the issue's bound)."""

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drake_dxgrip.conveyor import parse_part_spec, part_inertia
from drake_dxgrip.errors import ObjectModelError, RollingError, ScenarioError
from drake_dxgrip.non_grasping import run_non_grasping
from drake_dxgrip.rim_rolling import rim_motion, rim_twist
from drake_dxgrip.scenario import load_named_station_scenario
from drake_dxgrip.station import MakeConveyorStation, MakeDxGripStation, conveyor_layout

R, W = 0.0215, 0.032


# --------------------------------------------------------------------------- kinematics


def test_twist_closed_forms():
    v, omega = rim_twist(2.0, 2.0, R, W)  # equal rates: a translation at r w
    assert v == pytest.approx(2.0 * R) and omega == 0.0
    v, omega = rim_twist(2.0, -2.0, R, W)  # opposite: a spin about M's origin
    assert v == 0.0 and omega == pytest.approx(4.0 * R / W)
    # The upper pad alone: a spin about the lower contact (-w/2, 0), where the part is still.
    v, omega = rim_twist(1.0, 0.0, R, W)
    assert v + omega * (-W / 2) == pytest.approx(0.0, abs=1e-15)


def _pose_ode(t, pose, rates):
    """The part's planar pose under the no-slip velocity field, written independently: the
    material point at p moves at v + omega z x p, with v and omega solved from the two
    contacts' velocities by least squares (not the closed form)."""
    u, lo = rates(t)
    c = np.array([[W / 2, 0.0], [-W / 2, 0.0]])
    # Unknowns (v_x, v_y, omega); each contact i: v + omega (-c_y, c_x) = (0, R rate_i).
    A = np.array([[1.0, 0.0, -c[0, 1]], [0.0, 1.0, c[0, 0]],
                  [1.0, 0.0, -c[1, 1]], [0.0, 1.0, c[1, 0]]])
    b = np.array([0.0, R * u, 0.0, R * lo])
    (vx, vy, omega), *_ = np.linalg.lstsq(A, b, rcond=None)
    x, y, _ = pose
    return [vx - omega * y, vy + omega * x, omega]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_motion_matches_an_independent_integration(seed):
    """Random pad histories (seeded) against DOP853 of the velocity field: exact (1e-12) for
    piecewise-linear angles, and second order for smooth ones sampled (the error falls 4x
    when the samples double; below 1e-8 at 4000)."""
    rng = np.random.default_rng(seed)
    start = rng.normal(0.0, 0.01, 3)
    # Piecewise linear: 12 random increments over [0, 12].
    knots = np.cumsum(np.vstack([np.zeros(2), rng.normal(0.0, 0.3, (12, 2))]), axis=0)
    poses = rim_motion(knots, R, W, start)
    pose = start
    for i in range(12):  # one integration per piece: the rates jump at the knots
        pose = solve_ivp(_pose_ode, (0.0, 1.0), pose, method="DOP853", rtol=1e-13, atol=1e-15,
                         args=(lambda t, i=i: knots[i + 1] - knots[i],)).y[:, -1]
        assert np.abs(poses[i + 1] - pose).max() < 1e-12
    # Smooth: angle_i(t) = sum_k a_ik sin(k t) on [0, 2].
    a = rng.normal(0.0, 1.0, (2, 3))
    k = np.arange(1, 4)
    sol = solve_ivp(_pose_ode, (0.0, 2.0), start, method="DOP853", rtol=1e-12, atol=1e-14,
                    args=(lambda t: a @ (k * np.cos(k * t)),), t_eval=[2.0])
    errors = []
    for n in (2000, 4000):
        t = np.linspace(0.0, 2.0, n + 1)
        end = rim_motion((a @ np.sin(np.outer(k, t))).T, R, W, start)[-1]
        errors.append(np.abs(end - sol.y[:, -1]).max())
    assert errors[1] < 1e-8
    assert 3.0 < errors[0] / errors[1] < 5.0


def test_motion_depends_on_the_path():
    """Translate by d then spin by theta about M's origin, against the other order: the
    centre ends at (0, d) rotated, or at (0, d); both in closed form."""
    d_angle = 0.3
    spin = 0.2
    theta = 2.0 * R * spin / W
    first = rim_motion([[0, 0], [d_angle, d_angle], [d_angle + spin, d_angle - spin]], R, W)
    second = rim_motion([[0, 0], [spin, -spin], [spin + d_angle, -spin + d_angle]], R, W)
    d = R * d_angle
    np.testing.assert_allclose(first[-1], [-d * math.sin(theta), d * math.cos(theta), theta],
                               atol=1e-15)
    np.testing.assert_allclose(second[-1], [0.0, d, theta], atol=1e-15)


def test_bad_kinematics_input():
    with pytest.raises(RollingError, match=r"\(n, 2\).*shape \(3, 3\)"):
        rim_motion(np.zeros((3, 3)), R, W)
    with pytest.raises(RollingError, match="rim radius .* positive length, got -0.01"):
        rim_twist(1.0, 1.0, -0.01, W)
    with pytest.raises(RollingError, match="finite"):
        rim_motion([[0.0, math.nan]], R, W)


def test_part_specs():
    box = parse_part_spec("box:0.04,0.03,0.005")
    assert box.thickness == 0.005 and str(parse_part_spec(str(box))) == str(box)
    # A disc's moments against the box's limit: a thin disc's I_zz = 2 I_xx.
    ixx, iyy, izz = part_inertia(parse_part_spec("disc:0.02,1e-6"), 0.02)
    assert izz == pytest.approx(2.0 * ixx, rel=1e-6) and ixx == iyy
    with pytest.raises(ObjectModelError, match="a box takes 3 lengths, got 2"):
        parse_part_spec("box:0.04,0.03")
    with pytest.raises(ObjectModelError, match="positive metres, got -0.005"):
        parse_part_spec("disc:0.02,-0.005")
    with pytest.raises(ObjectModelError, match="box:LX,LY,LZ or disc:R,H"):
        parse_part_spec("sphere:0.02")


# --------------------------------------------------------------------------- scenarios


def test_mode_c_scenarios_refuse_what_cannot_work():
    with pytest.raises(ScenarioError, match="flange must point down .* 90 deg off"):
        load_named_station_scenario("mode_c", text="R_WF_rpy_deg: [90, 0, 0]")
    with pytest.raises(ScenarioError, match="offset must stay 0"):
        load_named_station_scenario(
            "mode_c", text="task: {times: [0, 1], offset: [0, 0.01], upper_pad: [0, 0], "
                           "lower_pad: [0, 0]}")
    with pytest.raises(ScenarioError, match="conveyor.press_force' must be a positive"):
        load_named_station_scenario("mode_c", text="conveyor: {press_force: 0}")
    # A separation that puts the rims' outer ends 23 mm from the middle, off the 40 mm part.
    wide = load_named_station_scenario("mode_c", text="conveyor: {separation: 0.034}")
    with pytest.raises(ScenarioError, match="upper pad's contact line reaches 23 mm .* off "
                                            "the part"):
        conveyor_layout(wide)
    with pytest.raises(ScenarioError, match="only dxgrip simulate runs"):
        MakeDxGripStation(load_named_station_scenario("mode_c"))
    with pytest.raises(ScenarioError, match="no conveyor"):
        MakeConveyorStation(load_named_station_scenario("hold_sphere"))


def test_layout_puts_the_contacts_under_the_rims():
    """M's origin is halfway between the rims' lowest points at the contact lines' centres,
    and the part's top face touches them: from the gripper's closed-form kinematics."""
    s = load_named_station_scenario("mode_c")
    layout = conveyor_layout(s)
    assert layout.contact_spacing == pytest.approx(s.conveyor.separation + 0.006)
    p = layout.X_WM.translation()
    # The flange at the origin points down: the pads' centres are 129.0 mm below it at 26 mm
    # apart (L cos q + 80 mm, sin q = 13/50), their rims 22 mm lower.
    assert p[2] == pytest.approx(-(0.080 + 0.050 * math.sqrt(1 - 0.26 ** 2) + 0.022))
    assert np.allclose(p[:2], 0.0, atol=1e-12)
    assert layout.X_WP.translation()[2] == pytest.approx(p[2] - 0.0025)


# --------------------------------------------------------------------------- physics


def _run(upper, lower, *, part="box:0.040,0.030,0.005", duration=0.8):
    text = (f"conveyor: {{part: '{part}'}}\n"
            f"task: {{times: [0.55, {0.55 + duration}], upper_pad: [0, {upper}], "
            f"lower_pad: [0, {lower}]}}\n"
            f"duration: {0.75 + duration}")
    return run_non_grasping(load_named_station_scenario("mode_c", text=text))


CASES = {
    "translate": (0.3, 0.3, "box:0.040,0.030,0.005"),
    "spin": (0.3, -0.3, "box:0.040,0.030,0.005"),
    "swing about the lower contact": (0.4, 0.0, "box:0.040,0.030,0.005"),
    "mixed": (0.1, 0.45, "box:0.040,0.030,0.005"),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_drake_follows_the_rim_kinematics(case):
    """The part's planar displacement and rotation, measured in Drake (hydroelastic, SAP,
    1 ms), within 5 % of the rim kinematics along the pads' measured angles."""
    upper, lower, part = CASES[case]
    result = _run(upper, lower, part=part)
    assert result.lost_at is None, result.lost_reason
    assert result.slipped() == ""
    assert result.press_force == pytest.approx(4.0, rel=0.02)
    rel_p, rel_a = result.relative_errors()
    moved, turned = result.displacement, result.rotation
    print(f"{case}: moved {moved[0] * 1e3:.3f} mm (kinematics {moved[1] * 1e3:.3f}), turned "
          f"{math.degrees(turned[0]):.3f} deg ({math.degrees(turned[1]):.3f}); relative "
          f"errors {rel_p:.4f}, {rel_a:.4f}; r {result.rim_radius * 1e3:.3f} mm")
    # The position within 5 % of the larger of the predicted displacement and the rims'
    # travel (a spin about the centre predicts none; a swing about a contact moves the centre
    # less than the rims), the angle within 5 % of the predicted rotation (above 2 deg).
    travel = result.rim_radius * np.abs(result.pad_turns_achieved).max()
    assert result.position_error <= 0.05 * max(moved[1], travel)
    assert math.isnan(rel_a) or rel_a <= 0.05
    # The test can fail: the contact lines at the pads' faces (w = separation) instead of
    # their centres put a spin 23 % off.
    if not math.isnan(rel_a):
        k0 = np.searchsorted(result.history["t"], result.motion_start)
        wrong = rim_motion(result.history["pad_angles"][k0:], result.rim_radius,
                           result.contact_spacing - 0.006, result.pose_start)[-1]
        assert abs(result.pose_final[2] - wrong[2]) > 0.1 * abs(turned[1])


@pytest.mark.slow
def test_what_the_kinematics_leaves_out_is_slip_under_the_belts_friction():
    """The rims turn the part a little less than the no-slip kinematics says, because they
    must hold the belt's friction torque, and the line contacts slip under it (converged in
    the time step: 2.7 % at 0.5 ms, 2.6 % at 1 ms for the 40 x 30 box).  The wider the
    footprint, the larger the torque and the shortfall: 40 x 20 mm against 40 x 48 mm.  A
    disc of the 40 x 30 box's footprint falls short by more (5.5 % measured; the torque's arm
    is the same, 13.0 mm against 12.8 mm, but its compliant cylinder is stiffer under the
    rims), within 8 %."""
    shortfall = {}
    for part in ("box:0.040,0.020,0.005", "box:0.040,0.048,0.005", "disc:0.0195,0.005"):
        result = _run(0.3, -0.3, part=part)
        assert result.lost_at is None, result.lost_reason
        measured, predicted = result.rotation
        shortfall[part] = 1.0 - measured / predicted
        print(f"{part}: turned {math.degrees(measured):.3f} deg of {math.degrees(predicted):.3f}")
    narrow, wide, disc = shortfall.values()
    assert 0.0 < narrow < wide <= 0.05 and 0.0 < disc <= 0.08


@pytest.mark.slow
def test_rims_that_slip_on_the_part_fail_the_run(dxgrip):
    """With the pads' friction a tenth of the model's (0.09 / 0.11 against the belt's 0.32 on
    the part), the rims cannot drag the part over the belt: it stays nearly still, and the
    command says so and exits 1; at the model's friction it follows and exits 0."""
    task = "task: {times: [0.55, 1.35], upper_pad: [0, 0.3], lower_pad: [0, 0.3]}\nduration: 1.5"
    rc, out, err = dxgrip("simulate", "--scenario", "mode_c", "--quiet", "--json",
                          "--scenario-text", task + "\npad_contact: {friction_scale: 0.1}")
    summary = json.loads(out)
    assert rc == 1 and "the part did not follow the rims" in err
    assert summary["displacement_m"]["measured"] < 0.5 * summary["displacement_m"]["predicted"]
    assert summary["slipped"].startswith("the part did not follow the rims")
    rc, out, err = dxgrip("simulate", "--scenario", "mode_c", "--quiet", "--json",
                          "--scenario-text", task)
    assert rc == 0 and json.loads(out)["slipped"] is None, err


@pytest.mark.slow
def test_a_part_run_off_the_rims_stops_the_run(capsys):
    """Translated until the rims' contact lines pass its edge (4 mm of the 10.8 mm commanded):
    the run stops there with what happened, and the CLI exits 1."""
    from drake_dxgrip.cli import main

    text = ("conveyor: {p_MP: [0.0, 0.011]}\n"
            "task: {times: [0.55, 1.55], upper_pad: [0, 0.5], lower_pad: [0, 0.5]}\n"
            "duration: 1.8")
    result = run_non_grasping(load_named_station_scenario("mode_c", text=text))
    assert result.lost_at is not None and "rim ran off the part's top face" in \
        result.lost_reason
    # The part's centre was 11 mm off the contact line, 15 mm from its edge.
    assert result.pose_final[1] == pytest.approx(0.015, abs=2e-4)
    rc = main(["simulate", "--scenario", "mode_c", "--quiet", "--json", "--scenario-text",
               text])
    out = json.loads(capsys.readouterr().out)
    assert rc == 1 and out["lost_at_s"] == pytest.approx(result.lost_at)
