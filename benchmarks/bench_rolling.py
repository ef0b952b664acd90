"""Speed and accuracy of the rolling kinematics and geodesics (the planner's inner loop).

Run:  python benchmarks/bench_rolling.py [--repeats N] [--geodesics N]

Prints two tables, every figure measured in this run, side by side:

1. Rolling an ellipsoid (0.15, 0.12, 0.08) m along 1 m of seeded random polyline (20
   segments), with the project's vectorised DOP853 driver at several tolerances and, as peers,
   scipy's ``solve_ivp`` (DOP853) on the same chart ODE and an independent SE(3) rigid-body
   integration (support-point contact, ``solve_ivp``).  Errors are against a reference run at
   rtol 1e-13.
2. 10^4 geodesics of 5 cm on the same ellipsoid from random points in random directions:
   the vectorised batch against one-at-a-time calls and scipy ``solve_ivp`` per geodesic
   (those two on a subset, scaled to 10^4 and marked so).  Errors against a batch run at
   rtol 1e-13, and on a sphere against great circles (closed form).

Times are medians over ``--repeats`` runs; ratios are of medians from this run.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from scipy.integrate import solve_ivp

from drake_dxgrip.geometry import Ellipsoid, Sphere, geodesic, geodesics
from drake_dxgrip.geometry.geodesics import _geodesic_rhs
from drake_dxgrip.geometry.rotations import skew
from drake_dxgrip.rolling import contact_rates, resting_pose, roll_on_plane, state_from_pose

AXES = (0.15, 0.12, 0.08)


def median_time(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def random_polyline(seed, length=1.0, segments=20):
    rng = np.random.default_rng(seed)
    headings = np.cumsum(rng.uniform(-1.5, 1.5, segments))
    steps = (length / segments) * np.column_stack([np.cos(headings), np.sin(headings)])
    return np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])


def pose_error(X_a, X_b):
    rot = RotationMatrix(X_a.rotation().matrix().T @ X_b.rotation().matrix())
    return (np.linalg.norm(X_a.translation() - X_b.translation()), rot.ToAngleAxis().angle())


def roll_scipy_chart(surface, X_PO, path, rtol, atol):
    """The same chart ODE, integrated with scipy's solve_ivp (DOP853), chart switches by
    terminal events."""
    from drake_dxgrip.geometry.charts import SWITCH_ELEVATION
    from drake_dxgrip.rolling import RollingState, _convert, change_chart, pose_from_state

    state = state_from_pose(surface, X_PO)
    convert = _convert(surface)
    chart, y = state.chart, np.concatenate([state.u, [state.psi]])
    for i in range(1, len(path)):
        seg = path[i] - path[i - 1]
        length = np.linalg.norm(seg)
        v = (seg / length)[None]
        s0 = 0.0
        while s0 < length:

            def f(s, yy, chart=chart, v=v[0]):
                du, dpsi = contact_rates(surface, RollingState(chart, yy[:2], v, yy[2]), v)
                return np.array([du[0], du[1], dpsi])

            def near_pole(s, yy):
                return abs(yy[1]) - SWITCH_ELEVATION

            near_pole.terminal = True
            near_pole.direction = 1
            sol = solve_ivp(f, (s0, length), y, method="DOP853", rtol=rtol, atol=atol,
                            events=near_pole)
            y, s0 = sol.y[:, -1], sol.t[-1]
            if sol.status == 1:
                d = surface.charts[chart].direction(y[0], y[1])
                target = int(np.argmin([abs(c.polar_axis_O @ d) for c in surface.charts]))
                y = convert(y[None], None, chart, target)[0]
                chart = target
    final = RollingState(chart, y[:2], path[-1], y[2])
    return pose_from_state(surface, change_chart(surface, final, chart))


def roll_se3(semi_axes, X_PO, path, rtol, atol):
    """Independent rigid-body model: rotation + position, support-point contact, no slip, no
    spin (the model of tests/test_rolling_se3.py, condensed)."""
    A2 = np.asarray(semi_axes) ** 2
    R = X_PO.rotation().matrix().copy()
    p = X_PO.translation().copy()

    def support(w):
        a2w = A2 * w
        h = np.sqrt(w @ a2w)
        return a2w / h, (np.diag(A2) - np.outer(a2w, a2w) / h**2) / h

    for i in range(1, len(path)):
        seg = path[i] - path[i - 1]
        length = np.linalg.norm(seg)
        v = seg / length

        def f(s, y, v=v):
            R, _ = y[:9].reshape(3, 3), y[9:]
            w_O = R.T @ [0, 0, -1.0]
            c_O, J = support(w_O)
            # contact velocity in P for omega = (wx, wy, 0): R J (w_O x R^T omega)... linear
            M = R @ J @ skew(w_O) @ R.T  # c_dot_P = M @ omega  (from w_dot = -omega_O x w)
            omega_xy = np.linalg.solve(M[:2, :2], v)
            omega = np.array([omega_xy[0], omega_xy[1], 0.0])
            R_dot = skew(omega) @ R
            p_dot = -np.cross(omega, R @ c_O)
            return np.concatenate([R_dot.ravel(), p_dot])

        sol = solve_ivp(f, (0, length), np.concatenate([R.ravel(), p]), method="DOP853",
                        rtol=rtol, atol=atol)
        R, p = sol.y[:9, -1].reshape(3, 3), sol.y[9:, -1]
    U, _, Vt = np.linalg.svd(R)
    return RigidTransform(RotationMatrix(U @ Vt), p)


def rolling_table(repeats):
    surface = Ellipsoid(*AXES)
    X_PO = resting_pose(surface, (0.0, 0.0), RotationMatrix(RollPitchYaw([0.4, -0.7, 0.3])))
    path = random_polyline(1)
    reference = roll_on_plane(surface, X_PO, path, rtol=1e-13, atol=1e-15).X_PO
    rows = []
    for rtol in (1e-8, 1e-10, 1e-11):
        t, r = median_time(lambda rtol=rtol: roll_on_plane(surface, X_PO, path, rtol=rtol,
                                                           atol=rtol * 0.1), repeats)
        rows.append((f"dxgrip roll_on_plane DOP853 rtol={rtol:g}", t, *pose_error(r.X_PO,
                                                                                   reference)))
    t, X = median_time(lambda: roll_scipy_chart(surface, X_PO, path, 1e-11, 1e-12), repeats)
    rows.append(("peer: scipy solve_ivp DOP853, same ODE, rtol=1e-11", t, *pose_error(X,
                                                                                  reference)))
    t, X = median_time(lambda: roll_se3(AXES, X_PO, path, 1e-11, 1e-13), repeats)
    rows.append(("peer: SE(3) rigid body, solve_ivp rtol=1e-11", t, *pose_error(X, reference)))
    base = rows[2][1]
    print("\nRolling an ellipsoid", AXES, "m along 1 m of random polyline (20 segments)")
    print(f"{'method':<56} {'median s':>9} {'vs rtol=1e-11':>13} {'pos err m':>10} "
          f"{'rot err rad':>11}")
    for name, t, ep, er in rows:
        print(f"{name:<56} {t:9.4f} {t / base:12.2f}x {ep:10.2e} {er:11.2e}")


def geodesic_table(repeats, n):
    surface = Ellipsoid(*AXES)
    rng = np.random.default_rng(7)
    starts = surface.point_in_direction(rng.standard_normal((n, 3)))
    directions = rng.standard_normal((n, 3))
    reference, _ = geodesics(surface, starts, directions, 0.05, rtol=1e-13, atol=1e-15)
    t_batch, (ends, _) = median_time(lambda: geodesics(surface, starts, directions, 0.05),
                                     repeats)
    err_batch = np.linalg.norm(ends - reference, axis=1).max()
    k = min(n, 200)

    def one_by_one():
        out = []
        for i in range(k):
            geo = surface.geometry_at(starts[i])
            t = directions[i] - (directions[i] @ geo.normal) * geo.normal
            out.append(geodesic(surface, starts[i], t, 0.05).points_O[-1])
        return np.array(out)

    t_single, ends_single = median_time(one_by_one, max(1, repeats // 2))
    err_single = np.linalg.norm(ends_single - reference[:k], axis=1).max()
    rhs = _geodesic_rhs(surface)

    def scipy_each():
        out = []
        for i in range(k):
            c = surface.locate(starts[i])
            geo = surface.local_geometry(c.chart, c.u[:1], c.u[1:])
            t = directions[i] - (directions[i] @ geo.normal[0]) * geo.normal[0]
            t /= np.linalg.norm(t)
            from drake_dxgrip.geometry import tangent_coordinates

            du = tangent_coordinates(geo, t[None])[0]
            sol = solve_ivp(lambda s, y, ch=c.chart: rhs(ch, None, y[None])[0], (0, 0.05),
                            np.concatenate([c.u, du, [0, 1]]), method="DOP853", rtol=1e-11,
                            atol=1e-13)
            out.append(surface.point(c.chart, *sol.y[:2, -1]))
        return np.array(out)

    t_scipy, ends_scipy = median_time(scipy_each, max(1, repeats // 2))
    err_scipy = np.linalg.norm(ends_scipy - reference[:k], axis=1).max()
    # Closed form on a sphere.
    r = 0.1
    sphere = Sphere(r)
    p0 = sphere.point_in_direction(starts)
    t0 = np.cross(p0, directions)
    t0 /= np.linalg.norm(t0, axis=1, keepdims=True)
    ends_sphere, _ = geodesics(sphere, p0, t0, 0.05)
    exact = np.cos(0.05 / r) * p0 + r * np.sin(0.05 / r) * t0
    err_sphere = np.linalg.norm(ends_sphere - exact, axis=1).max()
    scale = n / k
    print(f"\n{n} geodesics of 5 cm (ellipsoid {AXES} m; errors: max end-point distance)")
    print(f"{'method':<52} {'median s':>10} {'per geodesic':>13} {'vs batch':>9} "
          f"{'max err m':>10}")
    rows = [
        ("dxgrip geodesics() vectorised batch", t_batch, err_batch),
        (f"dxgrip geodesic() one at a time (x{scale:g} from {k})", t_single * scale,
         err_single),
        (f"peer: scipy solve_ivp DOP853 each (x{scale:g} from {k})", t_scipy * scale,
         err_scipy),
    ]
    for name, t, e in rows:
        print(f"{name:<52} {t:10.3f} {t / n * 1e6:10.1f} us {t / t_batch:8.1f}x {e:10.2e}")
    print(f"{'batch on a sphere r=0.1 vs great circles':<52} {'':>10} {'':>13} {'':>9} "
          f"{err_sphere:10.2e}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--geodesics", type=int, default=10_000)
    args = parser.parse_args()
    rolling_table(args.repeats)
    geodesic_table(args.repeats, args.geodesics)


if __name__ == "__main__":
    main()
