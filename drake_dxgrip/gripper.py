"""The DxGrip-II gripper (paper §V, MATH.md §4) in a MultibodyPlant, and its jaw kinematics.

The model is ``models/dxgrip2.sdf`` (``package://drake_dxgrip/dxgrip2.sdf``). Each jaw hangs from
its crank by a pin joint; SDFormat describes trees only, so :func:`AddDxGrip` closes each twin
four-bar (parallelogram) loop with a coupler constraint ``q_jaw = -q_crank``, which keeps the jaw
parallel to the flange. Coupler constraints need a discrete plant with the SAP solver
(``MultibodyPlantConfig(time_step=..., discrete_contact_approximation="sap")``; ``"lagged"`` and
``"similar"`` use SAP too).

Frames (monogram notation): ``F`` the flange (the model frame; +x towards the jaws, +y along the
crank axes, +z the jaw normal), ``A`` a crank pivot, ``B`` a jaw pin, ``S`` a force/torque
sensor's measurement frame, ``P`` a pad (origin at the centre of its contact face, +z along its
outward normal). Crank angles are measured so that a positive angle opens the gripper on both
sides; at zero the cranks point along +x and the pads touch.

Closed-form kinematics (``L`` the crank length; see :class:`DxGripGeometry`)::

    x_P = x_A + L cos q + reach            (both sides)
    z_P = +(e + L sin q - rise)             (upper)
    z_P = -(e + L sin q - rise)             (lower)
    separation = z_Pu - z_Pl = s0 + L (sin q_u + sin q_l),   s0 = 2 (e - rise)
    offset     = x_Pu - x_Pl = L (cos q_u - cos q_l)

Units are SI (m, rad, N, N m) throughout.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Cylinder, Role, SceneGraph
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import DiscreteContactSolver, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, PdControllerGains

from drake_dxgrip.errors import GripperError
from drake_dxgrip.resources import models_root

__all__ = [
    "ACTUATOR_NAMES",
    "DEFAULT_SEPARATION",
    "MODEL_URL",
    "PACKAGE_NAME",
    "SIDES",
    "DxGripGeometry",
    "GripperError",
    "AddDxGrip",
    "CompleteDxGrip",
    "crank_angles_for",
    "crank_rates_for",
    "desired_state",
    "dxgrip_geometry",
    "ft_weld_reaction",
    "jaw_positions",
    "separation_and_offset",
    "set_crank_angles",
]

PACKAGE_NAME = "drake_dxgrip"
"""The package that ``models/package.xml`` declares."""

MODEL_URL = f"package://{PACKAGE_NAME}/dxgrip2.sdf"
"""Where the gripper model is found once the package is registered."""

SIDES = ("upper", "lower")
"""The two jaws; every per-side name in the model is ``f"{side}_..."``."""

ACTUATOR_NAMES = ("upper_crank_motor", "lower_crank_motor", "upper_pad_motor", "lower_pad_motor")
"""The gripper's actuators, in the order of its actuation and desired-state vectors."""

DEFAULT_SEPARATION = 0.060
"""Pad separation (m) of the default configuration that :func:`AddDxGrip` sets: open, no
offset, clear of a 50 mm object."""

_MOTOR_JOINTS = {
    "upper_crank_motor": "upper_crank_joint",
    "lower_crank_motor": "lower_crank_joint",
    "upper_pad_motor": "upper_pad_joint",
    "lower_pad_motor": "lower_pad_joint",
}
_TOL = 1e-9  # m or rad: how exactly the model must have the structure the closed form assumes




@dataclass(frozen=True)
class DxGripGeometry:
    """The DxGrip-II dimensions the closed-form kinematics need (m, rad).

    Read from the model file by :func:`dxgrip_geometry`; the model is the one source of them.
    Both sides are identical up to the mirror ``z -> -z`` (the upper side is the lower one turned
    by pi about ``x_F``).

    Attributes
    ----------
    crank_length : float
        ``L``: crank pivot ``A`` to jaw pin ``B``.
    pivot_x : float
        ``x_A``: the pivots' distance from the mounting face along ``x_F``.
    pivot_height : float
        ``e``: the pivots sit at ``z_F = +e`` (upper) and ``-e`` (lower).
    pad_reach : float
        From the jaw pin to the pad axis, along ``x_F``.
    pad_rise : float
        From the jaw pin to the pad's contact face, towards the object.
    pad_radius : float
        Radius of the pad disk (its compliant cover).
    cover_thickness : float
        Depth of the rubber cover, at which its hydroelastic pressure reaches the modulus.
    sensor_height : float
        ``h`` of MATH.md §4: the pad face's height above the sensor frame's origin.
    crank_lower : float
        Lower limit of the crank angles (rad).
    crank_upper : float
        Upper limit of the crank angles (rad).
    pad_modulus : float
        The covers' hydroelastic modulus (Pa): the pressure at ``cover_thickness`` deep.
    """

    crank_length: float
    pivot_x: float
    pivot_height: float
    pad_reach: float
    pad_rise: float
    pad_radius: float
    cover_thickness: float
    sensor_height: float
    crank_lower: float
    crank_upper: float
    pad_modulus: float

    @property
    def closed_separation(self) -> float:
        """``s0``: pad separation (m) with both cranks at zero (0 for the DxGrip-II: closed)."""
        return 2.0 * (self.pivot_height - self.pad_rise)

    @property
    def max_separation(self) -> float:
        """Widest pad separation (m): both cranks at their upper limit, no offset."""
        return self.closed_separation + 2.0 * self.crank_length * np.sin(self.crank_upper)


# --------------------------------------------------------------------------- model in a plant


def AddDxGrip(
    plant: MultibodyPlant,
    parser: Parser | None = None,
    X_WF: RigidTransform | None = None,
) -> ModelInstanceIndex:
    """Add the DxGrip-II to ``plant``, with its flange welded to the world at ``X_WF``.

    Registers the package ``drake_dxgrip`` (``models_root()``) with the parser's package map if
    it is not there yet, loads ``package://drake_dxgrip/dxgrip2.sdf``, welds the ``flange``
    frame, and calls :func:`CompleteDxGrip` (coupler constraints closing the parallelograms,
    actuator names, default configuration).

    Parameters
    ----------
    plant : MultibodyPlant
        Not yet finalized; discrete, with the SAP solver (``discrete_contact_approximation``
        ``"sap"``, ``"lagged"`` or ``"similar"``).
    parser : Parser, optional
        A parser of ``plant`` (e.g. one that already holds the scenario's packages); a new one
        if omitted.
    X_WF : RigidTransform, optional
        Pose of the flange frame F in the world; identity if omitted (jaw planes horizontal,
        lower pad facing up).

    Returns
    -------
    ModelInstanceIndex
        The gripper's model instance (named ``dxgrip2`` unless the parser renames it).

    Raises
    ------
    GripperError
        If ``plant`` is finalized, continuous, or not solved by SAP, or ``parser`` belongs to
        another plant.
    """
    _require_sap(plant)
    if parser is None:
        parser = Parser(plant)
    elif parser.plant() is not plant:
        raise GripperError("the parser given to AddDxGrip belongs to another plant; pass a "
                           "Parser(plant) of the plant the gripper goes into")
    package_map = parser.package_map()
    if not package_map.Contains(PACKAGE_NAME):
        package_map.AddPackageXml(str(models_root() / "package.xml"))
    (model_instance,) = parser.AddModelsFromUrl(MODEL_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("flange", model_instance),
                     RigidTransform() if X_WF is None else X_WF)
    CompleteDxGrip(plant, model_instance)
    return model_instance


def CompleteDxGrip(plant: MultibodyPlant, model_instance: ModelInstanceIndex) -> dict:
    """Add to a parsed ``dxgrip2`` model what SDFormat cannot say.

    :func:`AddDxGrip` calls this; call it yourself after loading ``dxgrip2.sdf`` another way
    (e.g. model directives), before ``Finalize()``. It

    - closes each parallelogram with ``plant.AddCouplerConstraint(s_jaw_joint, s_crank_joint,
      gear_ratio=-1)``, i.e. ``q_jaw = -q_crank``;
    - renames the actuators: Drake's SDFormat parser creates one per joint with a non-zero
      ``<effort>`` limit and names it after the joint; they are re-created, with the same
      effort limit, rotor inertia, gear ratio and PD gains, as :data:`ACTUATOR_NAMES` in that
      order;
    - sets the default configuration: open to :data:`DEFAULT_SEPARATION`, no offset, pads at 0.

    Parameters
    ----------
    plant : MultibodyPlant
        Not yet finalized, discrete, solved by SAP.
    model_instance : ModelInstanceIndex
        The parsed ``dxgrip2`` model.

    Returns
    -------
    dict
        ``{side: MultibodyConstraintId}`` of the two coupler constraints.

    Raises
    ------
    GripperError
        If the plant is unsuitable (see :func:`AddDxGrip`) or the model was completed already.
    """
    _require_sap(plant)
    for name in ACTUATOR_NAMES:
        if plant.HasJointActuatorNamed(name, model_instance):
            raise GripperError(f"the DxGrip-II model instance "
                               f"{plant.GetModelInstanceName(model_instance)!r} was completed "
                               f"already (it has the actuator {name!r})")
    parsed = []
    for name in ACTUATOR_NAMES:
        joint = plant.GetJointByName(_MOTOR_JOINTS[name], model_instance)
        actuator = plant.GetJointActuatorByName(joint.name(), model_instance)
        parsed.append((name, joint, actuator.effort_limit(), actuator.default_rotor_inertia(),
                       actuator.default_gear_ratio(),
                       actuator.get_controller_gains() if actuator.has_controller() else None))
        plant.RemoveJointActuator(actuator)
    for name, joint, effort, rotor_inertia, gear_ratio, gains in parsed:
        actuator = plant.AddJointActuator(name, joint, effort)
        actuator.set_default_rotor_inertia(rotor_inertia)
        actuator.set_default_gear_ratio(gear_ratio)
        if gains is not None:
            actuator.set_controller_gains(PdControllerGains(p=gains.p, d=gains.d))
    constraints = {}
    for side in SIDES:
        constraints[side] = plant.AddCouplerConstraint(
            joint0=plant.GetJointByName(f"{side}_jaw_joint", model_instance),
            joint1=plant.GetJointByName(f"{side}_crank_joint", model_instance),
            gear_ratio=-1.0, offset=0.0)
    q_upper, q_lower = crank_angles_for(DEFAULT_SEPARATION, 0.0)
    for side, q in zip(SIDES, (q_upper, q_lower)):
        plant.GetJointByName(f"{side}_crank_joint", model_instance).set_default_angle(q)
        plant.GetJointByName(f"{side}_jaw_joint", model_instance).set_default_angle(-q)
    return constraints


def set_crank_angles(plant: MultibodyPlant, plant_context, model_instance: ModelInstanceIndex,
                     q_upper: float, q_lower: float) -> None:
    """Set both cranks in ``plant_context`` and their jaws consistently (``q_jaw = -q_crank``),
    with zero joint velocities; the pads are left as they are.

    Parameters
    ----------
    plant : MultibodyPlant
    plant_context : Context
        The plant's context.
    model_instance : ModelInstanceIndex
        The gripper.
    q_upper, q_lower : float
        Crank angles (rad), positive opening.
    """
    for side, q in zip(SIDES, (q_upper, q_lower)):
        crank = plant.GetJointByName(f"{side}_crank_joint", model_instance)
        jaw = plant.GetJointByName(f"{side}_jaw_joint", model_instance)
        crank.set_angle(plant_context, q)
        jaw.set_angle(plant_context, -q)
        crank.set_angular_rate(plant_context, 0.0)
        jaw.set_angular_rate(plant_context, 0.0)


def desired_state(q_upper: float, q_lower: float, pad_upper: float = 0.0,
                  pad_lower: float = 0.0) -> np.ndarray:
    """The gripper's desired-state input (``plant.get_desired_state_input_port(model)``) that
    holds the cranks and pads still at the given angles.

    Parameters
    ----------
    q_upper, q_lower : float
        Crank angles (rad).
    pad_upper, pad_lower : float
        Pad angles (rad) about each pad's outward normal (the pad joint axis, +z of the
        sensor and pad frames).

    Returns
    -------
    (8,) float
        ``[q_d; v_d]`` in the order of :data:`ACTUATOR_NAMES`, velocities zero.
    """
    return np.array([q_upper, q_lower, pad_upper, pad_lower, 0.0, 0.0, 0.0, 0.0])


def ft_weld_reaction(plant: MultibodyPlant, plant_context, model_instance: ModelInstanceIndex,
                     side: str) -> SpatialForce:
    """The wrench that the jaw applies on the ``side`` force/torque sensor (the reaction of
    ``{side}_ft_weld``): the spatial force ``F_SSo_S`` on the sensor's tool side, at the origin
    of its measurement frame S, expressed in S (N, N m).

    It carries the load of everything above the flexures: the sensor's tool side and the pad
    (their weight, a constant tare for a fixed orientation) and the contact on the pad. With the
    default sampled output ports it is zero until the plant has taken a step.

    Parameters
    ----------
    plant : MultibodyPlant
        Finalized.
    plant_context : Context
    model_instance : ModelInstanceIndex
    side : {"upper", "lower"}

    Returns
    -------
    SpatialForce
    """
    if side not in SIDES:
        raise GripperError(f"no gripper side {side!r}; the sides are {SIDES}")
    joint = plant.GetJointByName(f"{side}_ft_weld", model_instance)
    reactions = plant.get_reaction_forces_output_port().Eval(plant_context)
    return reactions[int(joint.index())]


def _require_sap(plant: MultibodyPlant) -> None:
    if plant.is_finalized():
        raise GripperError("the plant is finalized; add the DxGrip-II before plant.Finalize()")
    if plant.time_step() <= 0 or plant.get_discrete_contact_solver() != DiscreteContactSolver.kSap:
        raise GripperError(
            "the DxGrip-II closes its parallelogram linkages with coupler constraints, which "
            "only a discrete MultibodyPlant solved by SAP supports; build the plant with "
            "MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation='sap') (or "
            f"'lagged'/'similar'); this one has time_step={plant.time_step()}")


# --------------------------------------------------------------------------- geometry


@functools.cache
def dxgrip_geometry() -> DxGripGeometry:
    """The dimensions of the shipped ``dxgrip2.sdf`` (read once, then cached).

    Returns
    -------
    DxGripGeometry

    Raises
    ------
    GripperError
        If the model lacks the structure the closed-form kinematics assume (pivots on
        ``z_F = ±e`` with the crank axes along ``∓y_F``, cranks along ``+x_F`` at zero, jaws and
        pads parallel to F, the two sides mirror images).
    """
    plant = MultibodyPlant(0.0)
    scene_graph = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(models_root() / "package.xml"))
    (model,) = parser.AddModelsFromUrl(MODEL_URL)
    plant.Finalize()
    context = plant.CreateDefaultContext()  # every joint at zero
    inspector = scene_graph.model_inspector()

    def pose(frame_a, frame_b) -> RigidTransform:
        return plant.CalcRelativeTransform(context, frame_a, frame_b)

    sides = {}
    flange = plant.GetFrameByName("flange", model)
    for side, up in zip(SIDES, (1.0, -1.0)):
        crank = plant.GetJointByName(f"{side}_crank_joint", model)
        jaw = plant.GetJointByName(f"{side}_jaw_joint", model)
        pad = plant.GetBodyByName(f"{side}_pad", model)
        sensor = plant.GetBodyByName(f"{side}_ft_sensor", model)
        X_FA = pose(flange, crank.frame_on_child())
        axis_F = X_FA.rotation() @ crank.revolute_axis()
        p_AB = pose(crank.frame_on_child(), jaw.frame_on_child()).translation()
        X_AP = pose(crank.frame_on_child(), pad.body_frame())
        p_BP = X_AP.translation() - p_AB
        R_FA_expected = RotationMatrix.MakeXRotation(np.pi if side == "upper" else 0.0)
        checks = {
            "crank frame orientation":
                X_FA.rotation().InvertAndCompose(R_FA_expected).IsNearlyIdentity(_TOL),
            "crank axis along -y (upper) or +y (lower)":
                np.allclose(axis_F, [0, -up, 0], atol=_TOL),
            "jaw axis parallel to the crank axis":
                np.allclose(jaw.revolute_axis(), crank.revolute_axis(), atol=_TOL),
            "crank along +x at zero": np.allclose(p_AB[1:], 0, atol=_TOL) and p_AB[0] > 0,
            "pad parallel to the crank frame":
                X_AP.rotation().IsNearlyIdentity(_TOL),
            "pad in the plane of the crank": abs(p_BP[1]) < _TOL,
        }
        failed = [name for name, ok in checks.items() if not ok]
        if failed:
            raise GripperError(f"dxgrip2.sdf ({side} side) lacks the structure the closed-form "
                               f"kinematics assume: {', '.join(failed)}")
        (geometry_id,) = [g for g in inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(
            pad.index()), Role.kProximity)]
        shape = inspector.GetShape(geometry_id)
        if not isinstance(shape, Cylinder):
            raise GripperError(f"the {side} pad's collision geometry is a {type(shape).__name__}"
                               f"; the gripper expects a cylinder")
        properties = inspector.GetProximityProperties(geometry_id)
        if not properties.HasProperty("hydroelastic", "hydroelastic_modulus"):
            raise GripperError(f"the {side} pad's collision geometry has no "
                               f"drake:hydroelastic_modulus; the pads are compliant")
        limits = (crank.position_lower_limits()[0], crank.position_upper_limits()[0])
        sides[side] = (
            float(np.linalg.norm(p_AB)), float(X_FA.translation()[0]),
            float(up * X_FA.translation()[2]), float(p_BP[0]), float(p_BP[2]),
            float(shape.radius()), float(shape.length() / 2.0),
            float(pose(sensor.body_frame(), pad.body_frame()).translation()[2]),
            float(limits[0]), float(limits[1]),
            float(properties.GetProperty("hydroelastic", "hydroelastic_modulus")),
        )
    upper, lower = sides["upper"], sides["lower"]
    if not np.allclose(upper, lower, atol=_TOL):
        raise GripperError(f"dxgrip2.sdf's two sides differ (upper {upper}, lower {lower}); "
                           "the closed-form kinematics assume mirror images")
    # Round off the float noise of composing the model's poses (its lengths are whole 0.1 mm).
    lengths, limits, modulus = lower[:-3], lower[-3:-1], lower[-1]
    return DxGripGeometry(*(round(value, 12) for value in lengths), *limits, modulus)


# --------------------------------------------------------------------------- kinematics


def jaw_positions(q_upper, q_lower, geometry: DxGripGeometry | None = None):
    """Pad-centre positions in the flange frame, in closed form from the parallelograms.

    Parameters
    ----------
    q_upper, q_lower : float or (n,) float
        Crank angles (rad), positive opening; any pair of broadcastable shapes.
    geometry : DxGripGeometry, optional
        The shipped model's (:func:`dxgrip_geometry`) if omitted.

    Returns
    -------
    p_FPu, p_FPl : (..., 3) float
        Centres of the upper and lower pads' contact faces, in F (m).
    """
    g = dxgrip_geometry() if geometry is None else geometry
    q_upper, q_lower = np.broadcast_arrays(np.asarray(q_upper, float), np.asarray(q_lower, float))
    x_u = g.pivot_x + g.crank_length * np.cos(q_upper) + g.pad_reach
    x_l = g.pivot_x + g.crank_length * np.cos(q_lower) + g.pad_reach
    z_u = g.pivot_height + g.crank_length * np.sin(q_upper) - g.pad_rise
    z_l = -(g.pivot_height + g.crank_length * np.sin(q_lower) - g.pad_rise)
    zero = np.zeros_like(x_u)
    return np.stack([x_u, zero, z_u], axis=-1), np.stack([x_l, zero, z_l], axis=-1)


def separation_and_offset(q_upper, q_lower, geometry: DxGripGeometry | None = None):
    """Pad separation ``z_Pu - z_Pl`` and offset ``x_Pu - x_Pl`` (m) for the crank angles.

    Parameters
    ----------
    q_upper, q_lower : float or (n,) float
        Crank angles (rad).
    geometry : DxGripGeometry, optional

    Returns
    -------
    separation, offset : float or (n,) float
    """
    p_FPu, p_FPl = jaw_positions(q_upper, q_lower, geometry)
    d = p_FPu - p_FPl
    return d[..., 2][()], d[..., 0][()]


def crank_angles_for(separation: float, offset: float,
                     geometry: DxGripGeometry | None = None, *,
                     within_limits: bool = True) -> tuple[float, float]:
    """Crank angles that put the pads ``separation`` apart with the upper pad ``offset`` ahead.

    The inverse of :func:`separation_and_offset`. With ``σ = (q_u + q_l)/2`` and
    ``δ = (q_u - q_l)/2``::

        (separation - s0) / L = 2 sin σ cos δ,    offset / L = -2 sin σ sin δ,

    so ``δ = atan(-offset / (separation - s0))`` and ``2 sin σ = (separation - s0) / (L cos δ)``;
    the solution is unique with both cranks inside ``(-π/2, π/2)``. A separation below the pad
    thickness of an object (or below zero) is a squeeze set-point, not an error.

    Parameters
    ----------
    separation : float
        Distance between the pad faces along ``z_F`` (m).
    offset : float
        Upper pad centre minus lower pad centre along ``x_F`` (m).
    geometry : DxGripGeometry, optional
        The shipped model's if omitted.
    within_limits : bool
        Refuse angles outside the cranks' joint range (the default); with False they are
        returned as they are (a set-point that the joints' hard stops will not let the cranks
        reach; :func:`cranks_within_limits` tells).

    Returns
    -------
    q_upper, q_lower : float
        Crank angles (rad).

    Raises
    ------
    GripperError
        If the pair is beyond the linkage's reach or (``within_limits``) needs a crank outside
        its joint limits; the message gives the numbers.
    """
    g = dxgrip_geometry() if geometry is None else geometry
    L = g.crank_length
    b = (float(separation) - g.closed_separation) / L
    a = float(offset) / L
    sign = 1.0 if b >= 0.0 else -1.0
    # Scalar math (not numpy's ufuncs): the jaw command evaluates this at every plant step.
    delta = math.atan2(-a * sign, abs(b))
    half_chord = sign * math.hypot(a, b) / 2.0  # sin σ

    def where() -> str:
        return (f"separation {separation * 1e3:.2f} mm with offset {offset * 1e3:.2f} mm "
                f"(closed at {g.closed_separation * 1e3:.2f} mm)")

    if abs(half_chord) > 1.0:
        raise GripperError(f"{where()} is out of reach: it is {math.hypot(a, b) * L * 1e3:.2f} "
                           f"mm from the closed pose, beyond twice the crank length "
                           f"({2 * L * 1e3:.2f} mm)")
    sigma = math.asin(half_chord)
    q_upper, q_lower = sigma + delta, sigma - delta
    lo, hi = g.crank_lower, g.crank_upper
    if within_limits and not cranks_within_limits(q_upper, q_lower, g):
        raise GripperError(
            f"{where()} is out of reach: it needs crank angles upper "
            f"{math.degrees(q_upper):.1f} deg, lower {math.degrees(q_lower):.1f} deg, outside "
            f"the joint range [{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg")
    return q_upper, q_lower


def crank_rates_for(separation: float, offset: float, separation_rate: float,
                    offset_rate: float, geometry: DxGripGeometry | None = None
                    ) -> tuple[float, float]:
    """The crank rates (rad/s) that move the pads at ``separation_rate`` and ``offset_rate``
    (m/s) from ``separation`` and ``offset``: the derivative of :func:`crank_angles_for`.
    With ``b = (separation - s0) / L = 2 sin σ cos δ`` and ``a = offset / L = -2 sin σ sin
    δ``, ``(ḃ, ȧ) = 2 [[cos σ cos δ, -sin σ sin δ], [-cos σ sin δ, -sin σ cos δ]] (σ̇, δ̇)``,
    whose determinant ``-2 sin 2σ`` vanishes only with the jaws closed.  Raises
    :class:`GripperError` there (or out of reach)."""
    g = dxgrip_geometry() if geometry is None else geometry
    q_u, q_l = crank_angles_for(separation, offset, g, within_limits=False)
    sigma, delta = (q_u + q_l) / 2.0, (q_u - q_l) / 2.0
    M = 2.0 * np.array([[np.cos(sigma) * np.cos(delta), -np.sin(sigma) * np.sin(delta)],
                        [-np.cos(sigma) * np.sin(delta), -np.sin(sigma) * np.cos(delta)]])
    if abs(np.linalg.det(M)) < 1e-9:
        raise GripperError(f"no crank rates at separation {separation * 1e3:.2f} mm: the jaws "
                           f"are closed ({g.closed_separation * 1e3:.2f} mm), where the "
                           "linkage is singular")
    sigma_dot, delta_dot = np.linalg.solve(
        M, [separation_rate / g.crank_length, offset_rate / g.crank_length])
    return float(sigma_dot + delta_dot), float(sigma_dot - delta_dot)


def cranks_within_limits(q_upper: float, q_lower: float,
                         geometry: DxGripGeometry | None = None) -> bool:
    """Whether both crank angles (rad) lie in the cranks' joint range (to 1e-9 rad)."""
    g = dxgrip_geometry() if geometry is None else geometry
    return all(g.crank_lower - _TOL <= q <= g.crank_upper + _TOL for q in (q_upper, q_lower))
