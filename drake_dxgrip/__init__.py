"""drake-dxgrip: dexterous manipulation by rolling with the DxGrip-II gripper, in Drake.

Layers, lowest first; a module imports only from its own layer and the ones below
(``tests/test_layers.py`` enforces it):

0. :mod:`~drake_dxgrip.errors`, :mod:`~drake_dxgrip.resources` (shipped files),
   :mod:`~drake_dxgrip.yaml_loading` (typed YAML with field-naming errors);
1. :mod:`~drake_dxgrip.geometry` (surfaces, charts, geodesics, harmonics, the Fibonacci lattice,
   rotation helpers), :mod:`~drake_dxgrip.rolling` (rolling without slip or spin, the
   two-contact angular velocity), :mod:`~drake_dxgrip.objects` (the object language: a spec
   to a surface or a mesh);
2. :mod:`drake_dxgrip.planners` (rolling planners; the repository's ``planners/`` folder) and
   :mod:`~drake_dxgrip.reconstruction` (the spherical-harmonic fit, coverage, evaluation);
3. the models in Drake: :mod:`~drake_dxgrip.gripper` (DxGrip-II, ``AddDxGrip``, its
   kinematics) and :mod:`~drake_dxgrip.object_models` (object model files, ``AddObject``);
4. :mod:`~drake_dxgrip.systems`: LeafSystems, one concept a module (controllers, sensors, jaw
   command, shape reconstructor, exploration gait);
5. :mod:`~drake_dxgrip.scenario` (the station scenario) and :mod:`~drake_dxgrip.station`
   (the Diagram builders);
6. :mod:`~drake_dxgrip.runs`: the only place a ``Simulator`` is made (simulate, measure a
   roll, explore);
7. :mod:`~drake_dxgrip.cli`, :mod:`~drake_dxgrip.demo`, :mod:`~drake_dxgrip.plotting` and the
   notebooks.
"""

from pathlib import Path as _Path

from drake_dxgrip.errors import (
    ControllerError,
    DxGripError,
    GeometryError,
    GripperError,
    ObjectModelError,
    PlanningError,
    RollingError,
    ScenarioError,
    SensorError,
)

__version__ = "0.1.0"

# The planners live in the repository's top-level planners/ folder (the design card's layout)
# and an install maps them to drake_dxgrip.planners, as it maps models/ to drake_dxgrip.models.
# Imported from a source checkout that no install maps (``python -m drake_dxgrip.cli`` run in
# the repository after a regular ``pip install .``), find both beside the package.
_SOURCE_ROOT = _Path(__file__).resolve().parent.parent
if (not (_Path(__file__).parent / "planners").is_dir()
        and (_SOURCE_ROOT / "planners" / "__init__.py").is_file()
        and (_SOURCE_ROOT / "pyproject.toml").is_file()):
    __path__.append(str(_SOURCE_ROOT))

__all__ = [
    "ControllerError",
    "DxGripError",
    "GeometryError",
    "GripperError",
    "ObjectModelError",
    "PlanningError",
    "RollingError",
    "ScenarioError",
    "SensorError",
    "__version__",
]
