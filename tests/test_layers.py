"""The package's layers (the docstring of ``drake_dxgrip/__init__.py``): a module imports only
from its own layer and the ones below.

Two checks, since neither sees everything:

- each layer's modules are imported in a fresh interpreter whose ``sys.meta_path`` refuses
  every project module of a higher layer (what really happens at import time, dynamic imports
  included);
- every ``import`` and ``from ... import`` statement of every module's source, wherever it is
  (inside functions too: lazy imports that the import-time check never runs), must point to
  the same or a lower layer.

The modules are found by walking the package (``pkgutil.walk_packages``), so a new module
that the table below does not assign to a layer fails the test too.
"""

from __future__ import annotations

import ast
import importlib.util
import inspect
import json
import pkgutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: The layer of each top-level module and subpackage; a module inside a subpackage listed here
#: takes the subpackage's layer.  ``drake_dxgrip`` itself (its ``__init__``) is layer 0.
LAYERS = {
    "drake_dxgrip": 0,
    "drake_dxgrip.errors": 0,
    "drake_dxgrip.resources": 0,
    "drake_dxgrip.yaml_loading": 0,
    "drake_dxgrip.outputs": 0,
    "drake_dxgrip.geometry": 1,
    "drake_dxgrip.rolling": 1,
    "drake_dxgrip.objects": 1,
    "drake_dxgrip.rim_rolling": 1,
    "drake_dxgrip.planners": 2,
    "drake_dxgrip.reconstruction": 2,
    "drake_dxgrip.gripper": 3,
    "drake_dxgrip.object_models": 3,
    "drake_dxgrip.conveyor": 3,
    "drake_dxgrip.pad_mapping": 3,
    "drake_dxgrip.systems": 4,
    "drake_dxgrip.scenario": 5,
    "drake_dxgrip.station": 5,
    "drake_dxgrip.runs": 6,
    "drake_dxgrip.visualization": 6,
    "drake_dxgrip.execution": 6,
    "drake_dxgrip.planned_exploration": 6,
    "drake_dxgrip.pipeline": 6,
    "drake_dxgrip.sweep": 6,
    "drake_dxgrip.non_grasping": 6,
    "drake_dxgrip.cli": 7,
    "drake_dxgrip.console": 7,
    "drake_dxgrip.demo": 7,
    "drake_dxgrip.plotting": 7,
}
#: Folders of the repository that the package ships under its own name; importing them by
#: their folder name would load a second copy of their modules.
SOURCE_FOLDERS = ("planners", "models")


def layer_of(name: str, layers: dict) -> int | None:
    """The layer of a project module (None if it is not one, or the table lacks it)."""
    if name == "drake_dxgrip":
        return layers["drake_dxgrip"]
    if not name.startswith("drake_dxgrip."):
        return None
    parts = name.split(".")
    for k in range(len(parts), 1, -1):
        prefix = ".".join(parts[:k])
        if prefix in layers:
            return layers[prefix]
    return None


def _spec_origin(info) -> str:
    spec = info.module_finder.find_spec(info.name)
    return spec.origin


def project_modules() -> dict[str, str]:
    """Every module of the package, name -> source file, found by ``pkgutil.walk_packages``
    over the package's own directory and over ``drake_dxgrip.planners`` (the repository's
    ``planners/`` folder in a source checkout)."""
    import drake_dxgrip.planners  # binds drake_dxgrip too

    errors = []
    found = {"drake_dxgrip": drake_dxgrip.__file__,
             "drake_dxgrip.planners": drake_dxgrip.planners.__file__}
    # Not drake_dxgrip.__path__ itself: in a source checkout it may hold the repository root.
    roots = [([str(Path(drake_dxgrip.__file__).parent)], "drake_dxgrip."),
             (list(drake_dxgrip.planners.__path__), "drake_dxgrip.planners.")]
    for path, prefix in roots:
        for info in pkgutil.walk_packages(path, prefix, onerror=errors.append):
            found[info.name] = _spec_origin(info)
    assert not errors, f"packages that failed to import while walking: {errors}"
    return found


MODULES = project_modules()


def test_every_module_is_assigned_a_layer():
    missing = sorted(name for name in MODULES if layer_of(name, LAYERS) is None)
    assert not missing, (
        f"modules without a layer: {missing}; add them (or their package) to LAYERS in "
        "tests/test_layers.py and to the layer list in drake_dxgrip/__init__.py")


_GUARD = textwrap.dedent('''
    import importlib
    import json
    import sys

    LAYERS = json.loads(sys.argv[1])
    LAYER = int(sys.argv[2])
    MODULES = json.loads(sys.argv[3])
''') + inspect.getsource(layer_of) + textwrap.dedent('''

    def importer():
        """The project module whose code asked for the import (skipping importlib)."""
        frame = sys._getframe(2)
        while frame is not None:
            name = frame.f_globals.get("__name__", "")
            if name == "drake_dxgrip" or name.startswith("drake_dxgrip."):
                return name
            frame = frame.f_back
        return "the test"


    class RefuseHigherLayers:
        @staticmethod
        def find_spec(fullname, path=None, target=None):
            layer = layer_of(fullname, LAYERS)
            if layer is not None and layer > LAYER:
                who = importer()
                raise ImportError(
                    f"{who} (layer {layer_of(who, LAYERS)}) imports {fullname} "
                    f"(layer {layer}): a module imports only from its own layer and below")
            return None


    sys.meta_path.insert(0, RefuseHigherLayers)
    failures = []
    for name in MODULES:
        try:
            importlib.import_module(name)
        except ImportError as exc:
            failures.append(f"importing {name}: {exc}")
    if failures:
        sys.exit("\\n".join(failures))
''')


@pytest.mark.parametrize("layer", sorted(set(LAYERS.values())))
def test_a_layer_imports_without_the_layers_above(layer, tmp_path):
    modules = sorted(name for name in MODULES if layer_of(name, LAYERS) == layer)
    assert modules or layer == 0, f"layer {layer} has no module"
    run = subprocess.run([sys.executable, "-c", _GUARD, json.dumps(LAYERS), str(layer),
                          json.dumps(modules)], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, f"layer {layer}:\n{run.stderr[-4000:]}"


def _imported_names(tree: ast.AST, module: str, is_package: bool):
    """(line, module name) of every import in ``tree``, at any depth; ``from X import y``
    gives ``X.y`` when that is a module of the package, else ``X``."""
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                yield node.lineno, sub if sub in MODULES else target
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(
                node.func, "id", None)) == "import_module" and node.args
                and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            yield node.lineno, node.args[0].value


def upward_imports(modules: dict[str, str]) -> list[str]:
    """Every import in the modules' sources of a higher layer's module, as messages."""
    problems = []
    for name, origin in sorted(modules.items()):
        own = layer_of(name, LAYERS)
        if own is None:
            continue  # test_every_module_is_assigned_a_layer reports it
        path = Path(origin)
        tree = ast.parse(path.read_text(), filename=str(path))
        for line, target in _imported_names(tree, name, path.name == "__init__.py"):
            where = f"{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}:{line}"
            if target.split(".")[0] in SOURCE_FOLDERS:
                problems.append(f"{where}: {name} imports the repository folder {target!r}; "
                                f"import drake_dxgrip.{target} instead")
                continue
            layer = layer_of(target, LAYERS)
            if layer is not None and layer > own:
                problems.append(f"{where}: {name} (layer {own}) imports {target} "
                                f"(layer {layer})")
    return problems


def test_no_module_imports_from_a_higher_layer_even_lazily():
    problems = upward_imports(MODULES)
    assert not problems, ("imports from a higher layer (a module imports only from its own "
                          "layer and below; see drake_dxgrip/__init__.py):\n  "
                          + "\n  ".join(problems))


def test_the_source_scan_sees_a_lazy_upward_import(tmp_path):
    # The scan itself can fail: a function-level import of the station in a layer-1 module.
    source = tmp_path / "rolling.py"
    source.write_text("def f():\n    from drake_dxgrip.station import MakeDxGripStation\n"
                      "    from . import runs\n    return MakeDxGripStation, runs\n")
    problems = upward_imports({"drake_dxgrip.rolling": str(source)})
    assert len(problems) == 2, problems
    assert "drake_dxgrip.rolling (layer 1) imports drake_dxgrip.station (layer 5)" in problems[0]
    assert "imports drake_dxgrip.runs (layer 6)" in problems[1]


@pytest.mark.parametrize("folder", ["drake_dxgrip", "tests", "benchmarks", "notebooks"])
def test_the_package_holds_no_alias_of_the_repository(folder):
    import drake_dxgrip

    spec = importlib.util.find_spec(f"drake_dxgrip.{folder}")
    assert spec is None, (f"drake_dxgrip.{folder} is importable "
                          f"({spec.origin or spec.submodule_search_locations}) through "
                          f"drake_dxgrip.__path__ = {list(drake_dxgrip.__path__)}")


def test_the_import_guard_names_the_importer(tmp_path):
    # The guard itself can fail: with rolling moved to layer 0 in the table, importing it
    # imports the geometry package, now a layer above it.
    layers = {**LAYERS, "drake_dxgrip.rolling": 0}
    run = subprocess.run([sys.executable, "-c", _GUARD, json.dumps(layers), "0",
                          json.dumps(["drake_dxgrip.rolling"])], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode != 0
    assert "drake_dxgrip.rolling (layer 0) imports drake_dxgrip.geometry" in run.stderr, run.stderr
