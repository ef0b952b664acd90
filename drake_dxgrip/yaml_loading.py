"""Typed YAML for every scenario kind: one loader, errors that name the field, deprecations.

The YAML rules
--------------
**Units and pose keys.** Numbers are in SI units (metres, seconds, kilograms, newtons,
radians) and their keys carry no unit suffix (``duration``, ``time_limit``, ``object_mass``);
a number in another unit says so with a suffix (``angle_deg``, ``rpy_deg``).  A key that is a
pose or a rotation is named in monogram notation, as in the code: ``R_FO_rpy_deg`` is the
rotation of the object frame O in the flange frame F as Drake RollPitchYaw ``[roll, pitch,
yaw]`` in degrees (``R = Rz(yaw) Ry(pitch) Rx(roll)``); inside a mapping that is itself a pose
(a planning scenario's ``start:`` and ``goal:``, both ``X_PO``) the keys are ``contact`` and
``rpy_deg``.

**Objects.** An object is one string, the same in every scenario kind and on the command line
(``--object``): ``sphere:R``, ``ellipsoid:A,B,C``, ``cone_sphere[:R,H,ALPHA_DEG]``,
``harmonics:C0,C1,...`` (the coefficients inline: every item a number),
``harmonics:PATH.npz`` or ``mesh:PATH`` (:func:`drake_dxgrip.objects.parse_object_spec`).

**Scenario names and merging.** A file holds one scenario, or several under top-level names:
``dxgrip CMD [SCENARIO_FILE] [--scenario NAME]`` loads the entry NAME of SCENARIO_FILE, or of
the command's own file of named scenarios when no file is given.  The file (or its entry) is
read first and YAML texts are merged over it in order: mappings merge key by key, lists and
strings (so an ``object``) are replaced.

**Deprecations.** Keys renamed by these rules, and the planner's old mapping form of the
object, still load, with a :class:`DeprecationWarning` that says what to write instead.

The loader
----------
:func:`load_typed` reads a dataclass schema (which may nest Drake's bound config structs such
as :class:`~pydrake.multibody.plant.MultibodyPlantConfig`) from a file and/or texts with
Drake's :func:`~pydrake.common.yaml.yaml_load_typed`.  Before Drake sees a layer,
:func:`check_structure` compares it with the schema and raises a
:class:`~drake_dxgrip.errors.ScenarioError` naming the field and the layer
(``scenario field 'obstacles.boxes[1].size' must be a list, got a number 3 (in scenario
text)``), where Drake's own messages name no field (``'int' object is not iterable``, ``could
not convert string to float: 'fast'``, ``The fields ['sise'] were unknown to the schema``).
Duplicate keys in one mapping, which YAML readers resolve silently to the
last one, give a :class:`UserWarning` with both line numbers.
"""

# No ``from __future__ import annotations``: the schemas' field types are read at run time.

import copy
import dataclasses
import sys
import types
import typing
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump, yaml_load_data, yaml_load_typed

from drake_dxgrip.errors import ScenarioError

__all__ = [
    "check_structure",
    "load_typed",
    "named_entries",
    "renamed_attribute",
    "warn_deprecated",
    "yaml_kind",
]

def load_typed(schema, *, filename=None, child_name=None, texts=None, defaults=None,
               renamed_keys: Mapping[str, str] | None = None,
               upgrade: Callable[[dict, str], dict] | None = None):
    """Load an instance of ``schema`` from a YAML file and/or texts merged over it.

    Parameters
    ----------
    schema : type
        A dataclass whose fields are float, int, bool, str, ``list[T]``, ``T | None``,
        dataclasses or Drake's bound config structs (anything else is checked by Drake's
        loader, still naming the field).
    filename : str or Path, optional
        A YAML file, read first.
    child_name : str, optional
        Read the entry of this top-level key of the file (a file of named scenarios).
    texts : str or sequence of (str or (str, str)), optional
        YAML texts merged over the file (or over ``defaults``) in order; empty ones are
        skipped.  An item ``(name, text)`` is called ``name`` in messages, a plain one
        ``scenario text`` (``scenario text K`` when there are several).
    defaults : schema, optional
        What the layers merge over (default ``schema()``); not modified.
    renamed_keys : mapping of str to str, optional
        Deprecated keys and their new names, as dotted paths with the same parent
        (``{"planner.time_limit_s": "planner.time_limit"}``): an old key still loads, with a
        :class:`DeprecationWarning` naming the new one; giving both is an error.
    upgrade : callable(raw, source) -> raw, optional
        Rewrites each layer's raw data (dicts and lists as Drake's reader returns them) before
        it is checked, e.g. a deprecated form of a value; ``source`` names the layer.

    Returns
    -------
    schema
        A new instance.

    Raises
    ------
    ScenarioError
        An unreadable file, invalid YAML, a missing ``child_name``, a layer that is not a
        mapping, unknown keys, wrong types; the message names the field and the layer.

    Warns
    -----
    UserWarning
        A key repeated in one mapping (the last one is used).
    DeprecationWarning
        A key given under its deprecated name (``renamed_keys``).
    """
    result = schema() if defaults is None else defaults
    if filename is not None:
        raw, source = _read(filename)
        if child_name is not None:
            if not isinstance(raw, Mapping) or child_name not in raw:
                names = list(raw) if isinstance(raw, Mapping) else []
                raise ScenarioError(
                    f"{source} has no scenario named '{child_name}' (top-level keys: "
                    f"{', '.join(sorted(map(str, names))) or 'none'})")
            raw = raw[child_name]
            source = f"scenario '{child_name}' of {source}"
        result = _merge_layer(result, raw, schema, source, renamed_keys, upgrade)
    for source, text in _text_layers(texts):
        if text.strip():
            raw = _parse(text, source)
            result = _merge_layer(result, raw, schema, source, renamed_keys, upgrade)
    if result is defaults:
        result = copy.deepcopy(defaults)
    return result


def named_entries(filename) -> list[str]:
    """The top-level keys of a YAML file of named scenarios, in file order (keys that start
    with ``_``, Drake's private keys for anchors and templates, are left out).

    Raises
    ------
    ScenarioError
        An unreadable file, invalid YAML, or a document that is not a mapping.
    """
    raw, source = _read(filename)
    if raw is None:
        return []
    if not isinstance(raw, Mapping):
        raise ScenarioError(f"{source} must map scenario names to scenarios, got "
                            f"{yaml_kind(raw)}")
    return [str(key) for key in raw if not str(key).startswith("_")]


def warn_deprecated(message: str) -> None:
    """Issue a :class:`DeprecationWarning` attributed to the first caller outside
    ``drake_dxgrip`` (the user's script, notebook or test), so that Python shows it."""
    warnings.warn(message, DeprecationWarning, stacklevel=_outside_stacklevel())


def renamed_attribute(owner: str, old: str, new: str) -> property:
    """A property ``old`` that reads and writes the attribute ``new`` with a
    :class:`DeprecationWarning` (``owner`` names the class in the message); put it in a
    dataclass body without an annotation, so that it is not a field."""

    def get(self):
        warn_deprecated(f"{owner}.{old} is deprecated: use {new}")
        return getattr(self, new)

    def set(self, value):
        warn_deprecated(f"{owner}.{old} is deprecated: use {new}")
        setattr(self, new, value)

    return property(get, set, doc=f"Deprecated name of :attr:`{new}`.")


def yaml_kind(value) -> str:
    """``value``'s YAML kind in words (``a number``, ``a mapping``, ...) for messages."""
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


def check_structure(raw, schema, path: str = "", source: str = "scenario text") -> None:
    """Raise a :class:`ScenarioError` naming the field for the first mismatch between the raw
    YAML data and ``schema``.

    Accepts exactly what Drake's :func:`~pydrake.common.yaml.yaml_load_typed` converts: ints
    for floats, integral floats for ints, numeric strings (PyYAML reads ``1e-3`` as a string)
    for both, ``true``/``false`` strings for booleans; never booleans for numbers.  Dataclasses
    and Drake's bound structs (``__fields__``) must be mappings with known keys; types it does
    not know (Drake's variants such as ``schema.Rotation``, ``Path``, ``dict[str, T]``) are
    loaded alone by Drake and its message is given with the field's name.

    Parameters
    ----------
    raw
        Data as Drake's reader returns it (YAML tags as a ``_tag`` key).
    schema : type
    path : str
        The field's dotted name (``''`` for the whole scenario).
    source : str
        The layer, for messages (``scenario file 'a.yaml'``).
    """
    where = f"'{path}'" if path else "the scenario"
    inner = _optional_inner(schema)
    if inner is not None:
        if raw is None:
            return
        schema = inner
    field_types = _field_types(schema)
    if field_types is not None:
        names = list(field_types)
        if not isinstance(raw, Mapping):
            raise ScenarioError(
                f"scenario field {where} must be a mapping with keys among "
                f"{', '.join(names)}; got {yaml_kind(raw)} {raw!r} (in {source})")
        for key, value in raw.items():
            if key == "_tag":  # Drake's reader turns a YAML tag (!Name) into this key
                raise ScenarioError(f"YAML tag '{value}' is not allowed on {where} (in {source})")
            if key not in field_types:
                raise ScenarioError(
                    f"unknown key '{key}' in {where} (known keys: {', '.join(names)}) "
                    f"(in {source})")
            check_structure(value, field_types[key], _field_name(path, key), source)
        return
    if typing.get_origin(schema) is list or schema is np.ndarray:
        item = typing.get_args(schema)[0] if schema is not np.ndarray else float
        if not isinstance(raw, list):
            raise ScenarioError(f"scenario field {where} must be a list, got {yaml_kind(raw)} "
                                f"{raw!r} (in {source})")
        for i, value in enumerate(raw):
            check_structure(value, item, f"{path}[{i}]", source)
        return
    if schema in (float, int):
        if not _converts_to_number(raw, schema):
            what = "a number" if schema is float else "an integer"
            raise ScenarioError(f"scenario field {where} must be {what}, got {yaml_kind(raw)} "
                                f"{raw!r} (in {source})")
        return
    if schema is bool:
        if not (isinstance(raw, bool) or raw in ("true", "false")):
            raise ScenarioError(f"scenario field {where} must be true or false, got "
                                f"{yaml_kind(raw)} {raw!r} (in {source})")
        return
    if schema is str:
        if not isinstance(raw, str):
            raise ScenarioError(f"scenario field {where} must be a string, got {yaml_kind(raw)} "
                                f"{raw!r} (in {source})")
        return
    _check_with_drake(raw, schema, where, source)


# -- internals --------------------------------------------------------------------------------


def _text_layers(texts) -> list[tuple[str, str]]:
    if texts is None:
        return []
    items = [texts] if isinstance(texts, str) else list(texts)
    layers = []
    for k, item in enumerate(items):
        if isinstance(item, tuple):
            layers.append((str(item[0]), item[1] or ""))
        else:
            name = "scenario text" if len(items) == 1 else f"scenario text {k}"
            layers.append((name, item or ""))
    return layers


def _read(filename):
    """The raw YAML data of a file and the file's name for messages."""
    path = Path(filename)
    source = f"scenario file '{path}'"
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as e:
        where = "" if path.is_absolute() else f" (relative to {Path.cwd()})"
        raise ScenarioError(f"{source} does not exist{where}") from e
    except IsADirectoryError as e:
        raise ScenarioError(f"{source} is a directory, not a YAML file") from e
    except OSError as e:
        raise ScenarioError(f"cannot read {source}: {e.strerror or e}") from e
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{source} is not UTF-8 text (byte {e.start}): is it a YAML "
                            f"file?") from e
    return _parse(text, source), source


def _parse(text: str, source: str):
    """The raw YAML data of ``text`` (Drake's reader), warning of duplicate keys."""
    try:
        _check_duplicate_keys(yaml.compose(text, Loader=yaml.SafeLoader), source)
        return yaml_load_data(text)
    except yaml.YAMLError as e:
        raise ScenarioError(f"{source} is not valid YAML: {_yaml_problem(e)}") from e


def _yaml_problem(e: yaml.YAMLError) -> str:
    """A YAML reader's error on one line: the problem, where (line and column, from 1), and
    what the reader was doing and where that began (PyYAML's own message spans five lines)."""
    if not isinstance(e, yaml.MarkedYAMLError):
        return " ".join(str(e).split())

    def at(mark):
        return f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""

    problem = f"{e.problem or 'error'}{at(e.problem_mark)}"
    if e.context and problem.startswith("but "):  # "expected a single document ... but found"
        return f"{e.context}{at(e.context_mark)}, {problem}"
    if e.context:
        same = (e.context_mark is None or e.problem_mark is None
                or (e.context_mark.line, e.context_mark.column)
                == (e.problem_mark.line, e.problem_mark.column))
        problem += f" ({e.context}{'' if same else ' that starts' + at(e.context_mark)})"
    return problem


def _check_duplicate_keys(node, source: str) -> None:
    if isinstance(node, yaml.MappingNode):
        seen = {}
        for key, value in node.value:
            if isinstance(key, yaml.ScalarNode):
                if key.value in seen:
                    warnings.warn(
                        f"duplicate key '{key.value}' on lines {seen[key.value] + 1} and "
                        f"{key.start_mark.line + 1} of the {source}: the last one is used",
                        UserWarning, stacklevel=_outside_stacklevel())
                seen[key.value] = key.start_mark.line
            _check_duplicate_keys(value, source)
    elif isinstance(node, yaml.SequenceNode):
        for item in node.value:
            _check_duplicate_keys(item, source)


def _merge_layer(result, raw, schema, source, renamed_keys, upgrade):
    """Merge one layer's raw data over ``result`` (a new object; ``result`` is kept)."""
    if raw is None:  # an empty document or entry
        return result
    if not isinstance(raw, Mapping):
        raise ScenarioError(
            f"{source}: a scenario must be a YAML mapping (key: value lines), got "
            f"{yaml_kind(raw)} {raw!r}")
    raw = _rename_keys(dict(raw), renamed_keys or {}, source)
    if upgrade is not None:
        raw = upgrade(raw, source)
    check_structure(raw, schema, "", source)
    try:
        return yaml_load_typed(schema=schema, data=yaml_dump(raw), defaults=result)
    except Exception as e:  # anything the structural check did not foresee
        raise ScenarioError(f"{source}: {type(e).__name__}: {e}") from e


def _rename_keys(raw: dict, renamed_keys: Mapping[str, str], source: str) -> dict:
    for old, new in renamed_keys.items():
        *parents, old_key = old.split(".")
        new_key = new.split(".")[-1]
        node = raw
        for key in parents:
            child = node.get(key) if isinstance(node, Mapping) else None
            if not isinstance(child, Mapping):
                node = None
                break
            node[key] = child = dict(child)  # a copy: the caller's data stays as it was
            node = child
        if node is None or old_key not in node:
            continue
        if new_key in node:
            raise ScenarioError(
                f"scenario field '{new}' is given twice, as '{new}' and under its deprecated "
                f"name '{old}'; keep '{new}' (in {source})")
        items = [(new_key if k == old_key else k, v) for k, v in node.items()]
        node.clear()
        node.update(items)
        warn_deprecated(f"scenario key '{old}' is deprecated: write '{new}' (same value and "
                        f"units) (in {source})")
    return raw


def _outside_stacklevel() -> int:
    """The ``stacklevel`` that, passed to :func:`warnings.warn` by the caller of this function,
    points at the first frame outside the ``drake_dxgrip`` package."""
    frame, level = sys._getframe(2), 2
    while frame is not None and (frame.f_globals.get("__name__") or "").startswith(
            "drake_dxgrip"):
        frame, level = frame.f_back, level + 1
    return level


def _optional_inner(schema):
    """``T`` if ``schema`` is ``T | None``, else None."""
    if typing.get_origin(schema) in (typing.Union, types.UnionType):
        args = typing.get_args(schema)
        if len(args) == 2 and args[1] is type(None):
            return args[0]
    return None


def _field_types(schema) -> dict | None:
    """Field names and types of a dataclass or a Drake bound struct, else None."""
    if not isinstance(schema, type):
        return None
    if dataclasses.is_dataclass(schema):
        try:
            hints = typing.get_type_hints(schema)
        except (NameError, TypeError):
            hints = {}
        return {f.name: hints.get(f.name, f.type) for f in dataclasses.fields(schema)}
    fields = getattr(schema, "__fields__", None)
    if fields is not None:
        return {f.name: f.type for f in fields}
    return None


def _field_name(path: str, key) -> str:
    return f"{path}.{key}" if path else str(key)


def _converts_to_number(raw, schema) -> bool:
    if isinstance(raw, bool):
        return False
    if isinstance(raw, int):
        return True
    if isinstance(raw, float):
        return schema is float or raw.is_integer()
    if isinstance(raw, str):
        try:
            schema(raw)
        except ValueError:
            return False
        return True
    return False


def _check_with_drake(raw, schema, where: str, source: str) -> None:
    """Load ``raw`` alone as a field of type ``schema`` with Drake's loader; its error, if
    any, becomes a ScenarioError naming the field."""
    origin = typing.get_origin(schema)
    if origin in (typing.Union, types.UnionType):
        value = dataclasses.field(default=None)
    else:
        factory = origin if origin is not None else schema
        try:
            factory()
        except Exception:  # no default to load into: the whole layer's load will tell
            return
        value = dataclasses.field(default_factory=factory)
    holder = dataclasses.make_dataclass("Field", [("value", schema, value)])
    try:
        yaml_load_typed(schema=holder, data=yaml_dump({"value": raw}))
    except Exception as e:
        raise ScenarioError(f"scenario field {where}: {e} (in {source})") from e

