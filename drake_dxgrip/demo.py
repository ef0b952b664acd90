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

The contact paths on the object and on the plane are plotted to a PNG.  ``progress(done,
total, message)``, if given, follows the run (about 15 s, most of it rolling the 2,700-move
plan to check it and the Drake simulation).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix

from drake_dxgrip.geometry import Ellipsoid, geodesic
from drake_dxgrip.outputs import write_atomically
from drake_dxgrip.plotting import plot_contact_paths
from drake_dxgrip.rolling import (
    RollResult,
    change_chart,
    geodesic_polygon_plane_path,
    resting_pose,
    roll_from_state,
    roll_on_plane,
    state_from_pose,
)

#: Progress callbacks: ``progress(done, total, message)``.
Progress = Callable[[float, float, str], None]

#: The demo's phases and their rough shares of its run time (per cent, measured on a laptop
#: core: rolling 0.4 s, planning 2 s, rolling the plan 8 s, Drake 3-5 s, the plot 1-2 s), so
#: that its progress display moves at about an even pace.
PHASES = {"rolling": 3, "planning": 12, "checking the plan": 50, "Drake": 25, "plot": 10}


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
    plan_lower_bound_m: float | None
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


class PhaseProgress:
    """The progress of a run of several phases, ``progress(done, 100, message)``, from each
    phase's own fraction: ``phases(name, fraction, message)``, or ``phases.within(name)`` as
    the callback of the work inside a phase.  ``shares`` maps the phases, in order, to their
    shares of the bar (rough shares of the run time)."""

    def __init__(self, progress: Progress | None, shares: dict):
        self.progress = progress
        total = sum(shares.values())
        self.start, at = {}, 0.0
        for name, share in shares.items():
            self.start[name] = (100.0 * at / total, 100.0 * share / total)
            at += share

    def __call__(self, phase: str, fraction: float, message: str) -> None:
        if self.progress is not None and phase in self.start:
            start, share = self.start[phase]
            self.progress(start + share * min(max(fraction, 0.0), 1.0), 100.0,
                          f"{phase}: {message}")

    def within(self, phase: str) -> Progress:
        """A ``progress(done, total, message)`` callback for the work inside ``phase``."""
        return lambda done, total, message="": self(phase, done / total if total else 1.0,
                                                    message)


def roll_with_progress(surface, X_PO, plane_path, progress: Progress | None = None, *,
                       chunks: int = 40) -> RollResult:
    """:func:`~drake_dxgrip.rolling.roll_on_plane`, in up to ``chunks`` runs of moves, each
    rolled from where the one before ended, with ``progress(moves rolled, moves, message)``
    after each: the same motion (each segment is integrated on its own either way; only the
    integrator's first step size in a chunk differs, within its tolerance)."""
    path = np.asarray(plane_path, float)
    moves = len(path) - 1
    if progress is None or moves < 2 * chunks:
        return roll_on_plane(surface, X_PO, path)
    edges = np.unique(np.linspace(0, moves, chunks + 1).round().astype(int))
    parts = [roll_on_plane(surface, X_PO, path[: edges[1] + 1])]
    progress(edges[1], moves, f"{edges[1]}/{moves} moves")
    for a, b in zip(edges[1:-1], edges[2:]):
        parts.append(roll_from_state(surface, parts[-1].final_state, path[a: b + 1]))
        progress(b, moves, f"{b}/{moves} moves")
    offsets = np.cumsum([0.0] + [p.s[-1] for p in parts[:-1]])
    # A chunk's first state and history sample are where the chunk before it ended.
    rest = [slice(0, None)] + [slice(1, None)] * (len(parts) - 1)
    return RollResult(
        surface=surface, plane_path=path, X_PO=parts[-1].X_PO,
        states=[st for p, k in zip(parts, rest) for st in p.states[k]],
        s=np.concatenate([p.s[k] + o for p, k, o in zip(parts, rest, offsets)]),
        chart=np.concatenate([p.chart[k] for p, k in zip(parts, rest)]),
        u=np.concatenate([p.u[k] for p, k in zip(parts, rest)]),
        x=np.concatenate([p.x[k] for p, k in zip(parts, rest)]),
        psi=np.concatenate([p.psi[k] for p, k in zip(parts, rest)]),
        chart_switches=sum(p.chart_switches for p in parts))


def run_demo(plot_path: str | None = "dxgrip_demo.png", seed: int = 0,
             plan: bool = True, simulate: bool = True,
             progress: Progress | None = None,
             write: Callable[[str, Callable], object] | None = None) -> DemoSummary:
    """Run the rolling experiments, (``plan``) the corridor planning problem and
    (``simulate``) the roll in Drake; write the plot unless ``plot_path`` is None.
    ``progress(done, 100, message)`` follows the run.  ``write(path, writer)`` writes the
    plot file (default :func:`~drake_dxgrip.outputs.write_atomically`, which raises if it
    fails); the command line passes one that says why it failed and returns False, and the
    summary's ``plot`` is then None."""
    phases = PhaseProgress(progress, {name: PHASES[name] for name, on in (
        ("rolling", True), ("planning", plan), ("checking the plan", plan),
        ("Drake", simulate), ("plot", plot_path is not None)) if on})
    phases("rolling", 0.0, "a geodesic")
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
    phases("rolling", 0.3, "a geodesic quadrilateral")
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
    phases("rolling", 0.6, "a random polyline")
    rng = np.random.default_rng(seed)
    path = random_polyline(rng, 1.0, 20)
    t0 = time.perf_counter()
    rolled = roll_on_plane(surface, X_PO, path)
    wall = time.perf_counter() - t0
    rpy = RollPitchYaw(rolled.X_PO.rotation()).vector()

    phases("rolling", 1.0, "done")
    planned = _plan_corridor(phases) if plan else None
    if simulate:
        phases("Drake", 0.0, "a sphere rolled between the pads")
    simulated = _roll_in_station() if simulate else None
    if simulate:
        phases("Drake", 1.0, "done")
    if plot_path is not None:
        phases("plot", 0.0, plot_path)
        written = (write or write_atomically)(plot_path, lambda p: plot_contact_paths(
            surface, [straight, loop, rolled], ["geodesic", "quadrilateral", "random 1 m"], p,
            title="the paper's ellipsoid (semi-axes 0.15, 0.15, 0.10 m) rolled on a plane"))
        if written is False:
            plot_path = None
        phases("plot", 1.0, plot_path or "not written")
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
             "plan_lower_bound_m", "plan_position_error_m", "plan_angle_error_deg"])),
        **(simulated or dict.fromkeys(
            ["station_realtime_rate", "station_roll_rad", "station_roll_expected_rad"])),
        plot=plot_path,
    )


def _plan_corridor(phases: PhaseProgress) -> dict:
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
                        settings=scenario.planner, progress=phases.within("planning"))
    rolled = roll_with_progress(surface, plan.start_pose, plan.plane_path,
                                progress=phases.within("checking the plan"))
    contact = state_from_pose(surface, rolled.X_PO, resting_tolerance=1e-6).x
    return dict(
        plan_time_s=plan.planning_time_s,
        plan_moves=plan.moves,
        plan_move_bound=plan.move_bound,
        plan_rolled_length_m=plan.rolling_length_m,
        plan_lower_bound_m=plan.lower_bound_m,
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
                                    f"{s.plan_rolled_length_m:.1f} m of rolling (lower "
                                    f"bound {s.plan_lower_bound_m:.3f} m)"),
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
