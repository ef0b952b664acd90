"""The shape reconstructor on open-loop exploration: pose estimation against the true pose,
body-frame samples against the true surface, tactile input, determinism and a lost grasp."""

import numpy as np
import pytest
from exploration_helpers import Run, ellipsoid_error, ellipsoid_scenario, make_exploration_task
from pydrake.math import RigidTransform

from drake_dxgrip.errors import ExplorationError
from drake_dxgrip.gripper import dxgrip_geometry
from drake_dxgrip.scenario import load_named_station_scenario
from drake_dxgrip.systems.shape_reconstructor import thin_points


def test_exploration_task_is_seeded_smooth_and_keeps_the_offset_on_the_pads():
    g = dxgrip_geometry()
    a, b, c = (make_exploration_task(6.0, seed) for seed in (3, 3, 4))
    assert a == b and a.offset != c.offset
    offset = np.array(a.offset)
    assert np.all(np.abs(offset) <= g.pad_radius - 0.006 + 1e-12)
    assert np.max(np.abs(np.diff(offset))) <= 0.02 * 0.1 + 1e-12  # offset_speed * period
    assert np.ptp(offset) > 0.005 and np.ptp(a.lower_pad) > 0.2
    assert a.times[0] == pytest.approx(0.6) and a.offset[0] == 0.0
    with pytest.raises(ExplorationError, match="margin"):
        make_exploration_task(2.0, margin=1.0)


def test_rolling_a_sphere_samples_its_radius_and_tracks_its_rotation():
    scenario = load_named_station_scenario("roll_sphere")
    r = float(scenario.object.split(":")[1])
    run = Run(scenario)
    run.advance(scenario.duration)
    # The estimate started at the contacts' midpoint with R = I.
    assert run.port("reconstructor.initial_estimate").rotation().IsExactlyIdentity()
    p_E = run.sink.points
    assert len(p_E) == run.port("reconstructor.sample_count")[0] > 500
    radius = np.linalg.norm(p_E, axis=1)
    # Samples at the contact surfaces' deepest points (and the near-deepest vertices): on the
    # object's 6 mm surface mesh, whose faces lie up to about 0.2 mm inside the sphere.  (The
    # surfaces' centroids sat 0.3-0.5 mm inside.)
    assert -0.15e-3 < np.mean(radius - r) < 0.0, np.mean(radius - r)
    assert np.all(np.abs(radius - r) < 0.35e-3), (radius.min(), radius.max())
    # The sphere turned by about d / (2 r) = 0.4 rad; the estimate's rotation since the start
    # is the true one's.
    R_true = run.true_pose().rotation() @ run.X_WO0.rotation().inverse()
    R_est = run.port("reconstructor.estimated_pose").rotation()
    assert R_true.ToAngleAxis().angle() > 0.35
    assert (R_true.inverse() @ R_est).ToAngleAxis().angle() < np.radians(2.0)
    position, angle = run.drift()
    assert position < 0.5e-3 and angle < np.radians(2.0)
    assert 0 < run.port("reconstructor.coverage")[0] < 1
    latest = run.port("reconstructor.points_E")
    np.testing.assert_array_equal(latest, run.sink.batches[-1][:2].ravel())


def test_random_exploration_of_an_ellipsoid_samples_its_surface():
    run = Run(ellipsoid_scenario(3.0, seed=0))
    run.advance(3.0)
    error = ellipsoid_error(run.points_O())
    assert len(error) > 1000
    assert abs(np.mean(error)) < 0.1e-3, np.mean(error)
    assert np.max(np.abs(error)) < 0.6e-3, np.abs(error).max()
    position, angle = run.drift()
    assert position < 0.5e-3 and angle < np.radians(4.0), (position, np.degrees(angle))


def test_tactile_centroids_give_the_surface_within_a_looser_bound():
    run = Run(ellipsoid_scenario(3.0, seed=0), use_tactile=True)
    run.advance(3.0)
    error = ellipsoid_error(run.points_O())
    assert len(error) > 1000
    # The tactile point lies on the undeformed pad; corrected by the pads' indentation model
    # (0.45 mm at 5 N on this object), the samples' mean error is a few hundredths of that.
    assert abs(np.mean(error)) < 0.1e-3, np.mean(error)
    assert np.max(np.abs(error)) < 1.2e-3, np.abs(error).max()
    position, angle = run.drift()
    assert position < 1e-3 and angle < np.radians(6.0), (position, np.degrees(angle))


def test_same_seed_same_samples():
    runs = [Run(ellipsoid_scenario(1.2, seed=5)) for _ in range(2)]
    for run in runs:
        run.advance(1.2)
    a, b = (run.sink.points for run in runs)
    assert len(a) > 100
    np.testing.assert_array_equal(a, b)


def test_no_samples_below_the_grasp_force_threshold():
    scenario = load_named_station_scenario("hold_sphere")
    run = Run(scenario, start=0.3, min_normal_force=2 * scenario.grasp.grasp_force)
    run.advance(0.5)
    assert run.port("reconstructor.sample_count")[0] == 0 and not run.sink.batches
    assert np.isnan(run.reconstructor.initial_time(run.reconstructor_context))


def test_a_lost_grasp_stops_sampling_and_keeps_the_samples():
    scenario = load_named_station_scenario("hold_sphere")
    run = Run(scenario, start=0.3)
    run.advance(0.6)
    count = run.port("reconstructor.sample_count")[0]
    kept = run.sink.points.copy()
    assert count == len(kept) > 100
    run.plant.SetFreeBodyPose(run.plant_context, run.body, RigidTransform([0.0, 0.0, -1.0]))
    X_WE = run.port("reconstructor.estimated_pose")
    run.advance(0.9)
    assert run.port("reconstructor.sample_count")[0] == count
    np.testing.assert_array_equal(run.sink.points, kept)
    assert run.port("reconstructor.estimated_pose").IsExactlyEqualTo(X_WE)


@pytest.mark.parametrize("seed", range(5))
def test_thinning_keeps_the_greedy_subset_spaced_and_maximal(seed):
    rng = np.random.default_rng(seed)
    first = rng.uniform(-1e-3, 1e-3, 3)
    candidates = rng.uniform(-3e-3, 3e-3, (int(rng.integers(1, 120)), 3))
    spacing = float(rng.uniform(2e-4, 1.5e-3))
    kept = thin_points(first, candidates, spacing)
    # The greedy pass written the plain way, one distance at a time.
    expected = [first]
    for v in candidates:
        if min(np.linalg.norm(v - k) for k in expected) >= spacing:
            expected.append(v)
    assert np.array_equal(kept, np.array(expected[1:]).reshape(-1, 3))
    # Spaced: every two kept points (and the first) at least `spacing` apart; maximal: every
    # candidate left out is nearer than that to one kept before it.
    chosen = np.vstack([first, kept])
    gaps = np.linalg.norm(chosen[:, None] - chosen[None], axis=2)
    assert np.all(gaps[np.triu_indices(len(chosen), 1)] >= spacing)
    for v in candidates:
        assert np.min(np.linalg.norm(chosen - v, axis=1)) < spacing or \
            any(np.array_equal(v, k) for k in kept)
    assert thin_points(first, np.zeros((0, 3)), spacing).shape == (0, 3)


def _sampled_roll_sphere():
    return load_named_station_scenario(
        "roll_sphere", "plant_config: {use_sampled_output_ports: true}")


@pytest.mark.parametrize("steps", [1, 2])
def test_with_sampled_ports_an_estimate_every_few_steps_tracks_the_rotation(steps):
    # The plant's sampled contact results belong to the state a step before the context's;
    # the reconstructor keeps the last two states at every plant step, so that it can read
    # the right one while updating only every `steps` plant steps.
    scenario = _sampled_roll_sphere()
    h = scenario.plant_config.time_step
    run = Run(scenario, period=steps * h)
    run.advance(scenario.duration)
    t = run.context.get_time()
    assert run.reconstructor.estimate_time(run.reconstructor_context) == pytest.approx(
        (np.floor(t / (steps * h) + 1e-9) * steps - 1) * h, abs=1e-9)
    # An update per `steps` plant steps, each handing over a batch of samples.
    updates = (scenario.duration - 0.5) / (steps * h)
    assert 0.9 * updates < len(run.sink.batches) <= updates + 1
    R_true = run.true_pose().rotation() @ run.X_WO0.rotation().inverse()
    R_est = run.port("reconstructor.estimated_pose").rotation()
    assert R_true.ToAngleAxis().angle() > 0.35
    assert (R_true.inverse() @ R_est).ToAngleAxis().angle() < np.radians(2.0)


def test_an_update_over_several_plant_steps_propagates_their_average_motion():
    # Each update propagates the estimate by the pads' motion since the last one (its twist's
    # average at the contacts' midpoints), which is exact for discrete plant steps to second
    # order: updating every 2, 4 or 8 steps gives the every-step estimate to a few
    # micro-radians and a fraction of a micrometre (measured 4.5e-6 rad, 0.4 um), where the
    # instantaneous velocities of the update's state held over its interval (the propagation
    # before) were 0.03 deg and 62 um off at 8 steps.
    scenario = _sampled_roll_sphere()
    h = scenario.plant_config.time_step
    estimates = {}
    for steps in (1, 2, 4, 8):
        run = Run(_sampled_roll_sphere(), period=steps * h)
        run.advance(scenario.duration)
        estimates[steps] = run.port("reconstructor.estimated_pose")
        if steps == 8:
            position, angle = run.drift()  # against the true pose
            assert position < 0.05e-3 and angle < np.radians(0.5), (position, angle)
    for steps in (2, 4, 8):
        X = estimates[1].inverse() @ estimates[steps]
        assert X.rotation().ToAngleAxis().angle() < np.radians(0.005), steps
        assert np.linalg.norm(X.translation()) < 1e-6, steps


def test_with_sampled_ports_the_period_must_be_whole_plant_steps():
    scenario = _sampled_roll_sphere()
    h = scenario.plant_config.time_step
    with pytest.raises(ExplorationError, match=r"the period must be a whole number of plant "
                                               r"steps \(0.003 s\); got 0.0045 s"):
        Run(scenario, period=1.5 * h)


def test_sample_and_update_steps_must_be_whole_numbers():
    from drake_dxgrip.errors import ScenarioError

    scenario = load_named_station_scenario("explore", "exploration: {sample_steps: 2}")
    assert scenario.exploration.sample_steps == 2
    for bad in ("0", "1.5"):
        with pytest.raises(ScenarioError, match=r"'exploration.sample_steps'"):
            load_named_station_scenario("explore", f"exploration: {{sample_steps: {bad}}}")
    scenario = load_named_station_scenario("explore", "exploration: {update_steps: 3}")
    assert scenario.exploration.update_steps == 3
    for bad in ("0", "2.5"):
        with pytest.raises(ScenarioError, match=r"'exploration.update_steps' must be an "
                                                r"integer"):
            load_named_station_scenario("explore", f"exploration: {{update_steps: {bad}}}")
    with pytest.raises(ExplorationError, match="sample_every must be an integer >= 1"):
        Run(_sampled_roll_sphere(), sample_every=0)


def test_sampling_every_few_updates_keeps_the_estimate_and_thins_the_samples():
    # Between samplings the contact points are the contact surfaces' centroids moved by the
    # depth measured at the last sampling: the estimate is the full update's to a small
    # fraction of its own error, with a quarter of the batches, all on the sphere.
    scenario = _sampled_roll_sphere()
    r = float(scenario.object.split(":")[1])
    runs = {}
    for every in (1, 4):
        run = Run(_sampled_roll_sphere(), sample_every=every)
        run.advance(scenario.duration)
        runs[every] = run
    full, light = runs[1], runs[4]
    assert len(light.sink.batches) == pytest.approx(len(full.sink.batches) / 4, abs=2)
    X_full = full.port("reconstructor.estimated_pose")
    X_light = light.port("reconstructor.estimated_pose")
    angle = (X_full.rotation().inverse() @ X_light.rotation()).ToAngleAxis().angle()
    assert angle < np.radians(0.2)
    assert np.linalg.norm(X_full.translation() - X_light.translation()) < 0.05e-3
    radius = np.linalg.norm(light.sink.points, axis=1)
    assert np.all(np.abs(radius - r) < 0.35e-3), (radius.min(), radius.max())
    position, angle = light.drift()
    assert position < 0.5e-3 and angle < np.radians(2.0)


def test_the_centre_correction_is_a_gain_in_zero_one_and_needs_the_fit():
    from drake_dxgrip.errors import ScenarioError

    for bad in ("-0.1", "1.5", ".nan"):
        with pytest.raises(ScenarioError, match=r"'exploration.centre_correction' must be a "
                                                r"gain in \[0, 1\]"):
            load_named_station_scenario("explore_tactile",
                                        f"exploration: {{centre_correction: {bad}}}")
    with pytest.raises(ExplorationError, match=r"centre_correction must be a gain in \[0, 1\], "
                                               r"got 2.0"):
        Run(_sampled_roll_sphere(), centre_correction=2.0)
    with pytest.raises(ExplorationError, match="centre_correction needs the online fit"):
        Run(_sampled_roll_sphere(), centre_correction=0.05, degree=None)


@pytest.mark.slow
def test_the_centre_correction_removes_the_tactile_estimates_drift_along_the_contacts():
    """The tactile estimate's origin drifts along the line between the contacts, and with it
    the upper samples in and the lower out: on explore_directed_tactile with seed 2, 0.42 mm
    in 10 s and 2.62 % rms without the correction (README).  With it (the scenario's 0.05)
    both the drift, against the true pose, and the reconstruction's error, against the
    closed-form ellipsoid, are less than two thirds of those."""
    from drake_dxgrip.runs import run_exploration

    results = {}
    for gain in (0.0, 0.05):
        scenario = load_named_station_scenario(
            "explore_directed_tactile",
            f"exploration: {{seed: 2, centre_correction: {gain}}}")
        results[gain] = run_exploration(scenario)
        assert results[gain].grasp_lost_at is None
    off, on = results[0.0], results[0.05]
    assert on.drift_position < 2 / 3 * off.drift_position, (on.drift_position,
                                                            off.drift_position)
    assert (on.accuracy["rms_radial_error_rel"]
            < 2 / 3 * off.accuracy["rms_radial_error_rel"]), (on.accuracy, off.accuracy)
