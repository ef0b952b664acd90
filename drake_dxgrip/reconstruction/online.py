"""The online spherical-harmonic fit in constant memory (:class:`OnlineSphericalHarmonicFit`)
and the batch fit, which is one online block (:func:`fit_spherical_harmonics`)."""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from drake_dxgrip.errors import ReconstructionError
from drake_dxgrip.geometry.harmonics import check_degree, solid_harmonics
from drake_dxgrip.reconstruction.coverage import (
    COVERAGE_DIRECTIONS,
    _coverage_from_cells,
    _nearest_direction,
    _positivity_directions,
    coverage_angle,
)
from drake_dxgrip.reconstruction.fit import (
    _MAX_CONDITION,
    MIN_COVERAGE,
    MIN_RADIUS,
    FitResult,
    _check_points,
    _check_smoothness_order,
    _gcv_lambda,
    check_regularization,
    check_weighting,
    smoothness_penalty,
)

#: Samples held before a block update (a fixed buffer: constant memory, 6 kB).
BUFFER_SIZE = 256
#: OpenBLAS runs a product single-threaded below about 2**18 multiply-adds.
_SINGLE_THREAD_FLOPS = 2**18
#: Resolution (z bands, azimuth bins) of the table mapping a direction to its lattice cell.
#: Largest block evaluated at once when adding many points (bounds transient memory).
_CHUNK = 2048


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
        self.degree = check_degree(degree, error=ReconstructionError)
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
        lam = check_regularization(regularization)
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
