"""The regularised spherical-harmonic fit's pieces: argument checks, the smoothness penalty,
the result (:class:`FitResult`) and the GCV choice of lambda (see the package docstring)."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from scipy.optimize import minimize_scalar

from drake_dxgrip.errors import GeometryError, ReconstructionError
from drake_dxgrip.geometry.harmonics import (
    check_degree,
    degree_order,
    real_spherical_harmonics,
)

#: How samples are weighted in a fit (see the module docstring).
WEIGHTINGS = ("samples", "directions")
#: Smallest covered fraction a fit accepts by default (see the module docstring).
MIN_COVERAGE = 0.5
#: Samples closer than this to O's origin (m) have no usable direction and are rejected.
MIN_RADIUS = 1e-9
#: ``log10`` bounds of the GCV search for ``lambda`` (dimensionless).
GCV_LOG10_BOUNDS = (-14.0, 2.0)
#: Samples held before a block update (a fixed buffer: constant memory, 6 kB).
#: Condition number of ``X^T X + k lambda D`` beyond which the normal equations are rejected.
_MAX_CONDITION = 1e13


# -- small helpers --------------------------------------------------------------------------

def _check_smoothness_order(p) -> int:
    if isinstance(p, (bool, np.bool_)) or not isinstance(p, numbers.Integral) or int(p) < 0:
        raise ReconstructionError(
            f"smoothness_order must be a non-negative integer (1: gradient, 2: Laplacian), "
            f"got {p!r}")
    return int(p)


def check_regularization(regularization):
    """``"gcv"`` (any case, given as a string) or a float ``lambda >= 0`` (given as a number or
    a numeric string, as in a scenario file); anything else is a :class:`ReconstructionError`."""
    if isinstance(regularization, str):
        if regularization.strip().lower() == "gcv":
            return "gcv"
        try:
            regularization = float(regularization)
        except ValueError:
            raise ReconstructionError(
                f"regularization must be a number >= 0 or the string 'gcv', got "
                f"{regularization!r}") from None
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
    degree = check_degree(degree, error=ReconstructionError)
    p = _check_smoothness_order(smoothness_order)
    l, _ = degree_order(degree)  # noqa: E741
    d = (l * (l + 1.0)) ** p
    d[0] = 0.0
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


