"""Real orthonormal spherical harmonics, evaluated as regular solid harmonics.

The functions here evaluate the real spherical harmonics :math:`Y_{lm}` through their polynomial
extensions to :math:`\\mathbb{R}^3`, the *regular solid harmonics*

.. math:: S_{lm}(p) = |p|^l \\, Y_{lm}(p / |p|),

which are homogeneous harmonic polynomials of degree :math:`l` in :math:`(x, y, z)`. Working with
the polynomials means that values, gradients and Hessians are analytic everywhere (there is no
singularity at the poles, or at the origin), and are obtained by forward-mode differentiation of
a stable three-term recursion. No finite differences are used.

Conventions
-----------
Indexing
    Degrees :math:`l = 0, \\dots, L` and orders :math:`m = -l, \\dots, l`. The pair
    :math:`(l, m)` is stored at flat index ``l*l + l + m``, so a basis of degree ``L`` has
    ``(L + 1)**2`` functions, ordered ``(0,0), (1,-1), (1,0), (1,1), (2,-2), ...``.

Angles
    A direction is given by azimuth :math:`u` (about the :math:`z` axis, measured from the
    :math:`x` axis towards the :math:`y` axis) and elevation :math:`v` (from the :math:`xy`
    plane, positive towards :math:`+z`):
    :math:`d(u, v) = (\\cos v \\cos u, \\cos v \\sin u, \\sin v)`.
    The usual polar angle is :math:`\\theta = \\pi/2 - v`, so :math:`\\cos\\theta = \\sin v`.

Functions (no Condon–Shortley phase)
    With :math:`P_l^m` the associated Legendre functions **without** the Condon–Shortley phase
    :math:`(-1)^m` (so :math:`P_l^m(t) = (1 - t^2)^{m/2} \\, d^m P_l(t) / dt^m \\ge 0` for
    :math:`|t| < 1` near the equator; e.g. :math:`P_1^1(t) = +\\sqrt{1 - t^2}`) and
    :math:`N_{lm} = \\sqrt{\\frac{2l+1}{4\\pi} \\frac{(l-m)!}{(l+m)!}}`,

    .. math::

        Y_{l0}(u, v)  &= N_{l0} \\, P_l(\\sin v), \\\\
        Y_{lm}(u, v)  &= \\sqrt{2} \\, N_{lm} \\, P_l^{m}(\\sin v) \\cos(m u),
            \\quad m > 0, \\\\
        Y_{l,-m}(u, v) &= \\sqrt{2} \\, N_{lm} \\, P_l^{m}(\\sin v) \\sin(m u),
            \\quad m > 0.

    They are orthonormal on the unit sphere,
    :math:`\\int Y_{lm} Y_{l'm'} \\, d\\Omega = \\delta_{ll'} \\delta_{mm'}`.
    In Cartesian form the low orders are :math:`Y_{00} = 1/\\sqrt{4\\pi}`,
    :math:`(S_{1,-1}, S_{10}, S_{11}) = \\sqrt{3/(4\\pi)} \\, (y, z, x)`, and
    :math:`S_{22} = \\sqrt{15/(16\\pi)} (x^2 - y^2)`, :math:`S_{2,-2} = \\sqrt{15/(4\\pi)} \\, xy`;
    in general :math:`S_{ll} + i S_{l,-l} \\propto +(x + i y)^l` with a positive factor.

    In terms of SciPy's complex harmonics :math:`Y_l^m` (which include the Condon–Shortley
    phase), :math:`Y_{lm} = \\sqrt{2} (-1)^m \\operatorname{Re} Y_l^m` and
    :math:`Y_{l,-m} = \\sqrt{2} (-1)^m \\operatorname{Im} Y_l^m` for :math:`m > 0`.
"""

from __future__ import annotations

import functools
import numbers

import numpy as np

from drake_dxgrip.errors import GeometryError

__all__ = [
    "RadialHarmonicFunction",
    "coefficient_index",
    "degree_order",
    "n_coefficients",
    "real_spherical_harmonics",
    "solid_harmonics",
]


def check_degree(degree, name: str = "degree", error: type[Exception] = GeometryError) -> int:
    """Return ``degree`` as a Python int, raising ``error`` (a :class:`GeometryError` unless
    the caller's layer has its own type) unless it is an int >= 0."""
    if isinstance(degree, (bool, np.bool_)) or not isinstance(degree, numbers.Integral):
        raise error(
            f"{name} must be a non-negative integer, got {degree!r} of type {type(degree).__name__}"
        )
    degree = int(degree)
    if degree < 0:
        raise error(f"{name} must be a non-negative integer, got {degree}")
    return degree


def _check_derivatives(derivatives) -> int:
    if (
        isinstance(derivatives, (bool, np.bool_))
        or not isinstance(derivatives, numbers.Integral)
        or not 0 <= int(derivatives) <= 2
    ):
        raise GeometryError(f"derivatives must be 0, 1 or 2, got {derivatives!r}")
    return int(derivatives)


def n_coefficients(degree: int) -> int:
    """Number of real spherical harmonics of degree at most ``degree``.

    Parameters
    ----------
    degree : int
        Maximum degree :math:`L \\ge 0`.

    Returns
    -------
    int
        :math:`(L + 1)^2`.

    Raises
    ------
    GeometryError
        If ``degree`` is not a non-negative integer.
    """
    degree = check_degree(degree)
    return (degree + 1) ** 2


def coefficient_index(l: int, m: int) -> int:  # noqa: E741 - l is the standard name
    """Flat index of the harmonic of degree ``l`` and order ``m``.

    Parameters
    ----------
    l : int
        Degree, ``l >= 0``.
    m : int
        Order, ``-l <= m <= l``.

    Returns
    -------
    int
        ``l*l + l + m``.

    Raises
    ------
    GeometryError
        If ``l`` is not a non-negative integer or ``|m| > l``.
    """
    l = check_degree(l, "l")  # noqa: E741
    if isinstance(m, (bool, np.bool_)) or not isinstance(m, numbers.Integral):
        raise GeometryError(f"m must be an integer, got {m!r}")
    m = int(m)
    if abs(m) > l:
        raise GeometryError(f"order m must satisfy |m| <= l, got l={l}, m={m}")
    return l * l + l + m


def degree_order(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Degree and order of every harmonic in the flat ordering.

    Parameters
    ----------
    degree : int
        Maximum degree :math:`L \\ge 0`.

    Returns
    -------
    l : numpy.ndarray of int, shape (n_coef,)
        Degree of the harmonic at each flat index, ``n_coef = (L + 1)**2``.
    m : numpy.ndarray of int, shape (n_coef,)
        Order of the harmonic at each flat index; ``l*l + l + m`` is the index itself.

    Raises
    ------
    GeometryError
        If ``degree`` is not a non-negative integer.
    """
    degree = check_degree(degree)
    levels = np.arange(degree + 1)
    l = np.repeat(levels, 2 * levels + 1)  # noqa: E741
    m = np.arange((degree + 1) ** 2) - l * l - l
    return l, m


def _as_points(p) -> np.ndarray:
    p = np.asarray(p)
    if np.iscomplexobj(p) or not (
        np.issubdtype(p.dtype, np.floating) or np.issubdtype(p.dtype, np.integer)
    ):
        raise GeometryError(f"points must be a real array, got dtype {p.dtype}")
    if p.ndim < 1 or p.shape[-1] != 3:
        raise GeometryError(f"points must have shape (..., 3), got shape {p.shape}")
    return p.astype(float, copy=False)


@functools.cache
def _recursion_tables(degree: int):
    """The recursion's constant coefficients for ``degree`` (computed once per degree).

    Returns ``(k, levels)``: ``k`` (degree + 2,) the orthonormal factors, and per level
    ``l = 1 .. degree - 1`` the tuple ``(a, b, c, a_list, b_list, b2_list)``: the vertical
    coefficients ``a`` (2l+1, 1) and ``b`` (2l-1, 1) as read-only arrays, the sectoral ``c``
    (float), and ``a``, ``b`` and ``2 b`` as lists of floats for the one-point kernel.
    """
    k = np.sqrt((2.0 * np.arange(degree + 2) + 1.0) / (4.0 * np.pi))
    k.setflags(write=False)
    levels = []
    for l in range(1, degree):  # noqa: E741
        m = np.arange(-l, l + 1)
        denom = np.sqrt((l + m + 1.0) * (l - m + 1.0))
        a = ((2 * l + 1) / denom * (k[l + 1] / k[l]))[:, None]  # (2l+1, 1)
        mi = m[1:-1]
        b = (np.sqrt((l + mi) * (l - mi)) / denom[1:-1] * (k[l + 1] / k[l - 1]))[:, None]
        c = float(np.sqrt((2 * l + 1) / (2 * l + 2)) * (k[l + 1] / k[l]))
        a.setflags(write=False)
        b.setflags(write=False)
        levels.append((a, b, c, a[:, 0].tolist(), b[:, 0].tolist(), (2.0 * b[:, 0]).tolist()))
    return k, tuple(levels)


def _point_solid_jets(degree: int, x: float, y: float, z: float, derivatives: int):
    """:func:`_solid_jets` at one point, on Python floats, bit for bit.

    The same recursion, element by element in the kernel's order of operations (the result
    is the kernel's to the last bit: the elementwise operations are the same IEEE operations),
    for one point, where numpy's per-call overhead on tiny arrays costs ten times the
    arithmetic.  The Hessian is carried in full (its two triangles differ by rounding in the
    kernel, and so they do here).

    Returns
    -------
    val : list of n_coef floats
    grad : tuple of 3 lists ``(d/dx, d/dy, d/dz)``, or None if ``derivatives < 1``
    hess : tuple of 9 lists ``(xx, xy, xz, yx, yy, yz, zx, zy, zz)``, or None if
        ``derivatives < 2``
    """
    k, levels = _recursion_tables(degree)
    n_coef = (degree + 1) ** 2
    r2 = x * x + y * y + z * z
    g1 = derivatives >= 1
    g2 = derivatives >= 2
    V = [0.0] * n_coef
    V[0] = float(k[0])
    if g1:
        GX, GY, GZ = [0.0] * n_coef, [0.0] * n_coef, [0.0] * n_coef
    if g2:
        HXX, HXY, HXZ = [0.0] * n_coef, [0.0] * n_coef, [0.0] * n_coef
        HYX, HYY, HYZ = [0.0] * n_coef, [0.0] * n_coef, [0.0] * n_coef
        HZX, HZY, HZZ = [0.0] * n_coef, [0.0] * n_coef, [0.0] * n_coef
    if degree >= 1:
        k1 = float(k[1])
        V[1], V[2], V[3] = k1 * y, k1 * z, k1 * x
        if g1:  # k1 * eye(3)[[1, 2, 0]]
            GX[1], GY[1], GZ[1] = k1 * 0.0, k1 * 1.0, k1 * 0.0
            GX[2], GY[2], GZ[2] = k1 * 0.0, k1 * 0.0, k1 * 1.0
            GX[3], GY[3], GZ[3] = k1 * 1.0, k1 * 0.0, k1 * 0.0
    for l, (_, _, c, a_l, b_l, b2_l) in enumerate(levels, start=1):  # noqa: E741
        u0, s0, t0, t1 = (l - 1) ** 2, l * l, (l + 1) ** 2, (l + 2) ** 2
        last = 2 * l
        # Vertical recurrence: position j of level l (m = j - l) to t0 + 1 + j; the r^2 terms
        # (from level l - 1, position j - 1) for 0 < j < 2l.
        for j in range(last + 1):
            a = a_l[j]
            az = a * z
            s, q = s0 + j, t0 + 1 + j
            vl = V[s]
            interior = 0 < j < last
            if interior:
                b2 = b2_l[j - 1]
                p = u0 + j - 1
                br2 = b_l[j - 1] * r2
                vp = V[p]
                V[q] = az * vl - br2 * vp
            else:
                V[q] = az * vl
            if g1:
                glx, gly, glz = GX[s], GY[s], GZ[s]
                gx, gy, gz = az * glx, az * gly, az * glz + a * vl
                if interior:
                    gpx, gpy, gpz = GX[p], GY[p], GZ[p]
                    tv = b2 * vp
                    gx = (gx - br2 * gpx) - tv * x
                    gy = (gy - br2 * gpy) - tv * y
                    gz = (gz - br2 * gpz) - tv * z
                GX[q], GY[q], GZ[q] = gx, gy, gz
            if g2:
                agx, agy, agz = a * glx, a * gly, a * glz
                hxx = az * HXX[s]
                hxy = az * HXY[s]
                hxz = az * HXZ[s] + agx
                hyx = az * HYX[s]
                hyy = az * HYY[s]
                hyz = az * HYZ[s] + agy
                hzx = az * HZX[s] + agx
                hzy = az * HZY[s] + agy
                hzz = (az * HZZ[s] + agz) + agz
                if interior:
                    # outer[i, j] = o_i p_j, subtracted, then its transpose.
                    ox, oy, oz = b2 * gpx, b2 * gpy, b2 * gpz
                    hxx = (((hxx - br2 * HXX[p]) - ox * x) - ox * x) - tv
                    hxy = ((hxy - br2 * HXY[p]) - ox * y) - oy * x
                    hxz = ((hxz - br2 * HXZ[p]) - ox * z) - oz * x
                    hyx = ((hyx - br2 * HYX[p]) - oy * x) - ox * y
                    hyy = (((hyy - br2 * HYY[p]) - oy * y) - oy * y) - tv
                    hyz = ((hyz - br2 * HYZ[p]) - oy * z) - oz * y
                    hzx = ((hzx - br2 * HZX[p]) - oz * x) - ox * z
                    hzy = ((hzy - br2 * HZY[p]) - oz * y) - oy * z
                    hzz = (((hzz - br2 * HZZ[p]) - oz * z) - oz * z) - tv
                HXX[q], HXY[q], HXZ[q] = hxx, hxy, hxz
                HYX[q], HYY[q], HYZ[q] = hyx, hyy, hyz
                HZX[q], HZY[q], HZZ[q] = hzx, hzy, hzz
        # Sectoral terms: (m = l, m = -l) of level l to (m = l + 1, m = -(l + 1)), with
        # J = (C_ll, C_l,-l) and R = (-C_l,-l, C_ll).
        jp, jm = t0 - 1, s0
        for src, rsgn, rsrc, dst in ((jp, -1.0, jm, t1 - 1), (jm, 1.0, jp, t0)):
            vj, vr = V[src], V[rsrc] * rsgn
            V[dst] = c * (x * vj + y * vr)
            if g1:
                gjx, gjy, gjz = GX[src], GY[src], GZ[src]
                grx, gry, grz = GX[rsrc] * rsgn, GY[rsrc] * rsgn, GZ[rsrc] * rsgn
                GX[dst] = c * (x * gjx + y * grx) + c * vj
                GY[dst] = c * (x * gjy + y * gry) + c * vr
                GZ[dst] = c * (x * gjz + y * grz)
            if g2:
                # Rows then columns 0 (c J') and 1 (c R') added, in that order.
                qjx, qjy, qjz = c * gjx, c * gjy, c * gjz
                qrx, qry, qrz = c * grx, c * gry, c * grz
                HXX[dst] = (c * (x * HXX[src] + y * (HXX[rsrc] * rsgn)) + qjx) + qjx
                HXY[dst] = (c * (x * HXY[src] + y * (HXY[rsrc] * rsgn)) + qjy) + qrx
                HXZ[dst] = c * (x * HXZ[src] + y * (HXZ[rsrc] * rsgn)) + qjz
                HYX[dst] = (c * (x * HYX[src] + y * (HYX[rsrc] * rsgn)) + qjy) + qrx
                HYY[dst] = (c * (x * HYY[src] + y * (HYY[rsrc] * rsgn)) + qry) + qry
                HYZ[dst] = c * (x * HYZ[src] + y * (HYZ[rsrc] * rsgn)) + qrz
                HZX[dst] = c * (x * HZX[src] + y * (HZX[rsrc] * rsgn)) + qjz
                HZY[dst] = c * (x * HZY[src] + y * (HZY[rsrc] * rsgn)) + qrz
                HZZ[dst] = c * (x * HZZ[src] + y * (HZZ[rsrc] * rsgn))
    grad = (GX, GY, GZ) if g1 else None
    hess = (HXX, HXY, HXZ, HYX, HYY, HYZ, HZX, HZY, HZZ) if g2 else None
    return V, grad, hess


def _solid_jets(degree: int, pts: np.ndarray, derivatives: int):
    """Recursion kernel in points-last layout (contiguous inner loops over points).

    Parameters
    ----------
    degree : int
        Maximum degree, already validated.
    pts : numpy.ndarray, shape (n, 3)
        Points, float.
    derivatives : int
        0, 1 or 2, already validated.

    Returns
    -------
    val : numpy.ndarray, shape (n_coef, n)
    grad : numpy.ndarray, shape (n_coef, 3, n), or None if ``derivatives < 1``
    hess : numpy.ndarray, shape (n_coef, 3, 3, n), or None if ``derivatives < 2``
    """
    n = pts.shape[0]
    n_coef = (degree + 1) ** 2
    if n == 1:  # one point: the same numbers from the float kernel, in the same layout
        v, g, h = _point_solid_jets(degree, *pts[0].tolist(), derivatives)
        val = np.array(v).reshape(n_coef, 1)
        grad = None if g is None else np.array(g).T.copy().reshape(n_coef, 3, 1)
        hess = None if h is None else np.array(h).T.copy().reshape(n_coef, 3, 3, 1)
        return val, grad, hess
    pt = np.ascontiguousarray(pts.T)  # (3, n)
    x, y, z = pt
    r2 = x * x + y * y + z * z

    val = np.empty((n_coef, n))
    grad = np.empty((n_coef, 3, n)) if derivatives >= 1 else None
    hess = np.empty((n_coef, 3, 3, n)) if derivatives >= 2 else None

    # Orthonormal factor of level l: S_lm = k_l C_lm with C_lm Racah-normalised. The factors are
    # folded into the recursion coefficients (computed once per degree), so the recursion
    # produces S_lm directly.
    k, levels = _recursion_tables(degree)

    # Levels 0 and 1: C_00 = 1; (C_1,-1, C_10, C_11) = (y, z, x).
    val[0] = k[0]
    if grad is not None:
        grad[0] = 0.0
    if hess is not None:
        hess[0] = 0.0
    if degree >= 1:
        perm = [1, 2, 0]
        val[1:4] = k[1] * pt[perm]
        if grad is not None:
            grad[1:4] = k[1] * np.eye(3)[perm][:, :, None]
        if hess is not None:
            hess[1:4] = 0.0

    sgn = np.array([-1.0, 1.0])
    for l in range(1, degree):  # noqa: E741 - build level l + 1 from levels l and l - 1
        u0, s0, t0, t1 = (l - 1) ** 2, l * l, (l + 1) ** 2, (l + 2) ** 2
        v_l, v_p = val[s0:t0], val[u0:s0]  # levels l and l - 1

        # Vertical recurrence, |m| <= l (positions 1 .. 2l+1 of level l + 1); the r^2 term
        # only for |m| <= l - 1 (positions 2 .. 2l).  a (2l+1, 1), b (2l-1, 1).
        a, b, c = levels[l - 1][:3]
        az = a * z  # (2l+1, n)
        br2 = b * r2  # (2l-1, n)

        vv = val[t0 + 1 : t1 - 1]
        np.multiply(az, v_l, out=vv)
        vv[1:-1] -= br2 * v_p
        if grad is not None:
            g_l, g_p = grad[s0:t0], grad[u0:s0]
            gv = grad[t0 + 1 : t1 - 1]
            np.multiply(az[:, None], g_l, out=gv)
            gv[:, 2] += a * v_l
            gi = gv[1:-1]
            gi -= br2[:, None] * g_p
            gi -= (2.0 * b * v_p)[:, None] * pt
        if hess is not None:
            h_l, h_p = hess[s0:t0], hess[u0:s0]
            hv = hess[t0 + 1 : t1 - 1]
            np.multiply(az[:, None, None], h_l, out=hv)
            ag = a[:, None] * g_l
            hv[:, 2] += ag
            hv[:, :, 2] += ag
            hi = hv[1:-1]
            hi -= br2[:, None, None] * h_p
            outer = (2.0 * b)[:, None, None] * g_p[:, :, None] * pt  # [k, i, j] = g_i p_j
            hi -= outer
            hi -= np.swapaxes(outer, 1, 2)
            dv = 2.0 * b * v_p
            for i in range(3):
                hi[:, i, i] -= dv

        # Sectoral terms: with J = (C_ll, C_l,-l) and R = (-C_l,-l, C_ll),
        # (C_l+1,l+1, C_l+1,-(l+1)) = c (x J + y R).
        src = [t0 - 1, s0]  # (m = l, m = -l) of level l
        dst = [t1 - 1, t0]  # (m = l + 1, m = -(l + 1)) of level l + 1
        vj = val[src]
        vr = vj[::-1] * sgn[:, None]
        val[dst] = c * (x * vj + y * vr)
        if grad is not None:
            gj = grad[src]
            gr = gj[::-1] * sgn[:, None, None]
            gs = c * (x * gj + y * gr)
            gs[:, 0] += c * vj
            gs[:, 1] += c * vr
            grad[dst] = gs
        if hess is not None:
            hj = hess[src]
            hr = hj[::-1] * sgn[:, None, None, None]
            hs = c * (x * hj + y * hr)
            for i, gq in ((0, c * gj), (1, c * gr)):
                hs[:, i] += gq
                hs[:, :, i] += gq
            hess[dst] = hs
    return val, grad, hess


def solid_harmonics(degree: int, p, derivatives: int = 0):
    """Orthonormally scaled real regular solid harmonics and their derivatives.

    Evaluates :math:`S_{lm}(p) = |p|^l Y_{lm}(p/|p|)` for all :math:`l \\le L`, where
    :math:`Y_{lm}` are the real orthonormal spherical harmonics of the module docstring. Each
    :math:`S_{lm}` is a homogeneous harmonic polynomial of degree :math:`l`, so the result is
    smooth everywhere (including the origin), and at unit vectors equals :math:`Y_{lm}`.

    The values come from the recursion for Racah-normalised real solid harmonics
    :math:`C_{lm} = \\sqrt{4\\pi/(2l+1)} S_{lm}`:

    * sectoral: :math:`C_{l+1,l+1} = c_l (x C_{ll} - y C_{l,-l})`,
      :math:`C_{l+1,-(l+1)} = c_l (y C_{ll} + x C_{l,-l})` with
      :math:`c_l = \\sqrt{2^{\\delta_{l0}} (2l+1)/(2l+2)}` and :math:`C_{0,-0} \\equiv 0`;
    * vertical: :math:`C_{l+1,m} = ((2l+1) z C_{lm} - \\sqrt{(l+m)(l-m)} \\, r^2 C_{l-1,m})
      / \\sqrt{(l+m+1)(l-m+1)}` for :math:`|m| \\le l`;

    with the orthonormal factor :math:`\\sqrt{(2l+1)/(4\\pi)}` folded into the recursion
    coefficients. Gradients and Hessians are carried through the same recursion (forward-mode
    differentiation: exact product rules for multiplication by :math:`x, y, z, r^2`), vectorised
    over points and orders; the outputs are freshly allocated C-contiguous arrays.

    Parameters
    ----------
    degree : int
        Maximum degree :math:`L \\ge 0`.
    p : array_like, shape (..., 3)
        Points in :math:`\\mathbb{R}^3` (they need not be unit vectors). Non-finite entries
        propagate to the outputs.
    derivatives : {0, 1, 2}, optional
        Highest order of derivative to return.

    Returns
    -------
    S : numpy.ndarray, shape (..., n_coef)
        Values, ``n_coef = (L + 1)**2``, in the flat ordering ``l*l + l + m``.
    grad : numpy.ndarray, shape (..., n_coef, 3)
        Gradients :math:`\\partial S_{lm} / \\partial p_i`; returned only if
        ``derivatives >= 1``.
    hess : numpy.ndarray, shape (..., n_coef, 3, 3)
        Hessians :math:`\\partial^2 S_{lm} / \\partial p_i \\partial p_j` (symmetric);
        returned only if ``derivatives == 2``.

    If ``derivatives == 0`` only ``S`` is returned (not a tuple); otherwise the tuple
    ``(S, grad)`` or ``(S, grad, hess)``.

    Raises
    ------
    GeometryError
        If ``degree`` is not a non-negative integer, ``derivatives`` is not 0, 1 or 2, or ``p``
        is not a real array of shape (..., 3).
    """
    degree = check_degree(degree)
    derivatives = _check_derivatives(derivatives)
    p = _as_points(p)
    batch = p.shape[:-1]
    n_coef = (degree + 1) ** 2
    jets = _solid_jets(degree, p.reshape(-1, 3), derivatives)
    out = [np.ascontiguousarray(jets[0].T).reshape(*batch, n_coef)]
    if derivatives >= 1:
        out.append(np.ascontiguousarray(np.moveaxis(jets[1], -1, 0)).reshape(*batch, n_coef, 3))
    if derivatives >= 2:
        hess = np.ascontiguousarray(np.moveaxis(jets[2], -1, 0))
        out.append(hess.reshape(*batch, n_coef, 3, 3))
    return out[0] if derivatives == 0 else tuple(out)


def real_spherical_harmonics(degree: int, azimuth, elevation) -> np.ndarray:
    """Real orthonormal spherical harmonics at directions given by azimuth and elevation.

    The direction is :math:`(\\cos v \\cos u, \\cos v \\sin u, \\sin v)` for azimuth ``u`` and
    elevation ``v``. For :math:`m > 0`, :math:`Y_{lm} \\propto +P_l^m(\\sin v) \\cos(m u)`; for
    :math:`m < 0`, :math:`Y_{lm} \\propto +P_l^{|m|}(\\sin v) \\sin(|m| u)`; :math:`m = 0` is
    zonal, :math:`Y_{l0} = \\sqrt{(2l+1)/(4\\pi)} P_l(\\sin v)`. The :math:`P_l^m` are taken
    *without* the Condon–Shortley phase (positive factors throughout); see the module
    docstring for the full normalisation.

    Parameters
    ----------
    degree : int
        Maximum degree :math:`L \\ge 0`.
    azimuth : array_like, shape (...)
        Azimuth ``u`` in radians, about :math:`z` from the :math:`x` axis.
    elevation : array_like, shape (...)
        Elevation ``v`` in radians, from the :math:`xy` plane. Broadcast against ``azimuth``.

    Returns
    -------
    numpy.ndarray, shape (..., n_coef)
        :math:`Y_{lm}` in the flat ordering ``l*l + l + m``, ``n_coef = (L + 1)**2``; the
        leading shape is the broadcast shape of ``azimuth`` and ``elevation``.

    Raises
    ------
    GeometryError
        If ``degree`` is not a non-negative integer, or the angles are not real or do not
        broadcast.
    """
    degree = check_degree(degree)
    u = np.asarray(azimuth)
    v = np.asarray(elevation)
    if np.iscomplexobj(u) or np.iscomplexobj(v):
        raise GeometryError("azimuth and elevation must be real")
    try:
        u, v = np.broadcast_arrays(u.astype(float), v.astype(float))
    except ValueError as exc:
        raise GeometryError(
            f"azimuth of shape {u.shape} and elevation of shape {v.shape} do not broadcast"
        ) from exc
    cv = np.cos(v)
    d = np.stack([cv * np.cos(u), cv * np.sin(u), np.sin(v)], axis=-1)
    return solid_harmonics(degree, d)


class RadialHarmonicFunction:
    """A finite real spherical-harmonic series and its polynomial extension to R^3.

    Represents :math:`\\rho(p) = \\sum_{l \\le L} \\sum_{m} c_{lm} S_{lm}(p)` with the solid
    harmonics of `solid_harmonics`. On the unit sphere this is the series
    :math:`\\sum c_{lm} Y_{lm}(d)`; off the sphere it is the (smooth, polynomial) extension
    in which each degree-:math:`l` part is homogeneous of degree :math:`l`. Derivatives are
    those of this polynomial extension in Cartesian coordinates.

    Parameters
    ----------
    coefficients : array_like, shape (n_coef,)
        Coefficients :math:`c_{lm}` in the flat ordering ``l*l + l + m``,
        ``n_coef = (degree + 1)**2``. Copied and stored read-only as float.
    degree : int, optional
        Maximum degree :math:`L`. If omitted it is inferred from the number of coefficients,
        which must then be a perfect square.

    Attributes
    ----------
    coefficients : numpy.ndarray, shape (n_coef,)
        The coefficients (read-only).
    degree : int
        The maximum degree.

    Raises
    ------
    GeometryError
        If ``degree`` is negative or not an integer, the coefficients are not a real 1-D
        array, their number is not ``(degree + 1)**2``, or any coefficient is not finite.
    """

    def __init__(self, coefficients, degree: int | None = None):
        c = np.asarray(coefficients)
        if np.iscomplexobj(c) or not (
            np.issubdtype(c.dtype, np.floating) or np.issubdtype(c.dtype, np.integer)
        ):
            raise GeometryError(f"coefficients must be real numbers, got dtype {c.dtype}")
        if c.ndim != 1:
            raise GeometryError(
                f"coefficients must be a 1-D array of shape (n_coef,), got shape {c.shape}"
            )
        if degree is None:
            root = int(np.sqrt(c.size) + 0.5)
            if c.size == 0 or root * root != c.size:
                raise GeometryError(
                    f"cannot infer the degree: {c.size} coefficients is not a positive perfect"
                    " square (degree + 1)**2"
                )
            degree = root - 1
        degree = check_degree(degree)
        expected = (degree + 1) ** 2
        if c.size != expected:
            raise GeometryError(
                f"degree {degree} needs (degree + 1)**2 = {expected} coefficients, got {c.size}"
            )
        bad = ~np.isfinite(c)
        if bad.any():
            idx = np.flatnonzero(bad)
            raise GeometryError(
                f"coefficients must be finite; {idx.size} of {c.size} are not, first at index "
                f"{idx[0]} (value {c[idx[0]]})"
            )
        c = np.array(c, dtype=float)
        c.setflags(write=False)
        self._coefficients = c
        self._coefficient_row = c.reshape(1, -1)  # as np.tensordot shapes it
        self._degree = degree

    @property
    def coefficients(self) -> np.ndarray:
        """numpy.ndarray, shape (n_coef,): the coefficients :math:`c_{lm}` (read-only)."""
        return self._coefficients

    @property
    def degree(self) -> int:
        """int: the maximum degree :math:`L`."""
        return self._degree

    @property
    def n_coefficients(self) -> int:
        """int: the number of coefficients, ``(degree + 1)**2``."""
        return self._coefficients.size

    def __repr__(self) -> str:
        return (
            f"RadialHarmonicFunction(degree={self._degree}, n_coefficients={self.n_coefficients})"
        )

    def evaluate(self, p, derivatives: int = 0):
        """Value and derivatives of :math:`\\rho(p) = \\sum c_{lm} S_{lm}(p)`.

        Parameters
        ----------
        p : array_like, shape (..., 3)
            Points in :math:`\\mathbb{R}^3`; at unit vectors the value is the spherical series.
        derivatives : {0, 1, 2}, optional
            Highest order of derivative to return.

        Returns
        -------
        value : numpy.ndarray, shape (...)
            :math:`\\rho(p)`.
        grad : numpy.ndarray, shape (..., 3)
            Cartesian gradient of the polynomial extension; only if ``derivatives >= 1``.
        hess : numpy.ndarray, shape (..., 3, 3)
            Cartesian Hessian of the polynomial extension; only if ``derivatives == 2``.

        If ``derivatives == 0`` only ``value`` is returned (not a tuple); otherwise the tuple
        ``(value, grad)`` or ``(value, grad, hess)``.

        Raises
        ------
        GeometryError
            If ``p`` is not a real array of shape (..., 3) or ``derivatives`` is not 0, 1, 2.
        """
        derivatives = _check_derivatives(derivatives)
        p = _as_points(p)
        batch = p.shape[:-1]
        c = self._coefficients
        if p.size == 3:
            # One point: the float kernel, and the products tensordot would form below
            # (dot of c as one row with the (n_coef, 3) and (n_coef, 9) blocks), without
            # its overhead.
            v, g, h = _point_solid_jets(self._degree, *p.ravel().tolist(), derivatives)
            out = [(c @ np.array(v).reshape(-1, 1)).reshape(batch)]
            if derivatives >= 1:
                out.append(np.dot(self._coefficient_row, np.array(g).T.copy()).reshape(*batch, 3))
            if derivatives >= 2:
                out.append(np.dot(self._coefficient_row, np.array(h).T.copy())
                           .reshape(*batch, 3, 3))
            return out[0] if derivatives == 0 else tuple(out)
        val, grad, hess = _solid_jets(self._degree, p.reshape(-1, 3), derivatives)
        # Contract over the coefficient axis (first in the kernel's points-last layout).
        out = [(c @ val).reshape(batch)]
        if derivatives >= 1:
            out.append(np.tensordot(c, grad, axes=1).T.reshape(*batch, 3))
        if derivatives >= 2:
            out.append(np.moveaxis(np.tensordot(c, hess, axes=1), -1, 0).reshape(*batch, 3, 3))
        return out[0] if derivatives == 0 else tuple(out)
