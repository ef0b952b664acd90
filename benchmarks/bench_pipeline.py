"""Explore, reconstruct, plan, execute (drake_dxgrip.pipeline): the final error against the
reconstruction's.

    python benchmarks/bench_pipeline.py [--objects N] [--seed S] [--workers W]
                                        [--goal-rpy-deg R P Y] [--modes off,mocap,estimate]

One row per object and closed-loop mode: the ``explore`` scenario's ellipsoid and ``--objects``
more drawn as the exploration benchmark draws them (seeded: bench_exploration.speed_objects),
each explored once (the ``explore`` scenario, 20 s) and its reconstruction planned on for
every mode: open loop, closed on motion capture, closed on the tactile pose estimate.
Columns: the reconstruction's rms radial error and Hausdorff distance (relative to the mean
radius), the lambda used, the final error against the goal, the corrections, and the wall
time of the exploration and of the execution.  Objects go ``--workers`` at a time.
"""

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_exploration import speed_objects  # noqa: E402


def _object(job):
    spec, goal, modes = job
    from drake_dxgrip.errors import DxGripError
    from drake_dxgrip.pipeline import explore_and_reconstruct, pipeline_scenarios, run_pipeline

    rows = []
    try:
        explore, _ = pipeline_scenarios(spec, goal)
        reconstruction = explore_and_reconstruct(explore)
    except DxGripError as exc:
        return spec, [(mode, None, f"{type(exc).__name__}: {exc}"[:150]) for mode in modes]
    for mode in modes:
        _, execute = pipeline_scenarios(spec, goal, closed_loop=mode)
        try:
            result = run_pipeline(explore, execute, reconstruction=reconstruction)
            rows.append((mode, result.to_dict(), ""))
        except DxGripError as exc:
            rows.append((mode, None, f"{type(exc).__name__}: {exc}"[:150]))
    return spec, rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--goal-rpy-deg", nargs=3, type=float, default=[20.0, 0.0, 30.0])
    parser.add_argument("--modes", default="off,mocap,estimate")
    args = parser.parse_args(argv)
    modes = args.modes.split(",")
    jobs = [(spec, args.goal_rpy_deg, modes) for spec in speed_objects(args.objects, args.seed)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        results = list(pool.map(_object, jobs))
    print(f"goal R_GO rpy {args.goal_rpy_deg} deg at the pad's centre; {len(jobs)} objects, "
          f"{args.workers} at a time, {time.perf_counter() - t0:.0f} s in all\n")
    head = (f"{'object':<28} {'mode':<9} {'rms':>6} {'Hausd':>6} {'lambda':>8} {'angle':>7} "
            f"{'contact':>8} {'fixes':>5} {'explore':>8} {'execute':>8}")
    print(head)
    print(f"{'':<28} {'':<9} {'%':>6} {'%':>6} {'':>8} {'deg':>7} {'mm':>8} {'':>5} "
          f"{'s':>8} {'s':>8}")
    finals = {mode: [] for mode in modes}
    for spec, rows in results:
        for mode, d, error in rows:
            if d is None:
                print(f"{spec:<28} {mode:<9} {error}")
                continue
            r, e, times = d["reconstruction"], d["error"], d["phase_times_s"]
            lost = "" if d["grasp_lost_at_s"] is None else f"  lost at {d['grasp_lost_at_s']:.1f}"
            print(f"{spec:<28} {mode:<9} {100 * r.get('rms_radial_error_rel', np.nan):6.2f} "
                  f"{100 * r.get('hausdorff_rel', np.nan):6.2f} {r['regularization']:8.1e} "
                  f"{e['angle_deg']:7.2f} {e['contact_m'] * 1e3:8.2f} "
                  f"{d['replans']['count']:5d} {times['explore']:8.0f} "
                  f"{times['plan'] + times['execute']:8.0f}{lost}")
            finals[mode].append((e["angle_deg"], e["contact_m"] * 1e3))
    print()
    for mode, values in finals.items():
        if values:
            a, c = np.array(values).T
            print(f"{mode:<9}: median {np.median(a):.2f} deg / {np.median(c):.2f} mm, worst "
                  f"{a.max():.2f} deg / {c.max():.2f} mm over {len(values)} objects")
    return 0


if __name__ == "__main__":
    sys.exit(main())
