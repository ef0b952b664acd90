"""Spherical-harmonic shape reconstruction (drake_dxgrip.reconstruction, MATH.md §2)."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from drake_dxgrip.errors import DxGripError
from drake_dxgrip.geometry.harmonics import degree_order, n_coefficients
from drake_dxgrip.geometry.lattice import fibonacci_directions
from drake_dxgrip.geometry.surfaces import Ellipsoid, SphericalHarmonicSurface
from drake_dxgrip.reconstruction import (
    FitResult,
    OnlineSphericalHarmonicFit,
    ReconstructionError,
    coverage_angle,
    fit_spherical_harmonics,
)

AXES = (0.04, 0.03, 0.025)
NOISE = 2e-4  # m, standard deviation per coordinate


def random_directions(rng, k):
    d = rng.normal(size=(k, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def grid(n_u=121, n_v=61):
    """Azimuth/elevation grid (rad) and its area weights cos(v)."""
    u, v = np.meshgrid(np.linspace(-np.pi, np.pi, n_u), np.linspace(-np.pi / 2, np.pi / 2, n_v))
    return u, v, np.cos(v)


def weighted_rms(x, w):
    return float(np.sqrt(np.sum(w * x * x) / np.sum(w)))


def relative_error(fit, truth_radius):
    u, v, w = grid()
    truth = truth_radius(u, v)
    return weighted_rms(fit.radius(u, v) - truth, w) / float(np.mean(truth))


@pytest.fixture(scope="module")
def harmonic_surface():
    rng = np.random.default_rng(4)
    f = 2e-3 * rng.normal(size=n_coefficients(4))
    f[0] = 0.03 * np.sqrt(4 * np.pi)  # mean radius 30 mm, bumps of a few mm
    return SphericalHarmonicSurface(f)


@pytest.fixture(scope="module")
def noisy_ellipsoid():
    rng = np.random.default_rng(7)
    ellipsoid = Ellipsoid(*AXES)
    points = ellipsoid.point_in_direction(random_directions(rng, 2000))
    return ellipsoid, points + rng.normal(scale=NOISE, size=points.shape)


# -- exactness ---------------------------------------------------------------------------------

def test_exact_recovery_at_the_true_degree(harmonic_surface):
    rng = np.random.default_rng(0)
    points = harmonic_surface.point_in_direction(random_directions(rng, 400))
    fit = fit_spherical_harmonics(points, 4, 0.0)
    assert isinstance(fit, FitResult)
    np.testing.assert_allclose(fit.coefficients, harmonic_surface.coefficients, rtol=0, atol=1e-10)
    assert fit.residual_rms < 1e-8
    assert fit.regularization == 0.0 and fit.degree == 4 and fit.count == 400


def test_higher_degree_leaves_the_extra_coefficients_zero(harmonic_surface):
    rng = np.random.default_rng(1)
    points = harmonic_surface.point_in_direction(random_directions(rng, 600))
    fit = fit_spherical_harmonics(points, 6, 0.0)
    n4 = n_coefficients(4)
    np.testing.assert_allclose(fit.coefficients[:n4], harmonic_surface.coefficients, atol=1e-10)
    assert np.max(np.abs(fit.coefficients[n4:])) < 1e-10


def test_radius_follows_the_angle_convention(harmonic_surface):
    """The fitted radius at (u, v) is the surface's radius there (paper eq. 3 angles)."""
    rng = np.random.default_rng(2)
    points = harmonic_surface.point_in_direction(random_directions(rng, 300))
    fit = fit_spherical_harmonics(points, 4, 0.0)
    u = rng.uniform(-np.pi, np.pi, (5, 7))
    v = rng.uniform(-1.5, 1.5, (5, 7))
    np.testing.assert_allclose(fit.radius(u, v), harmonic_surface.radius(u, v), atol=1e-10)
    np.testing.assert_allclose(fit.radius(u[:, :1], v[:1]).shape, (5, 7))  # broadcasting
    assert isinstance(fit.surface, SphericalHarmonicSurface)
    np.testing.assert_allclose(fit.surface.radius(u, v), fit.radius(u, v), atol=1e-12)


# -- noisy data, GCV and the Fig. 15 trends ------------------------------------------------------

def test_ellipsoid_gcv_fit_is_accurate_and_between_the_extremes(noisy_ellipsoid):
    ellipsoid, points = noisy_ellipsoid
    degree = 16
    gcv = fit_spherical_harmonics(points, degree, "gcv")
    under = fit_spherical_harmonics(points, degree, 1e-12)
    over = fit_spherical_harmonics(points, degree, 1.0)
    e_gcv, e_under, e_over = (relative_error(f, ellipsoid.radius) for f in (gcv, under, over))
    assert e_gcv <= 0.01
    assert e_gcv < e_under and e_gcv < e_over, (e_gcv, e_under, e_over)
    assert 1e-12 < gcv.regularization < 1.0
    assert gcv.gcv_score <= under.gcv_score and gcv.gcv_score <= over.gcv_score
    assert under.effective_dof > gcv.effective_dof > over.effective_dof


def test_sigma2_estimates_the_noise_variance(noisy_ellipsoid):
    _, points = noisy_ellipsoid
    fit = fit_spherical_harmonics(points, 12, "gcv")
    assert abs(fit.sigma2 / NOISE**2 - 1.0) < 0.3, fit.sigma2 / NOISE**2


def test_fig15_trends_bumpy_when_under_round_when_over_regularised(noisy_ellipsoid):
    """Few samples, high degree: tiny lambda is bumpy, huge lambda tends to a sphere."""
    ellipsoid, points = noisy_ellipsoid
    points = points[:150]
    degree = 9
    l, _ = degree_order(degree)  # noqa: E741
    u, v, w = grid()
    truth = ellipsoid.radius(u, v)

    def roughness(fit):  # integral of |Laplacian rho|^2 over the sphere, m^2
        return float(np.sum((l * (l + 1.0)) ** 2 * fit.coefficients**2))

    def spread(fit):  # variance of rho over the sphere, m^2
        rho = fit.radius(u, v)
        return weighted_rms(rho - np.sum(w * rho) / np.sum(w), w) ** 2

    tiny = fit_spherical_harmonics(points, degree, 1e-10)
    good = fit_spherical_harmonics(points, degree, "gcv")
    huge = fit_spherical_harmonics(points, degree, 1e3)
    e = [relative_error(f, ellipsoid.radius) for f in (tiny, good, huge)]
    assert e[1] < 0.7 * e[0] and e[1] < e[2], e
    assert roughness(tiny) > 1.5 * roughness(good) > 1.5 * roughness(huge)
    true_spread = weighted_rms(truth - np.sum(w * truth) / np.sum(w), w) ** 2
    assert spread(huge) < 1e-3 * true_spread
    # The over-regularised surface is the sphere of the mean sampled radius.
    mean_radius = np.mean(np.linalg.norm(points, axis=1))
    np.testing.assert_allclose(huge.radius(u, v), mean_radius, rtol=1e-3)


# -- online fitting ------------------------------------------------------------------------------

def test_online_equals_batch(noisy_ellipsoid):
    _, points = noisy_ellipsoid
    online = OnlineSphericalHarmonicFit(8)
    for p in points[:333]:
        online.add(p)
    online.add(points[333:1000])
    online.add(points[1000:1010])
    for p in points[1010:]:
        online.add(p.tolist())
    assert online.count == len(points)
    for lam in (1e-6, "gcv"):
        a = online.solve(lam)
        b = fit_spherical_harmonics(points, 8, lam)
        # GCV is flat at its minimum, so rounding (different summation orders) moves the
        # chosen lambda by ~1e-7 relative; the coefficients agree to 1e-10 m regardless.
        assert a.regularization == pytest.approx(b.regularization, rel=1e-5)
        np.testing.assert_allclose(a.coefficients, b.coefficients, rtol=0, atol=1e-10)
        np.testing.assert_allclose(a.covariance, b.covariance, rtol=1e-8, atol=1e-20)
        assert a.coverage == b.coverage == online.coverage()
        assert a.sigma2 == pytest.approx(b.sigma2, rel=1e-8)


def test_direction_weighting_ignores_how_often_a_direction_was_sampled(noisy_ellipsoid):
    """Rolling lingers: here a quarter of the samples (those with z > 0.5) are taken 40 times
    over.  Weighting samples, the fit leans towards the lingered-on region (76 um); weighting
    directions, only the few cells the z = 0.5 boundary splits change their means (3 um)."""
    ellipsoid, points = noisy_ellipsoid
    lingered = points[points[:, 2] / np.linalg.norm(points, axis=1) > 0.5]
    assert 300 < len(lingered) < 700
    repeated = np.concatenate([points] + [lingered] * 40)
    even = fit_spherical_harmonics(points, 8, 1e-6, weighting="directions")
    uneven = fit_spherical_harmonics(repeated, 8, 1e-6, weighting="directions")
    assert uneven.count == even.count < len(points)  # occupied cells
    assert (uneven.samples, even.samples) == (len(repeated), len(points))
    assert uneven.weighting == "directions"
    plain = fit_spherical_harmonics(points, 8, 1e-6)
    leaned = fit_spherical_harmonics(repeated, 8, 1e-6)
    moved_plain = np.max(np.abs(leaned.coefficients - plain.coefficients))
    moved_even = np.max(np.abs(uneven.coefficients - even.coefficients))
    assert moved_plain > 5e-5 and moved_even < 0.1 * moved_plain
    # On the evenly sampled ellipsoid both weightings are about as good (2000 samples fall in
    # about 1300 cells).
    e_plain = relative_error(plain, ellipsoid.radius)
    e_even = relative_error(even, ellipsoid.radius)
    assert e_plain < 0.01 and e_even < 0.01 and abs(e_even - e_plain) < 0.3 * e_plain


def test_one_sample_per_cell_gives_the_same_fit_either_way():
    """Points 9 deg apart (a 500-point lattice), each alone in its 4.5 deg coverage cell: the
    cell means are the points, so weighting directions is the plain fit."""
    d = fibonacci_directions(500)
    noise = 1e-4 * np.random.default_rng(2).normal(size=len(d))
    points = (0.03 + 0.002 * d[:, 0] * d[:, 1] + noise)[:, None] * d
    a = fit_spherical_harmonics(points, 6, 1e-6)
    b = fit_spherical_harmonics(points, 6, 1e-6, weighting="directions")
    assert a.count == b.count == 500
    np.testing.assert_allclose(b.coefficients, a.coefficients, rtol=0, atol=1e-13)
    np.testing.assert_allclose(b.covariance, a.covariance, rtol=1e-9, atol=1e-22)


def test_direction_weighting_online_equals_batch_and_needs_enough_cells(noisy_ellipsoid):
    _, points = noisy_ellipsoid
    online = OnlineSphericalHarmonicFit(8)
    for p in points[:300]:
        online.add(p)
    online.add(points[300:])
    a = online.solve(1e-6, weighting="directions")
    b = fit_spherical_harmonics(points, 8, 1e-6, weighting="directions")
    np.testing.assert_allclose(a.coefficients, b.coefficients, rtol=0, atol=1e-12)
    # Thousands of samples in a handful of directions are a handful of samples.
    few = np.repeat(points[:20], 100, axis=0)
    crowded = OnlineSphericalHarmonicFit(4)
    crowded.add(few)
    with pytest.raises(ReconstructionError, match=r"k = \d+ sampled directions .*2000 samples"):
        crowded.solve(1e-6, weighting="directions", min_coverage=0.0)
    crowded.solve(1e-6, min_coverage=0.0)  # 2000 samples are enough for 25 coefficients
    with pytest.raises(ReconstructionError, match="weighting must be one of samples, directions"):
        online.solve(1e-6, weighting="cells")


def test_online_memory_is_constant():
    rng = np.random.default_rng(3)
    fit = OnlineSphericalHarmonicFit(9)
    fit.add(random_directions(rng, 10) * 0.03)
    before = fit.nbytes
    batch = random_directions(rng, 20000) * 0.03
    tracemalloc.start()
    fit.add(batch[:300])
    fit.solve(1e-4)
    base = tracemalloc.get_traced_memory()[0]
    for p in batch[300:5300]:
        fit.add(p)
    fit.add(batch[5300:])
    fit.coverage()
    grown = tracemalloc.get_traced_memory()[0] - base
    tracemalloc.stop()
    assert fit.nbytes == before
    assert fit.count == 20010
    assert grown < 20_000, f"{grown} bytes retained after 19710 more samples"


# -- uncertainty and coverage --------------------------------------------------------------------

def test_std_is_large_where_nothing_was_sampled():
    rng = np.random.default_rng(8)
    ellipsoid = Ellipsoid(*AXES)
    d = random_directions(rng, 3000)
    d = d[d[:, 2] > 0.0][:1000]  # upper hemisphere only
    points = ellipsoid.point_in_direction(d) + rng.normal(scale=NOISE, size=d.shape)
    fit = fit_spherical_harmonics(points, 6, "gcv")
    u = np.linspace(-np.pi, np.pi, 36)
    std_north = fit.radius_std(u, np.radians(60.0))
    std_south = fit.radius_std(u, np.radians(-60.0))
    assert np.min(std_south) > 10.0 * np.max(std_north), (std_south.min(), std_north.max())
    assert 0.5 < fit.coverage < 0.95


def test_coverage_of_a_hemisphere_matches_the_cap_formula():
    rng = np.random.default_rng(9)
    d = random_directions(rng, 20000)
    fit = OnlineSphericalHarmonicFit(9)
    fit.add(0.03 * d[d[:, 2] > 0.0])
    expected = 0.5 * (1.0 + np.sin(coverage_angle(9)))
    assert fit.coverage() == pytest.approx(expected, abs=0.03)


def test_nonpositive_fit_has_no_surface_and_says_why():
    rng = np.random.default_rng(10)
    d = random_directions(rng, 300)
    rho = np.where(rng.random(300) < 0.5, 1e-3, 0.05)
    fit = fit_spherical_harmonics(d * rho[:, None], 8, 0.0)
    u, v, _ = grid()
    assert np.min(fit.radius(u, v)) < 0.0
    assert fit.surface is None
    assert any("not positive" in w for w in fit.warnings)


# -- errors --------------------------------------------------------------------------------------

def test_too_few_samples_names_the_numbers():
    rng = np.random.default_rng(11)
    with pytest.raises(ReconstructionError, match=r"k = 50 .*n_coef = 100.*coverage 0\.9\d\d"):
        fit_spherical_harmonics(0.03 * random_directions(rng, 50), 9, 1e-3)


def test_too_little_coverage_names_the_numbers():
    rng = np.random.default_rng(12)
    d = random_directions(rng, 20000)
    d = d[d[:, 2] > np.cos(np.radians(10.0))]  # a 10 deg cap around the north pole
    with pytest.raises(ReconstructionError, match=r"coverage for degree 4: 0\.\d+ .*minimum 0\.5"):
        fit_spherical_harmonics(0.03 * d, 4, 1e-3)


@pytest.mark.parametrize(
    ("degree", "regularization", "message"),
    [(-1, 1e-3, "non-negative integer, got -1"), (2.5, 1e-3, "non-negative integer, got 2.5"),
     (True, 1e-3, "non-negative integer"), (4, -1e-3, "lambda must be finite and >= 0"),
     (4, "gvc", "the string 'gcv', got 'gvc'"), (4, float("nan"), "finite and >= 0")])
def test_bad_parameters(degree, regularization, message):
    points = 0.03 * random_directions(np.random.default_rng(13), 500)
    with pytest.raises(ReconstructionError, match=message):
        fit_spherical_harmonics(points, degree, regularization)


def test_bad_points():
    points = 0.03 * random_directions(np.random.default_rng(14), 500)
    bad = points.copy()
    bad[17, 1] = np.nan
    with pytest.raises(ReconstructionError, match="finite.*row 17"):
        fit_spherical_harmonics(bad, 4, 1e-3)
    bad = points.copy()
    bad[3] = 0.0
    with pytest.raises(ReconstructionError, match="origin.*row 3"):
        fit_spherical_harmonics(bad, 4, 1e-3)
    with pytest.raises(ReconstructionError, match=r"shape \(k, 3\)"):
        fit_spherical_harmonics(points[:, :2], 4, 1e-3)
    online = OnlineSphericalHarmonicFit(4)
    with pytest.raises(ReconstructionError, match="origin"):
        online.add([0.0, 0.0, 0.0])
    with pytest.raises(ReconstructionError, match="finite"):
        online.add([np.inf, 0.0, 0.0])
    assert online.count == 0
    assert issubclass(ReconstructionError, DxGripError) and issubclass(
        ReconstructionError, ValueError)


def test_unregularised_fit_of_a_hemisphere_at_high_degree_is_refused():
    rng = np.random.default_rng(15)
    d = random_directions(rng, 4000)
    d = d[d[:, 2] > 0.3]
    with pytest.raises(ReconstructionError, match="condition number"):
        fit_spherical_harmonics(0.03 * d, 14, 0.0, min_coverage=0.0)


def test_online_fit_copies_share_no_accumulator():
    """Drake clones a reconstructor's abstract state (this fit) at every update: a copy must
    go on independently of the original, and agree with it on what they both saw."""
    import copy

    rng = np.random.default_rng(4)
    points = rng.normal(size=(700, 3))
    fit = OnlineSphericalHarmonicFit(4)
    fit.add(points[:300])
    twin = copy.deepcopy(fit)
    twin.add(points[300:])
    assert (fit.count, twin.count) == (300, 700)
    fresh = OnlineSphericalHarmonicFit(4)
    fresh.add(points)
    np.testing.assert_allclose(twin.solve(1e-6, min_coverage=0).coefficients,
                               fresh.solve(1e-6, min_coverage=0).coefficients, rtol=1e-12)
    once = OnlineSphericalHarmonicFit(4)
    once.add(points[:300])
    np.testing.assert_allclose(fit.solve(1e-6, min_coverage=0).coefficients,
                               once.solve(1e-6, min_coverage=0).coefficients, rtol=1e-12)
