"""Cost and accuracy of the spherical-harmonic shape reconstruction (MATH.md §2, paper Fig. 15).

Run:  python benchmarks/bench_reconstruction.py [--repeats N] [--samples K] [--plot PATH]

Prints, every figure measured in this run:

1. Online update cost per sample at degree 9 (100 coefficients; issue 5's target: at most
   20 us): single-point ``add`` and batched ``add((n, 3))``; the solve at a fixed lambda
   (weighting samples and directions) and with GCV; a deep copy (what Drake pays to clone the
   reconstructor's state at every update). Medians over repeats.
2. A sweep over degree (3 .. 11) and lambda (1e-6 .. 1) plus GCV, on a noisy ellipsoid
   (0.04, 0.03, 0.025) m and on the paper's Fig. 16 cone-with-sphere (a crease and an apex:
   not band-limited), ``K`` seeded random contact points with 0.2 mm noise per coordinate.
   The error is the area-weighted rms radial error against the true radius on a 1 deg grid,
   relative to the mean radius.

With ``--plot PATH`` it writes a figure like the paper's Fig. 15: one row per (object, degree),
the truth and the under-regularised, GCV and over-regularised fits as radius maps
(azimuth x elevation, shared colour scale per row), plus the GCV fit's pointwise std.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import numpy as np

from drake_dxgrip.geometry.surfaces import Ellipsoid
from drake_dxgrip.objects import CONE_SPHERE_DEFAULT, cone_sphere_radius
from drake_dxgrip.reconstruction import OnlineSphericalHarmonicFit, fit_spherical_harmonics

AXES = (0.04, 0.03, 0.025)
NOISE = 2e-4
DEGREES = (3, 5, 7, 9, 11)
LAMBDAS = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1e0)


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def directions(u, v):
    cv = np.cos(v)
    return np.stack([cv * np.cos(u), cv * np.sin(u), np.sin(v)], axis=-1)


def objects():
    ellipsoid = Ellipsoid(*AXES)
    return {
        "ellipsoid": lambda u, v: ellipsoid.radius(u, v),
        "cone_sphere": lambda u, v: cone_sphere_radius(directions(u, v), *CONE_SPHERE_DEFAULT),
    }


def sample(radius, k, seed):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(k, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    u, v = np.arctan2(d[:, 1], d[:, 0]), np.arcsin(d[:, 2])
    points = radius(u, v)[:, None] * d
    return points + rng.normal(scale=NOISE, size=points.shape)


GRID_U, GRID_V = np.meshgrid(np.radians(np.arange(-180.0, 180.5, 1.0)),
                             np.radians(np.arange(-90.0, 90.5, 1.0)))
WEIGHTS = np.cos(GRID_V)


def relative_error(fit, truth):
    err = fit.radius(GRID_U, GRID_V) - truth
    return float(np.sqrt(np.sum(WEIGHTS * err**2) / WEIGHTS.sum()) / np.mean(truth))


def timing_table(repeats):
    rng = np.random.default_rng(0)
    d = rng.normal(size=(10240, 3))
    points = 0.03 * d / np.linalg.norm(d, axis=1, keepdims=True)

    def single():
        fit = OnlineSphericalHarmonicFit(9)
        for p in points:
            fit.add(p)

    def batched():
        OnlineSphericalHarmonicFit(9).add(points)

    fit = OnlineSphericalHarmonicFit(9)
    fit.add(points)
    rows = [
        ("add(p), one point at a time", median_time(single, repeats) / len(points) * 1e6,
         "us/sample"),
        ("add(points), (10240, 3) at once", median_time(batched, repeats) / len(points) * 1e6,
         "us/sample"),
        ("solve(1e-4)", median_time(lambda: fit.solve(1e-4), repeats) * 1e3, "ms"),
        ("solve(1e-4, weighting='directions')",
         median_time(lambda: fit.solve(1e-4, weighting="directions"), repeats) * 1e3, "ms"),
        ("solve('gcv')", median_time(lambda: fit.solve("gcv"), repeats) * 1e3, "ms"),
        ("coverage()", median_time(fit.coverage, repeats) * 1e3, "ms"),
        # Drake clones the reconstructor's abstract state, this object, at every update.
        ("copy.deepcopy(fit)", median_time(lambda: copy.deepcopy(fit), repeats) * 1e6, "us"),
    ]
    print(f"\nOnline reconstruction, degree 9 (100 coefficients), median of {repeats} repeats")
    print(f"{'operation':<38} {'time':>10}")
    for name, value, unit in rows:
        print(f"{name:<38} {value:>7.2f} {unit}")


def sweep(k):
    print(f"\nSweep: rms radial error / mean radius (%), k = {k} samples, {NOISE * 1e3:.1f} mm "
          "noise per coordinate; last columns: GCV error and its lambda")
    results = {}
    for name, radius in objects().items():
        points = sample(radius, k, seed=1)
        truth = radius(GRID_U, GRID_V)
        print(f"\n{name}")
        print("degree " + "".join(f"{lam:>9.0e}" for lam in LAMBDAS) + f"{'GCV':>9}{'lambda':>10}")
        for degree in DEGREES:
            errors = [relative_error(fit_spherical_harmonics(points, degree, lam), truth)
                      for lam in LAMBDAS]
            gcv = fit_spherical_harmonics(points, degree, "gcv")
            e_gcv = relative_error(gcv, truth)
            results[name, degree] = (errors, e_gcv, gcv.regularization)
            print(f"{degree:>6} " + "".join(f"{100 * e:>9.3f}" for e in errors)
                  + f"{100 * e_gcv:>9.3f}{gcv.regularization:>10.2e}")
    return results


def plot(path, k):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [("ellipsoid", 9, k // 4), ("ellipsoid", 11, k), ("cone_sphere", 7, k),
            ("cone_sphere", 11, k)]
    cols = ["truth", "under: lambda = 1e-9", "GCV", "over: lambda = 1e-2", "GCV std (mm)"]
    fig, axes = plt.subplots(len(rows), len(cols), figsize=(3.2 * len(cols), 2.0 * len(rows)),
                             constrained_layout=True)
    extent = (-180, 180, -90, 90)
    for r, (name, degree, n) in enumerate(rows):
        radius = objects()[name]
        points = sample(radius, n, seed=2)
        truth = radius(GRID_U, GRID_V)
        fits = [fit_spherical_harmonics(points, degree, lam) for lam in (1e-9, "gcv", 1e-2)]
        maps = [truth] + [f.radius(GRID_U, GRID_V) for f in fits]
        lo, hi = np.percentile(truth, [0, 100])
        for c, m in enumerate(maps):
            ax = axes[r, c]
            im = ax.imshow(1e3 * m, origin="lower", extent=extent, vmin=1e3 * lo, vmax=1e3 * hi,
                           cmap="viridis", aspect="auto")
            title = cols[c] if c != 2 else f"GCV: lambda = {fits[1].regularization:.1e}"
            if c:
                title += f"\nerr {100 * relative_error(fits[c - 1], truth):.2f} %"
            ax.set_title(title, fontsize=8)
        fig.colorbar(im, ax=axes[r, :4], shrink=0.8, label="radius (mm)")
        std = fits[1].radius_std(GRID_U, GRID_V)
        im = axes[r, 4].imshow(1e3 * std, origin="lower", extent=extent, cmap="magma",
                               aspect="auto")
        axes[r, 4].set_title(cols[4], fontsize=8)
        fig.colorbar(im, ax=axes[r, 4], shrink=0.8)
        axes[r, 0].set_ylabel(f"{name}\nL = {degree}, k = {n}\nelevation (deg)", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("azimuth (deg)", fontsize=8)
    for ax in axes.ravel():
        ax.tick_params(labelsize=7)
    fig.savefig(path, dpi=110)
    print(f"\nwrote {path}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--samples", type=int, default=400, help="contact points per object")
    parser.add_argument("--plot", metavar="PATH", help="write a Fig. 15-like figure")
    args = parser.parse_args(argv)
    timing_table(args.repeats)
    sweep(args.samples)
    if args.plot:
        plot(args.plot, args.samples)


if __name__ == "__main__":
    main()
