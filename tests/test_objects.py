"""Objects beyond the egg: spheres anywhere, ellipsoids, superquadrics, meshes."""

import json

import numpy as np
import pytest
import trimesh

from fingerplan import (
    ManipulationSetup,
    PlannerSettings,
    export_plan,
    load_plan,
    regrasp_task,
    rotation_task,
    verify,
)
from fingerplan import plan as plan_with
from fingerplan.cli import main as cli_main
from fingerplan.errors import InvalidInputError, UnsupportedShapeError
from fingerplan.manipulation.contact_selection import SelectedContacts, regrasp_contacts, select_contacts
from fingerplan.model import meshes as mesh_module
from fingerplan.model.contacts import GraspedObject, pose_from
from fingerplan.model.grasp import thesis_grasp
from fingerplan.model.hand import load_thesis_hand
from fingerplan.model.mesh_offset import MeshOffset
from fingerplan.model.meshes import example_meshes, mesh_surface
from fingerplan.model.objects import named_surface, surface_from_spec
from fingerplan.model.radial import PolynomialRadius, RadialSurface, superquadric
from fingerplan.model.shapes import egg, ellipsoid, sphere
from fingerplan.model.surfaces import Tessellation


@pytest.mark.parametrize("centre_z", [0.0, 0.1, -0.1, 0.3])
def test_thesis_grasp_on_a_sphere_anywhere_closed_form(centre_z):
    # The ray s (+-1, +-1, 0)/sqrt(2) from the palm origin meets the sphere |p - c| = R,
    # c = (0, 0, h), where s^2 + h^2 = R^2 (the palm origin at the centre included, where
    # an exact projection is undefined).
    hand = load_thesis_hand()
    radius = 1.0
    obj = GraspedObject(sphere(radius), tip_radius=hand.tip_radius(1))
    pose = pose_from(translation=[0.0, 0.0, centre_z])
    grasp = thesis_grasp(hand, obj, pose)
    s = np.sqrt(radius**2 - centre_z**2)
    centre = np.array([0.0, 0.0, centre_z])
    for f, point in zip(hand.fingers, grasp.points):
        contact = s * np.array([f.quadrant[0], f.quadrant[1], 0.0]) / np.sqrt(2)
        normal = (contact - centre) / radius
        np.testing.assert_allclose(point, contact + hand.tip_radius(1) * normal, atol=1e-12)


def test_the_ray_exit_by_newton_is_the_bracketed_root(monkeypatch):
    # diagonal_contact finds where a ray leaves the object by Newton on c(u, v) = s d; with
    # Newton switched off it brackets the root of the exact signed distance instead. The
    # two agree on random poses of three objects.
    import pinocchio as pin

    from fingerplan.model import grasp

    rng = np.random.default_rng(21)
    cases = []
    for surf in (egg(), sphere(1.2), ellipsoid(1.2, 0.9, 0.8)):
        obj = GraspedObject(surf, tip_radius=0.03)
        for _ in range(4):
            pose = pin.SE3(pin.exp3(0.5 * rng.normal(size=3)), 0.05 * rng.normal(size=3))
            cases += [(obj, pose, np.array([a, b, 0.0])) for a in (1.0, -1.0) for b in (1.0, -1.0)]
    newton = [grasp.diagonal_contact(obj, pose, d) for obj, pose, d in cases]
    solved = sum(grasp._ray_exit(obj, pose, d / np.linalg.norm(d), 1.0) is not None for obj, pose, d in cases)
    assert solved >= 0.9 * len(cases)
    monkeypatch.setattr(grasp, "_ray_exit", lambda *args, **kwargs: None)
    bracketed = [grasp.diagonal_contact(obj, pose, d) for obj, pose, d in cases]
    np.testing.assert_allclose(newton, bracketed, atol=1e-12)


def test_thesis_grasp_on_the_flat_ellipsoid():
    # (1.2, 0.9, 0.8) at the origin: the diagonal meets x^2/a^2 + y^2/b^2 = 1 at
    # s^2 (1/a^2 + 1/b^2) / 2 = 1.
    hand = load_thesis_hand()
    obj = GraspedObject(ellipsoid(1.2, 0.9, 0.8), tip_radius=hand.tip_radius(1))
    grasp = thesis_grasp(hand, obj, pose_from())
    s = np.sqrt(2.0 / (1 / 1.2**2 + 1 / 0.9**2))
    contacts = np.array([obj.object_surface.fitted_to_point(c) for c in grasp.fitted])
    np.testing.assert_allclose(np.linalg.norm(contacts, axis=1), s, atol=1e-12)


# -- radial charts: exact derivatives ---------------------------------------------------


def _fd_check(surface, u, v, h=1e-6, tol=5e-9):
    jets = np.array(surface._jets(u, v))
    du = (np.array(surface._jets(u + h, v)) - np.array(surface._jets(u - h, v))) / (2 * h)
    dv = (np.array(surface._jets(u, v + h)) - np.array(surface._jets(u, v - h))) / (2 * h)
    # c_u, c_v; c_uu, c_uv (by v of c_u), c_vv; the third derivatives.
    pairs = [(du[0], 1), (dv[0], 2), (du[1], 3), (dv[1], 4), (dv[2], 5), (du[3], 6), (dv[3], 7), (dv[4], 8), (dv[5], 9)]
    for fd, k in pairs:
        np.testing.assert_allclose(jets[k], fd, atol=tol * max(1.0, np.abs(jets[k]).max()))


def test_superquadric_chart_is_on_its_surface_with_exact_derivatives():
    s = superquadric(0.9, 0.8, 1.0, 4)
    rng = np.random.default_rng(2)
    for u, v in zip(rng.uniform(-1.3, 1.3, 6), rng.uniform(-np.pi, np.pi, 6)):
        p = s.point(u, v)
        assert np.sum((p / [0.9, 0.8, 1.0]) ** 4) == pytest.approx(1.0, abs=1e-13)
        _fd_check(s, u, v)


def test_an_exponent_2_superquadric_is_the_ellipsoid():
    e, q = ellipsoid(1.2, 0.9, 0.8), superquadric(1.2, 0.9, 0.8, 2)
    for p in np.random.default_rng(3).normal(size=(8, 3)):
        assert q.point_to_fitted(p)[2] == pytest.approx(e.point_to_fitted(p)[2], abs=1e-12)


def test_polynomial_radius_with_a_tilted_pole_has_exact_derivatives():
    rng = np.random.default_rng(4)
    coef = 0.01 * rng.normal(size=len(PolynomialRadius.basis(6)))
    coef[0] = 1.0
    for power in (0.0, 2.0):
        s = RadialSurface("p", PolynomialRadius(6, coef, power), centre=[0.1, 0.0, -0.2], pole_axis=[1.0, 1.0, 0.3])
        for u, v in zip(rng.uniform(-1.3, 1.3, 4), rng.uniform(-np.pi, np.pi, 4)):
            _fd_check(s, u, v)
        # the radius as values and as jets agree
        p = s.point(0.2, 0.4)
        d = (p - s.centre) / np.linalg.norm(p - s.centre)
        assert s.values(d[None])[0] == pytest.approx(np.linalg.norm(p - s.centre), abs=1e-13)


def test_a_constant_radius_is_a_sphere_wherever_its_pole_points():
    basis = PolynomialRadius.basis(4)
    coef = np.zeros(len(basis))
    coef[0] = 1.3
    s = RadialSurface("r", PolynomialRadius(4, coef), pole_axis=[0.0, 1.0, 0.0])
    for p in np.random.default_rng(5).normal(size=(6, 3)):
        assert s.point_to_fitted(p)[2] == pytest.approx(np.linalg.norm(p) - 1.3, abs=1e-12)
        assert np.linalg.norm(s.fitted_to_point(s.point_to_fitted(p)) - p) < 1e-12


def test_scale_scales_every_analytic_surface():
    for make in (egg, lambda scale: superquadric(scale=scale), lambda scale: ellipsoid(1.2, 0.9, 0.8, scale=scale)):
        base, big = make(scale=1.0), make(scale=0.1)
        assert np.allclose(big.point(0.3, 1.0), 0.1 * base.point(0.3, 1.0), atol=1e-15)
        rebuilt = surface_from_spec(big.spec)
        assert np.allclose(rebuilt.point(0.3, 1.0), big.point(0.3, 1.0), atol=1e-15)


# -- meshes ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def stl_files(tmp_path_factory):
    root = tmp_path_factory.mktemp("meshes")
    files = example_meshes()
    for name, mesh in files.items():
        mesh.export(root / f"{name}.stl")
    return {name: root / f"{name}.stl" for name in files}


@pytest.fixture(scope="module")
def meshes(stl_files):
    """The three meshes, loaded from their STL files (exact mesh objects)."""
    return {name: mesh_surface(path) for name, path in stl_files.items()}


def test_icosphere_fit_is_within_its_facets(stl_files):
    s = mesh_surface(stl_files["icosphere"], fit=True)
    # An icosphere of 3 subdivisions: its faces lie up to 1 - cos(edge angle) of the unit
    # sphere; a smooth fit cannot be closer than half the sagitta, nor farther than it.
    edges = trimesh.load(stl_files["icosphere"]).edges_unique_length
    sagitta = 1.0 - np.cos(np.max(edges) / np.sqrt(3.0))
    assert 0.25 * sagitta < s.fit_error <= sagitta
    # the chart is the unit sphere within the fit error
    for u, v in np.random.default_rng(6).uniform([-1.3, -np.pi], [1.3, np.pi], (10, 2)):
        assert abs(np.linalg.norm(s.point(u, v)) - 1.0) <= s.fit_error


@pytest.mark.parametrize("name", ["icosphere", "rounded_box", "pebble"])
def test_coal_distance_to_the_mesh_is_within_its_band_of_the_chart(meshes, name):
    obj = GraspedObject(meshes[name])
    pose = pose_from(translation=[0.1, -0.2, 0.3])
    rng = np.random.default_rng(7)
    for u, v, z in zip(rng.uniform(-1.3, 1.3, 30), rng.uniform(-np.pi, np.pi, 30), rng.uniform(-0.02, 0.1, 30)):
        p = obj.fitted_to_point([u, v, z], pose)
        d_coal, _ = obj.coal_distance(p, pose)
        assert abs(d_coal - z) <= 1.5 * obj.mesh_inset + 1e-9


def test_mesh_object_round_trips_through_its_spec(meshes):
    obj = GraspedObject(meshes["pebble"], tip_radius=0.03)
    back = GraspedObject.from_spec(json.loads(json.dumps(obj.spec())))
    for u, v in [(0.1, 0.2), (-1.0, 3.0), (1.2, -2.0)]:
        np.testing.assert_allclose(back.surface.point(u, v), obj.surface.point(u, v), atol=1e-12)
    assert back.mesh_inset == pytest.approx(obj.mesh_inset, abs=1e-12)


def test_mass_properties_of_a_sphere_closed_form():
    obj = GraspedObject(sphere(0.5), 96, 192)
    mass, com, inertia = obj.mass_properties(1000.0)
    exact = 1000.0 * 4.0 / 3.0 * np.pi * 0.5**3
    assert mass == pytest.approx(exact, rel=2e-3)
    np.testing.assert_allclose(com, 0.0, atol=1e-12)
    np.testing.assert_allclose(inertia, 0.4 * mass * 0.25 * np.eye(3), rtol=2e-3, atol=1e-9)


def test_bad_meshes_are_refused_with_the_reason(tmp_path, monkeypatch):
    with pytest.raises(InvalidInputError, match="no mesh file"):
        mesh_surface(tmp_path / "missing.stl")
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(b"\x00\x01 not a mesh")
    with pytest.raises(InvalidInputError):
        mesh_surface(garbage)
    ico = trimesh.creation.icosphere(2, 1.0)
    with pytest.raises(UnsupportedShapeError, match="not closed"):
        mesh_surface((ico.vertices, ico.faces[:-3]))
    # A torus is not convex: refused, unless its hull is asked for.
    torus = trimesh.creation.torus(1.0, 0.3)
    with pytest.raises(UnsupportedShapeError, match="not convex") as err:
        mesh_surface(torus)
    assert err.value.measured > err.value.limit
    # A ball with pits: refused as it is, planned on its hull with convex_hull.
    dented = trimesh.creation.icosphere(3, 1.0)
    dented.vertices[::60] *= 0.7
    with pytest.raises(UnsupportedShapeError, match="convex_hull=True"):
        mesh_surface(dented)
    hull = mesh_surface(dented, convex_hull=True, fit=True)
    assert 0 < hull.fit_error < 0.01
    assert len(mesh_surface(dented, convex_hull=True).faces) == len(dented.convex_hull.faces)
    # A cube's flat faces admit no convex smooth chart within 1% of its radius; exactly, it is an object.
    with pytest.raises(UnsupportedShapeError, match="no convex smooth chart"):
        mesh_surface(trimesh.creation.box([1.0, 1.0, 1.0]), fit=True)
    assert mesh_surface(trimesh.creation.box([1.0, 1.0, 1.0])).volume == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(InvalidInputError):
        mesh_surface(ico, scale=-1.0)
    # Arrays that are no mesh: named, not an IndexError or ValueError from deep inside.
    tetra = [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]
    with pytest.raises(InvalidInputError, match="face index 7 is outside the 4 vertices"):
        mesh_surface((np.eye(4)[:, :3], [[0, 1, 7], *tetra[1:]]))
    with pytest.raises(InvalidInputError, match="mesh vertices must be numbers"):
        mesh_surface(([["a", "b", "c"]] * 4, tetra))
    with pytest.raises(InvalidInputError, match="integer triangles"):
        mesh_surface((np.eye(4)[:, :3], np.array(tetra, dtype=float)))
    # More triangles than the fit can take in memory: refused before the fit.
    fine = trimesh.creation.icosphere(subdivisions=1)
    monkeypatch.setattr(mesh_module, "MAX_FACES", len(fine.faces) - 1)
    with pytest.raises(InvalidInputError, match=f"has {len(fine.faces)} triangles; at most"):
        mesh_surface(fine)


def test_named_objects():
    assert named_surface("egg").name == "egg"
    assert named_surface("sphere:0.8").point(0.0, 0.0)[0] == pytest.approx(0.8)
    assert named_surface("ellipsoid:1.2,0.9,0.8", scale=0.5).point(0.0, 0.0)[0] == pytest.approx(0.6)
    for bad in ("blob", "sphere:1,2", "sphere:big", "nothing.stl", "ellipsoid:1,2"):
        with pytest.raises(InvalidInputError):
            named_surface(bad)


# -- planning on every object ----------------------------------------------------------

OBJECTS = {
    "egg": (lambda m: egg(), (0.0, 0.0, 0.0)),
    "sphere": (lambda m: sphere(1.0), (0.0, 0.0, 0.0)),
    "sphere_off_centre": (lambda m: sphere(1.0), (0.05, -0.05, 0.15)),
    "ellipsoid_flat": (lambda m: ellipsoid(1.2, 0.9, 0.8), (0.0, 0.0, 0.0)),
    "ellipsoid_tall": (lambda m: ellipsoid(0.9, 0.8, 1.2), (0.0, 0.0, 0.0)),
    "superquadric": (lambda m: superquadric(0.9, 0.8, 1.0, 4), (0.0, 0.0, 0.0)),
    "icosphere_stl": (lambda m: m["icosphere"], (0.0, 0.0, 0.1)),
    "rounded_box_stl": (lambda m: m["rounded_box"], (0.0, 0.0, 0.0)),
    "pebble_stl": (lambda m: m["pebble"], (0.0, 0.0, 0.0)),
}
SELECTED = PlannerSettings(contacts=SelectedContacts())


def _task(kind, setup, position):
    if kind == "regrasp":
        start = select_contacts(setup, np.eye(3), position)
        new = regrasp_contacts(setup, np.eye(3), position, start.fitted)
        return regrasp_task(new.fitted[:, :2], position=position)
    axis = {"rotate_x": [1.0, 0.0, 0.0], "rotate_z": [0.0, 0.0, 1.0]}[kind]
    return rotation_task(axis, np.radians(20.0), position=position)


# Every object once, every kind of task on three objects (one of them a mesh read from STL);
# examples/objects.py runs all 27 pairs.
CASES = [
    ("egg", "rotate_x"),
    ("icosphere_stl", "rotate_x"),
    ("sphere_off_centre", "rotate_x"),
    ("ellipsoid_flat", "rotate_z"),
    ("pebble_stl", "rotate_z"),
    ("superquadric", "rotate_z"),
    ("ellipsoid_tall", "regrasp"),
    ("rounded_box_stl", "regrasp"),
    ("sphere", "regrasp"),
]


def test_the_cases_cover_every_object_and_every_kind_with_a_mesh():
    assert sorted(name for name, _ in CASES) == sorted(OBJECTS)
    for kind in ("rotate_x", "rotate_z", "regrasp"):
        assert any(name.endswith("_stl") for name, k in CASES if k == kind)


@pytest.mark.slow
@pytest.mark.parametrize(("name", "kind"), CASES)
def test_every_object_is_planned_and_verified_with_coal_strata(meshes, name, kind):
    make, position = OBJECTS[name]
    setup = ManipulationSetup(obj=GraspedObject(make(meshes)))
    plan = plan_with(_task(kind, setup, np.array(position)), setup, planner="decomposed", settings=SELECTED)
    report = plan.report
    assert report.ok, report.failures
    # coal identified every sample's stratum as the planned one, and the lifted fingers
    # were resolved but for a few samples at lift-off and touch-down
    assert report.coal_stratum_mismatches == 0 and report.stratum_mismatches == 0
    assert report.identification_band == pytest.approx(1e-6 + 1.5 * setup.obj.mesh_inset)
    lifted = sum(n * (4 - len(s) + 1) for s, n in report.strata.items() if s != "S1234")
    assert report.coal_unresolved <= 0.1 * lifted
    if kind == "regrasp":
        assert set(report.strata) > {"S1234"}


def _mesh_setup_with_moved_mesh(surface, factor):
    """The same planning surface, its collision mesh scaled by ``factor`` about the centre: a tampered object."""
    vertices = surface.centre + factor * (surface.vertices - surface.centre)

    class Moved(MeshOffset):
        def tessellate(self, n_u=64, n_v=128):
            return Tessellation(vertices, surface.faces, surface.radius)

    moved = Moved(surface.name, surface.vertices, surface.faces, surface.radius, surface.centre, surface.spec)
    return ManipulationSetup(obj=GraspedObject(moved))


@pytest.mark.slow
def test_mesh_plan_reverified_from_its_file_and_a_moved_mesh_fails_on_coal(meshes, tmp_path, capsys):
    setup = ManipulationSetup(obj=GraspedObject(meshes["icosphere"]))
    plan = plan_with(rotation_task([0, 0, 1], np.radians(20.0), position=[0, 0, 0.1]), setup, "decomposed", SELECTED)
    path = tmp_path / "ico.json"
    export_plan(plan, path)
    # From the file alone: the plan carries its hand and its mesh.
    assert cli_main(["verify", str(path)]) == 0
    assert "coal stratum mismatches  0" in capsys.readouterr().out
    loaded = load_plan(path)
    assert verify(loaded, loaded.setup()).ok
    # The same joints against a mesh 1% larger (chart unchanged): coal finds the lifted
    # and the touching fingers where the plan does not say, and names them.
    report = verify(loaded, _mesh_setup_with_moved_mesh(meshes["icosphere"], 1.01))
    assert not report.ok and report.coal_stratum_mismatches > 0
    assert any("coal finds finger" in f for f in report.failures)
    assert report.stratum_mismatches == 0  # the exact check alone would not see it
