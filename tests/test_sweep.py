"""Sweeps of the pipeline (drake_dxgrip.sweep, `dxgrip sweep`): the sweep file's cells and its
errors, the table's files, and one small sweep run on both engines, which must give the same
table, resumed without running again, and equal to the pipeline run directly."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drake_dxgrip.errors import SweepError
from drake_dxgrip.sweep import (
    COLUMNS,
    TIMING_COLUMNS,
    SweepCell,
    cell_id,
    cell_scenarios,
    load_sweep,
    named_sweeps,
    read_table,
    run_sweep,
    write_table,
)

TINY = Path(__file__).parent / "sweeps" / "tiny.yaml"


def _write(tmp_path, text: str) -> Path:
    path = tmp_path / "sweep.yaml"
    path.write_text(text)
    return path


def test_the_grid_is_the_cross_product_times_the_seeds(tmp_path):
    spec, cells = load_sweep(_write(tmp_path, """
base: {object: "sphere:0.022", goal_rpy_deg: [10, 0, 0]}
grid:
  closed_loop: ["off", mocap]
  goal_rpy_deg: [[10, 0, 0], [0, 20, 30]]
  friction_scale: [0.7, 1.0, 1.3]
seeds: [3, 4]
"""))
    assert len(cells) == 2 * 2 * 3 * 2
    assert {(c.closed_loop, tuple(c.goal_rpy_deg), c.friction_scale, c.seed) for c in cells} \
        == {(loop, goal, f, s) for loop in ("off", "mocap") for goal in ((10, 0, 0), (0, 20, 30))
            for f in (0.7, 1.0, 1.3) for s in (3, 4)}
    assert all(c.object == "sphere:0.022" for c in cells)
    ids = [cell_id(c) for c in cells]
    assert len(set(ids)) == len(ids)
    # The id is the parameters' alone: the same cell from another file has the same id.
    assert cell_id(SweepCell(object="sphere:0.022", goal_rpy_deg=[10, 0, 0], closed_loop="off",
                             friction_scale=0.7, seed=3)) in ids


def test_random_cells_are_drawn_from_the_seed_within_the_ranges(tmp_path):
    text = """
random:
  count: 6
  uniform: {friction_scale: [0.7, 1.3]}
  choice: {closed_loop: ["off", mocap], degree: [4, 6]}
  ellipsoid_semi_axes: [0.020, 0.035]
  ellipsoid_max_aspect: 1.4
seed: 11
"""
    _, cells = load_sweep(_write(tmp_path, text))
    _, again = load_sweep(_write(tmp_path, text))
    assert cells == again and len(cells) == 6
    _, other = load_sweep(_write(tmp_path, text.replace("seed: 11", "seed: 12")))
    assert [c.object for c in other] != [c.object for c in cells]
    for c in cells:
        a = np.array([float(v) for v in c.object.split(":")[1].split(",")])
        assert np.all((a >= 0.020) & (a <= 0.035)) and a.max() <= 1.4 * a.min()
        assert 0.7 <= c.friction_scale <= 1.3 and c.closed_loop in ("off", "mocap")
        assert c.degree in (4, 6) and c.seed == 11
    assert len({c.object for c in cells}) == 6


@pytest.mark.parametrize("text, message", [
    ("grid: {objects: [sphere:0.02]}", r"unknown key 'objects' in 'grid'"),
    ("base: {friction: 0.7}", r"unknown key 'friction' in 'base'"),
    ("grid: {closed_loop: []}", r"grid\.closed_loop is an empty list"),
    ("grid: {closed_loop: [off]}",
     r"'grid\.closed_loop\[0\]' must be a string, got a boolean.*quote"),
    ("random: {uniform: {friction_scale: [0.7, 1.3]}}", r"random\.count is 0"),
    ("random: {count: 2, uniform: {friction_scale: [1.3, 0.7]}}", r"low <= high"),
    ("grid: {closed_loop: [mocapp]}", r"cell 0 .*closed_loop"),
    ("grid: {friction_scale: [-0.5]}", r"cell 0 .*friction_scale"),
    ("base: {object: 'ellipsoid:0.03'}", r"cell 0 .*object"),
])
def test_a_bad_sweep_file_is_an_error_naming_what_is_wrong(tmp_path, text, message):
    with pytest.raises(SweepError, match=message):
        load_sweep(_write(tmp_path, text))


def test_a_sweep_that_does_not_exist_names_the_named_ones():
    assert "smoke" in named_sweeps()
    with pytest.raises(SweepError, match=r"no sweep file 'smok'.*'smoke'"):
        load_sweep("smok")


def test_the_named_smoke_sweep_is_a_handful_of_cells():
    spec, cells = load_sweep("smoke")
    assert 2 <= len(cells) <= 8 and spec.description
    assert {c.closed_loop for c in cells} == {"off", "mocap"}


def test_a_cell_sets_the_scenarios_it_names():
    cell = SweepCell(object="sphere:0.022", goal_rpy_deg=[5, 0, 10], closed_loop="estimate",
                     explore_duration=7.0, contacts="tactile", degree=6, regularization="1e-5",
                     force_noise=0.01, torque_noise=1e-4, friction_scale=0.8,
                     planned_object_scale=1.05, mocap_angle_noise_deg=0.3, seed=9)
    explore, execute = cell_scenarios(cell)
    assert explore.object == execute.object == "sphere:0.022" and explore.duration == 7.0
    e = explore.exploration
    assert (e.contacts, e.degree, e.regularization, e.seed) == ("tactile", 6, "1e-5", 9)
    for s in (explore, execute):
        assert s.pad_contact.friction_scale == 0.8
        assert (s.ft_sensor.noise_std_force, s.ft_sensor.noise_std_torque, s.ft_sensor.seed) \
            == (0.01, 1e-4, 9)
    x = execute.execution
    assert x.goal_rpy_deg == [5, 0, 10] and x.planned_object_scale == 1.05
    assert (x.closed_loop.mode, x.closed_loop.seed, x.closed_loop.angle_noise_deg) \
        == ("estimate", 9, 0.3)


def _rows():
    base = {k: None for k, _ in COLUMNS} | {"error": "", "status": "failed"}
    return [base | {"cell_id": "b", "object": "sphere:0.02", "closed_loop": "off",
                    "contacts": "tactile", "regularization": "", "seed": 1,
                    "friction_scale": 0.7, "angle_error_deg": 0.1 + 0.2,
                    "error": "PlanningError: x, y"},
            base | {"cell_id": "a", "object": "ellipsoid:0.03,0.025,0.022",
                    "closed_loop": "mocap", "contacts": "contact_results",
                    "regularization": "1e-6", "seed": 0, "degree": 4, "replans": 3,
                    "status": "reached", "contact_error_m": 1.0 / 3.0}]


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_a_table_reads_back_as_it_was_written(tmp_path, suffix):
    path = tmp_path / f"t{suffix}"
    write_table(path, _rows())
    back = read_table(path)
    assert [r["cell_id"] for r in back] == ["a", "b"]  # sorted by cell
    assert back == sorted(_rows(), key=lambda r: r["cell_id"])  # floats exactly


def test_a_file_that_is_not_a_sweep_table_is_refused(tmp_path):
    path = tmp_path / "other.csv"
    path.write_text("a,b\n1,2\n")
    with pytest.raises(SweepError, match="not a sweep's results file"):
        read_table(path)
    with pytest.raises(SweepError, match="unknown sweep engine 'dask'"):
        run_sweep([SweepCell()], engine="dask")


def _without_timing(rows):
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


@pytest.mark.slow
def test_a_sweep_gives_one_table_on_both_engines_and_resumes(tmp_path):
    """tests/sweeps/tiny.yaml: a sphere explored for 4 s and turned 30 deg open loop, and the
    same explored for 1 s, too little to plan on.  Local and Ray give the same table (every
    column but the wall times, to the last bit); the cell that ran equals `dxgrip pipeline`
    run with its parameters; the one that cannot be planned on is a failed row with the planner's
    reason; a rerun on the same file runs nothing and changes nothing."""
    _, cells = load_sweep(TINY)
    local = run_sweep(cells, tmp_path / "local.csv", engine="local", workers=2)
    ray = run_sweep(cells, tmp_path / "ray.parquet", engine="ray", workers=2)
    assert local.ran == ray.ran == 2 and local.kept == 0
    assert _without_timing(local.rows) == _without_timing(ray.rows)
    assert _without_timing(read_table(tmp_path / "local.csv")) == _without_timing(local.rows)
    by_duration = {r["explore_duration"]: r for r in local.rows}
    failed, ran = by_duration[1.0], by_duration[4.0]
    assert failed["status"] == "failed" and failed["angle_error_deg"] is None
    assert failed["error"].startswith("PlanningError: the reconstruction cannot be planned on")
    # The cell that ran is `dxgrip pipeline` with its parameters, to the last bit (with one
    # BLAS thread, as the workers have: a thread count changes the order of sums, and the
    # planner turns one rounding into another plan).
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    done = subprocess.run([sys.executable, "-m", "drake_dxgrip.cli", "pipeline", "--object",
                           "sphere:0.022", "--goal-rpy-deg", "0", "0", "30", "--explore-duration",
                           "4", "--closed-loop", "off", "--json", "--quiet"],
                          capture_output=True, text=True, timeout=600, env=env)
    direct = json.loads(done.stdout)
    assert ran["status"] in ("reached", "missed") and ran["replans"] == 0
    assert ran["angle_error_deg"] == direct["error"]["angle_deg"]
    assert ran["contact_error_m"] == direct["error"]["contact_m"]
    assert ran["recon_rms_rel"] == direct["reconstruction"]["rms_radial_error_rel"]
    assert ran["first_angle_error_deg"] == ran["angle_error_deg"]  # open loop
    assert 0.0 < ran["recon_rms_rel"] < 0.1 and ran["recon_coverage"] >= 0.9
    assert ran["status"] == ("reached" if done.returncode == 0 else "missed")
    # Resumed: nothing runs, the table is the same.
    again = run_sweep(cells, tmp_path / "local.csv", engine="local")
    assert (again.ran, again.kept) == (0, 2) and again.rows == local.rows
    # The command line on the finished table: its summary, the plot, exit 1 for the failed
    # cell, which --retry-failed would run again.
    png = tmp_path / "sweep.png"
    cmd = [sys.executable, "-m", "drake_dxgrip.cli", "sweep", str(TINY), "--out",
           str(tmp_path / "local.csv"), "--plot", str(png), "--json", "--quiet"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stderr
    assert "1 of 2 cells failed" in done.stderr
    assert ("1 of 2 cells missed their goal" in done.stderr) == (ran["status"] == "missed")
    summary = json.loads(done.stdout)
    assert (summary["ran"], summary["kept"], summary["status"]) == (0, 2, {
        "failed": 1, ran["status"]: 1})
    assert summary["by_loop"]["off"]["ran"] == 1 and png.stat().st_size > 10_000
    failed_cell = next(c for c in cells if c.explore_duration == 1.0)
    retry = run_sweep([failed_cell], tmp_path / "local.csv", retry_failed=True, workers=1)
    assert (retry.ran, retry.kept) == (1, 0) and retry.rows[0]["status"] == "failed"
    assert len(read_table(tmp_path / "local.csv")) == 2  # the other cell's row is kept


@pytest.mark.parametrize("argv, message", [
    (["smoke", "--engine", "dask"], "unknown sweep engine 'dask'"),
    (["smoke", "--workers", "0"], "workers must be at least 1, got 0"),
    (["smoke", "--address", "10.0.0.1:6379"], "an address .* is for --engine ray"),
    (["smoke", "--out", "results.xlsx"], "--out"),
    (["no_such_sweep"], "no sweep file 'no_such_sweep'"),
])
def test_the_command_line_refuses_a_bad_sweep_before_running(dxgrip, tmp_path, monkeypatch,
                                                              argv, message):
    import re

    monkeypatch.chdir(tmp_path)
    rc, out, err = dxgrip("sweep", *argv, "--quiet")
    assert rc == 2 and re.search(message, err), err
    assert "SweepError" in err or "OutputError" in err
    assert list(tmp_path.iterdir()) == []  # nothing written
