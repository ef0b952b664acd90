"""Figure-eights directed at the unknown (``exploration.gait: directed``): the controller
follows the orientation it is given, the planner chooses the one whose roll (Montana's
equations integrated on a sphere, independently of the planner's prediction) carries a
contact towards the one unsampled cap, and, slow, what the gait reconstructs in the station
against the closed-form ellipsoid."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_dxgrip.errors import ExplorationError
from drake_dxgrip.geometry import Sphere
from drake_dxgrip.geometry.lattice import fibonacci_directions
from drake_dxgrip.geometry.rotations import rot2
from drake_dxgrip.gripper import crank_angles_for
from drake_dxgrip.rolling import resting_pose, roll_on_plane
from drake_dxgrip.runs import run_exploration
from drake_dxgrip.scenario import load_named_station_scenario
from drake_dxgrip.station import MakeDxGripStation
from drake_dxgrip.systems import sweep_planner as sp
from drake_dxgrip.systems.exploration_gait import ExplorationController, figure_eight

LOBE = 0.0075  # the controller's default sweep radius, halved


def _controller_paths(theta, times):
    """The path points of a default ExplorationController (no contacts seen) at ``times``,
    with ``sweep_orientation`` fixed to ``theta`` (None: not connected)."""
    builder = DiagramBuilder()
    controller = builder.AddSystem(ExplorationController(start_time=0.1))
    nan = builder.AddSystem(ConstantVectorSource(np.full(3, np.nan)))
    for side in ("upper", "lower"):
        builder.Connect(nan.get_output_port(), controller.GetInputPort(f"{side}_centroid_S"))
    if theta is not None:
        source = builder.AddSystem(ConstantVectorSource([theta]))
        builder.Connect(source.get_output_port(), controller.GetInputPort("sweep_orientation"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = controller.GetMyContextFromRoot(simulator.get_context())
    out = []
    for t in times:
        simulator.AdvanceTo(t)
        out.append(controller.GetOutputPort("path_point_P").Eval(context).copy())
    return np.array(out)


def _distance_to_figure_eight(points):
    s = np.linspace(0.0, 4 * np.pi * LOBE, 4001)
    curve = np.array([figure_eight(si, LOBE)[0] for si in s])
    return np.min(np.linalg.norm(points[:, None, :] - curve[None], axis=2), axis=1)


def test_the_controller_follows_the_orientation_it_is_given_after_its_first_figure_eight():
    """The first figure-eight (before any choice) is the seeded one; from the second on, the
    path point lies on the figure-eight turned by the connected orientation.  A NaN there
    leaves the seeded orientations, as if nothing were connected."""
    first = 0.1 + 2.4  # the first figure-eight (94 mm at 5 cm/s, the first second ramped)
    times = np.linspace(0.3, 7.0, 68)
    free = _controller_paths(None, times)
    for theta in (2.2, -0.9):  # the seeded ones are 0.88 and 0.76 rad (mod pi) here
        given = _controller_paths(theta, times)
        np.testing.assert_allclose(given[times < first - 0.1], free[times < first - 0.1])
        later = given[(times > first + 0.6) & (np.linalg.norm(given, axis=1) > 1e-4)]
        assert len(later) > 20
        on = _distance_to_figure_eight(later @ rot2(theta))  # rot2(-theta) p, row-wise
        assert on.max() < 2e-5, on.max()
        # ... and not on the seeded one's (which the free controller follows).
        seeded = free[(times > first + 0.6) & (np.linalg.norm(free, axis=1) > 1e-4)]
        assert np.median(_distance_to_figure_eight(seeded @ rot2(theta))) > 1e-3
    np.testing.assert_allclose(_controller_paths(np.nan, times), free)


@pytest.fixture(scope="module")
def planner_setup():
    """A SweepPlanner on the explore_directed station's plant, the jaws 50 mm apart, and the
    frame L of its lower pad (its default pose)."""
    scenario = load_named_station_scenario("explore_directed")
    plant = MakeDxGripStation(scenario).GetSubsystemByName("plant")
    context = plant.CreateDefaultContext()
    q_upper, q_lower = crank_angles_for(0.05, 0.0)
    plant.GetJointByName("upper_crank_joint").set_angle(context, q_upper)
    plant.GetJointByName("lower_crank_joint").set_angle(context, q_lower)
    X_WL, _ = sp.lower_pad_frame(plant, context)
    height, offset = sp.half_width_and_offset(plant, context)
    assert height == pytest.approx(0.025, abs=1e-9) and abs(offset) < 1e-9
    return plant, context, X_WL


def _choose(planner_setup, points_E):
    plant, plant_context, X_WL = planner_setup
    planner = sp.SweepPlanner(plant, lobe_radius=0.0085)
    context = planner.CreateDefaultContext()
    planner.GetInputPort("state").FixValue(
        context, plant.GetPositionsAndVelocities(plant_context))
    X_LE = RigidTransform([0.0, 0.0, 0.025])  # E aligned with L, resting on the pad
    planner.GetInputPort("estimated_pose").FixValue(context, X_WL @ X_LE)
    if len(points_E):
        planner.add(points_E)
    return float(planner.GetOutputPort("sweep_orientation").Eval(context)[0]), planner


@pytest.mark.parametrize("azimuth_deg", [0.0, 100.0, 230.0])
def test_the_planner_rolls_a_contact_into_the_one_unsampled_cap(planner_setup, azimuth_deg):
    """A 25 mm sphere sampled everywhere but a 35 deg cap centred 30 deg below its equator
    (E aligned with L: the lower contact 60 deg from the cap's centre, the upper 120 deg).
    Along two figure-eights of the orientation chosen, integrated by Montana's equations
    (drake_dxgrip.rolling.roll_on_plane, not the planner's prediction), the lower contact
    must come well inside the cap, within 2 deg of the closest that any of twelve
    orientations 30 deg apart brings it; the figure-eight turned by pi (the opposite roll)
    stays 10 deg farther out."""
    r, lobe = 0.025, 0.0085
    a = np.radians(azimuth_deg)
    cap = np.array([np.cos(a) * np.cos(np.radians(30)), np.sin(a) * np.cos(np.radians(30)),
                    -np.sin(np.radians(30))])
    d = fibonacci_directions(3000)
    points = r * d[d @ cap < np.cos(np.radians(35.0))]
    theta, planner = _choose(planner_setup, points)
    assert planner.choices[-1]["theta_rad"] == theta
    assert planner.choices[-1]["unknown"] == "posterior"
    sphere = Sphere(r)
    s = np.linspace(0.0, 4 * np.pi * lobe, 101)
    loop = np.array([figure_eight(si, lobe)[0] for si in s])

    def closest(th):  # the lower contact's least angle to the cap's centre, deg
        X, least = resting_pose(sphere, [0.0, 0.0], np.eye(3)), 180.0
        for _ in range(sp.SWEEP_LOOKAHEAD):
            rolled = roll_on_plane(sphere, X, loop @ rot2(th).T)
            X = rolled.X_PO
            for state in rolled.states:
                p = sphere.point(state.chart, *state.u)
                least = min(least, np.degrees(np.arccos(p @ cap / np.linalg.norm(p))))
        return least

    chosen = closest(theta)
    best = min(closest(th) for th in np.radians(np.arange(0.0, 360.0, 30.0)))
    assert chosen < 20.0 and chosen < best + 2.0, (np.degrees(theta), chosen, best)
    assert closest(theta + np.pi) > chosen + 10.0


def test_the_planner_leaves_the_choice_to_the_controller_until_it_has_samples(planner_setup):
    theta, planner = _choose(planner_setup, np.zeros((0, 3)))
    assert np.isnan(theta) and planner.choices == []
    with pytest.raises(ExplorationError, match="lobe_radius -0.001 m must be positive"):
        sp.SweepPlanner(planner_setup[0], lobe_radius=-0.001)


@pytest.mark.slow
@pytest.mark.parametrize("rpy_deg, seed", [([0, 0, 0], 0), ([0, 0, 0], 2), ([0, 3, 0], 0)])
def test_ten_seconds_of_directed_figure_eights_reconstruct_the_ellipsoid(rpy_deg, seed):
    """Issue 14's 1 % in 10 s on the scenario's ellipsoid from exact contacts, against the
    closed-form ellipsoid along 2000 rays (the frames aligned through the true initial pose
    only), from two seeds (the first figure-eight's orientation) and a tilted start: within
    1.2 % each (0.53-1.03 % measured over four seeds and five starts, README), the grasp held
    and every figure-eight after the first chosen by the planner."""
    scenario = load_named_station_scenario(
        "explore_directed", f"{{R_FO_rpy_deg: {rpy_deg}, exploration: {{seed: {seed}}}}}")
    assert scenario.duration == 10.0 and scenario.exploration.gait == "directed"
    result = run_exploration(scenario)
    assert result.grasp_lost_at is None
    assert result.fit is not None, result.fit_error
    assert len(result.planned_moves) >= 2, result.planned_moves
    assert all(np.isfinite(m["theta_rad"]) for m in result.planned_moves)
    assert result.accuracy["rms_radial_error_rel"] < 0.012, result.summary()
