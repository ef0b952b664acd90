"""Plans executed by DxGrip-II open loop (drake_dxgrip.execution): how far from the goal, and why.

    python benchmarks/bench_execute.py [--workers N] [--random N] [--seed S] [--quick]
                                       [--free-turn] [--closed-loop MODE] [--spheres N]

One table.  Rows:

- goals on the ellipsoid 30 x 25 x 22 mm of the ``execute`` scenario: two turns on the pad,
  a tilt plus a turn, ``--random`` seeded random goals (tilt up to 30 deg about a random
  horizontal axis, any turn about the pad normal), and the named scenarios ``execute`` and
  ``execute_sphere``;
- one goal (rpy 20, 0, 30) under other contact settings: the object's hydroelastic resolution
  hint, the plant's time step, the grasp force, the plan on the nominal surface instead of the
  one moved in by the pads' squeeze, the pads' stiffness (hydroelastic modulus) and friction
  scaled and their resolution hint (``pad_contact``: the plan still assumes the model's).

Columns: the final error against the goal (angle, contact), the plan's rolling length, the
upper pad's total turn relative to the object (the object slips in spin by about 1.5 % of it:
tests/test_execution.py), the lower pad's total turn (it whirls wherever the upper pad's
centre passes near its axis; the object follows it to within about a percent), the motion's
duration, the planning time and the whole
preparation (planning, mapping, timing), the real-time rate of the simulation (the
preparation excluded).  Runs go ``--workers`` at a time (default 2), so the real-time
rates are those of runs side by side.  ``--quick`` runs the first two rows only.
``--free-turn`` runs every case with ``execution: {free_turn: true}`` (the planner free in the
turn about the pad normal).

``--spheres N`` runs instead ``N`` seeded random goals on ``execute_sphere``'s sphere (a tilt
of 30-120 deg about a random horizontal axis and any turn about the pad normal) and its own
goal, each planned by the transcription planner (the scenario's) and by the direct planner,
side by side in one pool: the motion times, their ratio, and the errors.

``--closed-loop mocap`` runs every case twice, open loop and closed on the measured pose
(``execution.closed_loop``), side by side in one pool, and adds rows with a deliberately wrong
model: the pads' friction x 0.7 and x 1.3 and the object 5 % larger than planned
(``execution.planned_object_scale: 1 / 1.05``), on ``execute`` and ``execute_sphere``.  The
closed-loop columns: its final error, the corrections planned and how many of them were one
straight roll (planners.straight), the motion's duration with them and the whole run's wall
time.
"""

import argparse
import multiprocessing
import sys
import time

import numpy as np


def _case(args):
    label, name, text = args
    from drake_dxgrip.errors import DxGripError
    from drake_dxgrip.execution import run_execution
    from drake_dxgrip.scenario import load_named_station_scenario

    t0 = time.perf_counter()
    try:
        result = run_execution(load_named_station_scenario(name, text))
    except DxGripError as exc:
        return label, None, f"{type(exc).__name__}: {exc}"[:160], time.perf_counter() - t0
    return label, result.to_dict(), "", time.perf_counter() - t0


def _lost(d) -> str:
    return ("" if d["grasp_lost_at_s"] is None
            else f"  grasp lost at {d['grasp_lost_at_s']:.1f} s")


def _closed_columns(d, error, wall) -> str:
    if d is None:
        return f" | {error}"
    lost = "" if d["grasp_lost_at_s"] is None else f" lost at {d['grasp_lost_at_s']:.1f} s"
    failed = [c["failed"] for c in d["replans"]["checks"] if "failed" in c]
    straight = sum(c.get("method") == "straight" for c in d["replans"]["checks"])
    return (f" | {d['error']['angle_deg']:7.2f} {d['error']['contact_m'] * 1e3:8.2f} "
            f"{d['replans']['count']:5d} {straight:8d} {d['motion_time_s']:7.1f} "
            f"{wall:6.0f}{lost}"
            + (f" ({failed[0][:60]})" if failed else ""))


def _random_goals(n, seed, tilt_deg=(5.0, 30.0)):
    rng = np.random.default_rng(seed)
    from pydrake.math import RollPitchYaw, RotationMatrix

    goals = []
    for _ in range(n):
        axis = rng.uniform(0.0, 2.0 * np.pi)
        tilt = np.radians(rng.uniform(*tilt_deg))
        yaw = rng.uniform(-np.pi, np.pi)
        R = (RotationMatrix.MakeZRotation(yaw) @ RotationMatrix.MakeZRotation(axis)
             @ RotationMatrix.MakeXRotation(tilt) @ RotationMatrix.MakeZRotation(-axis))
        goals.append(np.degrees(RollPitchYaw(R).vector()).round(2).tolist())
    return goals


def _spheres(args) -> int:
    # execute_sphere's goal and random ones, by both planners side by side.
    goals = [[120.0, 0.0, 0.0]] + _random_goals(args.spheres, args.seed, (30.0, 120.0))
    direct = "execution: {planner: {method: direct}}"
    runs = []
    for i, g in enumerate(goals):
        label = "execute_sphere " if i == 0 else f"random {i - 1} "
        text = "execution: {goal_rpy_deg: " + str(list(g)) + "}"
        runs += [(label + str(g), "execute_sphere", text),
                 (label + str(g) + " direct", "execute_sphere", [text, direct])]
    t0 = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        rows = pool.map(_case, runs, chunksize=1)
    print(f"{'goal (rpy deg)':<40} {'planner':<13} {'angle':>6} {'contact':>7} {'rolled':>6} "
          f"{'moves':>5} {'rel spin':>8} {'motion':>6} {'plan':>5} {'prep':>5} {'rt':>5}")
    print(f"{'':<40} {'':<13} {'deg':>6} {'mm':>7} {'m':>6} {'':>5} {'rad':>8} {'s':>6} "
          f"{'s':>5} {'s':>5} {'x':>5}")
    ratios, motions, fails = [], {"transcription": [], "direct": []}, []
    for (label, d, error, _), (_, dd, derror, _) in zip(rows[::2], rows[1::2]):
        for name, r, e in (("transcription", d, error), ("direct", dd, derror)):
            if r is None:
                print(f"{label:<40} {name:<13} {e}")
                fails.append(label)
                continue
            motions[name].append(r["motion_time_s"])
            print(f"{label:<40} {name:<13} {r['error']['angle_deg']:6.2f} "
                  f"{r['error']['contact_m'] * 1e3:7.2f} {r['plan']['rolling_length_m']:6.3f} "
                  f"{r['plan']['moves']:5d} {r['relative_spin_rad']:8.2f} "
                  f"{r['motion_time_s']:6.1f} {r['plan']['planning_time_s']:5.1f} "
                  f"{r['preparation_time_s']:5.1f} {r['realtime_rate']:5.2f}{_lost(r)}")
        if d is not None and dd is not None:
            ratios.append(d["motion_time_s"] / dd["motion_time_s"])
    if ratios:
        t, dm = motions["transcription"], motions["direct"]
        print(f"\nmotion time, transcription: median {np.median(t):.1f} s, worst "
              f"{max(t):.1f} s; direct: median {np.median(dm):.1f} s, worst {max(dm):.1f} s; "
              f"ratio median {np.median(ratios):.2f}, worst {max(ratios):.2f} over "
              f"{len(ratios)} goals; {time.perf_counter() - t0:.0f} s in all")
    return 1 if fails else 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--random", type=int, default=4, help="random goals (seeded)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--free-turn", action="store_true",
                        help="every case with execution: {free_turn: true}")
    parser.add_argument("--closed-loop", metavar="MODE",
                        help="every case also closed loop (execution.closed_loop.mode), "
                             "plus wrong-model rows")
    parser.add_argument("--spheres", type=int, metavar="N",
                        help="N random sphere goals, transcription against direct planner")
    args = parser.parse_args(argv)
    if args.spheres:
        return _spheres(args)

    def goal(rpy, extra=""):
        return "execution: {goal_rpy_deg: " + str(list(rpy)) + "}" + extra

    cases = [("turn 60", "execute", goal([0, 0, 60])),
             ("turn -120", "execute", goal([0, 0, -120]))]
    if not args.quick:
        cases += [("tilt 20 + turn 30", "execute", goal([20, 0, 30]))]
        cases += [(f"random {i} {g}", "execute", goal(g))
                  for i, g in enumerate(_random_goals(args.random, args.seed))]
        cases += [("execute (90, 0, 30)", "execute", None),
                  ("execute_sphere (120, 0, 0)", "execute_sphere", None)]
        base = [20, 0, 30]
        cases += [("  resolution hint 4 mm", "execute",
                   [goal(base), "object_resolution_hint: 0.004"]),
                  ("  time step 1 ms", "execute",
                   [goal(base), "plant_config: {time_step: 0.001}"]),
                  ("  grasp force 10 N", "execute",
                   [goal(base), "grasp: {grasp_force: 10.0}"]),
                  ("  nominal surface", "execute",
                   "execution: {goal_rpy_deg: [20, 0, 30], rolling_surface: nominal}"),
                  ("  pads' modulus x 0.5", "execute",
                   [goal(base), "pad_contact: {modulus_scale: 0.5}"]),
                  ("  pads' modulus x 2", "execute",
                   [goal(base), "pad_contact: {modulus_scale: 2.0}"]),
                  ("  pads' friction x 0.7", "execute",
                   [goal(base), "pad_contact: {friction_scale: 0.7}"]),
                  ("  pads' friction x 1.3", "execute",
                   [goal(base), "pad_contact: {friction_scale: 1.3}"]),
                  ("  pads' resolution hint 4 mm", "execute",
                   [goal(base), "pad_contact: {resolution_hint: 0.004}"])]
    if args.closed_loop:
        for name in ("execute", "execute_sphere"):
            cases += [(f"  {name}: {what}", name, text) for what, text in (
                ("friction x 0.7", "pad_contact: {friction_scale: 0.7}"),
                ("friction x 1.3", "pad_contact: {friction_scale: 1.3}"),
                ("object 5 % larger", f"execution: {{planned_object_scale: {1 / 1.05}}}"))]

    def with_text(cases, more):
        return [(label, name, ([] if text is None else [text] if isinstance(text, str)
                               else list(text)) + [more]) for label, name, text in cases]

    if args.free_turn:
        cases = with_text(cases, "execution: {free_turn: true}")
    runs = cases
    if args.closed_loop:
        runs = cases + with_text([("closed " + label, name, text)
                                  for label, name, text in cases],
                                 f"execution: {{closed_loop: {{mode: {args.closed_loop}}}}}")
    t0 = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        rows = pool.map(_case, runs, chunksize=1)
    closed = {label[len("closed "):]: (d, error, wall) for label, d, error, wall
              in rows[len(cases):]}
    rows = rows[:len(cases)]
    head = (f"{'case':<34} {'angle':>7} {'contact':>8} {'rolled':>7} {'rel spin':>8} "
            f"{'lower':>6} {'motion':>7} {'plan':>6} {'prep':>6} {'rt':>5}")
    units = (f"{'':<34} {'deg':>7} {'mm':>8} {'m':>7} {'rad':>8} {'rad':>6} {'s':>7} {'s':>6} "
             f"{'s':>6} {'x':>5}")
    if args.closed_loop:
        head += (f" | {'closed':>7} {'contact':>8} {'fixes':>5} {'straight':>8} "
                 f"{'motion':>7} {'wall':>6}")
        units += f" | {'deg':>7} {'mm':>8} {'':>5} {'':>8} {'s':>7} {'s':>6}"
    print(head)
    print(units)
    angles, closed_angles, closed_contacts = [], [], []
    for label, d, error, _wall in rows:
        if d is None:
            print(f"{label:<34} {error}")
            continue
        print(f"{label:<34} {d['error']['angle_deg']:7.2f} {d['error']['contact_m'] * 1e3:8.2f} "
              f"{d['plan']['rolling_length_m']:7.3f} {d['relative_spin_rad']:8.2f} "
              f"{d['lower_pad_turning_rad']:6.1f} {d['motion_time_s']:7.1f} "
              f"{d['plan']['planning_time_s']:6.1f} {d['preparation_time_s']:6.1f} "
              f"{d['realtime_rate']:5.2f}"
              + (_closed_columns(*closed[label]) if args.closed_loop else "") + _lost(d))
        if not label.startswith(" "):
            angles.append(d["error"]["angle_deg"])
        if args.closed_loop and closed[label][0] is not None:
            closed_angles.append(closed[label][0]["error"]["angle_deg"])
            closed_contacts.append(closed[label][0]["error"]["contact_m"] * 1e3)
    if angles:
        print(f"\ngoals: median {np.median(angles):.2f} deg, worst {max(angles):.2f} deg "
              f"over {len(angles)}; {time.perf_counter() - t0:.0f} s in all")
    if closed_angles:
        print(f"closed loop, every row: median {np.median(closed_angles):.2f} deg / "
              f"{np.median(closed_contacts):.2f} mm, worst {max(closed_angles):.2f} deg / "
              f"{max(closed_contacts):.2f} mm over {len(closed_angles)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
