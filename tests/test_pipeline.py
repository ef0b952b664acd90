"""Explore, reconstruct, plan, execute (drake_dxgrip.pipeline): a reconstruction the planner can
roll, or a clear error before planning; the whole loop on an object the planner never saw."""

import numpy as np
import pytest

from drake_dxgrip.errors import PlanningError
from drake_dxgrip.geometry.lattice import fibonacci_directions
from drake_dxgrip.pipeline import plannable_reconstruction


def _samples(radius, n=3000, seed=0, noise=2e-5):
    rng = np.random.default_rng(seed)
    d = fibonacci_directions(n)
    return (radius(d) + rng.normal(0.0, noise, n))[:, None] * d


def _ellipsoid_radius(d, a=(0.030, 0.025, 0.022)):
    return 1.0 / np.sqrt(np.sum((d / np.asarray(a)) ** 2, axis=1))


def test_a_convex_object_is_fitted_at_the_lambda_asked_for():
    fit, surface = plannable_reconstruction(_samples(_ellipsoid_radius), 4, 1, 1e-6,
                                            "directions")
    assert fit.regularization == 1e-6 and surface.is_convex
    d = fibonacci_directions(500)
    assert np.abs(fit.radius(np.arctan2(d[:, 1], d[:, 0]), np.arcsin(d[:, 2]))
                  - _ellipsoid_radius(d)).max() < 5e-4


def test_a_non_convex_fit_gets_more_regularization_until_it_is_convex():
    # A peanut: its waist is concave.  At lambda 1e-9 the fit follows it; lambda is raised by
    # tens until the fit is convex, and the lambda used is returned.
    def peanut(d):
        return 0.022 * (1.0 + 0.35 * d[:, 0] ** 2 - 0.1 * d[:, 2] ** 2) ** 2 / 1.2

    from drake_dxgrip.reconstruction import OnlineSphericalHarmonicFit

    points = _samples(peanut)
    online = OnlineSphericalHarmonicFit(6, 1)
    online.add(points)
    assert not online.solve(1e-9, weighting="directions").surface.is_convex
    fit, surface = plannable_reconstruction(points, 6, 1, 1e-9, "directions")
    assert surface.is_convex and fit.regularization >= 1e-8
    # Each tenfold step was needed: a tenth of it is still not convex.
    assert not online.solve(fit.regularization / 10, weighting="directions").surface \
        .is_convex


def test_too_little_coverage_is_refused_before_planning():
    points = _samples(_ellipsoid_radius)
    cap = points[points[:, 2] > 0.015]  # a cap of the top only
    with pytest.raises(PlanningError, match="cannot be planned on: .*coverage"):
        plannable_reconstruction(cap, 4, 1, 1e-6, "directions")


def test_the_pipeline_needs_one_object():
    import dataclasses

    from drake_dxgrip.pipeline import pipeline_scenarios, run_pipeline

    explore, execute = pipeline_scenarios("sphere:0.022", [0, 0, 30])
    with pytest.raises(PlanningError, match="one object"):
        run_pipeline(dataclasses.replace(explore, object="sphere:0.02"), execute)


@pytest.mark.slow
def test_the_pipeline_plans_on_the_reconstruction_and_reaches_the_goal():
    """An ellipsoid the planner is never given, explored for 10 s, reconstructed and planned
    on; executed on the true object with the loop closed on motion capture.  The final pose,
    read from the plant, ends within the closed-loop issue's 1 deg and 1 mm of the goal
    (measured 0.5 deg / 0.4 mm on the 20 deg tilt after 20 s of exploration), although the
    plan's surface is the reconstruction, about 1 % off the object."""
    from drake_dxgrip.geometry import SphericalHarmonicSurface
    from drake_dxgrip.pipeline import pipeline_scenarios, run_pipeline

    explore, execute = pipeline_scenarios("ellipsoid:0.032,0.026,0.021", [0, 0, 60],
                                          closed_loop="mocap", explore_duration=10.0)
    result = run_pipeline(explore, execute)
    r = result.to_dict()["reconstruction"]
    assert 0.0 < r["rms_radial_error_rel"] < 0.03 and r["coverage"] >= 0.9
    e = result.execution
    assert e.grasp_lost_at is None
    assert np.degrees(e.error_angle) <= 1.0 and e.error_contact <= 0.001
    assert isinstance(e.surface_planned_on, SphericalHarmonicSurface)
    assert set(result.phase_times) == {"explore", "reconstruct", "plan", "execute"}
