"""The planning scenario: typed dataclasses loaded from YAML.

A scenario says which object rolls (its surface), what it must avoid (a corridor, boxes, a
workspace disk for the contact point), where it starts and where it must arrive (a contact
point on the floor and an orientation), how close is close enough, and the planner's budget.
It is loaded with :func:`drake_dxgrip.yaml_loading.load_typed`, the loader of every scenario
kind -- a file (or one named entry of it) first, then texts merged over it, like Drake's
``hardware_sim --scenario_text`` -- and checked field by field; every problem is a
:class:`~drake_dxgrip.errors.ScenarioError` naming the field::

    object: ellipsoid:0.15,0.15,0.10
    obstacles:
      corridor: {width: 0.55, height: 0.25}
      boxes: [{center: [0.5, 0.2, 0.05], size: [0.1, 0.1, 0.1]}]
      workspace: {center: [0, 0], radius: 1.5}
    start: {contact: [0.0, 0.0], rpy_deg: [0, 0, 0]}
    goal: {contact: [1.0, 0.0], rpy_deg: [0, 20, 90]}
    tolerance: {position: 0.005, angle_deg: 1.0}
    planner: {time_limit: 10.0, seed: 0, max_moves: 20000}

The object is the object language of :func:`drake_dxgrip.objects.parse_object_spec`, as in the
station scenario and ``--object``; the planner needs an analytic surface: ``sphere:R``,
``ellipsoid:A,B,C``, ``harmonics:C0,C1,...`` or ``harmonics:PATH.npz``.  The named scenarios
of the repository are in ``models/scenarios/planning.yaml`` (:func:`load_named_scenario`).

Frames: P is the plane (world) frame, its xy-plane the floor on which the object rolls, z up;
O is the object frame of the surface.  The comment on each dataclass field below is that
field's YAML documentation; the YAML rules (units, pose keys, merging, deprecated keys) are in
:mod:`drake_dxgrip.yaml_loading`.

Deprecated forms, still read with a :class:`DeprecationWarning` that says what to write:
``object`` as a mapping (``{ellipsoid: [a, b, c]}``, ``{sphere: r}``,
``{harmonics: {coefficients: [...]}}``) and ``planner.time_limit_s`` (now ``time_limit``).
"""

# No ``from __future__ import annotations`` here: yaml_load_typed reads the field types from
# the dataclass fields at run time and does not resolve string annotations.

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_dxgrip.errors import ObjectModelError, ScenarioError
from drake_dxgrip.objects import object_surface, parse_object_spec
from drake_dxgrip.resources import models_path
from drake_dxgrip.rolling import resting_pose
from drake_dxgrip.yaml_loading import (
    check_structure,
    load_typed,
    named_entries,
    renamed_attribute,
    warn_deprecated,
)

__all__ = [
    "BoxSpec",
    "CorridorSpec",
    "ObstaclesSpec",
    "PlannerSpec",
    "PlanningScenario",
    "PoseSpec",
    "ToleranceSpec",
    "WorkspaceSpec",
    "load_named_scenario",
    "load_scenario",
    "named_scenarios",
]

#: Object kinds the planner can roll: those with an analytic surface.
PLANNABLE_KINDS = ("sphere", "ellipsoid", "harmonics")

#: Deprecated keys of the planning scenario and their new names.
RENAMED_KEYS = {"planner.time_limit_s": "planner.time_limit"}

#: The planner's methods (PlannerSpec.method).
PLANNER_METHODS = ("local_local", "direct", "transcription")
#: What a plan is optimised for (PlannerSpec.objective).
PLANNER_OBJECTIVES = ("shortest", "feasible")


# -- schema -----------------------------------------------------------------------------------


@dataclass
class CorridorSpec:
    """A corridor along P's x axis; its floor is the rolling plane z = 0 (not an obstacle)."""

    # The distance between the walls in metres: the walls are the planes y = +width/2 (the
    # "left wall") and y = -width/2 (the "right wall").  Omitted: no walls (.inf).
    width: float = math.inf

    # The height of the ceiling z = height above the floor in metres.  Omitted: no ceiling.
    height: float = math.inf


@dataclass
class BoxSpec:
    """An axis-aligned box obstacle (its faces parallel to P's coordinate planes)."""

    # The box centre [x, y, z] in P, metres.
    center: list[float] = field(default_factory=list)

    # The box edge lengths [sx, sy, sz] along P's x, y, z, metres (all > 0).
    size: list[float] = field(default_factory=list)


@dataclass
class WorkspaceSpec:
    """A disk on the floor that the contact point must stay in."""

    # The disk centre [x, y] on the floor, metres.
    center: list[float] = field(default_factory=lambda: [0.0, 0.0])

    # The disk radius in metres.  Omitted: unbounded (.inf).
    radius: float = math.inf


@dataclass
class ObstaclesSpec:
    """What the object must not touch (every part optional)."""

    # A corridor along x with walls at y = +-width/2 and a ceiling at z = height.
    corridor: CorridorSpec | None = None

    # Axis-aligned boxes, named "box 0", "box 1", ... in messages.
    boxes: list[BoxSpec] = field(default_factory=list)

    # A disk the contact point must stay in.
    workspace: WorkspaceSpec | None = None


@dataclass
class PoseSpec:
    """An object pose resting on the floor z = 0."""

    # Where the object touches the floor, [x, y] in P, metres.
    contact: list[float] = field(default_factory=lambda: [0.0, 0.0])

    # The object orientation R_PO as Drake RollPitchYaw [roll, pitch, yaw] in degrees
    # (R_PO = Rz(yaw) Ry(pitch) Rx(roll)).
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def rotation(self) -> RotationMatrix:
        """``R_PO`` of this pose."""
        return RotationMatrix(RollPitchYaw(np.deg2rad(np.asarray(self.rpy_deg, dtype=float))))

    def pose(self, surface) -> RigidTransform:
        """``X_PO`` of ``surface`` resting on the floor z = 0 at ``contact`` with orientation
        :meth:`rotation` (:func:`drake_dxgrip.rolling.resting_pose`)."""
        return resting_pose(surface, self.contact, self.rotation())


@dataclass
class ToleranceSpec:
    """When the goal is reached."""

    # Largest distance between the reached and the goal contact point on the floor, metres.
    position: float = 0.005

    # Largest geodesic angle on SO(3) between the reached and the goal orientation, degrees.
    angle_deg: float = 1.0

    @property
    def angle_rad(self) -> float:
        """``angle_deg`` in radians."""
        return math.radians(self.angle_deg)


@dataclass
class PlannerSpec:
    """The planner's budget; :func:`drake_dxgrip.planners.rolling_planner.plan_rolling` takes
    it as it is (its :class:`~drake_dxgrip.planners.rolling_planner.PlannerSettings` add the
    tuning knobs)."""

    # Wall-clock time limit of a planning query, seconds.
    time_limit: float = 10.0

    # Seed of the planner's random number generator (an integer >= 0).
    seed: int = 0

    # Largest number of rolling moves the planner may try (an integer >= 1).
    max_moves: int = 20000

    # How the plan is made: "local_local" (the paper's local-local planner along the
    # configuration path: complete, with an a-priori bound on its moves, but long plans) or
    # "direct" (the configuration path cut into short pieces, each piece's plane path solved
    # for directly by least squares under the rolling constraint, all pieces at once, then
    # shortened: drake_dxgrip.planners.direct).  It is far shorter (the paper's corridor:
    # 11 m against 126 m) in more time (about 20 s against 2 s), and it plans in a pad-sized
    # workspace where the local-local planner fails; it has no a-priori bound.  Or
    # "transcription", for spheres in a workspace disk only: the whole plan as one nonlinear
    # program (drake_dxgrip.planners.transcription: 60 even steps, which the gripper times in
    # about two thirds of the direct planner's polylines of hundreds of vertices).
    method: str = "local_local"

    # What the plan is optimised for once a feasible one is found: "shortest" (the least
    # rolling: the shortening stage of drake_dxgrip.planners.direct, within
    # optimisation_time_limit; for "transcription" the shortest of its starts) or "feasible"
    # (the first feasible plan, as found).  Default: "shortest" for methods "direct" and
    # "transcription"; "feasible" for "local_local", whose plans (chains of
    # thousands of quantised loops) the shortening stage does not take ("shortest" with
    # "local_local" is refused).
    objective: str | None = None

    # Wall-clock time the shortening stage may take after the feasible plan, seconds (>= 0).
    optimisation_time_limit: float = 10.0

    # The most shortening steps (each a QP step tried, kept or not; an integer >= 0), or null
    # for no limit.  A limit reached within optimisation_time_limit makes the plan the same on
    # every machine (the time limit alone depends on the machine's speed).
    optimisation_steps: int | None = None

    @property
    def effective_objective(self) -> str:
        """``objective``, or its default for the method."""
        if self.objective is not None:
            return self.objective
        return "shortest" if self.method in ("direct", "transcription") else "feasible"

    # Deprecated attribute name (the loader renames the YAML key).
    time_limit_s = renamed_attribute("PlannerSpec", "time_limit_s", "time_limit")


@dataclass
class PlanningScenario:
    """A planning problem: object, obstacles, start and goal, tolerances, planner budget."""

    # The rolling object (required), an object spec with an analytic surface (metres):
    # sphere:R, ellipsoid:A,B,C (semi-axes along O's x, y, z), harmonics:C0,C1,... (the
    # coefficients of the radius, (degree + 1)**2 of them) or harmonics:PATH.npz.
    object: str = ""

    # The obstacles (optional; default none).
    obstacles: ObstaclesSpec = field(default_factory=ObstaclesSpec)

    # The start pose (default: contact at the origin, identity orientation).
    start: PoseSpec = field(default_factory=PoseSpec)

    # The goal pose (required).
    goal: PoseSpec | None = None

    # The goal tolerances.
    tolerance: ToleranceSpec = field(default_factory=ToleranceSpec)

    # The planner budget.
    planner: PlannerSpec = field(default_factory=PlannerSpec)

    # -- derived objects ---------------------------------------------------------------------
    def make_surface(self):
        """The object's :mod:`drake_dxgrip.geometry` surface (metres, frame O), from
        :func:`drake_dxgrip.objects.object_surface`.

        Returns
        -------
        Sphere, Ellipsoid or SphericalHarmonicSurface

        Raises
        ------
        ScenarioError
            If the object has no analytic surface (``cone_sphere``, ``mesh``) or it cannot be
            built (e.g. harmonics with a non-positive radius, an unreadable file).
        """
        try:
            surface = object_surface(self.object)
        except ObjectModelError as e:
            raise ScenarioError(f"scenario field 'object' is not a valid surface: {e}") from e
        if surface is None:
            raise ScenarioError(_not_plannable(self.object))
        return surface

    def make_obstacles(self, surface=None):
        """The :class:`planners.obstacles.Obstacles` of this scenario for ``surface``
        (default :meth:`make_surface`)."""
        from drake_dxgrip.planners.obstacles import Obstacles

        surface = self.make_surface() if surface is None else surface
        return Obstacles.from_spec(surface, self.obstacles)

    def start_pose(self, surface=None) -> RigidTransform:
        """``X_PO`` of the start: the object resting on the floor z = 0 at ``start.contact``
        with orientation ``start.rpy_deg`` (``surface`` default :meth:`make_surface`)."""
        surface = self.make_surface() if surface is None else surface
        return self.start.pose(surface)

    def goal_pose(self, surface=None) -> RigidTransform:
        """``X_PO`` of the goal, like :meth:`start_pose`."""
        if self.goal is None:
            raise ScenarioError("scenario field 'goal' is required")
        surface = self.make_surface() if surface is None else surface
        return self.goal.pose(surface)


# -- loading ----------------------------------------------------------------------------------


def load_scenario(
    path: str | Path | None = None,
    text: str | Sequence[str] | None = None,
    *,
    scenario_name: str | None = None,
) -> PlanningScenario:
    """Load and check a :class:`PlanningScenario`.

    Parameters
    ----------
    path : str or Path, optional
        A YAML file.
    text : str or sequence of (str or (str, str)), optional
        YAML text merged over the file (or read alone): mappings merge key by key, lists and
        strings (the ``object``) replace what was there.  Several texts merge in order; an
        item ``(name, text)`` is called ``name`` in messages.
    scenario_name : str, optional
        Read the scenario from this top-level key of the file (files holding several
        scenarios); ignored for ``text``.

    Returns
    -------
    PlanningScenario

    Raises
    ------
    ScenarioError
        For unreadable files, invalid YAML, unknown keys, wrong types and impossible values;
        the message names the field (``'obstacles.boxes[1].size'``).

    Warns
    -----
    UserWarning
        For a key repeated in one mapping of one document: YAML readers keep the last one
        silently (merge separate texts instead: ``text=[base, override]``).
    DeprecationWarning
        For the deprecated forms (see the module docstring), saying what to write instead.
    """
    if path is None and text is None:
        raise ScenarioError("load_scenario needs a scenario file path, a scenario text, or both")
    if path is None and scenario_name is not None:
        raise ScenarioError(f"scenario name '{scenario_name}' needs a scenario file")
    scenario = load_typed(PlanningScenario, filename=path, child_name=scenario_name, texts=text,
                          renamed_keys=RENAMED_KEYS, upgrade=_upgrade_object)
    _validate(scenario)
    return scenario


def named_scenarios() -> list[str]:
    """Names of the scenarios in ``models/scenarios/planning.yaml``."""
    return named_entries(models_path("scenarios", "planning.yaml"))


def load_named_scenario(name: str, text=None) -> PlanningScenario:
    """A scenario of ``models/scenarios/planning.yaml`` by name, with ``text`` merged over it
    (as :func:`load_scenario`)."""
    names = named_scenarios()
    if name not in names:
        raise ScenarioError(f"no planning scenario named {name!r}; the named ones are {names}")
    return load_scenario(models_path("scenarios", "planning.yaml"), text=text,
                         scenario_name=name)


# -- the deprecated mapping form of the object -------------------------------------------------


@dataclass
class _HarmonicsMapping:
    # The coefficients f_lm of the radius in metres, ordered by l*l + l + m.
    coefficients: list[float] = field(default_factory=list)


@dataclass
class _ObjectMapping:
    """The object as a mapping (deprecated): exactly one of the fields is set."""

    sphere: float | None = None
    ellipsoid: list[float] | None = None
    harmonics: _HarmonicsMapping | None = None


def _upgrade_object(raw: dict, source: str) -> dict:
    """Rewrite a deprecated ``object`` mapping of one layer as the object spec string, with a
    DeprecationWarning that gives the line to write."""
    value = raw.get("object")
    if not isinstance(value, Mapping):
        return raw
    check_structure(value, _ObjectMapping, "object", source)
    kinds = [k for k in ("sphere", "ellipsoid", "harmonics") if value.get(k) is not None]
    if len(kinds) != 1:
        got = " and ".join(f"'{k}'" for k in kinds) if kinds else "none"
        raise ScenarioError(
            "scenario field 'object' must set exactly one of 'sphere' (radius, m), 'ellipsoid' "
            f"([a, b, c] semi-axes, m) or 'harmonics' ({{coefficients: [...]}}); got {got} "
            f"(in {source})")
    (kind,) = kinds
    if kind == "sphere":
        r = float(value["sphere"])
        _positive("object.sphere", r, "a positive radius in metres")
        spec = f"sphere:{r!r}"
    elif kind == "ellipsoid":
        axes = [float(a) for a in value["ellipsoid"]]
        if len(axes) != 3 or not all(_finite(a) and a > 0 for a in axes):
            raise ScenarioError(
                "scenario field 'object.ellipsoid' must be a list of 3 positive semi-axes "
                f"[a, b, c] in metres, got {axes!r}")
        spec = "ellipsoid:" + ",".join(repr(a) for a in axes)
    else:
        coefficients = [float(c) for c in (value["harmonics"] or {}).get("coefficients", [])]
        n = len(coefficients)
        degree = math.isqrt(n) - 1 if n else -1
        if n == 0 or (degree + 1) ** 2 != n or not all(_finite(c) for c in coefficients):
            raise ScenarioError(
                "scenario field 'object.harmonics.coefficients' must be (degree + 1)**2 finite "
                f"numbers (1, 4, 9, 16, ...) in metres, got {n}: {coefficients!r}")
        spec = "harmonics:" + ",".join(repr(c) for c in coefficients)
    warn_deprecated(f"scenario field 'object' as a mapping is deprecated: write the object "
                    f"spec, 'object: {spec}' (in {source})")
    return {**raw, "object": spec}


# -- value checks -----------------------------------------------------------------------------


def _not_plannable(text: str) -> str:
    return (f"scenario field 'object' is {text!r}, which has no analytic surface to plan on; "
            "the planner takes sphere:R, ellipsoid:A,B,C, harmonics:C0,C1,... or "
            "harmonics:PATH.npz (cone_sphere and mesh objects can be simulated, not planned)")


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def _positive(name: str, value, what: str = "a positive number of metres",
              allow_inf: bool = False) -> None:
    ok = isinstance(value, (int, float)) and value > 0 and not math.isnan(value)
    if ok and not allow_inf:
        ok = math.isfinite(value)
    if not ok:
        raise ScenarioError(f"scenario field '{name}' must be {what}, got {value!r}")


def _vector(name: str, value, n: int, what: str) -> None:
    if value is None or len(value) != n or not all(_finite(x) for x in value):
        raise ScenarioError(
            f"scenario field '{name}' must be a list of {n} finite numbers ({what}), got {value!r}"
        )


def _validate(s: PlanningScenario) -> None:
    """Check the values of a loaded scenario; raise ScenarioError naming the field."""
    if not s.object:
        raise ScenarioError(
            "scenario field 'object' is required: sphere:R, ellipsoid:A,B,C, "
            "harmonics:C0,C1,... or harmonics:PATH.npz (metres)")
    try:
        spec = parse_object_spec(s.object)
    except ObjectModelError as e:
        raise ScenarioError(f"scenario field 'object': {e}") from e
    if spec.kind not in PLANNABLE_KINDS:
        raise ScenarioError(_not_plannable(s.object))

    obs = s.obstacles
    if obs.corridor is not None:
        _positive("obstacles.corridor.width", obs.corridor.width,
                  "a positive number of metres (or .inf for no walls)", allow_inf=True)
        _positive("obstacles.corridor.height", obs.corridor.height,
                  "a positive number of metres (or .inf for no ceiling)", allow_inf=True)
    for i, box in enumerate(obs.boxes):
        _vector(f"obstacles.boxes[{i}].center", box.center, 3, "[x, y, z] in metres")
        if len(box.size) != 3 or not all(_finite(x) and x > 0 for x in box.size):
            raise ScenarioError(
                f"scenario field 'obstacles.boxes[{i}].size' must be a list of 3 positive edge "
                f"lengths [sx, sy, sz] in metres, got {box.size!r}"
            )
    if obs.workspace is not None:
        _vector("obstacles.workspace.center", obs.workspace.center, 2, "[x, y] in metres")
        _positive("obstacles.workspace.radius", obs.workspace.radius,
                  "a positive number of metres (or .inf)", allow_inf=True)

    if s.goal is None:
        raise ScenarioError(
            "scenario field 'goal' is required: {contact: [x, y], rpy_deg: [roll, pitch, yaw]}"
        )
    for name, pose in (("start", s.start), ("goal", s.goal)):
        _vector(f"{name}.contact", pose.contact, 2, "[x, y] on the floor in metres")
        _vector(f"{name}.rpy_deg", pose.rpy_deg, 3, "[roll, pitch, yaw] in degrees")

    _positive("tolerance.position", s.tolerance.position)
    _positive("tolerance.angle_deg", s.tolerance.angle_deg, "a positive angle in degrees")
    if s.tolerance.angle_deg > 180.0:
        raise ScenarioError(
            "scenario field 'tolerance.angle_deg' must be at most 180 degrees (the largest "
            f"angle between two orientations), got {s.tolerance.angle_deg!r}"
        )
    validate_planner_spec(s.planner)


def validate_planner_spec(p: PlannerSpec, where: str = "planner") -> None:
    """Check a :class:`PlannerSpec` (the scenario field ``where``); a :class:`ScenarioError`
    names the first field that is wrong."""
    _positive(f"{where}.time_limit", p.time_limit, "a positive number of seconds")
    if p.seed < 0:
        raise ScenarioError(
            f"scenario field '{where}.seed' must be an integer >= 0, got {p.seed!r}"
        )
    if p.method not in PLANNER_METHODS:
        raise ScenarioError(
            f"scenario field '{where}.method' must be one of {list(PLANNER_METHODS)}, got "
            f"{p.method!r}")
    if p.objective not in (None,) + PLANNER_OBJECTIVES:
        raise ScenarioError(
            f"scenario field '{where}.objective' must be one of {list(PLANNER_OBJECTIVES)}, "
            f"got {p.objective!r}")
    if p.objective == "shortest" and p.method not in ("direct", "transcription"):
        raise ScenarioError(
            f"scenario field '{where}.objective' is 'shortest' but '{where}.method' is "
            f"{p.method!r}: only methods 'direct' and 'transcription' shorten "
            "their plans (use one of them, or objective: feasible)")
    if not (_finite(p.optimisation_time_limit)
            and p.optimisation_time_limit >= 0.0):
        raise ScenarioError(
            f"scenario field '{where}.optimisation_time_limit' must be a number of seconds "
            f">= 0, got {p.optimisation_time_limit!r}")
    if p.optimisation_steps is not None and p.optimisation_steps < 0:
        raise ScenarioError(
            f"scenario field '{where}.optimisation_steps' must be an integer >= 0 or null, got "
            f"{p.optimisation_steps!r}")
    if p.max_moves < 1:
        raise ScenarioError(
            f"scenario field '{where}.max_moves' must be an integer >= 1, got "
            f"{p.max_moves!r}"
        )
