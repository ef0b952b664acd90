"""Robustness at scale: ``dxgrip sweep`` runs the pipeline over a grid or a random sample of
cells (the closed-loop issue, part 3).

The paper's question (§VI) is how reconstruction errors degrade execution.  A sweep answers it
with a table: every **cell** is one run of :func:`~drake_dxgrip.pipeline.run_pipeline` (explore
an object, reconstruct it, plan on the reconstruction, execute on the true object) with its own
parameters (:class:`SweepCell`: the object, the goal, open or closed loop, the exploration's
sensing, sensor noise, harmonic degree and lambda, the pads' true friction against the model's,
the planned object's scale, the seed), and a **row** of the table is what it measured
(:data:`RESULT_COLUMNS`).

The sweep file
--------------
YAML, typed (:class:`SweepSpec`; an unknown key is an error naming it)::

    base:                      # every cell's parameters, where the grid does not vary them
      goal_rpy_deg: [20, 0, 30]
      explore_duration: 10.0
    grid:                      # the cross product of these axes (each a list of values)
      object: [sphere:0.022, "ellipsoid:0.03,0.025,0.022"]
      closed_loop: [off, mocap]
    random:                    # or: count cells drawn at random (seeded by `seed`)
      count: 0
      uniform: {friction_scale: [0.7, 1.3]}     # numeric axes, [low, high]
      choice: {degree: [4, 6]}                  # any axis, one of the values
      ellipsoid_semi_axes: [0.020, 0.035]       # the object: an ellipsoid drawn in this
      ellipsoid_max_aspect: 1.7                 # range, longest / shortest axis at most this
    seeds: [0, 1]              # every cell once with each seed (default: [seed])
    seed: 0                    # the random draws' seed

A grid and a random sample may be given together: the random draws are then made for every
grid cell.  A grid axis given as an empty list, a random sample of no cells or a sweep of no
cell at all is a :class:`~drake_dxgrip.errors.SweepError` naming it.  Every cell is checked
(its scenarios built and validated) before anything runs.

Cells, seeds, resuming
----------------------
A cell's id is a hash of its parameters, so the same cell has the same id in every sweep
file and on every machine.  Its seed seeds everything random in it: the exploration gait's
orientations, the force/torque sensors' noise and the motion capture's noise.  The results
file is rewritten (atomically) after every finished cell; a rerun with the same file keeps its
rows and runs only the cells it lacks (``retry_failed`` runs the failed ones again too).  A
cell that raises is a row with status ``failed`` and the error, not a lost cell; a worker
process that dies fails the cells it was running, and the sweep goes on.

Cells that share an exploration (the same object, exploration settings, friction and seed)
are one **task**: explored and reconstructed once, executed for each.  Tasks run on an engine:

- ``local``: a process pool over the cores (``spawn``ed processes, one BLAS thread each);
- ``ray``: Ray tasks (``ray.init()`` on this machine, or ``address`` for a cluster whose
  workers have drake-dxgrip installed), one CPU each.

Both call the same function on the same tasks, and the table does not depend on the engine
(``tests/test_sweep.py`` checks it), the order in which cells finish or the number of workers.
"""

import contextlib
import csv
import dataclasses
import hashlib
import itertools
import json
import math
import os
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_dxgrip.errors import DxGripError, ScenarioError, SweepError

__all__ = ["ENGINES", "PARAMETER_COLUMNS", "RESULT_COLUMNS", "SweepCell", "SweepResult",
           "SweepSpec", "cell_id", "cell_scenarios", "load_sweep", "named_sweeps",
           "read_table", "run_cell_group", "run_sweep", "summarize", "sweep_cells",
           "write_table"]

#: The engines ``run_sweep`` runs tasks on.
ENGINES = ("local", "ray")


@dataclass
class SweepCell:
    """The parameters of one cell: one run of the pipeline (SI units)."""

    # The object explored and executed (an object spec: sphere:R, ellipsoid:A,B,C, ...).
    object: str = "ellipsoid:0.03,0.025,0.022"
    # The goal orientation R_GO (Drake RollPitchYaw, degrees) and contact point on the lower
    # pad in G (m), as `dxgrip execute --goal-rpy-deg / --goal-contact`.
    goal_rpy_deg: list[float] = field(default_factory=lambda: [20.0, 0.0, 30.0])
    goal_contact: list[float] = field(default_factory=lambda: [0.0, 0.0])
    # The execution's loop: off (open loop), mocap or estimate (execution.closed_loop.mode).
    closed_loop: str = "mocap"
    # Seconds of exploration (the `explore` scenario's duration).
    explore_duration: float = 20.0
    # The exploration's contacts: contact_results (exact) or tactile.
    contacts: str = "contact_results"
    # The fit's harmonic degree and lambda (a number as a string, or "gcv"); null: the
    # `explore` scenario's.
    degree: int | None = None
    regularization: str | None = None
    # The force/torque sensors' noise (standard deviation; N and N m).
    force_noise: float = 0.0
    torque_noise: float = 0.0
    # The motion capture's noise (rms; m and degrees), for closed_loop mocap.
    mocap_position_noise: float = 0.0002
    mocap_angle_noise_deg: float = 0.2
    # The pads' true friction relative to the model's (the planner and the mapping assume the
    # model's): 0.7 is a model 30 % too high.
    friction_scale: float = 1.0
    # The planner and the mapping assume the reconstruction scaled by this (a deliberate
    # model error: execution.planned_object_scale).
    planned_object_scale: float = 1.0
    # Seeds the cell's exploration gait, sensor noise and motion-capture noise.
    seed: int = 0


#: The planner's shortening stage's time limit in a sweep's cells (s): long enough that its
#: step limit (execution.planner.optimisation_steps) ends it, on any load (cell_scenarios).
SWEEP_OPTIMISATION_TIME_LIMIT = 900.0

#: The cell parameters that only the execution uses: cells that differ in these alone share
#: one exploration and reconstruction.
EXECUTION_PARAMETERS = ("goal_rpy_deg", "goal_contact", "closed_loop", "mocap_position_noise",
                        "mocap_angle_noise_deg", "planned_object_scale")
_NUMERIC = tuple(f.name for f in dataclasses.fields(SweepCell) if f.type is float)


def _list_of(t):
    inner = {int | None: int, str | None: str}.get(t, t)
    return list[inner]


# The grid: every parameter of SweepCell as a list of values (empty: not varied).
SweepGrid = dataclasses.make_dataclass(
    "SweepGrid",
    [(f.name, _list_of(f.type), field(default_factory=list))
     for f in dataclasses.fields(SweepCell)],
    namespace={"__doc__": "Grid axes: each parameter of SweepCell as a list of values."})
# Uniform ranges [low, high] of the numeric parameters.
SweepRanges = dataclasses.make_dataclass(
    "SweepRanges", [(name, list[float], field(default_factory=list)) for name in _NUMERIC],
    namespace={"__doc__": "Uniform ranges [low, high] of SweepCell's numeric parameters."})
for _cls in (SweepGrid, SweepRanges):
    _cls.__module__ = __name__


@dataclass
class SweepRandom:
    """Cells drawn at random (module docstring)."""

    # How many cells to draw (for each grid cell).
    count: int = 0
    # Numeric parameters drawn uniformly in [low, high].
    uniform: SweepRanges = field(default_factory=SweepRanges)
    # Any parameter drawn from a list of values.
    choice: SweepGrid = field(default_factory=SweepGrid)
    # The object drawn as an ellipsoid: semi-axes uniform in [low, high] (m), redrawn until
    # the longest is at most ellipsoid_max_aspect times the shortest.
    ellipsoid_semi_axes: list[float] = field(default_factory=list)
    ellipsoid_max_aspect: float = 1.7


@dataclass
class SweepSpec:
    """A sweep file (module docstring)."""

    # What the sweep is for (one line).
    description: str = ""
    # Every cell's parameters where the grid and the random draws do not set them.
    base: SweepCell = field(default_factory=SweepCell)
    grid: SweepGrid = field(default_factory=SweepGrid)
    random: SweepRandom = field(default_factory=SweepRandom)
    # Every cell is run once with each of these seeds (empty: [seed]).
    seeds: list[int] = field(default_factory=list)
    # Seeds the random draws (and is the cells' seed when `seeds` is empty).
    seed: int = 0


def named_sweeps() -> list[str]:
    """The sweeps that ship with the package (``models/sweeps/NAME.yaml``)."""
    from drake_dxgrip.resources import models_path

    return sorted(p.stem for p in Path(models_path("sweeps")).glob("*.yaml"))


def load_sweep(source) -> tuple[SweepSpec, list[SweepCell]]:
    """The sweep ``source`` (a file, or the name of a sweep that ships with the package) and its
    cells, every one checked.

    Raises
    ------
    SweepError
        No such file or named sweep, an unknown key or a value of the wrong type (naming the
        field), an empty grid axis or random sample, or a cell whose scenarios are invalid
        (naming the cell and the field).
    """
    from drake_dxgrip.resources import models_path
    from drake_dxgrip.yaml_loading import load_typed

    path = Path(str(source)).expanduser()
    if not path.is_file():
        if str(source) in named_sweeps():
            path = Path(models_path("sweeps", f"{source}.yaml"))
        else:
            raise SweepError(f"no sweep file {str(source)!r} and no named sweep of that name; "
                             f"the named ones are {named_sweeps()}")
    try:
        spec = load_typed(SweepSpec, filename=path)
    except ScenarioError as exc:
        message = str(exc).replace("scenario field", "field").replace(
            f" (in scenario file {str(path)!r})", "").replace(f"scenario file {str(path)!r}: ",
                                                              "")
        if "got a boolean" in message:
            message += " (YAML reads off, on, yes and no as booleans: quote them, \"off\")"
        raise SweepError(f"sweep file {str(path)!r}: {message}") from exc
    empty = _empty_grid_axes(path)
    if empty:
        raise SweepError(f"sweep file {str(path)!r}: grid.{empty[0]} is an empty list: the "
                         "grid has no cells (give the axis values, or leave the axis out)")
    return spec, sweep_cells(spec, source=str(path))


def _empty_grid_axes(path: Path) -> list[str]:
    # The typed loader reads an empty list as "not varied"; given in the file, it is a grid of
    # no cells, which a user means to be an error.
    import yaml

    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError):
        return []  # load_typed has said what is wrong
    grid = raw.get("grid") if isinstance(raw, dict) else None
    return sorted(k for k, v in grid.items() if v == []) if isinstance(grid, dict) else []


def sweep_cells(spec: SweepSpec, source: str = "the sweep") -> list[SweepCell]:
    """Every cell of ``spec``: the grid's cross product (in the order of SweepCell's fields),
    for each grid cell ``random.count`` draws, each with every seed; each checked
    (:func:`cell_scenarios`).  Raises :class:`SweepError` (module docstring)."""
    base = dataclasses.asdict(spec.base)
    axes = {f.name: list(getattr(spec.grid, f.name)) for f in dataclasses.fields(SweepGrid)
            if getattr(spec.grid, f.name)}
    grid = [dict(zip(axes, values)) for values in itertools.product(*axes.values())]
    r = spec.random
    drawn = _random_draws(r, spec.seed) if _random_given(r) else [{}]
    if _random_given(r) and r.count <= 0:
        raise SweepError(f"{source}: random.count is {r.count}: a random sample needs at least "
                         "one cell")
    seeds = list(spec.seeds) or [spec.seed]
    cells = []
    for g in grid:
        for d in drawn:
            for seed in seeds:
                cells.append(SweepCell(**{**base, **g, **d, "seed": int(seed)}))
    if not cells:
        raise SweepError(f"{source}: the sweep has no cells")
    for i, cell in enumerate(cells):
        try:
            cell_scenarios(cell)
        except DxGripError as exc:
            raise SweepError(f"{source}: cell {i} ({_describe(cell)}): {exc}") from exc
    return cells


def _random_given(r: SweepRandom) -> bool:
    return bool(r.count or r.ellipsoid_semi_axes
                or any(getattr(r.uniform, n) for n in _NUMERIC)
                or any(getattr(r.choice, f.name) for f in dataclasses.fields(SweepGrid)))


def _random_draws(r: SweepRandom, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(max(r.count, 0)):
        d = {}
        for name in _NUMERIC:
            lo_hi = getattr(r.uniform, name)
            if lo_hi:
                if len(lo_hi) != 2 or not lo_hi[0] <= lo_hi[1]:
                    raise SweepError(f"random.uniform.{name} must be [low, high] with low <= "
                                     f"high, got {lo_hi}")
                d[name] = float(rng.uniform(lo_hi[0], lo_hi[1]))
        for f in dataclasses.fields(SweepGrid):
            values = getattr(r.choice, f.name)
            if values:
                d[f.name] = values[int(rng.integers(len(values)))]
        if r.ellipsoid_semi_axes:
            d["object"] = _draw_ellipsoid(rng, r.ellipsoid_semi_axes, r.ellipsoid_max_aspect)
        draws.append(d)
    return draws


def _draw_ellipsoid(rng, lo_hi, max_aspect: float) -> str:
    if len(lo_hi) != 2 or not 0.0 < lo_hi[0] <= lo_hi[1]:
        raise SweepError(f"random.ellipsoid_semi_axes must be [low, high] with 0 < low <= "
                         f"high (m), got {lo_hi}")
    if not max_aspect >= 1.0:
        raise SweepError(f"random.ellipsoid_max_aspect must be >= 1, got {max_aspect}")
    for _ in range(10_000):
        a = np.sort(np.round(rng.uniform(lo_hi[0], lo_hi[1], 3), 4))[::-1]
        if a[0] <= max_aspect * a[2]:
            return "ellipsoid:" + ",".join(f"{v:.4f}" for v in a)
    raise SweepError(f"no ellipsoid with semi-axes in {lo_hi} m and aspect <= {max_aspect} "
                     "in 10000 draws")


def cell_id(cell: SweepCell) -> str:
    """A hash of the cell's parameters (12 hex digits): the same cell, the same id."""
    text = json.dumps(_canonical(dataclasses.asdict(cell)), sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def _group_id(cell: SweepCell) -> str:
    d = {k: v for k, v in dataclasses.asdict(cell).items() if k not in EXECUTION_PARAMETERS}
    return hashlib.sha1(json.dumps(_canonical(d), sort_keys=True).encode()).hexdigest()[:12]


def _canonical(d: dict) -> dict:
    return {k: ([float(x) for x in v] if isinstance(v, list) else
                float(v) if isinstance(v, float) else v) for k, v in d.items()}


def _describe(cell: SweepCell) -> str:
    return (f"{cell.object}, goal {list(cell.goal_rpy_deg)} deg, {cell.closed_loop}, "
            f"seed {cell.seed}")


def cell_scenarios(cell: SweepCell):
    """The ``explore`` and ``execute`` scenarios of ``cell`` (checked)."""
    from drake_dxgrip.pipeline import pipeline_scenarios
    from drake_dxgrip.scenario import validate_station_scenario

    explore, execute = pipeline_scenarios(cell.object, cell.goal_rpy_deg, cell.goal_contact,
                                          closed_loop=cell.closed_loop,
                                          explore_duration=cell.explore_duration)
    e = dataclasses.replace(explore.exploration, contacts=cell.contacts, seed=cell.seed)
    if cell.degree is not None:
        e = dataclasses.replace(e, degree=int(cell.degree))
    if cell.regularization is not None:
        e = dataclasses.replace(e, regularization=str(cell.regularization))
    sensors = dataclasses.replace(explore.ft_sensor, noise_std_force=cell.force_noise,
                                  noise_std_torque=cell.torque_noise, seed=cell.seed)
    pads = dataclasses.replace(explore.pad_contact, friction_scale=cell.friction_scale)
    explore = dataclasses.replace(explore, exploration=e, ft_sensor=sensors, pad_contact=pads)
    x = execute.execution
    if x.planner.optimisation_steps is not None:
        # The shortening stage stops at its step limit or its time limit, whichever comes
        # first; a cell's plan must be the steps', not the machine's load (a sweep fills the
        # cores), so the time limit is made one the steps reach first.
        x = dataclasses.replace(x, planner=dataclasses.replace(
            x.planner, optimisation_time_limit=max(x.planner.optimisation_time_limit,
                                                   SWEEP_OPTIMISATION_TIME_LIMIT)))
    x = dataclasses.replace(x, planned_object_scale=cell.planned_object_scale,
                            closed_loop=dataclasses.replace(
                                x.closed_loop, seed=cell.seed,
                                position_noise=cell.mocap_position_noise,
                                angle_noise_deg=cell.mocap_angle_noise_deg))
    execute = dataclasses.replace(
        execute, execution=x, pad_contact=dataclasses.replace(
            execute.pad_contact, friction_scale=cell.friction_scale),
        ft_sensor=dataclasses.replace(execute.ft_sensor, noise_std_force=cell.force_noise,
                                      noise_std_torque=cell.torque_noise, seed=cell.seed))
    for s in (explore, execute):
        validate_station_scenario(s)
    return explore, execute


# The table ------------------------------------------------------------------------------------

#: The parameter columns of a row (a cell's parameters, vectors one column per component).
PARAMETER_COLUMNS = (
    ("cell_id", str), ("object", str), ("goal_roll_deg", float), ("goal_pitch_deg", float),
    ("goal_yaw_deg", float), ("goal_contact_x", float), ("goal_contact_y", float),
    ("closed_loop", str), ("explore_duration", float), ("contacts", str), ("degree", int),
    ("regularization", str), ("force_noise", float), ("torque_noise", float),
    ("mocap_position_noise", float), ("mocap_angle_noise_deg", float),
    ("friction_scale", float), ("planned_object_scale", float), ("seed", int))
#: What a cell measured.  status: "reached" (within the loop's targets,
#: execution.goal_targets), "missed" (beyond them), "grasp_lost" or "failed" (an error, in
#: `error`).  The angle and contact errors are the final pose's; first_* after the first plan
#: alone (the final for open loop; closed loop plans its first from the measured start pose,
#: so it is what open loop from that measurement would have ended at).
#: recon_*: the reconstruction planned on (lambda used, coverage, rms radial error and
#: Hausdorff distance relative to the object's mean radius).  Times are wall seconds.
RESULT_COLUMNS = (
    ("status", str), ("error", str), ("angle_error_deg", float), ("contact_error_m", float),
    ("first_angle_error_deg", float), ("first_contact_error_m", float), ("replans", int),
    ("rolling_length_m", float), ("grasp_lost_at_s", float), ("recon_degree", int),
    ("recon_regularization", float), ("recon_coverage", float), ("recon_rms_rel", float),
    ("recon_hausdorff_rel", float), ("pose_drift_angle_deg", float), ("sim_time_s", float),
    ("explore_s", float), ("reconstruct_s", float), ("plan_s", float), ("execute_s", float),
    ("cell_s", float))
#: Columns that depend on the machine and its load, not on the cell.
TIMING_COLUMNS = ("explore_s", "reconstruct_s", "plan_s", "execute_s", "cell_s")
COLUMNS = PARAMETER_COLUMNS + RESULT_COLUMNS
_TYPES = dict(COLUMNS)


def _parameter_row(cell: SweepCell) -> dict:
    row = {"cell_id": cell_id(cell)}
    for k, v in dataclasses.asdict(cell).items():
        if k == "goal_rpy_deg":
            row.update(zip(("goal_roll_deg", "goal_pitch_deg", "goal_yaw_deg"), map(float, v)))
        elif k == "goal_contact":
            row.update(zip(("goal_contact_x", "goal_contact_y"), map(float, v)))
        else:
            row[k] = v
    return row


def _result_row(cell: SweepCell, result=None, error: str = "", seconds=None,
                reconstruction=None) -> dict:
    row = {**_parameter_row(cell), **{k: None for k, _ in RESULT_COLUMNS}}
    row["error"] = error
    if result is None:
        row["status"] = "failed"
    else:
        e = result.execution
        row["status"] = ("grasp_lost" if e.grasp_lost_at is not None else
                         "reached" if e.reached_goal else "missed")
        if e.grasp_lost_at is not None:
            row["error"] = e.grasp_lost_reason
        first = next((c for c in e.replans if "angle_deg" in c), None)
        checks = {"first_angle_error_deg": first["angle_deg"] if first else
                  float(np.degrees(e.error_angle)),
                  "first_contact_error_m": first["contact_m"] if first else e.error_contact}
        row.update(checks)
        row.update(
            angle_error_deg=float(np.degrees(e.error_angle)), contact_error_m=e.error_contact,
            replans=sum(1 for r in e.replans if r["replanned"]),
            rolling_length_m=e.plan.get("rolling_length_m"), grasp_lost_at_s=e.grasp_lost_at,
            sim_time_s=e.sim_time, **{f"{k}_s": v for k, v in result.phase_times.items()})
    if reconstruction is not None:
        r = reconstruction
        row.update(recon_degree=r.fit.degree, recon_regularization=float(r.fit.regularization),
                   recon_coverage=float(r.fit.coverage),
                   recon_rms_rel=r.accuracy.get("rms_radial_error_rel"),
                   recon_hausdorff_rel=r.accuracy.get("hausdorff_rel"),
                   pose_drift_angle_deg=float(np.degrees(r.drift_angle)),
                   explore_s=r.phase_times.get("explore"),
                   reconstruct_s=r.phase_times.get("reconstruct"))
    row["cell_s"] = seconds
    return {k: _typed(k, row.get(k)) for k, _ in COLUMNS}


def _typed(column: str, value):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "" if _TYPES[column] is str else None
    t = _TYPES[column]
    return t(value) if t is not str else str(value)


def read_table(path) -> list[dict]:
    """The rows of a results file (``.csv`` or ``.parquet``), typed as :data:`COLUMNS`;
    ``[]`` when it does not exist."""
    path = Path(path)
    if not path.exists():
        return []
    if path.suffix == ".parquet":
        pq = _pyarrow_parquet()
        rows = pq.read_table(path).to_pylist()
    else:
        with path.open(newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    if rows and set(rows[0]) != {k for k, _ in COLUMNS}:
        raise SweepError(f"{str(path)!r} is not a sweep's results file (its columns are "
                         f"{sorted(rows[0])})")
    return [{k: _parse(k, row[k]) for k, _ in COLUMNS} for row in rows]


def _parse(column: str, value):
    if value is None or (value == "" and _TYPES[column] is not str):
        return None
    return _TYPES[column](value)


def write_table(path, rows: list[dict]) -> None:
    """Write ``rows`` to ``path`` (``.csv`` or ``.parquet``) atomically, columns
    :data:`COLUMNS`, rows sorted by cell id."""
    from drake_dxgrip.outputs import write_atomically

    rows = sorted(rows, key=lambda r: r["cell_id"])
    names = [k for k, _ in COLUMNS]

    def csv_writer(tmp: Path) -> None:
        with tmp.open("w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=names)
            w.writeheader()
            for row in rows:
                w.writerow({k: ("" if row[k] is None else repr(row[k])
                                if isinstance(row[k], float) else row[k]) for k in names})

    def parquet_writer(tmp: Path) -> None:
        import pyarrow as pa

        types = {str: pa.string(), float: pa.float64(), int: pa.int64()}
        schema = pa.schema([(k, types[t]) for k, t in COLUMNS])
        _pyarrow_parquet().write_table(
            pa.Table.from_pylist(rows, schema=schema), tmp)

    write_atomically(path, parquet_writer if Path(path).suffix == ".parquet" else csv_writer)


def _pyarrow_parquet():
    try:
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise SweepError("a .parquet results file needs pyarrow: pip install "
                         "'drake-dxgrip[sweep]' (or write .csv)") from exc
    return pq


def summarize(rows: list[dict]) -> dict:
    """Per loop (open, mocap, estimate): how many cells ran, reached the goal, and the median
    and worst final angle (deg) and contact (m) errors and reconstruction rms error
    (relative)."""
    out = {}
    for loop in ("off", "mocap", "estimate"):
        mine = [r for r in rows if r["closed_loop"] == loop]
        if not mine:
            continue
        ran = [r for r in mine if r["angle_error_deg"] is not None]
        entry = {"cells": len(mine), "ran": len(ran),
                 "reached": sum(r["status"] == "reached" for r in mine),
                 "failed": sum(r["status"] == "failed" for r in mine)}
        for key in ("angle_error_deg", "contact_error_m", "recon_rms_rel"):
            values = [r[key] for r in ran if r[key] is not None]
            entry[key] = ({"median": float(np.median(values)), "worst": float(np.max(values))}
                          if values else None)
        out[loop] = entry
    return out


# Running --------------------------------------------------------------------------------------

def run_cell_group(cells: list[SweepCell]) -> list[dict]:
    """Explore and reconstruct the object of ``cells`` (which share one exploration) once and
    execute each cell on it; one row per cell.  Never raises for a cell's error: a failed
    exploration fails every cell with its error, a failed execution its own cell."""
    from drake_dxgrip.pipeline import explore_and_reconstruct, run_pipeline

    started = time.perf_counter()
    try:
        explore, _ = cell_scenarios(cells[0])
        reconstruction = explore_and_reconstruct(explore)
    except Exception as exc:  # noqa: BLE001 - recorded in the table, not lost
        message = _error_text(exc)
        seconds = time.perf_counter() - started
        return [_result_row(c, error=message, seconds=seconds) for c in cells]
    rows = []
    shared = time.perf_counter() - started
    for c in cells:
        began = time.perf_counter()
        try:
            explore, execute = cell_scenarios(c)
            result = run_pipeline(explore, execute, reconstruction=reconstruction)
        except Exception as exc:  # noqa: BLE001
            rows.append(_result_row(c, error=_error_text(exc), reconstruction=reconstruction,
                                    seconds=shared / len(cells) + time.perf_counter() - began))
            continue
        rows.append(_result_row(c, result, reconstruction=reconstruction,
                                seconds=shared / len(cells) + time.perf_counter() - began))
    return rows


def _error_text(exc: BaseException) -> str:
    if isinstance(exc, DxGripError):
        return f"{type(exc).__name__}: {exc}"
    where = traceback.extract_tb(exc.__traceback__)[-1]
    return f"{type(exc).__name__}: {exc} (at {Path(where.filename).name}:{where.lineno})"


@dataclass
class SweepResult:
    """What :func:`run_sweep` did: the table (every cell of the sweep, sorted by cell id),
    and how many cells it ran, kept from the file, and how long (s)."""

    rows: list[dict]
    ran: int
    kept: int
    wall_time: float
    engine: str
    workers: int

    @property
    def cells_per_minute(self) -> float:
        return 60.0 * self.ran / self.wall_time if self.wall_time > 0 and self.ran else 0.0

    def counts(self) -> dict:
        out: dict[str, int] = {}
        for r in self.rows:
            out[r["status"]] = out.get(r["status"], 0) + 1
        return out


def run_sweep(cells: list[SweepCell], out=None, *, engine: str = "local",
              workers: int | None = None, address: str | None = None,
              retry_failed: bool = False,
              progress: Callable[[int, int, str], None] | None = None) -> SweepResult:
    """Run every cell of ``cells`` not already in the results file ``out`` (module
    docstring), on ``engine`` with ``workers`` processes (default: the cores; for Ray with an
    ``address``, the cluster's), and write ``out`` after each finished task.

    Raises
    ------
    SweepError
        An unknown engine, workers < 1, an address without Ray, Ray not installed, or an
        ``out`` that is not a sweep's results file.
    """
    if engine not in ENGINES:
        raise SweepError(f"unknown sweep engine {engine!r}; the engines are {list(ENGINES)}")
    if workers is not None and workers < 1:
        raise SweepError(f"workers must be at least 1, got {workers}")
    if address is not None and engine != "ray":
        raise SweepError(f"an address ({address!r}) is for --engine ray, not {engine!r}")
    workers = workers or os.cpu_count() or 1
    started = time.perf_counter()
    wanted = {cell_id(c): c for c in cells}
    old = {r["cell_id"]: r for r in read_table(out)} if out is not None else {}
    kept = {k: r for k, r in old.items()
            if k in wanted and not (retry_failed and r["status"] == "failed")}
    others = {k: r for k, r in old.items() if k not in wanted}  # another sweep's: kept too
    pending = [c for k, c in wanted.items() if k not in kept]
    groups: dict[str, list[SweepCell]] = {}
    for c in pending:
        groups.setdefault(_group_id(c), []).append(c)
    tasks = _split(list(groups.values()), workers)
    rows = dict(kept)
    done = 0
    if progress is not None:
        progress(0, len(pending), f"{len(kept)} cells kept, {len(pending)} to run")
    run = _run_local if engine == "local" else _run_ray
    for task_rows in run(tasks, workers, address):
        for row in task_rows:
            rows[row["cell_id"]] = row
        done += len(task_rows)
        if out is not None:
            write_table(out, list(rows.values()) + list(others.values()))
        if progress is not None:
            progress(done, len(pending), f"{done} of {len(pending)} cells")
    table = sorted((rows[k] for k in wanted), key=lambda r: r["cell_id"])
    return SweepResult(rows=table, ran=len(pending), kept=len(kept),
                       wall_time=time.perf_counter() - started, engine=engine,
                       workers=workers)


def _split(tasks: list[list[SweepCell]], workers: int) -> list[list[SweepCell]]:
    """Fewer tasks than workers: the largest split in two until there are as many (each half
    explores again, with the same result, on a core that would otherwise wait)."""
    tasks = [list(t) for t in tasks]
    while len(tasks) < workers:
        largest = max(range(len(tasks)), key=lambda i: len(tasks[i]), default=None)
        if largest is None or len(tasks[largest]) < 2:
            break
        t = tasks.pop(largest)
        tasks[largest:largest] = [t[: len(t) // 2], t[len(t) // 2:]]
    return tasks


#: One BLAS thread per worker process: the workers fill the cores, and a cell's numbers do not
#: depend on how many threads its linear algebra had.
_WORKER_ENV = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}


@contextlib.contextmanager
def _environment(values: dict):
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _crashed(task: list[SweepCell], exc: BaseException) -> list[dict]:
    return [_result_row(c, error=f"the worker running the cell died: {_error_text(exc)}")
            for c in task]


def _run_local(tasks, workers: int, address) -> Iterator[list[dict]]:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    queue = list(reversed(tasks))  # popped from the end: in order
    context = multiprocessing.get_context("spawn")
    while queue:
        # At most `workers` tasks in the pool at a time, so that all of them are running: a
        # worker that dies (a crash, the memory) breaks the pool and fails the tasks it held,
        # which are then the ones that were running; they are recorded as failed (rerun with
        # retry_failed) and the rest go on in a new pool.
        with _environment(_WORKER_ENV), ProcessPoolExecutor(
                max_workers=min(workers, len(queue)), mp_context=context) as pool:
            running = {}
            broken = False
            while (queue or running) and not broken:
                while queue and len(running) < workers:
                    task = queue.pop()
                    running[pool.submit(run_cell_group, task)] = task
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for f in finished:
                    task = running.pop(f)
                    try:
                        yield f.result()
                    except BrokenProcessPool as exc:
                        broken = True
                        yield _crashed(task, exc)
                    except Exception as exc:  # noqa: BLE001 - pickling and the like
                        yield _crashed(task, exc)
            for task in running.values():  # the pool broke: these were running in it
                yield _crashed(task, BrokenProcessPool("a worker process died"))


def _run_ray(tasks, workers: int, address) -> Iterator[list[dict]]:
    try:
        import ray
    except ImportError as exc:
        raise SweepError("--engine ray needs Ray: pip install 'drake-dxgrip[sweep]'") from exc
    started_here = not ray.is_initialized()
    if started_here:
        if address is None:
            ray.init(num_cpus=workers, include_dashboard=False, logging_level="ERROR",
                     log_to_driver=False, runtime_env={"env_vars": dict(_WORKER_ENV)})
        else:
            ray.init(address=address, logging_level="ERROR", log_to_driver=False,
                     runtime_env={"env_vars": dict(_WORKER_ENV)})
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_cell_group)
        running = {remote.remote(t): t for t in tasks}
        while running:
            finished, _ = ray.wait(list(running), num_returns=1)
            for ref in finished:
                task = running.pop(ref)
                try:
                    yield ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - a worker that died, and the like
                    yield _crashed(task, exc)
    finally:
        if started_here:
            ray.shutdown()
