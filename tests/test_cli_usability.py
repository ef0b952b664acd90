"""What a user expects of the command line (issue 11, section 4): ``--version``, ``dxgrip
scenarios``, every ``--object`` form in ``--help``, pose matrices on one line in ``--json``, a
progress display that fits the terminal and prints a few lines elsewhere, outputs named, and
plots with axis labels and colour bars.  CLI runs go through the ``dxgrip`` fixture
(conftest.py): exit code, stdout, stderr."""

import importlib.metadata
import io
import json
import os
import re
import time

import numpy as np
import pytest

from drake_dxgrip.cli import OBJECT_FORMS, _scenario_descriptions
from drake_dxgrip.console import Progress, json_text

#: A planning problem solved in about a second: the paper's ellipsoid 20 cm along its corridor,
#: turned 30 degrees (some 500 moves).
SHORT_PLAN = ("{goal: {contact: [0.2, 0.0], rpy_deg: [0, 0, 30]}, "
              "tolerance: {position: 0.01, angle_deg: 5}}")


# -- --version ---------------------------------------------------------------------------------


def test_version_names_dxgrip_and_drake(dxgrip):
    rc, out, _ = dxgrip("--version")
    assert rc == 0
    assert out.strip() == (f"dxgrip {importlib.metadata.version('drake-dxgrip')} "
                           f"(drake {importlib.metadata.version('drake')})")


# -- dxgrip scenarios --------------------------------------------------------------------------


def test_scenarios_lists_every_named_scenario_with_a_description(dxgrip):
    from drake_dxgrip.planners.scenario import named_scenarios

    from drake_dxgrip.scenario import named_station_scenarios

    rc, out, err = dxgrip("scenarios", "--json")
    assert rc == 0, err
    listed = {s["name"]: s for s in json.loads(out)}
    from drake_dxgrip.sweep import named_sweeps

    planning, station, sweeps = named_scenarios(), named_station_scenarios(), named_sweeps()
    assert set(listed) == set(planning) | set(station) | set(sweeps)
    for name, s in listed.items():
        # One line: the first sentence of the YAML comment right above the entry.
        assert s["description"], f"{name} has no description in {s['file']}"
        assert "\n" not in s["description"] and len(s["description"]) <= 100, s
        assert s["commands"] == (["plan"] if name in planning else
                                 ["sweep"] if name in sweeps else
                                 ["explore"] if name.startswith("explore") else
                                 ["execute"] if name.startswith("execute") else ["simulate"])
    rc, text, _ = dxgrip("scenarios")
    assert rc == 0
    flat = " ".join(text.split())
    for name, s in listed.items():
        assert f"{name} [{s['commands'][0]}]" in flat
        assert " ".join(s["description"].split()) in flat
    assert "dxgrip plan --scenario NAME" in flat and "dxgrip explore --scenario NAME" in flat
    assert "dxgrip sweep NAME" in flat


def test_a_description_is_the_first_sentence_of_the_comment_right_above(tmp_path):
    path = tmp_path / "named.yaml"
    path.write_text("# The file's header, not an entry's.\n"
                    "\n"
                    "# First one: a sphere of 5 cm. More about it that the list leaves out.\n"
                    "#\n"
                    "#   dxgrip simulate --scenario first\n"
                    "first:\n"
                    "  # a comment inside the entry\n"
                    "  object: sphere:0.05\n"
                    "second: {object: sphere:0.02}\n"
                    "# Third, on two lines: the Fig. 16 object\n"
                    "# with its cone (R = 25 mm).  Not this.\n"
                    "third: {}\n")
    assert _scenario_descriptions(path) == {
        "first": "First one: a sphere of 5 cm.", "second": "",
        "third": "Third, on two lines: the Fig. 16 object with its cone (R = 25 mm)."}


# -- --help ------------------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["simulate", "explore"])
def test_help_lists_every_object_form(dxgrip, command):
    from drake_dxgrip.objects import OBJECT_KINDS

    assert {form.split(":")[0].split("[")[0] for form in OBJECT_FORMS} == set(OBJECT_KINDS)
    rc, out, _ = dxgrip(command, "--help")
    assert rc == 0
    flat = " ".join(out.split())
    for form in OBJECT_FORMS:
        assert form in flat, f"{form} missing from dxgrip {command} --help"
    assert "metres" in flat


def test_top_level_help_lists_the_scenarios_command(dxgrip):
    rc, out, _ = dxgrip("--help")
    assert rc == 0 and "scenarios" in out and "--version" in out


# -- --json ------------------------------------------------------------------------------------


def test_json_text_puts_vectors_and_pose_matrices_on_one_line():
    X = np.eye(4).tolist()
    value = {"poses": {"object": {"initial": X, "final": X}}, "path": [[0.0, 0.0]] * 6,
             "xyz": [1.0, 2.0, 3.0], "empty": [], "none": None, "nested": [1, {"a": [2, 3]}]}
    text = json_text(value)
    assert json.loads(text) == value
    lines = text.splitlines()
    assert sum(line.strip().startswith('"initial": [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0')
               for line in lines) == 1
    assert '  "xyz": [1.0, 2.0, 3.0],' in lines
    assert lines.count("    [0.0, 0.0],") == 5  # a path: one row a line


def test_simulate_json_has_one_line_pose_matrices_and_few_progress_lines(dxgrip):
    """Not on a terminal (the test's stderr), the progress display writes a line at 0 %, at
    each quarter and at the end: a few lines within 80 columns, not one per 50 ms chunk."""
    rc, out, err = dxgrip("simulate", "--scenario", "hold_sphere", "--duration", "0.5",
                          "--json")
    assert rc == 0, err
    summary = json.loads(out)
    pose_lines = [line for line in out.splitlines()
                  if re.match(r'\s*"(initial|final)": \[\[', line)]
    assert len(pose_lines) == 2 * len(summary["poses"]) == 6
    for line in pose_lines:
        assert np.array(json.loads(line.split(": ", 1)[1].rstrip(","))).shape == (4, 4)
    progress = [line for line in err.splitlines() if line.startswith("simulate:")]
    assert 3 <= len(progress) <= 6, err
    assert all(len(line) <= 80 for line in progress) and "\r" not in err
    assert progress[-1].startswith("simulate: 100%")


# -- progress ----------------------------------------------------------------------------------


def test_progress_off_a_terminal_writes_a_few_lines_of_at_most_80_columns():
    stream = io.StringIO()
    progress = Progress(True, "plan", stream=stream)
    progress(0, 1, "sampling a collision-free configuration path")
    for j in range(1, 1001):
        progress(j, 1000, f"piece {j}/1000: 900 moves, loops 37.5 mm, a long message " * 2)
    progress.close()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 5  # 0, 25, 50, 75, 100 %
    assert all(len(line) <= 80 for line in lines)
    assert lines[0].startswith("plan:   0%|") and lines[-1].startswith("plan: 100%|")
    quiet = io.StringIO()
    silent = Progress(False, "plan", stream=quiet)
    silent(1, 2, "x")
    silent.close()
    assert quiet.getvalue() == ""


def test_progress_off_a_terminal_shows_where_a_run_stopped_early():
    stream = io.StringIO()
    progress = Progress(True, "explore", stream=stream)
    for t in (0.5, 1.0, 1.5):
        progress(t, 20.0, f"t = {t:.1f} s of 20.0 s")
    progress.close()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2 and "t = 1.5 s of 20.0 s" in lines[-1]


def _read_all(leader):
    """Everything written to a pseudo-terminal whose follower end is closed.

    One ``os.read`` returns what the line discipline has passed on so far, which can
    be a part of it; read until the closed follower ends the stream (Linux raises
    EIO, other systems return nothing)."""
    select = pytest.importorskip("select")
    chunks = []
    while select.select([leader], [], [], 5.0)[0]:
        try:
            chunk = os.read(leader, 1 << 16)
        except OSError:
            break
        if not chunk:
            break
        chunks.append(chunk)
    return b"".join(chunks).decode()


def test_progress_on_a_terminal_is_one_bar_as_wide_as_the_terminal():
    pty = pytest.importorskip("pty")
    fcntl, termios, struct = (pytest.importorskip(m) for m in ("fcntl", "termios", "struct"))
    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 60, 0, 0))
    with os.fdopen(follower, "w") as terminal:
        progress = Progress(True, "explore", stream=terminal)
        for k in range(41):
            progress(0.5 * k, 20.0, f"t = {0.5 * k:.1f} s of 20.0 s")
            time.sleep(0.01)
        progress.close()
        terminal.flush()
    drawn = _read_all(leader)
    os.close(leader)
    redraws = [r for r in re.split(r"[\r\n]+", drawn) if r]
    assert redraws and all(len(r) <= 60 for r in redraws), redraws
    assert drawn.count("\n") == 1  # one line, redrawn in place, ended once
    assert "100%" in redraws[-1]


def test_demo_reports_progress_through_its_phases(dxgrip):
    from drake_dxgrip.demo import run_demo

    calls = []
    run_demo(plot_path=None, plan=False, simulate=False,
             progress=lambda done, total, message: calls.append((done, total, message)))
    done = [c[0] for c in calls]
    assert done == sorted(done) and done[0] == 0 and done[-1] == pytest.approx(100)
    assert all(c[1] == 100 for c in calls)
    rc, _, err = dxgrip("demo", "--no-plan", "--no-simulate", "--no-plot")
    assert rc == 0
    lines = err.splitlines()
    assert 2 <= len(lines) <= 6 and all(line.startswith("demo:") for line in lines), err
    rc, _, err = dxgrip("demo", "--no-plan", "--no-simulate", "--no-plot", "--quiet")
    assert rc == 0 and err == ""


def test_rolling_in_chunks_with_progress_is_the_same_roll():
    from pydrake.math import RollPitchYaw, RotationMatrix

    from drake_dxgrip.demo import random_polyline, roll_with_progress
    from drake_dxgrip.geometry import Ellipsoid
    from drake_dxgrip.rolling import resting_pose, roll_on_plane

    surface = Ellipsoid(0.15, 0.12, 0.08)
    X_PO = resting_pose(surface, (0.0, 0.0), RotationMatrix(RollPitchYaw(0.2, -0.3, 0.1)))
    path = random_polyline(np.random.default_rng(1), 0.8, 60)
    calls = []
    chunked = roll_with_progress(surface, X_PO, path, lambda *a: calls.append(a), chunks=6)
    whole = roll_on_plane(surface, X_PO, path)
    assert [c[0] for c in calls][-1] == 60 and len(calls) == 6
    assert len(chunked.states) == len(whole.states) == 61
    assert chunked.X_PO.IsNearlyEqualTo(whole.X_PO, 1e-9)
    assert chunked.s[-1] == pytest.approx(whole.s[-1], abs=1e-12)
    assert np.all(np.diff(chunked.s) >= 0) and len(chunked.x) == len(chunked.s)


# -- outputs named, summaries with units ------------------------------------------------------


def test_plan_names_the_files_it_wrote(tmp_path, dxgrip):
    out, plot = tmp_path / "plan.json", tmp_path / "plan.png"
    rc, stdout, err = dxgrip("plan", "--scenario", "paper_corridor", "--scenario-text",
                             SHORT_PLAN, "--out", out, "--plot", plot)
    assert rc == 0, err
    assert f"wrote {out} (the plan, JSON), {plot} (its plot)" in stdout
    assert re.search(r"planned in [\d.]+ s: \d+ moves .* [\d.]+ m of rolling \(lower bound "
                     r"[\d.]+ m\); final error [\d.]+ mm, [\d.]+ deg", stdout)
    assert json.loads(out.read_text())["moves"] > 0 and plot.stat().st_size > 10_000
    for desc in ("plan", "plot"):  # planning, then rolling the plan for its plot
        lines = [line for line in err.splitlines() if line.startswith(f"{desc}:")]
        assert 1 <= len(lines) <= 6 and all(len(line) <= 80 for line in lines), err
    rc, stdout, err = dxgrip("plan", "--scenario", "paper_corridor", "--scenario-text",
                             SHORT_PLAN, "--quiet")
    assert rc == 0 and err == ""
    assert "wrote no file (--out PLAN.json keeps the plan" in stdout


def test_explore_text_summary_has_units():
    from drake_dxgrip.console import explore_text

    text = explore_text({
        "scenario": "explore", "object": "ellipsoid:0.03,0.025,0.022", "samples": 2847,
        "coverage": 0.967, "duration_s": 3.0, "wall_time_s": 10.7, "realtime_rate": 0.28,
        "grasp_lost_at_s": None, "jaw_beyond_limits_at_s": 1.25,
        "pose_drift_position_m": 9e-5, "pose_drift_angle_rad": 0.0054, "fit_error": None,
        "degree": 4, "regularization": 1e-6, "weighting": "directions", "fit_count": 130,
        "residual_rms_m": 4.5e-5, "fit_warnings": None, "mean_radius": 0.0253,
        "rms_radial_error": 6.16e-4, "rms_radial_error_rel": 0.0243,
        "max_radial_error": 1.68e-3, "hausdorff": 1.685e-3, "hausdorff_rel": 0.0666,
        "out": "recon.npz", "mesh": None, "html": None, "plot": "recon.png"})
    assert "3.00 s in 10.70 s of wall time (0.28x real time)" in text
    assert "rms 0.616 mm (2.43 % of the mean radius 25.3 mm), max 1.680 mm" in text
    assert "0.09 mm, 0.31 deg" in text and "from 1.250 s" in text
    assert "wrote recon.npz (reconstruction, .npz), recon.png (plot)" in text


# -- plots -------------------------------------------------------------------------------------


def _labelled(fig):
    """Every axes of ``fig`` but colour bars has a label on each axis."""
    for ax in fig.axes:
        if ax.get_label() == "<colorbar>":
            assert ax.get_ylabel() or ax.get_xlabel(), "a colour bar without a label"
            continue
        assert ax.get_xlabel() and ax.get_ylabel(), ax.get_title()
        if hasattr(ax, "get_zlabel"):
            assert ax.get_zlabel(), ax.get_title()
    return [ax.get_ylabel() for ax in fig.axes if ax.get_label() == "<colorbar>"]


def test_plan_plot_has_labels_a_progress_colour_bar_and_outlines(tmp_path):
    from drake_dxgrip.planners.rolling_planner import plan_rolling
    from drake_dxgrip.planners.scenario import load_named_scenario

    from drake_dxgrip.plotting import plot_plan
    from drake_dxgrip.rolling import roll_on_plane

    scenario = load_named_scenario("paper_corridor", text=[("test", SHORT_PLAN)])
    surface = scenario.make_surface()
    obstacles = scenario.make_obstacles(surface)
    plan = plan_rolling(surface, scenario.start_pose(surface), scenario.goal_pose(surface),
                        obstacles, position_tolerance=scenario.tolerance.position,
                        angle_tolerance=scenario.tolerance.angle_rad, settings=scenario.planner)
    rolled = roll_on_plane(surface, plan.start_pose, plan.plane_path)
    png = tmp_path / "plan.png"
    fig = plot_plan(surface, plan, rolled, png, obstacles=obstacles, poses=4)
    assert png.stat().st_size > 10_000
    assert _labelled(fig) == ["progress along the plan (m of rolling)"]
    top = next(ax for ax in fig.axes if ax.get_ylabel() == "y_P (m)")
    labels = top.get_legend_handles_labels()[1] + fig.axes[0].get_legend_handles_labels()[1]
    for label in ("start contact", "goal contact", "goal pose",
                  "object at a few poses (line: its x_O axis)"):
        assert label in labels
    assert any(ax.get_ylabel() == "z_P (m)" for ax in fig.axes)  # the side view


def test_demo_plot_has_labels(tmp_path):
    from pydrake.math import RollPitchYaw, RotationMatrix

    from drake_dxgrip.geometry import Ellipsoid
    from drake_dxgrip.plotting import plot_contact_paths
    from drake_dxgrip.rolling import resting_pose, roll_on_plane

    surface = Ellipsoid(0.15, 0.15, 0.10)
    X_PO = resting_pose(surface, (0.0, 0.0), RotationMatrix(RollPitchYaw(0.3, -0.4, 0.2)))
    rolled = roll_on_plane(surface, X_PO, [[0.0, 0.0], [0.1, 0.0], [0.1, 0.05]])
    fig = plot_contact_paths(surface, [rolled], ["a path"], tmp_path / "demo.png")
    assert _labelled(fig) == []
    assert (tmp_path / "demo.png").stat().st_size > 10_000


def test_reconstruction_plot_has_labels_and_a_time_colour_bar(tmp_path):
    from pydrake.math import RigidTransform

    from drake_dxgrip.geometry.lattice import fibonacci_directions
    from drake_dxgrip.plotting import plot_reconstruction
    from drake_dxgrip.reconstruction import fit_spherical_harmonics
    from drake_dxgrip.runs import ExplorationResult

    points = fibonacci_directions(400) * np.array([0.03, 0.025, 0.022])
    fit = fit_spherical_harmonics(points, 4, 1e-6)
    result = ExplorationResult(fit=fit, fit_error="", points_E=points, X_OE=RigidTransform(),
                               duration=2.0, grasp_lost_at=None, coverage=fit.coverage,
                               drift_position=0.0, drift_angle=0.0,
                               sample_history=[(0.5, 0), (1.0, 150), (1.5, 300), (2.0, 400)])
    fig = plot_reconstruction(result, "ellipsoid:0.03,0.025,0.022", tmp_path / "recon.png")
    bars = _labelled(fig)
    assert bars == ["taken by simulated time (s)", "radial error (mm)", "posterior std (mm)"]
    assert (tmp_path / "recon.png").stat().st_size > 10_000
