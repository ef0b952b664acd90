"""``dxgrip demo``: rolling an ellipsoid on a plane, with the figures that show it is right.

The paper's object (an ellipsoid with principal axes 30, 30 and 20 cm) is

1. rolled along a straight segment: its contact traces the geodesic of the same length;
2. rolled around a geodesic quadrilateral: it comes back to the same contact point, turned by
   the holonomy ``delta psi = integral of K dA = 2 pi - sum of turning angles``;
3. rolled along a seeded random polyline of 1 m: the reorientation that rolling alone gives;
4. planned through the paper's corridor (55 cm wide, 25 cm high) to a goal 1 m away, turned a
   quarter turn and tilted 20 degrees, to 1 % tolerance -- then the plan's plane path is rolled
   to check where it really ends;
5. rolled between the pads of the simulated DxGrip-II (Drake, hydroelastic contact): the
   sphere's rotation against the kinematics' d / (2 r), and the real-time rate.

The contact paths on the object and on the plane are plotted to a PNG.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix

from drake_dxgrip.geometry import Ellipsoid, geodesic
from drake_dxgrip.plotting import plot_contact_paths
from drake_dxgrip.rolling import (
    change_chart,
    geodesic_polygon_plane_path,
    resting_pose,
    roll_on_plane,
    state_from_pose,
)


@dataclass
class DemoSummary:
    """Figures printed by the demo (SI units)."""

    semi_axes_m: list
    geodesic_length_m: float
    geodesic_end_error_m: float
    loop_perimeter_m: float
    loop_holonomy_rad: float
    loop_gauss_bonnet_rad: float
    loop_closure_error_m: float
    random_path_length_m: float
    random_path_segments: int
    random_final_rpy_deg: list
    random_final_contact_m: list
    random_chart_switches: int
    random_roll_wall_time_s: float
    plan_time_s: float | None
    plan_moves: int | None
    plan_move_bound: int | None
    plan_rolled_length_m: float | None
    plan_position_error_m: float | None
    plan_angle_error_deg: float | None
    station_realtime_rate: float | None
    station_roll_rad: float | None
    station_roll_expected_rad: float | None
    plot: str | None


def random_polyline(rng: np.random.Generator, length: float, segments: int) -> np.ndarray:
    """A polyline from the origin of ``segments`` equal segments in random directions."""
    headings = np.cumsum(rng.uniform(-1.2, 1.2, segments))
    steps = (length / segments) * np.column_stack([np.cos(headings), np.sin(headings)])
    return np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])


def run_demo(plot_path: str | None = "dxgrip_demo.png", seed: int = 0,
             plan: bool = True, simulate: bool = True) -> DemoSummary:
    """Run the rolling experiments and (``plan``) the corridor planning problem; write the
    plot unless ``plot_path`` is None."""
    surface = Ellipsoid(0.15, 0.15, 0.10)
    X_PO = resting_pose(surface, (0.0, 0.0), RotationMatrix(RollPitchYaw(0.3, -0.4, 0.2)))
    p_OC = X_PO.rotation().inverse().multiply(-X_PO.translation())

    # 1. A straight segment on the plane traces a geodesic on the object.
    length = 0.2
    straight = roll_on_plane(surface, X_PO, [[0.0, 0.0], [length, 0.0]])
    t_O = X_PO.rotation().inverse().multiply([1.0, 0.0, 0.0])
    g = geodesic(surface, p_OC, t_O, length)
    geodesic_error = float(np.linalg.norm(straight.contact_points_O[-1] - g.points_O[-1]))

    # 2. Around a geodesic quadrilateral: holonomy = integral of K dA.
    frame = surface.geometry_at(p_OC).gauss_frame
    corners = [p_OC]
    for angle, side in ((0.2, 0.08), (1.0, 0.11), (1.8, 0.08)):
        direction = np.cos(angle) * frame[:, 0] + np.sin(angle) * frame[:, 1]
        corners.append(geodesic(surface, p_OC, direction, side).points_O[-1])
    polygon = geodesic_polygon_plane_path(surface, X_PO, np.array(corners))
    loop = roll_on_plane(surface, X_PO, polygon.plane_path)
    start = state_from_pose(surface, X_PO)
    end = change_chart(surface, loop.final_state, start.chart)
    holonomy = float((end.psi - start.psi + np.pi) % (2 * np.pi) - np.pi)
    closure = float(np.linalg.norm(surface.point(end.chart, *end.u) - p_OC))

    # 3. A random polyline of 1 m.
    rng = np.random.default_rng(seed)
    path = random_polyline(rng, 1.0, 20)
    t0 = time.perf_counter()
    rolled = roll_on_plane(surface, X_PO, path)
    wall = time.perf_counter() - t0
    rpy = RollPitchYaw(rolled.X_PO.rotation()).vector()

    planned = _plan_corridor() if plan else None
    simulated = _roll_in_station() if simulate else None
    if plot_path is not None:
        plot_contact_paths(surface, [straight, loop, rolled],
                           ["geodesic", "quadrilateral", "random 1 m"], plot_path)
    return DemoSummary(
        semi_axes_m=surface.semi_axes.tolist(),
        geodesic_length_m=length,
        geodesic_end_error_m=geodesic_error,
        loop_perimeter_m=float(sum(s.length for s in polygon.sides)),
        loop_holonomy_rad=holonomy,
        loop_gauss_bonnet_rad=float(2 * np.pi - polygon.turning_angles.sum()),
        loop_closure_error_m=closure,
        random_path_length_m=1.0,
        random_path_segments=len(path) - 1,
        random_final_rpy_deg=np.rad2deg(rpy).round(4).tolist(),
        random_final_contact_m=rolled.final_state.x.round(6).tolist(),
        random_chart_switches=rolled.chart_switches,
        random_roll_wall_time_s=wall,
        **(planned or dict.fromkeys(
            ["plan_time_s", "plan_moves", "plan_move_bound", "plan_rolled_length_m",
             "plan_position_error_m", "plan_angle_error_deg"])),
        **(simulated or dict.fromkeys(
            ["station_realtime_rate", "station_roll_rad", "station_roll_expected_rad"])),
        plot=plot_path,
    )


def _plan_corridor() -> dict:
    """Plan the paper's corridor problem, then roll the plan to measure its real end."""
    from drake_dxgrip.planners.rolling_planner import plan_rolling
    from drake_dxgrip.planners.sampling import rotation_angle
    from drake_dxgrip.planners.scenario import load_named_scenario

    scenario = load_named_scenario("paper_corridor")
    surface = scenario.make_surface()
    goal = scenario.goal_pose(surface)
    plan = plan_rolling(surface, scenario.start_pose(surface), goal,
                        scenario.make_obstacles(surface),
                        position_tolerance=scenario.tolerance.position,
                        angle_tolerance=scenario.tolerance.angle_rad,
                        settings=scenario.planner)
    rolled = roll_on_plane(surface, plan.start_pose, plan.plane_path)
    contact = state_from_pose(surface, rolled.X_PO, resting_tolerance=1e-6).x
    return dict(
        plan_time_s=plan.planning_time_s,
        plan_moves=plan.moves,
        plan_move_bound=plan.move_bound,
        plan_rolled_length_m=plan.path_length_m,
        plan_position_error_m=float(np.linalg.norm(contact - scenario.goal.contact)),
        plan_angle_error_deg=float(np.degrees(rotation_angle(
            rolled.X_PO.rotation().matrix(), goal.rotation().matrix()))),
    )


def _roll_in_station() -> dict:
    """Simulate the station's roll_sphere scenario and compare with the kinematics."""
    from drake_dxgrip.runs import measure_roll
    from drake_dxgrip.scenario import load_named_station_scenario

    m = measure_roll(load_named_station_scenario("roll_sphere"))
    return dict(station_realtime_rate=m["realtime_rate"], station_roll_rad=m["rotation_rad"],
                station_roll_expected_rad=m["expected_rotation_rad"])


def format_summary(s: DemoSummary) -> str:
    """The summary as a table for the terminal."""
    rows = [
        ("object", f"ellipsoid, semi-axes {s.semi_axes_m} m"),
        ("geodesic -> straight line", f"{s.geodesic_length_m:.3f} m segment; contact vs "
                                      f"geodesic end {s.geodesic_end_error_m:.2e} m"),
        ("quadrilateral loop", f"perimeter {s.loop_perimeter_m:.4f} m; contact returns to "
                               f"{s.loop_closure_error_m:.2e} m"),
        ("  holonomy (rolled)", f"{s.loop_holonomy_rad:+.9f} rad"),
        ("  2 pi - sum of turns", f"{s.loop_gauss_bonnet_rad:+.9f} rad (Gauss-Bonnet)"),
        ("random polyline", f"{s.random_path_length_m:.2f} m in {s.random_path_segments} "
                            f"segments, {s.random_chart_switches} chart switches, "
                            f"{s.random_roll_wall_time_s * 1e3:.0f} ms"),
        ("  final roll-pitch-yaw", f"{s.random_final_rpy_deg} deg"),
        ("  final contact", f"{s.random_final_contact_m} m"),
    ]
    if s.plan_time_s is not None:
        rows += [
            ("corridor plan (1 %)", f"{s.plan_time_s:.2f} s: {s.plan_moves} moves (a-priori "
                                    f"bound {s.plan_move_bound}), "
                                    f"{s.plan_rolled_length_m:.1f} m of rolling"),
            ("  rolled end vs goal", f"{s.plan_position_error_m * 1e3:.3f} mm, "
                                     f"{s.plan_angle_error_deg:.4f} deg (tolerance 10 mm, "
                                     f"3.6 deg)"),
        ]
    if s.station_realtime_rate is not None:
        err = s.station_roll_rad / s.station_roll_expected_rad - 1
        rows += [
            ("DxGrip-II roll (Drake)", f"sphere turned {s.station_roll_rad:.4f} rad, kinematics "
                                       f"{s.station_roll_expected_rad:.4f} rad "
                                       f"({err * 100:+.2f} %)"),
            ("  real-time rate", f"{s.station_realtime_rate:.2f}x (hydroelastic contact)"),
        ]
    rows.append(("plot", s.plot or "(none)"))
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def summary_dict(s: DemoSummary) -> dict:
    return asdict(s)
