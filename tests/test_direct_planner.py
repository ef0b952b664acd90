"""The direct planning method (planner.method: direct): plans re-rolled independently and
checked against the obstacles at every sample, on the gripper's small workspace (where the
local-local planner fails) for several goals, and on the paper's corridor."""

import re

import numpy as np
import pytest
from drake_dxgrip.planners.rolling_planner import plan_rolling
from drake_dxgrip.planners.sampling import rotation_angle
from drake_dxgrip.planners.scenario import load_named_scenario, load_scenario
from pydrake.math import RotationMatrix
from scipy.spatial.transform import Rotation

from drake_dxgrip.errors import PlanningError, ScenarioError
from drake_dxgrip.rolling import roll_on_plane, state_from_pose


def _plan(scenario):
    surface = scenario.make_surface()
    obstacles = scenario.make_obstacles(surface)
    plan = plan_rolling(surface, scenario.start_pose(surface), scenario.goal_pose(surface),
                        obstacles, position_tolerance=scenario.tolerance.position,
                        angle_tolerance=scenario.tolerance.angle_rad,
                        settings=scenario.planner)
    return surface, obstacles, plan


def _check_by_rolling(scenario, surface, obstacles, plan):
    """Roll the plane path alone from the start pose (the default, tighter integration) and
    check the end against the goal and every sample against every obstacle."""
    rolled = roll_on_plane(surface, scenario.start_pose(surface), plan.plane_path)
    X_goal = scenario.goal_pose(surface)
    contact = state_from_pose(surface, rolled.X_PO, resting_tolerance=1e-6).x
    assert np.linalg.norm(contact - np.asarray(scenario.goal.contact)) <= \
        scenario.tolerance.position
    assert rotation_angle(rolled.X_PO.rotation().matrix(), X_goal.rotation().matrix()) <= \
        scenario.tolerance.angle_rad
    for X, xy in zip(rolled.poses(), rolled.x):
        assert obstacles.is_free(X, p_xy=xy), obstacles.penetrations(X, xy)
    return rolled


@pytest.mark.slow
def test_pad_reorient_plans_inside_the_pad():
    scenario = load_named_scenario("pad_reorient")
    surface, obstacles, plan = _plan(scenario)
    rolled = _check_by_rolling(scenario, surface, obstacles, plan)
    # The contact never leaves the pad (18 mm), measured on the rolled samples.
    assert np.max(np.linalg.norm(rolled.x, axis=1)) <= 0.018 + 1e-12
    assert plan.method == "direct" and plan.to_dict()["method"] == "direct"
    # Far longer than the quarter meridian it must cover, far shorter than the local-local
    # planner's pieces of ~10^4 moves (~100 m).
    assert plan.lower_bound_m == pytest.approx(0.0370, abs=5e-4)
    assert plan.lower_bound_m < plan.rolling_length_m < 3.0


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_direct_plans_other_large_turns_in_the_pad(seed):
    # Goals drawn at random (seeded) among turns of 60 degrees or more.
    rng = np.random.default_rng(seed)
    while True:
        R = Rotation.random(random_state=rng).as_matrix()
        if rotation_angle(np.eye(3), R) >= np.radians(60):
            break
    rpy = np.degrees(RotationMatrix(R).ToRollPitchYaw().vector()).round(3).tolist()
    scenario = load_named_scenario("pad_reorient",
                                   f"goal: {{contact: [0, 0], rpy_deg: {rpy}}}")
    surface, obstacles, plan = _plan(scenario)
    rolled = _check_by_rolling(scenario, surface, obstacles, plan)
    assert np.max(np.linalg.norm(rolled.x, axis=1)) <= 0.018 + 1e-12
    assert plan.rolling_length_m < 4.0


@pytest.mark.slow
def test_direct_corridor_plan_is_an_order_of_magnitude_shorter():
    scenario = load_named_scenario("paper_corridor", "planner: {method: direct}")
    surface, obstacles, plan = _plan(scenario)
    rolled = _check_by_rolling(scenario, surface, obstacles, plan)
    # The local-local plan of the same problem rolls 126 m (test_rolling_planner).
    assert 1.0 <= plan.lower_bound_m < plan.rolling_length_m < 20.0
    # The ceiling's bound (planners.length_bound), coarse here: no plan beats it, and its
    # slack never falls along the rolled plan (the plan is where the tilt presses
    # against the cap, unlike a random walk).
    from drake_dxgrip.planners.length_bound import ceiling_length_bound

    bound = ceiling_length_bound(surface, 0.25, plan.start_pose.rotation().matrix(),
                                 plan.goal_pose.rotation().matrix(),
                                 np.asarray(scenario.goal.contact) - scenario.start.contact,
                                 position_tolerance=scenario.tolerance.position,
                                 angle_tolerance=scenario.tolerance.angle_rad,
                                 sectors=64, rings=20)
    assert 8.5 < bound.length_m < plan.rolling_length_m
    slack = bound.slack(rolled.x, [X.rotation().matrix()[:2, 2] for X in rolled.poses()])
    assert (np.maximum.accumulate(slack) - slack).max() < 1e-7


@pytest.mark.slow
def test_corridor_under_a_higher_ceiling_is_planned_in_one_round(monkeypatch):
    # Under a 30 cm ceiling the ellipsoid (30 cm wide) may tilt as far as it likes, and the
    # pieces' loops grow until they press against it.  Least squares alone left three pieces
    # within 1e-3 of feasible for about 100 more evaluations (126 in all, 27 s); handed to
    # the Newton projection once near (elastic where its linearisation is empty), all ten
    # pieces are solved in about 25.
    from drake_dxgrip.planners import direct

    monkeypatch.setattr(direct, "ROUNDS", 1)
    monkeypatch.setattr(direct, "MAX_EVALUATIONS", 60)
    scenario = load_named_scenario(
        "paper_corridor", "obstacles: {corridor: {width: 0.55, height: 0.30}}\n"
                          "planner: {method: direct, objective: feasible, time_limit: 120}")
    surface, obstacles, plan = _plan(scenario)
    rolled = _check_by_rolling(scenario, surface, obstacles, plan)
    ceiling = [obstacles.signed_distances_Rp(X.rotation().matrix(), X.translation())["ceiling"]
               for X in rolled.poses()]
    assert min(ceiling) < 2e-3  # the ceiling is what the solve pressed against


def test_unknown_method_is_refused(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("object: sphere:0.05\ngoal: {contact: [0.1, 0], rpy_deg: [0, 0, 0]}\n"
                    "planner: {method: fast}\n")
    with pytest.raises(ScenarioError, match=r"planner\.method.*local_local.*direct.*'fast'"):
        load_scenario(path)


def test_direct_time_limit_too_small_is_a_clear_error():
    scenario = load_named_scenario("pad_reorient", "planner: {time_limit: 0.3}")
    with pytest.raises(PlanningError, match=r"time limit of 0.3 s|time_limit of 0.3 s"):
        _plan(scenario)


def test_direct_start_in_collision_is_refused_before_solving():
    scenario = load_named_scenario("pad_reorient",
                                   "start: {contact: [0.03, 0], rpy_deg: [0, 0, 0]}")
    with pytest.raises(PlanningError, match="start pose .*outside the workspace"):
        _plan(scenario)


def test_jet_in_mixed_charts_is_each_charts_jet():
    from drake_dxgrip.geometry import Ellipsoid, SphericalHarmonicSurface

    rng = np.random.default_rng(0)
    for surface in (Ellipsoid(0.03, 0.025, 0.022),
                    SphericalHarmonicSurface([0.03, 0.001, -0.002, 0.0015])):
        charts = rng.integers(0, 3, 40)
        u, v = rng.uniform(-3, 3, 40), rng.uniform(-1.0, 1.0, 40)
        mixed = surface.surface_jet_in_charts(charts, u, v)
        for i in range(40):
            one = surface.surface_jet(int(charts[i]), u[i], v[i])
            for a, b in zip(mixed, one):
                assert np.allclose([c[i] for c in a], b, rtol=1e-12, atol=1e-15)


def test_batched_signed_distances_are_the_per_pose_ones():
    from drake_dxgrip.planners.obstacles import Obstacles

    from drake_dxgrip.geometry import Ellipsoid
    from drake_dxgrip.rolling import resting_pose

    surface = Ellipsoid(0.15, 0.12, 0.10)
    obstacles = Obstacles(surface, corridor=(0.6, 0.3),
                          boxes=[([0.4, 0.25, 0.05], [0.1, 0.1, 0.1])])
    rng = np.random.default_rng(3)
    R = Rotation.random(30, random_state=rng).as_matrix()
    poses = [resting_pose(surface, rng.uniform([-0.1, -0.2], [0.6, 0.2]), R_i) for R_i in R]
    names, sd = obstacles.signed_distances_batch(
        np.array([X.rotation().matrix() for X in poses]),
        np.array([X.translation() for X in poses]), near=np.inf)
    for X, row in zip(poses, sd):
        one = obstacles.signed_distances(X)
        assert row == pytest.approx([one[name] for name in names], abs=1e-9)


def test_piece_jacobian_is_the_derivative_of_the_residual():
    from drake_dxgrip.planners import direct, optimization
    from drake_dxgrip.planners.obstacles import Obstacles

    from drake_dxgrip.geometry import Ellipsoid
    from drake_dxgrip.rolling import resting_pose

    surface = Ellipsoid(0.15, 0.15, 0.10)
    obstacles = Obstacles(surface, corridor=(0.55, 0.25))
    a = state_from_pose(surface, resting_pose(surface, [0.0, 0.0], np.eye(3)))
    b = state_from_pose(surface, resting_pose(
        surface, [0.1, 0.0], RotationMatrix.MakeZRotation(0.15).matrix()))
    shape = optimization.PathShape(control_points=8, chunks=4, segments=3)
    C, states = direct._guess(surface, a, b, shape, 0.04, np.random.default_rng(0), 0.0)
    pieces = optimization._PieceSet(surface, obstacles, shape, [a], [b],
                                    [[a.chart] + [s.chart for s in states]], margin=0.0,
                                    scale=surface.inner_radius)
    z = pieces.pack([C], [[np.r_[s.u, s.psi] for s in states]])
    J = pieces.jacobian(z).toarray()
    rows = 3 * shape.chunks  # the defects (the hinges switch with the sign)
    r0 = pieces.residual(z)[:rows]
    h = 1e-6
    numeric = np.column_stack([(pieces.residual(z + h * e)[:rows] - r0) / h
                               for e in np.eye(len(z))])
    assert np.abs(J[:rows] - numeric).max() < 1e-4 * max(1.0, np.abs(numeric).max())


# -- the shortening stage (objective "shortest") ------------------------------------------------


def _straight_roll_scenario(extra=""):
    # A sphere of 5 cm rolled 10 cm along x turns by 0.1 / 0.05 = 2 rad about y: the straight
    # roll reaches this goal, and no plan is shorter than the 10 cm its contact must move.
    rpy = np.degrees(RotationMatrix.MakeYRotation(2.0).ToRollPitchYaw().vector()).tolist()
    return load_scenario(text=f"object: sphere:0.05\n"
                              f"goal: {{contact: [0.1, 0], rpy_deg: {rpy}}}\n"
                              f"planner: {{method: direct{extra}}}\n")


@pytest.mark.slow
def test_shortening_finds_the_straight_roll():
    # A step budget, not a time budget: 10 s of shortening fell short of 5 % on a loaded
    # machine; 20 steps reach 2.2 %, 40 steps 0.0 % (measured).
    scenario = _straight_roll_scenario(", optimisation_time_limit: 300, optimisation_steps: 30")
    surface, obstacles, plan = _plan(scenario)
    _check_by_rolling(scenario, surface, obstacles, plan)
    assert plan.lower_bound_m == pytest.approx(0.1, abs=1e-9)
    # Before shortening: the guess's loops (about 0.6 m); after: within 5 % of the straight roll.
    first, last = plan.length_history[0][1], plan.length_history[-1][1]
    assert first > 3.0 * plan.lower_bound_m
    assert last == pytest.approx(plan.rolling_length_m, rel=1e-12)
    assert plan.rolling_length_m <= 1.05 * plan.lower_bound_m
    lengths = [m for _, m in plan.length_history]
    assert all(b < a for a, b in zip(lengths, lengths[1:]))  # only shorter steps are kept
    assert plan.initial_plane_path is not None
    assert np.isclose(np.linalg.norm(np.diff(plan.initial_plane_path, axis=0), axis=1).sum(),
                      first)


@pytest.mark.slow
def test_a_step_limit_makes_the_plan_the_same_whatever_the_time():
    """With optimisation_steps the shortening stops after that many steps, not at a time: the
    same plan with a generous time limit and with one ten times larger (the time limit alone
    ends after as many steps as the machine manages); 0 steps leaves the first plan."""
    plans = [_plan(_straight_roll_scenario(f", optimisation_time_limit: {limit}, "
                                           f"optimisation_steps: 6"))[2] for limit in (30, 300)]
    assert np.array_equal(plans[0].plane_path, plans[1].plane_path)
    assert plans[0].rolling_length_m < plans[0].length_history[0][1]  # it did shorten
    unshortened = _plan(_straight_roll_scenario(", optimisation_steps: 0"))[2]
    assert unshortened.rolling_length_m == pytest.approx(plans[0].length_history[0][1],
                                                         rel=1e-12)
    with pytest.raises(ScenarioError, match="'planner.optimisation_steps' must be an integer"):
        _straight_roll_scenario(", optimisation_steps: -1")


def test_objective_feasible_returns_the_first_plan():
    scenario = _straight_roll_scenario(", objective: feasible")
    surface, obstacles, plan = _plan(scenario)
    _check_by_rolling(scenario, surface, obstacles, plan)
    assert len(plan.length_history) == 1 and plan.initial_plane_path is None
    assert plan.rolling_length_m == pytest.approx(plan.length_history[0][1], rel=1e-12)
    assert plan.rolling_length_m > 3.0 * plan.lower_bound_m  # the guess's three loops
    assert plan.to_dict()["length_history"] == [list(map(float, plan.length_history[0]))]


def test_a_shortened_plan_that_fails_its_check_falls_back_with_a_warning(monkeypatch):
    from drake_dxgrip.planners import direct

    real = direct.shorten_pieces

    def broken(pieces, z, **kwargs):
        # A real shortening run whose result is then pushed off the rolling constraint: the
        # re-roll from the start misses the goal, and the check must catch it.
        pieces, z = real(pieces, z, **kwargs)
        return pieces, z + 0.05 * np.r_[np.ones(pieces.n_ctrl),
                                        np.zeros(len(z) - pieces.n_ctrl)]

    monkeypatch.setattr(direct, "shorten_pieces", broken)
    scenario = _straight_roll_scenario(", optimisation_time_limit: 1")
    with pytest.warns(UserWarning, match=r"the shortened plan .* failed its check, the direct "
                                         r"plan, rolled from the start, ends .* from the goal"):
        surface, obstacles, plan = _plan(scenario)
    _check_by_rolling(scenario, surface, obstacles, plan)
    assert plan.initial_plane_path is None
    assert plan.rolling_length_m == pytest.approx(plan.length_history[0][1], rel=1e-12)


def _one_piece(seed=0, height=0.25):
    from drake_dxgrip.planners import direct, optimization
    from drake_dxgrip.planners.obstacles import Obstacles

    from drake_dxgrip.geometry import Ellipsoid
    from drake_dxgrip.rolling import resting_pose

    surface = Ellipsoid(0.15, 0.15, 0.10)
    obstacles = Obstacles(surface, corridor=(0.55, height))
    a = state_from_pose(surface, resting_pose(surface, [0.0, 0.0], np.eye(3)))
    b = state_from_pose(surface, resting_pose(
        surface, [0.1, 0.0], RotationMatrix.MakeZRotation(0.15).matrix()))
    shape = optimization.PathShape(control_points=16, chunks=8, segments=3)  # as direct's
    C, states = direct._guess(surface, a, b, shape, 0.04, np.random.default_rng(seed), 0.0)
    pieces = optimization._PieceSet(surface, obstacles, shape, [a], [b],
                                    [[a.chart] + [s.chart for s in states]], margin=0.0,
                                    scale=surface.inner_radius)
    return pieces, pieces.pack([C], [[np.r_[s.u, s.psi] for s in states]])


def test_length_model_is_the_lengths_derivatives():
    pieces, z = _one_piece()
    (length, g, H), = pieces.length_model(z)
    assert length == pytest.approx(pieces.lengths(z)[0], rel=1e-12)
    h = 1e-6
    E = np.eye(len(z))
    numeric_g = np.array([(pieces.lengths(z + h * e)[0] - pieces.lengths(z - h * e)[0]) / (2 * h)
                          for e in E])
    assert np.abs(g - numeric_g).max() < 1e-6 * np.abs(numeric_g).max()
    numeric_H = np.column_stack([(pieces.length_model(z + h * e)[0][1]
                                  - pieces.length_model(z - h * e)[0][1]) / (2 * h) for e in E])
    assert np.abs(H - numeric_H).max() < 1e-4 * np.abs(numeric_H).max()
    assert np.linalg.eigvalsh(H).min() > -1e-9 * np.abs(H).max()  # convex: the QP is


def test_restoration_converges_quadratically_to_the_feasible_set():
    from drake_dxgrip.planners import optimization

    pieces, z = _one_piece()
    z, ok = optimization.solve_pieces(pieces, z)
    assert ok.all()
    rng = np.random.default_rng(4)
    moved = z + 1e-3 * rng.normal(size=z.shape)
    defects = []
    for _ in range(4):
        d, _ = pieces.piece_residuals(moved)[0]
        defects.append(np.abs(d).max())
        moved = moved + optimization._qp_step(pieces, moved, optimization.TRUST_MAX,
                                              shorten=False)
    assert defects[0] > 1e-4
    # Each Newton step at least squares the defect (up to a constant) until it is below the
    # feasibility threshold, where the finite-difference Jacobian's round-off takes over.
    for a, b in zip(defects, defects[1:]):
        assert b < max(10.0 * a * a, optimization.FEASIBLE_DEFECT)
    assert defects[-1] < optimization.FEASIBLE_DEFECT
    restored, ok = optimization.restore(pieces, z + 1e-3 * rng.normal(size=z.shape))
    assert ok and pieces.piece_feasible(restored).all()


def test_an_unsolved_piece_is_described_by_what_blocks_it():
    # The initial guess of a piece under a ceiling 5 mm above the resting ellipsoid (20 cm
    # tall): its loops tilt it through the ceiling, and it does not end at the goal.  Both
    # numbers are measured again by rolling the guess's polyline with the adaptive integrator.
    from drake_dxgrip.geometry.rotations import wrap_angle
    from drake_dxgrip.rolling import change_chart, poses_from_states, roll_from_state

    pieces, z = _one_piece(height=0.205)
    text = pieces.blocking(z, 0)
    m = re.fullmatch(r"defect ([\d.e-]+) rad in (u|v|psi) between the end of chunk 8 of 8 and "
                     r"the goal state; deepest violation: ceiling, by ([\d.]+) mm", text)
    assert m, text
    a, b = pieces.starts[0], pieces.goals[0]
    rolled = roll_from_state(pieces.surface, a, pieces.vertices(z)[0], rtol=1e-10, atol=1e-12)
    end = change_chart(pieces.surface, rolled.final_state, b.chart)
    defect = max(abs(wrap_angle(x)) for x in np.r_[end.u, end.psi] - np.r_[b.u, b.psi])
    assert float(m[1]) == pytest.approx(defect, rel=1e-3)
    R, p = poses_from_states(pieces.surface, rolled.chart, rolled.u, rolled.x, rolled.psi)
    ceiling = min(pieces.obstacles.signed_distances_Rp(R_i, p_i)["ceiling"]
                  for R_i, p_i in zip(R, p))
    assert ceiling < -1e-3
    assert float(m[3]) == pytest.approx(-ceiling * 1e3, rel=0.02)


def test_unsolved_pieces_are_reported_with_what_blocks_them(monkeypatch):
    from drake_dxgrip.planners import direct

    monkeypatch.setattr(direct, "ROUNDS", 1)
    monkeypatch.setattr(direct, "MAX_EVALUATIONS", 2)  # far too few: no piece is solved
    scenario = load_named_scenario("pad_reorient")
    with pytest.raises(PlanningError, match=(
            r"solved 0 of 9 pieces in 1 round of guesses; not solved: pieces \[0, 1, .*"
            r"blocking it after the last round: defect [\d.e-]+ rad in (u|v|psi) between the "
            r"end of chunk \d of 8 and (the goal state|the start of chunk \d); "
            r"(deepest violation: the workspace disk \(radius 0.018 m\), by [\d.]+ mm|"
            r"no obstacle or workspace violation)\)")):
        _plan(scenario)


# -- state constraints (the execution issue's hook) -------------------------------------------


def _half_plane(y_min):
    """A state constraint: the contact point on the plane at y >= y_min (metres)."""
    def constraint(R_PO, p_PO, p_xy):
        return [f"contact y >= {y_min:g} m"], (p_xy[:, 1] - y_min)[:, None]
    return constraint


def _plan_with(scenario, constraint):
    surface = scenario.make_surface()
    obstacles = scenario.make_obstacles(surface)
    plan = plan_rolling(surface, scenario.start_pose(surface), scenario.goal_pose(surface),
                        obstacles, position_tolerance=scenario.tolerance.position,
                        angle_tolerance=scenario.tolerance.angle_rad,
                        settings=scenario.planner, state_constraints=constraint)
    return surface, obstacles, plan


def test_state_constraints_hold_at_every_rolled_sample():
    scenario = _straight_roll_scenario(", objective: feasible")
    # Without the constraint the first plan's loops reach y = -4 mm (measured); the
    # constraint y >= -1 mm is then active.
    surface, obstacles, free = _plan_with(scenario, None)
    rolled_free = _check_by_rolling(scenario, surface, obstacles, free)
    assert rolled_free.x[:, 1].min() < -0.002
    for extra in (", objective: feasible", ", optimisation_time_limit: 300, optimisation_steps: 6"):
        scenario = _straight_roll_scenario(extra)
        surface, obstacles, plan = _plan_with(scenario, _half_plane(-0.001))
        rolled = _check_by_rolling(scenario, surface, obstacles, plan)
        assert rolled.x[:, 1].min() >= -0.001


def test_state_constraints_violated_at_the_start_are_refused():
    scenario = _straight_roll_scenario()
    with pytest.raises(PlanningError, match=r"the start pose violates the state constraint "
                                            r"'contact y >= 0.01 m' by 0.01"):
        _plan_with(scenario, _half_plane(0.01))


def test_state_constraints_need_the_direct_method():
    scenario = load_scenario(text="object: sphere:0.05\ngoal: {contact: [0.1, 0]}\n")
    with pytest.raises(PlanningError, match="state_constraints need planner.method 'direct'"):
        _plan_with(scenario, _half_plane(-0.01))


@pytest.mark.slow
def test_a_free_goal_yaw_is_reached_by_the_straight_roll():
    # The straight roll's goal turned 90 degrees about the plane's normal: with the yaw fixed
    # that turn takes loops (holonomy), with it free the straight roll (0.1 m) reaches the
    # goal's tilt, and the shortening finds it.
    scenario = _straight_roll_scenario(", optimisation_time_limit: 300, optimisation_steps: 40")
    surface = scenario.make_surface()
    obstacles = scenario.make_obstacles(surface)
    X_goal = scenario.goal_pose(surface)
    R_goal = RotationMatrix.MakeZRotation(np.pi / 2) @ X_goal.rotation()
    from pydrake.math import RigidTransform
    X_goal = RigidTransform(R_goal, X_goal.translation())
    plan = plan_rolling(surface, scenario.start_pose(surface), X_goal, obstacles,
                        position_tolerance=scenario.tolerance.position,
                        angle_tolerance=scenario.tolerance.angle_rad,
                        settings=scenario.planner, free_goal_yaw=True)
    rolled = roll_on_plane(surface, scenario.start_pose(surface), plan.plane_path)
    contact = state_from_pose(surface, rolled.X_PO, resting_tolerance=1e-6).x
    assert np.linalg.norm(contact - [0.1, 0.0]) <= scenario.tolerance.position
    R_end = rolled.X_PO.rotation().matrix()
    # The plane's normal in O (the tilt) is the goal's; the turn about it is not.
    tilt = np.arccos(np.clip(R_end[2] @ R_goal.matrix()[2], -1.0, 1.0))
    assert tilt <= scenario.tolerance.angle_rad
    assert rotation_angle(R_end, R_goal.matrix()) > 10 * scenario.tolerance.angle_rad
    assert plan.angle_error_rad == pytest.approx(tilt, abs=1e-6)
    assert plan.rolling_length_m <= 1.05 * 0.1


def test_a_free_goal_yaw_needs_the_direct_method():
    scenario = load_scenario(text="object: sphere:0.05\ngoal: {contact: [0.1, 0]}\n")
    surface = scenario.make_surface()
    with pytest.raises(PlanningError, match="free_goal_yaw needs planner.method 'direct'"):
        plan_rolling(surface, scenario.start_pose(surface), scenario.goal_pose(surface),
                     scenario.make_obstacles(surface), position_tolerance=0.001,
                     angle_tolerance=0.01, free_goal_yaw=True)
