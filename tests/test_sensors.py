"""Force/torque and intrinsic tactile sensing against Drake's own contact results."""

import numpy as np
import pytest
from pydrake.geometry import AddCompliantHydroelasticProperties, Box, ProximityProperties
from pydrake.geometry import Sphere as SphereShape
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dxgrip.systems.sensors import (
    ForceTorqueSensor,
    IntrinsicTactileSensor,
    SensorError,
    tactile_from_wrench,
)

PAD_H = 0.01  # pad thickness: its top surface is at z = PAD_H in the sensor frame S
PAD_MASS = 0.02
SENSOR_MASS = 0.01
BALL_R, BALL_MASS = 0.02, 0.1
G = 9.81


def compliant(modulus, mu=1.0, hint=None):
    props = ProximityProperties()
    AddCompliantHydroelasticProperties(hint if hint else 0.005, modulus, props)
    props.AddProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
    props.AddProperty("material", "hunt_crossley_dissipation", 5.0)
    return props


def build(ball_xy, *, tilt=0.0, noise_std=0.0, seed=0, contact="hydroelastic"):
    """World -> weld -> sensor body S -> weld -> pad (box, top at z = PAD_H); a ball on it."""
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap",
                                  contact_model=contact)
    plant, scene_graph = AddMultibodyPlant(config, builder)
    inertia = SpatialInertia.SolidBoxWithMass(SENSOR_MASS, 0.02, 0.02, 0.005)
    sensor = plant.AddRigidBody("sensor", inertia)
    X_WS = RigidTransform(RollPitchYaw(tilt, 0.0, 0.0), [0.0, 0.0, 0.1])
    plant.WeldFrames(plant.world_frame(), sensor.body_frame(), X_WS)
    pad = plant.AddRigidBody("pad", SpatialInertia.SolidBoxWithMass(PAD_MASS, 0.06, 0.06, PAD_H))
    weld = plant.WeldFrames(sensor.body_frame(), pad.body_frame(),
                            RigidTransform([0, 0, PAD_H / 2]))
    plant.RegisterCollisionGeometry(pad, RigidTransform(), Box(0.06, 0.06, PAD_H), "pad",
                                    compliant(2e5))
    ball = plant.AddRigidBody("ball", SpatialInertia(
        BALL_MASS, np.zeros(3), UnitInertia.SolidSphere(BALL_R)))
    plant.RegisterCollisionGeometry(ball, RigidTransform(), SphereShape(BALL_R), "ball",
                                    compliant(5e6))
    plant.SetUseSampledOutputPorts(False)
    plant.Finalize()
    # The weld that holds the pad to the sensor: its child is the pad, not the sensor; the
    # sensor body's own weld to the world is the one whose child is S.
    world_weld = [j for j in (plant.get_joint(i) for i in plant.GetJointIndices())
                  if j.type_name() == "weld" and j.child_body().index() == sensor.index()][0]
    # Tare: the weld carries the weight of the sensor body and the pad; subtract their static
    # wrench at S (sensor centre at S's origin, pad centre at (0, 0, PAD_H / 2)), in S.
    g_S = X_WS.rotation().inverse() @ np.array([0.0, 0.0, -G])
    weight = np.zeros(6)
    for m, p_S in ((SENSOR_MASS, np.zeros(3)), (PAD_MASS, np.array([0, 0, PAD_H / 2]))):
        weight += np.concatenate([np.cross(p_S, m * g_S), m * g_S])
    bias = -weight
    ft = builder.AddSystem(ForceTorqueSensor(plant, world_weld, bias=bias,
                                             noise_std=noise_std, seed=seed))
    builder.Connect(plant.get_reaction_forces_output_port(),
                    ft.get_reaction_forces_input_port())
    tactile = builder.AddSystem(IntrinsicTactileSensor(pad_height=PAD_H))
    builder.Connect(ft.get_wrench_output_port(), tactile.get_wrench_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    p_SB = np.array([ball_xy[0], ball_xy[1], PAD_H + BALL_R - 0.0002])
    plant.SetFreeBodyPose(plant_context, ball, X_WS @ RigidTransform(p_SB))
    return diagram, context, plant, ft, tactile, X_WS, weld


@pytest.mark.parametrize("ball_xy", [(0.0, 0.0), (0.012, -0.008), (-0.015, 0.01)])
def test_tactile_centroid_matches_the_hydroelastic_contact_centroid(ball_xy):
    diagram, context, plant, ft, tactile, X_WS, _ = build(ball_xy)
    Simulator(diagram, context).AdvanceTo(0.4)
    results = plant.get_contact_results_output_port().Eval(
        plant.GetMyContextFromRoot(context))
    assert results.num_hydroelastic_contacts() == 1
    info = results.hydroelastic_contact_info(0)
    p_WC = info.contact_surface().centroid()
    p_SC = X_WS.inverse() @ p_WC
    c = tactile.centroid_port.Eval(tactile.GetMyContextFromRoot(context))
    assert np.linalg.norm(c[:2] - p_SC[:2]) < 1e-3
    # The sensor carries the ball's weight (the pad's is tared), pushing down on it.
    wrench = ft.get_wrench_output_port().Eval(ft.GetMyContextFromRoot(context))
    assert wrench[5] == pytest.approx(-BALL_MASS * G, rel=0.02)
    assert np.allclose(wrench[3:5], 0.0, atol=0.01 * BALL_MASS * G)
    normal = tactile.normal_force_port.Eval(tactile.GetMyContextFromRoot(context))[0]
    assert normal == pytest.approx(BALL_MASS * G, rel=0.02)
    assert tactile.in_contact_port.Eval(tactile.GetMyContextFromRoot(context))[0] == 1.0


def test_tilted_sensor_reads_the_contact_wrench_in_its_own_frame():
    # On a tilted pad the ball rolls: the reading must follow the contact wrench that Drake
    # applies to the pad, moved to S and expressed in S, at every instant.
    diagram, context, plant, ft, tactile, X_WS, _ = build((0.005, 0.0), tilt=0.3)
    sim = Simulator(diagram, context)
    pad_ids = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("pad"))
    for t in (0.05, 0.1, 0.15):
        sim.AdvanceTo(t)
        results = plant.get_contact_results_output_port().Eval(
            plant.GetMyContextFromRoot(context))
        info = results.hydroelastic_contact_info(0)
        sign = 1.0 if info.contact_surface().id_M() in pad_ids else -1.0
        F = info.F_Ac_W()  # on the body of geometry M, at the surface centroid
        f_W = sign * F.translational()
        m_W = sign * F.rotational() + np.cross(
            info.contact_surface().centroid() - X_WS.translation(), f_W)
        R_SW = X_WS.rotation().inverse().matrix()
        expected = np.concatenate([R_SW @ m_W, R_SW @ f_W])
        wrench = ft.get_wrench_output_port().Eval(ft.GetMyContextFromRoot(context))
        assert np.allclose(wrench, expected, atol=2e-3 * BALL_MASS * G), (t, wrench, expected)


def test_noise_is_seeded_and_has_the_requested_spread():
    def readings(seed):
        diagram, context, _, ft, *_ = build((0.0, 0.0), noise_std=0.05, seed=seed)
        sim = Simulator(diagram, context)
        out = []
        for k in range(1, 301):
            sim.AdvanceTo(0.1 + 1e-3 * k)
            out.append(ft.get_wrench_output_port().Eval(ft.GetMyContextFromRoot(context)))
        return np.array(out)

    a, b, c = readings(1), readings(1), readings(2)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    assert np.std(a[:, 0] - c[:, 0]) == pytest.approx(0.05 * np.sqrt(2), rel=0.2)


def test_tactile_formulas_on_a_known_wrench():
    h, c, f = 0.01, np.array([0.012, -0.007, 0.01]), np.array([0.3, -0.2, -2.0])
    tau_n = 0.004
    m = np.cross(c, f) + np.array([0, 0, tau_n])
    out = tactile_from_wrench(np.concatenate([m, f]), h)
    assert np.allclose(out["centroid_S"], c)
    assert out["torsion"] == pytest.approx(tau_n)
    assert out["normal_force"] == pytest.approx(2.0)
    assert tactile_from_wrench(np.zeros(6), h)["centroid_S"] is None


def test_bad_sensor_configuration():
    diagram, context, plant, ft, tactile, X_WS, pad_weld = build((0.0, 0.0))
    revolute = [j for j in (plant.get_joint(i) for i in plant.GetJointIndices())
                if j.type_name() != "weld"]
    with pytest.raises(SensorError, match="noise_std"):
        ForceTorqueSensor(plant, pad_weld, noise_std=-1.0)
    with pytest.raises(SensorError, match="min_normal_force"):
        IntrinsicTactileSensor(0.01, min_normal_force=0.0)
    if revolute:
        with pytest.raises(SensorError, match="not a weld"):
            ForceTorqueSensor(plant, revolute[0])
