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

from __future__ import annotations

import functools
import math
import numbers
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from scipy.optimize import minimize_scalar

from drake_dxgrip.errors import GeometryError, ReconstructionError
from drake_dxgrip.geometry.harmonics import degree_order, real_spherical_harmonics, solid_harmonics

__all__ = [
    "COVERAGE_DIRECTIONS",
    "COVERAGE_FACTOR",
    "GCV_LOG10_BOUNDS",
    "MIN_COVERAGE",
    "MIN_RADIUS",
    "FitResult",
    "OnlineSphericalHarmonicFit",
    "ReconstructionError",
    "check_weighting",
    "coverage_angle",
    "fibonacci_directions",
    "fit_spherical_harmonics",
    "smoothness_penalty",
    "WEIGHTINGS",
]


#: Number of near-uniform (Fibonacci) directions on which coverage is measured.
COVERAGE_DIRECTIONS = 2000
#: Coverage angle, in units of the mean spacing ``sqrt(4 pi) / (L + 1)`` of degree ``L``.
COVERAGE_FACTOR = 1.5
#: How samples are weighted in a fit (see the module docstring).
WEIGHTINGS = ("samples", "directions")
#: Smallest covered fraction a fit accepts by default (see the module docstring).
MIN_COVERAGE = 0.5
#: Samples closer than this to O's origin (m) have no usable direction and are rejected.
MIN_RADIUS = 1e-9
#: ``log10`` bounds of the GCV search for ``lambda`` (dimensionless).
GCV_LOG10_BOUNDS = (-14.0, 2.0)
#: Samples held before a block update (a fixed buffer: constant memory, 6 kB).
BUFFER_SIZE = 256
#: OpenBLAS runs a product single-threaded below about 2**18 multiply-adds.
_SINGLE_THREAD_FLOPS = 2**18
#: Resolution (z bands, azimuth bins) of the table mapping a direction to its lattice cell.
_LOOKUP_SHAPE = (256, 512)
#: Largest block evaluated at once when adding many points (bounds transient memory).
_CHUNK = 2048
#: Condition number of ``X^T X + k lambda D`` beyond which the normal equations are rejected.
_MAX_CONDITION = 1e13


# -- small helpers --------------------------------------------------------------------------

def _check_degree(degree) -> int:
    if isinstance(degree, (bool, np.bool_)) or not isinstance(degree, numbers.Integral):
        raise ReconstructionError(
            f"degree must be a non-negative integer, got {degree!r} of type "
            f"{type(degree).__name__}")
    if int(degree) < 0:
        raise ReconstructionError(f"degree must be a non-negative integer, got {int(degree)}")
    return int(degree)


def _check_smoothness_order(p) -> int:
    if isinstance(p, (bool, np.bool_)) or not isinstance(p, numbers.Integral) or int(p) < 0:
        raise ReconstructionError(
            f"smoothness_order must be a non-negative integer (1: gradient, 2: Laplacian), "
            f"got {p!r}")
    return int(p)


def _check_regularization(regularization):
    """Return ``"gcv"`` or a float ``lambda >= 0``."""
    if isinstance(regularization, str):
        if regularization.strip().lower() == "gcv":
            return "gcv"
        raise ReconstructionError(
            f"regularization must be a number >= 0 or the string 'gcv', got {regularization!r}")
    if isinstance(regularization, (bool, np.bool_)) or not isinstance(
            regularization, numbers.Real):
        raise ReconstructionError(
            f"regularization must be a number >= 0 or the string 'gcv', got {regularization!r}")
    lam = float(regularization)
    if not math.isfinite(lam) or lam < 0.0:
        raise ReconstructionError(
            f"regularization lambda must be finite and >= 0, got {lam!r}")
    return lam


def check_weighting(weighting) -> str:
    """``weighting`` if it is one of :data:`WEIGHTINGS`, else a :class:`ReconstructionError`."""
    if weighting not in WEIGHTINGS:
        raise ReconstructionError(
            f"weighting must be one of {', '.join(WEIGHTINGS)}, got {weighting!r}")
    return weighting


def _check_points(points_O) -> np.ndarray:
    """Validated points as a float (n, 3) array (a single (3,) point becomes (1, 3))."""
    p = np.asarray(points_O)
    if np.iscomplexobj(p) or not (
            np.issubdtype(p.dtype, np.floating) or np.issubdtype(p.dtype, np.integer)):
        raise ReconstructionError(f"points_O must be a real array, got dtype {p.dtype}")
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise ReconstructionError(
            f"points_O must have shape (k, 3) or (3,) (metres, in O), got shape "
            f"{np.shape(points_O)}")
    p = p.astype(float, copy=False)
    finite = np.isfinite(p).all(axis=1)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        raise ReconstructionError(
            f"points_O must be finite: {bad.size} of {len(p)} points are not, first at row "
            f"{bad[0]}: {p[bad[0]]}")
    rho = np.sqrt(np.einsum("ij,ij->i", p, p))
    near = rho <= MIN_RADIUS
    if near.any():
        bad = np.flatnonzero(near)
        raise ReconstructionError(
            f"{bad.size} of {len(p)} points lie at the origin of O (|p| <= {MIN_RADIUS:g} m), "
            f"first at row {bad[0]}: |p| = {rho[bad[0]]:.3g} m; a point at the centre has no "
            "direction: check the object-frame transform")
    return p


def smoothness_penalty(degree: int, smoothness_order: int = 1) -> np.ndarray:
    """Diagonal of the smoothness penalty ``D = diag((l (l + 1))**p)``.

    Parameters
    ----------
    degree : int
        Maximum degree ``L >= 0``.
    smoothness_order : int, optional
        ``p >= 0``; 1 penalises the gradient energy, 2 the Laplacian energy. The ``l = 0``
        entry is always 0 (the mean radius is not penalised).

    Returns
    -------
    (n_coef,) float
        ``n_coef = (L + 1)**2``, flat index ``l*l + l + m``.
    """
    degree = _check_degree(degree)
    p = _check_smoothness_order(smoothness_order)
    l, _ = degree_order(degree)  # noqa: E741
    d = (l * (l + 1.0)) ** p
    d[0] = 0.0
    return d


@functools.lru_cache(maxsize=4)
def fibonacci_directions(n: int = COVERAGE_DIRECTIONS) -> np.ndarray:
    """``n`` near-uniform unit directions (a spherical Fibonacci lattice), (n, 3) in O.

    Point ``i`` has ``z = 1 - (2 i + 1) / n`` and azimuth ``i`` times the golden angle. The
    returned array is read-only and shared.
    """
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (3.0 - np.sqrt(5.0)) * np.arange(n)
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    d = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
    d.setflags(write=False)
    return d


def coverage_angle(degree: int) -> float:
    """Coverage angle ``theta_c = 1.5 sqrt(4 pi) / (L + 1)`` (radians, at most pi)."""
    degree = _check_degree(degree)
    return min(math.pi, COVERAGE_FACTOR * math.sqrt(4.0 * math.pi) / (degree + 1))


@functools.lru_cache(maxsize=1)
def _lookup_table() -> np.ndarray:
    """Lattice index nearest to the centre of each cell of an equal-area (z, azimuth) grid."""
    from scipy.spatial import cKDTree

    nz, nu = _LOOKUP_SHAPE
    z = -1.0 + (np.arange(nz) + 0.5) * (2.0 / nz)
    u = -np.pi + (np.arange(nu) + 0.5) * (2.0 * np.pi / nu)
    zz, uu = np.meshgrid(z, u, indexing="ij")
    r = np.sqrt(1.0 - zz * zz)
    centres = np.stack([r * np.cos(uu), r * np.sin(uu), zz], axis=-1).reshape(-1, 3)
    _, index = cKDTree(fibonacci_directions(COVERAGE_DIRECTIONS)).query(centres)
    table = index.astype(np.int16)
    table.setflags(write=False)
    return table


def _nearest_direction(d: np.ndarray) -> np.ndarray:
    """Coverage cell (a lattice index, through the lookup table) of unit directions (n, 3)."""
    nz, nu = _LOOKUP_SHAPE
    iz = np.minimum(((d[:, 2] + 1.0) * (0.5 * nz)).astype(np.intp), nz - 1)
    iu = np.arctan2(d[:, 1], d[:, 0])
    iu = np.minimum(((iu + np.pi) * (nu / (2.0 * np.pi))).astype(np.intp), nu - 1)
    return _lookup_table()[iz * nu + iu]


def _coverage_from_cells(occupied: np.ndarray, cos_angle: float) -> float:
    """Fraction of lattice directions within the coverage angle of an occupied cell."""
    dirs = fibonacci_directions(COVERAGE_DIRECTIONS)
    occ = dirs[occupied]
    if len(occ) == 0:
        return 0.0
    covered = np.zeros(len(dirs), dtype=bool)
    for start in range(0, len(occ), 256):
        covered |= (occ[start:start + 256] @ dirs.T >= cos_angle).any(axis=0)
    return float(np.count_nonzero(covered)) / len(dirs)


@functools.lru_cache(maxsize=1)
def _positivity_directions() -> np.ndarray:
    """The 10242 icosphere directions on which `SphericalHarmonicSurface` checks rho > 0."""
    import trimesh

    d = np.asarray(trimesh.creation.icosphere(subdivisions=5).vertices, dtype=float)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    d.setflags(write=False)
    return d


# -- the result -----------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class FitResult:
    """A fitted radial surface ``rho(u, v) = sum f_lm Y_lm(u, v)`` in the object frame O.

    Attributes
    ----------
    coefficients : (n_coef,) float
        ``f_lm`` in metres, flat index ``l*l + l + m``, ``n_coef = (degree + 1)**2``.
    degree : int
        Maximum degree ``L``.
    regularization : float
        The ``lambda`` used (chosen by GCV if asked), dimensionless.
    smoothness_order : int
        ``p`` of the penalty ``D = diag((l (l + 1))**p)``.
    count : int
        Number of samples ``k`` (with ``weighting="directions"``, of occupied cells).
    residual_rms : float
        ``sqrt(|(I - A) y|**2 / k)``, metres.
    sigma2 : float
        Noise variance ``|(I - A) y|**2 / (k - tr A)``, m^2 (nan if ``k - tr A`` is ~0).
    effective_dof : float
        ``tr A``, the effective number of parameters.
    covariance : (n_coef, n_coef) float
        Bayesian covariance ``sigma2 (X^T X + k lambda D)^-1`` of the coefficients, m^2 (see
        the module docstring for why the Bayesian form).
    coverage : float
        Fraction of the :data:`COVERAGE_DIRECTIONS` Fibonacci directions that have a sample
        within :attr:`coverage_angle`.
    coverage_angle : float
        ``theta_c``, radians.
    gcv_score : float
        ``V(lambda) = k |(I - A) y|**2 / (k - tr A)**2`` at the ``lambda`` used, m^2.
    warnings : list of str
        Problems worth knowing (radius not positive everywhere, GCV at a search bound, ...).
    weighting : str
        ``"samples"`` or ``"directions"`` (see the module docstring).
    samples : int
        Number of contact points behind the fit (``count`` with ``weighting="samples"``).
    """

    coefficients: np.ndarray
    degree: int
    regularization: float
    smoothness_order: int
    count: int
    residual_rms: float
    sigma2: float
    effective_dof: float
    covariance: np.ndarray
    coverage: float
    coverage_angle: float
    gcv_score: float
    warnings: list = field(default_factory=list)
    positive: bool = True
    weighting: str = "samples"
    samples: int = 0
    _cache: dict = field(default_factory=dict, repr=False)

    def _basis(self, azimuth, elevation) -> np.ndarray:
        try:
            return real_spherical_harmonics(self.degree, azimuth, elevation)
        except GeometryError as exc:
            raise ReconstructionError(str(exc)) from exc

    def radius(self, azimuth, elevation) -> np.ndarray:
        """Fitted radius ``rho(u, v)``, metres.

        Parameters
        ----------
        azimuth, elevation : array_like
            ``u`` about O's z from O's x and ``v`` from O's xy-plane, radians; broadcast.

        Returns
        -------
        numpy.ndarray
            The broadcast shape of the inputs.
        """
        return self._basis(azimuth, elevation) @ self.coefficients

    def radius_std(self, azimuth, elevation) -> np.ndarray:
        """Pointwise standard deviation of the fitted radius, ``sqrt(y^T Sigma y)``, metres.

        ``y`` is the vector of ``Y_lm(u, v)``; large values mark where the surface is poorly
        known (few or no samples nearby).

        Parameters
        ----------
        azimuth, elevation : array_like
            Radians, broadcast as in :meth:`radius`.

        Returns
        -------
        numpy.ndarray
            The broadcast shape of the inputs.
        """
        Y = self._basis(azimuth, elevation)
        var = np.einsum("...i,ij,...j->...", Y, self.covariance, Y)
        return np.sqrt(np.maximum(var, 0.0))

    def points(self, azimuth, elevation) -> np.ndarray:
        """Surface points ``rho(u, v) d(u, v)`` in O, shape ``broadcast + (3,)``, metres."""
        u, v = np.broadcast_arrays(np.asarray(azimuth, float), np.asarray(elevation, float))
        cv = np.cos(v)
        d = np.stack([cv * np.cos(u), cv * np.sin(u), np.sin(v)], axis=-1)
        return self.radius(u, v)[..., None] * d

    @property
    def surface(self):
        """The fit as a :class:`~drake_dxgrip.geometry.SphericalHarmonicSurface` (built on first
        access), or None if its radius is not positive everywhere (then :attr:`warnings` says
        where)."""
        if "surface" not in self._cache:
            surface = None
            if self.positive:
                from drake_dxgrip.geometry.surfaces import SphericalHarmonicSurface

                try:
                    surface = SphericalHarmonicSurface(self.coefficients, self.degree)
                except GeometryError as exc:
                    self.warnings.append(f"no surface: {exc}")
            self._cache["surface"] = surface
        return self._cache["surface"]

    def __repr__(self) -> str:
        return (f"FitResult(degree={self.degree}, regularization={self.regularization:.3g}, "
                f"count={self.count}, residual_rms={self.residual_rms:.3g} m, "
                f"coverage={self.coverage:.3f})")


# -- the online accumulator -----------------------------------------------------------------

class OnlineSphericalHarmonicFit:
    """Accumulate contact points and fit the radial surface, in constant memory.

    Keeps ``G = X^T X`` (n_coef, n_coef), ``b = X^T y`` (n_coef,), ``y^T y``, ``k``, the
    number and the sum of the samples in each of the :data:`COVERAGE_DIRECTIONS` Fibonacci
    cells (coverage, and ``weighting="directions"``) and a fixed buffer of
    :data:`BUFFER_SIZE` samples: about ``8 n_coef**2 + 70 kB`` bytes whatever the number of
    samples. A single-point :meth:`add` only validates and buffers the point; a full buffer is
    flushed as one block (harmonics of 256 points by the vectorised recursion, a few
    rank-26 matrix products, one table look-up per sample), so the cost per sample is a
    fraction of what a rank-1 update done alone costs in numpy.

    Parameters
    ----------
    degree : int
        Maximum harmonic degree ``L >= 0``; ``n_coef = (L + 1)**2``.
    smoothness_order : int, optional
        ``p`` of ``D = diag((l (l + 1))**p)``.

    Raises
    ------
    ReconstructionError
        A negative or non-integer degree or smoothness order.
    """

    def __init__(self, degree: int, smoothness_order: int = 1):
        self.degree = _check_degree(degree)
        self.smoothness_order = _check_smoothness_order(smoothness_order)
        self.n_coef = (self.degree + 1) ** 2
        self._penalty = smoothness_penalty(self.degree, self.smoothness_order)
        self._G = np.zeros((self.n_coef, self.n_coef))
        self._b = np.zeros(self.n_coef)
        self._yy = 0.0
        self._k = 0
        self._buffer = np.empty((BUFFER_SIZE, 3))
        self._n_buffered = 0
        self._coverage_angle = coverage_angle(self.degree)
        self._cos_coverage = math.cos(self._coverage_angle)
        # Per coverage cell: the number of samples and their sum (x, y, z), one array so that
        # a copy (Drake clones the reconstructor's state at every update) is one memcpy.
        self._cells = np.zeros((COVERAGE_DIRECTIONS, 4))

    # -- accumulation ---------------------------------------------------------------------
    def add(self, points_O) -> None:
        """Add one contact point (3,) or many (n, 3), metres in O.

        Raises
        ------
        ReconstructionError
            Non-finite points or points at the origin (nothing is added then).
        """
        p = np.asarray(points_O, dtype=float) if not isinstance(points_O, np.ndarray) \
            else points_O
        if p.shape == (3,) and p.dtype == np.float64:
            x, y, z = p.tolist()
            r2 = x * x + y * y + z * z
            if not (math.isfinite(r2) and r2 > MIN_RADIUS * MIN_RADIUS):
                _check_points(p)  # raises with the precise message
            self._buffer[self._n_buffered] = p
            self._n_buffered += 1
            if self._n_buffered == BUFFER_SIZE:
                self._flush()
            return
        p = _check_points(p)
        n = len(p)
        if n <= BUFFER_SIZE - self._n_buffered:
            self._buffer[self._n_buffered:self._n_buffered + n] = p
            self._n_buffered += n
            if self._n_buffered == BUFFER_SIZE:
                self._flush()
            return
        self._flush()
        for start in range(0, n, _CHUNK):
            self._update(p[start:start + _CHUNK])

    def _flush(self) -> None:
        if self._n_buffered:
            self._update(self._buffer[:self._n_buffered])
            self._n_buffered = 0

    def _update(self, p: np.ndarray) -> None:
        """Accumulate a validated block of points (n, 3)."""
        rho = np.sqrt(np.einsum("ij,ij->i", p, p))
        d = p / rho[:, None]
        X = solid_harmonics(self.degree, d)  # = Y_lm at unit directions, (n, n_coef)
        # Sub-blocks small enough for OpenBLAS to stay single-threaded: on a loaded machine its
        # thread hand-off costs far more than a 100 x 100 rank-26 update.
        step = max(1, _SINGLE_THREAD_FLOPS // (self.n_coef * self.n_coef))
        if len(p) <= BUFFER_SIZE:
            for i in range(0, len(p), step):
                B = X[i:i + step]
                self._G += B.T @ B
        else:
            self._G += X.T @ X
        self._b += X.T @ rho
        self._yy += float(rho @ rho)
        self._k += len(p)
        cells = _nearest_direction(d)
        np.add.at(self._cells, cells, np.column_stack([np.ones(len(p)), p]))

    # -- queries ----------------------------------------------------------------------------
    @property
    def count(self) -> int:
        """int: the number of samples added."""
        return self._k + self._n_buffered

    def coverage(self) -> float:
        """Covered fraction of the Fibonacci directions (see the module docstring)."""
        self._flush()
        return _coverage_from_cells(self._cells[:, 0] > 0, self._cos_coverage)

    @property
    def nbytes(self) -> int:
        """int: bytes held in the object's arrays (independent of the number of samples)."""
        return sum(a.nbytes for a in (self._G, self._b, self._buffer, self._cells,
                                      self._penalty))

    def __deepcopy__(self, memo):
        """A copy that shares nothing mutable (Drake clones a system's abstract state this way
        at every unrestricted update: only the accumulators are copied, the fixed penalty
        is shared)."""
        other = object.__new__(type(self))
        other.__dict__.update(self.__dict__)
        for name in ("_G", "_b", "_buffer", "_cells"):
            setattr(other, name, getattr(self, name).copy())
        return other

    def reset(self) -> None:
        """Forget every sample."""
        self._G[:] = 0.0
        self._b[:] = 0.0
        self._yy, self._k, self._n_buffered = 0.0, 0, 0
        self._cells[:] = 0.0

    # -- solving ----------------------------------------------------------------------------
    def solve(self, regularization, *, min_coverage: float = MIN_COVERAGE,
              weighting: str = "samples") -> FitResult:
        """Fit the surface to the samples so far.

        Parameters
        ----------
        regularization : float or "gcv"
            ``lambda >= 0`` (dimensionless), or ``"gcv"`` to choose it by generalised
            cross-validation.
        min_coverage : float, optional
            Smallest acceptable covered fraction (default :data:`MIN_COVERAGE`).
        weighting : {"samples", "directions"}, optional
            Every sample counted once, or every sampled direction (coverage cell) once,
            through the mean of its samples (see the module docstring).

        Returns
        -------
        FitResult

        Raises
        ------
        ReconstructionError
            Fewer samples (or, weighting directions, sampled cells) than coefficients, coverage
            below ``min_coverage``, a bad ``regularization`` or ``weighting``, or normal
            equations too ill-conditioned to solve (``lambda = 0`` with samples that do not
            determine every coefficient).
        """
        lam = _check_regularization(regularization)
        check_weighting(weighting)
        self._flush()
        n = self.n_coef
        coverage = self.coverage()
        if weighting == "samples":
            k, G, b, yy, unit = self._k, self._G, self._b, self._yy, "samples"
        else:
            k, G, b, yy = self._cell_moments()
            unit = f"sampled directions (coverage cells, from {self._k} samples)"
        if k < n:
            raise ReconstructionError(
                f"too few samples for degree {self.degree}: k = {k} {unit} for "
                f"n_coef = {n} coefficients (coverage {coverage:.3f} of the sphere of "
                f"directions); add samples or lower the degree")
        if coverage < min_coverage:
            raise ReconstructionError(
                f"too little coverage for degree {self.degree}: {coverage:.3f} of the sphere "
                f"of directions has a sample within {math.degrees(self._coverage_angle):.1f} "
                f"deg, below the minimum {min_coverage:.3f} (k = {k} samples); roll the "
                "object over the unexplored side or lower the degree")
        G = 0.5 * (G + G.T)
        dvec = self._penalty
        warnings: list[str] = []
        if lam == "gcv":
            lam, gcv_warnings = _gcv_lambda(G, b, yy, k, dvec)
            warnings += gcv_warnings
        H = G + np.diag((k * lam) * dvec)
        scale = np.sqrt(np.diag(H))
        if np.any(scale <= 0.0):
            raise ReconstructionError(
                f"the normal equations are singular at lambda = {lam:.3g}: use lambda > 0 "
                "or 'gcv'")
        Hs = H / np.outer(scale, scale)  # equilibrated, for an honest condition number
        eig = np.linalg.eigvalsh(Hs)
        condition = eig[-1] / eig[0] if eig[0] > 0.0 else np.inf
        if not condition < _MAX_CONDITION:
            raise ReconstructionError(
                f"the samples do not determine the degree-{self.degree} fit at lambda = "
                f"{lam:.3g}: condition number of X^T X + k lambda D is {condition:.3g} "
                f"(k = {k}, coverage {coverage:.3f}); use lambda > 0 or 'gcv', or lower the "
                "degree")
        chol = scipy.linalg.cho_factor(Hs)
        Hs_inv = scipy.linalg.cho_solve(chol, np.eye(n))
        H_inv = Hs_inv / np.outer(scale, scale)
        H_inv = 0.5 * (H_inv + H_inv.T)
        f = scipy.linalg.cho_solve(chol, b / scale) / scale
        trace_A = float(np.sum(H_inv * G))
        rss = max(yy - 2.0 * float(f @ b) + float(f @ G @ f), 0.0)
        dof = k - trace_A
        if dof > 1e-9 * k:
            sigma2 = rss / dof
            gcv = k * rss / dof**2
        else:
            sigma2 = gcv = float("nan")
            warnings.append(
                f"no residual degrees of freedom (k - tr A = {dof:.3g}): sigma2 and the "
                "covariance are undefined; add samples or regularise")
        # Positivity on the same directions SphericalHarmonicSurface checks.
        rho = solid_harmonics(self.degree, _positivity_directions()) @ f
        positive = bool(np.min(rho) > 0.0)
        if not positive:
            i = int(np.argmin(rho))
            warnings.append(
                f"fitted radius is not positive everywhere: rho = {rho[i]:.4g} m along "
                f"direction {np.round(_positivity_directions()[i], 4)}; no surface")
        f.setflags(write=False)
        covariance = sigma2 * H_inv
        covariance.setflags(write=False)
        return FitResult(
            coefficients=f, degree=self.degree, regularization=float(lam),
            smoothness_order=self.smoothness_order, count=k,
            residual_rms=math.sqrt(rss / k), sigma2=float(sigma2), effective_dof=trace_A,
            covariance=covariance, coverage=coverage, coverage_angle=self._coverage_angle,
            gcv_score=float(gcv), warnings=warnings, positive=positive, weighting=weighting,
            samples=self._k)

    def _cell_moments(self):
        """``k, G, b, y^T y`` of the occupied cells' mean points."""
        occupied = self._cells[:, 0] > 0
        means = self._cells[occupied, 1:] / self._cells[occupied, :1]
        if not len(means):
            return 0, np.zeros_like(self._G), np.zeros_like(self._b), 0.0
        rho = np.sqrt(np.einsum("ij,ij->i", means, means))
        X = solid_harmonics(self.degree, means / rho[:, None])
        return len(means), X.T @ X, X.T @ rho, float(rho @ rho)

    def __repr__(self) -> str:
        return (f"OnlineSphericalHarmonicFit(degree={self.degree}, "
                f"smoothness_order={self.smoothness_order}, count={self.count})")


def _gcv_lambda(G, b, yy, k, dvec):
    """``lambda`` minimising GCV from the accumulators; returns ``(lambda, warnings)``."""
    if not np.any(dvec):
        return 0.0, []  # degree 0: nothing is penalised, lambda has no effect
    alpha = np.trace(G) / np.sum(dvec)
    Dt = np.diag(alpha * dvec)
    theta, W = scipy.linalg.eigh(Dt, G + Dt)
    theta = np.clip(theta, 0.0, 1.0)
    one_minus = 1.0 - theta
    c2 = (W.T @ b) ** 2
    # |(I - A) y|^2 = rss0 + sum_i c_i^2 (1 - theta_i) (s0_i - s_i)^2 with s0 = 1 / (1 - theta):
    # all the cancellation sits in the lambda-independent rss0, so the score is smooth in lambda
    # (its minimiser does not see rounding noise). Directions G does not see (theta ~ 1) keep
    # the direct form -2 s c^2 + (1 - theta) s^2 c^2, which is finite there.
    seen = one_minus > 1e-10
    s0 = np.where(seen, 1.0 / np.where(seen, one_minus, 1.0), 0.0)
    rss0 = yy - float(np.sum(c2 * s0))

    def score(log10_lam):
        t = k * 10.0 ** np.asarray(log10_lam, float)[..., None] / alpha
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            s = 1.0 / (one_minus + t * theta)
            trace_A = np.sum(one_minus * s, axis=-1)
            terms = np.where(seen, c2 * one_minus * (s0 - s) ** 2,
                             c2 * s * (one_minus * s - 2.0))
            rss = np.maximum(rss0 + np.sum(terms, axis=-1), 0.0)
            dof = k - trace_A
            v = np.where(dof > 1e-9 * k, k * rss / dof**2, np.inf)
        return np.where(np.isfinite(v), v, np.inf)

    lo, hi = GCV_LOG10_BOUNDS
    grid = np.linspace(lo, hi, 65)
    values = score(grid)
    i = int(np.argmin(values))
    warnings = []
    if not np.isfinite(values[i]):
        raise ReconstructionError(
            f"GCV is undefined for every lambda in [1e{lo:g}, 1e{hi:g}] (k = {k}, "
            f"n_coef = {len(b)}): add samples")
    a, c = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    res = minimize_scalar(lambda x: float(score(x)), bounds=(a, c), method="bounded",
                          options={"xatol": 1e-9})
    best = float(res.x) if res.fun <= values[i] else float(grid[i])
    if best <= lo + 1e-3 or best >= hi - 1e-3:
        warnings.append(
            f"GCV minimum at the search bound lambda = {10.0**best:.3g} "
            f"(bounds 1e{lo:g} .. 1e{hi:g})")
    return 10.0**best, warnings


def fit_spherical_harmonics(points_O, degree, regularization, smoothness_order=1, *,
                            min_coverage: float = MIN_COVERAGE,
                            weighting: str = "samples") -> FitResult:
    """Fit ``rho(u, v) = sum f_lm Y_lm(u, v)`` to contact points by regularised least squares.

    Minimises ``(1/k) sum_i (rho_i - X_i f)**2 + lambda f^T D f``, ``D = diag((l(l+1))**p)``
    (``l = 0`` not penalised), i.e. ``f = (X^T X + k lambda D)^-1 X^T y``; see the module
    docstring for GCV, the covariance and coverage.

    Parameters
    ----------
    points_O : (k, 3) float
        Contact points in the object frame O, metres. Azimuth ``atan2(y, x)``, elevation
        ``asin(z / |p|)``, radius ``|p|`` (paper eq. 3).
    degree : int
        Maximum harmonic degree ``L >= 0`` (``(L + 1)**2`` coefficients).
    regularization : float or "gcv"
        ``lambda >= 0`` (dimensionless), or ``"gcv"``.
    smoothness_order : int, optional
        ``p``: 1 penalises the gradient energy, 2 the Laplacian energy.
    min_coverage : float, optional
        Smallest acceptable covered fraction of the sphere of directions.
    weighting : {"samples", "directions"}, optional
        ``"samples"`` (the default) is the fit above; ``"directions"`` fits the mean point of
        each sampled coverage cell instead (see the module docstring).

    Returns
    -------
    FitResult
        Identical (to rounding) to :meth:`OnlineSphericalHarmonicFit.solve` on the same points.

    Raises
    ------
    ReconstructionError
        Non-finite points, points at the origin, a negative or non-integer degree, a negative
        ``lambda``, fewer samples than coefficients, too little coverage, or samples that do
        not determine an unregularised fit.
    """
    fit = OnlineSphericalHarmonicFit(degree, smoothness_order)
    fit.add(_check_points(points_O))
    return fit.solve(regularization, min_coverage=min_coverage, weighting=weighting)
