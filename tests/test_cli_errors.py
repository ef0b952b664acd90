"""The command line's one error path and its output files (issue 11, section 2), through the
in-process ``dxgrip`` fixture of conftest.py:

- every output path (``--out``, ``--plot``, ``--html``, ``--mesh`` of plan, simulate, explore
  and demo) is checked before any work: a one-line ``OutputError`` and exit 2;
- an input is never overwritten, and ``--out r1`` is refused rather than becoming ``r1.npz``;
- one output that fails after the work does not lose the others nor the summary (exit 1);
- the project's errors (scenario files missing or malformed, malformed or wrong
  ``--scenario-text``) are one line on stderr and exit 2; a traceback only with ``--debug``;
- planner messages that name the real cause and limits.
"""

import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

#: A planning problem solved in well under a second (a sphere, a short roll).
QUICK_PLAN = ("object: sphere:0.05\n"
              "goal: {contact: [0.1, 0.03], rpy_deg: [0, 30, 0]}\n"
              "tolerance: {position: 0.002, angle_deg: 0.5}\n")


@pytest.fixture
def no_work(monkeypatch):
    """Every command's work (planning, simulating, exploring, the demo, a Meshcat server)
    fails the test if it starts: the errors here must come before it."""
    import drake_dxgrip.planners.rolling_planner

    import drake_dxgrip.demo
    import drake_dxgrip.runs
    import drake_dxgrip.visualization

    def work(*args, **kwargs):
        raise AssertionError("the work started before the error was found")

    for module, name in ((drake_dxgrip.planners.rolling_planner, "plan_rolling"),
                         (drake_dxgrip.runs, "simulate"),
                         (drake_dxgrip.runs, "run_exploration"),
                         (drake_dxgrip.demo, "run_demo"),
                         (drake_dxgrip.visualization, "make_meshcat")):
        monkeypatch.setattr(module, name, work)


def one_line(err: str) -> str:
    """The one line of stderr (the test fails if there are more, or a traceback)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# -- output paths, before the work -------------------------------------------------------------

#: (command and its arguments, option, kind of file, a good name).
OUTPUT_OPTIONS = [
    (["plan", "--scenario", "paper_corridor"], "--out", "a JSON file", "plan.json"),
    (["plan", "--scenario", "paper_corridor"], "--plot", "a PNG image", "plan.png"),
    (["simulate", "--scenario", "hold_sphere"], "--html", "an HTML page", "hold.html"),
    (["explore"], "--out", "a numpy .npz archive", "recon.npz"),
    (["explore"], "--mesh", "a mesh", "recon.obj"),
    (["explore"], "--plot", "a PNG image", "recon.png"),
    (["explore"], "--html", "an HTML page", "explore.html"),
    (["demo"], "--plot", "a PNG image", "demo.png"),
]


def _bad_path(tmp_path, how, good):
    stem, suffix = good.rsplit(".", 1)
    if how == "missing directory":
        return tmp_path / "nodir" / good, r"the directory '.*nodir' does not exist"
    if how == "directory as the path":
        (tmp_path / "adir").mkdir()
        return tmp_path / "adir", r"is a directory: give a file name ending in \." + suffix
    if how == "file as the directory":
        (tmp_path / "afile").write_text("x")
        return tmp_path / "afile" / good, r"'.*afile' is not a directory"
    if how == "unknown extension":
        return tmp_path / f"{stem}.txt", r"has the extension '\.txt', but .* is written there"
    if how == "no extension":
        return tmp_path / stem, r"has no extension, but .* is written there"
    raise ValueError(how)


@pytest.mark.parametrize("how", ["missing directory", "directory as the path",
                                 "file as the directory", "unknown extension", "no extension"])
@pytest.mark.parametrize("command, option, noun, good", OUTPUT_OPTIONS,
                         ids=[f"{c[0][0]} {c[1]}" for c in OUTPUT_OPTIONS])
def test_a_bad_output_path_is_refused_before_the_work(tmp_path, dxgrip, no_work, command,
                                                      option, noun, good, how):
    path, reason = _bad_path(tmp_path, how, good)
    before = sorted(p.name for p in tmp_path.iterdir())
    rc, out, err = dxgrip(*command, "--quiet", option, path)
    assert rc == 2 and out == ""
    line = one_line(err)
    assert line.startswith(f"dxgrip {command[0]}: OutputError: {option} '{path}'"), line
    assert re.search(reason, line), line
    if "extension" in how:
        assert noun in line
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written, no probe


def test_an_unwritable_directory_is_refused_before_the_work(tmp_path, dxgrip, no_work,
                                                            monkeypatch):
    # What a read-only directory gives a user who is not root (tests may run as root, who
    # writes anywhere; test_outputs.py checks a real one as another user).
    real = tempfile.mkstemp

    def mkstemp(*args, prefix=None, **kwargs):
        if prefix == ".dxgrip-check-":
            raise PermissionError(13, "Permission denied")
        return real(*args, prefix=prefix, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    rc, _, err = dxgrip("explore", "--quiet", "--out", tmp_path / "recon.npz")
    assert rc == 2
    assert one_line(err) == (f"dxgrip explore: OutputError: --out '{tmp_path / 'recon.npz'}': "
                             f"cannot write in the directory '{tmp_path}' (Permission denied)")


def test_a_read_only_directory_is_refused_by_the_installed_command():
    """The real thing, in a subprocess: as nobody when the tests run as root."""
    folder = Path(tempfile.mkdtemp(prefix="dxgrip-test-"))
    folder.chmod(0o755)
    ro = folder / "ro"
    ro.mkdir(mode=0o555)
    ro.chmod(0o555)
    command = [sys.executable, "-m", "drake_dxgrip.cli", "plan", "--scenario",
               "paper_corridor", "--out", str(ro / "plan.json")]
    try:
        if os.geteuid() == 0:
            if shutil.which("setpriv") is None:
                pytest.skip("running as root, who may write in a read-only directory, and "
                            "without setpriv to run the command as another user")
            command = ["setpriv", "--reuid=nobody", "--regid=nogroup", "--clear-groups",
                       *command]
        run = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd="/",
                             env={**os.environ, "HOME": "/tmp"})
    finally:
        ro.chmod(0o755)
        shutil.rmtree(folder)
    if os.geteuid() == 0 and run.returncode == 1 and "Error" in run.stderr \
            and "import" in run.stderr:
        pytest.skip(f"nobody cannot run the package here: {run.stderr[-300:]}")
    assert run.returncode == 2, run.stderr
    assert one_line(run.stderr) == (f"dxgrip plan: OutputError: --out '{ro / 'plan.json'}': "
                                    f"cannot write in the directory '{ro}' (Permission denied)")


def test_plan_refuses_to_overwrite_its_scenario_file(tmp_path, dxgrip, no_work, monkeypatch):
    mine = tmp_path / "mine.yaml"
    mine.write_text(QUICK_PLAN)
    monkeypatch.chdir(tmp_path)
    for out in ("mine.yaml", "./mine.yaml", mine):
        rc, _, err = dxgrip("plan", "mine.yaml", "--out", out)
        assert rc == 2
        assert one_line(err) == (f"dxgrip plan: OutputError: --out '{out}' is the scenario "
                                 "file this command reads: refusing to overwrite an input; "
                                 "give another path")
    assert mine.read_text() == QUICK_PLAN
    # A scenario written as JSON (JSON is YAML) is refused just the same.
    (tmp_path / "mine.json").write_text(json.dumps({"object": "sphere:0.05",
                                                    "goal": {"contact": [0.1, 0.0]}}))
    rc, _, err = dxgrip("plan", "mine.json", "--out", "mine.json")
    assert rc == 2 and "is the scenario file this command reads" in one_line(err)


def test_explore_refuses_to_overwrite_the_objects_file(tmp_path, dxgrip, no_work):
    coefficients = np.zeros(4)
    coefficients[0] = 0.025 * math.sqrt(4 * math.pi)  # a 25 mm sphere
    npz = tmp_path / "ball.npz"
    np.savez(npz, coefficients=coefficients)
    before = npz.read_bytes()
    rc, _, err = dxgrip("explore", "--quiet", "--object", f"harmonics:{npz}", "--out", npz)
    assert rc == 2
    assert one_line(err) == (f"dxgrip explore: OutputError: --out '{npz}' is the object file "
                             "(harmonics) this command reads: refusing to overwrite an input; "
                             "give another path")
    assert npz.read_bytes() == before


def test_an_npz_path_without_its_suffix_is_refused_not_renamed(tmp_path, dxgrip, no_work,
                                                               monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = dxgrip("explore", "--quiet", "--out", "r1")
    assert rc == 2
    assert one_line(err) == ("dxgrip explore: OutputError: --out 'r1' has no extension, but a "
                             "numpy .npz archive is written there: give a path ending in .npz; "
                             "numpy would write 'r1.npz', not 'r1'")
    rc, _, err = dxgrip("plan", "--scenario", "paper_corridor", "--out", "r1")
    assert rc == 2
    assert one_line(err) == ("dxgrip plan: OutputError: --out 'r1' has no extension, but a JSON "
                             "file is written there: give a path ending in .json")
    assert list(tmp_path.iterdir()) == []


def test_two_outputs_may_not_share_a_file(tmp_path, dxgrip, no_work):
    rc, _, err = dxgrip("plan", "--scenario", "paper_corridor", "--out", tmp_path / "p.json",
                        "--plot", tmp_path / "p.json")
    assert rc == 2 and "OutputError: --plot" in one_line(err)  # p.json is no PNG


# -- outputs after the work: atomic, and one failure loses nothing else -------------------------

def _remove_during(monkeypatch, module, name, folder):
    """Wrap ``module.name`` so that ``folder`` is removed once the work is done: an output
    directory that disappears while the command runs."""
    original = getattr(module, name)

    def wrapped(*args, **kwargs):
        result = original(*args, **kwargs)
        shutil.rmtree(folder)
        return result

    monkeypatch.setattr(module, name, wrapped)


def test_plan_writes_the_plan_and_its_summary_when_the_plot_fails(tmp_path, dxgrip,
                                                                  monkeypatch):
    import drake_dxgrip.planners.rolling_planner as rolling_planner

    scenario, out, gone = tmp_path / "s.yaml", tmp_path / "plan.json", tmp_path / "gone"
    scenario.write_text(QUICK_PLAN)
    gone.mkdir()
    _remove_during(monkeypatch, rolling_planner, "plan_rolling", gone)
    rc, stdout, err = dxgrip("plan", scenario, "--quiet", "--json", "--out", out,
                             "--plot", gone / "plan.png")
    assert rc == 1
    summary = json.loads(stdout)  # the summary is still printed
    assert summary["out"] == str(out) and summary["plot"] is None
    assert json.loads(out.read_text())["moves"] == summary["moves"]
    assert one_line(err).startswith(f"dxgrip plan: could not write --plot "
                                    f"'{gone / 'plan.png'}': FileNotFoundError: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json", "s.yaml"]  # no temporary


def test_plan_says_which_files_it_wrote_and_which_it_could_not(tmp_path, dxgrip, monkeypatch):
    import drake_dxgrip.plotting

    def broken_plot(*args, **kwargs):
        raise RuntimeError("the plot failed")

    monkeypatch.setattr(drake_dxgrip.plotting, "plot_plan", broken_plot)
    scenario, out = tmp_path / "s.yaml", tmp_path / "plan.json"
    scenario.write_text(QUICK_PLAN)
    rc, stdout, err = dxgrip("plan", scenario, "--quiet", "--out", out,
                             "--plot", tmp_path / "plan.png")
    assert rc == 1
    assert f"wrote {out}" in stdout and "plan.png" not in stdout
    assert one_line(err) == (f"dxgrip plan: could not write --plot '{tmp_path / 'plan.png'}': "
                             "RuntimeError: the plot failed")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json", "s.yaml"]


def test_simulate_prints_its_summary_when_the_replay_cannot_be_written(tmp_path, dxgrip,
                                                                      monkeypatch):
    import drake_dxgrip.runs

    gone = tmp_path / "gone"
    gone.mkdir()
    _remove_during(monkeypatch, drake_dxgrip.runs, "simulate", gone)
    rc, stdout, err = dxgrip("simulate", "--scenario", "hold_sphere", "--duration", "0.2",
                             "--quiet", "--json", "--html", gone / "hold.html")
    assert rc == 1
    assert json.loads(stdout)["html"] is None
    assert (f"dxgrip simulate: could not write --html '{gone / 'hold.html'}': "
            "FileNotFoundError: ") in err
    assert list(tmp_path.iterdir()) == []


def test_demo_prints_its_summary_when_the_plot_fails(tmp_path, dxgrip, monkeypatch):
    import drake_dxgrip.demo

    def broken_plot(surface, results, labels, path_png, **kwargs):
        Path(path_png).write_bytes(b"half a PNG")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(drake_dxgrip.demo, "plot_contact_paths", broken_plot)
    plot = tmp_path / "demo.png"
    rc, stdout, err = dxgrip("demo", "--no-plan", "--no-simulate", "--quiet", "--json",
                             "--plot", plot)
    assert rc == 1
    summary = json.loads(stdout)
    assert summary["plot"] is None and summary["loop_closure_error_m"] < 1e-8
    assert one_line(err) == (f"dxgrip demo: could not write --plot '{plot}': OSError: [Errno 28] "
                             "No space left on device")
    assert list(tmp_path.iterdir()) == []  # no half PNG, no temporary


@pytest.mark.slow
def test_explore_writes_the_other_outputs_when_one_fails(tmp_path, dxgrip, monkeypatch):
    import drake_dxgrip.runs

    gone = tmp_path / "gone"
    gone.mkdir()
    _remove_during(monkeypatch, drake_dxgrip.runs, "run_exploration", gone)
    npz, png = tmp_path / "recon.npz", tmp_path / "recon.png"
    rc, stdout, err = dxgrip("explore", "--duration", "2", "--json", "--quiet", "--out", npz,
                             "--mesh", gone / "recon.obj", "--plot", png,
                             "--scenario-text", "{exploration: {degree: 2}}")
    summary = json.loads(stdout)
    assert summary["fit_error"] is None, summary
    assert rc == 1
    assert summary["out"] == str(npz) and summary["plot"] == str(png)
    assert summary["mesh"] is None
    assert f"dxgrip explore: could not write --mesh '{gone / 'recon.obj'}'" in err
    assert len(np.load(npz)["points_E"]) == summary["samples"]
    assert png.stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["recon.npz", "recon.png"]


# -- one error path: one line, exit 2; a traceback with --debug -------------------------------

BAD_SCENARIO_FILES = {
    "missing": (None, r"scenario file 'nothere\.yaml' does not exist \(relative to .*\)$"),
    "malformed": ("object: [sphere\n",
                  r"scenario file 'bad\.yaml' is not valid YAML: expected ',' or '\]', but got "
                  r"'<stream end>' at line 2, column 1 \(while parsing a flow sequence that "
                  r"starts at line 1, column 9\)$"),
    "tab": ("a: 1\n\tb: 2\n", r"is not valid YAML: found character '\\t' that cannot start any "
                              r"token at line 2, column 1"),
    "binary": (b"\x7fELF\x02\x01\x01\x00\xd0\xff", r"scenario file 'bad\.yaml' is not UTF-8 "
                                                   r"text \(byte \d+\): is it a YAML file\?$"),
    "directory": ("DIR", r"scenario file 'bad\.yaml' is a directory, not a YAML file$"),
}


@pytest.mark.parametrize("command", ["simulate", "explore", "plan"])
@pytest.mark.parametrize("kind", list(BAD_SCENARIO_FILES))
def test_a_bad_scenario_file_is_one_line_and_exit_2(tmp_path, dxgrip, no_work, monkeypatch,
                                                    command, kind):
    monkeypatch.chdir(tmp_path)
    content, message = BAD_SCENARIO_FILES[kind]
    name = "nothere.yaml" if content is None else "bad.yaml"
    if content == "DIR":
        (tmp_path / name).mkdir()
    elif isinstance(content, bytes):
        (tmp_path / name).write_bytes(content)
    elif content is not None:
        (tmp_path / name).write_text(content)
    rc, out, err = dxgrip(command, name, "--quiet")
    assert rc == 2 and out == ""
    line = one_line(err)
    assert line.startswith(f"dxgrip {command}: ScenarioError: "), line
    assert re.search(message, line), line


def test_the_readmes_station_example_without_its_file(tmp_path, dxgrip, no_work, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = dxgrip("simulate", "my_station.yaml", "--scenario-text",
                        "grasp: {grasp_force: 8.0}", "--meshcat")
    assert rc == 2
    assert one_line(err) == ("dxgrip simulate: ScenarioError: scenario file 'my_station.yaml' "
                             f"does not exist (relative to {tmp_path})")


@pytest.mark.parametrize("command, text, message", [
    ("simulate", "{grasp: [1", r"--scenario-text is not valid YAML: expected ',' or '\]', but "
                               r"got '<stream end>' at line 1, column 11 \(while parsing a flow "
                               r"sequence that starts at line 1, column 9\)$"),
    ("explore", "object: sphere:0.02: x", r"--scenario-text is not valid YAML: mapping values "
                                          r"are not allowed here at line 1, column 20$"),
    ("plan", "object: sphere:0.05\n---\ngoal: {}", r"--scenario-text is not valid YAML: "
                                                   r"expected a single document in the stream "
                                                   r"at line 1, column 1, but found another "
                                                   r"document at line 2, column 1$"),
    ("simulate", "grasp: {grasp_forse: 8}",
     r"unknown key 'grasp_forse' in 'grasp' \(known keys: initial_separation, .*grasp_force.*\) "
     r"\(in --scenario-text\)$"),
    ("explore", "{exploration: {degre: 3}}",
     r"unknown key 'degre' in 'exploration' \(known keys: contacts, degree, .*\) \(in "
     r"--scenario-text\)$"),
    ("plan", "tolerance: {positon: 0.1}",
     r"unknown key 'positon' in 'tolerance' \(known keys: position, angle_deg\) \(in "
     r"--scenario-text\)$"),
])
def test_a_bad_scenario_text_is_one_line_and_exit_2(dxgrip, no_work, command, text, message):
    args = [command, "--scenario-text", text, "--quiet"]
    if command == "plan":
        args[1:1] = ["--scenario", "paper_corridor"]
    rc, out, err = dxgrip(*args)
    assert rc == 2 and out == ""
    line = one_line(err)
    assert line.startswith(f"dxgrip {command}: ScenarioError: "), line
    assert re.search(message, line), line


def test_plan_without_a_scenario_says_how_to_give_one(dxgrip, no_work):
    rc, _, err = dxgrip("plan", "--quiet")
    assert rc == 2
    assert one_line(err) == ("dxgrip plan: ScenarioError: no scenario given: give a "
                             "SCENARIO_FILE, --scenario NAME (named ones: paper_corridor, "
                             "pad_reorient) or --scenario-text YAML")


def test_debug_shows_the_traceback(tmp_path, dxgrip, no_work):
    missing = tmp_path / "nothere.yaml"
    rc, _, err = dxgrip("simulate", missing)
    assert rc == 2 and "Traceback" not in err
    rc, _, err = dxgrip("--debug", "simulate", missing)
    assert rc == 2
    assert err.startswith("Traceback (most recent call last):")
    assert "drake_dxgrip.errors.ScenarioError" in err
    assert err.strip().splitlines()[-1] == (f"dxgrip simulate: ScenarioError: scenario file "
                                            f"'{missing}' does not exist")


def test_ctrl_c_is_one_line_and_exit_130(tmp_path, dxgrip, monkeypatch):
    import drake_dxgrip.planners.rolling_planner

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(drake_dxgrip.planners.rolling_planner, "plan_rolling", interrupted)
    rc, _, err = dxgrip("plan", "--scenario", "paper_corridor", "--quiet")
    assert rc == 130 and one_line(err) == "dxgrip plan: interrupted"


# -- messages that point to the right place ----------------------------------------------------

def test_a_goal_outside_the_workspace_is_said_to_be_outside_it(dxgrip):
    rc, _, err = dxgrip("plan", "--scenario", "paper_corridor", "--quiet", "--scenario-text",
                        "obstacles: {workspace: {center: [0, 0], radius: 0.5}}")
    assert rc == 2
    assert one_line(err) == ("dxgrip plan: PlanningError: goal pose has its contact point 500 mm "
                             "outside the workspace (the disk of radius 0.5 m about (0, 0) m)")


def test_a_blocked_corridor_says_the_sampling_limit_it_really_had(dxgrip):
    wall = "{obstacles: {boxes: [{center: [0.5, 0, 0.1], size: [0.1, 0.6, 0.3]}]}, planner: "
    rc, _, err = dxgrip("plan", "--scenario", "paper_corridor", "--quiet", "--scenario-text",
                        wall + "{time_limit: 60}}")
    assert rc == 2
    line = one_line(err)
    assert line.startswith("dxgrip plan: PlanningError: no collision-free path from the start "
                           "(p_xy = (0, 0) m, tilt of the body z axis from vertical 0 deg) to the "
                           "goal (p_xy = (1, 0) m, ")
    assert ("RRTConnect searched for 2 s, its cap (half the time left of the time_limit of 60 s, "
            "at most 2 s: a longer time_limit does not extend it); the goal is unreachable "
            "through free space (a box or wall across the way), or only through a passage too "
            "narrow to be found in that time") in line
    assert "time_limit = 2 s" not in line and "need a longer time limit" not in line
    rc, _, err = dxgrip("plan", "--scenario", "paper_corridor", "--quiet", "--scenario-text",
                        wall + "{time_limit: 1}}")
    assert rc == 2
    assert re.search(r"RRTConnect searched for 0\.[45]\d* s, half the time left "
                                   r"of the time_limit of 1 s; the goal may be unreachable "
                                   r"through free space, or a time_limit of 4 s or more gives "
                                   r"the search its full 2 s$", one_line(err)), err
