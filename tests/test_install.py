"""The package as installed: the wheel holds the package, its planners and its model files
under ``drake_dxgrip/`` (and nothing at the top level beside it), and the planners and models
import from wherever Python is started."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Not copied into the build tree: a stale build/ would leak removed modules into the wheel.
_NOT_SOURCE = (".venv", ".git", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache",
               ".ruff_cache", ".ipynb_checkpoints")
_IMPORTS = "import drake_dxgrip.planners.rolling_planner, drake_dxgrip.models"


def _run(code: str, cwd: Path, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True,
                          timeout=300, env={**os.environ, **env})


def _can_build_without_isolation() -> bool:
    """setuptools builds wheels itself from 70.1 on; before that it needs ``wheel``."""
    return (importlib.util.find_spec("wheel") is not None
            or importlib.util.find_spec("setuptools.command.bdist_wheel") is not None)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built from a clean copy of the source tree."""
    tmp = tmp_path_factory.mktemp("wheel")
    source = tmp / "source"
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(*_NOT_SOURCE))
    command = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp / "dist"),
               str(source)]
    if _can_build_without_isolation():
        command.insert(4, "--no-build-isolation")  # no index needed
    build = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, f"{' '.join(command)} failed:\n{build.stderr[-4000:]}"
    (path,) = (tmp / "dist").glob("drake_dxgrip-*.whl")
    return path


@pytest.mark.slow
def test_the_wheel_holds_the_package_planners_and_models(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for required in ("drake_dxgrip/__init__.py", "drake_dxgrip/planners/__init__.py",
                     "drake_dxgrip/planners/rolling_planner.py", "drake_dxgrip/models/dxgrip2.sdf",
                     "drake_dxgrip/models/package.xml",
                     "drake_dxgrip/models/scenarios/station.yaml"):
        assert required in names, f"{wheel.name} lacks {required}"
    # Every source module and every model file, wherever it is in the repository.
    expected = {f"drake_dxgrip/planners/{p.relative_to(ROOT / 'planners').as_posix()}"
                for p in (ROOT / "planners").rglob("*.py")}
    expected |= {p.relative_to(ROOT).as_posix() for p in (ROOT / "drake_dxgrip").rglob("*.py")}
    expected |= {f"drake_dxgrip/models/{p.relative_to(ROOT / 'models').as_posix()}"
                 for p in (ROOT / "models").rglob("*") if p.is_file()}
    missing = sorted(expected - names)
    assert not missing, f"{wheel.name} lacks {missing}"
    top = {name.split("/")[0] for name in names}
    assert top == {"drake_dxgrip", f"{wheel.name.split('-py')[0]}.dist-info"}, (
        f"{wheel.name} has top-level entries beside drake_dxgrip: {sorted(top)}")


@pytest.mark.slow
def test_the_unpacked_wheel_imports_its_own_planners_and_models(wheel, tmp_path):
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    code = (f"{_IMPORTS}, json\nfrom drake_dxgrip.resources import models_path\n"
            "print(json.dumps([drake_dxgrip.__file__, drake_dxgrip.planners.__file__,"
            " str(models_path('dxgrip2.sdf'))]))")
    run = _run(code, elsewhere, PYTHONPATH=str(site))  # before the editable install's finder
    assert run.returncode == 0, run.stderr[-4000:]
    for path in json.loads(run.stdout.splitlines()[-1]):
        assert Path(path).resolve().is_relative_to(site.resolve()), (path, site)


@pytest.mark.parametrize("where", ["elsewhere", "repository"])
def test_planners_and_models_import_from_any_directory(where, tmp_path):
    cwd = tmp_path if where == "elsewhere" else ROOT
    code = (f"{_IMPORTS}\nfrom drake_dxgrip.resources import models_path\n"
            "print(drake_dxgrip.planners.rolling_planner.__file__)\n"
            "print(models_path('dxgrip2.sdf'))")
    run = _run(code, cwd)
    assert run.returncode == 0, run.stderr[-4000:]
    planner, sdf = run.stdout.splitlines()[-2:]
    assert Path(planner).name == "rolling_planner.py" and Path(sdf).is_file()
