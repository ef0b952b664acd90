"""Kinematics of paper mode C: a flat part pushed over a surface by the pads' rims (SI units).

In mode C (paper §V: "the external cylindrical part of the fingerpads' surface can be pressed on
flat parts lying e.g. on a conveyor belt, and manipulate them in the plane by translations
and/or rotations, by combining equal or opposite angular velocities of the rotating
fingerpads", Fig. 11) the gripper points down at a part lying on a belt, the pads' common axis
horizontal, and both pads' rims press on the part's top face.  Each rim touches it along a
short line parallel to the axis, under the pad's centre.

**The contact frame M** is fixed in the world: origin halfway between the two contact lines'
centres, x along the pads' common axis from the lower pad's contact to the upper pad's, z up
(the part's top-face normal), y = z × x.  A pad turning by ``φ̇`` about the flange's z axis
(the lower pad's outward normal, +x_M: the gripper's convention for both pads) moves its rim's
lowest point at ``r φ̇`` along +y_M, with ``r`` the rim's rolling radius (from the pad's axis
to the part's top face: the pad's radius less the squeeze of its cover).

**No slip at both contacts.**  The part's planar velocity at the upper contact
``(+w/2, 0)`` must be ``(0, r φ̇_u)`` and at the lower one ``(-w/2, 0)`` ``(0, r φ̇_l)``,
with ``w`` the distance between the contact lines.  Writing the part's planar twist at M's
origin as ``(v_x, v_y, Ω)`` (velocity of the material point at the origin, angular rate about
z_M), the point at ``p`` moves at ``v + Ω ẑ × p``, so::

    v_x = 0,   v_y = r (φ̇_u + φ̇_l) / 2,   Ω = r (φ̇_u - φ̇_l) / w.

Four equations in three unknowns, consistent: the x components of both contacts give the same
equation because the contacts lie on the x axis.  Equal rates translate the part along y_M;
opposite rates turn it about z_M through M's origin; any other pair turns it about the point
``x = (w/2) (φ̇_u + φ̇_l) / (φ̇_l - φ̇_u)`` on the axis.  Since the twist is constant in M, the
part's pose after a motion is the product of the exponentials of the increments, which do not
commute: the motion depends on the path of the two pad angles, not only on where they end.

A line contact cannot roll without slip while the part turns (the part's velocity along the
line varies, the rim's does not): the kinematics places each contact at its line's centre, and
the test against Drake (``tests/test_mode_c.py``) measures how well that holds.
"""

from __future__ import annotations

import math

import numpy as np

from drake_dxgrip.errors import RollingError


def rim_twist(rate_upper, rate_lower, rim_radius: float, contact_spacing: float):
    """The part's planar twist in the contact frame M for the pads' rates (no slip at both
    rims).

    Parameters
    ----------
    rate_upper, rate_lower : float or (n,) float
        The pads' angular rates about the flange's z axis (rad/s), or angle increments (rad).
    rim_radius : float
        ``r``: from a pad's axis to the part's top face (m).
    contact_spacing : float
        ``w``: between the two contact lines (m).

    Returns
    -------
    v_y : float or (n,) float
        Velocity along y_M of the part's material point at M's origin (m/s; m for increments).
        ``v_x`` is 0.
    omega : float or (n,) float
        Angular rate about z_M (rad/s; rad for increments).
    """
    _check_positive("rim radius (m)", rim_radius)
    _check_positive("contact spacing (m)", contact_spacing)
    u = np.asarray(rate_upper, float)
    lo = np.asarray(rate_lower, float)
    return (rim_radius * 0.5 * (u + lo))[()], (rim_radius * (u - lo) / contact_spacing)[()]


def rim_motion(pad_angles, rim_radius: float, contact_spacing: float, pose_start=(0.0, 0.0, 0.0)):
    """The part's planar pose in M along a sampled history of the pad angles.

    Between samples the angles are taken to change linearly (the twist is then constant and
    its exponential exact), so the result converges with the sampling of a smooth history and
    is exact for a piecewise-linear one.

    Parameters
    ----------
    pad_angles : (n, 2) float
        Upper and lower pad angles about the flange's z axis (rad), in time order.
    rim_radius, contact_spacing : float
        ``r`` and ``w`` (m), as for :func:`rim_twist`.
    pose_start : (3,) float
        The part's planar pose ``(x, y, θ)`` in M at the first sample (m, m, rad): the position
        of its reference point and its angle about z_M.

    Returns
    -------
    (n, 3) float
        The planar pose ``(x, y, θ)`` in M at every sample.

    Raises
    ------
    RollingError
        For a history that is not ``(n, 2)`` with ``n >= 1`` finite values, or a radius or
        spacing that is not a positive length.
    """
    angles = np.asarray(pad_angles, float)
    if angles.ndim != 2 or angles.shape[1] != 2 or len(angles) == 0:
        raise RollingError(f"pad angles must be an (n, 2) array of upper and lower angles "
                          f"(rad), got shape {angles.shape}")
    if not np.all(np.isfinite(angles)):
        raise RollingError("pad angles must be finite")
    v_y, omega = rim_twist(*np.diff(angles, axis=0).T, rim_radius, contact_spacing)
    poses = np.empty((len(angles), 3))
    poses[0] = np.asarray(pose_start, float)
    x, y, theta = poses[0]
    for k, (dv, dth) in enumerate(zip(np.atleast_1d(v_y), np.atleast_1d(omega)), start=1):
        # exp of the twist (v = (0, dv) at the origin, rotation dth) applied to the point:
        # a rotation by dth about the twist's fixed point (-dv/dth, 0), or a translation.
        if abs(dth) > 1e-12:
            cx = -dv / dth
            c, s = math.cos(dth), math.sin(dth)
            x, y = cx + c * (x - cx) - s * y, s * (x - cx) + c * y
        else:
            y += dv
        theta += dth
        poses[k] = x, y, theta
    return poses


def _check_positive(name: str, value) -> None:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise RollingError(f"{name} must be a positive length, got {value!r}")
