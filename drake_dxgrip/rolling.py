"""Rolling of a smooth object on a plane without slip or spin (Montana's equations).

The plane is ``z = 0`` of frame P; the object (frame O) rests on it, touching it at its
support point in direction ``-z_P``.  The state is ``(chart, u, x, psi)``:

- ``u`` (2,): chart coordinates of the contact point on the object (radians);
- ``x`` (2,): the contact point on the plane, metres in P;
- ``psi``: the angle of the object's Gauss-frame ``e1`` in the plane,
  ``R_PO e1 = (cos psi, sin psi, 0)``; then ``R_PO e2 = (sin psi, -cos psi, 0)`` and
  ``R_PO n = -z_P`` (the outward normal at the contact points into the plane).

With the velocity of the contact point on the plane as input (``v = dx/dt``), no slip and no
spin give the triangular system (MATH.md section 1, in an orthonormal Gauss frame so that any
parametrisation, orthogonal or not, can be used)::

    dx/dt   = v
    du/dt   = (E^T J)^-1 A(psi) v        A(psi) = [[cos psi, sin psi], [sin psi, -cos psi]]
    dpsi/dt = -omega(u) . du/dt          omega_i = <d e1/du_i, e2>  (connection form)

``E = [e1 e2]``, ``J = [f_u f_v]``.  ``A(psi)`` is MATH.md's ``R_psi`` with ``psi -> -psi``: a
reflection, since the object's normal and the plane's normal are opposed.  With this sign,
rolling around a loop on the object that turns left about its outward normal changes ``psi``
by ``+ integral of K dA`` (Gauss--Bonnet); a geodesic is traced on the plane as a straight
segment of the same length.  Both are checked by the tests, as is agreement with an
independent rigid-body integration in SE(3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from drake_dxgrip.errors import GeometryError, RollingError
from drake_dxgrip.geometry import jets
from drake_dxgrip.geometry.integrate import integrate_in_charts
from drake_dxgrip.geometry.rotations import cross3, rot2, skew
from drake_dxgrip.geometry.surfaces import Surface, SurfaceCoordinates
from drake_dxgrip.geometry.vec import cross, dot

#: Default integration tolerances (relative; absolute in radians) of :func:`roll_on_plane`.
ROLL_RTOL = 1e-10
ROLL_ATOL = 1e-12


@dataclass(frozen=True)
class RollingState:
    """Contact coordinates of an object rolling on the plane (see the module docstring)."""

    chart: int
    u: np.ndarray
    x: np.ndarray
    psi: float

    def __post_init__(self):
        object.__setattr__(self, "u", np.asarray(self.u, dtype=float).reshape(2))
        object.__setattr__(self, "x", np.asarray(self.x, dtype=float).reshape(2))
        object.__setattr__(self, "psi", float(self.psi))

    @property
    def contact(self) -> SurfaceCoordinates:
        """The contact point on the object."""
        return SurfaceCoordinates(self.chart, self.u)


def _frame_plane_map(psi):
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


def pose_from_state(surface: Surface, state: RollingState) -> RigidTransform:
    """``X_PO``: the pose of the object frame O in the plane frame P for ``state``."""
    geo = surface.local_geometry(state.chart, state.u[0], state.u[1])
    R_PO = _frame_plane_map(state.psi) @ geo.gauss_frame.T
    p_PO = np.array([state.x[0], state.x[1], 0.0]) - R_PO @ geo.p
    return RigidTransform(RotationMatrix(R_PO), p_PO)


def poses_from_states(surface: Surface, chart, u, x, psi):
    """Vectorised :func:`pose_from_state`: ``R_PO`` (m, 3, 3) and ``p_PO`` (m, 3) for states
    given as arrays ``chart`` (m,), ``u`` (m, 2), ``x`` (m, 2), ``psi`` (m,)."""
    u, x, psi = np.asarray(u, float), np.asarray(x, float), np.asarray(psi, float)
    geo = surface.geometry_in_charts(chart, u[:, 0], u[:, 1])
    c, s = np.cos(psi), np.sin(psi)
    zero, one = np.zeros_like(psi), np.ones_like(psi)
    B = np.stack([np.stack([c, s, zero], -1), np.stack([s, -c, zero], -1),
                  np.stack([zero, zero, -one], -1)], -2)
    R_PO = B @ np.swapaxes(geo.gauss_frame, -1, -2)
    p_PO = np.column_stack([x, zero]) - np.einsum("mij,mj->mi", R_PO, geo.p)
    return R_PO, p_PO


def _as_transform(X_PO, what: str = "X_PO") -> RigidTransform:
    if isinstance(X_PO, RigidTransform):
        return X_PO
    X = np.asarray(X_PO, dtype=float)
    if X.shape != (4, 4):
        raise RollingError(f"{what} must be a RigidTransform or a 4x4 array, got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise RollingError(f"{what} has non-finite entries: {X.tolist()}")
    if np.abs(X[3] - [0, 0, 0, 1]).max() > 1e-12:
        raise RollingError(f"{what}'s last row must be [0, 0, 0, 1], got {X[3].tolist()}")
    R = X[:3, :3]
    err = np.abs(R.T @ R - np.eye(3)).max()
    if err > 1e-9 or np.linalg.det(R) < 0:
        raise RollingError(
            f"{what}'s rotation is not a proper rotation matrix (|R^T R - I| = {err:.2e}, "
            f"det = {np.linalg.det(R):.6f})"
        )
    return RigidTransform(RotationMatrix(R), X[:3, 3])


def state_from_pose(
    surface: Surface, X_PO, *, resting_tolerance: float = 1e-7, chart: int | None = None
) -> RollingState:
    """The rolling state of an object resting on the plane at pose ``X_PO``.

    Raises :class:`RollingError` if the object's lowest point is not on the plane to within
    ``resting_tolerance`` metres.  ``chart`` forces the chart of the contact coordinates.
    """
    X_PO = _as_transform(X_PO)
    R_PO = X_PO.rotation().matrix()
    p_PO = X_PO.translation()
    w_O = R_PO.T @ np.array([0.0, 0.0, -1.0])  # the plane's downward normal, in O
    p_OC = surface.support_point(w_O)
    height = p_PO[2] + (R_PO @ p_OC)[2]
    if not abs(height) <= resting_tolerance:
        where = "above" if height > 0 else "below"
        raise RollingError(
            f"the object is not resting on the plane: its lowest point is {abs(height) * 1e3:.6g}"
            f" mm {where} z = 0 (tolerance {resting_tolerance * 1e3:.3g} mm)"
        )
    coords = surface.locate(p_OC, chart)
    geo = surface.local_geometry(coords.chart, coords.u[0], coords.u[1])
    normal_gap = 1.0 - geo.normal @ w_O
    if normal_gap > 1e-8:
        raise RollingError(
            f"the surface normal at the lowest point is not vertical (1 - cos = {normal_gap:.2e});"
            " the surface is not smooth there"
        )
    e1_P = R_PO @ geo.gauss_frame[:, 0]
    x = (p_PO + R_PO @ geo.p)[:2]
    return RollingState(coords.chart, coords.u, x, np.arctan2(e1_P[1], e1_P[0]))


def contact_rates(surface: Surface, state: RollingState, v_P):
    """``(du/dt (2,), dpsi/dt)`` for plane contact velocity ``v_P`` (2,), m/s."""
    v_P = np.asarray(v_P, dtype=float).reshape(2)
    jet = surface.surface_jet(state.chart, float(state.u[0]), float(state.u[1]), math)
    du, dv, dpsi = _rates(jet, state.psi, float(v_P[0]), float(v_P[1]), math)
    return np.array([du, dv]), dpsi


def _rates(jet, psi, v0, v1, xp):
    """Right-hand side of the rolling equations from a surface jet (component triples):
    ``(du, dv, dpsi)`` for plane velocity ``(v0, v1)`` (floats or arrays)."""
    f_u, f_v, f_uu, f_uv = jet.f_u, jet.f_v, jet.f_uu, jet.f_uv
    # Gram-Schmidt of (f_u, f_v) is the Gauss frame (e1, e2 = n x e1): the parametrisation is
    # orientation-preserving (n = f_u x f_v / |f_u x f_v|).
    norm_fu = xp.sqrt(jets.dot(f_u, f_u))
    e1 = jets.scale(1.0 / norm_fu, f_u)
    b = jets.dot(e1, f_v)
    w = jets.axpy(-b, e1, f_v)
    d = xp.sqrt(jets.dot(w, w))  # = e2 . f_v
    e2 = jets.scale(1.0 / d, w)
    c, s = xp.cos(psi), xp.sin(psi)
    w1 = c * v0 + s * v1
    w2 = s * v0 - c * v1
    dv = w2 / d
    du = (w1 - b * dv) / norm_fu
    dpsi = -(jets.dot(f_uu, e2) * du + jets.dot(f_uv, e2) * dv) / norm_fu
    return du, dv, dpsi


def angular_velocity(surface: Surface, state: RollingState, v_P) -> np.ndarray:
    """``w_PO_P`` (3,): the object's angular velocity in P (rad/s) when the contact point moves
    on the plane with velocity ``v_P`` (2,) m/s.  It is horizontal (no spin)."""
    du, _ = contact_rates(surface, state, v_P)
    geo = surface.local_geometry(state.chart, state.u[0], state.u[1])
    n_dot_O = geo.jacobian @ (geo.shape_operator @ du)
    R_PO = _frame_plane_map(state.psi) @ geo.gauss_frame.T
    return cross(np.array([0.0, 0.0, 1.0]), R_PO @ n_dot_O)


def spatial_velocity(surface: Surface, state: RollingState, v_P):
    """``(w_PO_P, v_PO_P)``: angular velocity and the velocity of O's origin, in P, for plane
    contact velocity ``v_P`` (2,) m/s.  The material point at the contact is at rest."""
    w = angular_velocity(surface, state, v_P)
    X_PO = pose_from_state(surface, state)
    p_CO = X_PO.translation() - np.array([state.x[0], state.x[1], 0.0])
    return w, cross(w, p_CO)


def change_chart(surface: Surface, state: RollingState, chart: int) -> RollingState:
    """The same physical state expressed with the contact in another chart."""
    if chart == state.chart:
        return state
    y = _convert(surface)(
        np.concatenate([state.u, [state.psi]])[None], None, state.chart, chart
    )[0]
    return RollingState(chart, y[:2], state.x, y[2])


def _convert(surface):
    def convert(y, lanes, from_chart, to_chart):
        geo = surface.local_geometry(from_chart, y[:, 0], y[:, 1])
        u, v = surface.charts[to_chart].coordinates(geo.p)
        geo_new = surface.local_geometry(to_chart, u, v)
        R_old, R_new = geo.gauss_frame, geo_new.gauss_frame
        e1n = R_new[..., 0]
        beta = np.arctan2(dot(e1n, R_old[..., 1]), dot(e1n, R_old[..., 0]))
        return np.column_stack([u, v, y[:, 2] - beta])

    return convert


@dataclass
class RollResult:
    """The outcome of :func:`roll_on_plane`.

    Attributes
    ----------
    surface : Surface
    plane_path : (n, 2) float
        The polyline of contact points on the plane (P, metres).
    X_PO : RigidTransform
        Final pose of the object in P.
    states : list of RollingState
        State at each vertex of ``plane_path`` (``states[0]`` the start).
    s : (m,) float
        Arclength along the plane path of every history sample, metres.
    chart : (m,) int
    u : (m, 2) float
        Contact coordinates on the object of every history sample.
    x : (m, 2) float
        Contact point on the plane of every history sample.
    psi : (m,) float
        ``psi`` of every history sample (in the sample's chart).
    """

    surface: Surface
    plane_path: np.ndarray
    X_PO: RigidTransform
    states: list
    s: np.ndarray
    chart: np.ndarray
    u: np.ndarray
    x: np.ndarray
    psi: np.ndarray
    chart_switches: int = field(default=0)

    @property
    def final_state(self) -> RollingState:
        return self.states[-1]

    @property
    def X_PO_initial(self) -> RigidTransform:
        return pose_from_state(self.surface, self.states[0])

    @property
    def contact_points_O(self) -> np.ndarray:
        """(m, 3) contact points on the object, in O (metres): the path traced on the object."""
        return self.surface.geometry_in_charts(self.chart, self.u[:, 0], self.u[:, 1]).p

    def history_state(self, i: int) -> RollingState:
        return RollingState(int(self.chart[i]), self.u[i], self.x[i], self.psi[i])

    def poses(self):
        """``X_PO`` at every history sample (a list of RigidTransform)."""
        R, p = poses_from_states(self.surface, self.chart, self.u, self.x, self.psi)
        return [RigidTransform(RotationMatrix(R_i), p_i) for R_i, p_i in zip(R, p)]


def _check_path(plane_path) -> np.ndarray:
    try:
        path = np.array(plane_path, dtype=float)
    except (TypeError, ValueError) as exc:
        raise RollingError(f"plane_path must be an (n, 2) array of numbers: {exc}") from None
    if path.ndim != 2 or path.shape[1] != 2 or path.shape[0] < 1:
        raise RollingError(f"plane_path must have shape (n, 2) with n >= 1, got {path.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(path), axis=1))
    if bad.size:
        raise RollingError(f"plane_path has non-finite entries in rows {bad[:10].tolist()}")
    return path


def roll_from_state(
    surface: Surface,
    state: RollingState,
    plane_path,
    *,
    rtol: float = ROLL_RTOL,
    atol: float = ROLL_ATOL,
    start_tolerance: float = 1e-7,
    resting_tolerance: float = 1e-7,
    check_resting: bool = True,
) -> RollResult:
    """Roll from ``state`` along the polyline ``plane_path`` (n, 2) of plane contact points.

    ``plane_path[0]`` must be the state's contact point to within ``start_tolerance`` metres.
    Each segment is rolled at unit speed along its direction; the integrator's accepted
    steps make the history.  For a surface that is not convex, every history sample is
    checked (``check_resting``) that no other part of the surface is below the plane by more
    than ``resting_tolerance`` metres; a :class:`RollingError` says where it happens.
    """
    path = _check_path(plane_path)
    gap = np.linalg.norm(path[0] - state.x)
    if not gap <= start_tolerance:
        raise RollingError(
            f"plane_path does not start at the contact: its first point {path[0].tolist()} is "
            f"{gap * 1e3:.6g} mm from the contact point {state.x.tolist()} m "
            f"(tolerance {start_tolerance * 1e3:.3g} mm)"
        )
    states = [RollingState(state.chart, state.u, path[0], state.psi)]
    hist_s, hist_c, hist_u, hist_x, hist_p = [0.0], [state.chart], [state.u], [path[0]], [state.psi]
    s_total = 0.0
    chart = state.chart
    y = np.concatenate([state.u, [state.psi]])
    switches = 0
    h_next = None
    convert = _convert(surface)
    for i in range(1, len(path)):
        seg = path[i] - path[i - 1]
        length = float(np.linalg.norm(seg))
        if length == 0.0:
            states.append(RollingState(chart, y[:2], path[i], y[2]))
            continue
        direction = (seg / length)[None]

        def rhs(c, lanes, yy, direction=(float(direction[0, 0]), float(direction[0, 1]))):
            def lane(cols, xp):
                u, v, psi = cols
                jet = surface.surface_jet(c, u, v, xp)
                return _rates(jet, psi, direction[0], direction[1], xp)

            return jets.evaluate_lanes(lane, yy)

        try:
            out = integrate_in_charts(
                surface, rhs, convert, [chart], y[None], length, rtol=rtol, atol=atol,
                record=True, h0=h_next,
            )
        except GeometryError as exc:
            raise RollingError(f"rolling along segment {i} failed: {exc}") from exc
        # Segments meet at corners where the input jumps: start the next one with the last
        # step that was accepted, not the step the controller proposes after a clipped one.
        p, h_next = out.paths[0], float(max(np.max(np.diff(out.paths[0].s)), out.h[0]))
        switches += int(np.count_nonzero(np.diff(p.chart)))
        chart, y = int(p.chart[-1]), p.y[-1].copy()
        hist_s.extend(s_total + p.s[1:])
        hist_c.extend(p.chart[1:])
        hist_u.extend(p.y[1:, :2])
        hist_x.extend(path[i - 1] + p.s[1:, None] * direction)
        hist_p.extend(p.y[1:, 2])
        s_total += length
        states.append(RollingState(chart, y[:2], path[i], y[2]))
    result = RollResult(
        surface=surface,
        plane_path=path,
        X_PO=pose_from_state(surface, states[-1]),
        states=states,
        s=np.array(hist_s),
        chart=np.array(hist_c, dtype=int),
        u=np.array(hist_u).reshape(-1, 2),
        x=np.array(hist_x).reshape(-1, 2),
        psi=np.array(hist_p),
        chart_switches=switches,
    )
    if check_resting and not surface.is_convex:
        _check_resting_along(result, resting_tolerance)
    return result


def _check_resting_along(result: RollResult, tolerance: float) -> None:
    """Raise if, at any history sample, a point of a non-convex surface dips below the plane:
    the object would then be touching the plane somewhere else, which rolling on one
    contact does not model."""
    surface = result.surface
    vertices_O = surface.to_trimesh(subdivisions=4).vertices
    R_PO, p_PO = poses_from_states(surface, result.chart, result.u, result.x, result.psi)
    z = np.einsum("mj,vj->mv", R_PO[:, 2, :], vertices_O) + p_PO[:, 2:3]
    lowest = z.min(axis=1)
    bad = np.flatnonzero(lowest < -tolerance)
    if bad.size:
        i = int(bad[0])
        raise RollingError(
            f"the object has stopped resting on its contact point by s = {result.s[i]:.6g} m along "
            f"the plane path: another part of the (non-convex) surface is "
            f"{-lowest[i] * 1e3:.3g} mm below the plane there (deepest "
            f"{-lowest.min() * 1e3:.3g} mm at s = {result.s[int(np.argmin(lowest))]:.6g} m); "
            f"rolling on a single contact does not model that motion"
        )


def roll_on_plane(
    surface: Surface,
    X_PO,
    plane_path,
    *,
    rtol: float = ROLL_RTOL,
    atol: float = ROLL_ATOL,
    resting_tolerance: float = 1e-7,
    start_tolerance: float = 1e-7,
    check_resting: bool = True,
) -> RollResult:
    """Roll ``surface`` on the plane z = 0 of P along the polyline of contact points.

    Parameters
    ----------
    surface : Surface
        The object's surface, in its frame O.
    X_PO : RigidTransform or (4, 4) float
        Initial pose of O in P; the object must rest on the plane (its lowest point at z = 0
        to within ``resting_tolerance`` metres).
    plane_path : (n, 2) float
        Contact points on the plane, metres in P, starting at the current contact (to within
        ``start_tolerance`` metres).  The contact moves along each segment in turn, without
        slip and without spin about the contact normal.
    check_resting : bool
        For a non-convex surface, check along the path that the object still rests on its
        contact (see :func:`roll_from_state`).

    Returns
    -------
    RollResult
        ``result.X_PO`` is the final pose (a RigidTransform); ``result.states`` the state at
        each vertex and ``result.s, .chart, .u, .x, .psi`` the integrator's history.

    Raises
    ------
    RollingError
        On a malformed pose or path, a pose not resting on the plane, or a path that does not
        start at the contact.
    """
    _check_path(plane_path)
    state = state_from_pose(surface, X_PO, resting_tolerance=resting_tolerance)
    return roll_from_state(
        surface, state, plane_path, rtol=rtol, atol=atol, start_tolerance=start_tolerance,
        resting_tolerance=resting_tolerance, check_resting=check_resting,
    )


@dataclass
class PolygonPlanePath:
    """The plane polyline that rolls the contact around a geodesic polygon on the object.

    Attributes
    ----------
    plane_path : (k + 1, 2) float
        Contact points on the plane, metres in P, from the contact at the first vertex.
    sides : list of Geodesic
        The polygon's sides on the object.
    turning_angles : (k,) float
        Signed turning angle at the end of each side, radians about the object's outward
        normal (positive = left).  For a simple loop turning left,
        ``integral of K dA = 2 pi - sum(turning_angles)`` (Gauss--Bonnet).
    """

    plane_path: np.ndarray
    sides: list
    turning_angles: np.ndarray


def geodesic_polygon_plane_path(surface: Surface, X_PO, vertices_O) -> PolygonPlanePath:
    """Plane path that rolls the object, resting at ``X_PO`` on its first vertex, around the
    closed geodesic polygon through ``vertices_O`` (k, 3) (points of the surface, in O).

    Each side (from :func:`~drake_dxgrip.geometry.geodesic_between`) is traced on the plane as
    a straight segment of the same length; at a vertex the object turns by ``theta`` about its
    outward normal, which points into the plane, so the plane path turns by ``-theta`` about
    ``+z_P``.
    """
    from drake_dxgrip.geometry.geodesics import geodesic_between

    X_PO = _as_transform(X_PO)
    vertices_O = np.asarray(vertices_O, dtype=float)
    if vertices_O.ndim != 2 or vertices_O.shape[1] != 3 or len(vertices_O) < 3:
        raise RollingError(f"a polygon needs (k, 3) vertices with k >= 3, got {vertices_O.shape}")
    state = state_from_pose(surface, X_PO)
    p_OC = surface.point(state.chart, *state.u)
    gap = np.linalg.norm(vertices_O[0] - p_OC)
    if gap > 1e-7:
        raise RollingError(
            f"the polygon's first vertex is {gap * 1e3:.6g} mm from the contact point"
        )
    k = len(vertices_O)
    sides = [geodesic_between(surface, vertices_O[i], vertices_O[(i + 1) % k]) for i in range(k)]
    R_PO = X_PO.rotation().matrix()
    heading = (R_PO @ sides[0].tangents_O[0])[:2]
    heading /= np.linalg.norm(heading)
    path = [state.x.copy()]
    turning = []
    for i, side in enumerate(sides):
        path.append(path[-1] + side.length * heading)
        t_in, t_out = side.tangents_O[-1], sides[(i + 1) % k].tangents_O[0]
        n = surface.geometry_at(side.points_O[-1]).normal
        theta = float(np.arctan2(n @ cross(t_in, t_out), t_in @ t_out))
        turning.append(theta)
        heading = rot2(-theta) @ heading
    return PolygonPlanePath(np.array(path), sides, np.array(turning))


def resting_pose(surface: Surface, contact_xy, R_PO) -> RigidTransform:
    """``X_PO`` with orientation ``R_PO`` (RotationMatrix or (3, 3)) and the object's lowest
    point (its support point along ``-z_P``) at ``contact_xy`` (2,) on the plane, metres."""
    R = R_PO.matrix() if isinstance(R_PO, RotationMatrix) else np.asarray(R_PO, dtype=float)
    p_OC = surface.support_point(R.T @ np.array([0.0, 0.0, -1.0]))
    p_PO = np.array([contact_xy[0], contact_xy[1], 0.0]) - R @ p_OC
    return RigidTransform(RotationMatrix(R), p_PO)


#: :func:`solve_angular_velocity` solves its normal equations directly when the contacts'
#: direction and the normal are at least this far from perpendicular (|cos| >= 0.1: the normal
#: matrix's determinant is cos^2), by SVD least squares otherwise.
COS_WELL_POSED = 0.1


def solve_angular_velocity(p_WC1, p_WC2, v_WC1, v_WC2, n_W, w_spin) -> np.ndarray:
    """The object's angular velocity from two no-slip contacts and the no-spin condition.

    Solves, in least squares, ``w x (c2 - c1) = v2 - v1`` (rank 2) stacked with
    ``|c2 - c1| (w . n) = |c2 - c1| w_spin`` (the row scaled to the same units, m/s), so that
    near-degenerate geometries (``n`` perpendicular to ``c2 - c1``) still give a finite,
    minimum-norm answer.

    Parameters
    ----------
    p_WC1, p_WC2 : (3,) float
        Contact points in the world, metres.
    v_WC1, v_WC2 : (3,) float
        The object's material velocities there (the pads' surface velocities), m/s.
    n_W : (3,) float
        The soft-finger pad's unit normal.
    w_spin : float
        The soft-finger pad's angular velocity about ``n_W``, rad/s.

    Returns
    -------
    w_W : (3,) float, rad/s
    """
    d = np.asarray(p_WC2, float) - np.asarray(p_WC1, float)
    n = np.asarray(n_W, float)
    dv = np.asarray(v_WC2, float) - np.asarray(v_WC1, float)
    scale = max(float(np.linalg.norm(d)), 1e-9)
    e = d / scale
    if abs(float(e @ n)) >= COS_WELL_POSED:
        # The normal equations, A^T A = scale^2 (I - e e^T + n n^T) (determinant scale^6
        # (e . n)^2), A^T b = d x dv + scale^2 w_spin n: the least-squares solution itself, at
        # a tenth of lstsq's cost, where they are well conditioned.
        M = np.eye(3) - np.outer(e, e) + np.outer(n, n)
        return np.linalg.solve(M, cross3(d, dv) / scale**2 + w_spin * n)
    A = np.vstack([-skew(d), scale * n[None, :]])
    b = np.concatenate([dv, [scale * w_spin]])
    w, *_ = np.linalg.lstsq(A, b, rcond=1e-8)
    return w

