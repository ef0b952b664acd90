"""Object models: spec parsing, the paper's cone-with-sphere, star-shaped tetrahedral VTK files,
and the SDFormat models as Drake loads them (hydroelastic contact at rest, non-convexity kept,
inertia)."""

import math

import numpy as np
import pytest
import trimesh
from pydrake.geometry import (
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    HydroelasticContactRepresentation,
    ProximityProperties,
    VolumeMesh,
)
from pydrake.geometry import Sphere as DrakeSphere
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dxgrip.errors import DxGripError
from drake_dxgrip.geometry import Ellipsoid, Sphere, SphericalHarmonicSurface
from drake_dxgrip.geometry.harmonics import n_coefficients
from drake_dxgrip.object_models import (
    AddObject,
    object_mass_properties,
    write_object_sdf,
    write_tetrahedral_vtk,
)
from drake_dxgrip.objects import (
    CONE_SPHERE_DEFAULT,
    ObjectModelError,
    ObjectSpec,
    cone_sphere_radius,
    object_mesh,
    object_surface,
    parse_object_spec,
)

G = 9.81
R0, H0, ALPHA0 = CONE_SPHERE_DEFAULT


# -- independent geometry ------------------------------------------------------------------------
def cone_sphere_volume(r, h, alpha):
    """Closed form: the cone from the apex up to the crease plane plus the spherical cap above."""
    s_rim = h * math.cos(alpha) + math.sqrt(r * r - (h * math.sin(alpha)) ** 2)
    z_rim, rho_rim = -h + s_rim * math.cos(alpha), s_rim * math.sin(alpha)
    cone = math.pi * rho_rim**2 * (z_rim + h) / 3.0
    cap_height = r - z_rim
    return cone + math.pi * cap_height**2 * (3.0 * r - cap_height) / 3.0


def inside_cone_sphere(p, r, h, alpha):
    """Membership (no radial function): in the ball and in the solid cone."""
    q = p + np.array([0.0, 0.0, h])  # from the apex
    in_cone = q[:, 2] >= np.cos(alpha) * np.linalg.norm(q, axis=1)
    return (np.linalg.norm(p, axis=1) <= r) & in_cone


def signed_tet_volumes(vertices, faces, center):
    rel = vertices[faces] - center
    return np.einsum("ij,ij->i", np.cross(rel[:, 0], rel[:, 1]), rel[:, 2]) / 6.0


def read_vtk(path):
    """A minimal reader of the legacy ASCII unstructured grids written here."""
    lines = path.read_text().split("\n")
    assert lines[0].startswith("# vtk DataFile") and lines[2] == "ASCII"
    assert lines[3] == "DATASET UNSTRUCTURED_GRID"
    n = int(lines[4].split()[1])
    points = np.array([[float(x) for x in line.split()] for line in lines[5:5 + n]])
    m, size = (int(x) for x in lines[5 + n].split()[1:])
    assert size == 5 * m
    cells = np.array([[int(x) for x in line.split()] for line in lines[6 + n:6 + n + m]])
    assert lines[6 + n + m] == f"CELL_TYPES {m}"
    types = np.array([int(x) for x in lines[7 + n + m:7 + n + 2 * m]])
    return points, cells, types


def dimpled_mesh(radius=0.025, depth=0.5, width=0.35, subdivisions=4):
    """A star-shaped, non-convex sphere with a deep dimple around +z."""
    ico = trimesh.creation.icosphere(subdivisions=subdivisions)
    d = ico.vertices / np.linalg.norm(ico.vertices, axis=1, keepdims=True)
    theta = np.arccos(np.clip(d[:, 2], -1.0, 1.0))
    rho = radius * (1.0 - depth * np.exp(-((theta / width) ** 2)))
    return trimesh.Trimesh(rho[:, None] * d, ico.faces, process=False)


def peanut_coefficients(scale=0.02):
    c = np.zeros(n_coefficients(4))
    c[0] = scale * math.sqrt(4.0 * math.pi)  # Y00
    c[6] = scale * 0.8 / math.sqrt(5.0 / (4.0 * math.pi))  # 0.8 P2
    c[20] = scale * 0.4 / math.sqrt(9.0 / (4.0 * math.pi))  # 0.4 P4
    return c


# -- Drake fixtures ------------------------------------------------------------------------------
def rigid_props():
    props = ProximityProperties()
    AddContactMaterial(dissipation=1.0, friction=CoulombFriction(0.8, 0.8), properties=props)
    AddRigidHydroelasticProperties(resolution_hint=0.002, properties=props)
    return props


def build(spec, directory, *, ground=False, probe=None, **kw):
    """Plant + SceneGraph (hydroelastic only, 1 ms, unsampled ports) with the object, and a
    rigid ground box (top face z = 0) or a welded rigid probe sphere ``(radius, p_WP)``."""
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(time_step=1e-3, contact_model="hydroelastic")
    plant, scene_graph = AddMultibodyPlant(config, builder)
    plant.SetUseSampledOutputPorts(False)
    if ground:
        plant.RegisterCollisionGeometry(
            plant.world_body(), RigidTransform([0.0, 0.0, -0.05]), Box(0.5, 0.5, 0.1), "ground",
            rigid_props())
    if probe is not None:
        plant.RegisterCollisionGeometry(
            plant.world_body(), RigidTransform(probe[1]), DrakeSphere(probe[0]), "probe",
            rigid_props())
    instance = AddObject(plant, spec, directory, **kw)
    plant.Finalize()
    diagram = builder.Build()
    return diagram, plant, scene_graph, instance


def object_geometry(plant, scene_graph, instance):
    inspector = scene_graph.model_inspector()
    body = plant.GetBodyByName("object", instance)
    (geometry,) = plant.GetCollisionGeometriesForBody(body)
    return inspector, geometry


def contact_surfaces(diagram, scene_graph, context):
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    return query.ComputeContactSurfaces(HydroelasticContactRepresentation.kPolygon)


# -- parsing -------------------------------------------------------------------------------------
def test_parse_accepts_the_forms(tmp_path):
    assert parse_object_spec("sphere:0.02") == ObjectSpec("sphere", (0.02,))
    spec = parse_object_spec("  Ellipsoid: 0.03, 0.02,0.01 ")
    assert spec.kind == "ellipsoid" and spec.parameters == (0.03, 0.02, 0.01)
    default = parse_object_spec("cone_sphere")
    assert default.parameters == CONE_SPHERE_DEFAULT
    assert default.parameters == pytest.approx((0.025, 0.025, math.pi / 4))
    custom = parse_object_spec("cone_sphere:0.02,0.015,30")
    assert custom.parameters == pytest.approx((0.02, 0.015, math.radians(30.0)))
    np.savez(tmp_path / "c.npz", coefficients=peanut_coefficients())
    harmonics = parse_object_spec(f"harmonics:{tmp_path / 'c.npz'}")
    assert harmonics.kind == "harmonics" and harmonics.path == (tmp_path / "c.npz").resolve()
    trimesh.creation.icosphere(2, radius=0.02).export(tmp_path / "m.obj")
    mesh = parse_object_spec(f"mesh:{tmp_path / 'm.obj'}")
    assert mesh.kind == "mesh" and mesh.path.name == "m.obj"
    inline = parse_object_spec("harmonics: 0.0886, 0, -1e-3, 0")
    assert inline.kind == "harmonics" and inline.path is None
    assert inline.parameters == (0.0886, 0.0, -0.001, 0.0)
    for s in (spec, default, custom, harmonics, mesh, inline):  # the text form reads back
        assert parse_object_spec(str(s)).kind == s.kind
        assert parse_object_spec(str(s)).parameters == pytest.approx(s.parameters, rel=1e-11)
        assert parse_object_spec(str(s)).path == s.path


@pytest.mark.parametrize(
    "text, message",
    [
        ("cube:0.1", "unknown object kind 'cube'"),
        ("sphere", "sphere takes 1 number"),
        ("sphere:0.1,0.2", "sphere takes 1 number"),
        ("ellipsoid:0.03,0.02", "ellipsoid takes 3 number"),
        ("sphere:-0.01", "radius must be positive"),
        ("sphere:0", "radius must be positive"),
        ("sphere:nan", "radius must be positive"),
        ("ellipsoid:0.03,0,0.01", "semi-axis"),
        ("sphere:abc", "'abc' in 'sphere:abc' is not a number"),
        ("sphere:25", "metres (did you mean 0.025?)"),
        ("cone_sphere:0.02,0.01", "no numbers or three"),
        ("cone_sphere:0.02,0.03,45", "apex must lie inside the sphere"),
        ("cone_sphere:0.02,0.01,95", "below 90 deg"),
        ("mesh:/no/such/object.obj", "mesh file '/no/such/object.obj' does not exist"),
        ("harmonics:", "harmonics needs a file or its coefficients: 'harmonics:PATH.npz' or "
                       "'harmonics:C0,C1,...', got 'harmonics:'"),
        ("harmonics:0.1,0.2", "harmonics takes (degree + 1)**2 coefficients (1, 4, 9, 16, ...), "
                              "got 2"),
        ("harmonics:0.1,inf,0,0", "harmonics coefficients must be finite, got inf"),
        ("harmonics:88.6", "harmonics mean radius f_00 / sqrt(4 pi) = 24.99 m is larger than "
                           "1.0 m; coefficients are in metres (did you mean 0.0886 for f_00?)"),
        # Not every item a number: a path.
        ("harmonics:0.1,c.npz", "harmonics file '0.1,c.npz' does not exist"),
    ],
)
def test_parse_refuses_bad_specs(text, message):
    with pytest.raises(ObjectModelError) as info:
        parse_object_spec(text)
    assert message in str(info.value)
    assert isinstance(info.value, DxGripError) and isinstance(info.value, ValueError)


def test_object_surface_is_the_analytic_one(tmp_path):
    sphere = object_surface("sphere:0.02")
    assert isinstance(sphere, Sphere) and sphere.r == 0.02
    ellipsoid = object_surface("ellipsoid:0.03,0.02,0.01")
    assert isinstance(ellipsoid, Ellipsoid)
    np.testing.assert_array_equal(ellipsoid.semi_axes, [0.03, 0.02, 0.01])
    np.savez(tmp_path / "c.npz", coefficients=peanut_coefficients())
    peanut = object_surface(f"harmonics:{tmp_path / 'c.npz'}")
    assert isinstance(peanut, SphericalHarmonicSurface) and not peanut.is_convex
    np.testing.assert_allclose(peanut.radial(np.array([0.0, 0.0, 1.0]), 0), 0.02 * 2.2)
    assert object_surface("cone_sphere") is None
    np.savez(tmp_path / "bad.npz", radii=np.ones(4))
    with pytest.raises(ObjectModelError, match="has no array 'coefficients'"):
        object_surface(f"harmonics:{tmp_path / 'bad.npz'}")
    (tmp_path / "junk.npz").write_text("not numbers")
    with pytest.raises(ObjectModelError, match="is not an .npz archive"):
        object_surface(f"harmonics:{tmp_path / 'junk.npz'}")


def test_inline_harmonics_are_the_npz_ones(tmp_path):
    coefficients = peanut_coefficients()
    coefficients[3] = math.pi * 1e-3  # every digit must survive the text
    np.savez(tmp_path / "c.npz", coefficients=coefficients)
    text = "harmonics:" + ",".join(repr(float(c)) for c in coefficients)
    inline, from_file = parse_object_spec(text), parse_object_spec(f"harmonics:{tmp_path}/c.npz")
    assert str(inline) == text and parse_object_spec(str(inline)) == inline
    a, b = object_surface(inline), object_surface(from_file)
    np.testing.assert_array_equal(a.coefficients, b.coefficients)
    d = np.array([[0.6, 0.0, 0.8], [0.0, -1.0, 0.0]])
    np.testing.assert_array_equal(a.radial(d, 0), b.radial(d, 0))
    mesh_a, mesh_b = object_mesh(inline, 0.004), object_mesh(from_file, 0.004)
    np.testing.assert_array_equal(mesh_a.vertices, mesh_b.vertices)
    # A surface whose radius is not positive is refused where it is built, naming the form.
    with pytest.raises(ObjectModelError, match=r"^harmonics: spherical-harmonic radius is not "
                                               r"positive everywhere"):
        object_surface("harmonics:0.01,0.05,0,0")
    with pytest.raises(ObjectModelError, match="its coefficients or a file, not both"):
        ObjectSpec("harmonics", (0.1,), path=tmp_path / "c.npz")


# -- the cone-with-sphere ------------------------------------------------------------------------
def test_cone_sphere_closed_form_and_monte_carlo_agree():
    # The defaults are an upper hemisphere on a cone of height R: volume pi R^3.
    assert cone_sphere_volume(R0, H0, ALPHA0) == pytest.approx(math.pi * R0**3, rel=1e-12)
    rng = np.random.default_rng(16)
    for r, h, alpha in [(R0, H0, ALPHA0), (0.02, 0.012, math.radians(30.0))]:
        # Uniform in the box [-r, r]^2 x [-h, r] around the object: standard error < 0.25 %.
        low, high = np.array([-r, -r, -h]), np.array([r, r, r])
        p = rng.uniform(low, high, size=(1_000_000, 3))
        estimate = np.prod(high - low) * np.mean(inside_cone_sphere(p, r, h, alpha))
        assert estimate == pytest.approx(cone_sphere_volume(r, h, alpha), rel=0.01)
        d = rng.normal(size=(2000, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        rho = cone_sphere_radius(d, r, h, alpha)
        assert np.all(inside_cone_sphere(0.999 * rho[:, None] * d, r, h, alpha))
        assert not np.any(inside_cone_sphere(1.001 * rho[:, None] * d, r, h, alpha))


@pytest.mark.parametrize("text", ["cone_sphere", "cone_sphere:0.02,0.012,30"])
def test_cone_sphere_mesh_is_watertight_outward_star_shaped(text):
    spec = parse_object_spec(text)
    r, h, alpha = spec.parameters
    mesh = object_mesh(spec, resolution_hint=0.001)
    assert mesh.is_watertight and mesh.is_winding_consistent
    v = np.asarray(mesh.vertices)
    # Outward and star-shaped about O: every face seen from O with positive solid angle.
    volumes = signed_tet_volumes(v, np.asarray(mesh.faces), np.zeros(3))
    assert volumes.min() > 0.0
    centroids = v[mesh.faces].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", mesh.face_normals, centroids) > 0.0)
    # Vertices on the boundary: on the sphere or on the cone, inside the other; apex included.
    on_sphere = np.abs(np.linalg.norm(v, axis=1) - r) < 1e-12
    q = v + [0.0, 0.0, h]
    on_cone = np.abs(q[:, 2] - math.cos(alpha) * np.linalg.norm(q, axis=1)) < 1e-12
    assert np.all(on_sphere | on_cone) and on_sphere.any() and on_cone.any()
    assert np.all(inside_cone_sphere(v * (1 - 1e-9), r, h, alpha))
    assert np.min(np.linalg.norm(v - [0.0, 0.0, -h], axis=1)) < 1e-15
    # Polyhedral volume: inscribed, within the chord sag of the exact one.
    exact = cone_sphere_volume(r, h, alpha)
    assert 0.995 * exact < mesh.volume < exact


def test_cone_sphere_mass_properties_closed_form():
    # Hemisphere (2/3 of the mass, centroid 3R/8 up) + cone (1/3, centroid R/4 down):
    # p_OScm = R/6 z; about O: I_xx = (2/5 m_h + 1/4 m_c) R^2, I_zz = (2/5 m_h + 3/10 m_c) R^2.
    m = 0.1
    p_OScm, I_SScm_O = object_mass_properties("cone_sphere", m, resolution_hint=0.001)
    np.testing.assert_allclose(p_OScm, [0.0, 0.0, R0 / 6.0], atol=2e-6)
    ixx = (0.4 * 2 / 3 + 0.25 / 3) * m * R0**2 - m * (R0 / 6.0) ** 2
    izz = (0.4 * 2 / 3 + 0.3 / 3) * m * R0**2
    np.testing.assert_allclose(np.diag(I_SScm_O), [ixx, ixx, izz], rtol=5e-3)
    assert np.max(np.abs(I_SScm_O - np.diag(np.diag(I_SScm_O)))) < 1e-3 * izz


# -- tetrahedral VTK -----------------------------------------------------------------------------
def test_vtk_tetrahedra_fill_the_mesh(tmp_path):
    mesh = object_mesh("cone_sphere")
    path = write_tetrahedral_vtk(mesh, tmp_path / "o.vtk")
    points, cells, types = read_vtk(path)
    assert len(points) == len(mesh.vertices) + 1 and len(cells) == len(mesh.faces)
    assert np.all(cells[:, 0] == 4) and np.all(types == 10)
    np.testing.assert_array_equal(points[-1], [0.0, 0.0, 0.0])
    tets = points[cells[:, 1:]]
    volumes = np.einsum(
        "ij,ij->i", np.cross(tets[:, 1] - tets[:, 0], tets[:, 2] - tets[:, 0]),
        tets[:, 3] - tets[:, 0]) / 6.0
    assert volumes.min() > 0.0
    assert volumes.sum() == pytest.approx(mesh.volume, rel=1e-12)
    # Another centre inside the (convex) object works too; the file changes with it.
    write_tetrahedral_vtk(mesh, tmp_path / "c.vtk", center=(0.0, 0.0, 0.01))
    np.testing.assert_array_equal(read_vtk(tmp_path / "c.vtk")[0][-1], [0.0, 0.0, 0.01])


def test_vtk_refuses_meshes_that_are_not_star_shaped(tmp_path):
    torus = trimesh.creation.torus(0.02, 0.008)
    with pytest.raises(ObjectModelError, match=r"not star-shaped .* triangles face away"):
        write_tetrahedral_vtk(torus, tmp_path / "t.vtk")
    # A convex mesh seen from outside it.
    ball = trimesh.creation.icosphere(2, radius=0.02)
    with pytest.raises(ObjectModelError, match="not star-shaped from the centre"):
        write_tetrahedral_vtk(ball, tmp_path / "b.vtk", center=(0.03, 0.0, 0.0))
    open_ball = trimesh.Trimesh(ball.vertices, ball.faces[:-1], process=False)
    with pytest.raises(ObjectModelError, match="3 open edges"):
        write_tetrahedral_vtk(open_ball, tmp_path / "o.vtk")
    assert not (tmp_path / "t.vtk").exists() and not (tmp_path / "o.vtk").exists()


def test_mesh_files_are_checked_and_centred(tmp_path):
    dimple = dimpled_mesh()
    dimple.apply_translation([0.1, -0.2, 0.05])
    dimple.export(tmp_path / "dimple.obj")
    mesh = object_mesh(f"mesh:{tmp_path / 'dimple.obj'}")
    np.testing.assert_allclose(mesh.center_mass, 0.0, atol=1e-12)
    assert mesh.volume == pytest.approx(dimple.volume, rel=1e-6)  # OBJ text: 8 digits
    trimesh.creation.torus(0.02, 0.008).export(tmp_path / "torus.obj")
    with pytest.raises(ObjectModelError, match="torus.obj' is not star-shaped from its volume"):
        object_mesh(f"mesh:{tmp_path / 'torus.obj'}")
    ball = trimesh.creation.icosphere(2, radius=0.02)
    trimesh.Trimesh(ball.vertices, ball.faces[:-1]).export(tmp_path / "open.obj")
    with pytest.raises(ObjectModelError, match="not watertight: 3 open edges"):
        object_mesh(f"mesh:{tmp_path / 'open.obj'}")
    trimesh.creation.icosphere(2, radius=20.0).export(tmp_path / "mm.obj")
    with pytest.raises(ObjectModelError, match="40 m across"):
        object_mesh(f"mesh:{tmp_path / 'mm.obj'}")


# -- Drake ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("text", ["cone_sphere", "sphere:0.025", "ellipsoid:0.025,0.02,0.015"])
def test_object_rests_on_the_ground_with_its_weight(tmp_path, text):
    spec = parse_object_spec(text)
    mass = 0.1
    diagram, plant, scene_graph, instance = build(spec, tmp_path, ground=True, mass=mass)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    body = plant.GetBodyByName("object", instance)
    # Cone-sphere upside down: the hemisphere below, its centre of mass under the sphere centre.
    R_WO = RotationMatrix(RollPitchYaw(math.pi, 0.0, 0.0))
    lowest = -min(object_mesh(spec).vertices @ R_WO.matrix()[2])
    plant.SetFreeBodyPose(plant_context, body, RigidTransform(R_WO, [0, 0, lowest + 5e-4]))
    assert len(contact_surfaces(diagram, scene_graph, context)) == 0
    simulator.AdvanceTo(0.4)

    surfaces = contact_surfaces(diagram, scene_graph, context)
    assert len(surfaces) == 1 and surfaces[0].num_faces() > 0
    results = plant.get_contact_results_output_port().Eval(plant_context)
    assert results.num_hydroelastic_contacts() == 1 and results.num_point_pair_contacts() == 0
    info = results.hydroelastic_contact_info(0)
    inspector = scene_graph.model_inspector()
    body_A = plant.GetBodyFromFrameId(inspector.GetFrameId(info.contact_surface().id_M()))
    f_W = info.F_Ac_W().translational() * (1.0 if body_A.index() == body.index() else -1.0)
    assert f_W[2] == pytest.approx(mass * G, rel=0.02)
    assert np.linalg.norm(f_W[:2]) < 0.02 * mass * G
    V = plant.EvalBodySpatialVelocityInWorld(plant_context, body)
    assert np.linalg.norm(V.translational()) < 1e-3 and np.linalg.norm(V.rotational()) < 0.05
    # It sank into the ground (compliant), but by well under a millimetre.
    depth = -(plant.EvalBodyPoseInWorld(plant_context, body).translation()[2] - lowest)
    assert 0.0 < depth < 1e-3


def test_non_convex_object_keeps_its_shape_in_drake(tmp_path):
    dimple = dimpled_mesh()
    dimple.export(tmp_path / "dimple.obj")
    spec = parse_object_spec(f"mesh:{tmp_path / 'dimple.obj'}")
    mesh_O = object_mesh(spec)
    hull = mesh_O.convex_hull
    # The dimple's floor, and the hull's top above it, along +z in O.
    floor = mesh_O.vertices[np.argmax(mesh_O.vertices[:, 2] / np.linalg.norm(mesh_O.vertices,
                                                                            axis=1))][2]
    assert hull.bounds[1, 2] - floor > 0.007
    probe_radius = 0.002

    def surfaces_with_probe_at(z):
        diagram, plant, scene_graph, instance = build(
            spec, tmp_path / f"z{z:.4f}", probe=(probe_radius, [0.0, 0.0, z]))
        context = diagram.CreateDefaultContext()  # object at the world origin, X_WO = I
        inspector, geometry = object_geometry(plant, scene_graph, instance)
        volume_mesh = inspector.maybe_get_hydroelastic_mesh(geometry)
        assert isinstance(volume_mesh, VolumeMesh)
        assert volume_mesh.num_vertices() == len(mesh_O.vertices) + 1
        assert volume_mesh.CalcVolume() == pytest.approx(mesh_O.volume, rel=1e-9)
        assert volume_mesh.CalcVolume() < 0.995 * hull.volume
        return contact_surfaces(diagram, scene_graph, context)

    # Inside the hull but 2 mm clear of the dimple's floor: no contact (a hull would touch).
    assert len(surfaces_with_probe_at(floor + probe_radius + 0.002)) == 0
    # Pressed 1 mm into the floor: contact.
    touching = surfaces_with_probe_at(floor + probe_radius - 0.001)
    assert len(touching) == 1 and touching[0].num_faces() > 0


def test_harmonics_object_loads_as_its_tetrahedral_mesh(tmp_path):
    np.savez(tmp_path / "peanut.npz", coefficients=peanut_coefficients())
    spec = parse_object_spec(f"harmonics:{tmp_path / 'peanut.npz'}")
    _, plant, scene_graph, instance = build(spec, tmp_path / "model", resolution_hint=0.003)
    inspector, geometry = object_geometry(plant, scene_graph, instance)
    volume_mesh = inspector.maybe_get_hydroelastic_mesh(geometry)
    mesh = object_mesh(spec, resolution_hint=0.003)
    assert volume_mesh.CalcVolume() == pytest.approx(mesh.volume, rel=1e-9)
    assert mesh.volume < 0.97 * mesh.convex_hull.volume
    assert (tmp_path / "model" / "object.vtk").exists()
    assert (tmp_path / "model" / "object.obj").exists()


@pytest.mark.parametrize("text", ["ellipsoid:0.03,0.02,0.012", "sphere:0.02"])
def test_primitive_inertia_is_the_closed_form(tmp_path, text):
    spec = parse_object_spec(text)
    mass = 0.123
    _, plant, scene_graph, instance = build(spec, tmp_path, mass=mass)
    M = plant.GetBodyByName("object", instance).default_spatial_inertia()
    a, b, c = spec.parameters * 3 if spec.kind == "sphere" else spec.parameters
    expected = mass / 5.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    assert M.get_mass() == mass
    np.testing.assert_array_equal(M.get_com(), np.zeros(3))
    np.testing.assert_allclose(
        M.CalcRotationalInertia().CopyToFullMatrix3(), expected, rtol=1e-12, atol=0.0)
    inspector, geometry = object_geometry(plant, scene_graph, instance)
    assert type(inspector.GetShape(geometry)).__name__ == spec.kind.capitalize()
    assert inspector.maybe_get_hydroelastic_mesh(geometry) is not None


def test_mesh_inertia_has_the_products_of_inertia_right(tmp_path):
    # A rotated, displaced ellipsoid mesh: the SDF's full tensor against R diag R^T.
    semi_axes = np.array([0.03, 0.02, 0.012])
    R_FE = RotationMatrix(RollPitchYaw(0.4, -0.3, 0.7)).matrix()
    mesh_F = Ellipsoid(*semi_axes).to_trimesh(subdivisions=5)
    X_FE = np.eye(4)
    X_FE[:3, :3], X_FE[:3, 3] = R_FE, [0.05, -0.02, 0.01]
    mesh_F.apply_transform(X_FE)
    mesh_F.export(tmp_path / "tilted.obj")
    mass = 0.2
    _, plant, _, instance = build(f"mesh:{tmp_path / 'tilted.obj'}", tmp_path, mass=mass)
    M = plant.GetBodyByName("object", instance).default_spatial_inertia()
    a2, b2, c2 = semi_axes**2
    expected = R_FE @ (mass / 5.0 * np.diag([b2 + c2, a2 + c2, a2 + b2])) @ R_FE.T
    assert abs(expected[0, 1]) > 0.1 * expected[0, 0]
    np.testing.assert_allclose(M.get_com(), np.zeros(3), atol=1e-9)
    np.testing.assert_allclose(
        M.CalcRotationalInertia().CopyToFullMatrix3(), expected, atol=3e-3 * expected.max())


def test_sdf_carries_the_contact_parameters(tmp_path):
    path = write_object_sdf("cone_sphere", tmp_path, hydroelastic_modulus=3e6, dissipation=2.5,
                            mu=0.6, relaxation_time=0.05, model_name="fig16")
    text = path.read_text()
    assert path.name == "fig16.sdf" and (tmp_path / "fig16.vtk").exists()
    for tag in ("<drake:compliant_hydroelastic/>", "<uri>fig16.vtk</uri>",
                "<uri>fig16.obj</uri>", ">3000000.0</drake:hydroelastic_modulus>",
                ">2.5</drake:hunt_crossley_dissipation>", ">0.6</drake:mu_dynamic>",
                ">0.6</drake:mu_static>", ">0.05</drake:relaxation_time>"):
        assert tag in text
    assert "mesh_resolution_hint" not in text
    assert ">0.002</drake:mesh_resolution_hint>" in write_object_sdf(
        "sphere:0.02", tmp_path, resolution_hint=0.002).read_text()
    with pytest.raises(ObjectModelError, match="hydroelastic modulus"):
        write_object_sdf("sphere:0.02", tmp_path, hydroelastic_modulus=0.0)
    with pytest.raises(ObjectModelError, match="mass must be positive"):
        write_object_sdf("cone_sphere", tmp_path, mass=-1.0)
