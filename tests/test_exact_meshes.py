"""Mesh objects planned on exactly: the surface at the fingertip radius from the mesh (issue 34, item 1)."""

import coal
import numpy as np
import pytest
import trimesh

from fingerplan.cli import main as cli_main
from fingerplan.errors import UnsupportedShapeError
from fingerplan.model.closest import EDGE, FACE, VERTEX, TriangleMesh
from fingerplan.model.contacts import GraspedObject, pose_from
from fingerplan.model.meshes import fibonacci_directions, mesh_surface
from fingerplan.model.surfaces import ChartSurface


def _hull_of_bumpy_ellipsoid(points=400, seed=1):
    """The issue's pebble: the convex hull of 400 points on a bumpy ellipsoid about 1.4 m across."""
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((points, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = 1.0 / np.sqrt((d[:, 0] / 0.7) ** 2 + (d[:, 1] / 0.6) ** 2 + (d[:, 2] / 0.55) ** 2)
    r *= 1 + 0.03 * np.sin(3 * d[:, 0]) * np.cos(2 * d[:, 1])
    return trimesh.convex.convex_hull(d * r[:, None])


@pytest.fixture(scope="module")
def pebble():
    return _hull_of_bumpy_ellipsoid()


@pytest.fixture(scope="module")
def cube():
    return trimesh.creation.box([1.2, 1.2, 1.2])


def _coal_convex(mesh):
    verts = coal.StdVec_Vec3s()
    verts.extend([np.asarray(v, dtype=float) for v in mesh.vertices])
    tris = coal.StdVec_Triangle()
    tris.extend([coal.Triangle(int(a), int(b), int(c)) for a, b, c in mesh.faces])
    return coal.Convex(verts, tris)


def test_the_fit_refused_the_pebble_the_exact_object_takes_it(pebble):
    with pytest.raises(UnsupportedShapeError, match="no convex smooth chart"):
        mesh_surface(pebble, fit=True)
    assert mesh_surface(pebble).volume == pytest.approx(pebble.volume, rel=1e-12)


@pytest.mark.parametrize("which", ["pebble", "cube"])
def test_fingertip_centres_are_at_the_radius_from_the_mesh_by_coal(which, pebble, cube):
    mesh = pebble if which == "pebble" else cube
    radius = 0.03
    obj = GraspedObject(mesh_surface(mesh), tip_radius=radius)
    pose = pose_from(translation=[0.1, -0.2, 0.3])
    geometry = _coal_convex(mesh)
    request = coal.DistanceRequest()
    rng = np.random.default_rng(2)
    uv = np.column_stack([rng.uniform(-1.45, 1.45, 200), rng.uniform(-np.pi, np.pi, 200)])
    centres = np.array([obj.fitted_to_point([u, v, 0.0], pose) for u, v in uv])
    for p in centres:
        result = coal.DistanceResult()
        gap = coal.distance(
            coal.Sphere(radius),
            coal.Transform3s(np.eye(3), p),
            geometry,
            coal.Transform3s(pose.rotation, pose.translation),
            request,
            result,
        )
        assert abs(gap) <= 1e-9
    # and the object's own band needs no widening: the chart is the mesh's exact offset
    assert obj.mesh_inset == 0.0


def _fd(surface, u, v, h=1e-6):
    fu = (surface.funcs_many(u + h, v) - surface.funcs_many(u - h, v)) / (2 * h)
    fv = (surface.funcs_many(u, v + h) - surface.funcs_many(u, v - h)) / (2 * h)
    return fu, fv


@pytest.mark.parametrize("which", ["pebble", "cube"])
def test_chart_derivatives_are_exact_piece_by_piece(which, pebble, cube):
    surface = mesh_surface(pebble if which == "pebble" else cube).fingertip_surface(0.05)
    rng = np.random.default_rng(3)
    u, v = rng.uniform(-1.4, 1.4, 400), rng.uniform(-np.pi, np.pi, 400)
    f = surface.funcs_many(u, v)
    fu, fv = _fd(surface, u, v)
    np.testing.assert_allclose(fu[0], f[1], atol=1e-8)
    np.testing.assert_allclose(fv[0], f[2], atol=1e-8)
    # The second derivatives are those of the piece (face, edge cylinder, vertex cap) a
    # point lies on: compared where the finite differences stay on one piece.
    h = 1e-6
    d = surface.funcs_many(u, v)[0] - surface.centre
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    here = surface.radii(d)[1].triangle
    same = np.ones(len(u), dtype=bool)
    for du, dv in ((h, 0), (-h, 0), (0, h), (0, -h)):
        c = surface.funcs_many(u + du, v + dv)[0] - surface.centre
        hit = surface.radii(c / np.linalg.norm(c, axis=1, keepdims=True))[1]
        same &= hit.triangle == here
    assert same.sum() >= 300
    np.testing.assert_allclose(fu[1][same], f[3][same], atol=2e-6)
    np.testing.assert_allclose(fv[1][same], f[4][same], atol=2e-6)
    np.testing.assert_allclose(fv[2][same], f[5][same], atol=2e-6)


def test_a_contact_crossing_a_cube_edge_and_vertex_cap_stays_on_a_c1_surface(cube):
    radius = 0.05
    surface = mesh_surface(cube).fingertip_surface(radius)
    # From the middle of the +x face over the edge x = y = 0.6 to the corner (0.6, 0.6, 0.6).
    t = np.linspace(0.0, 1.0, 4001)
    ends = np.array([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 1.0, 1.0]])
    s = t[:, None]
    d = np.vstack([(1 - s) * ends[0] + s * ends[1], (1 - s) * ends[1] + s * ends[2]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rho, near = surface.radii(d)
    points = surface.centre + rho[:, None] * d
    seen = set(near.feature.tolist())
    assert seen == {FACE, EDGE, VERTEX}
    # on the surface: at the radius from the mesh, by a closest-point query of its own
    np.testing.assert_allclose(TriangleMesh(cube.vertices, cube.faces).closest(points).distance, radius, atol=1e-13)
    # C1: the normal turns continuously across the seams (no step larger than the path's
    # own turn rate allows), and the fitted round trip holds at every sample
    normals = (points - near.point) / radius
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    turns = np.linalg.norm(np.diff(normals, axis=0), axis=1)
    assert np.all(turns <= steps / radius * (1 + 1e-6) + 1e-12)
    uvz = surface.points_to_fitted(points + 0.01 * normals)
    np.testing.assert_allclose(uvz[:, 2], 0.01, atol=1e-13)
    np.testing.assert_allclose(surface.fitted_to_points(uvz), points + 0.01 * normals, atol=1e-12)
    # and the normal is the chart's own (c_v x c_u), not just the nearest point's direction
    _, _, n_chart = surface.frames_many(uvz[::50, :2])
    np.testing.assert_allclose(n_chart, normals[::50], atol=1e-9)


def test_points_inside_project_exactly_too(cube):
    surface = mesh_surface(cube).fingertip_surface(0.05)
    p = np.array([[0.5, 0.1, -0.2], [0.1, 0.2, 0.59], [0.3, 0.3, 0.3]])
    uvz = surface.points_to_fitted(p)
    np.testing.assert_allclose(uvz[:, 2], [-(0.1 + 0.05), -(0.01 + 0.05), -(0.3 + 0.05)], atol=1e-14)
    np.testing.assert_allclose(surface.fitted_to_points(uvz), p, atol=1e-13)


def test_the_tip_surface_tessellates_outside_the_mesh(cube):
    surface = mesh_surface(cube).fingertip_surface(0.05)
    assert isinstance(surface, ChartSurface)
    tess = surface.tessellate(16, 32)
    dist = TriangleMesh(cube.vertices, cube.faces).closest(tess.vertices).distance
    np.testing.assert_allclose(dist, 0.05, atol=1e-13)
    dirs = fibonacci_directions(50)
    assert np.all(surface.radii(dirs)[0] > 0.6)


@pytest.mark.slow
@pytest.mark.parametrize(("which", "args"), [("pebble", []), ("cube", ["--axis", "0,0,1"])])
def test_the_pebble_and_the_sharp_cube_plan_and_reverify_from_their_files(which, args, pebble, cube, tmp_path):
    stl = tmp_path / f"{which}.stl"
    (pebble if which == "pebble" else cube).export(stl)
    out = tmp_path / f"{which}.json"
    assert cli_main(["plan", "--object", str(stl), "--angle", "30", *args, "--out", str(out), "--quiet"]) == 0
    assert cli_main(["verify", str(out)]) == 0
    # A plan on the mesh, verified against the same file's mesh moved 2 mm: refused.
    moved = tmp_path / f"{which}_moved.stl"
    mesh = (pebble if which == "pebble" else cube).copy()
    mesh.apply_translation([0.002, 0.0, 0.0])
    mesh.export(moved)
    assert cli_main(["verify", str(out), "--object", str(moved)]) != 0


def test_the_everyday_set_loads_at_both_scales_with_measured_convexity():
    from fingerplan.model.object_set import everyday_objects

    for size in (2.0, 0.07):
        shapes = everyday_objects(size)
        assert len(shapes) == 15
        for name, shape in shapes.items():
            mesh = shape.mesh
            assert mesh.is_watertight, name
            np.testing.assert_allclose(mesh.center_mass, 0.0, atol=1e-9 * size)
            assert 0.5 * size <= float(np.max(mesh.extents[:2])) <= 1.3 * size, name
            # convex is measured: the hull's volume within 0.1 % of the mesh's
            assert shape.convex == (mesh.convex_hull.volume <= 1.001 * mesh.volume), name
            if shape.convex:
                surface = mesh_surface(mesh)
            else:
                with pytest.raises(UnsupportedShapeError, match="not convex"):
                    mesh_surface(mesh)
                surface = mesh_surface(mesh, convex_hull=True)
            assert surface.volume == pytest.approx(mesh.convex_hull.volume, rel=1e-9), name
        assert {n for n, s in shapes.items() if not s.convex} == {"bottle", "pear", "peanut", "noisy_scan"}


def test_the_object_benchmark_writes_its_table(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_objects.py"
    out = tmp_path / "objects.json"
    done = subprocess.run(
        [sys.executable, str(script), "--only", "icosahedron,cube", "--tasks", "regrasp", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(out.read_text())
    assert result["totals"]["objects"] == 2 and result["totals"]["regrasps"] == 2
    for row in result["tasks"]:
        assert row["verified"] == ("reason" not in row)
        if row["verified"]:
            assert row["max_contact_slip_m"] < 1e-9 and row["coal_stratum_mismatches"] == 0
    table = subprocess.run(
        [sys.executable, str(script), "--table", str(out)], capture_output=True, text=True, timeout=120
    )
    rows = [line for line in table.stdout.splitlines() if line.startswith(("| icosahedron", "| cube"))]
    assert len(rows) == 2 and all(("yes (" in r) != ("| no (" in r) for r in rows), table.stdout
    bad = subprocess.run([sys.executable, str(script), "--only", "teapot"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "unknown objects ['teapot']" in bad.stderr


def test_the_review_cases_cache_limit_empty_queries_points_on_faces_and_offsets(cube, monkeypatch):
    from fingerplan.model import mesh_offset
    from fingerplan.model.shapes import offset_surface

    surface = mesh_surface(cube).fingertip_surface(0.01)
    # A request larger than what the cache keeps is still answered whole.
    monkeypatch.setattr(mesh_offset, "CACHE_POINTS", 2)
    u, v = np.array([0.1, 0.2, 0.3]), np.array([0.4, 0.5, 0.6])
    surface.funcs_many(u[:1], v[:1])
    np.testing.assert_allclose(surface.funcs_many(u, v)[0], surface._solve(u, v)[0], atol=0)
    # No points: no rows (as the other charts).
    assert surface.frames_many(np.zeros((0, 2)))[0].shape == (0, 3)
    # Points on the mesh's faces (distance 0 to round-off) project along the face's normal.
    rng = np.random.default_rng(5)
    on_face = np.column_stack([np.full(50, 0.6), rng.uniform(-0.5, 0.5, 50), rng.uniform(-0.5, 0.5, 50)])
    uvz = surface.points_to_fitted(on_face)
    np.testing.assert_allclose(uvz[:, 2], -0.01, atol=1e-14)
    np.testing.assert_allclose(surface.fitted_to_points(uvz), on_face, atol=1e-12)
    # An offset of a fingertip surface is that much farther from the mesh.
    farther = offset_surface(surface, 0.02)
    assert farther.radius == pytest.approx(0.03)
    assert offset_surface(mesh_surface(cube), 0.02).radius == pytest.approx(0.02)
