"""The figure-eight exploration gait: its path and pad-frame relation in closed form, the roll
it gives a sphere by the rolling kinematics, and the contacts it gives one in the station."""

import numpy as np
import pytest
from exploration_helpers import Run

from drake_dxgrip.errors import ExplorationError
from drake_dxgrip.geometry import Sphere
from drake_dxgrip.rolling import resting_pose, roll_on_plane
from drake_dxgrip.scenario import load_named_station_scenario
from drake_dxgrip.systems.exploration_gait import (
    ExplorationController,
    figure_eight,
    offset_and_angle,
)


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
    # Both contacts (and near-deepest vertices) at nearly every sampling, one per
    # update_steps * sample_steps plant steps.
    e = scenario.exploration
    samplings = (run.context.get_time() - e.start_time) / (
        e.update_steps * e.sample_steps * scenario.plant_config.time_step)
    assert run.port("reconstructor.sample_count")[0] > 2 * 0.9 * samplings
