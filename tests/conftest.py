"""Test configuration: ``DXGRIP_TEST_MODE=1`` shortens long runs (notebooks, simulations).

``DrakeDeprecationWarning`` is turned into an error in ``pyproject.toml`` (filterwarnings).
"""

import os

import pytest

os.environ.setdefault("DXGRIP_TEST_MODE", "1")


@pytest.fixture
def dxgrip(capsys):
    """``dxgrip(*argv)`` runs the command line in process as a user types it and returns
    ``(exit code, stdout, stderr)``; argparse's usage errors give their exit code too."""
    from drake_dxgrip.cli import main

    def run(*argv):
        capsys.readouterr()
        try:
            rc = main([str(a) for a in argv])
        except SystemExit as exc:
            rc = exc.code
        out = capsys.readouterr()
        return rc, out.out, out.err

    return run
