"""Closed geodesic loops on an object and what rolling along them does (paper section IV-C).

A loop is a closed path on the object, based at a point ``b``, made of geodesic sides.  Rolled
on the plane without slip or spin it returns the contact to ``b`` and changes the state by

- ``w`` (2,): the translation of the contact on the plane, expressed in the Gauss frame
  ``(e1, e2)`` of ``b`` -- the *development* of the loop: the polyline of its side lengths with
  the turning angles between them;
- ``dpsi``: the holonomy, ``2 pi - sum of turning angles = integral of K dA`` (Gauss--Bonnet).

These compose as a group (:class:`LoopEffect`): with the plane map ``A(psi)`` of
:mod:`drake_dxgrip.rolling` (a reflection, ``A(psi + d) = A(psi) Rot(-d)``), executing ``g1``
then ``g2`` gives ``(w1 + Rot(-dpsi1) w2, dpsi1 + dpsi2)``, and a rolled state
``(b, x, psi)`` goes to ``(b, x + A(psi) w, psi + dpsi)``.  The plane path of a loop is
``A(psi)`` applied to its development: straight segments of the sides' lengths.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_dxgrip.errors import GeometryError, PlanningError
from drake_dxgrip.geometry import geodesic_between, geodesics
from drake_dxgrip.geometry.rotations import rot2, wrap_angle
from drake_dxgrip.geometry.surfaces import Surface, SurfaceCoordinates


def plane_map(psi: float) -> np.ndarray:
    """``A(psi)``: object tangent-frame coordinates to plane coordinates (an involution)."""
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, s], [s, -c]])


@dataclass(frozen=True)
class LoopEffect:
    """What a loop does: translation ``w`` (2,) in the base Gauss frame, holonomy ``dpsi``."""

    w: np.ndarray
    dpsi: float

    def then(self, other: LoopEffect) -> LoopEffect:
        """The effect of executing ``self`` and then ``other``."""
        return LoopEffect(self.w + rot2(-self.dpsi) @ other.w, self.dpsi + other.dpsi)

    def inverse(self) -> LoopEffect:
        return LoopEffect(-rot2(self.dpsi) @ self.w, -self.dpsi)


@dataclass(frozen=True)
class Loop:
    """A closed path on the object given by its development: segment vectors ``segments``
    (k, 2) in the base Gauss frame (each the length and heading of a geodesic side), and its
    holonomy ``dpsi``.  ``vertices_O`` (k, 3) are the corners on the object (O, metres)."""

    segments: np.ndarray
    dpsi: float
    vertices_O: np.ndarray

    @property
    def effect(self) -> LoopEffect:
        return LoopEffect(self.segments.sum(axis=0), self.dpsi)

    @property
    def length(self) -> float:
        """Path length on the object (= on the plane), metres."""
        return float(np.linalg.norm(self.segments, axis=1).sum())

    @property
    def moves(self) -> int:
        """Number of elementary moves (geodesic sides, straight plane segments)."""
        return len(self.segments)

    def reversed(self) -> Loop:
        """The same loop traversed the other way: its effect is the inverse."""
        # The reversed development, seen from the frame at the end of the loop: points
        # Rot(dpsi) (P_j - w) in reverse order.
        points = np.vstack([[0.0, 0.0], np.cumsum(self.segments, axis=0)])
        back = (points[::-1] - points[-1]) @ rot2(self.dpsi).T
        return Loop(np.diff(back, axis=0), -self.dpsi, self.vertices_O[::-1].copy())


class LoopFactory:
    """Geodesic quadrilaterals ``R(theta, rho)`` based at one point of a surface.

    ``R(theta, rho)`` has corners ``b``, ``exp_b(rho e(theta))``,
    ``exp_b(sqrt(2) rho e(theta + pi/4))``, ``exp_b(rho e(theta + pi/2))`` with
    ``e(a) = cos(a) e1 + sin(a) e2`` in the base's Gauss frame: a geodesic "square" turning left
    about the outward normal, so that its holonomy is ``integral of K dA`` over it (about
    ``K rho^2``) and its translation is of order ``K rho^3``.  (The paper's construction uses
    right angles at the first and last corners; any closed geodesic quadrilateral serves, and
    this one needs two boundary-value solves instead of an intersection.)

    Parameters
    ----------
    surface : Surface
    base : SurfaceCoordinates
        The base point and the chart whose Gauss frame the effects are expressed in.
    rtol : float
        Relative tolerance of the geodesics (the loops' effects are good to about this).
    """

    def __init__(self, surface: Surface, base: SurfaceCoordinates, rtol: float = 1e-10):
        self.surface = surface
        self.rtol = rtol
        self.base = base
        geo = surface.local_geometry(base.chart, base.u[0], base.u[1])
        self.p_OB = geo.p
        self.e1, self.e2 = geo.gauss_frame[:, 0], geo.gauss_frame[:, 1]
        self._cache: dict = {}

    def _direction(self, angle):
        return np.cos(angle) * self.e1 + np.sin(angle) * self.e2

    def quadrilateral(self, theta: float, rho: float) -> Loop:
        """``R(theta, rho)``, computed exactly (geodesics to 1e-11)."""
        key = (round(theta, 14), round(rho, 15))
        if key in self._cache:
            return self._cache[key]
        if not rho > 0:
            raise PlanningError(f"a quadrilateral needs a positive size, got rho = {rho} m")
        angles = np.array([theta, theta + np.pi / 4, theta + np.pi / 2])
        lengths = np.array([rho, np.sqrt(2) * rho, rho])
        starts = np.tile(self.p_OB, (3, 1))
        dirs = np.array([self._direction(a) for a in angles])
        tol = dict(rtol=self.rtol, atol=self.rtol * 1e-2)
        corners, ends_t = geodesics(self.surface, starts, dirs, lengths, **tol)
        try:
            side1 = geodesic_between(self.surface, corners[0], corners[1], tolerance=1e-10, **tol)
            side2 = geodesic_between(self.surface, corners[1], corners[2], tolerance=1e-10, **tol)
        except GeometryError as exc:
            raise PlanningError(
                f"geodesic quadrilateral of size {rho * 1e3:.3g} mm is too large for the "
                f"surface here: {exc}"
            ) from exc
        # Tangents at the ends and starts of the four sides (O frame).
        t_in = [ends_t[0], side1.tangent_at(-1), side2.tangent_at(-1), -dirs[2]]
        t_out = [side1.tangent_at(0), side2.tangent_at(0), -ends_t[2], dirs[0]]
        at = [corners[0], corners[1], corners[2], self.p_OB]
        normals = self.surface.geometry_at(np.array(at)).normal
        turns = np.array([
            np.arctan2(n @ np.cross(a, b), a @ b) for n, a, b in zip(normals, t_in, t_out)
        ])
        side_lengths = np.array([rho, side1.length, side2.length, rho])
        headings = theta + np.concatenate([[0.0], np.cumsum(turns[:3])])
        segments = side_lengths[:, None] * np.column_stack([np.cos(headings), np.sin(headings)])
        loop = Loop(segments, wrap_angle(2 * np.pi - turns.sum()),
                    np.vstack([self.p_OB, corners]))
        self._cache[key] = loop
        return loop

    def holonomy(self, theta: float, rho: float) -> float:
        return self.quadrilateral(theta, rho).dpsi

    def quadrilateral_with_holonomy(self, theta: float, target: float, rho_max: float,
                                    tolerance: float = 1e-9, known=None) -> Loop:
        """``R(theta, rho)`` with ``rho <= rho_max`` whose holonomy is ``|target|``, traversed
        so that its holonomy has the sign of ``target``.

        Secant iterations on ``sqrt|holonomy|``, which is nearly linear in ``rho``
        (holonomy ~ K rho^2), from the size interpolated through the origin and ``known``
        = ``(rho, holonomy)`` (default: the loop of size ``rho_max``).
        """
        goal = abs(target)
        if goal == 0:
            raise PlanningError("a quadrilateral with zero holonomy was asked for")
        h_max = abs(self.holonomy(theta, rho_max))
        if goal > h_max * (1 + 1e-12):
            raise PlanningError(
                f"holonomy {goal:.4g} rad needs a quadrilateral larger than {rho_max * 1e3:.4g}"
                f" mm (which gives {h_max:.4g} rad)"
            )
        r0, h0 = (rho_max, h_max) if known is None else (known[0], abs(known[1]))
        f0 = np.sqrt(h0) - np.sqrt(goal)
        r1 = r0 * np.sqrt(goal / h0)
        for _ in range(30):
            h1 = abs(self.holonomy(theta, r1))
            if abs(h1 - goal) <= tolerance:
                break
            f1 = np.sqrt(h1) - np.sqrt(goal)
            r0, r1, f0 = r1, r1 - f1 * (r1 - r0) / (f1 - f0), f1
            r1 = float(np.clip(r1, 1e-6 * rho_max, rho_max))
        else:
            raise PlanningError(f"could not match holonomy {goal:.6g} rad (got {h1:.6g})")
        loop = self.quadrilateral(theta, r1)
        return loop if np.sign(loop.dpsi) == np.sign(target) else loop.reversed()
