"""Files shipped with the package: the repository's ``models/`` directory, which a wheel
installs as ``drake_dxgrip/models`` (model files, named scenarios)."""

from __future__ import annotations

from pathlib import Path

from drake_dxgrip.errors import DxGripError

_HERE = Path(__file__).resolve().parent


def models_root() -> Path:
    """The ``models`` directory: inside the installed package, or beside it in a source
    checkout (editable installs)."""
    for root in (_HERE / "models", _HERE.parent / "models"):
        if root.is_dir():
            return root
    raise DxGripError(f"the models directory is missing (looked in {_HERE} and {_HERE.parent})")


def models_path(*parts: str) -> Path:
    """Path of a file under ``models/``, e.g. ``models_path("scenarios",
    "planning.yaml")``; raises :class:`DxGripError` if it does not exist."""
    path = models_root().joinpath(*parts)
    if not path.exists():
        raise DxGripError(f"no model file {'/'.join(parts)!r} under {models_root()}")
    return path
