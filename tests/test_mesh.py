"""Mesh bodies: every supported format loads the same, welding is exact, bad files are one line and exit 2."""
import importlib.util
import subprocess
import sys

import meshio
import numpy as np
import pytest
from conftest import ROOT

from softbody.builders.mesh import bend_pairs, fill_lattice, mesh_springs, winding_number
from softbody.builders.meshfile import load_mesh

spec = importlib.util.spec_from_file_location("make_meshes", ROOT / "meshes" / "make_meshes.py")
make_meshes = importlib.util.module_from_spec(spec)
spec.loader.exec_module(make_meshes)


def softbody(*args):
    return subprocess.run([sys.executable, "-m", "softbody", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, timeout=600)


def spring_set(points, pairs):
    """Springs as sets of end-point coordinates, so node order does not matter."""
    return {tuple(sorted((tuple(np.round(points[i], 9)), tuple(np.round(points[j], 9))))) for i, j in pairs}


def all_springs(mesh):
    return np.concatenate(list(mesh_springs(mesh, bend=True).values()))


SURFACE_FORMATS = ["obj", "stl", "ply", "off", "vtk", "vtu", "msh"]
VOLUME_FORMATS = ["vtk", "vtu", "msh"]


def write(path, points, kind, cells):
    options = {"file_format": "gmsh22", "binary": False} if path.suffix == ".msh" else {}
    if path.suffix == ".msh":
        tags = [np.ones(len(cells), np.int32)]
        mesh = meshio.Mesh(points, [(kind, cells)], cell_data={"gmsh:physical": tags, "gmsh:geometrical": tags})
    else:
        mesh = meshio.Mesh(points, [(kind, cells.astype(np.int32))])
    meshio.write(path, mesh, **options)


@pytest.mark.parametrize("fmt", SURFACE_FORMATS)
def test_surface_round_trip(fmt, tmp_path):
    points, tris = make_meshes.icosphere(1)
    reference = load_mesh_from(points, "triangle", tris, tmp_path / "ref.vtu")
    write(tmp_path / f"s.{fmt}", points, "triangle", tris)
    mesh = load_mesh(tmp_path / f"s.{fmt}")
    assert mesh.kind == "shell" and len(mesh.points) == len(points) == 42
    assert spring_set(mesh.points, all_springs(mesh)) == spring_set(reference.points, all_springs(reference))
    assert len(all_springs(mesh)) == 120 + 120  # 120 edges, and a bend spring across each (closed surface)


@pytest.mark.parametrize("fmt", VOLUME_FORMATS)
def test_volume_round_trip(fmt, tmp_path):
    points, tets = make_meshes.tet_cube(2)
    write(tmp_path / f"c.{fmt}", points, "tetra", tets)
    mesh = load_mesh(tmp_path / f"c.{fmt}")
    assert mesh.kind == "solid" and len(mesh.points) == 27 and len(mesh.cells["tetra"]) == 48
    expected = {tuple(sorted(e)) for t in tets for e in ((t[a], t[b]) for a in range(4) for b in range(a + 1, 4))}
    assert spring_set(mesh.points, all_springs(mesh)) == spring_set(points, expected)


def load_mesh_from(points, kind, cells, path):
    write(path, points, kind, cells)
    return load_mesh(path)


def test_legacy_vtk_that_meshio_cannot_read_goes_through_pyvista(tmp_path):
    import pyvista as pv

    pv.Sphere(theta_resolution=8, phi_resolution=6).save(tmp_path / "s.vtk")  # POLYDATA: meshio refuses it
    mesh = load_mesh(tmp_path / "s.vtk")
    assert mesh.report.reader == "pyvista" and mesh.kind == "shell"
    assert mesh.report.boundary_edges == 0 and len(mesh.cells["triangle"]) == 64


def test_welding_merges_exact_duplicates_only(tmp_path):
    # two triangles sharing an edge, stored with their corners repeated, plus one vertex 1e-12 off
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [1e-12, 0, 0]], float)
    write(tmp_path / "w.vtu", p, "triangle", np.array([[0, 1, 2], [3, 4, 5], [6, 1, 4]]))
    mesh = load_mesh(tmp_path / "w.vtu")
    assert mesh.report.welded == 2 and len(mesh.points) == 5
    np.testing.assert_array_equal(mesh.points, p[[0, 1, 2, 4, 6]])  # first-occurrence order, nothing moved
    np.testing.assert_array_equal(mesh.cells["triangle"], [[0, 1, 2], [1, 3, 2], [4, 1, 3]])


def test_degenerate_cells_dropped_and_counted(tmp_path):
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [5, 5, 5]], float)
    write(tmp_path / "d.vtu", p, "triangle", np.array([[0, 1, 2], [0, 1, 3], [1, 1, 2]]))
    mesh = load_mesh(tmp_path / "d.vtu")
    assert mesh.report.degenerate == {"triangle": 2} and mesh.report.unused == 2 and len(mesh.points) == 3
    assert any("dropped 2 degenerate triangle" in w for w in mesh.report.warnings())


def test_non_manifold_edges_counted(tmp_path):
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    write(tmp_path / "n.vtu", p, "triangle", np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]]))
    report = load_mesh(tmp_path / "n.vtu").report
    assert report.non_manifold_edges == 1 and report.boundary_edges == 6


def test_bend_springs_join_the_vertices_opposite_each_interior_edge():
    np.testing.assert_array_equal(np.sort(bend_pairs(np.array([[0, 1, 2], [2, 1, 3]])), axis=1), [[0, 3]])


def test_hexahedra_get_face_diagonals(tmp_path):
    p = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], float)
    write(tmp_path / "h.vtu", p, "hexahedron", np.array([[0, 1, 3, 2, 4, 5, 7, 6]]))
    springs = mesh_springs(load_mesh(tmp_path / "h.vtu"))
    assert len(springs["structural"]) == 12 and len(springs["shear"]) == 12


def test_lattice_fill_of_a_sphere(tmp_path):
    points, tris = make_meshes.icosphere(2)
    write(tmp_path / "s.vtu", points, "triangle", tris)
    mesh = load_mesh(tmp_path / "s.vtu")
    nodes, pairs = fill_lattice(mesh, mesh.points, 6)
    r = np.linalg.norm(nodes, axis=1)
    grid = np.array([[x, y, z] for x in np.linspace(-1, 1, 6) for y in np.linspace(-1, 1, 6) for z in np.linspace(-1, 1, 6)])
    assert len(nodes) == (np.linalg.norm(grid, axis=1) < 0.95).sum() and r.max() < 1
    assert len(pairs["attach"]) == 4 * len(points) and pairs["attach"][:, 1].min() >= len(points)
    np.testing.assert_allclose(winding_number(np.array([[0, 0, 0], [2, 0, 0]]), mesh.points, tris), [1, 0], atol=1e-9)


BROKEN = {
    "missing": (None, "file not found"),
    "empty": ("", "empty file"),
    "truncated": ("v 0 0 0\nv 1 0 0\nv 0 1\nf 1 2 3\n", "cannot read mesh"),
    "NaN coordinates": ("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "1 vertices have non-finite coordinates"),
    "zero-area triangles": ("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 3 2\n", "all 2 cells are degenerate (zero area)"),
    "only lines": ("v 0 0 0\nv 1 0 0\nl 1 2\n", "holds no triangle, quad, tetra, hexahedron cells"),
}


@pytest.mark.parametrize("case", list(BROKEN))
def test_broken_file_is_one_line_and_exit_2(case, tmp_path):
    text, message = BROKEN[case]
    path = tmp_path / "broken.obj"
    if text is not None:
        path.write_text(text)
    r = softbody("info", path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and message in lines[0], r.stderr
    assert r.stdout == ""


def test_unsupported_cell_type_is_one_line_and_exit_2(tmp_path):
    meshio.write(tmp_path / "w.vtu", meshio.Mesh(np.random.rand(6, 3), [("wedge", np.array([[0, 1, 2, 3, 4, 5]]))]))
    r = softbody("info", tmp_path / "w.vtu")
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        f"error: {tmp_path / 'w.vtu'}: unsupported cell type wedge (1); softbody builds from triangle, quad, tetra, "
        "hexahedron cells"]


def test_broken_mesh_in_a_scene_names_scene_key_and_file(tmp_path):
    (tmp_path / "m.obj").write_text(BROKEN["NaN coordinates"][0])
    scene = tmp_path / "s.toml"
    scene.write_text('[simulation]\nduration = 0.1\n[[body]]\ntype = "mesh"\nfile = "m.obj"\n')
    r = softbody("run", scene, "--out", tmp_path / "out", "--quiet")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {scene}: body[0].file: {tmp_path / 'm.obj'}: 1 vertices")


def test_fill_needs_a_closed_surface(tmp_path):
    write(tmp_path / "open.vtu", np.eye(3), "triangle", np.array([[0, 1, 2]]))
    r = softbody("info", tmp_path / "open.vtu", "--fill-resolution", "4")
    assert r.returncode == 2 and "needs a closed surface; this one has 3 boundary" in r.stderr


def test_info_reports_what_a_run_builds():
    r = softbody("info", "meshes/torus.obj", "--stiffness", "500", "--mass", "2", "--bend-stiffness", "10")
    assert r.returncode == 0, r.stderr
    assert "288 points; cells: quad 288" in r.stdout and "builds a shell" in r.stdout
    assert "springs:    1728 (structural 576, shear 576, bend 576)" in r.stdout
    assert "s suggested" in r.stdout


def test_committed_meshes_are_small_and_clean():
    for name in ("icosphere.stl", "torus.obj", "cube_tets.msh", "blob.ply"):
        path = ROOT / "meshes" / name
        assert path.stat().st_size < 1_000_000
        report = load_mesh(path).report
        assert report.boundary_edges == report.non_manifold_edges == 0 and not any(report.degenerate.values())


def test_file_meshes_are_simulated_in_spatial_order_and_written_in_file_order(tmp_path):
    """A mesh whose vertices come shuffled is simulated in Z-order (springs join nodes close in memory),
    while pins, probes and the output keep the file's numbering."""
    import meshio as _meshio

    from softbody.model import Model
    from softbody.scene import load_scene

    points, tets = make_meshes.tet_cube(6)
    shuffle = np.random.default_rng(1).permutation(len(points))
    where = np.argsort(shuffle)  # file vertex of original point p: where[p]
    write(tmp_path / "cube.vtu", points[shuffle], "tetra", where[tets])
    corner = int(where[np.argmin(points.sum(axis=1))])  # a file index, pinned below
    probe = int(where[np.argmax(points.sum(axis=1))])
    (tmp_path / "s.toml").write_text(f"""
[simulation]
duration = 0.05
dt = 1e-4
frame_rate = 100
[[body]]
name = "cube"
type = "mesh"
file = "cube.vtu"
stiffness = 500
damping = 0.5
node_mass = 0.01
pin = [{corner}]
[[probe]]
name = "tip"
body = "cube"
node = {probe}
""")
    model = Model.from_scene(load_scene(tmp_path / "s.toml"))
    body = model.bodies[0]
    spread = lambda pairs: np.abs(np.diff(pairs, axis=1)).mean()  # noqa: E731  (mean |i - j| over springs)
    file_pairs = body.order[model.spring_ij]  # the same springs in the file's numbering ...
    grid_pairs = shuffle[file_pairs]  # ... and in the unshuffled grid's row order
    # shuffled file: ~n/3 = 114; the grid's own row order: 31; Z-order: as close as the grid's
    assert spread(model.spring_ij) < 1.1 * spread(grid_pairs) < 0.4 * spread(file_pairs)
    assert model.node_pinned.sum() == 1 and model.node_pinned[body.node(corner)]
    assert model.locate(int(model.probe_node[0])) == ("cube", probe)

    out = tmp_path / "out"
    r = softbody("run", tmp_path / "s.toml", "--out", out)
    assert r.returncode == 0, r.stderr
    frames = sorted((out / "frames").glob("cube_*.vtu"))
    first, last = _meshio.read(frames[0]), _meshio.read(frames[-1])
    assert np.allclose(first.points, points[shuffle], atol=1e-6)  # file order, file positions
    assert np.array_equal(first.cells_dict["tetra"], where[tets])
    assert np.allclose(last.points[corner], points[shuffle][corner], atol=1e-6)  # the pinned file vertex stayed
    tip = np.loadtxt(out / "probes.csv", delimiter=",", skiprows=1, usecols=(2, 3, 4))[-1]
    assert np.allclose(tip, last.points[probe], atol=1e-5)  # the probe follows the file's vertex
