"""Exploration by rolling: the angular-velocity solve, pose estimation against the true pose,
body-frame samples against the true surface, tactile input, determinism and a lost grasp."""


import numpy as np
import pytest
from exploration_helpers import make_exploration_task, open_loop_exploration_diagram
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from drake_dxgrip.errors import ExplorationError
from drake_dxgrip.geometry import Sphere
from drake_dxgrip.geometry.lattice import fibonacci_directions
from drake_dxgrip.geometry.rotations import exp_so3
from drake_dxgrip.gripper import dxgrip_geometry
from drake_dxgrip.rolling import resting_pose, roll_on_plane, solve_angular_velocity
from drake_dxgrip.scenario import load_named_station_scenario
from drake_dxgrip.station import MakeExplorationDiagram
from drake_dxgrip.systems.exploration_gait import (
    ExplorationController,
    figure_eight,
    offset_and_angle,
)

ELLIPSOID = (0.03, 0.025, 0.022)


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
    scenario.duration_s = duration
    return scenario


def ellipsoid_error(p_O, axes=ELLIPSOID):
    """Radial distance (m) of body-frame points from the ellipsoid (negative: inside)."""
    F = np.sqrt(np.sum((p_O / np.asarray(axes)) ** 2, axis=1))
    return np.linalg.norm(p_O, axis=1) * (1.0 - 1.0 / F)


# --------------------------------------------------------------------------- pure maths


def test_angular_velocity_from_two_no_slip_contacts_and_the_soft_finger():
    rng = np.random.default_rng(1)
    for _ in range(20):
        w = rng.normal(size=3)
        o = rng.normal(size=3) * 0.01
        v_o = rng.normal(size=3) * 0.01
        c1, c2 = o + [0, 0, 0.02], o + rng.normal(size=3) * 0.005 - [0, 0, 0.02]
        n = np.array([0.0, 0.1, 1.0]) / np.linalg.norm([0.0, 0.1, 1.0])
        v1, v2 = (v_o + np.cross(w, c - o) for c in (c1, c2))
        got = solve_angular_velocity(c1, c2, v1, v2, n, w @ n)
        np.testing.assert_allclose(got, w, atol=1e-9)
    # Degenerate (n perpendicular to c2 - c1): finite, and still right perpendicular to d.
    got = solve_angular_velocity([0, 0, 0], [0, 0, 0.04], [0, 0, 0], [0.004, 0, 0],
                                 [1.0, 0, 0], 0.0)
    np.testing.assert_allclose(np.cross(got, [0, 0, 0.04]), [0.004, 0, 0], atol=1e-12)


def test_exp_so3_and_fibonacci_directions():
    w = np.array([0.3, -0.2, 0.5])
    R = exp_so3(w, 0.7)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(R @ w, w, atol=1e-12)
    assert np.arccos((np.trace(R) - 1) / 2) == pytest.approx(np.linalg.norm(w) * 0.7)
    d = fibonacci_directions(2000)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.linalg.norm(d.mean(axis=0)) < 1e-3  # spread evenly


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


def test_figure_eight_is_a_closed_c1_curve_through_the_pad_centre():
    a = 0.0075
    length = 4 * np.pi * a
    s = np.linspace(0.0, length, 2001)
    points = np.array([figure_eight(si, a)[0] for si in s])
    tangents = np.array([figure_eight(si, a)[1] for si in s])
    np.testing.assert_allclose(points[0], 0.0, atol=1e-15)
    np.testing.assert_allclose(points[-1], 0.0, atol=1e-15)
    np.testing.assert_allclose(points[1000], 0.0, atol=1e-15)  # the crossing, half-way
    # Arc length: the chord sum converges to s; the tangent is the derivative, unit, C1.
    chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert chords.sum() == pytest.approx(length, rel=1e-5)
    np.testing.assert_allclose(np.diff(points, axis=0) / chords[:, None],
                               0.5 * (tangents[1:] + tangents[:-1]), atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(tangents, axis=1), 1.0)
    assert np.max(np.linalg.norm(points, axis=1)) == pytest.approx(2 * a, rel=1e-6)


def test_offset_and_angle_solve_the_pad_frame_relation_continuously():
    rng = np.random.default_rng(2)
    phi = 0.3
    for _ in range(200):
        Delta = rng.normal(size=2) * 0.01
        d, phi_new = offset_and_angle(Delta, phi)
        c, s = np.cos(phi_new), np.sin(phi_new)
        np.testing.assert_allclose([d * c, -d * s], Delta, atol=1e-15)  # Rot(-phi) (d, 0)
        assert abs(phi_new - phi) <= np.pi / 2 + 1e-12  # the nearest of the solutions
        phi = phi_new
    assert offset_and_angle([0.0, 0.0], 1.25) == (0.0, 1.25)


def test_figure_eights_roll_a_sphere_about_an_axis_in_the_pad_plane():
    """The gait's premise, checked with the library's own rolling integrator (Montana's
    equations, independent of the controller): a figure-eight has no net turn about the pad
    normal, and repeating it repeats one rotation about a fixed axis in the pad plane."""
    sphere = Sphere(0.025)
    a = 0.0085
    s = np.linspace(0.0, 4 * np.pi * a, 1201)
    path = np.array([figure_eight(si, a)[0] for si in s])
    X0 = resting_pose(sphere, [0.0, 0.0], np.eye(3))
    once = roll_on_plane(sphere, X0, path).X_PO
    twice = roll_on_plane(sphere, once, path).X_PO
    aa1 = (X0.rotation().inverse() @ once.rotation()).ToAngleAxis()
    aa2 = (X0.rotation().inverse() @ twice.rotation()).ToAngleAxis()
    assert abs(aa1.axis()[2]) < 1e-6  # no spin about the normal: the lobes' holonomies cancel
    assert np.degrees(aa1.angle()) > 10.0  # a real roll: 13 deg for these sizes
    assert aa2.angle() == pytest.approx(2 * aa1.angle(), rel=1e-6)
    np.testing.assert_allclose(aa2.axis(), aa1.axis(), atol=1e-6)
    # Random smooth loops of the same size do not add up like that: the contact of a sphere
    # rolled on a random walk within the disk stays near where it started.


def test_exploration_controller_rejects_bad_settings():
    with pytest.raises(ExplorationError, match="sweep_radius 0.03 m must lie in"):
        ExplorationController(sweep_radius=0.03)
    with pytest.raises(ExplorationError, match="speed -1"):
        ExplorationController(speed=-1.0)
    with pytest.raises(ExplorationError, match="max_offset 0.01 m"):
        ExplorationController(max_offset=0.01)


# --------------------------------------------------------------------------- with the station


def test_rolling_a_sphere_samples_its_radius_and_tracks_its_rotation():
    scenario = load_named_station_scenario("roll_sphere")
    r = float(scenario.object.split(":")[1])
    run = Run(scenario)
    run.advance(scenario.duration_s)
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


@pytest.mark.slow
def test_closed_loop_figure_eights_put_a_spheres_contacts_where_the_kinematics_say():
    """Drake physics against the rolling kinematics: for a sphere between the co-rotating pads
    the lower contact, in the lower pad's turned frame, is the gait's path point p and the
    upper one -p (each about its pad's axis)."""
    scenario = load_named_station_scenario(
        "explore", text="{object: 'sphere:0.025', grasp: {initial_separation: 0.0505}}")
    scenario.exploration.seed = 4
    run = Run(scenario, closed_loop=True, start=0.7)
    controller = run.diagram.GetSubsystemByName("explorer")
    controller_context = controller.GetMyContextFromRoot(run.context)
    errors, excursion = [], 0.0
    for k in range(1, 41):
        run.advance(1.0 + 0.1 * k)
        phi = controller.GetOutputPort("pad_angles").Eval(controller_context)[1]
        R_PF = np.array([[np.cos(phi), np.sin(phi)], [-np.sin(phi), np.cos(phi)]])
        p = run.port("explorer.path_point_P")
        c_l = R_PF @ run.port("lower_tactile.centroid_S")[:2]
        c_u = run.port("upper_tactile.centroid_S")[:2]
        c_u = R_PF @ np.array([c_u[0], -c_u[1]])
        errors += [np.linalg.norm(c_l - p), np.linalg.norm(c_u + p)]
        excursion = max(excursion, np.linalg.norm(p))
    assert run.port("grasp.grasp_lost")[0] == 0.0
    assert excursion > 0.01  # the path went well away from the centre
    assert np.median(errors) < 1.5e-3 and np.max(errors) < 4e-3
    assert run.port("reconstructor.sample_count")[0] > 1000








@pytest.mark.slow
@pytest.mark.parametrize("name, target", [("explore", 0.01), ("explore_tactile", 0.02)])
def test_twenty_seconds_of_exploration_reconstruct_the_ellipsoid(name, target):
    """Issue 5's targets: the ellipsoid reconstructed to 1 % rms radial error (relative to its
    mean radius) from exact contact results after 20 s of exploration, to 2 % from tactile
    sensing with 1 % of full-scale noise; checked against the closed-form ellipsoid along
    2000 rays, with the frames aligned through the true initial pose only."""
    from drake_dxgrip.runs import run_exploration

    scenario = load_named_station_scenario(name)
    assert scenario.duration_s == 20.0 and scenario.object.startswith("ellipsoid")
    result = run_exploration(scenario)
    assert result.grasp_lost_at is None
    assert result.fit is not None, result.fit_error
    assert result.accuracy["rms_radial_error_rel"] < target, result.summary()
    assert result.accuracy["hausdorff"] < 1.5e-3
    # The tactile estimate's centre random-walks with the sensors' noise: 0.5-1.4 mm in 20 s
    # for different noise draws, against 0.1-0.3 mm from exact contacts.
    assert result.drift_position < (1e-3 if name == "explore" else 2.5e-3)
    assert result.drift_angle < np.radians(6.0)

