"""The package as a user meets it: the README's commands, the CLI, Drake deprecations."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def quick_start_commands():
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```(?:bash|sh)?\n(.*?)```", section, re.S).group(1)
    return [line for line in block.splitlines() if line.strip() and not line.startswith("#")]


def test_readme_quick_start_has_two_commands_and_ci_runs_the_test_one():
    commands = quick_start_commands()
    assert len(commands) == 2
    assert "dxgrip demo" in commands[0] and "pytest" in commands[1]
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert commands[1] in ci, "the README's test command must be what .ci/run runs"


def test_drake_deprecation_warnings_are_errors():
    import warnings

    from pydrake.common.deprecation import DrakeDeprecationWarning

    with pytest.raises(DrakeDeprecationWarning):
        warnings.warn("deprecated", DrakeDeprecationWarning, stacklevel=1)


def test_the_version_has_one_source_pyproject(monkeypatch):
    import importlib.metadata

    import drake_dxgrip

    pyproject = (ROOT / "pyproject.toml").read_text()
    version = re.search(r'^version = "([^"]+)"', pyproject, re.M).group(1)
    assert drake_dxgrip.__version__ == version == importlib.metadata.version("drake-dxgrip")

    def not_installed(name):
        raise importlib.metadata.PackageNotFoundError(name)

    # A source checkout that was never installed reads pyproject.toml itself; an installed
    # copy without its metadata has no pyproject.toml beside it.
    from_source = Path(drake_dxgrip.__file__).resolve().parents[1] == ROOT
    monkeypatch.setattr(importlib.metadata, "version", not_installed)
    assert drake_dxgrip._version() == (version if from_source else "0+unknown")


def test_no_code_reads_a_rotation_column_as_a_view():
    """drake 1.51's RotationMatrix.col(j) and .row(i) return numpy views with no owner
    (OWNDATA and base both unset; RobotLocomotion/drake#24733 made them copies later): read
    from a temporary (``X.rotation().col(2)``) it points at freed memory, and what it holds
    changes as the memory is reused.  The shape reconstructor read its pad normals so, and
    its samples changed from run to run.  Columns are read as ``R.matrix()[:, j]`` (a copy)."""
    pattern = re.compile(r"\.(col|row)\(\d\)")
    offenders = [f"{path.relative_to(ROOT)}:{k + 1}"
                 for folder in ("drake_dxgrip", "planners", "tests", "notebooks", "benchmarks")
                 for path in sorted((ROOT / folder).rglob("*"))
                 if path.suffix in (".py", ".ipynb") and path.name != "test_package.py"
                 for k, line in enumerate(path.read_text(encoding="utf-8").splitlines())
                 if pattern.search(line)]
    assert not offenders, f"R.col(j) / R.row(i) (a view of freed memory): {offenders}"

