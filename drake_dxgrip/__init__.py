"""drake-dxgrip: dexterous manipulation by rolling with the DxGrip-II gripper, in Drake.

Layers, lowest first; a module imports only from its own layer and the ones below
(``tests/test_layers.py`` enforces it):

0. :mod:`~drake_dxgrip.errors`, :mod:`~drake_dxgrip.resources` (shipped files),
   :mod:`~drake_dxgrip.yaml_loading` (typed YAML with field-naming errors),
   :mod:`~drake_dxgrip.outputs` (output files: paths checked before the work, atomic writes);
1. :mod:`~drake_dxgrip.geometry` (surfaces, charts, geodesics, harmonics, the Fibonacci lattice,
   rotation helpers), :mod:`~drake_dxgrip.rolling` (rolling without slip or spin, the
   two-contact angular velocity), :mod:`~drake_dxgrip.rim_rolling` (paper mode C: a flat part
   moved by the pads' rims), :mod:`~drake_dxgrip.objects` (the object language: a spec to a
   surface or a mesh);
2. :mod:`drake_dxgrip.planners` (rolling planners; the repository's ``planners/`` folder) and
   :mod:`~drake_dxgrip.reconstruction` (the spherical-harmonic fit, coverage, evaluation);
3. the models in Drake: :mod:`~drake_dxgrip.gripper` (DxGrip-II, ``AddDxGrip``, its
   kinematics), :mod:`~drake_dxgrip.object_models` (object model files, ``AddObject``),
   :mod:`~drake_dxgrip.conveyor` (mode C's conveyor and flat part) and
   :mod:`~drake_dxgrip.pad_mapping` (a rolling plan mapped onto the jaw offset and the pad
   angles, timed under the joints' limits);
4. :mod:`~drake_dxgrip.systems`: LeafSystems, one concept a module (controllers, sensors, jaw
   command, shape reconstructor, exploration gait, the directed gait's sweep planner);
5. :mod:`~drake_dxgrip.scenario` (the station scenario) and :mod:`~drake_dxgrip.station`
   (the Diagram builders);
6. :mod:`~drake_dxgrip.runs`: the only place a ``Simulator`` is made (simulate, measure a
   roll, explore), :mod:`~drake_dxgrip.execution` (a plan executed by the gripper, on the
   runs' simulator and grasp watch, open loop or closed on the measured pose),
   :mod:`~drake_dxgrip.planned_exploration` (exploration whose every roll is planned on
   what the samples so far say, on the runs' simulator and the execution's command source),
   :mod:`~drake_dxgrip.pipeline` (explore, reconstruct, plan on the reconstruction,
   execute), :mod:`~drake_dxgrip.sweep` (the pipeline over a grid or random sample of
   cells, on a process pool or Ray, into a resumable table),
   :mod:`~drake_dxgrip.non_grasping` (a mode C run against
   the rim kinematics) and :mod:`~drake_dxgrip.visualization` (Meshcat on
   localhost, framing);
7. :mod:`~drake_dxgrip.cli`, :mod:`~drake_dxgrip.console` (progress, summaries),
   :mod:`~drake_dxgrip.demo`, :mod:`~drake_dxgrip.plotting` and the notebooks.
"""

import sys as _sys
from pathlib import Path as _Path

from drake_dxgrip.errors import (
    ControllerError,
    DxGripError,
    ExecutionError,
    ExplorationError,
    GeometryError,
    GripperError,
    ObjectModelError,
    OutputError,
    PlanningError,
    ReconstructionError,
    RollingError,
    ScenarioError,
    SensorError,
    SweepError,
)


def _version() -> str:
    """The version, whose one source is ``pyproject.toml``'s ``[project] version``: the
    installed distribution's metadata (written from it by pip), or, in a source checkout that
    was never installed, ``pyproject.toml`` itself; ``0+unknown`` when neither is there."""
    import importlib.metadata

    try:
        return importlib.metadata.version("drake-dxgrip")
    except importlib.metadata.PackageNotFoundError:
        pass
    import re

    pyproject = _Path(__file__).resolve().parent.parent / "pyproject.toml"
    try:
        text = pyproject.read_text(encoding="utf-8")
    except OSError:
        return "0+unknown"
    project = re.search(r"^\[project\]\s*$(.*?)(?=^\[|\Z)", text, re.M | re.S)
    found = project and re.search(r'^version\s*=\s*"([^"]+)"', project.group(1), re.M)
    return found.group(1) if found else "0+unknown"


__version__ = _version()


class _SourceCheckoutFolders:
    """Finds ``drake_dxgrip.planners`` and ``drake_dxgrip.models`` in a source checkout.

    The planners and the models live in the repository's top-level ``planners/`` and
    ``models/`` folders (the design card's layout); an install maps them to
    ``drake_dxgrip.planners`` and ``drake_dxgrip.models`` (pyproject's ``package-dir``).  Where
    nothing maps them -- this source folder imported instead of the installed package, as
    ``python -m drake_dxgrip.cli`` does when run in the repository, or an editable install,
    which maps only packages with an ``__init__.py`` -- this finder, last on ``sys.meta_path``,
    answers for those two names only (``models`` as a namespace package, as in the wheel).
    """

    root = _Path(__file__).resolve().parent.parent
    folders = {"drake_dxgrip.planners": "planners", "drake_dxgrip.models": "models"}

    @classmethod
    def find_spec(cls, fullname, path=None, target=None):
        if fullname not in cls.folders:
            return None
        import importlib.machinery
        import importlib.util

        folder = cls.root / cls.folders[fullname]
        if (folder / "__init__.py").is_file():
            return importlib.util.spec_from_file_location(
                fullname, folder / "__init__.py", submodule_search_locations=[str(folder)])
        if folder.is_dir():
            spec = importlib.machinery.ModuleSpec(fullname, None, is_package=True)
            spec.submodule_search_locations = [str(folder)]
            return spec
        return None


if not any(getattr(f, "__name__", "") == "_SourceCheckoutFolders" for f in _sys.meta_path):
    _sys.meta_path.append(_SourceCheckoutFolders)


__all__ = [
    "ControllerError",
    "DxGripError",
    "ExecutionError",
    "ExplorationError",
    "GeometryError",
    "GripperError",
    "ObjectModelError",
    "OutputError",
    "PlanningError",
    "ReconstructionError",
    "SweepError",
    "RollingError",
    "ScenarioError",
    "SensorError",
    "__version__",
]
