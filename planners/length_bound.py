"""A lower bound on the rolling length of an oblate spheroid under a ceiling (a calibration).

The paper's corridor (``paper_corridor``) rolls an ellipsoid with semi-axes ``(a, a, c)``,
``a > c``, under a ceiling at height ``H``.  Its height over the floor is
``2 sqrt(a^2 sin^2 beta + c^2 cos^2 beta)`` at tilt ``beta`` (the angle between its symmetry
axis and the vertical), so the ceiling caps the tilt: ``sin^2 beta <= ((H/2)^2 - c^2) /
(a^2 - c^2)`` (42.1 degrees in the corridor).  Moving the contact far along the floor with the
tilt so capped takes loops, and loops cost rolling.  This module bounds that cost from below.

**Reduced kinematics.**  Let ``k`` be the symmetry axis in P (``R_PO[:, 2]``) and ``p`` the
contact point on the floor; the plan's path is ``p(t)``, its velocity ``v = p'``, its length
``L = int |v| dt``.  Rolling without slip or spin turns the object at
``omega = (-q_2, q_1, 0)`` with ``q = M_h^-1 v``, where ``M_h`` is the horizontal 2x2 block of
the contact's radii-of-curvature tensor (the Hessian of the support function
``h(n) = sqrt(n^T A^2 n)`` at ``n = -z``, ``A^2 = a^2 I + (c^2 - a^2) k k^T`` in P).  So
``k' = omega x k`` gives, in the coordinates ``k_xy`` of the axis,

    k_xy' = J(k_xy) v,    J = k_z M_h^-1    (symmetric, 2x2: :func:`axis_rate_matrix`).

The reduced state ``(p, k_xy)`` ignores the object's turn about its own axis, which the
rolling does not depend on (the object is symmetric about it); dropping a goal constraint
only weakens the bound, so it stays a bound.

**Calibration.**  For a unit direction ``e`` on the floor, a number ``mu > 0`` and a
Lipschitz function ``F`` on the cap with ``|mu e - J(k) grad F(k)| <= 1`` everywhere in it,

    d/dt [mu e . p - F(k_xy)] = (mu e - J grad F) . v <= |v|,

so any motion inside the cap that moves the contact ``D`` along ``e`` from axis ``k_0`` to
axis ``k_1`` rolls at least ``L >= mu D - F(k_1) + F(k_0)``.  Maximising the right-hand side
over ``(mu, F)`` is a convex problem (a second-order cone program): ``F`` piecewise linear on
a polar triangulation covering the cap, the cone constraint at each triangle's three vertices,
solved by Clarabel through Drake's ``MathematicalProgram``.  ``1 / mu`` is then the most the
contact can advance per metre of rolling, in the long run.  ``J`` varies inside a triangle,
so the constraint is re-checked afterwards at seven points of every triangle and the bound
divided by the worst value found (1 + less than 1e-8 on every mesh measured): the bound holds
for the function computed, up to ``J``'s variation between those points (second order in the
mesh size).

Measured for the corridor (1 m along it, from upright to the goal tilted 20 degrees;
``bench_planner.py``; the last mesh took 3 min a solve):

| mesh (sectors x rings) | 64 x 20 | 128 x 40 | 256 x 80 | 512 x 160 |
|---|---|---|---|---|
| triangles | 2 496 | 10 112 | 40 704 | 163 328 |
| exact goal | 9.25 m | 9.69 m | 9.92 m | 10.04 m |
| within 1 mm and 0.36 deg (0.1 %) | 9.23 m | 9.67 m | 9.89 m | 10.01 m |
| within 10 mm and 3.6 deg (1 %) | 9.02 m | 9.45 m | 9.67 m | 9.78 m |

The meshes are nested, so every refinement can only raise the bound; the increments halve
(0.43, 0.23, 0.12 m), which puts its limit near 10.15 m for the exact goal.  So no plan of the
corridor within its 0.1 % tolerance rolls less than 10.01 m, and none within 1 % less than
9.78 m; the direct planner's shortened plan rolls 11.2 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_dxgrip.errors import PlanningError
from drake_dxgrip.geometry import Ellipsoid

__all__ = ["CeilingBound", "axis_rate_matrix", "ceiling_length_bound", "ceiling_tilt_cap"]

#: Barycentric points of a triangle where the cone constraint is re-checked.
_CHECK_POINTS = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [0.5, 0.5, 0], [0, 0.5, 0.5],
                          [0.5, 0, 0.5], [1 / 3, 1 / 3, 1 / 3]])


def _spheroid(surface) -> tuple[float, float]:
    if not isinstance(surface, Ellipsoid):
        raise PlanningError(f"the ceiling bound is for spheroids (Ellipsoid with a = b > c), "
                            f"got {surface!r}")
    a, b, c = (float(s) for s in surface.semi_axes)
    if abs(a - b) > 1e-12 * a or not c < a:
        raise PlanningError(f"the ceiling bound is for oblate spheroids (a = b > c, symmetric "
                            f"about O's z axis), got semi-axes {a:.6g}, {b:.6g}, {c:.6g} m")
    return a, c


def ceiling_tilt_cap(surface: Ellipsoid, height: float) -> float:
    """The largest tilt (radians) of the spheroid ``surface`` (semi-axes ``(a, a, c)``,
    ``a > c``) resting on the floor under a ceiling at ``height`` metres.  Raises
    :class:`PlanningError` if it does not fit upright or the ceiling caps nothing."""
    a, c = _spheroid(surface)
    if not (np.isfinite(height) and height >= 2.0 * c):
        raise PlanningError(f"the object (height {2 * c:.4g} m upright) does not fit under "
                            f"a ceiling at {height:.4g} m")
    s2 = ((height / 2.0) ** 2 - c * c) / (a * a - c * c)
    if s2 >= 1.0:
        raise PlanningError(f"a ceiling at {height:.4g} m does not cap the tilt of an object "
                            f"{2 * a:.4g} m wide (it needs a height below {2 * a:.4g} m)")
    return float(np.arcsin(np.sqrt(s2)))


def axis_rate_matrix(surface: Ellipsoid, k_xy) -> np.ndarray:
    """``J`` (..., 2, 2): the rate of the symmetry axis' horizontal components per unit
    contact velocity on the floor, ``k_xy' = J v`` (module docstring), at axes ``k_xy``
    (..., 2) with ``|k_xy| < 1`` (the axis above the horizontal)."""
    a, c = _spheroid(surface)
    k_xy = np.asarray(k_xy, float)
    k_z = np.sqrt(1.0 - np.einsum("...i,...i->...", k_xy, k_xy))
    k = np.concatenate([k_xy, k_z[..., None]], -1)
    A2 = a * a * np.eye(3) + (c * c - a * a) * k[..., :, None] * k[..., None, :]
    An = -A2[..., :, 2]                                    # A^2 n with n = -z
    h = np.sqrt(-An[..., 2])                               # sqrt(n^T A^2 n)
    M = (A2 - An[..., :, None] * An[..., None, :] / (h * h)[..., None, None]) \
        / h[..., None, None]
    return k_z[..., None, None] * np.linalg.inv(M[..., :2, :2])


@dataclass(frozen=True)
class CeilingBound:
    """The result of :func:`ceiling_length_bound` (metres, radians)."""

    #: The lower bound on the rolling length of any motion from the start to the goal.
    length_m: float
    #: Rolling per metre of contact advance along ``direction`` in the long run (``mu``).
    metres_per_metre: float
    #: The contact's advance along ``direction`` that the bound counts (the displacement,
    #: less the position tolerance).
    displacement_m: float
    #: ``F(k_goal) - F(k_start)`` (its largest within the angle tolerance): what the ends
    #: change (negative: they add to the bound).
    end_term_m: float
    #: The tilt cap.
    max_tilt_rad: float
    #: Unit direction of the advance on the floor, (2,).
    direction: np.ndarray
    #: Triangles of the mesh, and the worst cone value re-checked inside them (>= 1).
    triangles: int
    worst_constraint: float
    #: The calibration: mesh nodes (n, 2) in axis coordinates, triangles (m, 3) and the
    #: values of ``F`` (n,) at the nodes, already divided by ``worst_constraint``.
    nodes: np.ndarray
    simplices: np.ndarray
    values: np.ndarray

    def calibration(self, k_xy) -> np.ndarray:
        """``F`` (m,) at axes ``k_xy`` (m, 2) inside the mesh, piecewise linear."""
        return _interpolate(self.nodes, self.simplices, self.values, np.atleast_2d(k_xy))

    def slack(self, p_xy, k_xy) -> np.ndarray:
        """Along a rolled path, sampled as contacts ``p_xy`` (n, 2) on the floor and axes
        ``k_xy`` (n, 2): the rolling so far minus what the bound says it must be,
        ``s - mu e.(p - p_0) + F(k) - F(k_0)`` (n,), metres.  It never decreases (the
        calibration inequality), so it shows where a plan rolls more than it must."""
        p_xy, k_xy = np.asarray(p_xy, float), np.asarray(k_xy, float)
        s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p_xy, axis=0), axis=1))]
        F = self.calibration(k_xy)
        return s - self.metres_per_metre * (p_xy - p_xy[0]) @ self.direction + F - F[0]


def _polar_mesh(radius: float, sectors: int, rings: int):
    """A centre node and ``rings`` rings of ``sectors`` nodes, evenly spaced out to a polygon
    that covers the disk of ``radius``: nodes (n, 2), triangles (m, 3)."""
    outer = radius / math.cos(math.pi / sectors) * (1.0 + 1e-9)
    angles = 2.0 * np.pi * np.arange(sectors) / sectors
    r = outer * np.arange(1, rings + 1) / rings
    nodes = np.vstack([np.zeros((1, 2)),
                       (r[:, None, None] * np.stack([np.cos(angles), np.sin(angles)], -1)[None])
                       .reshape(-1, 2)])
    j = np.arange(sectors)
    fan = np.column_stack([np.zeros(sectors, int), 1 + j, 1 + (j + 1) % sectors])
    i = np.arange(rings - 1)[:, None]
    a, b = 1 + i * sectors + j, 1 + i * sectors + (j + 1) % sectors
    c, d = a + sectors, b + sectors
    quads = np.concatenate([np.stack([a, c, d], -1), np.stack([a, d, b], -1)], 1)
    return nodes, np.vstack([fan, quads.reshape(-1, 3)])


def _locate(nodes, simplices, points):
    """Triangle index and barycentric weights (m, 3) of each point (m, 2) in the mesh."""
    P0 = nodes[simplices[:, 0]]
    E = np.stack([nodes[simplices[:, 1]] - P0, nodes[simplices[:, 2]] - P0], -1)  # (T, 2, 2)
    Einv = np.linalg.inv(E)
    tri, weights = [], []
    for q in points:
        lam = np.einsum("tij,tj->ti", Einv, q - P0)
        w = np.column_stack([1.0 - lam.sum(1), lam])
        t = int(np.argmax(w.min(1)))
        if w[t].min() < -1e-9:
            raise PlanningError(f"the axis {np.round(q, 6).tolist()} is outside the tilt cap's "
                                "mesh")
        tri.append(t)
        weights.append(w[t])
    return np.array(tri, int), np.array(weights)


def _interpolate(nodes, simplices, values, points):
    tri, w = _locate(nodes, simplices, points)
    return np.einsum("mi,mi->m", w, values[simplices[tri]])


def ceiling_length_bound(surface: Ellipsoid, height: float, R_PO_start, R_PO_goal,
                         displacement, *, position_tolerance: float = 0.0,
                         angle_tolerance: float = 0.0, sectors: int = 256,
                         rings: int = 80) -> CeilingBound:
    """A lower bound (module docstring) on the rolling length of any motion of the spheroid
    ``surface`` under a ceiling at ``height`` metres from orientation ``R_PO_start`` to
    ``R_PO_goal`` ((3, 3)) whose contact moves by ``displacement`` ((2,) metres in P).

    With tolerances it bounds every motion that ends within ``position_tolerance`` metres of
    that contact and ``angle_tolerance`` radians of that orientation (as a plan within a
    scenario's tolerance does): the advance counts ``position_tolerance`` less, and ``F`` at
    the end is its largest over the axes within ``angle_tolerance`` of the goal's (at the mesh
    nodes there and at 720 points of the region's edge).  The mesh is polar, ``sectors`` x
    ``rings`` (the defaults, 40 704 triangles, take about a minute here; the bound rises as the
    mesh is refined).  Raises :class:`PlanningError` for a surface that is not an oblate
    spheroid, a ceiling that does not cap its tilt, a start or goal tilted past the cap, a
    negative tolerance or a mesh of fewer than 8 sectors or 2 rings."""
    from pydrake.solvers import ClarabelSolver, MathematicalProgram

    if sectors < 8 or rings < 2:
        raise PlanningError(f"the bound's mesh needs at least 8 sectors and 2 rings, got "
                            f"{sectors} and {rings}")
    if not (position_tolerance >= 0.0 and angle_tolerance >= 0.0):
        raise PlanningError(f"tolerances must be >= 0, got {position_tolerance!r} m and "
                            f"{angle_tolerance!r} rad")
    beta = ceiling_tilt_cap(surface, height)
    cap = math.sin(beta)
    axes = []
    for name, R in (("start", R_PO_start), ("goal", R_PO_goal)):
        k = np.asarray(R, float)[:, 2]
        tilt = math.acos(min(1.0, max(-1.0, k[2])))
        if tilt > beta + 1e-9:
            raise PlanningError(f"the {name} is tilted {math.degrees(tilt):.4g} deg, past "
                                f"the ceiling's cap of {math.degrees(beta):.4g} deg")
        axes.append(k)
    d = np.asarray(displacement, float).reshape(2)
    D = float(np.linalg.norm(d))
    e = d / D if D > 0 else np.array([1.0, 0.0])
    advance = max(0.0, D - position_tolerance)
    nodes, simplices = _polar_mesh(cap, sectors, rings)
    P0 = nodes[simplices[:, 0]]
    E = np.stack([nodes[simplices[:, 1]] - P0, nodes[simplices[:, 2]] - P0], -1)
    Einv_T = np.swapaxes(np.linalg.inv(E), -1, -2)   # grad F = Einv^T [F1 - F0, F2 - F0]
    J = axis_rate_matrix(surface, nodes)

    prog = MathematicalProgram()
    mu = prog.NewContinuousVariables(1, "mu")[0]
    F = prog.NewContinuousVariables(len(nodes), "F")
    for t, (i0, i1, i2) in enumerate(simplices):
        x = np.array([mu, F[i0], F[i1], F[i2]])
        for vertex in (i0, i1, i2):
            B = J[vertex] @ Einv_T[t]                 # J grad F = B [F1 - F0, F2 - F0]
            A = np.zeros((3, 4))
            A[1:, 0] = e
            A[1:, 1] = B.sum(1)
            A[1:, 2:] = -B
            prog.AddLorentzConeConstraint(A, np.array([1.0, 0.0, 0.0]), x)
    # The end: F's largest value over the goal's axes, bounded by a variable `top`.
    k_start, k_goal = axes
    region = [k_goal[:2]]
    if angle_tolerance > 0.0:
        inside = np.flatnonzero(_unit_axes(nodes) @ k_goal >= math.cos(angle_tolerance))
        region.extend(nodes[inside])
        u = np.cross(k_goal, [1.0, 0.0, 0.0] if abs(k_goal[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        w = np.cross(k_goal, u)
        phase = 2.0 * np.pi * np.arange(720) / 720
        edge = (math.cos(angle_tolerance) * k_goal
                + math.sin(angle_tolerance) * (np.outer(np.cos(phase), u)
                                               + np.outer(np.sin(phase), w)))
        region.extend(edge[:, :2])
    tri, weights = _locate(nodes, simplices, np.vstack([k_start[:2]] + region))

    def F_at(j):
        return sum(float(wi) * F[i] for wi, i in zip(weights[j], simplices[tri[j]]))

    top = prog.NewContinuousVariables(1, "top")[0]
    prog.AddLinearEqualityConstraint(F_at(0) == 0.0)
    for j in range(1, len(tri)):
        prog.AddLinearConstraint(F_at(j) <= top)
    prog.AddLinearCost(top - advance * mu)
    result = ClarabelSolver().Solve(prog)
    if not result.is_success():
        raise PlanningError(f"the bound's cone program failed: {result.get_solution_result()}")
    mu_v, F_v = float(result.GetSolution(mu)), result.GetSolution(F)
    # Re-check |mu e - J grad F| <= 1 inside every triangle (J varies there).
    grad = np.einsum("tij,tj->ti", Einv_T, F_v[simplices[:, 1:]] - F_v[simplices[:, :1]])
    points = np.einsum("cv,tvi->tci", _CHECK_POINTS, nodes[simplices])
    residual = mu_v * e - np.einsum("tcij,tj->tci", axis_rate_matrix(surface, points), grad)
    worst = max(1.0, float(np.linalg.norm(residual, axis=-1).max()))
    mu_v, F_v = mu_v / worst, F_v / worst
    at = np.einsum("mi,mi->m", weights, F_v[simplices[tri]])
    end_term = float(at[1:].max() - at[0])
    return CeilingBound(
        length_m=max(advance, mu_v * advance - end_term), metres_per_metre=mu_v,
        displacement_m=advance, end_term_m=end_term, max_tilt_rad=beta, direction=e,
        triangles=len(simplices), worst_constraint=worst, nodes=nodes, simplices=simplices,
        values=F_v)


def _unit_axes(k_xy):
    """The unit axes (n, 3) above the horizontal with horizontal components ``k_xy``."""
    return np.column_stack([k_xy, np.sqrt(np.clip(1.0 - (k_xy ** 2).sum(1), 0.0, None))])
