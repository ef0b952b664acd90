"""How short can a plan that tilts a sphere inside the lower pad's disk be?  (the execution issue)

    python benchmarks/bench_shortest_sphere.py [--starts N] [--nodes N] [--workers N]
                                               [--quick] [--no-planner] [--unbounded]

Open loop, ``execute_sphere`` ends some 20 deg from its goal after a plan of 0.70 m, and the
execution's analysis asks for plans "several times shorter".  This benchmark measures how
short they can be, independently of the project's planners: the shortest contact path that
rolls a sphere of radius ``r`` (no slip, no spin) from upright to a tilt ``theta`` about a
horizontal axis, with the contact back at the disk's centre and inside a disk of radius
``rho`` all the way (the lower pad's reach), the turn about the normal free (the lower pad
takes it at the end).  The gripper has more constraints than these (the upper contact in its
pad, the offset's reach), so its plans cannot be shorter than this problem's.

**The transcription.**  ``nodes`` straight steps ``v_i`` of the contact (millimetres), the
object's orientation as a unit quaternion at every node, each step's rotation ``omega = z x
v_i / r`` applied by the Cayley (implicit midpoint) rule, ``|p_i| <= rho`` at every node,
the goal's material contact direction ``R_N^T (-z) = R_goal^T (-z)`` (the yaw is free), and
the cost ``sum |v_i|^2`` (at the optimum the steps have equal length, so it minimises the
length).  SNOPT (Drake's ``MathematicalProgram``) from ``--starts`` seeded random starts
(one to four loops of random size and direction plus a random bend); the problem is not
convex: a start may stop in a local minimum (a loop too many), or short of proving
one, so the table gives the best, median and worst length of the starts that ended
*feasible* (every constraint met to 1e-6; in brackets, how many of them SNOPT also proved
locally optimal).  Any feasible path is a plan, so the best bounds the shortest from above;
that most starts land near it is the evidence that little shorter exists.  The best path
is then rolled by the project's own integrator (:func:`drake_dxgrip.rolling.roll_on_plane`,
exact straight rolls) as an independent check:
the column ``check`` is its tilt's distance from the goal's.

**The planner's plan** (column ``planner``): :func:`plan_rolling` with the execution's
planner settings and ``free_goal_yaw`` (as ``execution: {free_turn: true}``) on the same
problem, the sphere planned on its nominal surface.

Rows: tilts of 30-120 deg in the execution's 18 mm disk (the sphere of ``execute_sphere``,
r = 22 mm) and the 120 deg tilt in larger disks.  ``--unbounded`` adds the 120 deg tilt
with no disk, back at the centre and, as a closed-form check of the transcription, free to
end anywhere: there the shortest path is the straight roll of ``r theta`` (46.1 mm;
``tests/test_shortest_sphere.py`` checks it).  Without the disk the starts wander far and
SNOPT takes much longer.
"""

import argparse
import multiprocessing
import sys
import time

import numpy as np

from drake_dxgrip.geometry.rotations import quaternion_product

RADIUS_MM = 22.0


def _down_in_object(q):
    # R(q)^T (-z): the material direction at the contact, for a unit quaternion (w, x, y, z).
    w, x, y, z = q
    return -np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])


def _initial_guess(rng, nodes, radius, rho, closed):
    # One to four loops of random size and direction plus a random bend, kept in the disk.
    t = np.linspace(0.0, 1.0, nodes + 1)
    angle = 2.0 * np.pi * rng.integers(1, 5) * t
    size = rng.uniform(0.2, 0.5) * min(rho, 30.0)
    p = size * np.stack([np.cos(angle) - 1.0, np.sin(angle)], axis=1) * rng.choice([-1, 1])
    p += np.outer(np.sin(np.pi * t), rng.normal(0.0, 0.25 * min(rho, 30.0), 2))
    if not closed:
        p += np.outer(t, rng.normal(0.0, radius, 2))
    p *= min(1.0, 0.95 * rho / max(np.linalg.norm(p, axis=1).max(), 1e-9))
    v = np.diff(p, axis=0)
    q = np.zeros((nodes + 1, 4))
    q[0] = [1.0, 0.0, 0.0, 0.0]
    for i, vi in enumerate(v):
        w = np.array([-vi[1], vi[0], 0.0]) / radius
        angle_i = np.linalg.norm(w)
        axis = w / max(angle_i, 1e-12)
        step = np.concatenate([[np.cos(angle_i / 2)], np.sin(angle_i / 2) * axis])
        q[i + 1] = quaternion_product(step, q[i])
    return p, v, q


def shortest_tilt(tilt_deg, rho_mm, *, nodes, seed, closed=True, radius_mm=RADIUS_MM,
                  optimality_tolerance=1e-6):
    """One SNOPT solve from one seeded start: ``(feasible, length mm, path (nodes+1, 2) mm,
    optimal)``.  ``feasible``: the solution meets every constraint of the transcription to
    1e-6 (mm, or unit vectors), whether or not SNOPT proved it locally optimal (``optimal``):
    any feasible path is a plan, so its length bounds the shortest from above."""
    from pydrake.solvers import MathematicalProgram, SnoptSolver, SolverOptions

    theta = np.radians(tilt_deg)
    target = np.array([0.0, -np.sin(theta), -np.cos(theta)])   # R_x(theta)^T (-z)
    prog = MathematicalProgram()
    p = prog.NewContinuousVariables(nodes + 1, 2, "p")
    q = prog.NewContinuousVariables(nodes + 1, 4, "q")
    v = prog.NewContinuousVariables(nodes, 2, "v")
    # numpy flags "invalid value" on its object arrays of symbolic variables (no number is
    # computed here): the flag is noise while the program is built.
    with np.errstate(invalid="ignore"):
        prog.AddBoundingBoxConstraint(0.0, 0.0, p[0])
        if closed:
            prog.AddBoundingBoxConstraint(0.0, 0.0, p[nodes])
        prog.AddBoundingBoxConstraint([1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], q[0])
        for i in range(nodes):
            prog.AddLinearEqualityConstraint(p[i + 1] - p[i] - v[i], np.zeros(2))
            omega = np.array([-v[i][1], v[i][0], 0.0]) / radius_mm
            dq = 0.5 * quaternion_product(np.concatenate([[0.0], omega]), 0.5 * (q[i] + q[i + 1]))
            for k in range(4):
                prog.AddConstraint(q[i + 1][k] - q[i][k] - dq[k] == 0)
            if np.isfinite(rho_mm):
                prog.AddConstraint(p[i + 1].dot(p[i + 1]) <= rho_mm ** 2)
            prog.AddQuadraticCost(nodes * v[i].dot(v[i]))
        down = _down_in_object(q[nodes])
        for k in range(3):
            prog.AddConstraint(down[k] - target[k] == 0)
    rng = np.random.default_rng(seed)
    p0, v0, q0 = _initial_guess(rng, nodes, radius_mm, rho_mm, closed)
    prog.SetInitialGuess(p, p0)
    prog.SetInitialGuess(v, v0)
    prog.SetInitialGuess(q, q0)
    options = SolverOptions()
    options.SetOption(SnoptSolver.id(), "Major iterations limit", 3000)
    options.SetOption(SnoptSolver.id(), "Major optimality tolerance", optimality_tolerance)
    result = SnoptSolver().Solve(prog, None, options)
    path, quats, steps = result.GetSolution(p), result.GetSolution(q), result.GetSolution(v)
    residuals = [np.abs(path[0]).max(), np.abs(quats[0] - [1.0, 0.0, 0.0, 0.0]).max(),
                 np.abs(np.diff(path, axis=0) - steps).max(),
                 np.abs(_down_in_object(quats[nodes]) - target).max(),
                 np.abs(np.linalg.norm(quats, axis=1) - 1.0).max()]
    if closed:
        residuals.append(np.abs(path[nodes]).max())
    if np.isfinite(rho_mm):
        residuals.append(max(0.0, np.linalg.norm(path, axis=1).max() - rho_mm))
    length = float(np.sum(np.linalg.norm(steps, axis=1)))
    return bool(max(residuals) < 1e-6), length, path, bool(result.is_success())


def rolled_tilt_error_deg(path_mm, tilt_deg, radius_mm=RADIUS_MM):
    """Roll the path with drake_dxgrip.rolling (exact straight rolls of the sphere) and return
    the angle (deg) between the material contact direction reached and the goal's."""
    from pydrake.math import RotationMatrix

    from drake_dxgrip.geometry.surfaces import Sphere
    from drake_dxgrip.rolling import resting_pose, roll_on_plane

    surface = Sphere(radius_mm * 1e-3)
    X_PO = resting_pose(surface, [0.0, 0.0], RotationMatrix())
    R = roll_on_plane(surface, X_PO, np.asarray(path_mm) * 1e-3).X_PO.rotation().matrix()
    theta = np.radians(tilt_deg)
    target = np.array([0.0, -np.sin(theta), -np.cos(theta)])
    reached = R.T @ np.array([0.0, 0.0, -1.0])
    return float(np.degrees(np.arccos(np.clip(reached @ target, -1.0, 1.0))))


def planner_length_mm(tilt_deg, rho_mm, radius_mm=RADIUS_MM):
    """The execution's planner on the same problem (free_goal_yaw): (length mm, seconds)."""
    from drake_dxgrip.planners.obstacles import Obstacles
    from drake_dxgrip.planners.rolling_planner import plan_rolling
    from drake_dxgrip.planners.scenario import ObstaclesSpec, WorkspaceSpec
    from pydrake.math import RollPitchYaw, RotationMatrix

    from drake_dxgrip.geometry.surfaces import Sphere
    from drake_dxgrip.rolling import resting_pose
    from drake_dxgrip.scenario import ExecutionSpec

    spec = ExecutionSpec()
    surface = Sphere(radius_mm * 1e-3)
    obstacles = Obstacles.from_spec(surface, ObstaclesSpec(workspace=WorkspaceSpec(
        center=[0.0, 0.0], radius=rho_mm * 1e-3)))
    start = resting_pose(surface, [0.0, 0.0], RotationMatrix())
    goal = resting_pose(surface, [0.0, 0.0],
                        RotationMatrix(RollPitchYaw(np.radians(tilt_deg), 0.0, 0.0)))
    wall = time.perf_counter()
    plan = plan_rolling(surface, start, goal, obstacles,
                        position_tolerance=spec.position_tolerance,
                        angle_tolerance=np.radians(spec.angle_tolerance_deg),
                        settings=spec.planner, free_goal_yaw=True)
    return 1e3 * plan.rolling_length_m, time.perf_counter() - wall


def _row(args):
    tilt, rho, closed, starts, nodes, with_planner = args
    wall = time.perf_counter()
    found = [shortest_tilt(tilt, rho, nodes=nodes, seed=s, closed=closed) for s in range(starts)]
    solve_time = time.perf_counter() - wall
    lengths = sorted(length for ok, length, _, _ in found if ok)
    optimal = sum(1 for ok, _, _, proved in found if ok and proved)
    best = min((f for f in found if f[0]), key=lambda f: f[1], default=None)
    check = rolled_tilt_error_deg(best[2], tilt) if best is not None else float("nan")
    planner = (float("nan"), 0.0)
    if with_planner and closed and np.isfinite(rho):
        planner = planner_length_mm(tilt, rho)
    return dict(tilt=tilt, rho=rho, closed=closed, lengths=lengths, check=check,
                solve_time=solve_time, planner=planner, starts=starts, optimal=optimal)


def _print_row(r) -> bool:
    # One row of the table; True if the row failed (no start converged, or the best path
    # rolled by drake_dxgrip.rolling misses the goal by more than 1 deg).
    disk = "none" if not np.isfinite(r["rho"]) else f"{r['rho']:g} mm"
    ends = "at the centre" if r["closed"] else "anywhere"
    n = len(r["lengths"])
    if n == 0:
        print(f"| {r['tilt']} deg | {disk} | {ends} | 0 / {r['starts']} | - | - | - | - "
              f"| - | - | {r['solve_time']:.0f} s |", flush=True)
        return True
    best, med, worst = r["lengths"][0], float(np.median(r["lengths"])), r["lengths"][-1]
    plan, plan_time = r["planner"]
    planner = "-" if not np.isfinite(plan) else f"{plan:.0f} mm ({plan_time:.0f} s)"
    ratio = "-" if not np.isfinite(plan) else f"{plan / best:.2f}"
    print(f"| {r['tilt']} deg | {disk} | {ends} | {n} ({r['optimal']}) / {r['starts']} "
          f"| {best:.1f} mm | {med:.1f} mm | {worst:.1f} mm | {r['check']:.2f} deg "
          f"| {planner} | {ratio} | {r['solve_time']:.0f} s |", flush=True)
    return r["check"] > 1.0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--starts", type=int, default=6, help="seeded starts per row (default 6)")
    ap.add_argument("--nodes", type=int, default=150,
                    help="steps of the transcription (default 150)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="the 18 mm disk's 120 deg row only")
    ap.add_argument("--no-planner", action="store_true", help="skip the planner's column")
    ap.add_argument("--unbounded", action="store_true",
                    help="add the rows without a disk (slow: 20 min and more)")
    a = ap.parse_args(argv)
    inf = float("inf")
    rows = [(120, 18.0, True)] if a.quick else [
        (30, 18.0, True), (60, 18.0, True), (90, 18.0, True), (120, 18.0, True),
        (120, 22.0, True), (120, 27.0, True)]
    if a.unbounded:
        rows += [(120, inf, True), (120, inf, False)]
    jobs = [(t, r, c, a.starts, a.nodes, not a.no_planner) for t, r, c in rows]
    wall = time.perf_counter()
    print(f"sphere r = {RADIUS_MM:g} mm, {a.nodes} steps, {a.starts} seeded starts per row, "
          f"{a.workers} rows side by side\n")
    print("| tilt | disk | contact ends | feasible (optimal) | best | median | worst | check "
          "| planner | planner / best | solve time |")
    print("|---|---|---|---|---|---|---|---|---|---|---|", flush=True)
    failed = False
    with multiprocessing.get_context("spawn").Pool(a.workers) as pool:
        for r in pool.imap(_row, jobs):
            failed |= _print_row(r)
    print(f"\n{time.perf_counter() - wall:.0f} s in all")
    if failed:
        print("\nFAILED: a row found no path, or the best path rolled by drake_dxgrip.rolling "
              "misses its goal by more than 1 deg", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
