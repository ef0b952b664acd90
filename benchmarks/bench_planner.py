"""The planning problems, timed, both methods, with OMPL's control-based planners as peers.

Run:  python benchmarks/bench_planner.py [--repeats N] [--peer-budget S] [--problems A,B]
          [--optimisation-time S] [--plot length_vs_time.png] [--pad-goals N] [--room]
          [--ceiling-bound 64x20,128x40,256x80]

Problem (paper_corridor, models/scenarios/planning.yaml): an ellipsoid with principal axes
30, 30 and 20 cm in a corridor 55 cm wide and 25 cm high; start upright with its contact at the
origin, goal 1 m along the corridor turned a quarter turn about the vertical and tilted 20 degrees
(roll-pitch-yaw (0, 20, 90) degrees) -- translation and reorientation, with the tilt limited
to about 42 degrees by the ceiling.  Tolerances: 1 % and 0.1 % of each component's range
(1 m of corridor: 10 mm / 1 mm; a full turn: 3.6 / 0.36 degrees).

Problem pad_reorient (same file): an ellipsoid with semi-axes 30, 25 and 22 mm turned
(90, 0, 30) degrees inside a disk of 18 mm radius (one pad of DxGrip-II), back at its centre;
1 mm / 1 degree.

Rows: the project's planner, ``planner.method`` local-local and direct (median planning
time over ``--repeats`` runs; the plane path is then rolled from the start pose to measure
the real final error and check free space); for direct, the first feasible plan and the plan
after ``--optimisation-time`` seconds of shortening (objective ``shortest``), with the rolled
length against planning time printed (and drawn with ``--plot``); a generalisation table,
``pad_reorient`` with ``--pad-goals`` random goals (seeded; medians and worst cases); and
with ``--room``, the direct plans' length against the room of the constraint they press
against (the corridor's ceiling, which caps the tilt, and the pad's disk), with the ceiling's
lower bound beside the corridor's; the corridor's ceiling bound
(:mod:`planners.length_bound`) on the meshes of ``--ceiling-bound``; and
OMPL's RRT, EST and KPIECE1 (``ompl.control``) with the rolling kinematics as their state
propagator, the same validity checker and tolerance, and a time budget of ``--peer-budget``
seconds (default 10 s, at least ten times the planner's time).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from drake_dxgrip.planners.length_bound import ceiling_length_bound  # noqa: E402
from drake_dxgrip.planners.rolling_planner import (  # noqa: E402
    PlannerSettings,
    plan_rolling,
    rolling_lower_bound,
)
from drake_dxgrip.planners.sampling import rotation_angle  # noqa: E402
from drake_dxgrip.planners.scenario import load_scenario  # noqa: E402
from ompl_control_peer import solve_with_ompl_control  # noqa: E402

from drake_dxgrip.errors import PlanningError  # noqa: E402
from drake_dxgrip.rolling import resting_pose, roll_on_plane, state_from_pose  # noqa: E402

SCENARIO = ROOT / "models" / "scenarios" / "planning.yaml"
TOLERANCES = {"1 %": (0.01, np.radians(3.6)), "0.1 %": (0.001, np.radians(0.36))}


def _measure(scenario, surface, obstacles, tol, start_pose, path):
    """Roll ``path`` from ``start_pose`` (the default, tighter integration): the real final
    error and whether every sample is in free space."""
    rolled = roll_on_plane(surface, start_pose, path)
    contact = state_from_pose(surface, rolled.X_PO, resting_tolerance=1e-6).x
    e_p = float(np.linalg.norm(contact - np.asarray(scenario.goal.contact)))
    e_a = rotation_angle(rolled.X_PO.rotation().matrix(),
                         scenario.goal_pose(surface).rotation().matrix())
    free = all(obstacles.is_free_Rp(X.rotation().matrix(), X.translation(), xy)
               for X, xy in zip(rolled.poses(), rolled.x))
    return {"solved": e_p <= tol[0] and e_a <= tol[1] and free, "position_error_m": e_p,
            "angle_error_rad": e_a, "moves": len(path) - 1,
            "rolled_m": float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()),
            "free": free, "path": np.asarray(path)}


def ours(scenario, surface, obstacles, tol, repeats, method="local_local",
         optimisation_time=0.0):
    """Rows of the project's planner: ``[(label, row)]`` (for ``direct`` with an
    ``optimisation_time``, the first feasible plan and the shortened one) and the length
    history of the last run."""
    times, plan = [], None
    objective = None if method != "direct" else (
        "shortest" if optimisation_time > 0 else "feasible")
    for _ in range(repeats):
        t0 = time.perf_counter()
        try:
            plan = plan_rolling(surface, scenario.start_pose(surface),
                                scenario.goal_pose(surface), obstacles,
                                position_tolerance=tol[0], angle_tolerance=tol[1],
                                settings=PlannerSettings(
                                    time_limit=120.0, method=method, objective=objective,
                                    optimisation_time_limit=optimisation_time))
        except PlanningError as exc:
            failure = {"time_s": time.perf_counter() - t0, "solved": False,
                       "failure": str(exc)}
            return [(f"dxgrip {method.replace('_', '-')}", failure)], []
        times.append((plan.length_history[0][0] if plan.length_history else
                      plan.planning_time_s, plan.planning_time_s))
    final = _measure(scenario, surface, obstacles, tol, plan.start_pose, plan.plane_path)
    final.update(time_s=statistics.median(t for _, t in times), bound=plan.move_bound,
                 lower_bound_m=plan.lower_bound_m)
    if method != "direct":
        return [("dxgrip local-local", final)], plan.length_history
    rows = []
    if plan.initial_plane_path is not None:
        first = _measure(scenario, surface, obstacles, tol, plan.start_pose,
                         plan.initial_plane_path)
        first.update(time_s=statistics.median(t for t, _ in times))
        rows.append(("dxgrip direct, feasible", first))
        rows.append((f"  + shortening {optimisation_time:g} s", final))
    else:
        rows.append(("dxgrip direct, feasible", final))
    return rows, plan.length_history


PROBLEMS = {  # scenario: (tolerances, xy bounds of the OMPL peers' state space)
    "paper_corridor": (TOLERANCES, ((-0.5, -0.275), (1.5, 0.275))),
    "pad_reorient": ({"1 mm/1 deg": (0.001, np.radians(1.0))},
                     ((-0.018, -0.018), (0.018, 0.018))),
}


def _row(name, planner, r, lower_bound):
    if "failure" in r:
        return (f"{name:<10} {planner:<24} {r['time_s']:8.3f} {'False':>7}  failed: "
                f"{r['failure'][:70]}")
    return (f"{name:<10} {planner:<24} {r['time_s']:8.3f} {str(r['solved']):>7} "
            f"{r['position_error_m'] * 1e3:11.3f} {np.degrees(r['angle_error_rad']):12.4f} "
            f"{r['moves']:7d} {r.get('bound', ''):>7} {r['rolled_m']:9.2f} {lower_bound:14.3f}")


def _print_header(header):
    """A table's header line and its rule."""
    print(header)
    print("-" * len(header))


def _problem(name, text=None):
    """The named scenario of ``planning.yaml`` (``text`` merged over it), its surface and its
    obstacles."""
    scenario = load_scenario(SCENARIO, scenario_name=name, text=text)
    surface = scenario.make_surface()
    return scenario, surface, scenario.make_obstacles(surface)


def random_pad_goals(count, seed=0, smallest_turn_deg=60.0):
    """``count`` goal orientations (roll-pitch-yaw, degrees) for ``pad_reorient``, drawn
    uniformly (seeded) among turns of at least ``smallest_turn_deg``."""
    from pydrake.math import RotationMatrix
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    goals = []
    while len(goals) < count:
        R = Rotation.random(random_state=rng).as_matrix()
        if rotation_angle(np.eye(3), R) >= np.radians(smallest_turn_deg):
            goals.append(np.degrees(RotationMatrix(R).ToRollPitchYaw().vector()).round(3))
    return goals


def pad_goal_sweep(count, optimisation_time):
    """``pad_reorient`` with random goals (:func:`random_pad_goals`): per goal the first
    feasible plan and the shortened one, then medians and worst cases."""
    tol = (0.001, np.radians(1.0))
    print(f"\npad_reorient with {count} random goals (turns >= 60 deg, seed 0), direct method, "
          f"{optimisation_time:g} s of shortening:")
    header = (f"{'goal rpy deg':<26} {'turn deg':>8} {'feasible s':>10} {'m':>7} "
              f"{'shortened s':>11} {'m':>7} {'solved':>7}")
    _print_header(header)
    rows = []
    for rpy in random_pad_goals(count):
        scenario, surface, obstacles = _problem(
            "pad_reorient", f"goal: {{contact: [0, 0], rpy_deg: {rpy.tolist()}}}")
        turn = np.degrees(rotation_angle(np.eye(3),
                                         scenario.goal_pose(surface).rotation().matrix()))
        found, history = ours(scenario, surface, obstacles, tol, 1, "direct", optimisation_time)
        if "failure" in found[0][1]:
            print(f"{str(rpy.tolist()):<26} {turn:8.1f}  failed after {found[0][1]['time_s']:.1f}"
                  f" s: {found[0][1]['failure'][:80]}")
            rows.append(None)
            continue
        first, last = found[0][1], found[-1][1]
        rows.append((first["time_s"], first["rolled_m"], last["time_s"], last["rolled_m"]))
        print(f"{str(rpy.tolist()):<26} {turn:8.1f} {first['time_s']:10.2f} "
              f"{first['rolled_m']:7.3f} {last['time_s']:11.2f} {last['rolled_m']:7.3f} "
              f"{str(first['solved'] and last['solved']):>7}")
    done = np.array([r for r in rows if r is not None])
    if len(done):
        med, worst = np.median(done, axis=0), done.max(axis=0)
        print(f"{'median':<26} {'':>8} {med[0]:10.2f} {med[1]:7.3f} {med[2]:11.2f} {med[3]:7.3f}")
        print(f"{'worst':<26} {'':>8} {worst[0]:10.2f} {worst[1]:7.3f} {worst[2]:11.2f} "
              f"{worst[3]:7.3f}")
    print(f"planned {len(done)} of {len(rows)} goals")


#: The room scan (``--room``): the corridor's ceiling heights (m) and the pad's disk radii (m).
ROOM = {"paper_corridor": ("ceiling", [0.25, 0.26, 0.28, 0.30]),
        "pad_reorient": ("disk radius", [0.018, 0.022, 0.027, 0.035])}


def room_scan(optimisation_time):
    """What sets the direct plans' length: each problem again with more room where its plan
    presses (the corridor's ceiling, which caps the tilt; the pad's disk), and the share of
    the plan's rolling within 2 mm of that constraint."""
    print(f"\nthe direct plans' length against the room of their binding constraint "
          f"({optimisation_time:g} s of shortening):")
    header = (f"{'problem':<16} {'constraint':<12} {'m':>6} {'feasible m':>10} "
              f"{'shortened m':>11} {'time s':>7} {'within 2 mm':>11} {'bound m':>8}")
    _print_header(header)
    for problem, (what, values) in ROOM.items():
        for value in values:
            text = (f"obstacles: {{corridor: {{width: 0.55, height: {value}}}}}"
                    if problem == "paper_corridor" else
                    f"obstacles: {{workspace: {{center: [0, 0], radius: {value}}}}}")
            scenario, surface, obstacles = _problem(problem, text)
            tol = (scenario.tolerance.position, scenario.tolerance.angle_rad)
            (_, first), *rest = ours(scenario, surface, obstacles, tol, 1, "direct",
                                     optimisation_time)[0]
            if "failure" in first:
                print(f"{problem:<16} {what:<12} {value:6.3f}  failed: {first['failure'][:60]}")
                continue
            last = rest[-1][1] if rest else first
            share = _share_near(scenario, surface, obstacles, last["path"], problem, value)
            try:  # the ceiling's bound (128 x 40 mesh); none for the disk, or no cap
                bound = (f"{_ceiling_bound(scenario, surface, value, (128, 40), tol).length_m:8.3f}"
                         if problem == "paper_corridor" else "")
            except PlanningError:
                bound = f"{'no cap':>8}"
            print(f"{problem:<16} {what:<12} {value:6.3f} {first['rolled_m']:10.3f} "
                  f"{last['rolled_m']:11.3f} {last['time_s']:7.1f} {share:11.2f} {bound}")


def _ceiling_bound(scenario, surface, height, mesh, tolerance=(0.0, 0.0)):
    """:func:`ceiling_length_bound` of a corridor scenario under a ceiling at ``height``, for
    plans that end within ``tolerance`` (metres, radians) of its goal."""
    return ceiling_length_bound(
        surface, height, scenario.start_pose(surface).rotation().matrix(),
        scenario.goal_pose(surface).rotation().matrix(),
        np.subtract(scenario.goal.contact, scenario.start.contact),
        position_tolerance=tolerance[0], angle_tolerance=tolerance[1], sectors=mesh[0],
        rings=mesh[1])


def ceiling_bound_table(meshes):
    """The corridor's ceiling bound (planners.length_bound) on nested meshes, for the goal
    exactly and within each tolerance: it rises as the mesh is refined, and every value is a
    lower bound on the rolling of any plan that ends there."""
    scenario, surface, obstacles = _problem("paper_corridor")
    height = obstacles.corridor.height
    print(f"\npaper_corridor: lower bound on the rolling from the ceiling at {height:g} m "
          "(calibration on a polar mesh of the tilt cap), metres:")
    columns = {"exact": (0.0, 0.0), **TOLERANCES}
    _print_header(f"{'mesh':<10} {'triangles':>9} {'m per m':>8} "
                  + " ".join(f"{name:>8}" for name in columns) + f" {'time s':>7}")
    for mesh in meshes:
        t0 = time.perf_counter()
        bounds = [_ceiling_bound(scenario, surface, height, mesh, tol)
                  for tol in columns.values()]
        print(f"{f'{mesh[0]}x{mesh[1]}':<10} {bounds[0].triangles:9d} "
              f"{bounds[0].metres_per_metre:8.3f} "
              + " ".join(f"{b.length_m:8.3f}" for b in bounds)
              + f" {time.perf_counter() - t0:7.1f}")


def _share_near(scenario, surface, obstacles, path, problem, value, within=2e-3):
    """The share of ``path``'s rolling with the object within ``within`` metres of the
    ceiling (corridor) or with the contact within it of the disk's edge (pad)."""
    rolled = roll_on_plane(surface, scenario.start_pose(surface), path)
    if problem == "paper_corridor":
        gap = np.array([obstacles.signed_distances_Rp(X.rotation().matrix(),
                                                      X.translation())["ceiling"]
                        for X in rolled.poses()])
    else:
        gap = value - np.linalg.norm(rolled.x, axis=1)
    ds = np.diff(rolled.s)
    return float(ds[gap[1:] < within].sum() / rolled.s[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--peer-budget", type=float, default=10.0)
    parser.add_argument("--peers", default="RRT,EST,KPIECE1")
    parser.add_argument("--problems", default=",".join(PROBLEMS))
    parser.add_argument("--optimisation-time", type=float, default=30.0,
                        help="the direct method's shortening budget, seconds (0: none)")
    parser.add_argument("--plot", type=Path, default=None,
                        help="write the rolled length against planning time to this image")
    parser.add_argument("--pad-goals", type=int, default=6,
                        help="random pad_reorient goals of the generalisation table (0: none)")
    parser.add_argument("--room", action="store_true",
                        help="also the plans' length against the room of the constraint "
                             "they press against (corridor ceiling, pad disk)")
    parser.add_argument("--ceiling-bound", default="64x20,128x40,256x80",
                        help="meshes (sectors x rings) of the corridor's ceiling bound table "
                             "('' for none; 512x160 takes about 10 min)")
    args = parser.parse_args()
    if args.ceiling_bound:
        ceiling_bound_table([tuple(int(n) for n in m.split("x"))
                             for m in args.ceiling_bound.split(",")])
    histories = {}
    for problem in filter(None, args.problems.split(",")):
        tolerances, bounds = PROBLEMS[problem]
        scenario, surface, obstacles = _problem(problem)

        def is_valid(p_xy, R, surface=surface, obstacles=obstacles):
            X = resting_pose(surface, p_xy, R)
            return obstacles.is_free_Rp(X.rotation().matrix(), X.translation(), p_xy)

        lower_bound = rolling_lower_bound(surface, scenario.start_pose(surface),
                                          scenario.goal_pose(surface))
        print(f"\n{problem}: {surface!r}, {scenario.obstacles}, goal {scenario.goal}")
        header = (f"{'tolerance':<10} {'planner':<24} {'time s':>8} {'solved':>7} "
                  f"{'pos err mm':>11} {'ang err deg':>12} {'moves':>7} {'bound':>7} "
                  f"{'rolled m':>9} {'lower bound m':>14}")
        _print_header(header)
        for name, tol in tolerances.items():
            for method in ("local_local", "direct"):
                rows, history = ours(scenario, surface, obstacles, tol, args.repeats, method,
                                     args.optimisation_time)
                for label, r in rows:
                    if method == "direct":
                        r.pop("bound", None)
                    print(_row(name, label, r, lower_bound))
                if method == "direct" and len(history) > 1:
                    histories[f"{problem}, {name}"] = (history, lower_bound)
            for peer in args.peers.split(","):
                t0 = time.perf_counter()
                out = solve_with_ompl_control(
                    surface, scenario.start_pose(surface), scenario.goal_pose(surface),
                    planner=peer, time_budget=args.peer_budget, position_tolerance=tol[0],
                    angle_tolerance=tol[1], seed=0, is_valid=is_valid, xy_bounds=bounds)
                wall = time.perf_counter() - t0
                print(f"{name:<10} {'OMPL ' + peer:<24} {wall:8.3f} {str(out['solved']):>7} "
                      f"{out['position_error_m'] * 1e3:11.3f} "
                      f"{np.degrees(out['angle_error_rad']):12.4f} {out['controls']:7d} "
                      f"{'':>7} {out['plane_path_length_m']:9.2f} {lower_bound:14.3f}")
    if args.pad_goals:
        pad_goal_sweep(args.pad_goals, args.optimisation_time)
    if args.room:
        room_scan(args.optimisation_time)
    for key, (history, lower_bound) in histories.items():
        print(f"\nrolled length against planning time, direct method, {key} (lower bound "
              f"{lower_bound:.3f} m):")
        picks = sorted({0, len(history) - 1} | {int(i) for i in np.linspace(
            0, len(history) - 1, 8)})
        print("  " + "  ".join(f"{history[i][0]:6.1f} s {history[i][1]:7.3f} m" for i in picks))
    if args.plot is not None and histories:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, len(histories), figsize=(6 * len(histories), 4),
                                 squeeze=False)
        for ax, (key, (history, lower_bound)) in zip(axes[0], histories.items()):
            t, m = np.array(history).T
            ax.step(t, m, where="post", color="C0", label="direct: feasible, then shortened")
            ax.plot(t[:1], m[:1], "ko", label="first feasible plan")
            ax.axhline(lower_bound, color="C3", ls="--", label="lower bound")
            ax.set(xlabel="planning time (s)", ylabel="rolled length (m)", title=key,
                   ylim=(0, 1.1 * m[0]))
            ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"\nwrote {args.plot}")
    print("\nOMPL rows: moves = controls of the best (approximate) solution; time = the budget "
          "spent.  Direct rows have no a-priori bound.\n")


if __name__ == "__main__":
    main()
