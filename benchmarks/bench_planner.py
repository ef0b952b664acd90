"""The planning problems, timed, both methods, with OMPL's control-based planners as peers.

Run:  python benchmarks/bench_planner.py [--repeats N] [--peer-budget S] [--problems A,B]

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
the real final error and check free space), and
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


def ours(scenario, surface, obstacles, tol, repeats, method="local_local"):
    times, plan = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        try:
            plan = plan_rolling(surface, scenario.start_pose(surface),
                                scenario.goal_pose(surface), obstacles,
                                position_tolerance=tol[0], angle_tolerance=tol[1],
                                settings=PlannerSettings(time_limit=120.0, method=method))
        except PlanningError as exc:
            return {"time_s": time.perf_counter() - t0, "solved": False, "failure": str(exc)}
        times.append(plan.planning_time_s)
    rolled = roll_on_plane(surface, plan.start_pose, plan.plane_path)
    contact = state_from_pose(surface, rolled.X_PO, resting_tolerance=1e-6).x
    e_p = float(np.linalg.norm(contact - np.asarray(scenario.goal.contact)))
    e_a = rotation_angle(rolled.X_PO.rotation().matrix(),
                         scenario.goal_pose(surface).rotation().matrix())
    free = all(obstacles.is_free_Rp(X.rotation().matrix(), X.translation(), xy)
               for X, xy in zip(rolled.poses(), rolled.x))
    return {"time_s": statistics.median(times), "solved": e_p <= tol[0] and e_a <= tol[1]
            and free, "position_error_m": e_p, "angle_error_rad": e_a, "moves": plan.moves,
            "bound": plan.move_bound, "rolled_m": plan.rolling_length_m,
            "lower_bound_m": plan.lower_bound_m, "free": free}


PROBLEMS = {  # scenario: (tolerances, xy bounds of the OMPL peers' state space)
    "paper_corridor": (TOLERANCES, ((-0.5, -0.275), (1.5, 0.275))),
    "pad_reorient": ({"1 mm/1 deg": (0.001, np.radians(1.0))},
                     ((-0.018, -0.018), (0.018, 0.018))),
}


def _row(name, planner, r, lower_bound):
    if "failure" in r:
        return (f"{name:<10} {planner:<22} {r['time_s']:8.3f} {'False':>7}  failed: "
                f"{r['failure'][:70]}")
    return (f"{name:<10} {planner:<22} {r['time_s']:8.3f} {str(r['solved']):>7} "
            f"{r['position_error_m'] * 1e3:11.3f} {np.degrees(r['angle_error_rad']):12.4f} "
            f"{r['moves']:7d} {r.get('bound', ''):>7} {r['rolled_m']:9.2f} {lower_bound:14.3f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--peer-budget", type=float, default=10.0)
    parser.add_argument("--peers", default="RRT,EST,KPIECE1")
    parser.add_argument("--problems", default=",".join(PROBLEMS))
    args = parser.parse_args()
    for problem in args.problems.split(","):
        tolerances, bounds = PROBLEMS[problem]
        scenario = load_scenario(SCENARIO, scenario_name=problem)
        surface = scenario.make_surface()
        obstacles = scenario.make_obstacles(surface)

        def is_valid(p_xy, R, surface=surface, obstacles=obstacles):
            X = resting_pose(surface, p_xy, R)
            return obstacles.is_free_Rp(X.rotation().matrix(), X.translation(), p_xy)

        lower_bound = rolling_lower_bound(surface, scenario.start_pose(surface),
                                          scenario.goal_pose(surface))
        print(f"\n{problem}: {surface!r}, {scenario.obstacles}, goal {scenario.goal}")
        header = (f"{'tolerance':<10} {'planner':<22} {'time s':>8} {'solved':>7} "
                  f"{'pos err mm':>11} {'ang err deg':>12} {'moves':>7} {'bound':>7} "
                  f"{'rolled m':>9} {'lower bound m':>14}")
        print(header)
        print("-" * len(header))
        for name, tol in tolerances.items():
            for method in ("local_local", "direct"):
                r = ours(scenario, surface, obstacles, tol, args.repeats, method)
                if method == "direct":
                    r.pop("bound", None)
                print(_row(name, f"dxgrip {method.replace('_', '-')}", r, lower_bound))
            for peer in args.peers.split(","):
                t0 = time.perf_counter()
                out = solve_with_ompl_control(
                    surface, scenario.start_pose(surface), scenario.goal_pose(surface),
                    planner=peer, time_budget=args.peer_budget, position_tolerance=tol[0],
                    angle_tolerance=tol[1], seed=0, is_valid=is_valid, xy_bounds=bounds)
                wall = time.perf_counter() - t0
                print(f"{name:<10} {'OMPL ' + peer:<22} {wall:8.3f} {str(out['solved']):>7} "
                      f"{out['position_error_m'] * 1e3:11.3f} "
                      f"{np.degrees(out['angle_error_rad']):12.4f} {out['controls']:7d} "
                      f"{'':>7} {out['plane_path_length_m']:9.2f} {lower_bound:14.3f}")
    print("\nOMPL rows: moves = controls of the best (approximate) solution; time = the budget "
          "spent.  Direct rows have no a-priori bound.\n")


if __name__ == "__main__":
    main()
