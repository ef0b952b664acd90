"""Spherical-harmonic shape reconstruction (drake_dxgrip.reconstruction, MATH.md §2)."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from drake_dxgrip.errors import DxGripError
from drake_dxgrip.geometry.harmonics import (
    degree_order,
    n_coefficients,
    real_spherical_harmonics,
)
from drake_dxgrip.geometry.lattice import fibonacci_directions
from drake_dxgrip.geometry.surfaces import Ellipsoid, SphericalHarmonicSurface
from drake_dxgrip.reconstruction import (
    GCV_LOG10_BOUNDS,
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

# The independent reference: the package docstring's formulas written out directly, from the
# angles of paper eq. 3 and the harmonics by angle (checked against scipy in test_harmonics.py),
# with nothing of the package's accumulators, equilibration, Cholesky or GCV eigen-trick.

def independent_fit(points, degree, lam, smoothness_order=1):
    """f = (X^T X + k lambda D)^-1 X^T y and what the docstring derives from it, by hand."""
    rho = np.linalg.norm(points, axis=1)
    X = real_spherical_harmonics(degree, np.arctan2(points[:, 1], points[:, 0]),
                                 np.arcsin(points[:, 2] / rho))
    l, _ = degree_order(degree)  # noqa: E741
    D = np.diag(np.where(l == 0, 0.0, (l * (l + 1.0)) ** smoothness_order))
    k = len(points)
    H = X.T @ X + k * lam * D
    f = np.linalg.solve(H, X.T @ rho)
    residual = rho - X @ f  # (I - A) y, formed directly
    rss = float(residual @ residual)
    trace_A = float(np.trace(np.linalg.solve(H, X.T @ X)))  # tr X H^-1 X^T
    sigma2 = rss / (k - trace_A)
    return {"coefficients": f, "residual_rms": np.sqrt(rss / k), "effective_dof": trace_A,
            "sigma2": sigma2, "covariance": sigma2 * np.linalg.inv(H),
            "gcv_score": k * rss / (k - trace_A) ** 2, "count": k}


def independent_gcv(points, degree, smoothness_order=1):
    """log10 lambda minimising V = k |(I - A) y|^2 / (k - tr A)^2 over the package's bounds,
    by a 0.1-decade grid and a bounded scalar search; returns (log10 lambda, V there, V)."""
    from scipy.optimize import minimize_scalar

    def score(log10_lam):
        return independent_fit(points, degree, 10.0**log10_lam, smoothness_order)["gcv_score"]

    lo, hi = GCV_LOG10_BOUNDS
    grid = np.linspace(lo, hi, 161)
    i = int(np.argmin([score(x) for x in grid]))
    best = minimize_scalar(score, bounds=(grid[max(i - 1, 0)], grid[min(i + 1, 160)]),
                           method="bounded", options={"xatol": 1e-10})
    return float(best.x), float(best.fun), score


#: How the block-update test feeds its samples: single points (buffered), a batch that fills
#: the 256-sample buffer exactly, one larger than the room left (flush, then a direct block),
#: one larger than the 2048-sample chunk, a few points, then a batch of exactly 256 that no
#: longer fits, and single points as lists; the rest stays buffered until the solve.
BATCHES = [1] * 100 + [156, 300, 2500, 7, 256] + [1] * 51 + [10]


@pytest.fixture(scope="module")
def batched_ellipsoid():
    """3380 noisy ellipsoid points, fed online in BATCHES, and fitted in one batch."""
    rng = np.random.default_rng(17)
    points = Ellipsoid(*AXES).point_in_direction(random_directions(rng, sum(BATCHES)))
    points = points + rng.normal(scale=NOISE, size=points.shape)
    fits = {}
    for p in (1, 2):
        online = OnlineSphericalHarmonicFit(8, smoothness_order=p)
        i = 0
        for j, n in enumerate(BATCHES):
            if n > 1:
                online.add(points[i:i + n])
            else:
                online.add(points[i] if j < 100 else points[i].tolist())
            i += n
        assert online.count == i == len(points)
        fits[p] = online
    return points, fits


def assert_matches(fit, ref):
    """``fit`` against the independent solve. Tolerances: the normal equations here have
    condition numbers below 1e4 (2 for lambda = 0), so two solves of them agree to about
    cond * eps * |f| = 1e4 * 2e-16 * 0.11 m = 2e-13 m (measured: 2e-16 m): atol 1e-12 m. The
    package forms |(I - A) y|^2 as y^T y - 2 f^T b + f^T G f, which magnifies rounding by
    y^T y / rss = (rho / noise)^2 = 2e4, so rss and what derives from it (rms, sigma2, the
    covariance, V) agree to about 2e4 * sqrt(3380) * eps = 3e-10 for random rounding, 2e4 *
    3380 * eps = 1.5e-8 at worst (measured: 8e-11): rtol 1e-8. tr A (about 70) is formed
    without cancellation (measured: 1.4e-14): atol 1e-9."""
    np.testing.assert_allclose(fit.coefficients, ref["coefficients"], rtol=0, atol=1e-12)
    assert fit.count == ref["count"]
    assert fit.effective_dof == pytest.approx(ref["effective_dof"], rel=0, abs=1e-9)
    for name in ("residual_rms", "sigma2", "gcv_score"):
        assert getattr(fit, name) == pytest.approx(ref[name], rel=1e-8), name
    scale = np.max(np.abs(ref["covariance"]))
    np.testing.assert_allclose(fit.covariance, ref["covariance"], rtol=0, atol=1e-8 * scale)


@pytest.mark.parametrize("smoothness_order", [1, 2])
@pytest.mark.parametrize("lam", [0.0, 1e-9, 1e-6, 1e-3, 0.1])
def test_online_fit_in_blocks_solves_the_normal_equations(batched_ellipsoid, lam,
                                                          smoothness_order):
    """Samples added one by one and in blocks of every size the buffer handles differently,
    and the same samples fitted in one batch: both are the docstring's regularised solve."""
    points, fits = batched_ellipsoid
    ref = independent_fit(points, 8, lam, smoothness_order)
    online = fits[smoothness_order].solve(lam)
    batch = fit_spherical_harmonics(points, 8, lam, smoothness_order)
    for fit in (online, batch):
        assert fit.regularization == lam and fit.smoothness_order == smoothness_order
        assert_matches(fit, ref)
    assert online.coverage == batch.coverage == fits[smoothness_order].coverage()


@pytest.mark.parametrize("smoothness_order", [1, 2])
def test_gcv_lambda_minimises_the_independent_gcv_score(batched_ellipsoid, smoothness_order):
    points, fits = batched_ellipsoid
    x_ref, v_min, score = independent_gcv(points, 8, smoothness_order)
    for fit in (fits[smoothness_order].solve("gcv"),
                fit_spherical_harmonics(points, 8, "gcv", smoothness_order)):
        x = np.log10(fit.regularization)
        # At the lambda it chose, the fit is the independent solve (as at a fixed lambda).
        assert_matches(fit, independent_fit(points, 8, fit.regularization, smoothness_order))
        # V is flat at its minimum: V / V_min = 1 + c (x - x_ref)^2 / 2 in decades x = log10
        # lambda, c = 7e-4 (p = 1) and 9e-3 (p = 2) here, and each evaluation of V carries
        # rounding noise of about 1.5e-15 relative, so the minimiser is fixed only to
        # sqrt(2 * 1.5e-15 / c) = 2e-6 decades (p = 1). Allow ten times that, 2e-5 decades
        # (measured: 6e-7); the score there exceeds the minimum by at most c (2e-5)^2 / 2 =
        # 1.4e-13 (measured: 4e-15).
        assert abs(x - x_ref) < 2e-5, (x, x_ref)
        assert score(x) <= v_min * (1.0 + 1.5e-13)
        # The coefficients move by |df / dx| <= 2.4e-5 m per decade near the minimum, so
        # they agree with the independent minimiser's to 2.4e-5 * 2e-5 < 5e-10 m
        # (measured: 6e-12 m).
        ref = independent_fit(points, 8, 10.0**x_ref, smoothness_order)
        np.testing.assert_allclose(fit.coefficients, ref["coefficients"], rtol=0, atol=5e-10)


def test_direction_weighting_is_the_plain_fit_of_the_cell_means():
    """Each cell of the 2000-direction lattice is one sample: its samples' mean point. The
    samples here lie within 0.3 deg of lattice directions (cells are 4.5 deg across) with
    1 to 6 samples per direction, away from the poles, where the lookup table's cells are
    wider than that (within 25 deg of a pole the nearest lattice direction is read off a
    coarser grid), so the cell of every sample is the direction it was built around."""
    rng = np.random.default_rng(19)
    lattice = fibonacci_directions(2000)
    candidates = np.flatnonzero(np.abs(lattice[:, 2]) < 0.9)
    cells = rng.choice(candidates, size=1200, replace=False)
    repeats = rng.integers(1, 7, size=len(cells))
    centre = np.repeat(lattice[cells], repeats, axis=0)
    jitter = rng.normal(size=centre.shape)
    jitter -= np.sum(jitter * centre, axis=1, keepdims=True) * centre  # tangent
    jitter *= np.radians(0.3) * rng.random((len(centre), 1)) / np.linalg.norm(
        jitter, axis=1, keepdims=True)
    d = centre + jitter
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    points = Ellipsoid(*AXES).point_in_direction(d) + rng.normal(scale=NOISE, size=d.shape)
    owner = np.repeat(np.arange(len(cells)), repeats)
    assert np.array_equal(np.argmax(d @ lattice.T, axis=1), np.repeat(cells, repeats))
    means = np.array([points[owner == i].mean(axis=0) for i in range(len(cells))])
    order = rng.permutation(len(points))  # the cells' samples arrive interleaved
    online = OnlineSphericalHarmonicFit(8)
    online.add(points[order[:700]])
    for p in points[order[700:900]]:
        online.add(p)
    online.add(points[order[900:]])
    for lam in (1e-9, 1e-4):
        ref = independent_fit(means, 8, lam)
        for fit in (online.solve(lam, weighting="directions"),
                    fit_spherical_harmonics(points, 8, lam, weighting="directions")):
            assert (fit.weighting, fit.samples) == ("directions", len(points))
            assert_matches(fit, ref)
        # Weighting samples is a different fit: every sample counted once.
        plain = online.solve(lam)
        assert plain.count == len(points) > len(cells)
        assert np.max(np.abs(plain.coefficients - ref["coefficients"])) > 1e-6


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
