"""The object language: one string names an object everywhere (scenario files of every kind and
``--object``), and becomes

- an :class:`ObjectSpec` (:func:`parse_object_spec`: ``sphere:R``, ``ellipsoid:A,B,C``,
  ``cone_sphere[:R,H,ALPHA_DEG]``, ``harmonics:C0,C1,...`` or ``harmonics:PATH.npz``,
  ``mesh:PATH``);
- an analytic surface of :mod:`drake_dxgrip.geometry` when there is one
  (:func:`object_surface`: sphere, ellipsoid, spherical harmonics);
- a watertight, outward triangle mesh in its object frame O (:func:`object_mesh`), checked to
  be star-shaped about O's origin.

The model files Drake loads are :mod:`drake_dxgrip.object_models`'.

The paper's Fig. 16 object (``cone_sphere``)
--------------------------------------------
"A surface obtained by intersecting a cone with a sphere", with zero Gaussian curvature along
the cone's generatrices and a vertex at the apex.  Here: the ball of radius ``R`` centred at O's
origin intersected with the solid right circular cone of half-angle ``alpha`` whose axis is O's
+z and whose apex lies ``h`` below the centre, at ``(0, 0, -h)``, with ``0 < h <= R`` (the apex
is a vertex of the object).  Defaults: ``R = h = 25 mm``, ``alpha = 45 deg``: the apex sits on
the sphere's south pole, the cone meets the sphere on the equator (a 45 deg crease), and the
object is an upper hemisphere on a cone of height and base radius 25 mm -- 50 mm tall, 50 mm
wide, volume ``pi R^3``, centre of mass ``R/6`` above O.  The solid is convex (an intersection of
convex sets), so it is star-shaped about O.  Along a unit direction ``d`` the boundary lies at

    ``rho(d) = min(R, h sin(alpha) / (cos(alpha) sqrt(1 - d_z^2) - sin(alpha) d_z))``

(the second term is the distance to the cone's lateral surface, infinite where the denominator
is not positive).  Its mesh has the apex as a vertex and a vertex ring exactly on the crease.

Units are SI (metres, kilograms, pascals, seconds) everywhere except the cone half-angle in spec
*text*, which is in degrees.
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import trimesh

from drake_dxgrip.errors import GeometryError, ObjectModelError
from drake_dxgrip.geometry.cone_sphere import (  # noqa: F401 - re-exported
    CONE_SPHERE_DEFAULT,
    cone_sphere_mesh,
    cone_sphere_radius,
)
from drake_dxgrip.geometry.surfaces import (
    Ellipsoid,
    Sphere,
    SphericalHarmonicSurface,
    Surface,
)

if TYPE_CHECKING:
    pass

#: Object kinds accepted by :func:`parse_object_spec`.
OBJECT_KINDS = ("sphere", "ellipsoid", "cone_sphere", "harmonics", "mesh")

#: Largest object size accepted (m): a guard against sizes typed in millimetres.
MAX_OBJECT_SIZE = 1.0

_NUMBERS = {"sphere": ("radius",), "ellipsoid": ("semi-axis a", "semi-axis b", "semi-axis c"),
            "cone_sphere": ("radius R", "apex distance h", "half-angle alpha")}


@dataclass(frozen=True)
class ObjectSpec:
    """What the user gives on the command line (``--object SPEC``); validated on construction.

    Attributes
    ----------
    kind : str
        One of :data:`OBJECT_KINDS`.
    parameters : tuple of float
        ``sphere``: ``(r,)``; ``ellipsoid``: semi-axes ``(a, b, c)`` along O's x, y, z;
        ``cone_sphere``: ``(R, h, alpha)`` (metres, metres, radians; see the module docstring);
        ``harmonics`` given inline: its coefficients ``f_lm`` (metres, ordered ``l*l + l + m``,
        as :class:`~drake_dxgrip.geometry.SphericalHarmonicSurface`; ``(degree + 1)**2`` of
        them); empty for ``harmonics`` from a file and for ``mesh``.
    path : pathlib.Path or None
        ``harmonics`` from a file: an ``.npz`` file with an array ``coefficients`` (as the
        inline ones); ``mesh``: a watertight mesh file trimesh can load (metres), star-shaped
        about its volume centroid.
    """

    kind: str
    parameters: tuple[float, ...] = ()
    path: Path | None = None

    def __post_init__(self):
        if self.kind not in OBJECT_KINDS:
            raise ObjectModelError(
                f"unknown object kind {self.kind!r}; use one of {', '.join(OBJECT_KINDS)}")
        try:
            params = tuple(float(x) for x in self.parameters)
        except (TypeError, ValueError):
            raise ObjectModelError(
                f"{self.kind} parameters must be numbers, got {self.parameters!r}") from None
        if self.kind == "cone_sphere" and not params:
            params = CONE_SPHERE_DEFAULT
        object.__setattr__(self, "parameters", params)
        if self.kind == "harmonics" and params:
            _check_coefficients(params)
            if self.path is not None:
                raise ObjectModelError(
                    f"harmonics takes its coefficients or a file, not both: got "
                    f"{len(params)} coefficients and path {str(self.path)!r}")
            return
        names = _NUMBERS.get(self.kind, ())
        if len(params) != len(names):
            raise ObjectModelError(
                f"{self.kind} takes {len(names)} number(s) ({', '.join(names) or 'none'}), "
                f"got {len(params)}: {params}")
        for name, x in zip(names, params):
            if not math.isfinite(x) or x <= 0.0:
                raise ObjectModelError(f"{self.kind} {name} must be positive, got {x!r}")
        if self.kind == "cone_sphere":
            r, h, alpha = params
            if h > r:
                raise ObjectModelError(
                    f"cone_sphere apex distance h = {h * 1e3:.4g} mm exceeds the radius "
                    f"R = {r * 1e3:.4g} mm: the apex must lie inside the sphere (0 < h <= R)")
            if alpha >= 0.5 * math.pi:
                raise ObjectModelError(
                    f"cone_sphere half-angle must be below 90 deg, got {math.degrees(alpha):.4g}")
        for name, x in zip(names, params):
            if not name.startswith("half-angle") and x > MAX_OBJECT_SIZE:
                raise ObjectModelError(
                    f"{self.kind} {name} = {x:.4g} m is larger than {MAX_OBJECT_SIZE} m; sizes are "
                    f"in metres (did you mean {x / 1000:.4g}?)")
        if self.kind in ("harmonics", "mesh"):
            if self.path is None:
                raise ObjectModelError(_needs_a_file(self.kind))
            path = Path(self.path).expanduser()
            if not path.is_file():
                raise ObjectModelError(f"{self.kind} file {str(path)!r} does not exist")
            object.__setattr__(self, "path", path.resolve())
        elif self.path is not None:
            raise ObjectModelError(f"{self.kind} takes no file, got path {str(self.path)!r}")

    def __str__(self) -> str:
        """The spec as text that :func:`parse_object_spec` reads back."""
        if self.path is not None:
            return f"{self.kind}:{self.path}"
        if self.kind == "harmonics":  # every digit: the surface must be the same one
            return "harmonics:" + ",".join(repr(x) for x in self.parameters)
        values = list(self.parameters)
        if self.kind == "cone_sphere":
            values[2] = math.degrees(values[2])
        return f"{self.kind}:" + ",".join(f"{x:.12g}" for x in values)


def parse_object_spec(text: str) -> ObjectSpec:
    """Read an object spec from text: the one object language of scenarios and ``--object``.

    Forms (lengths in metres): ``sphere:R``, ``ellipsoid:A,B,C`` (semi-axes along O's x, y, z),
    ``cone_sphere`` (the paper's Fig. 16 object, defaults :data:`CONE_SPHERE_DEFAULT`) or
    ``cone_sphere:R,H,ALPHA_DEG``, ``harmonics:C0,C1,...`` or ``harmonics:PATH.npz``,
    ``mesh:PATH``.

    ``harmonics:`` takes the coefficients ``f_lm`` of the radius (metres, ordered
    ``l*l + l + m``: 1, 4, 9, 16, ... of them; a sphere of radius r is ``harmonics:R0`` with
    ``R0 = r sqrt(4 pi)``) or an ``.npz`` file holding them as the array ``coefficients``.
    The two are told apart by the text: when every comma-separated item reads as a number it
    is the coefficients, otherwise a path (write ``./1`` for a file named ``1``).

    Raises
    ------
    ObjectModelError
        Unknown kind, wrong number of numbers, something that is not a number, non-positive or
        implausibly large sizes, missing file.
    """
    if isinstance(text, ObjectSpec):
        return text
    text = str(text).strip()
    kind, _, rest = text.partition(":")
    kind, rest = kind.strip().lower(), rest.strip()
    if kind not in OBJECT_KINDS:
        raise ObjectModelError(
            f"unknown object kind {kind!r} in {text!r}; use sphere:R, ellipsoid:A,B,C, "
            "cone_sphere, harmonics:C0,C1,..., harmonics:PATH.npz or mesh:PATH (metres)")
    if kind in ("harmonics", "mesh"):
        if not rest:
            raise ObjectModelError(f"{_needs_a_file(kind)}, got {text!r}")
        if kind == "harmonics":
            coefficients = _numbers_or_none(rest)
            if coefficients is not None:
                return ObjectSpec(kind, tuple(coefficients))
        return ObjectSpec(kind, path=Path(rest))
    numbers = []
    for item in (rest.split(",") if rest else []):
        try:
            numbers.append(float(item))
        except ValueError:
            raise ObjectModelError(f"{item.strip()!r} in {text!r} is not a number") from None
    if kind == "cone_sphere" and numbers:
        if len(numbers) != 3:
            raise ObjectModelError(
                f"cone_sphere takes no numbers or three (R,H,ALPHA_DEG), got {len(numbers)} "
                f"in {text!r}")
        numbers[2] = math.radians(numbers[2])
    return ObjectSpec(kind, tuple(numbers))


def _needs_a_file(kind: str) -> str:
    if kind == "harmonics":
        return "harmonics needs a file or its coefficients: 'harmonics:PATH.npz' or " \
               "'harmonics:C0,C1,...'"
    return f"{kind} needs a file: '{kind}:PATH'"


def _numbers_or_none(text: str) -> list[float] | None:
    """The numbers of a comma-separated list, or None if an item is not a number."""
    try:
        return [float(item) for item in text.split(",")]
    except ValueError:
        return None


def _check_coefficients(coefficients) -> None:
    """Raise ObjectModelError unless ``coefficients`` are (degree + 1)**2 finite numbers with
    a plausible mean radius ``f_00 / sqrt(4 pi)`` (metres)."""
    n = len(coefficients)
    degree = math.isqrt(n) - 1
    if (degree + 1) ** 2 != n:
        raise ObjectModelError(
            f"harmonics takes (degree + 1)**2 coefficients (1, 4, 9, 16, ...), got {n}")
    bad = [x for x in coefficients if not math.isfinite(x)]
    if bad:
        raise ObjectModelError(f"harmonics coefficients must be finite, got {bad[0]!r}")
    mean_radius = coefficients[0] / math.sqrt(4.0 * math.pi)
    if mean_radius > MAX_OBJECT_SIZE:
        raise ObjectModelError(
            f"harmonics mean radius f_00 / sqrt(4 pi) = {mean_radius:.4g} m is larger than "
            f"{MAX_OBJECT_SIZE} m; coefficients are in metres (did you mean "
            f"{coefficients[0] / 1000:.4g} for f_00?)")


def _as_spec(spec) -> ObjectSpec:
    return spec if isinstance(spec, ObjectSpec) else parse_object_spec(spec)


# -- surfaces and meshes -------------------------------------------------------------------------
def _load_coefficients(path: Path) -> np.ndarray:
    if not zipfile.is_zipfile(path):
        raise ObjectModelError(
            f"harmonics file {str(path)!r} is not an .npz archive (write it with numpy.savez)")
    try:
        with np.load(path, allow_pickle=False) as data:
            if "coefficients" not in data:
                raise ObjectModelError(
                    f"harmonics file {str(path)!r} has no array 'coefficients' "
                    f"(it has {sorted(data.files)})")
            return np.asarray(data["coefficients"], dtype=float).ravel()
    except ObjectModelError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ObjectModelError(f"cannot read harmonics file {str(path)!r}: {exc}") from exc


def object_surface(spec) -> Surface | None:
    """The analytic :mod:`drake_dxgrip.geometry` surface of the object, in O, if there is one.

    Returns a :class:`~drake_dxgrip.geometry.Sphere`, :class:`~drake_dxgrip.geometry.Ellipsoid`
    or :class:`~drake_dxgrip.geometry.SphericalHarmonicSurface`; ``None`` for ``cone_sphere``
    (not smooth: see :func:`cone_sphere_radius`) and ``mesh``.
    """
    spec = _as_spec(spec)
    if spec.kind == "sphere":
        return Sphere(*spec.parameters)
    if spec.kind == "ellipsoid":
        return Ellipsoid(*spec.parameters)
    if spec.kind == "harmonics":
        if spec.path is None:
            coefficients, what = np.asarray(spec.parameters, dtype=float), "harmonics"
        else:
            coefficients = _load_coefficients(spec.path)
            what = f"harmonics file {str(spec.path)!r}"
        try:
            return SphericalHarmonicSurface(coefficients)
        except GeometryError as exc:
            raise ObjectModelError(f"{what}: {exc}") from exc
    return None


def bounding_radius(spec) -> float:
    """An upper bound of ``|p_O|`` over the object (m)."""
    spec = _as_spec(spec)
    if spec.kind == "cone_sphere":
        return spec.parameters[0]
    if spec.kind == "mesh":
        return float(np.max(np.linalg.norm(object_mesh(spec).vertices, axis=1)))
    return float(object_surface(spec).bounding_radius)


def default_resolution_hint(spec) -> float:
    """Default target edge length (m) of the object's meshes: a sixth of its bounding radius
    (about 4 mm for a 25 mm object: sag under 0.1 mm, and few contact-surface faces, whose
    number sets the hydroelastic cost)."""
    return bounding_radius(spec) / 6.0


def _open_edges(mesh: trimesh.Trimesh) -> int:
    return len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))


def _load_mesh_file(path: Path) -> trimesh.Trimesh:
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise ObjectModelError(f"cannot read mesh file {str(path)!r}: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ObjectModelError(f"mesh file {str(path)!r} holds no triangles")
    if not mesh.is_watertight:
        raise ObjectModelError(
            f"mesh file {str(path)!r} is not watertight: {_open_edges(mesh)} open edges "
            f"among {len(mesh.faces)} triangles; close its holes first")
    if not mesh.is_winding_consistent:
        raise ObjectModelError(f"mesh file {str(path)!r} has inconsistent triangle winding")
    if mesh.volume < 0.0:
        mesh.invert()  # inward-wound file: same solid
    extent = float(np.max(mesh.extents))
    if extent > 2.0 * MAX_OBJECT_SIZE:
        raise ObjectModelError(
            f"mesh file {str(path)!r} is {extent:.4g} m across; mesh files are read in metres "
            "(scale a millimetre file by 0.001)")
    return mesh


def object_mesh(spec, resolution_hint: float | None = None) -> trimesh.Trimesh:
    """A watertight, outward mesh of the object in its frame O (metres).

    O's origin is the centre the object is star-shaped about, and the apex of its tetrahedra:
    the sphere's or ellipsoid's centre, the ``cone_sphere``'s sphere centre, the harmonics'
    origin, and for ``mesh`` the file's volume centroid (``p_O = p_F - p_FCm`` with F the file's
    frame; the axes are the file's).

    Parameters
    ----------
    resolution_hint : float, optional
        Target edge length (m) of generated meshes; default :func:`default_resolution_hint`.
        A ``mesh`` file is used as it is.

    Raises
    ------
    ObjectModelError
        A ``mesh`` file that is not watertight or not star-shaped about its centroid.
    """
    spec = _as_spec(spec)
    if spec.kind == "mesh":
        mesh = _load_mesh_file(spec.path)
        p_FCm = np.asarray(mesh.center_mass, dtype=float)
        _star_tetrahedra(mesh, p_FCm, what=f"mesh file {str(spec.path)!r}",
                         frame="its volume centroid")
        mesh.apply_translation(-p_FCm)
        return mesh
    if resolution_hint is not None:
        hint = float(resolution_hint)
        if not math.isfinite(hint) or hint <= 0.0:
            raise ObjectModelError(
                f"resolution hint must be a positive length in metres, got {resolution_hint!r}")
    if spec.kind == "cone_sphere":
        hint = spec.parameters[0] / 6.0 if resolution_hint is None else hint
        return cone_sphere_mesh(*spec.parameters, resolution=hint)
    surface = object_surface(spec)
    hint = surface.bounding_radius / 6.0 if resolution_hint is None else hint
    # Icosphere edge on the unit sphere at subdivision k: about 1.05 / 2**k.
    k = math.ceil(math.log2(max(1.05 * surface.bounding_radius / hint, 1.0)))
    return surface.to_trimesh(subdivisions=min(max(k, 1), 6))


def _star_tetrahedra(mesh, center, what="mesh", frame="the centre"):
    """Vertices (n + 1, 3), tetrahedra (m, 4) ``(centre, a, b, c)`` per outward face, volumes
    (m,); raises ObjectModelError unless every volume is positive."""
    center = np.asarray(center, dtype=float).reshape(3)
    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if not mesh.is_watertight or not mesh.is_winding_consistent:
        raise ObjectModelError(
            f"{what} must be watertight and consistently wound to be tetrahedralised: "
            f"{_open_edges(mesh)} open edges among {len(faces)} triangles")
    rel = vertices[faces] - center
    volumes = np.einsum("ij,ij->i", np.cross(rel[:, 0], rel[:, 1]), rel[:, 2]) / 6.0
    total = float(volumes.sum())
    if total <= 0.0:
        raise ObjectModelError(
            f"{what} encloses a non-positive volume {total:.4g} m^3 (inward-wound or "
            "degenerate)")
    bad = volumes <= 1e-12 * total / len(faces)
    if np.any(bad):
        worst = int(np.argmin(volumes))
        p = vertices[faces[worst]].mean(axis=0) * 1e3
        raise ObjectModelError(
            f"{what} is not star-shaped from {frame} {np.round(center * 1e3, 3)} mm: "
            f"{int(bad.sum())} of {len(faces)} triangles face away from it (rays from the "
            f"centre cross the surface more than once), worst tetrahedron volume "
            f"{volumes[worst]:.3g} m^3 at triangle centre {np.round(p, 3)} mm")
    points = np.vstack([vertices, center])
    tets = np.column_stack([np.full(len(faces), len(vertices)), faces])
    return points, tets, volumes
