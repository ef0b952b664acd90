"""Sweep throughput (drake_dxgrip.sweep): cells per minute on the local process pool and on Ray,
against the same cells run one after the other in this process, and the engines' overhead per
cell.

    python benchmarks/bench_sweep.py [--cells N] [--workers W] [--repeat K]

Two kinds of cells, each its own task (different seeds: nothing shared):

- ``pipeline``: a sphere or an ellipsoid explored for 4 s and turned 30 deg about the pad
  normal open loop (30-50 s of work each);
- ``refused``: the same explored for 1 s, which the pipeline refuses before planning (a few
  seconds each): what the engines cost when the cells are short.

For each kind, side by side in one run (engines alternating over ``--repeat`` rounds): the
serial time (every cell in this process, one after the other), each engine's wall time, its
cells per minute, its speed-up over serial and its overhead per cell,
``(workers * wall - serial) / cells``: the core-seconds per cell that the engine spends beyond
the cells' own work (starting processes, importing Drake in each, Ray's start, moving
results), with the machine's other load in it too.  Each engine's table must equal the
serial one (every column but the wall times): checked, and the columns that differ printed.
"""

import argparse
import os
import sys
import time

# The serial runs in this process with one BLAS thread, as the engines' workers have (a
# thread count changes the sums' order, and the planners amplify a rounding into another plan).
for _k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_k] = "1"

import numpy as np  # noqa: E402


def _cells(kind: str, count: int):
    from drake_dxgrip.sweep import SweepCell

    objects = ["sphere:0.022", "ellipsoid:0.03,0.025,0.022", "ellipsoid:0.028,0.026,0.021"]
    duration = 4.0 if kind == "pipeline" else 1.0
    return [SweepCell(object=objects[i % len(objects)], goal_rpy_deg=[0.0, 0.0, 30.0],
                      closed_loop="off", explore_duration=duration, seed=i)
            for i in range(count)]


def _strip(rows):
    from drake_dxgrip.sweep import TIMING_COLUMNS

    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def main(argv=None) -> int:
    from drake_dxgrip.sweep import run_cell_group, run_sweep

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=6, help="cells of each kind")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=1, help="rounds (engines alternating)")
    parser.add_argument("--kinds", default="refused,pipeline")
    args = parser.parse_args(argv)
    print(f"{args.cells} cells of each kind, {args.workers} workers, {args.repeat} round(s); "
          "wall times in s, the median over the rounds\n")
    head = (f"{'cells':<10} {'engine':<8} {'wall':>7} {'cells/min':>9} {'speed-up':>8} "
            f"{'overhead/cell':>13}")
    print(head)
    print("-" * len(head))
    for kind in args.kinds.split(","):
        cells = _cells(kind, args.cells)
        times = {"serial": [], "local": [], "ray": []}
        reference = None
        same = True
        for k in range(args.repeat):
            order = ("serial", "local", "ray") if k % 2 == 0 else ("serial", "ray", "local")
            for engine in order:
                t0 = time.perf_counter()
                if engine == "serial":
                    rows = sorted((row for c in cells for row in run_cell_group([c])),
                                  key=lambda r: r["cell_id"])
                else:
                    rows = run_sweep(cells, None, engine=engine, workers=args.workers).rows
                times[engine].append(time.perf_counter() - t0)
                if reference is None:
                    reference = _strip(rows)
                elif _strip(rows) != reference:
                    differ = sorted({k for a, b in zip(_strip(rows), reference)
                                     for k in a if a[k] != b[k]})
                    print(f"{kind}: the {engine} table differs from the serial one in {differ}")
                    same = False
        serial = float(np.median(times["serial"]))
        for engine, values in times.items():
            wall = float(np.median(values))
            workers = 1 if engine == "serial" else args.workers
            overhead = (workers * wall - serial) / len(cells)
            print(f"{kind:<10} {engine:<8} {wall:7.1f} {60 * len(cells) / wall:9.2f} "
                  f"{serial / wall:8.2f} {overhead:13.1f}")
        statuses = {}
        for r in reference:
            statuses[r["status"]] = statuses.get(r["status"], 0) + 1
        print(f"{'':<10} (cells: {statuses}; "
              + ("every engine's table the same as serial)" if same else "TABLES DIFFER)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
