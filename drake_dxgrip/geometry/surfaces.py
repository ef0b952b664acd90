"""Smooth star-shaped surfaces with analytic differential geometry.

Every surface here is star-shaped about the origin of its object frame O and written as a
radial function of the direction, ``p_O = rho(d) d`` with ``d`` a unit vector.  ``rho`` comes
with its gradient and Hessian in closed form (extended smoothly off the unit sphere); composing
it with a :class:`~drake_dxgrip.geometry.charts.SphericalChart` gives a parametrisation
``f(u, v)`` whose first and second derivatives are exact, and from them everything else:
normal, fundamental forms, shape operator, curvatures, Gauss frame, Christoffel symbols and
the connection form that the rolling equations need.  No finite differences anywhere.

Conventions (checked by the tests against closed forms and Gauss--Bonnet):

- ``n`` is the outward unit normal, ``n = f_u x f_v / |f_u x f_v|``;
- the second fundamental form is ``II_ij = -<f_ij, n>`` so that convex surfaces have positive
  curvatures (a sphere of radius r: ``II = I / r``, ``H = 1/r``, ``K = 1/r^2``);
- the shape operator is ``S = I^-1 II`` and ``dn = J S`` with ``J = [f_u f_v]``;
- the Gauss frame is ``e1 = f_u/|f_u|``, ``e2 = n x e1``, ``n``;
- the connection form is ``omega_i = <d e1/du_i, e2>`` (a (2,) row per point).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize

from drake_dxgrip.errors import GeometryError
from drake_dxgrip.geometry import jets
from drake_dxgrip.geometry.charts import DEFAULT_CHARTS, SphericalChart, best_chart
from drake_dxgrip.geometry.harmonics import RadialHarmonicFunction
from drake_dxgrip.geometry.vec import cross, dot, normalized


@dataclass(frozen=True)
class SurfaceCoordinates:
    """A point of a surface given by a chart index and its coordinates ``u = (azimuth, elev.)``."""

    chart: int
    u: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "u", np.asarray(self.u, dtype=float).reshape(2))


class SurfaceJet(NamedTuple):
    """``f`` and its first and second derivatives at chart points, as component triples
    (floats for one point with ``xp = math``, arrays with ``xp = numpy``), in O."""

    p: tuple
    f_u: tuple
    f_v: tuple
    f_uu: tuple
    f_uv: tuple
    f_vv: tuple


@dataclass(frozen=True)
class LocalGeometry:
    """Differential geometry of a surface at points ``(u, v)`` of one chart.

    Shapes: ``...`` is the broadcast shape of the inputs; vectors are in the object frame O.

    Attributes
    ----------
    p : (..., 3) point f(u, v), metres.
    f_u, f_v : (..., 3) first derivatives, metres per radian.
    f_uu, f_uv, f_vv : (..., 3) second derivatives.
    normal : (..., 3) outward unit normal.
    """

    p: np.ndarray
    f_u: np.ndarray
    f_v: np.ndarray
    f_uu: np.ndarray
    f_uv: np.ndarray
    f_vv: np.ndarray
    normal: np.ndarray

    @property
    def first_form(self) -> np.ndarray:
        """Metric ``I_ij = <f_i, f_j>`` (..., 2, 2)."""
        E, F, G = dot(self.f_u, self.f_u), dot(self.f_u, self.f_v), dot(self.f_v, self.f_v)
        return np.stack([np.stack([E, F], -1), np.stack([F, G], -1)], -2)

    @property
    def second_form(self) -> np.ndarray:
        """``II_ij = -<f_ij, n>`` (..., 2, 2)."""
        L, M, N = (-dot(a, self.normal) for a in (self.f_uu, self.f_uv, self.f_vv))
        return np.stack([np.stack([L, M], -1), np.stack([M, N], -1)], -2)

    @property
    def jacobian(self) -> np.ndarray:
        """``J = [f_u f_v]``, (..., 3, 2)."""
        return np.stack([self.f_u, self.f_v], axis=-1)

    @property
    def area_element(self) -> np.ndarray:
        """``sqrt(det I)``, (...,): area per unit du dv (square metres per square radian)."""
        return np.sqrt(np.linalg.det(self.first_form))

    @property
    def shape_operator(self) -> np.ndarray:
        """``S = I^-1 II`` (..., 2, 2), in coordinate basis; eigenvalues are the principal
        curvatures (1/m)."""
        return np.linalg.solve(self.first_form, self.second_form)

    @property
    def gaussian_curvature(self) -> np.ndarray:
        """K (...,), 1/m^2: ``(LN - M^2) / (EG - F^2)``."""
        E, F, G = dot(self.f_u, self.f_u), dot(self.f_u, self.f_v), dot(self.f_v, self.f_v)
        L, M, N = (dot(a, self.normal) for a in (self.f_uu, self.f_uv, self.f_vv))
        return (L * N - M * M) / (E * G - F * F)

    @property
    def mean_curvature(self) -> np.ndarray:
        """H = tr(S)/2 (...,), 1/m; positive for convex surfaces."""
        return 0.5 * np.trace(self.shape_operator, axis1=-2, axis2=-1)

    @property
    def principal_curvatures(self) -> np.ndarray:
        """(..., 2) principal curvatures, ascending (1/m)."""
        H = self.mean_curvature
        disc = np.sqrt(np.maximum(H * H - self.gaussian_curvature, 0.0))
        return np.stack([H - disc, H + disc], axis=-1)

    @property
    def gauss_frame(self) -> np.ndarray:
        """``R_OG = [e1 e2 n]`` (..., 3, 3): the orthonormal Gauss frame as columns."""
        e1 = self.f_u / np.linalg.norm(self.f_u, axis=-1, keepdims=True)
        e2 = cross(self.normal, e1)
        return np.stack([e1, e2, self.normal], axis=-1)

    @property
    def christoffel(self) -> np.ndarray:
        """Christoffel symbols of the second kind ``Gamma[..., k, i, j]`` (1/rad)."""
        f2 = np.stack(
            [np.stack([self.f_uu, self.f_uv], -2), np.stack([self.f_uv, self.f_vv], -2)], -3
        )  # (..., i, j, 3)
        lowered = np.einsum("...ijc,...lc->...lij", f2, self.jacobian.swapaxes(-1, -2))
        return np.einsum("...kl,...lij->...kij", np.linalg.inv(self.first_form), lowered)

    @property
    def connection_form(self) -> np.ndarray:
        """``omega_i = <d e1/du_i, e2>`` (..., 2): the rotation rate of the Gauss frame
        (the paper's torsion form in an orthonormal frame), radians per radian."""
        R = self.gauss_frame
        e2 = R[..., 1]
        norm_fu = np.linalg.norm(self.f_u, axis=-1)
        return np.stack(
            [dot(self.f_uu, e2) / norm_fu, dot(self.f_uv, e2) / norm_fu], -1
        )


def _check_positive_finite(name: str, value) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0.0:
        raise GeometryError(f"{name} must be a positive finite length in metres, got {value!r}")
    return value


def _compose_jet(D, radial) -> SurfaceJet:
    """``f = rho d`` and its derivatives from the direction jet ``D = (d, d_u, d_v, d_uu,
    d_uv)`` (``d_vv = -d``) and the radial jet ``(rho, rho_u, rho_v, rho_uu, rho_uv,
    rho_vv)``, as component triples."""
    d, d_u, d_v, d_uu, d_uv = D
    rho, r_u, r_v, r_uu, r_uv, r_vv = radial
    return SurfaceJet(
        jets.scale(rho, d),
        jets.axpy(r_u, d, jets.scale(rho, d_u)),
        jets.axpy(r_v, d, jets.scale(rho, d_v)),
        jets.axpy(r_uu, d, jets.axpy(2.0 * r_u, d_u, jets.scale(rho, d_uu))),
        jets.axpy(r_uv, d, jets.axpy(r_u, d_v, jets.axpy(r_v, d_u, jets.scale(rho, d_uv)))),
        jets.axpy(r_vv - rho, d, jets.scale(2.0 * r_v, d_v)),
    )


def _radial_jet(radial, d, d_u, d_v, d_uu, d_uv, *, scalar: bool):
    """rho and its chart derivatives from the radial function's value, gradient and Hessian
    ``radial`` at the direction ``d`` and the direction's chart derivatives (Surface.radial_jet
    and its one-point fast paths: one arithmetic, so the same numbers to the last bit)."""
    rho, g, H = radial
    Hd_u = np.einsum("...ij,...j->...i", H, d_u)
    Hd_v = np.einsum("...ij,...j->...i", H, d_v)
    out = (
        rho,
        dot(g, d_u),
        dot(g, d_v),
        dot(Hd_u, d_u) + dot(g, d_uu),
        dot(Hd_u, d_v) + dot(g, d_uv),
        dot(Hd_v, d_v) - dot(g, d),
    )
    return tuple(float(x[0]) for x in out) if scalar else out


class Surface:
    """A smooth closed surface, star-shaped about the origin of its object frame O.

    Subclasses provide :meth:`radial`, the radius along a direction with its gradient and
    Hessian.  Everything else is built on it.

    Parameters
    ----------
    charts : sequence of SphericalChart, optional
        Charts used to cover the surface; at least two with non-parallel polar axes.
        Default :data:`~drake_dxgrip.geometry.charts.DEFAULT_CHARTS`.
    """

    def __init__(self, charts=None):
        charts = tuple(DEFAULT_CHARTS if charts is None else charts)
        if len(charts) < 2:
            raise GeometryError(f"a closed surface needs at least two charts, got {len(charts)}")
        axes = np.array([c.polar_axis_O for c in charts])
        if np.linalg.matrix_rank(axes, tol=1e-6) < 2:
            raise GeometryError(
                "the charts' polar axes are all parallel: they leave poles uncovered"
            )
        self.charts: tuple[SphericalChart, ...] = charts

    # -- to be provided by subclasses -------------------------------------------------------
    def radial(self, d, derivatives: int = 2):
        """Radius ``rho(d)`` (...,) in metres along unit directions ``d`` (..., 3), with the
        gradient (..., 3) and Hessian (..., 3, 3) of a smooth extension if asked."""
        raise NotImplementedError

    def radial_jet(self, D, xp=np):
        """``(rho, rho_u, rho_v, rho_uu, rho_uv, rho_vv)`` along a chart, from the direction jet
        ``D = (d, d_u, d_v, d_uu, d_uv)`` (component triples; ``d_vv = -d``).

        Generic: from the gradient and Hessian of :meth:`radial`.  Surfaces with closed forms
        override it with component arithmetic.
        """
        scalar = xp is math
        arrays = [jets.stack(c) for c in D]
        if scalar:
            arrays = [a[None] for a in arrays]
        d = arrays[0]
        return _radial_jet(self.radial(d, derivatives=2), *arrays, scalar=scalar)

    def surface_jet(self, chart: int, u, v, xp=np) -> SurfaceJet:
        """``f`` and its first and second derivatives at ``(u, v)`` of chart ``chart`` as
        component triples: floats with ``xp = math``, arrays with ``xp = numpy``."""
        D = self.charts[chart].direction_jet(u, v, xp)
        return _compose_jet(D, self.radial_jet(D, xp))

    def surface_jet_in_charts(self, charts, u, v) -> SurfaceJet:
        """:meth:`surface_jet` of points each in its own chart (``charts`` (n,) int, ``u, v``
        (n,) arrays) in one evaluation: the direction jet is taken in chart coordinates and
        rotated into O lane by lane, so mixed charts cost no more than one."""
        if not hasattr(self, "_R_OC_all"):
            self._R_OC_all = np.array([c.R_OC for c in self.charts])
        R = self._R_OC_all[np.asarray(charts, dtype=int)]  # (n, 3, 3)
        cu, su, cv, sv = np.cos(u), np.sin(u), np.cos(v), np.sin(v)
        cvcu, cvsu = cv * cu, cv * su
        zero = np.zeros_like(cu)
        in_C = ((cvcu, cvsu, sv), (-cvsu, cvcu, zero), (-sv * cu, -sv * su, cv),
                (-cvcu, -cvsu, zero), (sv * su, -sv * cu, zero))
        D = tuple(tuple(R[:, i, 0] * c[0] + R[:, i, 1] * c[1] + R[:, i, 2] * c[2]
                        for i in range(3)) for c in in_C)
        return _compose_jet(D, self.radial_jet(D, np))

    @property
    def bounding_radius(self) -> float:
        """An upper bound of ``|p_O|`` over the surface, metres."""
        raise NotImplementedError

    @property
    def inner_radius(self) -> float:
        """A lower bound of ``|p_O|`` over the surface, metres (sets integration step limits)."""
        raise NotImplementedError

    #: Whether the surface is convex (then its lowest point on a plane is its only contact).
    is_convex: bool = False

    # -- parametrisation -----------------------------------------------------------------------
    def radius(self, azimuth, elevation):
        """``rho(u, v)`` (metres) in the paper's spherical coordinates (eq. 3: azimuth about O's z
        from O's x, elevation from O's xy-plane), whatever charts the surface uses; arrays
        broadcast."""
        return self.radial(DEFAULT_CHARTS[0].direction(azimuth, elevation), derivatives=0)

    def point(self, chart: int, u, v) -> np.ndarray:
        """Surface point ``f(u, v)`` (..., 3) in O of chart ``chart``."""
        d = self.charts[chart].direction(u, v)
        return self.radial(d, derivatives=0)[..., None] * d

    def point_in_direction(self, d_O) -> np.ndarray:
        """The surface point on the ray from O along ``d_O`` (..., 3)."""
        d = np.asarray(d_O, dtype=float)
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        return self.radial(d, derivatives=0)[..., None] * d

    def local_geometry(self, chart: int, u, v) -> LocalGeometry:
        """Exact differential geometry at ``(u, v)`` of chart ``chart`` (arrays broadcast)."""
        shape = np.broadcast_shapes(np.shape(u), np.shape(v))
        jet = self.surface_jet(chart, np.asarray(u, float), np.asarray(v, float), np)
        p, f_u, f_v, f_uu, f_uv, f_vv = (jets.stack(c, shape) for c in jet)
        n_raw = cross(f_u, f_v)
        normal = normalized(n_raw)
        return LocalGeometry(p, f_u, f_v, f_uu, f_uv, f_vv, normal)

    def geometry_at(self, p_O) -> LocalGeometry:
        """Local geometry at the surface points along directions ``p_O`` (..., 3), each in the
        chart where it is farthest from a pole (so the result is defined everywhere)."""
        p_O = np.asarray(p_O, dtype=float)
        flat = p_O.reshape(-1, 3)
        axes = np.array([c.polar_axis_O for c in self.charts])
        charts = np.argmin(np.abs(flat @ axes.T), axis=1)
        u, v = np.empty(len(flat)), np.empty(len(flat))
        for c in np.unique(charts):
            sel = charts == c
            u[sel], v[sel] = self.charts[c].coordinates(flat[sel])
        return self.geometry_in_charts(charts, u, v, shape=p_O.shape[:-1])

    def geometry_in_charts(self, charts, u, v, shape=None) -> LocalGeometry:
        """Local geometry at points given each in its own chart: ``charts`` (n,) int, ``u, v``
        (n,).  Fields have shape ``shape + (3,)`` (default ``(n, 3)``)."""
        charts = np.asarray(charts, dtype=int).ravel()
        u, v = np.asarray(u, float).ravel(), np.asarray(v, float).ravel()
        fields = {k: np.empty((len(u), 3)) for k in LocalGeometry.__dataclass_fields__}
        for c in np.unique(charts):
            sel = charts == c
            geo = self.local_geometry(int(c), u[sel], v[sel])
            for k in fields:
                fields[k][sel] = getattr(geo, k)
        shape = (len(u),) if shape is None else tuple(shape)
        return LocalGeometry(**{k: a.reshape(shape + (3,)) for k, a in fields.items()})

    # -- locating points ---------------------------------------------------------------------
    def locate(self, p_O, chart: int | None = None) -> SurfaceCoordinates:
        """Chart coordinates of the surface point on the ray through ``p_O`` (3,).

        The chart is the one in which the point is farthest from a pole unless given.
        """
        p_O = np.asarray(p_O, dtype=float).reshape(3)
        if not np.all(np.isfinite(p_O)) or np.linalg.norm(p_O) < 1e-12:
            raise GeometryError(f"cannot locate a surface point from {p_O!r}")
        k = best_chart(self.charts, p_O) if chart is None else int(chart)
        u, v = self.charts[k].coordinates(p_O)
        return SurfaceCoordinates(k, np.array([u, v]))

    def to_chart(self, coords: SurfaceCoordinates, chart: int) -> SurfaceCoordinates:
        """The same surface point in another chart."""
        if coords.chart == chart:
            return coords
        d = self.charts[coords.chart].direction(*coords.u)
        return self.locate(d, chart)

    # -- support -----------------------------------------------------------------------------
    def support_point(self, w_O) -> np.ndarray:
        """The surface point farthest along ``w_O`` (3,), (3,) in O (metres).

        Generic: the best vertex of a fine mesh refined by Newton's method on
        ``max f(u) . w`` with the exact gradient and Hessian.  Convex subclasses override it
        with closed forms.
        """
        w = self._unit_direction(w_O, "support direction")
        verts = self._support_mesh_vertices()
        start = self.locate(verts[np.argmax(verts @ w)])
        k = start.chart
        last = {}  # trust-exact asks for the value, gradient and Hessian at one x in 3 calls

        def cost(x):
            key = x.tobytes()
            if key not in last:
                geo = self.local_geometry(k, x[0], x[1])
                last.clear()
                last[key] = (
                    -geo.p @ w,
                    -np.array([geo.f_u @ w, geo.f_v @ w]),
                    -np.array([[geo.f_uu @ w, geo.f_uv @ w], [geo.f_uv @ w, geo.f_vv @ w]]),
                )
            return last[key]

        res = minimize(  # copies: scipy gets fresh arrays at every call
            lambda x: cost(x)[0], start.u, jac=lambda x: cost(x)[1].copy(),
            hess=lambda x: cost(x)[2].copy(), method="trust-exact", options={"gtol": 1e-13},
        )
        return self.point(k, res.x[0], res.x[1])

    def support_function(self, w_O) -> float:
        """``h(w) = max_p p . w`` over the surface (metres times ``|w|``)."""
        w = np.asarray(w_O, dtype=float)
        return float(self.support_point(w) @ w)

    def _support_mesh_vertices(self) -> np.ndarray:
        if getattr(self, "_support_vertices", None) is None:
            self._support_vertices = self.to_trimesh(subdivisions=5).vertices.copy()
        return self._support_vertices

    @staticmethod
    def _unit_direction(w, what: str) -> np.ndarray:
        w = np.asarray(w, dtype=float)
        if w.shape != (3,) or not np.all(np.isfinite(w)) or np.linalg.norm(w) < 1e-300:
            raise GeometryError(f"{what} must be a finite non-zero 3-vector, got {w!r}")
        return w / np.linalg.norm(w)

    # -- export ------------------------------------------------------------------------------
    def to_trimesh(self, subdivisions: int = 4):
        """A watertight, outward-oriented :class:`trimesh.Trimesh` of the surface (metres, O).

        Vertices are the surface points along the directions of an icosphere with
        ``subdivisions`` subdivisions (``10 * 4**subdivisions + 2`` vertices).
        """
        import trimesh

        sphere = trimesh.creation.icosphere(subdivisions=int(subdivisions), radius=1.0)
        d = np.asarray(sphere.vertices, dtype=float)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        verts = self.radial(d, derivatives=0)[:, None] * d
        return trimesh.Trimesh(vertices=verts, faces=np.asarray(sphere.faces), process=False)


class Sphere(Surface):
    """A sphere of ``radius`` metres centred at O's origin."""

    is_convex = True

    def __init__(self, radius: float, charts=None):
        super().__init__(charts)
        self.r = _check_positive_finite("sphere radius", radius)

    def radial(self, d, derivatives: int = 2):
        d = np.asarray(d, dtype=float)
        rho = np.full(d.shape[:-1], self.r)
        if derivatives == 0:
            return rho
        return rho, np.zeros(d.shape), np.zeros(d.shape + (3,))

    def radial_jet(self, D, xp=np):
        return self.r, 0.0, 0.0, 0.0, 0.0, 0.0

    @property
    def bounding_radius(self) -> float:
        return self.r

    @property
    def inner_radius(self) -> float:
        return self.r

    def support_point(self, w_O) -> np.ndarray:
        return self.r * self._unit_direction(w_O, "support direction")

    def __repr__(self) -> str:
        return f"Sphere(radius={self.r})"


class Ellipsoid(Surface):
    """A triaxial ellipsoid with semi-axes ``a, b, c`` metres along O's x, y, z.

    ``rho(d) = (d^T Q d)^(-1/2)`` with ``Q = diag(1/a^2, 1/b^2, 1/c^2)``.
    """

    is_convex = True

    def __init__(self, a: float, b: float, c: float, charts=None):
        super().__init__(charts)
        self.semi_axes = np.array(
            [_check_positive_finite(f"ellipsoid semi-axis {n}", s)
             for n, s in zip("abc", (a, b, c))]
        )
        self.semi_axes.setflags(write=False)
        self._Q = 1.0 / self.semi_axes**2
        self._Q_floats = tuple(float(q) for q in self._Q)

    def radial(self, d, derivatives: int = 2):
        d = np.asarray(d, dtype=float)
        Qd = d * self._Q
        q = dot(d, Qd)
        rho = q**-0.5
        if derivatives == 0:
            return rho
        grad = -(q**-1.5)[..., None] * Qd
        hess = 3.0 * (q**-2.5)[..., None, None] * Qd[..., :, None] * Qd[..., None, :]
        hess = hess - (q**-1.5)[..., None, None] * np.diag(self._Q)
        return rho, grad, hess

    def radial_jet(self, D, xp=np):
        # rho = q^-1/2 with q = d.Q d; grad = -rho^3 Q d; Hess = 3 rho^5 Qd Qd^T - rho^3 Q.
        d, d_u, d_v, d_uu, d_uv = D
        qa, qb, qc = self._Q_floats
        Qd = (qa * d[0], qb * d[1], qc * d[2])
        rho = 1.0 / xp.sqrt(jets.dot(Qd, d))
        r3 = rho * rho * rho
        r5 = 3.0 * r3 * rho * rho
        a_u, a_v = jets.dot(Qd, d_u), jets.dot(Qd, d_v)
        Qd_u = (qa * d_u[0], qb * d_u[1], qc * d_u[2])
        Qd_v = (qa * d_v[0], qb * d_v[1], qc * d_v[2])
        return (
            rho,
            -r3 * a_u,
            -r3 * a_v,
            r5 * a_u * a_u - r3 * (jets.dot(Qd_u, d_u) + jets.dot(Qd, d_uu)),
            r5 * a_u * a_v - r3 * (jets.dot(Qd_u, d_v) + jets.dot(Qd, d_uv)),
            r5 * a_v * a_v - r3 * jets.dot(Qd_v, d_v) + rho,  # g . d_vv = rho^3 q = rho
        )

    @property
    def bounding_radius(self) -> float:
        return float(self.semi_axes.max())

    @property
    def inner_radius(self) -> float:
        return float(self.semi_axes.min())

    def support_point(self, w_O) -> np.ndarray:
        w = self._unit_direction(w_O, "support direction")
        A2w = self.semi_axes**2 * w
        return A2w / np.sqrt(w @ A2w)

    def __repr__(self) -> str:
        a, b, c = self.semi_axes
        return f"Ellipsoid(a={a}, b={b}, c={c})"


class SphericalHarmonicSurface(Surface):
    """A radial surface ``rho(u, v) = sum_lm f_lm Y_lm(u, v)`` (paper eq. 9).

    ``Y_lm`` are the real orthonormal spherical harmonics of
    :mod:`drake_dxgrip.geometry.harmonics` in the paper's coordinates (azimuth about O's z
    from O's x, elevation from O's xy-plane).  They are evaluated as solid harmonics, so the
    derivatives are exact in every chart, poles included.

    Parameters
    ----------
    coefficients : ((degree + 1)**2,) float
        ``f_lm`` in metres, ordered by ``l*l + l + m``.
    degree : int, optional
        Inferred from the number of coefficients when omitted.
    """

    def __init__(self, coefficients, degree: int | None = None, charts=None):
        super().__init__(charts)
        coefficients = np.asarray(coefficients, dtype=float).ravel()
        if degree is None:
            degree = int(round(np.sqrt(coefficients.size))) - 1
        self.function = RadialHarmonicFunction(coefficients, degree)
        mesh_d = self._sample_directions()
        rho = self.function.evaluate(mesh_d)
        if np.min(rho) <= 0.0:
            i = int(np.argmin(rho))
            raise GeometryError(
                f"spherical-harmonic radius is not positive everywhere: rho = {rho[i]:.4g} m "
                f"along direction {np.round(mesh_d[i], 4)}"
            )
        self._rho_max = float(np.max(rho))
        self._rho_min = float(np.min(rho))
        # Hadamard: a closed surface with K > 0 everywhere is convex.  Checked at the 10242
        # sample directions (a negative-curvature patch smaller than their spacing, ~2 deg,
        # would be missed).
        self.is_convex = bool(np.min(self.geometry_at(mesh_d).gaussian_curvature) > 0.0)

    @staticmethod
    def _sample_directions() -> np.ndarray:
        import trimesh

        d = np.asarray(trimesh.creation.icosphere(subdivisions=5).vertices, dtype=float)
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    @property
    def degree(self) -> int:
        return self.function.degree

    @property
    def coefficients(self) -> np.ndarray:
        return self.function.coefficients

    def radial(self, d, derivatives: int = 2):
        return self.function.evaluate(d, derivatives=derivatives)

    def radial_jet(self, D, xp=np):
        # One point (floats with xp = math, numpy scalars with xp = numpy): the generic
        # method's operations on the same arrays (so the same numbers, to the last bit),
        # without jets.stack's broadcasting, which costs more than the arithmetic there.
        scalar = xp is math
        if not scalar and any(isinstance(c, np.ndarray) and c.ndim for t in D for c in t):
            return super().radial_jet(D, xp)
        if scalar:
            d, d_u, d_v, d_uu, d_uv = (np.array([t], dtype=float) for t in D)
        else:
            d, d_u, d_v, d_uu, d_uv = (np.array(t, dtype=float) for t in D)
        return _radial_jet(self.function.evaluate(d, derivatives=2), d, d_u, d_v, d_uu, d_uv,
                           scalar=scalar)

    @property
    def bounding_radius(self) -> float:
        # The icosphere sample misses maxima between vertices by O(h^2 * |rho''|); pad by 5 %.
        return 1.05 * self._rho_max

    @property
    def inner_radius(self) -> float:
        return 0.95 * self._rho_min

    def __repr__(self) -> str:
        return f"SphericalHarmonicSurface(degree={self.degree})"
