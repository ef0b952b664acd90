"""The scenario's ``pad_contact`` scales (drake_dxgrip.scenario.PadContactSpec): they change the
simulated pads as they say, against the model file's values and a closed form of the squeeze."""

import math

import numpy as np
import pytest

from drake_dxgrip.errors import ScenarioError
from drake_dxgrip.gripper import SIDES
from drake_dxgrip.runs import make_simulator
from drake_dxgrip.scenario import load_named_station_scenario
from drake_dxgrip.station import MakeDxGripStation

#: The covers' values in models/dxgrip2.sdf: modulus (Pa), static and dynamic friction.
MODEL = {"upper": (1.0e6, 0.9, 0.8), "lower": (1.0e6, 1.1, 1.0)}


def _cover(diagram, side):
    plant = diagram.GetSubsystemByName("plant")
    inspector = diagram.GetSubsystemByName("scene_graph").model_inspector()
    (geometry,) = plant.GetCollisionGeometriesForBody(plant.GetBodyByName(f"{side}_pad"))
    return inspector.GetProximityProperties(geometry)


def test_the_scales_multiply_the_models_values():
    text = "pad_contact: {modulus_scale: 2.5, friction_scale: 0.6, resolution_hint: 0.005}"
    scaled = MakeDxGripStation(load_named_station_scenario("hold_sphere", text))
    plain = MakeDxGripStation(load_named_station_scenario("hold_sphere"))
    for side in SIDES:
        modulus, mu_s, mu_d = MODEL[side]
        for diagram, k_E, k_mu, hint in ((plain, 1.0, 1.0, 0.008), (scaled, 2.5, 0.6, 0.005)):
            props = _cover(diagram, side)
            mu = props.GetProperty("material", "coulomb_friction")
            assert props.GetProperty("hydroelastic", "hydroelastic_modulus") == \
                pytest.approx(k_E * modulus)
            assert (mu.static_friction(), mu.dynamic_friction()) == \
                pytest.approx((k_mu * mu_s, k_mu * mu_d))
            assert props.GetProperty("hydroelastic", "resolution_hint") == pytest.approx(hint)
    with pytest.raises(ScenarioError, match="'pad_contact' needs positive finite"):
        load_named_station_scenario("hold_sphere", "pad_contact: {friction_scale: 0}")


def _squeeze(modulus_scale):
    """Each cover's squeeze (m, upper and lower) holding the 5 cm sphere of hold_sphere at its
    5 N: the sphere's radius less its centre's distance from the pad's face.  The sphere's
    mesh is fine (1.5 mm): at the default 6 mm a vertex of the polyhedron is pressed in, a
    cone whose force grows as the cube of the depth (measured: 4x the modulus, 0.63x the
    squeeze)."""
    scenario = load_named_station_scenario(
        "hold_sphere", f"pad_contact: {{modulus_scale: {modulus_scale}}}\nduration: 1.0\n"
                       f"object_resolution_hint: 0.0015")
    diagram = MakeDxGripStation(scenario)
    simulator = make_simulator(diagram, scenario)
    simulator.AdvanceTo(1.0)
    plant = diagram.GetSubsystemByName("plant")
    context = plant.GetMyContextFromRoot(simulator.get_context())
    p_WO = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("object")).translation()
    squeeze = []
    for side in SIDES:
        X_WP = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(f"{side}_pad"))
        squeeze.append(0.025 - float(X_WP.rotation().matrix()[:, 2] @ (p_WO - X_WP.translation())))
    return np.array(squeeze)


@pytest.mark.slow
def test_a_stiffer_cover_is_squeezed_less_as_the_pressure_field_says():
    """A sphere of radius R pressed with F into a cover whose pressure grows as E d / h with
    depth d (h = 3 mm, the cover's depth) sinks by sqrt(F h / (pi E R)): 0.436 mm at 5 N,
    R = 25 mm, E = 1 MPa (measured 0.436), and four times the modulus halves it (measured
    0.52: the field's finite depth)."""
    soft, stiff = _squeeze(1.0), _squeeze(4.0)
    np.testing.assert_allclose(soft, math.sqrt(5.0 * 0.003 / (math.pi * 1e6 * 0.025)),
                               rtol=0.05)
    np.testing.assert_allclose(stiff / soft, 0.5, rtol=0.08)
