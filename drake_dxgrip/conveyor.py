"""The conveyor and the flat part of paper mode C, in a MultibodyPlant (SI units).

- :func:`AddConveyor` loads ``models/conveyor.sdf``: a belt on a vertical, force-controlled
  lift (``lift_joint``; its PD actuator has no stiffness, so the feed-forward force sets how
  hard the belt presses the part on the pads' rims) and a horizontal, PD-servoed belt joint
  (``belt_joint``, along the world's y).
- :func:`AddFlatPart` adds the part, a box or a disc (``box:LX,LY,LZ``, ``disc:R,H``: the
  part language of :func:`parse_part_spec`) lying flat, with compliant hydroelastic
  collision geometry (the belt is rigid; the pads' covers are compliant too).

The kinematics the part follows is :mod:`drake_dxgrip.rim_rolling`; the station around it is
:func:`drake_dxgrip.station.MakeConveyorStation`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from drake_dxgrip.errors import ObjectModelError
from drake_dxgrip.gripper import PACKAGE_NAME
from drake_dxgrip.object_models import check_model_parameters
from drake_dxgrip.resources import models_root

#: The conveyor's model file.
CONVEYOR_URL = f"package://{PACKAGE_NAME}/conveyor.sdf"
#: Colour of the part (RGBA).
PART_RGBA = (0.85, 0.55, 0.15, 1.0)

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


@dataclass(frozen=True)
class PartSpec:
    """A flat part: ``kind`` ``"box"`` (``dimensions`` = side lengths along its x, y, z) or
    ``"disc"`` (radius, thickness); metres.  Its frame P is at the centre, z its thickness
    direction (up when it lies on the belt)."""

    kind: str
    dimensions: tuple

    @property
    def thickness(self) -> float:
        """Height of the top face above the bottom face (m)."""
        return self.dimensions[-1]

    def __str__(self) -> str:
        return f"{self.kind}:" + ",".join(repr(float(x)) for x in self.dimensions)


def parse_part_spec(text: str) -> PartSpec:
    """Read ``box:LX,LY,LZ`` or ``disc:R,H`` (metres, all positive).

    Raises
    ------
    ObjectModelError
        For any other form, naming what was expected and what was given.
    """
    if isinstance(text, PartSpec):
        return text
    match = re.fullmatch(rf"\s*(box|disc)\s*:\s*({_NUMBER}(?:\s*,\s*{_NUMBER})*)\s*",
                         str(text))
    if match is None:
        raise ObjectModelError(f"part spec {text!r} is not box:LX,LY,LZ or disc:R,H "
                               f"(metres)")
    kind = match.group(1)
    values = tuple(float(x) for x in match.group(2).split(","))
    expected = {"box": 3, "disc": 2}[kind]
    if len(values) != expected:
        raise ObjectModelError(f"part spec {text!r}: a {kind} takes {expected} lengths, got "
                               f"{len(values)}")
    bad = [v for v in values if not (math.isfinite(v) and v > 0.0)]
    if bad:
        raise ObjectModelError(f"part spec {text!r}: lengths must be positive metres, got "
                               f"{bad[0]!r}")
    return PartSpec(kind, values)


def part_inertia(spec: PartSpec, mass: float) -> tuple[float, float, float]:
    """Principal moments of inertia (kg m²) about the part's centre along P's x, y, z, at
    uniform density."""
    if spec.kind == "box":
        a, b, c = spec.dimensions
        return (mass * (b * b + c * c) / 12.0, mass * (a * a + c * c) / 12.0,
                mass * (a * a + b * b) / 12.0)
    r, h = spec.dimensions
    side = mass * (3.0 * r * r + h * h) / 12.0
    return side, side, 0.5 * mass * r * r


def part_sdf(spec, *, mass: float = 0.02, hydroelastic_modulus: float = 1e7,
             dissipation: float = 1.0, mu: float = 0.8, resolution_hint: float = 0.002,
             model_name: str = "part") -> str:
    """The SDFormat text of the part: one link ``part`` (frame P) with compliant hydroelastic
    collision geometry (Drake's ``Box`` or ``Cylinder``) and no SAP relaxation time of its own
    (the pads' is the pair's dissipation, as for the grasped objects).

    Parameters
    ----------
    spec : PartSpec or str
    mass : float
        kg (20 g: a 40 x 30 x 5 mm plastic part).
    hydroelastic_modulus : float
        Pa: ten times the pads' covers, so that the rubber does the deforming.
    dissipation : float
        Hunt--Crossley dissipation (s/m).
    mu : float
        Coulomb friction (static = dynamic), combined by Drake with the pads' and the belt's
        as ``2 mu1 mu2 / (mu1 + mu2)``.
    resolution_hint : float
        m: the disc's tetrahedral mesh (a box needs none).

    Raises
    ------
    ObjectModelError
        For a bad spec or a value that is not positive (mass, modulus, hint) or negative.
    """
    spec = parse_part_spec(spec)
    check_model_parameters((("part mass (kg)", mass, True),
                            ("hydroelastic modulus (Pa)", hydroelastic_modulus, True),
                            ("resolution hint (m)", resolution_hint, True),
                            ("Hunt-Crossley dissipation (s/m)", dissipation, False),
                            ("friction coefficient mu", mu, False)))
    if spec.kind == "box":
        shape = "<box><size>{} {} {}</size></box>".format(*map(repr, spec.dimensions))
    else:
        shape = (f"<cylinder><radius>{spec.dimensions[0]!r}</radius>"
                 f"<length>{spec.dimensions[1]!r}</length></cylinder>")
    ixx, iyy, izz = part_inertia(spec, float(mass))
    rgba = " ".join(repr(x) for x in PART_RGBA)
    return f"""<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="{model_name}">
    <link name="part">
      <inertial>
        <mass>{float(mass)!r}</mass>
        <inertia>
          <ixx>{ixx!r}</ixx><iyy>{iyy!r}</iyy><izz>{izz!r}</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz>
        </inertia>
      </inertial>
      <visual name="visual">
        <geometry>{shape}</geometry>
        <material><diffuse>{rgba}</diffuse></material>
      </visual>
      <collision name="collision">
        <geometry>{shape}</geometry>
        <drake:proximity_properties>
          <drake:compliant_hydroelastic/>
          <drake:hydroelastic_modulus>{float(hydroelastic_modulus)!r}</drake:hydroelastic_modulus>
          <drake:mesh_resolution_hint>{float(resolution_hint)!r}</drake:mesh_resolution_hint>
          <drake:relaxation_time>0.0</drake:relaxation_time>
          <drake:hunt_crossley_dissipation>{float(dissipation)!r}</drake:hunt_crossley_dissipation>
          <drake:mu_dynamic>{float(mu)!r}</drake:mu_dynamic>
          <drake:mu_static>{float(mu)!r}</drake:mu_static>
        </drake:proximity_properties>
      </collision>
    </link>
  </model>
</sdf>
"""


def AddFlatPart(plant, spec, **kw):
    """Add the part (:func:`part_sdf`, keywords passed on) to ``plant`` before ``Finalize``;
    its body is ``"part"`` (frame P), free.  Returns its model instance."""
    from pydrake.multibody.parsing import Parser

    (instance,) = Parser(plant).AddModelsFromString(part_sdf(spec, **kw), "sdf")
    return instance


def AddConveyor(plant, parser=None):
    """Add the conveyor (``models/conveyor.sdf``) to ``plant`` before ``Finalize``.

    Its actuators, in the order of the model instance's ports: ``lift_joint`` (force: the
    feed-forward of the instance's actuation input; the PD part only damps) and
    ``belt_joint`` (position, through the instance's desired-state input
    ``[q_lift, q_belt, v_lift, v_belt]``; the lift's entries are multiplied by zero stiffness,
    so only ``v_lift``, the damper's reference, matters).

    Returns
    -------
    ModelInstanceIndex
        The conveyor's model instance (bodies ``lift`` and ``belt``).
    """
    from pydrake.multibody.parsing import Parser

    parser = Parser(plant) if parser is None else parser
    package_map = parser.package_map()
    if not package_map.Contains(PACKAGE_NAME):
        package_map.AddPackageXml(str(models_root() / "package.xml"))
    (instance,) = parser.AddModelsFromUrl(CONVEYOR_URL)
    return instance
