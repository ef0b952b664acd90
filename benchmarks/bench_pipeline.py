"""Explore, reconstruct, plan, execute (drake_dxgrip.pipeline): the final error against the
reconstruction's.

    python benchmarks/bench_pipeline.py [--objects N] [--seed S] [--workers W]
                                        [--goal-rpy-deg R P Y] [--modes off,mocap,estimate]
                                        [--out table.csv]

One row per object and closed-loop mode: the ``explore`` scenario's ellipsoid and ``--objects``
more drawn as the exploration benchmark draws them (seeded: bench_exploration.speed_objects),
each explored once (the ``explore`` scenario, 20 s) and its reconstruction planned on for
every mode: open loop, closed on motion capture, closed on the tactile pose estimate.
Columns: the reconstruction's rms radial error and Hausdorff distance (relative to the mean
radius), the lambda used, the final error against the goal, the corrections, and the wall
time of the exploration and of the execution.  It is one sweep (drake_dxgrip.sweep: the
objects x the modes, each object's cells sharing its exploration) on the local engine with
``--workers`` processes; ``--out`` keeps its table.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_exploration import speed_objects  # noqa: E402


def main(argv=None) -> int:
    from drake_dxgrip.sweep import (
        SweepCell,
        SweepGrid,
        SweepSpec,
        run_sweep,
        summarize,
        sweep_cells,
    )

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--goal-rpy-deg", nargs=3, type=float, default=[20.0, 0.0, 30.0])
    parser.add_argument("--modes", default="off,mocap,estimate")
    parser.add_argument("--out", help="keep the table here (.csv or .parquet; resumable)")
    args = parser.parse_args(argv)
    modes = args.modes.split(",")
    # One sweep: every object explored once (its cells share the exploration), each mode
    # planned on its reconstruction.
    spec = SweepSpec(base=SweepCell(goal_rpy_deg=list(args.goal_rpy_deg)),
                     grid=SweepGrid(object=speed_objects(args.objects, args.seed),
                                    closed_loop=modes))
    result = run_sweep(sweep_cells(spec), args.out, workers=args.workers)
    print(f"goal R_GO rpy {args.goal_rpy_deg} deg at the pad's centre; {len(result.rows)} "
          f"cells, {args.workers} workers, {result.wall_time:.0f} s in all\n")
    head = (f"{'object':<28} {'mode':<9} {'rms':>6} {'Hausd':>6} {'lambda':>8} {'angle':>7} "
            f"{'contact':>8} {'fixes':>5} {'explore':>8} {'execute':>8}")
    print(head)
    print(f"{'':<28} {'':<9} {'%':>6} {'%':>6} {'':>8} {'deg':>7} {'mm':>8} {'':>5} "
          f"{'s':>8} {'s':>8}")
    for r in sorted(result.rows, key=lambda r: (r["object"], modes.index(r["closed_loop"]))):
        if r["angle_error_deg"] is None:
            print(f"{r['object']:<28} {r['closed_loop']:<9} {r['error'][:150]}")
            continue
        lost = "" if r["grasp_lost_at_s"] is None else f"  lost at {r['grasp_lost_at_s']:.1f}"
        print(f"{r['object']:<28} {r['closed_loop']:<9} {100 * r['recon_rms_rel']:6.2f} "
              f"{100 * r['recon_hausdorff_rel']:6.2f} {r['recon_regularization']:8.1e} "
              f"{r['angle_error_deg']:7.2f} {r['contact_error_m'] * 1e3:8.2f} "
              f"{r['replans']:5d} {r['explore_s']:8.0f} "
              f"{r['plan_s'] + r['execute_s']:8.0f}{lost}")
    print()
    for mode, e in summarize(result.rows).items():
        a, c = e["angle_error_deg"], e["contact_error_m"]
        if a:
            print(f"{mode:<9}: median {a['median']:.2f} deg / {1e3 * c['median']:.2f} mm, "
                  f"worst {a['worst']:.2f} deg / {1e3 * c['worst']:.2f} mm over {e['ran']} "
                  "objects")
    return 0


if __name__ == "__main__":
    sys.exit(main())
