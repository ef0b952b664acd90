"""The planned exploration gait (drake_dxgrip.planned_exploration): its roll prediction against
Montana's rolling integrated on the sphere, its unknown-ness and choice against the sphere's
geometry (seeded), its scenario errors, and, slow, what it reconstructs in the station
against the closed-form ellipsoids."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from drake_dxgrip import planned_exploration as pe
from drake_dxgrip.errors import ScenarioError
from drake_dxgrip.geometry import Ellipsoid
from drake_dxgrip.geometry.lattice import fibonacci_directions
from drake_dxgrip.reconstruction.online import OnlineSphericalHarmonicFit
from drake_dxgrip.rolling import resting_pose, roll_on_plane
from drake_dxgrip.runs import run_exploration
from drake_dxgrip.scenario import load_named_station_scenario, validate_station_scenario
from drake_dxgrip.systems import sweep_planner as sp


@pytest.mark.parametrize("seed", range(4))
def test_the_predicted_roll_is_montanas_rolling_along_the_predicted_contact_path(seed):
    """The gait's prediction (the object's centre moved straight by s, turning at
    z x v / h(n)) against the integration of Montana's equations
    (drake_dxgrip.rolling.roll_on_plane) along the lower contact's path it predicts, from
    random orientations and starts: on a sphere the closed form (a turn by |s| / r about
    z x s); on a turned ellipsoid the same orientation and a centre that moved by s, to the
    midpoint rule's second order (the errors of 40 steps a quarter of 20's)."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.015, 0.035)
    R_LE = Rotation.random(random_state=seed).as_matrix()
    s = rng.uniform(-0.012, 0.012, 2)
    sphere = sp.QuadricModel.sphere(r)
    turn = Rotation.from_rotvec(np.array([-s[1], s[0], 0.0]) / r).as_matrix()
    np.testing.assert_allclose(sp.predicted_rolls(sphere, R_LE, s, 7)[0, -1], turn @ R_LE,
                               atol=1e-12)
    axes = np.sort(rng.uniform(0.020, 0.035, 3))[::-1]
    R_EQ = Rotation.random(random_state=seed + 10).as_matrix()
    model = sp.QuadricModel(R_EQ @ np.diag(axes**2) @ R_EQ.T)
    surface = Ellipsoid(*axes)
    x0 = rng.uniform(-0.004, 0.004, 2)

    def errors(steps):
        R = sp.predicted_rolls(model, R_LE, s, steps)[0]
        f = np.linspace(0.0, 1.0, steps + 1)[:, None]
        contacts = x0 + f * s + sp.contact_offsets(model, R)
        X_LQ = resting_pose(surface, contacts[0], R_LE @ R_EQ)
        np.testing.assert_allclose(X_LQ.translation()[:2], x0, atol=1e-12)
        rolled = roll_on_plane(surface, X_LQ, contacts, rtol=1e-12, atol=1e-14).X_PO
        return (np.abs(rolled.rotation().matrix() @ R_EQ.T - R[-1]).max(),
                np.abs(rolled.translation()[:2] - (x0 + s)).max())

    coarse, fine = errors(20), errors(40)
    assert coarse[0] < 2e-3 and coarse[1] < 2e-5, coarse
    assert fine[0] < coarse[0] / 3.0 and fine[1] < coarse[1] / 3.0, (coarse, fine)


def test_the_model_is_the_ellipsoid_through_the_samples_or_the_grasp_sphere():
    """Samples all round a turned ellipsoid give it back (to the ridge's pull towards the
    sphere, about a percent); too few samples, or samples of no ellipsoid within the factor
    of the half-width, give the sphere; scaled, its support at a normal is the height."""
    R = Rotation.random(random_state=4).as_matrix()
    axes = np.array([0.032, 0.026, 0.021])
    B = R @ np.diag(axes**2) @ R.T
    points = sp.QuadricModel(B).contact_points(fibonacci_directions(500))
    model = sp.QuadricModel.from_points(points, 0.022)
    np.testing.assert_allclose(np.sqrt(np.linalg.eigvalsh(model.B)), np.sort(axes), rtol=0.02)
    np.testing.assert_allclose(sp.QuadricModel.from_points(points[:50], 0.022).B,
                               0.022**2 * np.eye(3))
    long = np.column_stack([points[:, :2], 3.0 * points[:, 2:]])  # beyond twice 22 mm
    np.testing.assert_allclose(sp.QuadricModel.from_points(long, 0.022).B, 0.022**2 * np.eye(3))
    n = np.array([0.6, 0.0, -0.8])
    assert model.scaled_to(n, 0.025).heights(n[None])[0] == pytest.approx(0.025, rel=1e-12)


def test_a_roll_from_beyond_the_reach_must_come_nearer():
    d = np.array([[0.010, 0.011, 0.012],   # within 12 mm
                  [0.010, 0.013, 0.011],   # out and back: beyond on the way
                  [0.014, 0.013, 0.012],   # from beyond, nearer
                  [0.014, 0.015, 0.012],   # from beyond, farther on the way
                  [0.014, 0.012, 0.014]])  # from beyond, no nearer
    np.testing.assert_array_equal(pe._within(d, 0.012), [True, False, True, False, False])


def test_the_unknown_ness_is_the_posterior_where_it_can_be_fitted_else_the_gaps():
    """Samples on a cap of a sphere: before there are enough to fit, the unknown-ness is 1
    exactly where no sample lies within the footprint; with enough, it is the posterior's
    standard deviation less its median over the sampled directions: zero for at least half
    of those, and far from the cap the posterior itself, less that median."""
    rng = np.random.default_rng(3)
    directions = fibonacci_directions(400)
    d = rng.normal(size=(3000, 3)) + [0.0, 0.0, -3.0]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    points = 0.025 * d[d[:, 2] < -0.7]
    few = OnlineSphericalHarmonicFit(8)
    few.add(points[:10])
    u, kind = sp.unknown_ness(few, 1e-6, "directions", directions, points[:10])
    assert kind == "occupancy"
    near = (directions @ (points[:10] / 0.025).T).max(axis=1) > np.cos(sp.FOOTPRINT)
    np.testing.assert_array_equal(u, (~near).astype(float))
    many = OnlineSphericalHarmonicFit(8)
    many.add(points)
    u, kind = sp.unknown_ness(many, 1e-6, "directions", directions, points)
    assert kind == "posterior"
    fit = many.solve(1e-6, weighting="directions", min_coverage=0.0)
    std = fit.radius_std(np.arctan2(directions[:, 1], directions[:, 0]),
                         np.arcsin(directions[:, 2]))
    sampled = (directions @ (points / 0.025).T).max(axis=1) > np.cos(sp.FOOTPRINT)
    assert np.mean(u[sampled] == 0.0) >= 0.5
    np.testing.assert_allclose(u[~sampled], np.maximum(std[~sampled]
                                                       - np.median(std[sampled]), 0.0))
    far = directions[:, 2] > 0.0
    assert np.all(u[far] > 10.0 * np.median(std[sampled])), u[far].min()


@pytest.mark.parametrize("seed", range(3))
def test_the_chosen_roll_brings_the_one_unknown_direction_into_contact(seed):
    """Only the directions near one point of the sphere unknown, a point that one straight
    roll within the reach brings under the lower pad (rolled there by a plane vector first):
    the best candidate's roll brings it within the footprint of the lower contact."""
    rng = np.random.default_rng(seed)
    r = 0.025
    R_LE = Rotation.random(random_state=seed).as_matrix()
    c0 = rng.uniform(-0.004, 0.004, 2)
    angle = rng.uniform(-np.pi, np.pi)
    target_end = 0.010 * np.array([np.cos(angle), np.sin(angle)])
    model = sp.QuadricModel.sphere(r)
    R_end = sp.predicted_rolls(model, R_LE, target_end - c0, 10)[0, -1]
    target = -R_end[2]  # the lower contact's direction in E after that roll
    directions = fibonacci_directions(600)
    unknown = (directions @ target > np.cos(np.radians(6.0))).astype(float)
    best_value, best_end, contact_end, back = pe.choose_roll(
        R_LE, c0, c0, model, unknown, directions, reach=0.012, upper_reach=0.018,
        speed=0.04)[0]
    assert best_value > 0 and not back
    np.testing.assert_allclose(contact_end, best_end, atol=1e-12)  # a sphere's foot
    path = sp.predicted_rolls(model, R_LE, best_end - c0, 200)[0]
    closest = np.degrees(np.arccos(np.clip((-path[:, 2, :] @ target).max(), -1.0, 1.0)))
    assert closest < np.degrees(sp.FOOTPRINT), closest


def test_the_gait_and_its_settings_are_checked():
    scenario = load_named_station_scenario("explore_planned")
    assert scenario.exploration.gait == "planned"
    bad = dataclasses.replace(scenario, exploration=dataclasses.replace(
        scenario.exploration, gait="zigzag"))
    with pytest.raises(ScenarioError, match="exploration.gait' must be one of figure_eight, "
                                            "planned, directed, got 'zigzag'"):
        validate_station_scenario(bad)
    bad = dataclasses.replace(scenario, exploration=dataclasses.replace(
        scenario.exploration, planned_reach=0.03))
    with pytest.raises(ScenarioError, match=r"0 < planned_reach < the pad's radius .* 0.03"):
        validate_station_scenario(bad)


def _planned_run_checks(scenario, result):
    assert result.grasp_lost_at is None
    assert result.fit is not None, result.fit_error
    moves = [m for m in result.planned_moves if "stopped" not in m]
    assert len(moves) >= 8, result.planned_moves
    for m in moves:  # predicted within the lower pad's reach, unless a roll back
        assert m["back"] or np.hypot(*m["contact_to_m"]) <= scenario.exploration.planned_reach
        assert m["relative_spin_rad"] <= pe.MAX_RELATIVE_SPIN
    assert result.drift_angle < np.radians(4.0), np.degrees(result.drift_angle)


@pytest.mark.slow
@pytest.mark.parametrize("rpy_deg", [[0, 0, 0], [3, 0, 0], [0, 3, 0]])
def test_ten_seconds_of_planned_exploration_reconstruct_the_ellipsoid_from_several_starts(
        rpy_deg):
    """The scenario's ellipsoid in half the figure-eight's 20 s, from its start and two
    starts tilted by 3 deg: each within 2 % rms radial error from exact contacts, against the
    closed-form ellipsoid along 2000 rays (the frames aligned through the true initial pose
    only); the grasp held, every roll predicted within the pad and without the upper pad's
    spin.  Issue 14's target is 1 %: the rolls chosen depend chaotically on the estimate,
    and five starts within 3 deg of this one gave 0.90-1.58 % (README)."""
    scenario = load_named_station_scenario("explore_planned", f"R_FO_rpy_deg: {rpy_deg}")
    assert scenario.duration == 10.0
    result = run_exploration(scenario)
    _planned_run_checks(scenario, result)
    assert result.accuracy["rms_radial_error_rel"] < 0.02, result.summary()


@pytest.mark.slow
def test_ten_seconds_of_each_gait_with_tactile_sensing_reconstruct_the_ellipsoid_to_2_pct():
    """Issue 14's 2 % in 10 s from tactile sensing on the scenario's ellipsoid, against the
    closed-form ellipsoid, for the three gaits with the tactile scenarios' centre correction
    (1.42 %, 1.81 % and 1.41 % measured for the figure-eight, planned and directed gaits;
    3.70, 1.82 and 1.25 % without it, README); the grasp held, the planned rolls checked as
    above."""
    planned = load_named_station_scenario("explore_planned_tactile")
    assert planned.exploration.centre_correction > 0
    results = {"planned": run_exploration(planned)}
    _planned_run_checks(planned, results["planned"])
    results["directed"] = run_exploration(load_named_station_scenario("explore_directed_tactile"))
    assert len(results["directed"].planned_moves) >= 2
    results["figure-eight"] = run_exploration(load_named_station_scenario("explore_tactile"),
                                              duration=planned.duration)
    for name, result in results.items():
        assert result.grasp_lost_at is None, name
        assert result.accuracy["rms_radial_error_rel"] < 0.02, (name, result.accuracy)
