"""The rolling object against the world: corridor walls and ceiling, boxes, a workspace disk.

Frames and units: P is the plane (world) frame, its xy-plane the floor z = 0 on which the
object rolls (the floor is the rolling plane, not an obstacle); O is the object frame of the
surface; a pose is ``X_PO`` (or ``R_PO`` (3, 3) and ``p_PO`` (3,)); lengths are metres.

The constraints, each with a name used in messages:

- ``"left wall"``: the plane y = +width/2 (outward normal +y), ``"right wall"``: y = -width/2
  (normal -y), ``"ceiling"``: z = height (normal +z), from a corridor along P's x axis;
- ``"box 0"``, ``"box 1"``, ...: axis-aligned boxes;
- ``"workspace"``: a disk on the floor that the contact point (the object's lowest point) must
  stay in.

Each constraint has a signed distance (metres, > 0 free, < 0 violated):

- walls and ceiling: the wall's offset minus the object's extent along the wall's normal n,
  ``n . p_PO + h_O(R_PO^T n)`` with ``h_O`` the support function;
- boxes: the signed distance between the object and the box through their support
  functions, ``sd = max over unit n of [min_{b in box} n.b - max_{x in object} n.x]``: the
  Euclidean distance when apart, minus the penetration depth (the shortest translation that
  separates them) when they overlap.  The maximum over the sphere of directions is found from
  a fixed set of 668 directions refined by a pattern search that keeps to the box's axis
  planes; any direction gives a lower bound, so the result never overstates the clearance;
  it converges to ~1e-9 m (a millisecond or a few);
- workspace: the disk radius minus the distance of the contact point from its centre.

Spheres and ellipsoids are exact: the support function ``h_O(w) = sqrt(w^T A^2 w)`` is closed
form, and whether a box meets the ellipsoid is decided exactly (``is_free``) by minimising
``(q - c)^T M^-1 (q - c)`` (``M = R A^2 R^T``) over the box q, enumerating its 27 faces
(vertices, edges, faces, interior), each a closed-form equality-constrained minimum.

Any other surface is replaced by the convex hull of its mesh ``surface.to_trimesh(4)``
(``10 * 4**4 + 2 = 2562`` vertices on the surface): walls and ceiling from the largest vertex
extent; boxes from the hull's support function, with separation along a hull face normal,
hull vertices inside the box and box corners inside the hull as quick tests; the contact point
from a quadratic fitted around the lowest vertex.  Errors follow: the mesh lies inside a convex
surface by its chord sagitta (about ``(edge length)^2 / (8 * radius of curvature)``: 0.3 mm for
a 0.30 x 0.24 x 0.20 m ellipsoid), so extents and box distances are short by up to that; the
contact point is off by about twice that; and a non-convex object is checked as its convex
hull (conservative: its concavities count as solid).  Pass the contact point ``p_xy`` (known
exactly to a rolling planner) to the workspace check to avoid the fit.  These checks cost tens
of microseconds, more near boxes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from drake_dxgrip.planners.convex import (
    _CORNERS,
    SEARCH_DIRECTIONS,
    box_signed_distance,
    min_quadratic_over_box,
)

from drake_dxgrip.errors import PlanningError, ScenarioError
from drake_dxgrip.geometry import Ellipsoid, Sphere

__all__ = ["SEARCH_DIRECTIONS", "Box", "Corridor", "Obstacles", "Workspace",
           "box_signed_distance", "min_quadratic_over_box"]


# -- the obstacles themselves --------------------------------------------------------------------


@dataclass(frozen=True)
class Corridor:
    """A corridor along P's x axis: walls at ``y = +-width/2``, ceiling at ``z = height``
    (metres; ``math.inf`` for none)."""

    width: float
    height: float


@dataclass(frozen=True)
class Box:
    """An axis-aligned box: ``center`` (3,) in P and edge lengths ``size`` (3,), metres."""

    center: np.ndarray
    size: np.ndarray

    @property
    def lower(self) -> np.ndarray:
        """The corner of smallest coordinates (3,), P."""
        return self.center - 0.5 * self.size

    @property
    def upper(self) -> np.ndarray:
        """The corner of largest coordinates (3,), P."""
        return self.center + 0.5 * self.size


@dataclass(frozen=True)
class Workspace:
    """A disk on the floor: ``center`` (2,) in P and ``radius``, metres."""

    center: np.ndarray
    radius: float


def _get(spec, name: str, index: int):
    """``spec.name``, ``spec[name]`` or ``spec[index]``."""
    if hasattr(spec, name):
        return getattr(spec, name)
    if isinstance(spec, dict):
        return spec[name]
    return spec[index]


def _as_corridor(spec) -> Corridor | None:
    if spec is None:
        return None
    if isinstance(spec, Corridor):
        return spec
    width, height = float(_get(spec, "width", 0)), float(_get(spec, "height", 1))
    for name, value in (("width", width), ("height", height)):
        if not value > 0:  # also rejects nan
            raise ScenarioError(f"corridor {name} must be a positive length in metres (or "
                                f"inf for none), got {value!r}")
    return Corridor(width, height)


def _as_box(spec, i: int) -> Box:
    if isinstance(spec, Box):
        return spec
    center = np.asarray(_get(spec, "center", 0), dtype=float).ravel()
    size = np.asarray(_get(spec, "size", 1), dtype=float).ravel()
    if center.shape != (3,) or not np.all(np.isfinite(center)):
        raise ScenarioError(f"box {i} center must be 3 finite numbers (metres), got {center}")
    if size.shape != (3,) or not np.all(np.isfinite(size)) or not np.all(size > 0):
        raise ScenarioError(f"box {i} size must be 3 positive edge lengths (metres), got {size}")
    center.setflags(write=False)
    size.setflags(write=False)
    return Box(center, size)


def _as_workspace(spec) -> Workspace | None:
    if spec is None:
        return None
    if isinstance(spec, Workspace):
        return spec
    center = np.asarray(_get(spec, "center", 0), dtype=float).ravel()
    radius = float(_get(spec, "radius", 1))
    if center.shape != (2,) or not np.all(np.isfinite(center)):
        raise ScenarioError(f"workspace center must be 2 finite numbers (metres), got {center}")
    if not radius > 0:
        raise ScenarioError(f"workspace radius must be a positive length in metres, got "
                            f"{radius!r}")
    center.setflags(write=False)
    return Workspace(center, radius)


def _pose_arrays(X_PO):
    """``(R_PO (3, 3), p_PO (3,))`` from a RigidTransform or a (4, 4) array."""
    if hasattr(X_PO, "rotation"):
        return X_PO.rotation().matrix(), X_PO.translation()
    X = np.asarray(X_PO, dtype=float)
    if X.shape != (4, 4):
        raise ValueError(f"a pose must be a RigidTransform or a (4, 4) array, got {X.shape}")
    return X[:3, :3], X[:3, 3]


# -- the obstacle set ---------------------------------------------------------------------------


class Obstacles:
    """Obstacles for a rolling object: a corridor, axis-aligned boxes, a workspace disk.

    Parameters
    ----------
    surface : drake_dxgrip.geometry.Surface
        The object (frame O, metres).  :class:`Sphere` and :class:`Ellipsoid` are treated
        exactly; other surfaces through the convex hull of ``surface.to_trimesh(4)`` (see the
        module docstring).
    corridor : Corridor, CorridorSpec or (width, height), optional
        Walls at ``y = +-width/2`` and a ceiling at ``z = height`` (metres; inf for none).
    boxes : sequence of Box, BoxSpec or (center, size)
        Axis-aligned boxes in P, named ``"box 0"``, ``"box 1"``, ...
    workspace : Workspace, WorkspaceSpec or (center, radius), optional
        The disk on the floor the contact point must stay in.
    mesh_subdivisions : int
        Icosphere subdivisions of the mesh used for non-ellipsoidal surfaces.

    Attributes
    ----------
    corridor : Corridor or None
    boxes : tuple of Box
    workspace : Workspace or None
    exact : bool
        Whether the surface is a sphere or an ellipsoid (closed-form checks).
    """

    def __init__(self, surface, corridor=None, boxes=(), workspace=None, mesh_subdivisions=4):
        self.surface = surface
        self.corridor = _as_corridor(corridor)
        self.boxes = tuple(_as_box(b, i) for i, b in enumerate(() if boxes is None else boxes))
        self.workspace = _as_workspace(workspace)
        self._half_width = 0.5 * self.corridor.width if self.corridor else math.inf
        self._height = self.corridor.height if self.corridor else math.inf
        self._box_lo = np.array([b.lower for b in self.boxes]).reshape(-1, 3)
        self._box_hi = np.array([b.upper for b in self.boxes]).reshape(-1, 3)
        self._box_floats = [tuple(lo) + tuple(hi) for lo, hi in
                            zip(self._box_lo.tolist(), self._box_hi.tolist())]
        if self.workspace is not None:
            self._workspace_floats = tuple(float(x) for x in self.workspace.center)

        if isinstance(surface, Sphere):
            self._a2 = np.full(3, surface.r**2)
        elif isinstance(surface, Ellipsoid):
            self._a2 = np.asarray(surface.semi_axes, dtype=float) ** 2
        else:
            self._a2 = None
        self.exact = self._a2 is not None
        if self.exact:
            self._inv_a2 = 1.0 / self._a2
            self._a2_floats = tuple(float(x) for x in self._a2)
        else:
            from scipy.spatial import ConvexHull

            mesh = surface.to_trimesh(int(mesh_subdivisions))
            verts = np.asarray(mesh.vertices, dtype=float)
            hull = ConvexHull(verts)
            self._hull_index = np.asarray(hull.vertices)  # hull vertices among the mesh's
            self._Vt = np.ascontiguousarray(verts[self._hull_index].T)  # (3, nv) in O
            self._mesh_vertices = verts  # (n, 3) in O
            neighbours = [set(nb) for nb in mesh.vertex_neighbors]
            self._two_rings = [  # each vertex with its neighbours and theirs
                np.array(sorted(set().union(nb, *(neighbours[j] for j in nb)) | {i}))
                for i, nb in enumerate(neighbours)
            ]
            self._hull_A = np.ascontiguousarray(hull.equations[:, :3])  # A x + b <= 0 inside
            self._hull_b = np.ascontiguousarray(hull.equations[:, 3])

    @classmethod
    def from_spec(cls, surface, obstacles_spec) -> Obstacles:
        """From a :class:`planners.scenario.ObstaclesSpec` (or None: no obstacles)."""
        if obstacles_spec is None:
            return cls(surface)
        return cls(surface, corridor=obstacles_spec.corridor, boxes=obstacles_spec.boxes,
                   workspace=obstacles_spec.workspace)

    def __repr__(self) -> str:
        return (f"Obstacles({self.surface!r}, corridor={self.corridor}, "
                f"{len(self.boxes)} boxes, workspace={self.workspace})")

    # -- the object's geometry -------------------------------------------------------------
    def contact_point_Rp(self, R_PO, p_PO) -> np.ndarray:
        """The object's lowest point ``p_PC`` (3,) in P (the contact point when it rests on
        the floor): exact for spheres and ellipsoids, from the mesh otherwise (see the module
        docstring)."""
        R, p = np.asarray(R_PO, dtype=float), np.asarray(p_PO, dtype=float)
        if self.exact:
            w = -R[2]  # R_PO^T (-z)
            A2w = self._a2 * w
            return p + R @ (A2w / math.sqrt(w @ A2w))
        return p + self._lowest_point_mesh(R, R @ self._Vt)

    def _lowest_point_mesh(self, R, W) -> np.ndarray:
        """The lowest point relative to ``p_PO`` (3,) in P from the hull vertices ``W`` in P
        (3, nv): the lowest vertex, moved to the minimum of a quadratic
        ``z(x, y)`` fitted to its two-ring of mesh vertices (error O(h^3) for mesh spacing h
        on a smooth surface, against O(h) for the vertex alone)."""
        k = int(np.argmin(W[2]))
        ring = self._two_rings[int(self._hull_index[k])]
        Q = self._mesh_vertices[ring] @ R.T - W[:, k]  # (m, 3) about the lowest vertex
        x, y, z = Q[:, 0], Q[:, 1], Q[:, 2]
        basis = np.stack([np.ones_like(x), x, y, 0.5 * x * x, x * y, 0.5 * y * y], axis=1)
        c0, g1, g2, h11, h12, h22 = np.linalg.lstsq(basis, z, rcond=None)[0]
        det = h11 * h22 - h12 * h12
        if h11 > 0.0 and det > 0.0:
            sx = -(h22 * g1 - h12 * g2) / det
            sy = -(h11 * g2 - h12 * g1) / det
            reach = np.max(np.hypot(x, y))
            if math.hypot(sx, sy) < reach:  # trust the fit only inside the ring
                sz = c0 + g1 * sx + g2 * sy + 0.5 * (h11 * sx * sx + 2 * h12 * sx * sy
                                                     + h22 * sy * sy)
                return W[:, k] + np.array([sx, sy, min(sz, 0.0)])
        return W[:, k].copy()

    def _support_P(self, R):
        """``support(N)``: the object's support function in P relative to ``p_PO``."""
        if self.exact:
            M = (R * self._a2) @ R.T
            return lambda N: np.sqrt(np.einsum("ij,jk,ik->i", N, M, N))
        W = R @ self._Vt
        return lambda N: np.max(N @ W, axis=1)

    # -- workspace ----------------------------------------------------------------------------
    def workspace_distance(self, p_xy) -> float:
        """Signed distance (m) of the contact point ``p_xy`` (2,) inside the workspace disk's
        edge: > 0 inside, < 0 outside (``inf`` without a workspace)."""
        if self.workspace is None:
            return math.inf
        c = self.workspace.center
        return self.workspace.radius - math.hypot(p_xy[0] - c[0], p_xy[1] - c[1])

    def contact_in_workspace(self, p_xy) -> bool:
        """Whether the contact point ``p_xy`` (2,), metres in P, lies in the workspace disk."""
        return self.workspace_distance(p_xy) >= 0.0

    # -- signed distances ---------------------------------------------------------------------
    def signed_distances_Rp(self, R_PO, p_PO, p_xy=None) -> dict[str, float]:
        """Signed distance (m, > 0 free, < 0 violated) to every constraint present.

        Parameters
        ----------
        R_PO : (3, 3) float
        p_PO : (3,) float, metres.
        p_xy : (2,) float, optional
            The contact point on the floor; computed from the pose when omitted.

        Returns
        -------
        dict
            Name (``"left wall"``, ``"right wall"``, ``"ceiling"``, ``"box i"``,
            ``"workspace"``) to signed distance in metres.
        """
        return self._signed_distances(R_PO, p_PO, p_xy, far_boxes=True)

    def _signed_distances(self, R_PO, p_PO, p_xy, far_boxes: bool) -> dict[str, float]:
        R, p = np.asarray(R_PO, dtype=float), np.asarray(p_PO, dtype=float)
        out = {}
        if self.exact:
            ext_hi = ext_lo = np.sqrt((R * R) @ self._a2)
        else:
            W = R @ self._Vt
            ext_hi, ext_lo = W.max(axis=1), -W.min(axis=1)
        if self._half_width < math.inf:
            out["left wall"] = float(self._half_width - (p[1] + ext_hi[1]))
            out["right wall"] = float(self._half_width - (ext_lo[1] - p[1]))
        if self._height < math.inf:
            out["ceiling"] = float(self._height - (p[2] + ext_hi[2]))
        if self.boxes:
            support = self._support_P(R)
            # A box apart from the object's bounding box has sd >= the gap > 0.
            gap = np.maximum(self._box_lo - (p + ext_hi), (p - ext_lo) - self._box_hi).max(1)
            for i, box in enumerate(self.boxes):
                if far_boxes or gap[i] <= 0.0:
                    out[f"box {i}"] = box_signed_distance(support, box.center - p, box.size)[0]
        if self.workspace is not None:
            if p_xy is None:
                p_xy = self.contact_point_Rp(R, p)[:2]
            out["workspace"] = self.workspace_distance(p_xy)
        return out

    def signed_distances_batch(self, R_PO, p_PO, near: float = 0.05):
        """Signed distances (m) of many poses to the walls, the ceiling and the boxes (not the
        workspace, a constraint of the contact point): ``(names, sd (n, k))`` for ``R_PO``
        (n, 3, 3) and ``p_PO`` (n, 3).  A box is searched (:func:`box_signed_distance`) only
        for poses whose bounding box comes within ``near`` metres of it; farther, its
        distance is the gap between the two bounding boxes, a lower bound."""
        R, p = np.asarray(R_PO, dtype=float), np.asarray(p_PO, dtype=float)
        names, cols = [], []
        if self._half_width == math.inf and self._height == math.inf and not self.boxes:
            return names, np.zeros((len(R), 0))  # a workspace alone: no extents needed
        if self.exact:
            ext_hi = ext_lo = np.sqrt(np.einsum("nij,j->ni", R * R, self._a2))
        else:
            W = R @ self._Vt  # (n, 3, nv)
            ext_hi, ext_lo = W.max(axis=2), -W.min(axis=2)
        if self._half_width < math.inf:
            names += ["left wall", "right wall"]
            cols += [self._half_width - (p[:, 1] + ext_hi[:, 1]),
                     self._half_width - (ext_lo[:, 1] - p[:, 1])]
        if self._height < math.inf:
            names.append("ceiling")
            cols.append(self._height - (p[:, 2] + ext_hi[:, 2]))
        for i, box in enumerate(self.boxes):
            gap = np.maximum(self._box_lo[i] - (p + ext_hi), (p - ext_lo) - self._box_hi[i])
            sd = gap.max(axis=1)
            for j in np.flatnonzero(sd < near):
                sd[j] = box_signed_distance(self._support_P(R[j]), box.center - p[j],
                                            box.size)[0]
            names.append(f"box {i}")
            cols.append(sd)
        sd = np.column_stack(cols) if cols else np.zeros((len(R), 0))
        return names, sd

    def signed_distances(self, X_PO, p_xy=None) -> dict[str, float]:
        """:meth:`signed_distances_Rp` of a pose ``X_PO`` (RigidTransform or (4, 4))."""
        return self.signed_distances_Rp(*_pose_arrays(X_PO), p_xy)

    def penetrations(self, X_PO, p_xy=None) -> list[tuple[str, float]]:
        """The violated constraints of pose ``X_PO``: ``[(name, depth), ...]`` with depth > 0
        metres (how far the object is through a wall or the ceiling, the penetration depth
        into a box, how far the contact point is outside the workspace), in the order walls,
        ceiling, boxes, workspace."""
        sd = self._signed_distances(*_pose_arrays(X_PO), p_xy, far_boxes=False)
        return [(name, -d) for name, d in sd.items() if d < 0]

    def clearance(self, X_PO, p_xy=None) -> float:
        """Signed distance (m) to the nearest obstacle (workspace edge included): > 0 free,
        < 0 penetrating; ``inf`` without obstacles."""
        return min(self.signed_distances(X_PO, p_xy).values(), default=math.inf)

    def require_free(self, X_PO, what: str = "pose", p_xy=None) -> None:
        """Raise :class:`PlanningError` naming every violated constraint and its depth."""
        pen = self.penetrations(X_PO, p_xy)
        if pen:
            raise PlanningError(self.describe_penetrations(what, pen))

    def describe_penetrations(self, what: str, penetrations) -> str:
        """``penetrations`` (as :meth:`penetrations` gives them) in words: ``goal pose
        intersects the ceiling by 20 mm``; a contact point outside the workspace disk is said
        to be outside it, with the disk."""
        parts = [f"the {name} by {depth * 1e3:.3g} mm" for name, depth in penetrations
                 if name != "workspace"]
        outside = [depth for name, depth in penetrations if name == "workspace"]
        text = f"{what} intersects " + ", ".join(parts) if parts else what
        if outside:
            ws = self.workspace
            text += (f"{' and' if parts else ''} has its contact point {outside[0] * 1e3:.3g} "
                     f"mm outside the workspace (the disk of radius {ws.radius:g} m about "
                     f"({ws.center[0]:g}, {ws.center[1]:g}) m)")
        return text

    # -- the fast test ------------------------------------------------------------------------
    def is_free(self, X_PO, margin: float = 0.0, p_xy=None) -> bool:
        """Whether every constraint's signed distance at ``X_PO`` is at least ``margin``
        metres (touching is free at ``margin = 0``); see :meth:`is_free_Rp`."""
        R, p = _pose_arrays(X_PO)
        return self.is_free_Rp(R, p, p_xy, margin)

    def is_free_Rp(self, R_PO, p_PO, p_xy=None, margin: float = 0.0) -> bool:
        """Whether the object at ``R_PO`` (3, 3), ``p_PO`` (3,) keeps ``margin`` metres from
        every obstacle and its contact point ``margin`` inside the workspace disk.

        The fast path for sampling planners: closed forms and the exact box test for spheres
        and ellipsoids (a few microseconds without boxes near, tens with); the signed-distance
        search only for boxes when ``margin != 0`` and the quick tests cannot decide.
        ``p_xy`` (2,) is the contact point on the floor if known (else computed).
        """
        if self.exact:
            return self._is_free_exact(R_PO, p_PO, p_xy, margin)
        R = np.asarray(R_PO, dtype=float)
        p = np.asarray(p_PO, dtype=float)
        W = R @ self._Vt  # hull vertices relative to p_PO, in P (3, nv)
        ext_hi, ext_lo = W.max(axis=1), -W.min(axis=1)
        hw = self._half_width - margin
        if p[1] + ext_hi[1] > hw or ext_lo[1] - p[1] > hw:
            return False
        if p[2] + ext_hi[2] > self._height - margin:
            return False
        if self.workspace is not None:
            if p_xy is None:
                p_xy = p[:2] + self._lowest_point_mesh(R, W)[:2]
            if self.workspace_distance(p_xy) < margin:
                return False
        if not self.boxes:
            return True
        lo, hi = p - ext_lo, p + ext_hi  # the object's bounding box in P
        gap = np.maximum(self._box_lo - hi, lo - self._box_hi).max(axis=1)
        near = np.flatnonzero(gap < margin)
        return near.size == 0 or self._boxes_free_mesh(R, p, W, near, margin)

    def _is_free_exact(self, R_PO, p_PO, p_xy, margin) -> bool:
        # Plain floats: a handful of numpy calls would cost more than the whole test.
        R = R_PO.tolist() if isinstance(R_PO, np.ndarray) else [list(r) for r in R_PO]
        px, py, pz = p_PO.tolist() if isinstance(p_PO, np.ndarray) else p_PO
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
        a, b, c = self._a2_floats
        # M = R A^2 R^T: the object's extents along the axes of P are sqrt(M_ii).
        ex = math.sqrt(r00 * r00 * a + r01 * r01 * b + r02 * r02 * c)
        ey = math.sqrt(r10 * r10 * a + r11 * r11 * b + r12 * r12 * c)
        ez = math.sqrt(r20 * r20 * a + r21 * r21 * b + r22 * r22 * c)
        if abs(py) + ey > self._half_width - margin:
            return False
        if pz + ez > self._height - margin:
            return False
        if self.workspace is not None:
            if p_xy is None:  # the lowest point p - M e_z / sqrt(M_zz)
                cx = px - (r00 * r20 * a + r01 * r21 * b + r02 * r22 * c) / ez
                cy = py - (r10 * r20 * a + r11 * r21 * b + r12 * r22 * c) / ez
            else:
                cx, cy = float(p_xy[0]), float(p_xy[1])
            wx, wy = self._workspace_floats
            if self.workspace.radius - math.hypot(cx - wx, cy - wy) < margin:
                return False
        near = [
            i for i, (lx, ly, lz, hx, hy, hz) in enumerate(self._box_floats)
            if px - ex < hx + margin and px + ex > lx - margin
            and py - ey < hy + margin and py + ey > ly - margin
            and pz - ez < hz + margin and pz + ez > lz - margin
        ]
        if not near:
            return True
        R = np.asarray(R_PO, dtype=float)
        p = np.asarray(p_PO, dtype=float)
        return self._boxes_free_exact(R, p, near, margin)

    def _boxes_free_exact(self, R, p, near, margin) -> bool:
        G = (R * self._inv_a2) @ R.T  # ellipsoid: (q - p)^T G (q - p) <= 1
        M = (R * self._a2) @ R.T
        for i in near:
            lo, hi = self._box_lo[i] - p, self._box_hi[i] - p
            if margin > 0.0:
                if min_quadratic_over_box(G, M, lo - margin, hi + margin) >= 1.0:
                    continue  # misses the box grown by margin along each axis: sd >= margin
            overlap = min_quadratic_over_box(G, M, lo, hi) < 1.0
            if overlap and margin >= 0.0:
                return False
            if not overlap and margin <= 0.0:
                continue
            if self._box_sd(i, R, p) < margin:
                return False
        return True

    def _boxes_free_mesh(self, R, p, W, near, margin) -> bool:
        N = self._hull_A @ R.T  # hull face normals in P (nf, 3)
        for i in near:
            box = self.boxes[i]
            # Separated by >= margin along a hull face normal n: the box's lowest point along
            # n is beyond the face plane (hull support along n is -b) by the margin.
            gap = N @ (box.center - p) - np.abs(N) @ (0.5 * box.size) + self._hull_b
            if gap.max() >= margin:
                continue
            lo, hi = self._box_lo[i] - p, self._box_hi[i] - p
            if margin >= 0.0:
                if np.any(np.all((W > lo[:, None]) & (W < hi[:, None]), axis=0)):
                    return False  # a hull vertex inside the box
                corners_O = np.where(_CORNERS, hi, lo) @ R  # box corners in O
                inside = np.all(corners_O @ self._hull_A.T + self._hull_b < 0.0, axis=1)
                if np.any(inside):
                    return False  # a box corner inside the hull
            if self._box_sd(i, R, p) < margin:
                return False
        return True

    def _box_sd(self, i, R, p) -> float:
        box = self.boxes[i]
        return box_signed_distance(self._support_P(R), box.center - p, box.size)[0]

    # -- corridor feasibility -----------------------------------------------------------------
    def fits_corridor_somehow(self) -> tuple[bool, str]:
        """Whether the object, resting on the floor, fits between the corridor's walls and
        under its ceiling in some orientation; with a message giving the numbers.

        For an ellipsoid with sorted semi-axes ``a1 <= a2 <= a3`` in a corridor of half-width
        ``W`` and height ``2 H``: the object's half-width and half-height are
        ``sqrt(u^T A^2 u)`` and ``sqrt(v^T A^2 v)`` for the orthonormal rows u, v of R_PO
        along y and z, and such a pair exists iff ``a1 <= min(W, H)`` and
        ``a1^2 + a2^2 <= W^2 + H^2`` (Cauchy interlacing and Schur-Horn on the plane of u, v;
        the plane of the two shortest axes is best).  Other surfaces: the best of 2048 sampled
        orientations refined by Nelder-Mead on the mesh hull, so "does not fit" is approximate.
        Boxes and the workspace are not considered.
        """
        if self.corridor is None:
            return True, "no corridor"
        w, h = self.corridor.width, self.corridor.height
        dims = f"the corridor is {w:.4g} m wide and {h:.4g} m high"
        if self.exact:
            a1, a2, _ = np.sqrt(np.sort(self._a2))
            W, H = 0.5 * w, 0.5 * h
            if a1 > min(W, H):
                which = "high" if H <= W else "wide"
                return False, (
                    f"the object fits the corridor in no orientation: its smallest semi-axis is "
                    f"{a1:.4g} m, so it is at least {2 * a1:.4g} m high and {2 * a1:.4g} m wide "
                    f"in every orientation, but {dims} (too little: {which})"
                )
            if a1**2 + a2**2 > W**2 + H**2:
                return False, (
                    "the object fits the corridor in no orientation: its two smallest "
                    f"semi-axes {a1:.4g} m and {a2:.4g} m need (width/2)^2 + (height/2)^2 >= "
                    f"{a1**2 + a2**2:.4g} m^2, but {dims} ({W**2 + H**2:.4g} m^2)"
                )
            return True, (
                f"the object fits the corridor: with its two smallest semi-axes {a1:.4g} m "
                f"and {a2:.4g} m across, it can be {2 * a1:.4g} m high and {2 * a2:.4g} m wide "
                f"(or the other way round); {dims}"
            )
        return self._fits_corridor_mesh(w, h, dims)

    def _fits_corridor_mesh(self, w, h, dims):
        from scipy.optimize import minimize
        from scipy.spatial.transform import Rotation

        V = self._Vt.T

        def sizes(Rs):  # (n, 3, 3) -> widths (n,), heights (n,)
            Y, Z = V @ Rs[:, 1].T, V @ Rs[:, 2].T
            return Y.max(0) - Y.min(0), Z.max(0) - Z.min(0)

        def badness(Rs):
            width, height = sizes(Rs)
            return np.maximum(width / w, height / h)  # <= 1: fits

        Rs = np.concatenate([np.eye(3)[None], Rotation.random(2048, random_state=0).as_matrix()])
        values = badness(Rs)
        best = Rotation.from_matrix(Rs[int(np.argmin(values))])
        res = minimize(
            lambda r: float(badness((Rotation.from_rotvec(r) * best).as_matrix()[None])[0]),
            np.zeros(3), method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-9},
        )
        R_best = (Rotation.from_rotvec(res.x) * best).as_matrix()
        (width,), (height,) = sizes(R_best[None])
        fits = bool(max(width / w, height / h) <= 1.0)
        verdict = "fits the corridor" if fits else "fits the corridor in no orientation found"
        return fits, (
            f"the object {verdict}: its best orientation (of 2049 sampled and refined, on its "
            f"mesh) is {width:.4g} m wide and {height:.4g} m high; {dims}"
        )
