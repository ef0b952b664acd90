"""The ``dxgrip`` command line.

Subcommands:

- ``dxgrip demo``: roll the paper's ellipsoid on a plane and print the figures that check it
  (geodesics become straight lines, loops give Gauss--Bonnet holonomy); writes a plot.
- ``dxgrip plan [SCENARIO.yaml] [--scenario NAME] --out plan.json``: plan a rolling motion
  among obstacles (``--json`` summary on stdout, ``--plot plan.png``, ``--scenario-text`` YAML
  merged over the scenario).
- ``dxgrip simulate [SCENARIO.yaml] [--scenario NAME]``: simulate the DxGrip-II station
  (``--object SPEC``, ``--duration``, ``--meshcat`` on localhost, ``--meshcat-host HOST``,
  ``--wait``, ``--html out.html``, ``--json``); a scenario with a ``conveyor`` is paper mode C
  (the pads' rims move a flat part; measured against the rim kinematics).
- ``dxgrip explore [SCENARIO.yaml] [--scenario explore|explore_planned|explore_directed|NAME]``:
  roll an object between the pads (the figure-eight gait, rolls planned on what is known so
  far, or figure-eights directed at it), estimate its pose, fit its shape (``--out
  recon.npz``, ``--mesh recon.obj``, ``--plot``, ``--html``, ``--json``: samples, coverage,
  accuracy, pose drift).
- ``dxgrip execute [--scenario NAME] [--goal-rpy-deg R P Y] [--goal-contact X Y]
  [--closed-loop off|mocap|estimate]``: plan a rolling manoeuvre on the gripper, map it onto
  the jaws and pads and execute it in the station, open loop or correcting it from the
  measured pose (``--json``, ``--html``, ``--plot``: planned against achieved).
- ``dxgrip pipeline --object SPEC --goal-rpy-deg R P Y [--closed-loop MODE]``: explore an
  object, reconstruct it, plan on the reconstruction and execute on the object.
- ``dxgrip sweep SWEEP [--engine local|ray] [--address ADDR] [--out results.csv|.parquet]``:
  run the pipeline over a grid or random sample of cells (``smoke`` ships with dxgrip); the
  table is resumable, ``--plot`` draws final against reconstruction error.
- ``dxgrip scenarios``: the named scenarios of every kind, the command each is made for and a
  one-line description (the first sentence of the YAML comment above its entry).
- ``dxgrip --version``: the versions of dxgrip and of Drake.

Long commands show their progress on stderr (tqdm: a bar as wide as the terminal, or a few
plain lines when stderr is not a terminal; ``--quiet`` silences it).  ``--json`` summaries keep
vectors and pose matrices on one line each.

Scenario names mean the same for the three: ``--scenario NAME`` is an entry of SCENARIO.yaml,
or, without a file, of the command's file of named scenarios (``models/scenarios/
planning.yaml`` for ``plan``, ``models/scenarios/station.yaml`` for ``simulate`` and
``explore``).  Without either, ``simulate`` simulates ``StationScenario()`` and ``explore``
the entry ``explore``; ``plan`` needs a file, a name or ``--scenario-text``.  Deprecation
warnings of the scenario loader (old keys, old forms) are printed on stderr.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import traceback
import warnings
from pathlib import Path

from drake_dxgrip.console import Progress, explore_text, json_text, sweep_text, wrote
from drake_dxgrip.errors import DxGripError, ScenarioError


def _demo(args) -> int:
    from drake_dxgrip.demo import format_summary, run_demo, summary_dict

    plot = None if args.no_plot else args.plot
    outputs = _check_outputs(args, [("--plot", plot, "png")])
    progress = Progress(enabled=not args.quiet, desc="demo")
    try:
        summary = run_demo(plot_path=plot, seed=args.seed,
                           plan=not args.no_plan, simulate=not args.no_simulate,
                           progress=progress,
                           write=lambda path, writer: outputs.write("--plot", writer))
    finally:
        progress.close()
    if args.json:
        print(json_text(summary_dict(summary)))
    else:
        print("drake-dxgrip demo: manipulation by rolling, from kinematics to Drake\n")
        print(format_summary(summary))
    return _output_status(outputs)


def _load_scenario(command: str, load):
    """``load()``, with the warnings it gives (deprecated keys and forms, duplicate keys)
    printed on stderr, where a command-line user sees them."""
    from pydrake.common.deprecation import DrakeDeprecationWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            return load()
        finally:
            for w in caught:
                if issubclass(w.category, DrakeDeprecationWarning):  # Drake's, not the user's
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
                else:
                    print(f"dxgrip {command}: {w.category.__name__}: {w.message}",
                          file=sys.stderr)


def _check_outputs(args, options, *, scenario_file=None, object_spec=None):
    """The command's output files (:class:`~drake_dxgrip.outputs.Outputs`), every path of
    ``options`` (``[(option, path or None, kind), ...]``, e.g. ``("--out", args.out,
    "json")``) checked now, before the work: an :class:`~drake_dxgrip.errors.OutputError`
    (exit 2) for a path that cannot or must not be written, among them the scenario file and
    the object's file (``mesh:PATH``, ``harmonics:PATH.npz``) that the command reads."""
    from drake_dxgrip.objects import parse_object_spec
    from drake_dxgrip.outputs import Outputs

    inputs = [("scenario file", scenario_file)]
    if object_spec:
        try:
            spec = parse_object_spec(object_spec)
        except DxGripError:  # the scenario's own check reports it
            spec = None
        if spec is not None and spec.path is not None:
            inputs.append((f"object file ({spec.kind})", spec.path))
    outputs = Outputs(args.command, inputs, debug=args.debug)
    for option, path, kind in options:
        outputs.add(option, path, kind)
    return outputs


def _output_status(outputs, code: int = 0) -> int:
    """``code``, or 1 if an output could not be written (the work was done and its summary
    printed; each failure was said on stderr)."""
    return 1 if outputs.failed and code == 0 else code


def _plan(args) -> int:
    import numpy as np

    from drake_dxgrip.planners.rolling_planner import plan_rolling
    from drake_dxgrip.planners.scenario import load_scenario
    from drake_dxgrip.resources import models_path

    path, name = args.scenario_file, args.scenario
    if path and not Path(path).exists() and not path.endswith((".yaml", ".yml")):
        # A bare name as the positional (the form documented before --scenario).
        if name is not None:
            raise ScenarioError(f"scenario file '{path}' does not exist (and --scenario "
                                f"{name} names the scenario)")
        print(f"dxgrip plan: a scenario name as the scenario file is deprecated: use "
              f"--scenario {path}", file=sys.stderr)
        path, name = None, path
    if path is None and name is not None:
        path = models_path("scenarios", "planning.yaml")
    if path is None and args.scenario_text is None:
        from drake_dxgrip.planners.scenario import named_scenarios

        raise ScenarioError(f"no scenario given: give a SCENARIO_FILE, --scenario NAME (named "
                            f"ones: {', '.join(named_scenarios())}) or --scenario-text YAML")
    scenario = _load_scenario("plan", lambda: load_scenario(
        path, text=None if args.scenario_text is None else [("--scenario-text",
                                                              args.scenario_text)],
        scenario_name=name))
    outputs = _check_outputs(args, [("--out", args.out, "json"), ("--plot", args.plot, "png")],
                             scenario_file=path, object_spec=scenario.object)
    surface = scenario.make_surface()
    obstacles = scenario.make_obstacles(surface)
    progress = Progress(enabled=not args.quiet, desc="plan")
    try:
        plan = plan_rolling(surface, scenario.start_pose(surface), scenario.goal_pose(surface),
                            obstacles, position_tolerance=scenario.tolerance.position,
                            angle_tolerance=scenario.tolerance.angle_rad,
                            settings=scenario.planner, progress=progress)
    finally:
        progress.close()
    data = plan.to_dict()
    data["scenario"] = name or (str(path) if path else None)
    data["object"] = repr(surface)
    data["tolerance"] = {"position_m": scenario.tolerance.position,
                         "angle_deg": scenario.tolerance.angle_deg}
    outputs.write("--out", lambda p: p.write_text(json_text(data, indent=1), encoding="utf-8"))
    outputs.write("--plot", lambda p: _plot_plan(p, surface, plan, obstacles, scenario,
                                                 quiet=args.quiet))
    summary = {k: data[k] for k in ("planning_time_s", "moves", "move_bound",
                                    "rolling_length_m", "path_length_m", "lower_bound_m",
                                    "lower_bound_kind", "position_error_m", "angle_error_deg",
                                    "waypoints", "method")}
    shortened = ""
    if plan.initial_plane_path is not None:  # the shortening stage changed the plan
        first_s, first_m = plan.length_history[0]
        summary.update(first_feasible_length_m=float(first_m),
                       first_feasible_time_s=float(first_s))
        shortened = f", shortened from {first_m:.3f} m found in {first_s:.2f} s"
    summary.update(out=outputs.path("--out"), plot=outputs.path("--plot"),
                   object=data["object"])
    if args.json:
        print(json_text(summary))
    else:
        how = (plan.method if plan.method in ("direct", "transcription")
               else f"bound {plan.move_bound}")
        print(f"planned in {plan.planning_time_s:.2f} s: {plan.moves} moves ({how}), "
              f"{plan.rolling_length_m:.3f} m of rolling (lower bound "
              f"{plan.lower_bound_m:.3f} m{shortened}); final error "
              f"{plan.position_error_m * 1e3:.3f} mm, {np.rad2deg(plan.angle_error_rad):.4f} deg")
        print(wrote({outputs.path("--out"): "the plan, JSON",
                      outputs.path("--plot"): "its plot"})
              or ("wrote no file" if outputs.failed else
                  "wrote no file (--out PLAN.json keeps the plan, --plot PLAN.png draws it)"))
    return _output_status(outputs)


def _plot_plan(path_png, surface, plan, obstacles, scenario, *, quiet: bool) -> None:
    """``dxgrip plan --plot``: roll the plan (the trace and poses of the plot; a progress bar,
    since 2,700 moves take some seconds) and draw it."""
    import numpy as np

    from drake_dxgrip.demo import roll_with_progress
    from drake_dxgrip.plotting import plot_plan

    progress = Progress(enabled=not quiet, desc="plot")
    try:
        rolled = roll_with_progress(surface, plan.start_pose, plan.plane_path,
                                    progress=lambda done, total, message: progress(
                                        done, total, f"rolling the plan, {message}"))
    finally:
        progress.close()
    plot_plan(surface, plan, rolled, path_png, obstacles=obstacles,
              goal_contact=np.asarray(scenario.goal.contact, float),
              title=f"{surface!r}: {plan.moves} moves, {plan.rolling_length_m:.2f} m rolled, "
                    f"final error {plan.position_error_m * 1e3:.2f} mm, "
                    f"{np.rad2deg(plan.angle_error_rad):.3f} deg")


def _station_scenario(args, default_name):
    """The station scenario of ``args``: the entry ``--scenario`` of the scenario file, or of
    ``models/scenarios/station.yaml`` without a file; the whole file without ``--scenario``;
    the entry ``default_name`` (or ``StationScenario()`` if None) without either.  --object,
    --duration and --scenario-text are merged over it, in that order."""
    from drake_dxgrip.scenario import load_named_station_scenario, load_station_scenario

    extra = []
    if args.object:
        extra.append(("--object", f"object: {json.dumps(args.object)}"))
    if args.duration is not None:
        extra.append(("--duration", f"duration: {args.duration!r}"))
    if args.scenario_text:
        extra.append(("--scenario-text", args.scenario_text))
    command = args.command
    if args.scenario_file:
        return _load_scenario(command, lambda: load_station_scenario(
            args.scenario_file, name=args.scenario, text=extra))
    name = args.scenario or default_name
    if name is None:
        return _load_scenario(command, lambda: load_station_scenario(text=extra))
    return _load_scenario(command, lambda: load_named_station_scenario(name, text=extra))


def _live_meshcat(args) -> bool:
    """Whether the user asked for a live viewer (--meshcat, or what implies it)."""
    return bool(args.meshcat or args.meshcat_host is not None or args.wait)


def _meshcat(args):
    """The Meshcat of the command, else None: a live viewer for --meshcat (or --meshcat-host,
    --wait), its address on stderr, listening on localhost unless --meshcat-host says
    otherwise; for --html alone a replay recorder nobody is told of.

    Drake 1.51.1 has no Meshcat without a server (its constructor always starts one, and
    ``StaticHtml()`` is assembled on the server's thread), so the replay-only one listens too:
    on localhost, on a port the system picks (never one of the 7000s a live viewer takes)."""
    from drake_dxgrip.visualization import ALL_INTERFACES, LOCALHOST, exposed, make_meshcat

    if not _live_meshcat(args):
        return make_meshcat(LOCALHOST, port=0) if args.html else None
    host = LOCALHOST if args.meshcat_host is None else args.meshcat_host
    meshcat = make_meshcat(host)
    if host in ALL_INTERFACES:
        note = " (listening on every interface: anyone who can reach this machine can view " \
               "and control it)"
    elif exposed(host):
        note = f" (listening on {host}: reachable from other machines)"
    else:
        note = ""
    print(f"Meshcat: {meshcat.web_url()}{note}", file=sys.stderr)
    return meshcat


def _wait(args, meshcat) -> None:
    """--wait: keep the live Meshcat open until the user presses Enter or Ctrl-C (at once
    without a terminal on stdin)."""
    if args.wait and meshcat is not None:
        from drake_dxgrip.visualization import wait_for_user

        wait_for_user(meshcat)


def _with_progress(args, desc: str, run, scenario, meshcat, **kw):
    """``run(scenario, meshcat=..., progress=..., **kw)`` with a progress bar of simulated
    time (none with --quiet)."""
    bar = Progress(enabled=not args.quiet, desc=desc)
    try:
        return run(scenario, meshcat=meshcat, progress=lambda t, total: bar(
            t, total, f"t = {t:.2f} s of {total:.2f} s"), **kw)
    finally:
        bar.close()


def _write_html(outputs, meshcat) -> None:
    """--html: the Meshcat scene (and its recording) as one self-contained file."""
    if meshcat is not None:
        outputs.write("--html", lambda p: p.write_text(meshcat.StaticHtml(), encoding="utf-8"))


def _explore(args) -> int:
    from drake_dxgrip.reconstruction.evaluation import reconstruction_mesh
    from drake_dxgrip.runs import run_exploration, save_reconstruction, show_reconstruction

    scenario = _station_scenario(args, "explore")
    outputs = _check_outputs(args, [("--out", args.out, "npz"), ("--mesh", args.mesh, "mesh"),
                                    ("--plot", args.plot, "png"), ("--html", args.html, "html")],
                             scenario_file=args.scenario_file, object_spec=scenario.object)
    meshcat = _meshcat(args)
    result = _with_progress(args, "explore", run_exploration, scenario, meshcat)
    if meshcat is not None and result.fit is not None and result.X_WE is not None:
        show_reconstruction(meshcat, result)
    _write_html(outputs, meshcat)
    if result.fit is not None:
        outputs.write("--out", lambda p: save_reconstruction(p, result, scenario))
        if result.X_OE is not None:
            from drake_dxgrip.plotting import plot_reconstruction

            outputs.write("--mesh", lambda p: reconstruction_mesh(result.fit, result.X_OE)
                          .export(p))
            outputs.write("--plot", lambda p: plot_reconstruction(result, scenario.object, p))
    summary = {"scenario": args.scenario_file or args.scenario or "explore",
               "object": scenario.object, **result.summary(),
               **{key: outputs.path(f"--{key}") for key in ("out", "mesh", "html", "plot")}}
    if args.json:
        print(json_text(summary))
    else:
        print(explore_text(summary))
    if result.grasp_lost_at is not None:
        print(f"dxgrip explore: the grasp was lost at t = {result.grasp_lost_at:.3f} s "
              f"({result.grasp_lost_reason}); the {result.samples} samples taken until then "
              f"were kept", file=sys.stderr)
    if result.jaw_beyond_limits_at is not None:
        print(f"dxgrip explore: from t = {result.jaw_beyond_limits_at:.3f} s the jaw command "
              f"needed a crank beyond its joint range (the jaws lagged it at the hard stops)",
              file=sys.stderr)
    if result.grasp_failure:  # never established: nothing was explored
        print(f"dxgrip explore: {result.grasp_failure}", file=sys.stderr)
        _wait(args, meshcat)
        return 1
    if result.fit is None:
        print(f"dxgrip explore: no reconstruction: {result.fit_error}", file=sys.stderr)
        _wait(args, meshcat)
        return 1
    for warning in result.fit.warnings:
        print(f"dxgrip explore: warning: {warning}", file=sys.stderr)
    _wait(args, meshcat)
    return _output_status(outputs)




def _execute(args) -> int:
    import dataclasses

    from drake_dxgrip.execution import run_execution
    from drake_dxgrip.gripper import dxgrip_geometry
    from drake_dxgrip.plotting import plot_execution
    from drake_dxgrip.scenario import validate_station_scenario

    if args.duration is not None:
        raise ScenarioError("dxgrip execute: --duration does not apply (the run lasts the "
                            "settling, the planned motion and execution.hold_time)")
    scenario = _station_scenario(args, "execute")
    goal = {key: [float(v) for v in value] for key, value in (
        ("goal_rpy_deg", args.goal_rpy_deg), ("goal_contact", args.goal_contact))
        if value is not None}
    if args.closed_loop is not None:
        goal["closed_loop"] = dataclasses.replace(scenario.execution.closed_loop,
                                                  mode=args.closed_loop)
    if goal:
        scenario = dataclasses.replace(scenario, execution=dataclasses.replace(
            scenario.execution, **goal))
        _load_scenario(args.command, lambda: validate_station_scenario(scenario))
    outputs = _check_outputs(args, [("--html", args.html, "html"), ("--plot", args.plot, "png")],
                             scenario_file=args.scenario_file, object_spec=scenario.object)
    meshcat = _meshcat(args)
    result = _with_progress(args, "execute", run_execution, scenario, meshcat)
    _write_html(outputs, meshcat)
    x = scenario.execution
    outputs.write("--plot", lambda p: plot_execution(
        result, p, goal_contact=x.goal_contact, pad_radius=dxgrip_geometry().pad_radius,
        contact_radius=x.lower_pad_radius))
    summary = {"scenario": args.scenario_file or args.scenario or "execute",
               "object": scenario.object, **result.to_dict(), "html": outputs.path("--html"),
               "plot": outputs.path("--plot")}
    if args.json:
        print(json_text(summary))
    else:
        e, p = summary["error"], summary["plan"]
        print(f"dxgrip execute: {summary['object']}, goal R_GO rpy "
              f"{scenario.execution.goal_rpy_deg} deg at {scenario.execution.goal_contact} m: "
              f"ended {e['angle_deg']:.2f} deg and {e['contact_m'] * 1e3:.2f} mm from it "
              f"(off its own plan by {summary['execution_error']['angle_deg']:.2f} deg); plan "
              f"{p['rolling_length_m']:.3f} m of rolling in {p['planning_time_s']:.1f} s, "
              f"motion {summary['motion_time_s']:.1f} s (lower pad turned "
              f"{summary['lower_pad_turning_rad']:.1f} rad), {summary['sim_time_s']:.1f} s "
              f"simulated at {summary['realtime_rate']:.2f}x real time"
              + (f"; closed loop ({result.closed_loop}): {summary['replans']['count']} "
                 f"corrections" if result.closed_loop != "off" else "")
              + "".join(f"; wrote {path}" for path in (summary["html"], summary["plot"]) if path))
    _wait(args, meshcat)
    status = _execution_status("execute", result)
    if status:
        return status
    return _output_status(outputs)


def _execution_status(command: str, result) -> int:
    """1 (saying why on stderr) when an executed manoeuvre lost the grasp or missed the goal
    beyond the targets of its loop, else 0."""
    import numpy as np

    from drake_dxgrip.execution import goal_targets

    if result.grasp_lost_at is not None:
        print(f"dxgrip {command}: the grasp was lost at t = {result.grasp_lost_at:.3f} s "
              f"({result.grasp_lost_reason}); the run stopped there", file=sys.stderr)
        return 1
    angle, contact = goal_targets(result.closed_loop)
    loop = "open loop: see the README" if result.closed_loop == "off" else "closed loop"
    if not result.reached_goal:
        failed = [c["failed"] for c in result.replans if "failed" in c]
        print(f"dxgrip {command}: missed the goal: {np.degrees(result.error_angle):.2f} deg "
              f"and {result.error_contact * 1e3:.2f} mm off, beyond {angle:g} deg / "
              f"{contact * 1e3:g} mm ({loop}"
              + (f"; the corrections stopped: {failed[0]}" if failed else "") + ")",
              file=sys.stderr)
        return 1
    return 0


def _pipeline(args) -> int:
    from drake_dxgrip.pipeline import pipeline_scenarios, run_pipeline

    explore, execute = _load_scenario(args.command, lambda: pipeline_scenarios(
        args.object, args.goal_rpy_deg, args.goal_contact or (0.0, 0.0),
        closed_loop=args.closed_loop, explore_duration=args.explore_duration))
    result = _with_progress(args, "pipeline", run_pipeline, explore, None, execute=execute)
    summary = {"object": args.object, **result.to_dict()}
    if args.json:
        print(json_text(summary))
    else:
        e, r = summary["error"], summary["reconstruction"]
        print(f"dxgrip pipeline: {args.object}, reconstructed to "
              f"{r.get('rms_radial_error_rel', float('nan')) * 100:.2f} % rms (lambda "
              f"{r['regularization']:.3g}), goal R_GO rpy {list(args.goal_rpy_deg)} deg: ended "
              f"{e['angle_deg']:.2f} deg and {e['contact_m'] * 1e3:.2f} mm from it ("
              f"{result.execution.closed_loop if result.execution.closed_loop != 'off' else 'open'}"
              f" loop, {summary['replans']['count']} corrections); phases "
              + ", ".join(f"{k} {v:.0f} s" for k, v in summary["phase_times_s"].items()))
    return _execution_status("pipeline", result.execution)


def _sweep(args) -> int:
    from drake_dxgrip.plotting import plot_sweep
    from drake_dxgrip.sweep import load_sweep, run_sweep, summarize

    spec, cells = load_sweep(args.sweep)
    outputs = _check_outputs(args, [("--out", args.out, "table"), ("--plot", args.plot, "png")])
    bar = Progress(enabled=not args.quiet, desc="sweep")
    try:
        result = run_sweep(cells, args.out, engine=args.engine, workers=args.workers,
                           address=args.address, retry_failed=args.retry_failed,
                           progress=bar)
    finally:
        bar.close()
    outputs.write("--plot", lambda p: plot_sweep(result.rows, p))
    summary = {"sweep": args.sweep, "description": spec.description, "engine": args.engine,
               "workers": result.workers, "cells": len(result.rows), "ran": result.ran,
               "kept": result.kept, "wall_time_s": result.wall_time,
               "cells_per_minute": result.cells_per_minute, "status": result.counts(),
               "by_loop": summarize(result.rows), "out": args.out,
               "plot": outputs.path("--plot"), "rows": result.rows}
    if args.json:
        print(json_text(summary))
    else:
        print(sweep_text(summary))
    wrong = sum(summary["status"].get(k, 0) for k in ("missed", "grasp_lost"))
    if wrong:  # what a sweep measures, not an error of the sweep: said, exit status 0
        print(f"dxgrip sweep: {wrong} of {len(result.rows)} cells missed their goal or lost "
              "the grasp (the status column)", file=sys.stderr)
    failed = summary["status"].get("failed", 0)
    if failed:
        print(f"dxgrip sweep: {failed} of {len(result.rows)} cells failed (their errors are in "
              "the table)", file=sys.stderr)
    return _output_status(outputs, 1 if failed else 0)


def _simulate(args) -> int:
    import numpy as np

    from drake_dxgrip.runs import simulate

    scenario = _station_scenario(args, None)
    outputs = _check_outputs(args, [("--html", args.html, "html")],
                             scenario_file=args.scenario_file,
                             object_spec=scenario.object)
    meshcat = _meshcat(args)
    if scenario.conveyor is not None:
        return _simulate_non_grasping(args, scenario, outputs, meshcat)
    result = _with_progress(args, "simulate", simulate, scenario, meshcat,
                            record=bool(args.html or args.wait))
    _write_html(outputs, meshcat)
    summary = {
        "scenario": args.scenario_file or args.scenario or "Defaults",
        "object": scenario.object,
        "sim_time_s": result.sim_time,
        "wall_time_s": result.wall_time,
        "realtime_rate": result.realtime_rate,
        "grasp_mode": result.grasp_mode,
        **result.grasp_summary(),
        "grasp_force_n": result.grasp_force,
        "poses": {k: {"initial": result.initial_poses[k].GetAsMatrix4().tolist(),
                      "final": v.GetAsMatrix4().tolist()}
                  for k, v in result.final_poses.items()},
        "html": outputs.path("--html"),
    }
    if args.json:
        print(json_text(summary))
    else:
        lost_at, established_at = result.grasp_lost_at, result.grasp_established_at
        moved = np.linalg.norm(result.final_poses["object"].translation()
                               - result.initial_poses["object"].translation())
        print(f"simulated {result.sim_time:.2f} s in {result.wall_time:.2f} s "
              f"({result.realtime_rate:.2f}x real time); "
              + ("grasp NOT ESTABLISHED" if established_at is None else
                 f"grasp established at {established_at:.3f} s")
              + f", grasp force {result.grasp_force:.2f} N"
              + (f"; GRASP LOST at {lost_at:.3f} s" if lost_at is not None else "")
              + f"; the object moved {moved * 1e3:.1f} mm"
              + (f"; wrote {outputs.path('--html')}" if outputs.path("--html") else ""))
    rc = _output_status(outputs, _simulate_grasp_exit_code(result))
    _wait(args, meshcat)
    return rc


def _simulate_non_grasping(args, scenario, outputs, meshcat) -> int:
    """``dxgrip simulate`` of a scenario with a conveyor (paper mode C)."""
    import math

    from drake_dxgrip.non_grasping import run_non_grasping

    result = _with_progress(args, "simulate", run_non_grasping, scenario, meshcat,
                            record=bool(args.html or args.wait))
    _write_html(outputs, meshcat)
    summary = {"scenario": args.scenario_file or args.scenario, "part": scenario.conveyor.part,
               **result.to_dict(), "html": outputs.path("--html")}
    if args.json:
        print(json_text(summary))
    else:
        moved, turned = result.displacement, result.rotation
        rel_p, rel_a = result.relative_errors()

        def percent(x):
            return "" if math.isnan(x) else f" ({100 * x:.1f} %)"

        print(f"simulated {result.sim_time:.2f} s in {result.wall_time:.2f} s "
              f"({result.realtime_rate:.2f}x real time); mode C, {scenario.conveyor.part} "
              f"pressed with {result.press_force:.2f} N on rims of {result.rim_radius * 1e3:.2f}"
              f" mm: moved {moved[0] * 1e3:.2f} mm and turned {math.degrees(turned[0]):.2f} deg"
              f" (rim kinematics: {moved[1] * 1e3:.2f} mm, {math.degrees(turned[1]):.2f} deg); "
              f"off by {result.position_error * 1e3:.3f} mm{percent(rel_p)} and "
              f"{math.degrees(result.angle_error):.3f} deg{percent(rel_a)}"
              + (f"; wrote {outputs.path('--html')}" if outputs.path("--html") else ""))
    failed = result.lost_at is not None
    if failed:
        print(f"dxgrip simulate: {result.lost_reason}; the run stopped there", file=sys.stderr)
    elif result.slipped():
        print(f"dxgrip simulate: {result.slipped()}", file=sys.stderr)
        failed = True
    rc = _output_status(outputs, 1 if failed else 0)
    _wait(args, meshcat)
    return rc


def _simulate_grasp_exit_code(result) -> int:
    """1, with a line on stderr, for a grasp that did not form or was lost; else 0."""
    if result.grasp_failure:
        print(f"dxgrip simulate: {result.grasp_failure}", file=sys.stderr)
        return 1
    if result.grasp_lost_at is not None:
        print(f"dxgrip simulate: the grasp was lost at t = {result.grasp_lost_at:.3f} s "
              f"(established at {result.grasp_established_at:.3f} s): "
              f"{result.grasp_lost_reason}; the object is no longer held", file=sys.stderr)
        return 1
    return 0


#: Every form of an object spec (drake_dxgrip.objects), as ``--object`` takes them.
OBJECT_FORMS = ("sphere:R", "ellipsoid:A,B,C", "cone_sphere[:R,H,ALPHA_DEG]",
                "harmonics:C0,C1,...", "harmonics:PATH.npz", "mesh:PATH")
_OBJECT_HELP = (
    "the object, in metres: sphere:R; ellipsoid:A,B,C (semi-axes along the object's x, y, z); "
    "cone_sphere[:R,H,ALPHA_DEG] (the paper's Fig. 16: a ball of radius R cut by a cone of "
    "half-angle ALPHA_DEG degrees whose apex is H below the centre; default 0.025,0.025,45); "
    "harmonics:C0,C1,... (spherical-harmonic coefficients of the radius, ordered l*l + l + m); "
    "harmonics:PATH.npz (an array 'coefficients'); mesh:PATH (a watertight mesh file)")


def _version_text() -> str:
    """``dxgrip --version``: this package's version and Drake's."""
    import importlib.metadata

    from drake_dxgrip import __version__

    try:
        drake = importlib.metadata.version("drake")
    except importlib.metadata.PackageNotFoundError:  # a Drake built from source
        import pydrake

        drake = getattr(pydrake, "__version__", "unknown version")
    return f"dxgrip {__version__} (drake {drake})"


def _scenario_descriptions(path) -> dict:
    """``{name: description}`` of a file of named scenarios: each top-level entry's
    description is the first sentence of the block of ``#`` comment lines right above it
    (example command lines left out), "" for an entry without one."""
    import re

    described, block = {}, []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            text = line.lstrip("#").strip()
            block.append("" if text.startswith("dxgrip ") else text)
            continue
        entry = re.match(r"([A-Za-z0-9][\w.-]*)\s*:", line)
        if entry:
            prose = " ".join(" ".join(block).split())
            described[entry.group(1)] = re.split(r"(?<=[.!?])\s+(?=[A-Z])", prose,
                                                 maxsplit=1)[0]
        block = []
    return described


def _named_scenarios() -> list:
    """Every named scenario: ``{"name", "kind", "file", "commands", "description"}``; a
    station scenario with an ``exploration`` block is made for ``explore``, the others for
    ``simulate`` (both commands take every station scenario); then the named sweeps."""
    import yaml

    from drake_dxgrip.planners.scenario import named_scenarios
    from drake_dxgrip.resources import models_path
    from drake_dxgrip.scenario import named_station_scenarios

    out = []
    for kind, filename, names in (("planning", "planning.yaml", named_scenarios()),
                                  ("station", "station.yaml", named_station_scenarios())):
        path = models_path("scenarios", filename)
        described = _scenario_descriptions(path)
        raw = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
        for name in names:
            entry = raw.get(name) or {}
            commands = (["plan"] if kind == "planning" else
                        ["explore"] if "exploration" in entry else
                        ["execute"] if "execution" in entry else ["simulate"])
            out.append({"name": name, "kind": kind, "file": f"models/scenarios/{filename}",
                        "commands": commands, "description": described.get(name, "")})
    from drake_dxgrip.sweep import load_sweep, named_sweeps

    for name in named_sweeps():
        spec, cells = load_sweep(name)
        out.append({"name": name, "kind": "sweep", "file": f"models/sweeps/{name}.yaml",
                    "commands": ["sweep"],
                    "description": f"{spec.description} ({len(cells)} cells)"})
    return out


def _scenarios(args) -> int:
    """``dxgrip scenarios``: the named scenarios of every kind, with the command each is made
    for and a one-line description (``--json``: the same as a list)."""
    import textwrap

    scenarios = _named_scenarios()
    if args.json:
        print(json_text(scenarios))
        return 0
    width = max(60, min(shutil.get_terminal_size().columns - 1, 110))
    name_width = max(len(s["name"]) + len(s["commands"][0]) for s in scenarios) + 5
    heads = {
        "planning": "Planning scenarios (models/scenarios/planning.yaml), for "
                    "`dxgrip plan --scenario NAME`:",
        "station": "Station scenarios (models/scenarios/station.yaml), for "
                   "`dxgrip simulate --scenario NAME`, `dxgrip explore --scenario NAME` and "
                   "`dxgrip execute --scenario NAME` (each takes every one; in brackets the "
                   "command it is made for):",
        "sweep": "Sweeps (models/sweeps/NAME.yaml), for `dxgrip sweep NAME`:",
    }
    kind = None
    for s in scenarios:
        if s["kind"] != kind:
            print(("\n" if kind else "") + textwrap.fill(heads[s["kind"]], width))
            kind = s["kind"]
        label = f"{s['name']} [{s['commands'][0]}]"
        print(textwrap.fill(s["description"] or "(no description)", width,
                            initial_indent=f"  {label:<{name_width}}",
                            subsequent_indent=" " * (name_width + 2)))
    print("\n" + textwrap.fill("Without --scenario, simulate runs every field at its default "
                               "and explore runs `explore`; a scenario file of your own takes "
                               "the place of these (dxgrip COMMAND FILE [--scenario NAME]).",
                               width))
    return 0


def _station_arguments(parser, scenario_help: str, object_help: str) -> None:
    """The arguments ``simulate`` and ``explore`` share."""
    parser.add_argument("scenario_file", nargs="?", metavar="SCENARIO_FILE",
                        help="station scenario YAML file")
    parser.add_argument("--scenario", metavar="NAME", help=scenario_help)
    parser.add_argument("--object", help=object_help)
    parser.add_argument("--scenario-text", help="YAML merged over the scenario")
    parser.add_argument("--duration", type=float, help="simulated seconds")
    parser.add_argument("--meshcat", action="store_true",
                        help="visualize live in Meshcat, served on localhost only (open the "
                             "printed address in a browser on this machine)")
    parser.add_argument("--meshcat-host", metavar="HOST",
                        help="serve the live Meshcat on HOST instead of localhost (implies "
                             "--meshcat); '*' or 0.0.0.0 is every interface: anyone who can "
                             "reach this machine can then view and control the viewer")
    parser.add_argument("--wait", action="store_true",
                        help="after the run keep the live Meshcat open (its replay controls "
                             "included) until Enter or Ctrl-C is pressed (implies --meshcat; "
                             "does not wait when stdin is not a terminal)")
    parser.add_argument("--html", help="write a self-contained Meshcat replay here (an HTML "
                                       "file a browser plays offline)")
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    parser.add_argument("--quiet", action="store_true", help="no progress display")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dxgrip", description="Dexterous manipulation by rolling with DxGrip-II, in Drake."
    )
    parser.add_argument("--version", action="version", version=_version_text(),
                        help="print the versions of dxgrip and Drake and exit")
    parser.add_argument("--debug", action="store_true",
                        help="on an error, show its traceback, not only its one line")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    demo = sub.add_parser("demo", help="roll an ellipsoid on a plane and check the kinematics")
    demo.add_argument("--plot", default="dxgrip_demo.png",
                      help="PNG to write (default: %(default)s)")
    demo.add_argument("--no-plot", action="store_true", help="do not write a plot")
    demo.add_argument("--seed", type=int, default=0, help="seed of the random polyline")
    demo.add_argument("--no-plan", action="store_true", help="skip the corridor planning")
    demo.add_argument("--no-simulate", action="store_true", help="skip the Drake simulation")
    demo.add_argument("--json", action="store_true", help="print the summary as JSON")
    demo.add_argument("--quiet", action="store_true", help="no progress display")
    demo.set_defaults(func=_demo)
    plan = sub.add_parser("plan", help="plan a rolling motion among obstacles")
    plan.add_argument("scenario_file", nargs="?", metavar="SCENARIO_FILE",
                      help="planning scenario YAML file")
    plan.add_argument("--scenario", metavar="NAME",
                      help="a named scenario of SCENARIO_FILE, or without one of "
                           "models/scenarios/planning.yaml (e.g. paper_corridor)")
    plan.add_argument("--scenario-text", help="YAML merged over the scenario")
    plan.add_argument("--out", help="write the plan as JSON here")
    plan.add_argument("--plot", help="write a PNG of the contact paths here")
    plan.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    plan.add_argument("--quiet", action="store_true", help="no progress display")
    plan.set_defaults(func=_plan)
    sim = sub.add_parser("simulate", help="simulate the DxGrip-II station")
    _station_arguments(sim, "a named scenario of SCENARIO_FILE, or without one of "
                            "models/scenarios/station.yaml (default: every field at its "
                            "default; `dxgrip scenarios` lists them)",
                       _OBJECT_HELP)
    sim.set_defaults(func=_simulate)

    ex = sub.add_parser("explore", help="explore an object by rolling and reconstruct it")
    _station_arguments(ex, "a named scenario of SCENARIO_FILE, or without one of "
                           "models/scenarios/station.yaml (default: explore; explore_tactile "
                           "senses the contacts from the force/torque sensors; explore_planned "
                           "and explore_planned_tactile plan every roll on what is known so "
                           "far; explore_directed and explore_directed_tactile direct every "
                           "figure-eight at it; explore_cone; `dxgrip scenarios` lists them)",
                       _OBJECT_HELP + "; a mesh has no radial function, so no accuracy "
                                      "figures")
    ex.add_argument("--out", help="write the reconstruction (coefficients, settings) .npz")
    ex.add_argument("--mesh", help="write the reconstruction as a mesh in the object's frame")
    ex.add_argument("--plot", help="write a PNG of the samples and the radial error")
    ex.set_defaults(func=_explore)
    exe = sub.add_parser("execute", help="plan a rolling manoeuvre on the gripper and execute "
                                         "it in the station")
    _station_arguments(exe, "a named scenario of SCENARIO_FILE, or without one of "
                            "models/scenarios/station.yaml (default: execute; "
                            "execute_sphere)", _OBJECT_HELP + "; it needs an analytic surface")
    exe.add_argument("--goal-rpy-deg", nargs=3, type=float, metavar=("R", "P", "Y"),
                     help="the goal orientation R_GO (Drake RollPitchYaw, degrees) in the "
                          "grasp frame G")
    exe.add_argument("--goal-contact", nargs=2, type=float, metavar=("X", "Y"),
                     help="the goal contact point on the lower pad, in G (m; default its "
                          "centre)")
    exe.add_argument("--closed-loop", metavar="MODE",
                     help="close the loop on the measured pose: after each motion, plan a "
                          "correction from it while it is off the goal "
                          "(execution.closed_loop.mode; mocap: the true pose with 0.2 mm / "
                          "0.2 deg of noise; estimate: the shape reconstructor's pose "
                          "estimate from the tactile sensing); default the scenario's (off: "
                          "open loop)")
    exe.add_argument("--plot", metavar="PNG", help="draw planned against achieved: the lower "
                                                   "contact on the pad, the joints, the error")
    exe.set_defaults(func=_execute)
    pipe = sub.add_parser("pipeline", help="explore an unknown object, reconstruct it, plan on "
                                           "the reconstruction and execute on the object")
    pipe.add_argument("--object", required=True, help=_OBJECT_HELP)
    pipe.add_argument("--goal-rpy-deg", nargs=3, type=float, required=True,
                      metavar=("R", "P", "Y"), help="the goal orientation R_GO (Drake "
                                                    "RollPitchYaw, degrees) in G")
    pipe.add_argument("--goal-contact", nargs=2, type=float, metavar=("X", "Y"),
                      help="the goal contact point on the lower pad, in G (m; default its "
                           "centre)")
    pipe.add_argument("--closed-loop", metavar="MODE",
                      help="off, mocap or estimate (execution.closed_loop.mode; default off)")
    pipe.add_argument("--explore-duration", type=float, metavar="S",
                      help="simulated seconds of exploration (default the explore "
                           "scenario's, 20)")
    pipe.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    pipe.add_argument("--quiet", action="store_true", help="no progress display")
    pipe.set_defaults(func=_pipeline)
    sw = sub.add_parser("sweep", help="run the pipeline over a grid or random sample of "
                                      "cells, locally or on Ray, into a resumable table")
    sw.add_argument("sweep", metavar="SWEEP", help="a sweep YAML file, or the name of one that "
                                                   "ships with dxgrip (smoke)")
    sw.add_argument("--engine", default="local", help="local (a process pool over the cores; "
                                                      "the default) or ray")
    sw.add_argument("--address", help="a Ray cluster's address (--engine ray; default: start "
                                      "Ray on this machine)")
    sw.add_argument("--workers", type=int, metavar="N",
                    help="processes (local) or CPUs (ray, on this machine); default the cores")
    sw.add_argument("--out", metavar="TABLE", help="the results table, .csv or .parquet: "
                                                  "rewritten after every finished cell, and "
                                                  "its cells skipped when run again")
    sw.add_argument("--retry-failed", action="store_true",
                    help="run the cells --out holds as failed again")
    sw.add_argument("--plot", metavar="PNG", help="final error against reconstruction error, "
                                                  "open against closed loop")
    sw.add_argument("--json", action="store_true", help="print a JSON summary (and every row)")
    sw.add_argument("--quiet", action="store_true", help="no progress display")
    sw.set_defaults(func=_sweep)
    scenarios = sub.add_parser("scenarios", help="list the named scenarios of every kind and "
                                                 "the commands that take them")
    scenarios.add_argument("--json", action="store_true", help="print the list as JSON")
    scenarios.set_defaults(func=_scenarios)
    return parser


def main(argv=None) -> int:
    """The one error path of every command: the project's errors (bad scenarios, objects,
    problems and output paths, all :class:`~drake_dxgrip.errors.DxGripError`) are one line on
    stderr and exit 2, their traceback only with ``--debug``; Ctrl-C is one line and exit 130.
    Anything else is a bug and keeps Python's traceback."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except DxGripError as exc:
        if args.debug:
            traceback.print_exc(file=sys.stderr)
        print(f"dxgrip {args.command}: {type(exc).__name__}: {_one_line(str(exc))}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if args.debug:
            traceback.print_exc(file=sys.stderr)
        print(f"dxgrip {args.command}: interrupted", file=sys.stderr)
        return 130


def _one_line(message: str) -> str:
    """A message on one line: its lines joined (a message from a library may span several)."""
    return " ".join(line.strip() for line in message.splitlines() if line.strip())


if __name__ == "__main__":
    sys.exit(main())
