"""The one-point fast paths of the harmonic geometry give the general kernel's numbers, bit for
bit (the planners amplify a difference of one rounding into a different plan)."""

import math

import numpy as np
import pytest

from drake_dxgrip.geometry import SphericalHarmonicSurface
from drake_dxgrip.geometry.harmonics import (
    RadialHarmonicFunction,
    _point_solid_jets,
    _solid_jets,
    n_coefficients,
)
from drake_dxgrip.geometry.surfaces import Surface


def _points(rng, k=25):
    pts = [rng.normal(size=3) * s for s in rng.choice([1e-3, 1.0, 30.0], size=k)]
    return pts + [np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([1e150, -1e150, 2.0])]


# The last point overflows at higher degrees (to inf and nan alike in both kernels).
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("degree", [0, 1, 2, 3, 4, 6, 9])
def test_point_kernel_is_the_vectorised_kernel(degree):
    rng = np.random.default_rng(degree)
    for p in _points(rng):
        for derivatives in (0, 1, 2):
            # The vectorised kernel on two points (it takes the float path for one).
            ref = _solid_jets(degree, np.stack([p, p + 1.0]), derivatives)
            v, g, h = _point_solid_jets(degree, *p.tolist(), derivatives)
            np.testing.assert_array_equal(v, ref[0][:, 0])
            if derivatives >= 1:
                np.testing.assert_array_equal(np.array(g).T, ref[1][:, :, 0])
            if derivatives >= 2:
                np.testing.assert_array_equal(np.array(h).T.reshape(-1, 3, 3),
                                              ref[2][:, :, :, 0])


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("degree", [0, 2, 4, 7])
def test_evaluate_one_point_is_evaluate_in_a_batch(degree):
    rng = np.random.default_rng(10 + degree)
    f = RadialHarmonicFunction(rng.normal(size=n_coefficients(degree)))
    for p in _points(rng, 10):
        for derivatives in (0, 1, 2):
            one = f.evaluate(p, derivatives)
            one = one if derivatives else (one,)
            for shape in ((1, 3), (1, 1, 3)):
                again = f.evaluate(p.reshape(shape), derivatives)
                again = again if derivatives else (again,)
                for a, b in zip(one, again):
                    np.testing.assert_array_equal(a, b.reshape(a.shape))
            # The general path's contraction on the vectorised kernel's arrays for this one
            # point (taken from a batch of two: one point takes the float path).
            jets = _solid_jets(degree, np.stack([p, p + 1.0]), derivatives)
            val, grad, hess = (None if a is None else np.ascontiguousarray(a[..., :1])
                               for a in jets)
            c = f.coefficients
            np.testing.assert_array_equal(one[0], (c @ val)[0])
            if derivatives >= 1:
                np.testing.assert_array_equal(one[1], np.tensordot(c, grad, axes=1).T[0])
            if derivatives >= 2:
                np.testing.assert_array_equal(
                    one[2], np.moveaxis(np.tensordot(c, hess, axes=1), -1, 0)[0])


def _ellipsoid_fit(degree=4):
    from drake_dxgrip.geometry.lattice import fibonacci_directions
    from drake_dxgrip.reconstruction import OnlineSphericalHarmonicFit

    d = fibonacci_directions(800)
    r = 1 / np.sqrt(((d / np.array([0.030, 0.025, 0.022])) ** 2).sum(1))
    online = OnlineSphericalHarmonicFit(degree, 1)
    online.add(r[:, None] * d)
    surface = online.solve(1e-6, weighting="directions").surface
    assert isinstance(surface, SphericalHarmonicSurface)
    return surface


def test_surface_fast_paths_are_the_generic_methods():
    surface = _ellipsoid_fit()
    rng = np.random.default_rng(3)
    for _ in range(40):
        chart = int(rng.integers(len(surface.charts)))
        u, v = rng.uniform(-3.0, 3.0), rng.uniform(-1.5, 1.5)
        for xp, args in ((math, (u, v)), (np, (np.asarray(u), np.asarray(v))),
                         (np, (np.array([u, v]), np.array([v, u])))):
            D = surface.charts[chart].direction_jet(*args, xp)
            fast, generic = surface.radial_jet(D, xp), Surface.radial_jet(surface, D, xp)
            for a, b in zip(fast, generic):
                assert type(a) is type(b)
                np.testing.assert_array_equal(a, b)
