"""Exact convex routines for the obstacle checks: the minimum of a quadratic form over a box
(does a box meet an ellipsoid?) and the signed distance between a convex body, given by its
support function, and an axis-aligned box (metres; > 0 apart, < 0 the penetration depth)."""

from __future__ import annotations

import itertools
import math

import numpy as np

from drake_dxgrip.geometry.lattice import fibonacci_directions

_CORNERS = np.array(list(itertools.product((0, 1), repeat=3)), dtype=bool)  # (8, 3)
_AXES = np.arange(3)


def min_quadratic_over_box(G, M, lower, upper) -> float:
    """``min y^T G y`` over the box ``lower <= y <= upper``, exactly.

    Parameters
    ----------
    G : (3, 3) float
        Symmetric positive definite.
    M : (3, 3) float
        Its inverse ``G^-1``.
    lower, upper : (3,) float
        The box, ``lower <= upper``.

    Returns
    -------
    float
        The minimum.  The minimiser lies in the relative interior of one of the box's 27 faces
        (8 vertices, 12 edges, 6 faces, the interior), where it is the minimiser over the face's
        affine hull: ``y_i <- y_i - (G y)_i / G_ii`` on an edge along i,
        ``y = v M e_i / M_ii`` on a face ``y_i = v``, ``y = 0`` inside.  Every candidate is
        clipped into the box (so each is feasible) and the smallest value is the minimum.
    """
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    C = np.where(_CORNERS, upper, lower)  # (8, 3) vertices
    Y = np.empty((39, 3))
    Y[:8] = C
    Y1 = Y[8:32].reshape(3, 8, 3)  # edges along axis i, through each vertex
    Y1[:] = C
    Y1[_AXES, :, _AXES] = (C - (C @ G) / G.diagonal()).T
    V = np.stack([lower, upper])  # (2, 3): faces y_i = v
    Y[32:38] = ((V / M.diagonal())[:, :, None] * M).reshape(6, 3)
    Y[38] = 0.0
    np.clip(Y, lower, upper, out=Y)
    return float(((Y @ G) * Y).sum(axis=1).min())


def _cube_directions() -> np.ndarray:
    d = np.array([v for v in itertools.product((-1, 0, 1), repeat=3) if any(v)], dtype=float)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


#: Starting directions of the signed-distance search: 642 near-uniform and 26 cube directions.
SEARCH_DIRECTIONS = np.vstack([fibonacci_directions(642), _cube_directions()])
SEARCH_DIRECTIONS.setflags(write=False)


def _tangent_steps(n: np.ndarray) -> np.ndarray:
    """Tangent directions at the unit vector ``n`` (14, 3): the projected coordinate axes
    (which keep to the planes ``n_i = 0`` where a box's support function has its kinks; zero
    rows where ``n`` is an axis) and 4 directions of an orthonormal tangent basis, both signs."""
    x, y, z = float(n[0]), float(n[1]), float(n[2])
    P = np.eye(3) - np.outer(n, n)
    norms = np.sqrt(np.einsum("ij,ij->i", P, P))
    P /= np.where(norms > 1e-12, norms, 1.0)[:, None]
    if abs(x) <= abs(y) and abs(x) <= abs(z):  # t1 = n x e_k for the smallest |n_k|
        t1 = (0.0, z, -y)
    elif abs(y) <= abs(z):
        t1 = (-z, 0.0, x)
    else:
        t1 = (y, -x, 0.0)
    s = 1.0 / math.sqrt(t1[0] ** 2 + t1[1] ** 2 + t1[2] ** 2)
    t1 = (t1[0] * s, t1[1] * s, t1[2] * s)
    t2 = (y * t1[2] - z * t1[1], z * t1[0] - x * t1[2], x * t1[1] - y * t1[0])
    r = 0.5**0.5
    T = np.array([
        t1, t2,
        ((t1[0] + t2[0]) * r, (t1[1] + t2[1]) * r, (t1[2] + t2[2]) * r),
        ((t1[0] - t2[0]) * r, (t1[1] - t2[1]) * r, (t1[2] - t2[2]) * r),
    ])
    T = np.vstack([P, T])
    return np.vstack([T, -T])


def _maximize_on_sphere(f, starts: np.ndarray, step: float = 0.1, tol: float = 1e-9,
                        max_iterations: int = 300):
    """The best ``(value, n)`` of pattern searches for ``max f(n)``, ``|n| = 1``, from each of
    ``starts`` (k, 3); ``f`` maps (m, 3) unit vectors to (m,) values.

    Besides the tangent steps, each iteration tries ``n`` with its components smaller than
    the step set to zero, so that the search lands exactly on the planes ``n_i = 0`` where a
    box's support function has its kinks (and then keeps to them); a step must improve the
    value by more than 1e-15 to count.
    """
    best_value, best_n = -math.inf, None
    eye = np.eye(3, dtype=bool)
    for n in starts:
        value, h = float(f(n[None])[0]), step
        for _ in range(max_iterations):
            if h <= tol:
                break
            cand = [math.cos(h) * n + math.sin(h) * _tangent_steps(n)]
            small = (np.abs(n) < 2.0 * h) & (n != 0.0)
            if small.any():
                masks = [small]
                if small.sum() > 1:
                    masks += [eye[i] for i in np.flatnonzero(small)]
                for mask in masks:
                    snapped = np.where(mask, 0.0, n)
                    if snapped @ snapped > 0.25:
                        cand.append(snapped[None])
            cand = np.vstack(cand)
            cand /= np.sqrt(np.einsum("ij,ij->i", cand, cand))[:, None]
            vals = f(cand)
            j = int(np.argmax(vals))
            if vals[j] > value + 1e-15:
                value, n = float(vals[j]), cand[j]
            else:
                h *= 0.5
        if value > best_value:
            best_value, best_n = value, n
    return best_value, best_n


def box_signed_distance(support, box_center, box_size, starts: int = 4):
    """Signed distance (metres) between a convex object and an axis-aligned box.

    ``sd = max over unit n of [min_{b in box} n . b - h(n)]``, with ``h`` the object's support
    function: the distance when apart, minus the penetration depth when overlapping.

    Parameters
    ----------
    support : callable
        ``support(N)`` -> (m,) values of the object's support function ``max_x n . x``
        (metres) for unit directions ``N`` (m, 3) in P, relative to the point ``box_center``
        is measured from (pass ``box_center - c`` with ``support`` relative to c).
    box_center : (3,) float
        Box centre in P, relative to the same point as ``support``.
    box_size : (3,) float
        Box edge lengths.
    starts : int
        Pattern searches from this many best of :data:`SEARCH_DIRECTIONS` when the object and
        the box overlap (one when they are apart, where the maximum is unique).

    Returns
    -------
    sd : float
        A lower bound of the signed distance, converged to ~1e-9 m.
    n : (3,) float
        The separating direction found (from the object towards the box).
    """
    d = np.asarray(box_center, dtype=float)
    hs = 0.5 * np.asarray(box_size, dtype=float)

    def separation(N):
        return N @ d - np.abs(N) @ hs - support(N)

    values = separation(SEARCH_DIRECTIONS)
    if values.max() > 0.0:
        starts = 1  # apart: the separation is unimodal on the sphere (its superlevel sets
        # above 0 are intersections of the sphere with convex cones)
    first = np.argsort(values)[::-1][:starts]
    return _maximize_on_sphere(separation, SEARCH_DIRECTIONS[first])
