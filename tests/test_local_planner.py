"""The local-local planner: loops compose as the group law says (checked by rolling), the
planner reaches nearby goals within tolerance and within its a-priori move bound, and its
trajectories stay in a ball of radius C * delta around the start (the local-local property)."""

import numpy as np
import pytest
from drake_dxgrip.planners.local import closest_lattice_vector, gauss_reduce, plan_local
from drake_dxgrip.planners.loops import LoopFactory, plane_map

from drake_dxgrip.errors import PlanningError
from drake_dxgrip.geometry import Ellipsoid, Sphere, SphericalHarmonicSurface
from drake_dxgrip.geometry.harmonics import degree_order, n_coefficients
from drake_dxgrip.geometry.rotations import wrap_angle
from drake_dxgrip.rolling import RollingState, change_chart, roll_from_state

Y00 = 1.0 / np.sqrt(4.0 * np.pi)


def convex_harmonic_surface(seed=5):
    rng = np.random.default_rng(seed)
    degrees, _ = degree_order(4)
    c = 0.02 * rng.standard_normal(n_coefficients(4)) / (1 + degrees) ** 2
    c[0] = 0.06 / Y00
    return SphericalHarmonicSurface(c)


SURFACES = [Sphere(0.06), Ellipsoid(0.15, 0.15, 0.10), Ellipsoid(0.15, 0.12, 0.08),
            convex_harmonic_surface()]


def roll_plan(surface, start, path):
    return roll_from_state(surface, start, path, rtol=1e-10, atol=1e-12)


def execute(loops, state):
    """Plane path of loops executed from state, and the effect the group law predicts."""
    x, psi, path, effect = state.x.copy(), state.psi, [state.x.copy()], None
    for loop in loops:
        A = plane_map(psi)
        for seg in loop.segments:
            x = x + A @ seg
            path.append(x.copy())
        psi += loop.dpsi
        effect = loop.effect if effect is None else effect.then(loop.effect)
    return np.array(path), effect


@pytest.mark.parametrize("surface", SURFACES[1:], ids=repr)
def test_loop_effects_compose_as_rolling_says(surface):
    base = surface.locate(surface.point_in_direction([0.2, -0.3, -1.0]))
    factory = LoopFactory(surface, base)
    a, b = factory.quadrilateral(0.3, 0.04), factory.quadrilateral(1.9, 0.03)
    assert a.dpsi > 0 and a.moves == 4
    start = RollingState(base.chart, base.u, [0.1, -0.2], 0.7)
    for loops in ([a], [a.reversed()], [a, b], [b.reversed(), a, b, a.reversed()]):
        path, effect = execute(loops, start)
        end = change_chart(surface, roll_plan(surface, start, path).final_state, base.chart)
        assert np.allclose(end.u, base.u, atol=1e-8)  # the contact came back
        assert wrap_angle(end.psi - start.psi - effect.dpsi) == pytest.approx(0, abs=1e-8)
        assert np.allclose(end.x, start.x + plane_map(start.psi) @ effect.w, atol=1e-12)
    # A loop and its reversal cancel; holonomy grows like K rho^2.
    assert a.effect.then(a.reversed().effect).dpsi == pytest.approx(0, abs=1e-14)
    K = surface.local_geometry(base.chart, *base.u).gaussian_curvature
    small = factory.quadrilateral(0.3, 0.005)
    assert small.dpsi == pytest.approx(K * 0.005**2, rel=0.05)


def test_closest_lattice_vector_is_exact_on_random_bases():
    rng = np.random.default_rng(0)
    for _ in range(200):
        b1, b2 = rng.normal(size=2), rng.normal(size=2)
        if abs(b1[0] * b2[1] - b1[1] * b2[0]) < 0.2:
            continue
        B, U = gauss_reduce(b1, b2)
        assert round(abs(np.linalg.det(U))) == 1
        assert np.allclose(np.column_stack([b1, b2]) @ U, B)
        target = rng.normal(size=2) * 2
        c, err = closest_lattice_vector(B, target)
        grid = np.array([[i, j] for i in range(-60, 61) for j in range(-60, 61)])
        brute = np.min(np.linalg.norm(grid @ B.T - target, axis=1))
        assert err == pytest.approx(brute, abs=1e-12)


def random_nearby_goal(surface, start, delta, rng):
    """A goal within delta of start: contact moved by up to delta on the object, plane contact
    by up to delta, psi by up to delta / L (L the object's inner radius)."""
    p0 = surface.point(start.chart, *start.u)
    geo = surface.local_geometry(start.chart, *start.u)
    t = rng.normal(size=2)
    t *= rng.uniform(0.3, 1.0) * delta / np.linalg.norm(t)
    target = surface.locate(p0 + geo.gauss_frame[:, :2] @ t)
    dx = rng.normal(size=2)
    dx *= rng.uniform(0.3, 1.0) * delta / np.linalg.norm(dx)
    dpsi = rng.uniform(-1, 1) * delta / surface.inner_radius
    return RollingState(target.chart, target.u, start.x + dx, start.psi + dpsi)


def excursion(surface, start, rolled):
    """Largest distance of the rolled trajectory from the start, in the metric
    max(|p(u) - p(u0)|, |x - x0|, L |psi - psi0|)."""
    p0 = surface.point(start.chart, *start.u)
    d_u = np.linalg.norm(rolled.contact_points_O - p0, axis=1).max()
    d_x = np.linalg.norm(rolled.x - start.x, axis=1).max()
    psi = np.array([change_chart(surface, rolled.history_state(i), start.chart).psi
                    for i in range(0, len(rolled.s), 5)])
    d_psi = surface.inner_radius * np.abs([wrap_angle(p - start.psi) for p in psi]).max()
    return max(d_u, d_x, d_psi)


@pytest.mark.slow
@pytest.mark.parametrize("surface", SURFACES[:3], ids=repr)
def test_local_local_property_over_random_nearby_goals(surface):
    rng = np.random.default_rng(11)
    base = surface.locate(surface.point_in_direction([0.3, 0.1, -1.0]))
    start = RollingState(base.chart, base.u, [0.0, 0.0], 0.4)
    ratios = {}
    for delta in (0.04, 0.02, 0.01):
        worst = 0.0
        for _ in range(3):
            goal = random_nearby_goal(surface, start, delta, rng)
            plan = plan_local(surface, start, goal, position_tolerance=delta / 20,
                              angle_tolerance=delta / 20 / surface.inner_radius,
                              rho_max=delta)
            assert len(plan.moves) <= plan.move_bound
            rolled = roll_plan(surface, start, plan.plane_path)
            end = change_chart(surface, rolled.final_state, plan.predicted.chart)
            assert np.allclose(end.u, plan.goal.u, atol=1e-8)
            assert np.linalg.norm(end.x - goal.x) <= delta / 20
            assert abs(wrap_angle(end.psi - plan.goal.psi)) <= delta / 20 / surface.inner_radius
            worst = max(worst, excursion(surface, start, rolled) / delta)
        ratios[delta] = worst
    # The trajectory stays within C * delta of the start, with one C for every delta.
    assert max(ratios.values()) < 6.0, ratios


def test_unreachable_tolerance_within_the_budget_is_refused_with_numbers():
    surface = Ellipsoid(0.15, 0.12, 0.08)
    base = surface.locate(surface.point_in_direction([0.2, -0.3, -1.0]))
    start = RollingState(base.chart, base.u, [0.0, 0.0], 0.3)
    goal = RollingState(base.chart, base.u, [0.03, 0.01], 0.3)
    with pytest.raises(PlanningError, match=r"needs up to \d+ elementary moves, over the budget"
                                            r" of 200"):
        plan_local(surface, start, goal, position_tolerance=1e-4, angle_tolerance=1e-3,
                   rho_max=0.02, max_moves=200)
    with pytest.raises(PlanningError, match="must be positive"):
        plan_local(surface, start, goal, position_tolerance=0.0, angle_tolerance=1e-3,
                   rho_max=0.02)
