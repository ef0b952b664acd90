"""Exploration by rolling in the simulated DxGrip-II and shape reconstruction (issue 5 targets).

Runs ``dxgrip explore``'s :func:`~drake_dxgrip.runs.run_exploration` for the named scenarios
``explore`` (exact contact results) and ``explore_tactile`` (intrinsic tactile sensing, 1 % of
full scale noise) on the ellipsoid (0.03, 0.025, 0.022) and on the paper's Fig. 16 cone with
sphere, 20 s of simulated exploration each (one process per run, side by side), and prints a
table: samples, coverage, pose-estimate drift, real-time rate, and the rms radial error
(relative to the mean radius) and Hausdorff distance of the fit at the scenario's degree,
with the best degree of a small sweep on the same samples.  ``--plot`` writes the error of
fits of growing prefixes of the samples against exploration time.

    python benchmarks/bench_exploration.py [--duration 20] [--plot bench_exploration.png]

``--speed N`` prints only the speed table instead (issue 14): on the scenario's ellipsoid and
N more (seeded), the real-time rate of ``dxgrip explore`` against ``dxgrip simulate`` (the
station alone, same object, plant config and duration), run one after the other, with the
ratio's median and worst; and the same exploration sampling the surface at every plant step
(``exploration: {update_steps: 1, sample_steps: 1}``: estimating and sampling at every plant
step) beside it.

    python benchmarks/bench_exploration.py --speed 4 [--speed-duration 6]

``--planned N`` prints only the gaits' table instead (issue 14, part 2): the planned gait
(``explore_planned``, ``explore_planned_tactile``, 10 s) and the directed figure-eights
(``explore_directed``, ``explore_directed_tactile``, 10 s) against the figure-eight's
(``explore``, ``explore_tactile``, cut to the same 10 s) on the scenario's ellipsoid and N
more drawn at random (seeded: semi-axes 20-35 mm, aspect at most 1.7), and on the scenario's
ellipsoid from two more start orientations, two runs side by side, with the median and worst
of each column.

    python benchmarks/bench_exploration.py --planned 5 [--planned-duration 10]

``--cone`` prints the same table on the paper's Fig. 16 cone with sphere instead, 30 s per
run, from three start orientations (issue 14's targets: 3 % exact, 5 % tactile).

    python benchmarks/bench_exploration.py --cone [--cone-duration 30]
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

RUNS = [
    ("ellipsoid", "explore", None, 0.01),
    ("ellipsoid", "explore_tactile", None, 0.02),
    ("cone_sphere", "explore_cone", None, 0.03),
    ("cone_sphere", "explore_tactile", "{object: cone_sphere, R_FO_rpy_deg: [90, 0, 0], "
                                       "grasp: {initial_separation: 0.0505}}", 0.05),
]
DEGREES = (2, 4, 6, 8)


def _run(job):
    label, name, text, duration = job
    from drake_dxgrip.reconstruction import check_regularization, fit_spherical_harmonics
    from drake_dxgrip.reconstruction.evaluation import evaluate_reconstruction
    from drake_dxgrip.runs import run_exploration
    from drake_dxgrip.scenario import load_named_station_scenario

    scenario = load_named_station_scenario(name, text=text)
    result = run_exploration(scenario, duration=duration)
    e = scenario.exploration
    regularization = check_regularization(e.regularization)
    sweep = {}
    for degree in DEGREES:
        try:
            fit = fit_spherical_harmonics(result.points_E, degree, regularization,
                                          e.smoothness_order, min_coverage=0.3,
                                          weighting=e.weighting)
            sweep[degree] = evaluate_reconstruction(fit, result.X_OE, scenario.object)
        except Exception as exc:  # noqa: BLE001 - reported in the table
            sweep[degree] = {"error": str(exc)}
    # The same samples at the scenario's degree with the other weighting, side by side.
    other = "samples" if e.weighting == "directions" else "directions"
    try:
        fit = fit_spherical_harmonics(result.points_E, e.degree, regularization,
                                      e.smoothness_order, min_coverage=0.3, weighting=other)
        other_error = evaluate_reconstruction(fit, result.X_OE, scenario.object)[
            "rms_radial_error_rel"]
    except Exception:  # noqa: BLE001 - reported as nan
        other_error = float("nan")
    history = []
    times, counts = np.array(result.sample_history).T
    for fraction in (0.25, 0.5, 0.75, 1.0):
        t_k = e.start_time + fraction * (result.duration - e.start_time)
        k = int(np.interp(t_k, times, counts))
        try:
            fit = fit_spherical_harmonics(result.points_E[:k], e.degree, regularization,
                                          e.smoothness_order, min_coverage=0.3,
                                          weighting=e.weighting)
            rel = evaluate_reconstruction(fit, result.X_OE, scenario.object)[
                "rms_radial_error_rel"]
        except Exception:  # noqa: BLE001
            rel = float("nan")
        history.append((t_k, rel))
    return {"label": label, "scenario": name, "summary": result.summary(), "sweep": sweep,
            "degree": e.degree, "history": history, "weighting": e.weighting,
            "other": (other, other_error)}


def speed_objects(count: int, seed: int = 0) -> list[str]:
    """The scenario's ellipsoid and ``count`` more (seeded): semi-axes 28-35, 22-28 and 19-23
    mm, the sizes the explore scenarios grasp."""
    rng = np.random.default_rng(seed)
    objects = ["ellipsoid:0.03,0.025,0.022"]
    for _ in range(count):
        a, b, c = rng.uniform([0.028, 0.022, 0.019], [0.035, 0.028, 0.023])
        objects.append(f"ellipsoid:{a:.4f},{b:.4f},{c:.4f}")
    return objects


def speed_table(count: int, duration: float, scenario_name: str = "explore") -> None:
    """Exploration's real-time rate against the bare station's (issue 14's targets: a ratio
    >= 0.6 and >= 1x real time): for each object, ``dxgrip simulate`` (the station alone: same
    object, plant config and duration, no gait, no reconstruction) and ``dxgrip explore``,
    one after the other in this process (nothing else running), order alternating."""
    from drake_dxgrip.runs import run_exploration, simulate
    from drake_dxgrip.scenario import load_named_station_scenario

    print(f"\nspeed: {scenario_name!r}, {duration:g} s simulated per run, runs one at a time")
    _header = (f"{'object':34s} {'station RT':>10s} {'explore RT':>10s} {'ratio':>6s} "
               f"{'explore wall s':>14s} {'every-step RT':>13s} {'ratio':>6s}")
    print(_header)
    print("-" * len(_header))
    ratios, rates, every_ratios = [], [], []
    for i, spec in enumerate(speed_objects(count)):
        scenario = load_named_station_scenario(scenario_name, text=f"{{object: '{spec}'}}")
        scenario.duration = duration
        every = load_named_station_scenario(
            scenario_name,
            text=f"{{object: '{spec}', exploration: {{update_steps: 1, sample_steps: 1}}}}")
        runs = {}
        order = ("station", "explore", "every")
        for which in (order if i % 2 == 0 else order[::-1]):
            t0 = time.perf_counter()
            if which == "station":
                simulate(scenario)
            else:
                run_exploration(scenario if which == "explore" else every, duration=duration)
            runs[which] = time.perf_counter() - t0
        station_rt, explore_rt = duration / runs["station"], duration / runs["explore"]
        every_rt = duration / runs["every"]
        ratios.append(explore_rt / station_rt)
        every_ratios.append(every_rt / station_rt)
        rates.append(explore_rt)
        print(f"{spec:34s} {station_rt:10.2f} {explore_rt:10.2f} {ratios[-1]:6.2f} "
              f"{runs['explore']:14.1f} {every_rt:13.2f} {every_ratios[-1]:6.2f}")
    print(f"{'median':34s} {'':10s} {np.median(rates):10.2f} {np.median(ratios):6.2f} "
          f"{'':14s} {'':13s} {np.median(every_ratios):6.2f}")
    print(f"{'worst':34s} {'':10s} {min(rates):10.2f} {min(ratios):6.2f} "
          f"{'':14s} {'':13s} {min(every_ratios):6.2f}")
    print("RT: simulated seconds per wall second of the whole run (building the diagram "
          "included); targets: ratio >= 0.6, explore RT >= 1.  every-step: the same "
          "exploration estimating and sampling at every plant step (exploration.update_steps "
          "and sample_steps 1).")


def planned_objects(count: int, seed: int = 0) -> list[str]:
    """The scenario's ellipsoid and ``count`` more (seeded): semi-axes drawn in 20-35 mm,
    redrawn until the longest is at most 1.7 times the shortest (issue 14's objects)."""
    rng = np.random.default_rng(seed)
    objects = ["ellipsoid:0.03,0.025,0.022"]
    while len(objects) < count + 1:
        axes = np.sort(rng.uniform(0.020, 0.035, 3))[::-1]
        if axes[0] <= 1.7 * axes[2]:
            objects.append("ellipsoid:" + ",".join(f"{v:.4f}" for v in axes))
    return objects


#: The scenario's ellipsoid also starts from these orientations R_FO (rpy, degrees): on its
#: side and on the end of its long axis.
PLANNED_STARTS = ((90.0, 0.0, 0.0), (0.0, 90.0, 0.0))
#: The Fig. 16 cone's start orientations R_FO (rpy, degrees) for ``--cone``: explore_cone's
#: (its axis horizontal, held on the crease: the lower contact's normal 89 deg from the axis
#: once grasped), the same turned 45 deg about the pad normal, and tilted by 20 deg (on the
#: spherical part, the normal 68 deg from the axis).
CONE_STARTS = ((90.0, 0.0, 0.0), (90.0, 0.0, 45.0), (110.0, 0.0, 0.0))
#: The cone's tactile runs start their jaws as bench_exploration's own tactile cone run.
CONE_TACTILE_GRASP = "grasp: {initial_separation: 0.0505}"


def _run_gait(job):
    name, (spec, rpy), duration, reach = job
    from drake_dxgrip.runs import run_exploration
    from drake_dxgrip.scenario import load_named_station_scenario

    fields = [f"object: '{spec}'"] + ([f"R_FO_rpy_deg: {list(rpy)}"] if rpy else [])
    if reach is not None and "planned" in name:  # the planned gait's rolls only
        fields.append(f"exploration: {{planned_reach: {reach}}}")
    if spec == "cone_sphere" and "tactile" in name:
        fields.append(CONE_TACTILE_GRASP)
    text = "{" + ", ".join(fields) + "}"
    scenario = load_named_station_scenario(name, text=text)
    try:
        return run_exploration(scenario, duration=duration).summary()
    except Exception as exc:  # noqa: BLE001 - reported in the table
        return {"error": f"{type(exc).__name__}: {exc}"}


def planned_table(count: int, duration: float, reach: float | None = None) -> int:
    """The planned gait against the figure-eight's (module docstring) on ellipsoids; returns
    the number of planned runs that miss the issue's targets (1 % exact, 2 % tactile)."""
    objects = [(spec, None) for spec in planned_objects(count)] + [
        (planned_objects(0)[0], rpy) for rpy in PLANNED_STARTS]
    return gaits_table(objects, duration, reach, (0.01, 0.02))


def cone_table(duration: float, reach: float | None = None) -> int:
    """The same on the Fig. 16 cone from :data:`CONE_STARTS` (issue 14's targets: 3 % exact,
    5 % tactile, in 30 s)."""
    return gaits_table([("cone_sphere", rpy) for rpy in CONE_STARTS], duration, reach,
                       (0.03, 0.05))


def _label(spec) -> str:
    """A gaits table's row label: the object and its start R_FO (rpy, degrees), if any."""
    return spec[0] + ("" if spec[1] is None else " rpy " + " ".join(f"{v:g}" for v in spec[1]))


def _print_head(gaits) -> None:
    head = f"{'object (start R_FO)':44s} " + " ".join(
        f"{label + ' ' + contacts:>24s}" for label, *_ in gaits
        for contacts in ("exact", "tactile"))
    print(head)
    print("-" * len(head))


def gaits_table(objects, duration: float, reach: float | None, targets) -> int:
    """The three gaits, exact and tactile, on ``objects`` ((spec, R_FO rpy or None)), two runs
    side by side; returns the number of planned and directed runs that miss ``targets``
    (exact, tactile)."""
    gaits = (("figure-eight", "explore", "explore_tactile"),
             ("planned", "explore_planned", "explore_planned_tactile"),
             ("directed", "explore_directed", "explore_directed_tactile"))
    jobs = [(name, spec, duration, reach) for spec in objects for _, *names in gaits
            for name in names]
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=2) as pool:
        rows = dict(zip(jobs, pool.map(_run_gait, jobs)))
    wall = time.perf_counter() - start
    print(f"\ngaits: {duration:g} s simulated per run, two runs side by side ({wall:.0f} s "
          f"wall); planned reach {'the scenario' + chr(39) + 's' if reach is None else reach}")
    _print_head(gaits)
    columns: dict = {}
    missed = 0
    for spec in objects:
        cells = []
        for label, *names in gaits:
            for name, target in zip(names, targets):
                s = rows[(name, spec, duration, reach)]
                if "error" in s or "rms_radial_error_rel" not in s:
                    cells.append(f"{'failed':>24s}")
                    missed += label != "figure-eight"
                    continue
                err, drift = s["rms_radial_error_rel"], np.degrees(s["pose_drift_angle_rad"])
                columns.setdefault(name, []).append((err, drift, s["realtime_rate"] or 0.0))
                lost = "L" if s["grasp_lost_at_s"] is not None else " "
                missed += label != "figure-eight" and (err > target or lost == "L")
                cells.append(f"{100 * err:6.2f}% {drift:4.1f}d {s['realtime_rate']:4.2f}x"
                             f"{lost:>2s}".rjust(24))
        print(f"{_label(spec):44s} " + " ".join(cells))
    for stat, fn in (("median", np.median), ("worst", np.max)):
        cells = []
        for _, *names in gaits:
            for name in names:
                v = np.array(columns.get(name, [(np.nan,) * 3]))
                rate = np.median(v[:, 2]) if stat == "median" else v[:, 2].min()
                cells.append(f"{100 * fn(v[:, 0]):6.2f}% {fn(v[:, 1]):4.1f}d {rate:4.2f}x  "
                             .rjust(24))
        print(f"{stat:44s} " + " ".join(cells))
    print("each cell: rms radial error of the fit (relative to the mean radius), the pose "
          "estimate's drift at the end (deg), the real-time rate with another run beside it, "
          "L if the grasp was lost; failed: no fit (the run's fit_error).  Targets (planned and "
          f"directed, in {duration:g} s): {100 * targets[0]:g} % exact, "
          f"{100 * targets[1]:g} % tactile.")
    _true_pose_table(objects, gaits, rows, duration, reach)
    return missed


def _true_pose_table(objects, gaits, rows, duration, reach) -> None:
    """The same runs' samples placed by the object's true pose instead of the estimate
    (``true_pose_rms_radial_error_rel``): the error the coverage alone leaves."""
    print()
    print("the same samples placed by the true pose (the coverage's share; the rest of the "
          "error above is the pose estimate's)")
    _print_head(gaits)
    columns: dict = {}
    for spec in objects:
        cells = []
        for _, *names in gaits:
            for name in names:
                value = rows[(name, spec, duration, reach)].get("true_pose_rms_radial_error_rel")
                if value is None:
                    cells.append(f"{'-':>24s}")
                    continue
                columns.setdefault(name, []).append(value)
                cells.append(f"{100 * value:6.2f}%".rjust(24))
        print(f"{_label(spec):44s} " + " ".join(cells))
    for stat, fn in (("median", np.median), ("worst", np.max)):
        print(f"{stat:44s} " + " ".join(
            f"{100 * fn(columns.get(name, [np.nan])):6.2f}%".rjust(24)
            for _, *names in gaits for name in names))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--plot", help="PNG of the error against exploration time")
    parser.add_argument("--speed", type=int, default=None, metavar="N",
                        help="only the speed table: the scenario's ellipsoid and N more "
                             "(seeded), exploration against the bare station")
    parser.add_argument("--speed-duration", type=float, default=6.0)
    parser.add_argument("--planned", type=int, default=None, metavar="N",
                        help="only the gaits' table: the planned and directed gaits against the "
                             "figure-eight on the scenario's ellipsoid and N random ones")
    parser.add_argument("--planned-duration", type=float, default=10.0)
    parser.add_argument("--planned-reach", type=float, default=None,
                        help="exploration.planned_reach of the planned runs (m)")
    parser.add_argument("--cone", action="store_true",
                        help="only the gaits' table on the Fig. 16 cone, from three starts")
    parser.add_argument("--cone-duration", type=float, default=30.0)
    args = parser.parse_args(argv)
    if args.cone:
        cone_table(args.cone_duration, args.planned_reach)
        return 0
    if args.planned is not None:
        planned_table(args.planned, args.planned_duration, args.planned_reach)
        return 0
    if args.speed is not None:
        speed_table(args.speed, args.speed_duration)
        return 0
    jobs = [(label, name, text, args.duration) for label, name, text, _ in RUNS]
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=len(jobs)) as pool:
        rows = list(pool.map(_run, jobs))
    wall = time.perf_counter() - start
    print(f"Exploration by rolling, {args.duration:g} s simulated per run, "
          f"{len(jobs)} runs side by side ({wall:.0f} s wall)\n")
    head = (f"{'object':12s} {'scenario':16s} {'samples':>7s} {'cover':>5s} {'drift':>13s} "
            f"{'RT':>5s} {'L':>2s} {'w':>3s} {'rms err':>8s} {'target':>6s} {'Hausd.':>7s}  "
            + "  ".join(f"L={d}" for d in DEGREES) + "  other w")
    print(head)
    print("-" * len(head))
    for row, (_, _, _, target) in zip(rows, RUNS):
        s = row["summary"]
        err = s.get("rms_radial_error_rel", float("nan"))
        sweep = "  ".join(
            f"{100 * row['sweep'][d]['rms_radial_error_rel']:4.1f}%"
            if "rms_radial_error_rel" in row["sweep"][d] else " -- " for d in DEGREES)
        drift = (f"{1e3 * s['pose_drift_position_m']:.2f}mm "
                 f"{np.degrees(s['pose_drift_angle_rad']):.1f}d")
        rt = s["realtime_rate"] or float("nan")
        lost = ("" if s["grasp_lost_at_s"] is None
                else f"  (grasp lost at {s['grasp_lost_at_s']:.2f} s)")
        other, other_error = row["other"]
        print(f"{row['label']:12s} {row['scenario']:16s} {s['samples']:7d} {s['coverage']:5.2f} "
              f"{drift:>13s} {rt:5.2f} {row['degree']:2d} {row['weighting'][:3]:>3s} "
              f"{100 * err:7.2f}% {100 * target:5.0f}% "
              f"{1e3 * s.get('hausdorff', float('nan')):5.2f}mm  {sweep}  "
              f"{other[:3]} {100 * other_error:.2f}%{lost}")
    print("\nrms err: rms over 2000 rays of the fit's radius minus the true one, relative to the "
          "mean radius, at the scenario's degree and lambda; L=d: the same samples fitted at "
          "degree d. w: the fit's weighting (sam: every sample once; dir: every sampled "
          "direction once); other w: the same samples at the scenario's degree with the other "
          "weighting. drift: the pose estimate's error at the end (frames aligned at the "
          "start). RT: real-time rate of each run while all ran at once.")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        for row in rows:
            t, e = np.array(row["history"]).T
            ax.plot(t, 100 * e, "o-", label=f"{row['label']} {row['scenario']}")
        ax.set_xlabel("exploration time (s)")
        ax.set_ylabel("rms radial error (% of mean radius)")
        ax.set_yscale("log")
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.plot, dpi=110)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
