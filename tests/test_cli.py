"""The ``dxgrip`` command line, every subcommand run in process as a user types it (the
``dxgrip`` fixture of conftest.py: exit code, stdout, stderr): demo, plan, simulate, explore
and their errors."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh

ELLIPSOID = (0.03, 0.025, 0.022)  # the explore scenario's object, semi-axes in metres
TEST_SCENARIOS = Path(__file__).resolve().parent / "scenarios.yaml"  # Defaults, OneOfEverything


def test_demo_prints_consistent_figures(tmp_path, dxgrip):
    plot = tmp_path / "demo.png"
    rc, out, err = dxgrip("demo", "--json", "--plot", plot)
    assert rc == 0, err
    summary = json.loads(out)
    assert plot.stat().st_size > 10_000
    assert summary["geodesic_end_error_m"] < 1e-8
    assert summary["loop_closure_error_m"] < 1e-8
    assert summary["loop_holonomy_rad"] == pytest.approx(summary["loop_gauss_bonnet_rad"],
                                                         abs=1e-6)
    assert summary["loop_holonomy_rad"] > 0.05
    assert summary["random_path_length_m"] == 1.0
    # The corridor plan, rolled, ends inside its 1 % tolerance (10 mm, 3.6 deg).
    assert summary["plan_position_error_m"] <= 0.01
    assert summary["plan_angle_error_deg"] <= 3.6
    assert summary["plan_moves"] <= summary["plan_move_bound"]
    # Its goal is 1 m along the corridor: at least 1 m of rolling.
    assert 1.0 - 1e-9 <= summary["plan_lower_bound_m"] <= summary["plan_rolled_length_m"]
    # The simulated DxGrip-II rolls the sphere as the kinematics says (2 %).
    assert summary["station_roll_rad"] == pytest.approx(summary["station_roll_expected_rad"],
                                                        rel=0.02)


def test_bad_arguments_get_the_usage(dxgrip):
    rc, _, err = dxgrip("demo", "--seed", "x")
    assert rc == 2 and "invalid int value" in err


def test_plan_writes_plan_json_summary_and_plot(tmp_path, dxgrip):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("object: sphere:0.05\n"
                        "goal: {contact: [0.1, 0.03], rpy_deg: [0, 30, 0]}\n"
                        "tolerance: {position: 0.002, angle_deg: 0.5}\n")
    out, plot = tmp_path / "plan.json", tmp_path / "plan.png"
    rc, stdout, err = dxgrip("plan", scenario, "--out", out, "--json", "--plot", plot)
    assert rc == 0, err
    summary = json.loads(stdout)
    assert summary["moves"] <= summary["move_bound"]
    assert "[" in err  # the progress display
    data = json.loads(out.read_text())
    for key in ("start_pose", "goal_pose", "plane_path", "predicted_final_pose",
                "planning_time_s", "move_bound"):
        assert key in data
    assert np.array(data["start_pose"]).shape == (4, 4)
    assert np.array(data["plane_path"]).shape[1] == 2
    assert plot.stat().st_size > 10_000
    # The rolling length and its lower bound: here the plane displacement to the goal contact
    # (the great-circle distance between the contacts on the sphere is 0.05 m x 30 deg).
    for d in (summary, data):
        assert d["rolling_length_m"] == d["path_length_m"] > 0
        assert d["lower_bound_m"] == pytest.approx(np.hypot(0.1, 0.03), abs=1e-9)
        assert d["lower_bound_m"] <= d["rolling_length_m"]
    # The paper's corridor: 1 m along it, so at least 1 m of rolling.
    rc, stdout, err = dxgrip("plan", "--scenario", "paper_corridor", "--json", "--quiet",
                             "--out", out)
    assert rc == 0, err
    summary, data = json.loads(stdout), json.loads(out.read_text())
    for d in (summary, data):
        assert d["rolling_length_m"] == d["path_length_m"]
        assert 1.0 - 1e-9 <= d["lower_bound_m"] <= d["rolling_length_m"]
        assert d["lower_bound_kind"] == "geodesic"
    assert summary["lower_bound_m"] == data["lower_bound_m"]
    # The scenario text is merged over the file.
    rc, _, err = dxgrip("plan", scenario, "--scenario-text",
                        "tolerance: {position: -1}", "--quiet")
    assert rc == 2 and "tolerance.position" in err


def test_plan_takes_a_named_scenario_of_a_file_or_of_planning_yaml(tmp_path, dxgrip):
    scenarios = tmp_path / "mine.yaml"
    scenarios.write_text("near:\n  object: sphere:0.05\n  goal: {contact: [0.05, 0.0]}\n"
                         "far:\n  object: sphere:0.05\n  goal: {contact: [0.3, 0.0]}\n")
    out = tmp_path / "plan.json"
    rc, stdout, err = dxgrip("plan", scenarios, "--scenario", "near", "--json",
                             "--quiet", "--out", out)
    assert rc == 0, err
    assert json.loads(out.read_text())["scenario"] == "near"
    assert json.loads(stdout)["position_error_m"] <= 0.005
    # Without a file, NAME is an entry of models/scenarios/planning.yaml; the scenario text is
    # merged over it (here refused: nothing is planned).
    rc, _, err = dxgrip("plan", "--scenario", "paper_corridor", "--scenario-text",
                        "tolerance: {position: -1}", "--quiet")
    assert rc == 2
    assert ("scenario field 'tolerance.position' must be a positive number of metres, got "
            "-1.0") in err
    rc, _, err = dxgrip("plan", "--scenario", "corridor", "--quiet")
    assert rc == 2 and ("has no scenario named 'corridor' (top-level keys: pad_reorient, "
                        "paper_corridor)") in err
    rc, _, err = dxgrip("plan", scenarios, "--scenario", "middle", "--quiet")
    assert rc == 2 and "has no scenario named 'middle' (top-level keys: far, near)" in err
    rc, _, err = dxgrip("plan", "--quiet")
    assert rc == 2 and "no scenario given: give a SCENARIO_FILE, --scenario NAME" in err


def test_plan_with_a_bare_scenario_name_still_works_with_a_deprecation_note(dxgrip):
    rc, _, err = dxgrip("plan", "paper_corridor", "--scenario-text",
                        "tolerance: {position: -1}", "--quiet")
    assert rc == 2 and "'tolerance.position'" in err  # paper_corridor was loaded
    assert err.splitlines()[0] == ("dxgrip plan: a scenario name as the scenario file is "
                                   "deprecated: use --scenario paper_corridor")
    rc, _, err = dxgrip("plan", "paper_corridor", "--scenario", "paper_corridor")
    assert rc == 2 and "scenario file 'paper_corridor' does not exist" in err


def test_plan_shows_the_deprecations_of_an_old_scenario_file(tmp_path, dxgrip):
    old = tmp_path / "old.yaml"
    old.write_text("object: {sphere: 0.05}\ngoal: {contact: [0.05, 0.0]}\n"
                   "planner: {time_limit_s: 5.0}\n")
    rc, stdout, err = dxgrip("plan", old, "--json", "--quiet")
    assert rc == 0, err
    assert ("dxgrip plan: DeprecationWarning: scenario field 'object' as a mapping is deprecated: "
            "write the object spec, 'object: sphere:0.05'") in err
    assert ("dxgrip plan: DeprecationWarning: scenario key 'planner.time_limit_s' is deprecated: "
            "write 'planner.time_limit'") in err
    assert json.loads(stdout)["object"] == "Sphere(radius=0.05)"


def test_simulate_without_a_scenario_simulates_the_defaults(dxgrip):
    rc, out, err = dxgrip("simulate", "--duration", "0.05", "--json", "--quiet")
    assert rc == 0, err
    summary = json.loads(out)
    assert summary["scenario"] == "Defaults" and summary["object"] == "sphere:0.025"
    assert summary["sim_time_s"] == pytest.approx(0.05)


def test_simulate_takes_a_named_scenario_of_a_file(dxgrip):
    rc, out, err = dxgrip("simulate", TEST_SCENARIOS, "--scenario", "OneOfEverything",
                          "--duration", "0.05", "--json", "--quiet")
    assert rc == 0, err
    assert json.loads(out)["object"] == "ellipsoid:0.03,0.025,0.02"
    rc, _, err = dxgrip("simulate", "--scenario", "OneOfEverything", "--quiet")
    assert rc == 2 and "no station scenario named 'OneOfEverything'" in err


def test_simulate_shows_the_deprecation_of_an_old_key(dxgrip):
    rc, out, err = dxgrip("simulate", "--scenario", "hold_sphere", "--scenario-text",
                          "duration_s: 0.05", "--json", "--quiet")
    assert rc == 0, err
    assert json.loads(out)["sim_time_s"] == pytest.approx(0.05)
    assert ("dxgrip simulate: DeprecationWarning: scenario key 'duration_s' is deprecated: "
            "write 'duration' (same value and units) (in --scenario-text)") in err


def test_simulate_prints_the_summary_and_writes_a_replay(tmp_path, dxgrip):
    html = tmp_path / "replay.html"
    rc, out, err = dxgrip("simulate", "--scenario", "roll_sphere", "--object",
                          "sphere:0.024", "--duration", "0.2", "--json", "--html", html,
                          "--quiet")
    assert rc == 0, err
    summary = json.loads(out)
    assert summary["object"] == "sphere:0.024"
    assert summary["sim_time_s"] == pytest.approx(0.2)
    assert summary["realtime_rate"] == pytest.approx(
        summary["sim_time_s"] / summary["wall_time_s"])
    for body in ("object", "upper_pad", "lower_pad"):
        assert np.array(summary["poses"][body]["initial"]).shape == (4, 4)
        assert np.array(summary["poses"][body]["final"]).shape == (4, 4)
    assert html.stat().st_size > 100_000
    rc, _, err = dxgrip("simulate", "--scenario", "hold_sphere", "--scenario-text",
                        "object_mas: 1")
    assert rc == 2
    assert "unknown key 'object_mas' in the scenario (known keys: plant_config" in err
    assert err.rstrip().endswith("(in --scenario-text)")


def test_explore_reports_too_little_coverage_and_keeps_the_samples(tmp_path, dxgrip):
    rc, out, err = dxgrip("explore", "--object", "sphere:0.025", "--duration", "1.5",
                          "--json", "--quiet", "--scenario-text",
               "{grasp: {initial_separation: 0.0505}, "
               "exploration: {degree: 12, weighting: samples, sample_steps: 1}}",
               "--out", str(tmp_path / "r.npz"))
    summary = json.loads(out)
    assert rc == 1
    assert summary["samples"] > 100 and summary["grasp_lost_at_s"] is None
    assert summary["coverage"] < 0.5
    assert f"{summary['coverage']:.3f}" in err and "too little coverage" in err
    assert not (tmp_path / "r.npz").exists()


def test_explore_reports_a_jaw_command_beyond_the_crank_limits(dxgrip):
    """A 24 mm ball: at its 22 mm grasp the jaws reach about 30 mm of offset, and the gait's
    34 mm sweeps ask for more.  The run goes on (the cranks' stops hold) and says when."""
    rc, out, err = dxgrip("explore", "--object", "sphere:0.012", "--duration", "2.5",
                          "--json", "--quiet", "--scenario-text",
                          "{grasp: {initial_separation: 0.026}, exploration: {degree: 2}}")
    summary = json.loads(out)
    assert rc == 0 and summary["grasp_lost_at_s"] is None
    assert 0.6 < summary["jaw_beyond_limits_at_s"] < 2.5
    assert summary["duration_s"] == pytest.approx(2.5)
    assert f"{summary['jaw_beyond_limits_at_s']:.3f} s" in err
    assert "beyond its joint range" in err


def test_explore_rejects_bad_exploration_settings(dxgrip):
    rc, out, err = dxgrip("explore", "--scenario-text",
                          "{exploration: {regularization: '-1'}}", "--duration", "1.0", "--quiet")
    assert rc == 2
    assert "exploration.regularization" in err
    rc, out, err = dxgrip("explore", "--scenario-text", "{exploration: {weighting: cells}}",
               "--duration", "1.0", "--quiet")
    assert rc == 2
    assert "'exploration.weighting': weighting must be one of samples, directions, got 'cells'" \
        in err


def test_explore_reports_a_lost_grasp_and_fits_the_samples_taken(tmp_path, dxgrip):
    """The jaws may not close below 47 mm: once the ellipsoid rolls to show its 44 mm width the
    squeeze vanishes, the grasp is lost, the run stops and what was sampled is still fitted."""
    npz, html = tmp_path / "recon.npz", tmp_path / "explore.html"
    rc, out, err = dxgrip("explore", "--duration", "8", "--json", "--quiet", "--out", npz,
               "--html", str(html), "--mesh", str(tmp_path / "recon.obj"),
               "--scenario-text", "{R_FO_rpy_deg: [90, 0, 0], grasp: "
               "{initial_separation: 0.0505, min_separation: 0.047}}")
    summary = json.loads(out)
    assert rc == 0
    assert 1.0 < summary["grasp_lost_at_s"] < 8.0
    assert summary["duration_s"] == pytest.approx(summary["grasp_lost_at_s"])
    assert "grasp was lost" in err and str(summary["samples"]) in err
    saved = np.load(npz)
    assert len(saved["points_E"]) == summary["samples"] > 400
    assert summary["rms_radial_error_rel"] < 0.05  # a partial exploration, still the ellipsoid
    assert html.stat().st_size > 1e6  # a self-contained replay, the reconstruction drawn in
    mesh = trimesh.load(tmp_path / "recon.obj")
    assert mesh.is_watertight
    # The mesh is in the object's frame O: the ellipsoid's semi-axes within a millimetre.
    np.testing.assert_allclose(mesh.extents / 2, ELLIPSOID, atol=1e-3)


def test_plan_direct_reports_the_shortening(tmp_path, dxgrip):
    # A 5 cm sphere rolled straight 0.1 m turns 2 rad about y: the first direct plan has its
    # guess's loops, the shortening stage brings it towards the straight roll.
    scenario = tmp_path / "s.yaml"
    scenario.write_text("object: sphere:0.05\n"
                        "goal: {contact: [0.1, 0], rpy_deg: [180, 65.40844097, 180]}\n"
                        "planner: {method: direct, optimisation_time_limit: 3}\n")
    out = tmp_path / "plan.json"
    rc, stdout, err = dxgrip("plan", scenario, "--json", "--quiet", "--out", out)
    assert rc == 0, err
    summary, data = json.loads(stdout), json.loads(out.read_text())
    assert summary["method"] == data["method"] == "direct"
    history = data["length_history"]
    assert history[0] == [summary["first_feasible_time_s"], summary["first_feasible_length_m"]]
    assert history[-1][1] == pytest.approx(summary["rolling_length_m"], rel=1e-12)
    assert summary["lower_bound_m"] < summary["rolling_length_m"] < history[0][1]
    rc, stdout, err = dxgrip("plan", scenario, "--quiet")
    assert rc == 0, err
    assert re.search(r"m of rolling \(lower bound 0\.100 m, shortened from \d\.\d+ m found in "
                     r"[\d.]+ s\)", stdout), stdout
