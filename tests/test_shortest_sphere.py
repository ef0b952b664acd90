"""The transcription of benchmarks/bench_shortest_sphere.py (how short a plan that tilts a
sphere inside the pad's disk can be) against a closed form and the project's integrator."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_shortest_sphere.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_shortest_sphere", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("tilt_deg", [60.0, 120.0])
def test_open_end_without_disk_is_the_straight_roll(bench, tilt_deg):
    # With the contact free to end anywhere and no disk, the shortest path is the straight
    # roll r theta (a great circle on the sphere, a straight line on the plane).  And no path
    # can be shorter: the contact's track on the sphere is as long as the one on the plane
    # and joins two points theta apart.  So no converged start may beat it, and the best of
    # a few starts (the others stop in loops, local minima) must equal it.
    bound = bench.RADIUS_MM * np.radians(tilt_deg)
    found = [bench.shortest_tilt(tilt_deg, float("inf"), nodes=40, seed=seed, closed=False,
                                 optimality_tolerance=1e-8)
             for seed in range(4)]
    lengths = [length for ok, length, _, _ in found if ok]
    assert lengths, "no start ended feasible"
    assert min(lengths) >= bound * (1.0 - 1e-3)
    best = min((f for f in found if f[0] and f[3]), key=lambda f: f[1])
    assert best[1] == pytest.approx(bound, rel=1e-3)
    assert np.linalg.norm(best[2][-1] - best[2][0]) == pytest.approx(bound, rel=1e-3)


@pytest.mark.slow
def test_closed_path_in_the_disk_reaches_the_goal_when_rolled(bench):
    # A path back to the centre inside the 18 mm disk: rolled by drake_dxgrip.rolling (exact
    # straight rolls, not the transcription's Cayley steps) it reaches the goal's tilt, and
    # it is much longer than the open-ended straight roll (46 mm): loops cost.
    for seed in range(3):
        ok, length, path, _ = bench.shortest_tilt(120.0, 18.0, nodes=100, seed=seed)
        if ok:
            break
    assert ok, "no start ended feasible"
    assert np.linalg.norm(path[-1]) < 1e-6
    assert np.linalg.norm(path, axis=1).max() <= 18.0 + 1e-6
    assert bench.rolled_tilt_error_deg(path, 120.0) < 0.8
    assert length > 5 * bench.RADIUS_MM * np.radians(120.0)
