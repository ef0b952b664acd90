"""Small rotation helpers: the 2-D rotation, angle wrapping, the cross-product matrix, the
exponential map of SO(3) and the quaternion product; angles in radians."""

from __future__ import annotations

import math

import numpy as np


def rot2(angle: float) -> np.ndarray:
    """The 2-D rotation matrix by ``angle`` radians, (2, 2)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def wrap_angle(angle: float) -> float:
    """``angle`` in ``(-pi, pi]``."""
    return float(np.pi - (np.pi - angle) % (2 * np.pi))


def skew(v) -> np.ndarray:
    """``[v]x``: ``skew(v) @ u == cross(v, u)``."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def cross3(a, b) -> np.ndarray:
    """``a x b`` of two 3-vectors, written out: ``numpy.cross`` costs some 100 us on a pair
    of 3-vectors (its broadcasting), which matters in a per-step update."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def exp_so3(w, dt: float) -> np.ndarray:
    """``exp([w]x dt)`` (Rodrigues), (3, 3)."""
    theta = float(np.linalg.norm(w)) * dt
    if theta < 1e-12:
        return np.eye(3) + skew(w) * dt
    K = skew(np.asarray(w) / np.linalg.norm(w))
    return np.eye(3) + np.sin(theta) * K + (1.0 - np.cos(theta)) * K @ K


def log_so3(R) -> np.ndarray:
    """The rotation vector ``w`` (3,) with ``exp([w]x) = R`` for a rotation matrix ``R``
    (3, 3) of angle below pi (the angle from the trace, the axis from the skew part)."""
    R = np.asarray(R, dtype=float)
    v = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = math.sqrt(float(v @ v))  # sin(angle)
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)  # cos(angle)
    angle = math.atan2(s, c)
    return v * (angle / s if s > 1e-12 else 1.0 + angle * angle / 6.0)


def exp_so3_many(w) -> np.ndarray:
    """``exp([w_k]x)`` (k, 3, 3) of rotation vectors ``w`` (k, 3) (Rodrigues, vectorised)."""
    w = np.asarray(w, dtype=float)
    angle = np.linalg.norm(w, axis=1)
    k = w / np.where(angle > 0.0, angle, 1.0)[:, None]
    K = np.zeros((len(w), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    a = angle[:, None, None]
    return np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)


def quaternion_product(a, b) -> np.ndarray:
    """The Hamilton product ``a b`` of quaternions ``(w, x, y, z)``, elementwise in the
    entries' type (numbers, or Drake's symbolic variables and expressions)."""
    return np.array([
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]])
