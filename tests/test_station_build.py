"""The station's generated object model files: ``MakeDxGripStation`` writes them into a
``dxgrip_object_*`` temporary directory tied to the Diagram (``weakref.finalize``), which
lives as long as the Diagram does, also when the station is nested in an outer Diagram, and is
removed with it (at the latest when the interpreter exits: pydrake 1.51 never collects a
Diagram that holds Python LeafSystems: measured, cf. drake issue #22515)."""

from __future__ import annotations

import gc
import json
import re
import subprocess
import sys
import tempfile
import textwrap
import weakref
from pathlib import Path

import pytest

from drake_dxgrip.scenario import load_named_station_scenario
from drake_dxgrip.station import MakeDxGripStation, MakeExplorationDiagram


@pytest.fixture
def temp_root(tmp_path, monkeypatch) -> Path:
    """Where ``tempfile.mkdtemp`` creates directories during the test (not the shared /tmp,
    where other processes make ``dxgrip_object_*`` directories too)."""
    root = tmp_path / "tmp"
    root.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(root))
    return root


def object_directories(root: Path) -> list[Path]:
    return sorted(root.glob("dxgrip_object_*"))


def assert_holds_the_model(directory: Path) -> None:
    sdf = directory / "object.sdf"
    assert sdf.is_file(), f"{directory} lacks object.sdf: {sorted(directory.iterdir())}"
    for uri in re.findall(r"<uri>(.*?)</uri>", sdf.read_text()):
        assert (directory / uri).is_file(), f"object.sdf refers to {uri}, not in {directory}"


def test_the_object_directory_lives_with_the_station(temp_root):
    # The cone-sphere's model has mesh files besides the SDF.
    diagram = MakeDxGripStation(load_named_station_scenario("explore_cone"))
    (directory,) = object_directories(temp_root)
    assert (directory / "object.obj").is_file()
    gc.collect()
    assert_holds_the_model(directory)
    alive = weakref.ref(diagram)
    del diagram
    gc.collect()
    # Gone with the Diagram; pydrake 1.51 keeps the Diagram (it holds Python LeafSystems).
    assert directory.exists() == (alive() is not None)


def test_a_nested_station_keeps_its_directory_while_the_outer_diagram_lives(temp_root):
    outer = MakeExplorationDiagram(load_named_station_scenario("explore"))
    (directory,) = object_directories(temp_root)
    inner = weakref.ref(outer.GetSubsystemByName("station"))
    gc.collect()
    assert inner() is not None, "the outer Diagram let its station go"
    assert_holds_the_model(directory)
    alive = weakref.ref(outer)
    del outer
    gc.collect()
    assert directory.exists() == (alive() is not None or inner() is not None)


def test_a_given_directory_is_left_alone(tmp_path, temp_root):
    diagram = MakeDxGripStation(load_named_station_scenario("hold_sphere"),
                                object_directory=tmp_path / "mine")
    assert not object_directories(temp_root)
    assert_holds_the_model(tmp_path / "mine")
    del diagram
    gc.collect()
    assert (tmp_path / "mine" / "object.sdf").is_file()


def test_the_directories_are_removed_when_the_interpreter_exits(tmp_path):
    script = textwrap.dedent("""
        import gc, json, sys, tempfile
        tempfile.tempdir = sys.argv[1]
        from drake_dxgrip.scenario import load_named_station_scenario
        from drake_dxgrip.station import MakeDxGripStation, MakeExplorationDiagram

        station = MakeDxGripStation(load_named_station_scenario("explore_cone"))
        outer = MakeExplorationDiagram(load_named_station_scenario("explore"))
        made = sorted(str(p) for p in __import__("pathlib").Path(sys.argv[1]).iterdir())
        del station, outer
        gc.collect()
        print(json.dumps(made))
    """)
    run = subprocess.run([sys.executable, "-W", "ignore", "-c", script, str(tmp_path)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-4000:]
    made = [Path(p) for p in json.loads(run.stdout.splitlines()[-1])]
    assert len(made) == 2 and all(p.name.startswith("dxgrip_object_") for p in made), made
    left = sorted(tmp_path.iterdir())
    assert not left, f"left behind after the interpreter exited: {left}"
