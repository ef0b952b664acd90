"""The ``dxgrip`` command line.

Subcommands:

- ``dxgrip demo``: roll the paper's ellipsoid on a plane and print the figures that check it
  (geodesics become straight lines, loops give Gauss--Bonnet holonomy); writes a plot.
- ``dxgrip plan [SCENARIO.yaml] [--scenario NAME] --out plan.json``: plan a rolling motion
  among obstacles (``--json`` summary on stdout, ``--plot plan.png``, ``--scenario-text`` YAML
  merged over the scenario).
- ``dxgrip simulate [SCENARIO.yaml] [--scenario NAME]``: simulate the DxGrip-II station
  (``--object SPEC``, ``--duration``, ``--meshcat``, ``--html out.html``, ``--json``).
- ``dxgrip explore [SCENARIO.yaml] [--scenario explore|explore_tactile|NAME]``: roll an object
  between the pads, estimate its pose, fit its shape (``--out recon.npz``, ``--mesh
  recon.obj``, ``--plot``, ``--html``, ``--json``: samples, coverage, accuracy, pose drift).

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
import sys
import warnings
from pathlib import Path

from drake_dxgrip.errors import DxGripError, ScenarioError


def _demo(args) -> int:
    from drake_dxgrip.demo import format_summary, run_demo, summary_dict

    summary = run_demo(plot_path=None if args.no_plot else args.plot, seed=args.seed,
                       plan=not args.no_plan, simulate=not args.no_simulate)
    if args.json:
        print(json.dumps(summary_dict(summary), indent=2))
    else:
        print("drake-dxgrip demo: manipulation by rolling, from kinematics to Drake\n")
        print(format_summary(summary))
    return 0


class _Progress:
    """A one-line progress display on stderr (a bar on a terminal, lines otherwise)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.tty = sys.stderr.isatty()

    def __call__(self, done: int, total: int, message: str):
        if not self.enabled:
            return
        width = 24
        filled = int(width * done / max(total, 1))
        line = f"[{'#' * filled}{'.' * (width - filled)}] {done}/{total} {message}"
        if self.tty:
            print("\r" + line[:110].ljust(110), end="", file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)

    def close(self):
        if self.enabled and self.tty:
            print(file=sys.stderr)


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


def _plan(args) -> int:
    import numpy as np

    from drake_dxgrip.planners.rolling_planner import plan_rolling
    from drake_dxgrip.planners.scenario import load_scenario
    from drake_dxgrip.resources import models_path
    from drake_dxgrip.rolling import roll_on_plane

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
    scenario = _load_scenario("plan", lambda: load_scenario(
        path, text=None if args.scenario_text is None else [("--scenario-text",
                                                              args.scenario_text)],
        scenario_name=name))
    surface = scenario.make_surface()
    obstacles = scenario.make_obstacles(surface)
    progress = _Progress(enabled=not args.quiet)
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
    if args.out:
        with open(args.out, "w") as f:
            json.dump(data, f, indent=1)
    if args.plot:
        from drake_dxgrip.plotting import plot_contact_paths

        rolled = roll_on_plane(surface, plan.start_pose, plan.plane_path)
        plot_contact_paths(
            surface, [rolled], ["plan"], args.plot, obstacles=obstacles,
            markers={"start": plan.plane_path[0],
                     "goal": np.asarray(scenario.goal.contact, float)},
            title=f"{surface!r}: {plan.moves} moves, {plan.path_length_m:.2f} m rolled, "
                  f"final error {plan.position_error_m * 1e3:.2f} mm / "
                  f"{np.rad2deg(plan.angle_error_rad):.3f} deg",
        )
    summary = {k: data[k] for k in ("planning_time_s", "moves", "move_bound", "path_length_m",
                                    "position_error_m", "angle_error_deg", "waypoints")}
    summary.update(out=args.out, plot=args.plot, object=data["object"])
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"planned in {plan.planning_time_s:.2f} s: {plan.moves} moves (bound "
              f"{plan.move_bound}), {plan.path_length_m:.3f} m of rolling; final error "
              f"{plan.position_error_m * 1e3:.3f} mm, {np.rad2deg(plan.angle_error_rad):.4f} deg"
              + (f"; wrote {args.out}" if args.out else ""))
    return 0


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


def _meshcat(args):
    """A Meshcat for --meshcat (its address on stderr) or --html, else None."""
    if not (args.meshcat or args.html):
        return None
    from pydrake.geometry import Meshcat

    meshcat = Meshcat()
    if args.meshcat:
        print(f"Meshcat: {meshcat.web_url()}", file=sys.stderr)
    return meshcat


def _explore(args) -> int:
    from drake_dxgrip.reconstruction.evaluation import reconstruction_mesh
    from drake_dxgrip.runs import run_exploration, save_reconstruction, show_reconstruction

    scenario = _station_scenario(args, "explore")
    meshcat = _meshcat(args)
    bar = _Progress(enabled=not args.quiet)
    result = run_exploration(scenario, meshcat=meshcat, progress=lambda t, total: bar(
        int(round(100 * t / total)), 100, f"t = {t:.1f} s of {total:.1f} s"))
    bar.close()
    if meshcat is not None and result.fit is not None and result.X_WE is not None:
        show_reconstruction(meshcat, result)
    if meshcat is not None and args.html:
        with open(args.html, "w") as f:
            f.write(meshcat.StaticHtml())
    if result.fit is not None:
        if args.out:
            save_reconstruction(args.out, result, scenario)
        if args.mesh and result.X_OE is not None:
            reconstruction_mesh(result.fit, result.X_OE).export(args.mesh)
        if args.plot and result.X_OE is not None:
            from drake_dxgrip.plotting import plot_reconstruction

            plot_reconstruction(result, scenario.object, args.plot)
    summary = {"scenario": args.scenario_file or args.scenario or "explore",
               "object": scenario.object, **result.summary(),
               "out": args.out, "mesh": args.mesh, "html": args.html, "plot": args.plot}
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        for key, value in summary.items():
            print(f"{key:>24}: {value}")
    if result.grasp_lost_at is not None:
        print(f"dxgrip explore: the grasp was lost at t = {result.grasp_lost_at:.3f} s; "
              f"the {result.samples} samples taken until then were kept", file=sys.stderr)
    if result.jaw_beyond_limits_at is not None:
        print(f"dxgrip explore: from t = {result.jaw_beyond_limits_at:.3f} s the jaw command "
              f"needed a crank beyond its joint range (the jaws lagged it at the hard stops)",
              file=sys.stderr)
    if result.fit is None:
        print(f"dxgrip explore: no reconstruction: {result.fit_error}", file=sys.stderr)
        return 1
    for warning in result.fit.warnings:
        print(f"dxgrip explore: warning: {warning}", file=sys.stderr)
    return 0


def _simulate(args) -> int:
    from drake_dxgrip.runs import simulate

    scenario = _station_scenario(args, None)
    meshcat = _meshcat(args)
    progress = _Progress(enabled=not args.quiet)
    steps = 100
    try:
        result = simulate(scenario, meshcat, record=bool(args.html), progress=lambda t, total:
                          progress(int(round(steps * t / total)), steps, f"t = {t:.2f} s"))
    finally:
        progress.close()
    if meshcat is not None and args.html:
        with open(args.html, "w") as f:
            f.write(meshcat.StaticHtml())
    summary = {
        "scenario": args.scenario_file or args.scenario or "Defaults",
        "object": scenario.object,
        "sim_time_s": result.sim_time,
        "wall_time_s": result.wall_time,
        "realtime_rate": result.realtime_rate,
        "grasp_mode": result.grasp_mode,
        "grasp_lost_at_s": result.grasp_lost_at,
        "grasp_force_n": result.grasp_force,
        "poses": {k: {"initial": result.initial_poses[k].GetAsMatrix4().tolist(),
                      "final": v.GetAsMatrix4().tolist()}
                  for k, v in result.final_poses.items()},
        "html": args.html,
    }
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        lost_at = result.grasp_lost_at
        print(f"simulated {result.sim_time:.2f} s in {result.wall_time:.2f} s "
              f"({result.realtime_rate:.2f}x real time); grasp force "
              f"{result.grasp_force:.2f} N"
              + (f"; GRASP LOST at {lost_at:.3f} s" if lost_at is not None else "")
              + (f"; wrote {args.html}" if args.html else ""))
    return 0


def _station_arguments(parser, scenario_help: str, object_help: str) -> None:
    """The arguments ``simulate`` and ``explore`` share."""
    parser.add_argument("scenario_file", nargs="?", metavar="SCENARIO_FILE",
                        help="station scenario YAML file")
    parser.add_argument("--scenario", metavar="NAME", help=scenario_help)
    parser.add_argument("--object", help=object_help)
    parser.add_argument("--scenario-text", help="YAML merged over the scenario")
    parser.add_argument("--duration", type=float, help="simulated seconds")
    parser.add_argument("--meshcat", action="store_true", help="visualize live in Meshcat")
    parser.add_argument("--html", help="write a self-contained Meshcat replay here")
    parser.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    parser.add_argument("--quiet", action="store_true", help="no progress display")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dxgrip", description="Dexterous manipulation by rolling with DxGrip-II, in Drake."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    demo = sub.add_parser("demo", help="roll an ellipsoid on a plane and check the kinematics")
    demo.add_argument("--plot", default="dxgrip_demo.png",
                      help="PNG to write (default: %(default)s)")
    demo.add_argument("--no-plot", action="store_true", help="do not write a plot")
    demo.add_argument("--seed", type=int, default=0, help="seed of the random polyline")
    demo.add_argument("--no-plan", action="store_true", help="skip the corridor planning")
    demo.add_argument("--no-simulate", action="store_true", help="skip the Drake simulation")
    demo.add_argument("--json", action="store_true", help="print the summary as JSON")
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
                            "default)",
                       "sphere:R, ellipsoid:A,B,C, cone_sphere, harmonics:C0,C1,..., "
                       "harmonics:PATH.npz, mesh:PATH (m)")
    sim.set_defaults(func=_simulate)

    ex = sub.add_parser("explore", help="explore an object by rolling and reconstruct it")
    _station_arguments(ex, "a named scenario of SCENARIO_FILE, or without one of "
                           "models/scenarios/station.yaml (default: explore; explore_tactile "
                           "senses the contacts from the force/torque sensors; explore_cone)",
                       "sphere:R, ellipsoid:A,B,C, cone_sphere, harmonics:C0,C1,..., "
                       "harmonics:PATH.npz (m)")
    ex.add_argument("--out", help="write the reconstruction (coefficients, settings) .npz")
    ex.add_argument("--mesh", help="write the reconstruction as a mesh in the object's frame")
    ex.add_argument("--plot", help="write a PNG of the samples and the radial error")
    ex.set_defaults(func=_explore)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except DxGripError as exc:
        print(f"dxgrip {args.command}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
