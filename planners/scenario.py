"""The planning scenario: typed dataclasses loaded from YAML.

A scenario says which object rolls (its surface), what it must avoid (a corridor, boxes, a
workspace disk for the contact point), where it starts and where it must arrive (a contact
point on the floor and an orientation), how close is close enough, and the planner's budget.
It is loaded with Drake's :func:`pydrake.common.yaml.yaml_load_typed` -- a file first, then an
inline text merged over it, like Drake's ``hardware_sim --scenario_text`` -- and checked field
by field; every problem is a :class:`~drake_dxgrip.errors.ScenarioError` naming the field::

    object: {ellipsoid: [0.15, 0.15, 0.10]}
    obstacles:
      corridor: {width: 0.55, height: 0.25}
      boxes: [{center: [0.5, 0.2, 0.05], size: [0.1, 0.1, 0.1]}]
      workspace: {center: [0, 0], radius: 1.5}
    start: {contact: [0.0, 0.0], rpy_deg: [0, 0, 0]}
    goal: {contact: [1.0, 0.0], rpy_deg: [0, 20, 90]}
    tolerance: {position: 0.005, angle_deg: 1.0}
    planner: {time_limit_s: 10.0, seed: 0, max_moves: 20000}

Frames: P is the plane (world) frame, its xy-plane the floor on which the object rolls, z up;
O is the object frame of the surface.  The comment on each dataclass field below is that
field's YAML documentation.

Merging (:func:`load_scenario`): mappings merge key by key and lists are replaced, as in
Drake's YAML loader, except that an ``object`` given by a later layer replaces the object of
the earlier one (so ``--text "object: {sphere: 0.05}"`` turns an ellipsoid scenario into a
sphere scenario instead of setting two object kinds).
"""

# No ``from __future__ import annotations`` here: yaml_load_typed reads the field types from
# the dataclass fields at run time and does not resolve string annotations.

import dataclasses
import math
import types
import typing
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_data, yaml_load_typed
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_dxgrip.errors import GeometryError, ScenarioError

__all__ = [
    "BoxSpec",
    "CorridorSpec",
    "HarmonicsSpec",
    "ObjectSpec",
    "ObstaclesSpec",
    "PlannerSpec",
    "PlanningScenario",
    "PoseSpec",
    "ToleranceSpec",
    "WorkspaceSpec",
    "load_scenario",
    "resting_pose",
]


# -- schema -----------------------------------------------------------------------------------


@dataclass
class HarmonicsSpec:
    """A spherical-harmonic surface ``rho(d) = sum_lm f_lm Y_lm(d)`` (metres)."""

    # The coefficients f_lm of the radius in metres, ordered by l*l + l + m (see
    # drake_dxgrip.geometry.harmonics): (degree + 1)**2 of them, e.g. 1, 4, 9, 16, ...
    # A sphere of radius r is [r * sqrt(4 pi)].
    coefficients: list[float] = field(default_factory=list)


@dataclass
class ObjectSpec:
    """The rolling object; exactly one of the fields is set."""

    # A sphere: its radius in metres.
    sphere: float | None = None

    # A triaxial ellipsoid: its semi-axes [a, b, c] in metres along O's x, y, z.
    ellipsoid: list[float] | None = None

    # A star-shaped surface given by spherical harmonics of its radius.
    harmonics: HarmonicsSpec | None = None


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
    """The planner's budget."""

    # Wall-clock time limit of a planning query, seconds.
    time_limit_s: float = 10.0

    # Seed of the planner's random number generator (an integer >= 0).
    seed: int = 0

    # Largest number of rolling moves the planner may try (an integer >= 1).
    max_moves: int = 20000


@dataclass
class PlanningScenario:
    """A planning problem: object, obstacles, start and goal, tolerances, planner budget."""

    # The rolling object (required): {sphere: r}, {ellipsoid: [a, b, c]} or
    # {harmonics: {coefficients: [...]}}.
    object: ObjectSpec = field(default_factory=ObjectSpec)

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
        """The object's :mod:`drake_dxgrip.geometry` surface (metres, frame O).

        Returns
        -------
        Sphere, Ellipsoid or SphericalHarmonicSurface

        Raises
        ------
        ScenarioError
            If the surface cannot be built (e.g. harmonics with a non-positive radius).
        """
        from drake_dxgrip.geometry import Ellipsoid, Sphere, SphericalHarmonicSurface

        spec = self.object
        try:
            if spec.sphere is not None:
                return Sphere(spec.sphere)
            if spec.ellipsoid is not None:
                return Ellipsoid(*spec.ellipsoid)
            if spec.harmonics is not None:
                return SphericalHarmonicSurface(spec.harmonics.coefficients)
        except GeometryError as e:
            kind = _object_kinds(spec)[0]
            raise ScenarioError(
                f"scenario field 'object.{kind}' is not a valid surface: {e}"
            ) from e
        raise ScenarioError(_object_kind_message(spec))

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
        return resting_pose(surface, self.start.contact, self.start.rpy_deg)

    def goal_pose(self, surface=None) -> RigidTransform:
        """``X_PO`` of the goal, like :meth:`start_pose`."""
        if self.goal is None:
            raise ScenarioError("scenario field 'goal' is required")
        surface = self.make_surface() if surface is None else surface
        return resting_pose(surface, self.goal.contact, self.goal.rpy_deg)


def resting_pose(surface, contact_xy, rpy_deg) -> RigidTransform:
    """The pose ``X_PO`` of ``surface`` resting on the floor z = 0 of P.

    Parameters
    ----------
    surface : drake_dxgrip.geometry.Surface
    contact_xy : (2,) float
        The contact point on the floor, metres in P.
    rpy_deg : (3,) float
        ``R_PO`` as Drake RollPitchYaw, degrees.

    Returns
    -------
    RigidTransform
        ``X_PO`` with ``R_PO = RotationMatrix(RollPitchYaw(rpy))`` and ``p_PO`` such that the
        lowest surface point, ``surface.support_point(R_PO^T [0, 0, -1])``, sits at
        ``[cx, cy, 0]``.
    """
    R_PO = RotationMatrix(RollPitchYaw(np.deg2rad(np.asarray(rpy_deg, dtype=float))))
    R = R_PO.matrix()
    p_OC = surface.support_point(R.T @ np.array([0.0, 0.0, -1.0]))  # lowest point, in O
    cx, cy = (float(c) for c in contact_xy)
    p_PO = np.array([cx, cy, 0.0]) - R @ p_OC
    return RigidTransform(R_PO, p_PO)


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
    text : str or sequence of str, optional
        YAML text merged over the file (or read alone): mappings merge key by key, lists and
        a given ``object`` replace what was there.  Several texts merge in order.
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
    """
    if path is None and text is None:
        raise ScenarioError("load_scenario needs a scenario file path, a scenario text, or both")
    scenario = PlanningScenario()
    if path is not None:
        path = Path(path)
        try:
            file_text = path.read_text(encoding="utf-8")
        except OSError as e:
            raise ScenarioError(f"cannot read scenario file '{path}': {e}") from e
        raw = _parse(file_text, f"scenario file '{path}'")
        if scenario_name is not None:
            if not isinstance(raw, Mapping) or scenario_name not in raw:
                names = sorted(raw) if isinstance(raw, Mapping) else []
                raise ScenarioError(
                    f"scenario file '{path}' has no scenario named '{scenario_name}' "
                    f"(top-level keys: {', '.join(map(str, names)) or 'none'})"
                )
        if file_text.strip():
            scenario = _merge_layer(
                scenario, raw, f"scenario file '{path}'",
                dict(data=file_text, child_name=scenario_name),
            )
    texts = [text] if isinstance(text, str) else list(text or ())
    for k, layer in enumerate(texts):
        if not layer.strip():
            continue
        source = "scenario text" if len(texts) == 1 else f"scenario text {k}"
        raw = _parse(layer, source)
        scenario = _merge_layer(scenario, raw, source, dict(data=layer))
    _validate(scenario)
    return scenario


def _parse(text: str, source: str):
    """The raw YAML data of ``text`` (Drake's reader), warning of duplicate keys (which YAML
    readers resolve silently to the last one)."""
    try:
        _check_duplicate_keys(yaml.compose(text, Loader=yaml.SafeLoader), source)
        return yaml_load_data(text)
    except yaml.YAMLError as e:
        raise ScenarioError(f"{source} is not valid YAML: {e}") from e


def _check_duplicate_keys(node, source: str) -> None:
    if isinstance(node, yaml.MappingNode):
        seen = {}
        for key, value in node.value:
            if isinstance(key, yaml.ScalarNode):
                if key.value in seen:
                    warnings.warn(
                        f"duplicate key '{key.value}' on lines {seen[key.value] + 1} and "
                        f"{key.start_mark.line + 1} of the {source}: the last one is used",
                        stacklevel=4,
                    )
                seen[key.value] = key.start_mark.line
            _check_duplicate_keys(value, source)
    elif isinstance(node, yaml.SequenceNode):
        for item in node.value:
            _check_duplicate_keys(item, source)


def _merge_layer(scenario, raw, source, load_args) -> PlanningScenario:
    """Merge one YAML document (``raw``, already parsed) over ``scenario``."""
    if load_args.get("child_name") is not None:
        raw = raw[load_args["child_name"]]
    if raw is None:  # an empty document
        return scenario
    if not isinstance(raw, Mapping):
        raise ScenarioError(
            f"{source}: a scenario must be a YAML mapping (key: value lines), got "
            f"{_yaml_kind(raw)} {raw!r}"
        )
    # Drake's loader reports unknown keys and wrong types without the path to the field (and
    # some only as a bare ValueError from float()); check the structure first, with paths.
    _check_structure(raw, PlanningScenario, "", source)
    if isinstance(raw.get("object"), Mapping):
        scenario = dataclasses.replace(scenario, object=ObjectSpec())
    try:
        return yaml_load_typed(schema=PlanningScenario, defaults=scenario, **load_args)
    except Exception as e:  # anything the structural check did not foresee
        raise ScenarioError(f"{source}: {type(e).__name__}: {e}") from e


def _yaml_kind(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    return type(value).__name__


def _optional_inner(schema):
    """``T`` if ``schema`` is ``T | None``, else None."""
    if typing.get_origin(schema) in (typing.Union, types.UnionType):
        args = typing.get_args(schema)
        if len(args) == 2 and args[1] is type(None):
            return args[0]
    return None


def _field_name(path: str, key) -> str:
    return f"{path}.{key}" if path else str(key)


def _check_structure(raw, schema, path: str, source: str) -> None:
    """Raise ScenarioError naming the field for the first mismatch between the raw YAML data
    and the dataclass schema, accepting exactly what Drake's yaml_load_typed converts: ints
    for floats, integral floats for ints, and numeric strings (PyYAML reads ``1e-3`` as a
    string) for both; never booleans for numbers."""
    where = f"'{path}'" if path else "the scenario"
    inner = _optional_inner(schema)
    if inner is not None:
        if raw is None:
            return
        schema = inner
    if dataclasses.is_dataclass(schema):
        names = [f.name for f in dataclasses.fields(schema)]
        if not isinstance(raw, Mapping):
            raise ScenarioError(
                f"scenario field {where} must be a mapping with keys among "
                f"{', '.join(names)}; got {_yaml_kind(raw)} {raw!r} (in {source})"
            )
        field_types = {f.name: f.type for f in dataclasses.fields(schema)}
        for key, value in raw.items():
            if key == "_tag":  # Drake's loader turns a YAML tag (!Name) into this key
                raise ScenarioError(
                    f"YAML tag '{value}' is not allowed on {where} (in {source})"
                )
            if key not in field_types:
                raise ScenarioError(
                    f"unknown key '{key}' in {where} (known keys: {', '.join(names)}) "
                    f"(in {source})"
                )
            _check_structure(value, field_types[key], _field_name(path, key), source)
        return
    if typing.get_origin(schema) is list:
        (item,) = typing.get_args(schema)
        if not isinstance(raw, list):
            raise ScenarioError(
                f"scenario field {where} must be a list, got {_yaml_kind(raw)} {raw!r} "
                f"(in {source})"
            )
        for i, value in enumerate(raw):
            _check_structure(value, item, f"{path}[{i}]", source)
        return
    if schema in (float, int):
        ok = False
        if isinstance(raw, bool):
            ok = False
        elif schema is float and isinstance(raw, (int, float)):
            ok = True
        elif schema is int and isinstance(raw, int):
            ok = True
        elif schema is int and isinstance(raw, float):
            ok = raw.is_integer()
        elif isinstance(raw, str):
            try:
                schema(raw)
                ok = True
            except ValueError:
                ok = False
        if not ok:
            what = "a number" if schema is float else "an integer"
            raise ScenarioError(
                f"scenario field {where} must be {what}, got {_yaml_kind(raw)} {raw!r} "
                f"(in {source})"
            )
        return
    if schema is str:
        if not isinstance(raw, str):
            raise ScenarioError(
                f"scenario field {where} must be a string, got {_yaml_kind(raw)} {raw!r} "
                f"(in {source})"
            )
        return
    raise AssertionError(f"schema type {schema!r} of '{path}' is not handled")  # pragma: no cover


# -- value checks -----------------------------------------------------------------------------


def _object_kinds(spec: ObjectSpec) -> list[str]:
    names = ("sphere", "ellipsoid", "harmonics")
    return [name for name in names if getattr(spec, name) is not None]


def _object_kind_message(spec: ObjectSpec) -> str:
    kinds = _object_kinds(spec)
    got = " and ".join(f"'{k}'" for k in kinds) if kinds else "none"
    return (
        "scenario field 'object' must set exactly one of 'sphere' (radius, m), 'ellipsoid' "
        f"([a, b, c] semi-axes, m) or 'harmonics' ({{coefficients: [...]}}); got {got}"
    )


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
    obj = s.object
    if len(_object_kinds(obj)) != 1:
        raise ScenarioError(_object_kind_message(obj))
    if obj.sphere is not None:
        _positive("object.sphere", obj.sphere, "a positive radius in metres")
    if obj.ellipsoid is not None:
        if len(obj.ellipsoid) != 3 or not all(_finite(a) and a > 0 for a in obj.ellipsoid):
            raise ScenarioError(
                "scenario field 'object.ellipsoid' must be a list of 3 positive semi-axes "
                f"[a, b, c] in metres, got {obj.ellipsoid!r}"
            )
    if obj.harmonics is not None:
        coefficients = obj.harmonics.coefficients
        n = len(coefficients)
        degree = math.isqrt(n) - 1 if n else -1
        if n == 0 or (degree + 1) ** 2 != n or not all(_finite(c) for c in coefficients):
            raise ScenarioError(
                "scenario field 'object.harmonics.coefficients' must be (degree + 1)**2 finite "
                f"numbers (1, 4, 9, 16, ...) in metres, got {n}: {coefficients!r}"
            )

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
    _positive("planner.time_limit_s", s.planner.time_limit_s, "a positive number of seconds")
    if s.planner.seed < 0:
        raise ScenarioError(
            f"scenario field 'planner.seed' must be an integer >= 0, got {s.planner.seed!r}"
        )
    if s.planner.max_moves < 1:
        raise ScenarioError(
            "scenario field 'planner.max_moves' must be an integer >= 1, got "
            f"{s.planner.max_moves!r}"
        )
