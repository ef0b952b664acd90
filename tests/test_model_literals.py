"""Contact numbers come from the model, not from Python literals: the shape reconstructor's
indentation correction reads the pads' hydroelastic modulus and pressure-field depth from the
plant's SceneGraph (or the shipped model), and they are what ``models/dxgrip2.sdf`` says."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import pytest

from drake_dxgrip.errors import ExplorationError
from drake_dxgrip.gripper import SIDES
from drake_dxgrip.resources import models_path
from drake_dxgrip.scenario import load_named_station_scenario
from drake_dxgrip.station import MakeDxGripStation
from drake_dxgrip.systems.shape_reconstructor import ShapeReconstructor, pad_contact_parameters

_DRAKE = "{http://drake.mit.edu}"


def sdf_pad_covers() -> dict[str, tuple[float, float]]:
    """``{side: (modulus Pa, field depth m)}`` read from the SDF's text: each pad link's
    compliant-hydroelastic collision, a cylinder whose field reaches the modulus at its
    deepest interior point, min(radius, length / 2) below the surface."""
    root = ET.parse(models_path("dxgrip2.sdf")).getroot()
    covers = {}
    for side in SIDES:
        (link,) = [link for link in root.iter("link") if link.get("name") == f"{side}_pad"]
        (collision,) = [c for c in link.iter("collision") if c.find(
            f"{_DRAKE}proximity_properties/{_DRAKE}compliant_hydroelastic") is not None]
        properties = collision.find(f"{_DRAKE}proximity_properties")
        modulus = float(properties.find(f"{_DRAKE}hydroelastic_modulus").text)
        cylinder = collision.find("geometry/cylinder")
        radius, length = (float(cylinder.find(k).text) for k in ("radius", "length"))
        covers[side] = (modulus, min(radius, 0.5 * length))
    return covers


@pytest.fixture(scope="module")
def station():
    return MakeDxGripStation(load_named_station_scenario("hold_sphere"))


def test_the_sdf_gives_the_covers_the_readme_describes():
    # models/README.md: 1.0e6 Pa, the field reaching it 3 mm deep (half the 6 mm cover).
    assert sdf_pad_covers() == {side: (1.0e6, 0.003) for side in SIDES}


def test_the_pads_parameters_are_read_from_the_scene_graph_and_the_model(station):
    plant = station.GetSubsystemByName("plant")
    scene_graph = station.GetSubsystemByName("scene_graph")
    expected = sdf_pad_covers()
    for source in (scene_graph, scene_graph.model_inspector(), None):  # None: the model file
        read = pad_contact_parameters(plant, source)
        assert set(read) == set(SIDES)
        for side in SIDES:
            assert read[side] == pytest.approx(expected[side], rel=1e-12), (source, side)


def test_the_reconstructor_uses_the_model_values_unless_overridden(station):
    plant = station.GetSubsystemByName("plant")
    scene_graph = station.GetSubsystemByName("scene_graph")
    expected = sdf_pad_covers()
    for kwargs in ({}, {"scene_graph": scene_graph}):
        recon = ShapeReconstructor(plant, use_tactile=True, **kwargs)
        assert recon.pad_parameters == expected
        E, h = expected["lower"]
        assert recon.indentation(5.0, 0.025) == pytest.approx(
            math.sqrt(5.0 * h / (math.pi * E * 0.025)))
    recon = ShapeReconstructor(plant, use_tactile=True, pad_modulus=2.0e6)
    assert recon.pad_parameters == {side: (2.0e6, expected[side][1]) for side in SIDES}
    recon = ShapeReconstructor(plant, use_tactile=True, pad_modulus=2.0e6, pad_field_depth=0.001)
    assert recon.pad_parameters == {side: (2.0e6, 0.001) for side in SIDES}
    off = ShapeReconstructor(plant, use_tactile=True, pad_modulus=0.0)
    assert off.indentation(5.0, 0.025, "upper") == 0.0


@pytest.mark.parametrize("kwargs", [{"pad_modulus": -1.0}, {"pad_modulus": math.inf},
                                    {"pad_field_depth": 0.0}, {"pad_field_depth": math.nan}])
def test_bad_overrides_are_refused(station, kwargs):
    with pytest.raises(ExplorationError, match=next(iter(kwargs))):
        ShapeReconstructor(station.GetSubsystemByName("plant"), use_tactile=True, **kwargs)


def test_another_plants_scene_graph_is_refused(station):
    other = MakeDxGripStation(load_named_station_scenario("hold_sphere"))
    with pytest.raises(ExplorationError, match="not the plant's"):
        pad_contact_parameters(station.GetSubsystemByName("plant"),
                               other.GetSubsystemByName("scene_graph"))
