"""Contact numbers come from the model, not from Python literals: the pads' hydroelastic
modulus and pressure-field depth are read from ``models/dxgrip2.sdf`` (``dxgrip_geometry``),
agree with what the station's SceneGraph holds and what the SDF's text says, and are what the
shape reconstructor's indentation correction uses."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import pytest

from drake_dxgrip.errors import ExplorationError
from drake_dxgrip.gripper import SIDES, dxgrip_geometry
from drake_dxgrip.resources import models_path
from drake_dxgrip.scenario import load_named_station_scenario
from drake_dxgrip.station import MakeDxGripStation
from drake_dxgrip.systems.shape_reconstructor import ShapeReconstructor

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


def test_the_model_and_the_stations_scene_graph_give_the_sdfs_values(station):
    expected = sdf_pad_covers()
    g = dxgrip_geometry()
    for side in SIDES:
        assert (g.pad_modulus, g.cover_thickness) == pytest.approx(expected[side], rel=1e-12)
    # The plant's own geometry holds the same modulus (it was built from the same file).
    plant = station.GetSubsystemByName("plant")
    inspector = station.GetSubsystemByName("scene_graph").model_inspector()
    for side in SIDES:
        moduli = [inspector.GetProximityProperties(g_id).GetProperty(
            "hydroelastic", "hydroelastic_modulus")
            for g_id in plant.GetCollisionGeometriesForBody(plant.GetBodyByName(f"{side}_pad"))
            if inspector.GetProximityProperties(g_id).HasProperty(
                "hydroelastic", "hydroelastic_modulus")]
        assert moduli == [expected[side][0]]


def test_the_reconstructor_uses_the_model_values_unless_overridden(station):
    plant = station.GetSubsystemByName("plant")
    E, h = sdf_pad_covers()["lower"]
    recon = ShapeReconstructor(plant, use_tactile=True)
    assert recon.pad_parameters == (E, h)
    assert recon.indentation(5.0, 0.025) == pytest.approx(
        math.sqrt(5.0 * h / (math.pi * E * 0.025)))
    recon = ShapeReconstructor(plant, use_tactile=True, pad_modulus=2.0e6)
    assert recon.pad_parameters == (2.0e6, h)
    recon = ShapeReconstructor(plant, use_tactile=True, pad_modulus=2.0e6, pad_field_depth=0.001)
    assert recon.pad_parameters == (2.0e6, 0.001)
    off = ShapeReconstructor(plant, use_tactile=True, pad_modulus=0.0)
    assert off.indentation(5.0, 0.025) == 0.0


@pytest.mark.parametrize("kwargs", [{"pad_modulus": -1.0}, {"pad_modulus": math.inf},
                                    {"pad_field_depth": 0.0}, {"pad_field_depth": math.nan}])
def test_bad_overrides_are_refused(station, kwargs):
    with pytest.raises(ExplorationError, match=next(iter(kwargs))):
        ShapeReconstructor(station.GetSubsystemByName("plant"), use_tactile=True, **kwargs)
