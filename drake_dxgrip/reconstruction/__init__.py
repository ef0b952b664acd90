"""Shape reconstruction from contact points: a regularised spherical-harmonic fit (paper §III).

While the gripper rolls an object, each contact point ``p_O`` (metres, in the object frame O)
is one sample of the object's radial function :math:`\\rho(u, v) = |p_O|` along the direction
with azimuth :math:`u = \\operatorname{atan2}(y, x)` (about O's z from O's x) and elevation
:math:`v = \\arcsin(z / \\rho)` (from O's xy-plane) -- the paper's eq. 3. The radius is fitted
with real orthonormal spherical harmonics :math:`Y_{lm}` of degree at most :math:`L`
(:mod:`drake_dxgrip.geometry.harmonics`, flat index ``l*l + l + m``):

.. math::

    \\min_f \\; \\frac{1}{k} \\sum_{i=1}^k (\\rho_i - X_i f)^2 + \\lambda f^T D f,
    \\qquad f = (X^T X + k \\lambda D)^{-1} X^T y,

with :math:`X_{i,(lm)} = Y_{lm}(u_i, v_i)`, :math:`y_i = \\rho_i` and
:math:`D = \\operatorname{diag}((l (l + 1))^p)`; the smoothness order ``p = 1`` penalises the
surface gradient energy :math:`\\int |\\nabla \\rho|^2 d\\Omega`, ``p = 2`` the Laplacian
(thin-plate) energy; the mean radius (``l = 0``) is never penalised. The data term is a mean, so
the dimensionless :math:`\\lambda` does not depend on the number of samples ``k``.

Choosing :math:`\\lambda`
    ``regularization="gcv"`` minimises Wahba's generalised cross-validation score
    :math:`V(\\lambda) = k \\, \\|(I - A) y\\|^2 / (k - \\operatorname{tr} A)^2`, ``A`` the
    influence ("hat") matrix. Everything is computed from the accumulators
    :math:`G = X^T X`, :math:`b = X^T y`, :math:`y^T y` and ``k``: with the symmetric-definite
    eigen-decomposition :math:`\\alpha D w = \\theta (G + \\alpha D) w` (:math:`W^T (G + \\alpha
    D) W = I`, :math:`W^T D W = \\Theta / \\alpha`, :math:`0 \\le \\theta \\le 1`, done
    once; :math:`G + \\alpha D` is positive definite even where ``G`` alone is singular), and
    :math:`c = W^T b`, :math:`s_i = 1 / (1 - \\theta_i + t \\theta_i)`,
    :math:`t = k\\lambda/\\alpha`:

    .. math::

        \\operatorname{tr} A = \\sum_i (1 - \\theta_i) s_i, \\qquad
        \\|(I - A) y\\|^2 = y^T y - 2 \\sum_i s_i c_i^2 + \\sum_i (1 - \\theta_i) s_i^2 c_i^2,

    so each trial :math:`\\lambda` costs :math:`O(n_{coef})`. The search is a log grid
    :math:`\\lambda \\in [10^{-14}, 10^{2}]` refined by a bounded scalar minimiser.

Uncertainty
    The covariance reported is the *Bayesian* one (Wahba 1983; Nychka 1988),
    :math:`\\Sigma = \\sigma^2 (X^T X + k \\lambda D)^{-1}`: the posterior covariance when the
    penalty is read as a Gaussian prior :math:`f_{lm} \\sim N(0, \\sigma^2 / (k \\lambda
    (l(l+1))^p))` (flat for ``l = 0``). It is chosen over the frequentist "sandwich"
    :math:`\\sigma^2 H^{-1} X^T X H^{-1}` because the sandwich measures only the scatter of the
    estimate and ignores its bias: where there are no samples the regularised estimate is
    pinned to the smooth prior, so its scatter is *small* exactly where the surface is *least*
    known. The Bayesian covariance grows there (towards the prior variance), which is what a
    user needs to see; it also accounts for the smoothing bias on average (Nychka's coverage
    result). The noise variance is :math:`\\sigma^2 = \\|(I - A) y\\|^2 / (k -
    \\operatorname{tr} A)`, the residual over the effective residual degrees of freedom.

Coverage
    A fixed set of :data:`COVERAGE_DIRECTIONS` = 2000 near-uniform unit directions (a spherical
    Fibonacci lattice) partitions the sphere into cells (about 4.5 deg across). Each sample
    marks the cell it falls in (its nearest lattice direction, read from a fixed 256 x 512
    equal-area lookup table, so the update is O(1) per sample and the state is a count per
    cell). A lattice direction is *covered* if an occupied cell's direction lies within
    :math:`\\theta_c = 1.5 \\sqrt{4 \\pi} / (L + 1)` of it (capped at :math:`\\pi`):
    :math:`\\sqrt{4\\pi}/(L+1)` is the mean spacing of :math:`(L + 1)^2` points spread evenly
    on the unit sphere, the finest angular scale a degree-``L`` fit resolves. ``coverage`` is
    the covered fraction; quantising samples to cells moves the boundary of the covered region
    by at most about half a cell (2-3 deg, against :math:`\\theta_c \\ge 15` deg for
    :math:`L \\le 20`). A fit needs at least :data:`MIN_COVERAGE` (one half) by default:
    below it, most of the surface would be extrapolated. (A densely sampled spherical cap of
    half-angle :math:`\\beta` has coverage :math:`(1 - \\cos(\\beta + \\theta_c)) / 2`; a
    hemisphere at degree 9, :math:`\\theta_c = 30.5` deg, gives 0.75.)

Weighting: samples or directions
    Rolling does not sample the surface evenly: the contacts linger where the object rests
    (a flat face, a vertex it pivots on) and sweep fast across curved parts, and successive
    samples along a path are strongly correlated.  ``weighting="samples"`` (the default) is
    the fit above, every sample counted once: densely sampled regions dominate the data
    term, and ``k`` overstates the independent information (the covariance is then too
    confident).  ``weighting="directions"`` replaces the samples of each coverage cell by
    their mean point (the coverage cells above, about 4.5 deg across, finer than any
    degree this is used at resolves), so that every sampled direction counts once: the same
    formulas with ``k`` the number of occupied cells.  Duplicating samples then changes
    nothing; a cell's mean lies inside a convex surface by its sagitta, ``rho (1 - cos 2.25
    deg)`` (8e-4 ``rho``, 20 um at 25 mm), far below contact-sensing errors.

Online fitting
    :class:`OnlineSphericalHarmonicFit` accumulates ``G``, ``b``, ``y^T y``, ``k``, per-cell
    sample counts and sums (for ``weighting="directions"``) in constant memory (a fixed
    256-sample buffer is flushed as one block update, which is what makes single-point
    updates cheap) and solves exactly as
    :func:`fit_spherical_harmonics` does -- the batch fit *is* one online block.

Units are SI: metres for points, radii, residuals and standard deviations; radians for angles.
"""

from drake_dxgrip.errors import ReconstructionError
from drake_dxgrip.reconstruction.coverage import (
    COVERAGE_DIRECTIONS,
    COVERAGE_FACTOR,
    coverage_angle,
)
from drake_dxgrip.reconstruction.fit import (
    GCV_LOG10_BOUNDS,
    MIN_COVERAGE,
    MIN_RADIUS,
    WEIGHTINGS,
    FitResult,
    check_regularization,
    check_weighting,
    smoothness_penalty,
)
from drake_dxgrip.reconstruction.online import OnlineSphericalHarmonicFit, fit_spherical_harmonics

__all__ = [
    "COVERAGE_DIRECTIONS",
    "COVERAGE_FACTOR",
    "GCV_LOG10_BOUNDS",
    "MIN_COVERAGE",
    "MIN_RADIUS",
    "WEIGHTINGS",
    "FitResult",
    "OnlineSphericalHarmonicFit",
    "ReconstructionError",
    "check_regularization",
    "check_weighting",
    "coverage_angle",
    "fit_spherical_harmonics",
    "smoothness_penalty",
]
