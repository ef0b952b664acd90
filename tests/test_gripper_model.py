"""The DxGrip-II model (models/dxgrip2.sdf) in a discrete SAP plant, and its closed-form
kinematics (drake_dxgrip.gripper)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dxgrip.errors import DxGripError
from drake_dxgrip.gripper import (
    ACTUATOR_NAMES,
    DEFAULT_SEPARATION,
    MODEL_URL,
    SIDES,
    AddDxGrip,
    CompleteDxGrip,
    GripperError,
    crank_angles_for,
    crank_rates_for,
    cranks_within_limits,
    desired_state,
    dxgrip_geometry,
    ft_weld_reaction,
    jaw_positions,
    separation_and_offset,
    set_crank_angles,
)
from drake_dxgrip.resources import models_root

SAP = {"time_step": 1e-3, "discrete_contact_approximation": "sap"}

# The design (models/README.md), written out here independently of the code that reads it from
# the model: crank length, pivot x, pivot height (z = ±E), pin-to-pad-axis reach, pin-to-face rise.
L, X_A, E, REACH, RISE = 0.050, 0.040, 0.030, 0.040, 0.030
PAD_RADIUS, COVER, SENSOR_H = 0.022, 0.003, 0.014
Q_MAX = np.radians(75.0)

BODIES = {"flange"} | {f"{s}_{part}" for s in SIDES
                       for part in ("crank", "jaw", "ft_sensor", "pad")}
JOINTS = {f"{s}_{j}": kind for s in SIDES for j, kind in (
    ("crank_joint", "revolute"), ("jaw_joint", "revolute"), ("ft_weld", "weld"),
    ("pad_joint", "revolute"))}

# Upper side frames are the lower side's turned by pi about x_F.
R_F_SIDE = {"upper": RotationMatrix.MakeXRotation(np.pi), "lower": RotationMatrix()}


def pads_by_hand(q_upper, q_lower):
    """Pad-face centres in F from the design numbers (the parallelogram translates the pad on
    a circle of radius L about the pivot)."""
    p_u = np.array([X_A + L * np.cos(q_upper) + REACH, 0.0, E + L * np.sin(q_upper) - RISE])
    p_l = np.array([X_A + L * np.cos(q_lower) + REACH, 0.0, -(E + L * np.sin(q_lower) - RISE)])
    return p_u, p_l


def build(X_WF=None, contact_model=None, sampled=True, extra_sdf=None):
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(**SAP)
    if contact_model is not None:
        config.contact_model = contact_model
    plant, scene_graph = AddMultibodyPlant(config, builder)
    parser = Parser(plant)
    parser.SetStrictParsing()  # a parser warning about the model is an error here
    gripper = AddDxGrip(plant, parser, X_WF)
    extra = parser.AddModelsFromString(extra_sdf, "sdf")[0] if extra_sdf else None
    plant.SetUseSampledOutputPorts(sampled)
    plant.Finalize()
    diagram = builder.Build()
    return plant, scene_graph, diagram, gripper, extra


def jaw_tilt(plant, context, gripper, side):
    """Angle (rad) between the side's jaw frame and its orientation at zero crank angle."""
    X_FJ = plant.CalcRelativeTransform(context, plant.GetFrameByName("flange", gripper),
                                       plant.GetFrameByName(f"{side}_jaw", gripper))
    return R_F_SIDE[side].InvertAndCompose(X_FJ.rotation()).ToAngleAxis().angle()


# --------------------------------------------------------------------------- the model


def test_model_parses_and_finalizes_with_expected_bodies_joints_actuators_constraints():
    X_WF = RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [0.3, -0.1, 0.5])
    plant, _, diagram, gripper, _ = build(X_WF)
    assert plant.GetModelInstanceName(gripper) == "dxgrip2"
    bodies = {plant.get_body(i).name() for i in plant.GetBodyIndices(gripper)}
    assert bodies == BODIES
    joints = {plant.get_joint(i).name(): plant.get_joint(i).type_name()
              for i in plant.GetJointIndices(gripper)}
    assert joints == JOINTS | {"world_welds_to_flange": "weld"}
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(gripper)]
    assert [a.name() for a in actuators] == list(ACTUATOR_NAMES)
    assert [a.joint().name() for a in actuators] == [
        "upper_crank_joint", "lower_crank_joint", "upper_pad_joint", "lower_pad_joint"]
    assert plant.num_actuators() == 4
    for a in actuators:
        assert 0 < a.effort_limit() < 1.0 and a.has_controller()
        if "crank" in a.name():
            assert a.default_gear_ratio() > 1 and a.default_rotor_inertia() > 0
    assert plant.get_desired_state_input_port(gripper).size() == 8
    assert plant.num_constraints() == 2
    for side in SIDES:
        crank = plant.GetJointByName(f"{side}_crank_joint", gripper)
        np.testing.assert_allclose(crank.position_upper_limits(), [Q_MAX])
        np.testing.assert_allclose(crank.position_lower_limits(), [-Q_MAX])
        assert crank.default_damping() > 0
        assert plant.GetJointByName(f"{side}_pad_joint", gripper).position_upper_limits()[0] \
            == np.inf
    context = plant.GetMyContextFromRoot(diagram.CreateDefaultContext())
    X = plant.GetFrameByName("flange", gripper).CalcPoseInWorld(context)
    assert X.IsNearlyEqualTo(X_WF, 1e-12)


def test_model_resolves_through_the_package_map_of_models_root():
    parser = Parser(AddMultibodyPlant(MultibodyPlantConfig(**SAP), DiagramBuilder())[0])
    parser.package_map().AddPackageXml(str(models_root() / "package.xml"))
    assert parser.package_map().ResolveUrl(MODEL_URL) == str(models_root() / "dxgrip2.sdf")


def test_add_dxgrip_refuses_a_plant_without_the_sap_solver():
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.0), DiagramBuilder())
    with pytest.raises(GripperError, match="SAP.*time_step=0.0"):
        AddDxGrip(plant)
    # Lagged is solved by SAP as well, so the constraints are accepted.
    plant, _ = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="lagged"),
        DiagramBuilder())
    AddDxGrip(plant)
    assert plant.num_constraints() == 2


def test_complete_dxgrip_refuses_a_model_completed_already():
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(**SAP), DiagramBuilder())
    gripper = AddDxGrip(plant)
    with pytest.raises(GripperError, match="completed already"):
        CompleteDxGrip(plant, gripper)


def test_default_configuration_is_open_and_parallel():
    plant, _, diagram, gripper, _ = build()
    context = plant.GetMyContextFromRoot(diagram.CreateDefaultContext())
    q = [plant.GetJointByName(f"{s}_crank_joint", gripper).get_angle(context) for s in SIDES]
    separation, offset = separation_and_offset(*q)
    assert separation == pytest.approx(DEFAULT_SEPARATION, abs=1e-12)
    assert offset == pytest.approx(0.0, abs=1e-12)
    for side in SIDES:
        assert jaw_tilt(plant, context, gripper, side) < 1e-12


def test_geometry_read_from_the_model_is_the_design():
    g = dxgrip_geometry()
    assert (g.crank_length, g.pivot_x, g.pivot_height, g.pad_reach, g.pad_rise) == (
        L, X_A, E, REACH, RISE)
    assert (g.pad_radius, g.cover_thickness, g.sensor_height) == (PAD_RADIUS, COVER, SENSOR_H)
    assert (g.crank_lower, g.crank_upper) == pytest.approx((-Q_MAX, Q_MAX), abs=1e-15)
    assert g.closed_separation == 0.0
    assert 0.080 <= g.max_separation <= 0.100  # the paper's light-duty gripper


def test_inertias_are_physical_and_match_the_geometry():
    plant, _, diagram, gripper, _ = build()
    context = plant.GetMyContextFromRoot(diagram.CreateDefaultContext())
    total = 0.0
    for i in plant.GetBodyIndices(gripper):
        body = plant.get_body(i)
        M = body.CalcSpatialInertiaInBodyFrame(context)
        assert M.IsPhysicallyValid(), body.name()
        total += M.get_mass()
    assert 0.5 < total < 1.5  # kg: a light-duty gripper
    # The pads are solid disks of the collision radius: I_zz = m r^2 / 2 about their axes.
    for side in SIDES:
        M = plant.GetBodyByName(f"{side}_pad", gripper).CalcSpatialInertiaInBodyFrame(context)
        I_zz = M.Shift(M.get_com()).CalcRotationalInertia().get_moments()[2]
        assert I_zz == pytest.approx(0.5 * M.get_mass() * PAD_RADIUS**2, rel=0.01), side


# --------------------------------------------------------------------------- the parallelogram

CRANK_TARGETS = [(0.30, 0.50), (1.00, -0.40), (-0.20, 1.20), (1.25, 1.25), (0.0, 0.7)]


def test_parallelogram_keeps_jaws_parallel_on_the_closed_form_circle():
    # Under gravity, the PD-held cranks swing to each target in turn; once settled the jaws
    # must still be parallel to the flange and the pads where the closed form puts them.
    plant, _, diagram, gripper, _ = build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    simulator = Simulator(diagram, context)
    port = plant.get_desired_state_input_port(gripper)
    for q_upper, q_lower in CRANK_TARGETS:
        port.FixValue(plant_context, desired_state(q_upper, q_lower))
        simulator.AdvanceTo(context.get_time() + 0.4)
        q = {s: plant.GetJointByName(f"{s}_crank_joint", gripper).get_angle(plant_context)
             for s in SIDES}
        # The cranks got there (a gravity sag of a few mrad is the servo's stiffness).
        assert q["upper"] == pytest.approx(q_upper, abs=0.01)
        assert q["lower"] == pytest.approx(q_lower, abs=0.01)
        closed_form = dict(zip(SIDES, jaw_positions(q["upper"], q["lower"])))
        by_hand = dict(zip(SIDES, pads_by_hand(q["upper"], q["lower"])))
        for side in SIDES:
            assert jaw_tilt(plant, plant_context, gripper, side) < 1e-6
            p_FP = plant.CalcRelativeTransform(
                plant_context, plant.GetFrameByName("flange", gripper),
                plant.GetFrameByName(f"{side}_pad", gripper)).translation()
            np.testing.assert_allclose(p_FP, closed_form[side], atol=1e-6)
            np.testing.assert_allclose(p_FP, by_hand[side], atol=1e-6)


def test_without_the_coupler_the_jaws_tilt():
    # The negative control for the test above: the bare SDFormat tree, cranks locked, jaws on
    # their free pins, falls out of parallel under gravity.
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(**SAP), builder)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(models_root() / "package.xml"))
    (gripper,) = parser.AddModelsFromUrl(MODEL_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("flange", gripper))
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    set_crank_angles(plant, plant_context, gripper, 0.5, 0.5)
    for side in SIDES:
        plant.GetJointByName(f"{side}_crank_joint", gripper).Lock(plant_context)
    Simulator(diagram, context).AdvanceTo(0.1)
    assert jaw_tilt(plant, plant_context, gripper, "lower") > 0.01


# --------------------------------------------------------------------------- kinematics


def test_jaw_positions_is_the_closed_form_and_vectorises():
    rng = np.random.default_rng(7)
    q = rng.uniform(-Q_MAX, Q_MAX, size=(50, 2))
    p_u, p_l = jaw_positions(q[:, 0], q[:, 1])
    assert p_u.shape == p_l.shape == (50, 3)
    for k in range(len(q)):
        expected_u, expected_l = pads_by_hand(*q[k])
        np.testing.assert_allclose(p_u[k], expected_u, atol=1e-15)
        np.testing.assert_allclose(p_l[k], expected_l, atol=1e-15)
    # Both cranks at zero: pads touching at the pad axis.
    p_u, p_l = jaw_positions(0.0, 0.0)
    np.testing.assert_allclose(p_u, p_l, atol=1e-15)
    np.testing.assert_allclose(p_u, [X_A + L + REACH, 0, 0], atol=1e-15)


def test_crank_angles_for_inverts_jaw_positions():
    rng = np.random.default_rng(11)
    for q_upper, q_lower in rng.uniform(-Q_MAX, Q_MAX, size=(200, 2)):
        separation, offset = separation_and_offset(q_upper, q_lower)
        q = crank_angles_for(separation, offset)
        np.testing.assert_allclose(q, (q_upper, q_lower), atol=1e-10)
    # And the other way round, on the paper's kind of grasp (40 mm object, 20 mm offset).
    q_upper, q_lower = crank_angles_for(0.040, 0.020)
    assert separation_and_offset(q_upper, q_lower) == pytest.approx((0.040, 0.020), abs=1e-14)
    assert crank_angles_for(0.0, 0.0) == pytest.approx((0.0, 0.0), abs=1e-15)


@pytest.mark.parametrize(("separation", "offset", "numbers"), [
    (0.200, 0.0, ["200.00 mm", "100.00 mm"]),           # beyond 2 L from the closed pose
    (0.099, 0.0, ["81.9 deg", "[-75.0, 75.0] deg"]),    # wider than the crank limits allow
    (0.030, 0.040, ["-23.1 deg", "83.1 deg"]),          # offset too large for the separation
])
def test_crank_angles_for_out_of_reach_raises_with_numbers(separation, offset, numbers):
    with pytest.raises(GripperError) as info:
        crank_angles_for(separation, offset)
    assert isinstance(info.value, DxGripError) and isinstance(info.value, ValueError)
    for number in numbers:
        assert number in str(info.value)



def test_crank_angles_beyond_the_joint_range_on_request_still_solve_the_linkage():
    with pytest.raises(GripperError):
        crank_angles_for(0.030, 0.040)
    q_upper, q_lower = crank_angles_for(0.030, 0.040, within_limits=False)
    assert np.degrees([q_upper, q_lower]) == pytest.approx([-23.1, 83.1], abs=0.05)
    assert separation_and_offset(q_upper, q_lower) == pytest.approx((0.030, 0.040), abs=1e-14)
    assert not cranks_within_limits(q_upper, q_lower)
    assert cranks_within_limits(*crank_angles_for(0.040, 0.020))
    with pytest.raises(GripperError, match="twice the crank length"):  # no linkage solution
        crank_angles_for(0.200, 0.0, within_limits=False)

def test_crank_rates_for_are_the_derivative_of_the_linkage():
    # Against central differences of crank_angles_for along the commanded rates, on grasps
    # across the range, and back through separation_and_offset's differences.
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(50):
        separation, offset = rng.uniform(0.02, 0.07), rng.uniform(-0.03, 0.03)
        try:
            crank_angles_for(separation, offset)
        except GripperError:
            continue
        s_dot, d_dot = rng.normal(0.0, 0.05, 2)
        rates = crank_rates_for(separation, offset, s_dot, d_dot)
        fd = (np.subtract(crank_angles_for(separation + h * s_dot, offset + h * d_dot),
                          crank_angles_for(separation - h * s_dot, offset - h * d_dot))
              / (2 * h))
        np.testing.assert_allclose(rates, fd, atol=1e-6 * max(1.0, np.abs(fd).max()))
        q = np.array(crank_angles_for(separation, offset))
        back = (np.subtract(separation_and_offset(*(q + h * np.array(rates))),
                            separation_and_offset(*(q - h * np.array(rates)))) / (2 * h))
        np.testing.assert_allclose(back, (s_dot, d_dot), atol=1e-8)
    with pytest.raises(GripperError, match="jaws are closed"):
        crank_rates_for(dxgrip_geometry().closed_separation, 0.0, 0.0, 0.01)


def test_the_jaw_command_feeds_the_offset_rate_forward_to_the_cranks():
    from drake_dxgrip.systems.jaw_command import JawCommand

    jaw = JawCommand()
    context = jaw.CreateDefaultContext()
    jaw.GetInputPort("separation").FixValue(context, [0.044])
    jaw.GetInputPort("offset").FixValue(context, [0.012])
    jaw.GetInputPort("pad_angles").FixValue(context, [0.3, -0.2])
    jaw.GetInputPort("pad_rates").FixValue(context, [1.5, -2.0])
    q = crank_angles_for(0.044, 0.012)
    held = jaw.GetOutputPort("desired_state").Eval(context)
    np.testing.assert_array_equal(held, [*q, -0.3, -0.2, 0.0, 0.0, -1.5, -2.0])
    jaw.GetInputPort("offset_rate").FixValue(context, [0.02])
    moving = jaw.GetOutputPort("desired_state").Eval(context)
    np.testing.assert_array_equal(moving[:4], held[:4])
    np.testing.assert_allclose(moving[4:6], crank_rates_for(0.044, 0.012, 0.0, 0.02),
                               rtol=1e-15)
    assert np.abs(moving[4:6]).min() > 0.1  # rad/s: the cranks turn opposite ways


# --------------------------------------------------------------------------- contact and sensing

BALL_RADIUS, BALL_MASS = 0.015, 0.05
_I = 0.4 * BALL_MASS * BALL_RADIUS**2
BALL_SDF = f"""<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="ball"><link name="ball">
    <inertial><mass>{BALL_MASS}</mass><inertia><ixx>{_I}</ixx><iyy>{_I}</iyy><izz>{_I}</izz>
      <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
    <collision name="ball"><geometry><sphere><radius>{BALL_RADIUS}</radius></sphere></geometry>
      <drake:proximity_properties>
        <drake:rigid_hydroelastic/><drake:mesh_resolution_hint>0.001</drake:mesh_resolution_hint>
        <drake:relaxation_time>0</drake:relaxation_time><drake:mu_dynamic>0.5</drake:mu_dynamic>
      </drake:proximity_properties></collision>
  </link></model>
</sdf>"""


def test_ball_rests_on_the_lower_pad_and_the_ft_weld_balances_its_weight():
    plant, _, diagram, gripper, _ = build(contact_model="hydroelastic", sampled=False,
                                          extra_sdf=BALL_SDF)
    ball = plant.GetBodyByName("ball")
    q_open = crank_angles_for(DEFAULT_SEPARATION, 0.0)
    _, p_FPl = jaw_positions(*q_open)
    p_PC = np.array([0.006, 0.004, 0.0])  # where the ball will touch, in the lower pad frame
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetFreeBodyPose(plant_context, ball,
                          RigidTransform(p_FPl + p_PC + [0, 0, BALL_RADIUS + 0.002]))
    plant.get_desired_state_input_port(gripper).FixValue(plant_context, desired_state(*q_open))
    Simulator(diagram, context).AdvanceTo(0.5)

    # At rest, in hydroelastic contact with the pad, about where it was dropped.
    assert np.linalg.norm(ball.EvalSpatialVelocityInWorld(plant_context).translational()) < 1e-4
    contacts = plant.get_contact_results_output_port().Eval(plant_context)
    assert contacts.num_hydroelastic_contacts() == 1 and contacts.num_point_pair_contacts() == 0
    X_WP = plant.GetFrameByName("lower_pad", gripper).CalcPoseInWorld(plant_context)
    p_PBall = X_WP.inverse() @ ball.EvalPoseInWorld(plant_context).translation()
    np.testing.assert_allclose(p_PBall[:2], p_PC[:2], atol=2e-4)
    assert -1e-3 < p_PBall[2] - BALL_RADIUS < 0

    # The weld carries the ball and the sensor's tool side with the pad: subtract their weight
    # (the tare) and what remains is the ball's weight, straight down through the contact.
    sensor = plant.GetBodyByName("lower_ft_sensor", gripper)
    pad = plant.GetBodyByName("lower_pad", gripper)
    g = 9.81
    tare_W = np.array([0, 0, (sensor.default_mass() + pad.default_mass()) * g])
    F_S = ft_weld_reaction(plant, plant_context, gripper, "lower")
    R_WS = sensor.EvalPoseInWorld(plant_context).rotation()
    f_W = R_WS @ F_S.translational() - tare_W
    np.testing.assert_allclose(f_W, [0, 0, BALL_MASS * g], atol=0.01 * BALL_MASS * g)
    # Intrinsic tactile sensing (MATH.md §4) from the contact wrench on the pad at the sensor
    # origin (the tare's line of action is the pad axis, so it has no moment there).
    f = -(F_S.translational() - R_WS.inverse() @ tare_W)
    m = -F_S.rotational()
    h = dxgrip_geometry().sensor_height
    c = np.array([(h * f[0] - m[1]) / f[2], (m[0] + h * f[1]) / f[2]])
    np.testing.assert_allclose(c, p_PBall[:2], atol=2e-4)


def test_ft_weld_reaction_rejects_an_unknown_side():
    plant, _, diagram, gripper, _ = build()
    context = plant.GetMyContextFromRoot(diagram.CreateDefaultContext())
    with pytest.raises(GripperError, match="middle"):
        ft_weld_reaction(plant, context, gripper, "middle")
