"""Object models Drake loads: mass properties, tetrahedral VTK volume meshes and SDFormat
files with compliant or rigid hydroelastic collision geometry, and :func:`AddObject`.

Why tetrahedral files: Drake (measured with 1.51.1) silently replaces a compliant-hydroelastic
``Mesh`` loaded from an ``.obj`` by its convex hull, so a non-convex object needs a tetrahedral
``.vtk`` volume mesh.  Every object here is star-shaped about the origin of O, and is
tetrahedralised from there: one tetrahedron per surface triangle with the origin as apex
(:func:`write_tetrahedral_vtk`).  Drake then builds the pressure field from the tetrahedra:
zero on the surface, the hydroelastic modulus at the single interior vertex, linear in between.
Spheres and ellipsoids use Drake's own compliant primitives instead.  Units are SI.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import trimesh

from drake_dxgrip.errors import ObjectModelError
from drake_dxgrip.objects import _as_spec, _star_tetrahedra, default_resolution_hint, object_mesh

if TYPE_CHECKING:
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import ModelInstanceIndex

_MODEL_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

#: The object's visual colour (RGBA): a violet that no part of the gripper model
#: (``models/dxgrip2.sdf``: greys, gold sensors, a blue and a red pad cover) and none of
#: Drake's contact-force arrows (green, red, blue) share, so the object stands out in Meshcat
#: and tests can find it in a rendered replay.
OBJECT_RGBA = (0.7, 0.2, 0.85, 1.0)


def _checked_mass(mass) -> float:
    value = float(mass)
    if not math.isfinite(value) or value <= 0.0:
        raise ObjectModelError(f"object mass must be positive (kg), got {mass!r}")
    return value


def object_mass_properties(spec, mass: float = 0.1, resolution_hint: float | None = None):
    """Centre of mass and rotational inertia at uniform density.

    Closed forms for spheres and ellipsoids; from :func:`object_mesh` (trimesh's exact
    polyhedral integrals) otherwise.

    Returns
    -------
    p_OScm : (3,) float
        Centre of mass Scm in O (m).
    I_SScm_O : (3, 3) float
        Rotational inertia about Scm, expressed in O (kg m^2).
    """
    spec = _as_spec(spec)
    mass = _checked_mass(mass)
    if spec.kind == "sphere":
        return np.zeros(3), 0.4 * mass * spec.parameters[0] ** 2 * np.eye(3)
    if spec.kind == "ellipsoid":
        a2, b2, c2 = np.square(spec.parameters)
        return np.zeros(3), 0.2 * mass * np.diag([b2 + c2, a2 + c2, a2 + b2])
    return _mesh_mass_properties(object_mesh(spec, resolution_hint), mass)


def _mesh_mass_properties(mesh, mass):
    properties = trimesh.triangles.mass_properties(mesh.triangles, density=mass / mesh.volume)
    return np.asarray(properties.center_mass, float), np.asarray(properties.inertia, float)


def write_tetrahedral_vtk(mesh: trimesh.Trimesh, path, center=(0.0, 0.0, 0.0)) -> Path:
    """Tetrahedralise a star-shaped mesh from ``center`` and write it as a legacy ASCII VTK
    unstructured grid (cell type 10, VTK_TETRA) that Drake's hydroelastic loader reads.

    Each outward surface triangle ``(a, b, c)`` gives the tetrahedron ``(center, a, b, c)``,
    whose signed volume ``((a - center) x (b - center)) . (c - center) / 6`` Drake requires to be
    positive.  All positive means every ray from the centre crosses the surface once: the mesh
    is star-shaped from it.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Watertight and outward, vertices (n, 3) in metres in the object frame O.
    path : path-like
        The ``.vtk`` file to write.
    center : (3,) float
        The apex of all tetrahedra, in O (m); the one interior vertex.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ObjectModelError
        Not watertight, or not star-shaped from ``center`` (a tetrahedron of non-positive
        volume); the message gives the count and the worst one.
    """
    points, tets, _ = _star_tetrahedra(mesh, center)
    path = Path(path)
    lines = ["# vtk DataFile Version 3.0", "drake_dxgrip star-shaped tetrahedralisation",
             "ASCII", "DATASET UNSTRUCTURED_GRID", f"POINTS {len(points)} double"]
    lines += [f"{x!r} {y!r} {z!r}" for x, y, z in points.tolist()]
    lines.append(f"CELLS {len(tets)} {5 * len(tets)}")
    lines += [f"4 {c} {a} {b} {d}" for c, a, b, d in tets.tolist()]
    lines.append(f"CELL_TYPES {len(tets)}")
    lines += ["10"] * len(tets)
    path.write_text("\n".join(lines) + "\n")
    return path


# -- SDFormat ------------------------------------------------------------------------------------
def write_object_sdf(spec, directory, *, mass: float = 0.1, hydroelastic_modulus: float = 1e7,
                     dissipation: float = 1.0, mu: float = 0.8,
                     relaxation_time: float | None = None,
                     resolution_hint: float | None = None, model_name: str = "object",
                     rigid: bool = False) -> Path:
    """Write an SDFormat model of the object with one link ``object`` (frame O) into
    ``directory`` (created if missing), and the mesh files it needs beside it.

    Collision geometry is compliant hydroelastic: Drake's ``Sphere``/``Ellipsoid`` primitives for
    ``sphere``/``ellipsoid``, ``{model_name}.vtk`` (:func:`write_tetrahedral_vtk`, referenced by a
    relative URI) for the rest; visual geometry is the primitive or ``{model_name}.obj``.  The
    inertia is :func:`object_mass_properties` at uniform density.

    Parameters
    ----------
    spec : ObjectSpec or str
    directory : path-like
    mass : float
        Kilograms (0.1 kg: a 5 cm plastic object).
    hydroelastic_modulus : float
        Pa.  1e7 Pa: a stiff (plastic) object, an order of magnitude stiffer than compliant
        fingerpads (1e5 to 1e6 Pa), so that the pads do the deforming, as on DxGrip-II, while
        the contact stays soft enough for millisecond time steps.
    dissipation : float
        Hunt--Crossley dissipation (s/m), used by the TAMSI and lagged/similar discrete
        approximations and continuous plants.  1 s/m: strongly damped at rest, yet loses only
        ``~d v`` (a few per cent) of the normal force at the 1 to 10 cm/s rolling speeds.
    mu : float
        Coulomb friction (static = dynamic).  0.8: plastic on the pads' high-friction rubber;
        Drake combines it with the pads' as ``2 mu1 mu2 / (mu1 + mu2)``.
    relaxation_time : float, optional
        Seconds; SAP's dissipation.  Omitted by default (the plant's default applies).
    resolution_hint : float, optional
        Metres: Drake's ``mesh_resolution_hint`` of the primitives, and the edge length of the
        generated meshes; default :func:`default_resolution_hint`.
    model_name : str
        SDFormat model name, and stem of the files written.
    rigid : bool
        Rigid hydroelastic instead of compliant (the modulus is then unused): the pads alone
        deform, and contact against a rigid surface mesh costs less than between two volume
        meshes.  A rigid mesh object collides through its ``.obj`` surface.

    Returns
    -------
    pathlib.Path
        The ``.sdf`` file.
    """
    spec = _as_spec(spec)
    if not _MODEL_NAME.match(model_name):
        raise ObjectModelError(f"model name {model_name!r} must be an identifier")
    check_model_parameters((("hydroelastic modulus (Pa)", hydroelastic_modulus, True),
                            ("Hunt-Crossley dissipation (s/m)", dissipation, False),
                            ("friction coefficient mu", mu, False)))
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    if spec.kind in ("sphere", "ellipsoid"):
        hint = (default_resolution_hint(spec) if resolution_hint is None
                else float(resolution_hint))
        if not math.isfinite(hint) or hint <= 0.0:
            raise ObjectModelError(
                f"resolution hint must be a positive length in metres, got {resolution_hint!r}")
        p_OScm, I_SScm_O = object_mass_properties(spec, mass)
    else:
        mesh = object_mesh(spec, resolution_hint)
        p_OScm, I_SScm_O = _mesh_mass_properties(mesh, _checked_mass(mass))

    if spec.kind == "sphere":
        shape = f"<sphere><radius>{_f(spec.parameters[0])}</radius></sphere>"
        visual = collision = shape
    elif spec.kind == "ellipsoid":
        shape = f"<ellipsoid><radii>{_fs(spec.parameters)}</radii></ellipsoid>"
        visual = collision = shape
    else:
        write_tetrahedral_vtk(mesh, directory / f"{model_name}.vtk")
        mesh.export(directory / f"{model_name}.obj")
        collision = f"<mesh><uri>{model_name}.{'obj' if rigid else 'vtk'}</uri></mesh>"
        visual = f"<mesh><uri>{model_name}.obj</uri></mesh>"
    extra = ""
    if spec.kind in ("sphere", "ellipsoid"):
        extra += _tag("mesh_resolution_hint", hint)
    if relaxation_time is not None:
        extra += _tag("relaxation_time", float(relaxation_time))
    hydro = ("<drake:rigid_hydroelastic/>" if rigid else
             "<drake:compliant_hydroelastic/>\n          <drake:hydroelastic_modulus>"
             f"{_f(hydroelastic_modulus)}</drake:hydroelastic_modulus>")
    comment = repr(str(spec)).replace("--", "- -")  # "--" may not appear in XML comments
    inertia = "".join(
        f"\n          <{n}>{_f(I_SScm_O[i, j])}</{n}>"
        for n, i, j in (("ixx", 0, 0), ("iyy", 1, 1), ("izz", 2, 2), ("ixy", 0, 1),
                        ("ixz", 0, 2), ("iyz", 1, 2)))
    sdf = f"""<?xml version="1.0"?>
<!-- Generated by drake_dxgrip.objects from the spec {comment}. -->
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="{model_name}">
    <link name="object">
      <inertial>
        <pose>{_fs(p_OScm)} 0 0 0</pose>
        <mass>{_f(mass)}</mass>
        <inertia>{inertia}
        </inertia>
      </inertial>
      <visual name="visual">
        <geometry>{visual}</geometry>
        <material><diffuse>{_fs(OBJECT_RGBA)}</diffuse></material>
      </visual>
      <collision name="collision">
        <geometry>{collision}</geometry>
        <drake:proximity_properties>
          {hydro}
          <drake:hunt_crossley_dissipation>{_f(dissipation)}</drake:hunt_crossley_dissipation>
          <drake:mu_dynamic>{_f(mu)}</drake:mu_dynamic>
          <drake:mu_static>{_f(mu)}</drake:mu_static>{extra}
        </drake:proximity_properties>
      </collision>
    </link>
  </model>
</sdf>
"""
    path = directory / f"{model_name}.sdf"
    path.write_text(sdf)
    return path


def check_model_parameters(items) -> None:
    """Raise an :class:`ObjectModelError` for the first ``(name, value, positive)`` whose value
    is not finite, is negative, or (``positive``) is zero; the message names it."""
    for name, value, positive in items:
        value = float(value)
        if not math.isfinite(value) or value < 0.0 or (positive and value == 0.0):
            raise ObjectModelError(
                f"{name} must be {'positive' if positive else 'non-negative'}, got {value!r}")


def _f(x) -> str:
    """A float as the shortest text that reads back exactly."""
    return repr(float(x))


def _fs(values) -> str:
    return " ".join(_f(x) for x in values)


def _tag(name: str, value: float) -> str:
    return f"\n          <drake:{name}>{_f(value)}</drake:{name}>"


def AddObject(plant: MultibodyPlant, spec, directory, **kw) -> ModelInstanceIndex:
    """Write the object's model files into ``directory`` (:func:`write_object_sdf`, keywords
    passed on) and parse them into ``plant`` (before ``Finalize``).

    Returns
    -------
    ModelInstanceIndex
        The object's model instance; its body is ``"object"`` (frame O).
    """
    from pydrake.multibody.parsing import Parser

    sdf = write_object_sdf(spec, directory, **kw)
    (instance,) = Parser(plant).AddModels(str(sdf))
    return instance
