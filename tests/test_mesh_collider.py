"""Mesh colliders: distance grid against the exact sphere, resting contact, cloth on a mesh sphere, bad files."""
import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT, one_node, simulate

M, K, G = 1.0, 1.0e4, 9.81
ICOSPHERE = str(ROOT / "meshes" / "icosphere.stl")


def icosphere_inradius():
    """Distance from the centre to the nearest face of the unit icosphere (its largest faceting error is 1 - this)."""
    from softbody.builders.meshfile import load_mesh

    m = load_mesh(ICOSPHERE)
    a, b, c = (m.points[m.triangles()[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    return float(np.min(np.abs(np.einsum("ij,ij->i", n, a)) / np.linalg.norm(n, axis=1)))


def test_grid_distance_matches_sphere_inside_and_outside():
    from softbody.builders.colliders import collider_arrays
    from softbody.colliders import MESH
    from softbody.scene import parse_scene

    data = {"simulation": {"duration": 1.0}, "body": [{"type": "points", "positions": [[0, 5, 0]]}],
            "collider": [{"shape": "mesh", "file": ICOSPHERE, "resolution": 32, "margin": 0.3}]}
    col = collider_arrays(parse_scene(data).collider[0])
    assert col.kind == MESH and col.sdf.signed
    h = col.sdf.h
    q = np.random.default_rng(1).uniform(-1.25, 1.25, (20000, 3))
    exact = np.linalg.norm(q, axis=1) - 1.0
    phi = col.signed_distance(q)
    facet = 1.0 - icosphere_inradius()  # the mesh lies between the inscribed sphere and the unit sphere
    # a 1-Lipschitz distance interpolated trilinearly stays within half a cell, plus the faceting
    assert np.abs(phi - exact).max() < facet + 0.5 * h
    clear = np.abs(exact) > facet + h
    assert np.all(np.sign(phi[clear]) == np.sign(exact[clear]))  # inside is negative


def plane_obj(path, half=2.0):
    """A square of two triangles in y = 0 (an open mesh)."""
    path.write_text(f"v {-half} 0 {-half}\nv {half} 0 {-half}\nv {half} 0 {half}\nv {-half} 0 {half}\n"
                    "f 1 2 3\nf 1 3 4\n")
    return path


@pytest.mark.parametrize("side", [1.0, -1.0], ids=["above", "below"])
def test_node_rests_on_triangulated_plane_at_mg_over_k(tmp_path, side):
    r = 0.02
    data = one_node([0.3, side * r, 0.1], mass=M, radius=r, duration=1.0, dt=2e-4, gravity=[0, -side * G, 0])
    data["simulation"]["probe_rate"] = 10.0
    data["collider"] = [{"shape": "mesh", "file": str(plane_obj(tmp_path / "plane.obj")), "stiffness": K,
                         "damping": 2 * 0.5 * math.sqrt(K * M)}]
    p = simulate(data).probes["p"]
    assert abs(p[-1, 5]) < 1e-9  # at rest
    assert r - side * p[-1, 2] == pytest.approx(M * G / K, rel=0.02)  # an open sheet holds from both sides


def settled_cloth(collider, radius, thickness):
    from softbody.scene import parse_scene
    from softbody.simulation import Simulation

    data = {"simulation": {"duration": 1.0, "frame_rate": 10},
            "body": [{"type": "cloth", "name": "c", "origin": [-0.3, radius + 0.05, -0.3], "size": [0.6, 0.6],
                      "resolution": [12, 12], "mass": 0.1, "stiffness": 200.0, "damping": 0.05,
                      "radius": thickness, "shear": {"stiffness": 50.0, "damping": 0.02}}],
            "collider": [{**collider, "stiffness": 500.0, "damping": 0.2, "friction": 0.5}]}
    sim = Simulation(parse_scene(data))
    sim.run()
    return sim.fields.state(sim.integrator.src)[0]


def test_cloth_on_mesh_sphere_matches_analytic_sphere(tmp_path):
    # a 1280-face icosphere: its faces lie within 0.4 % of the sphere (the 320-face one in meshes/
    # sits 1.5 % inside at face centres, which alone would use up the 1 % tolerance)
    import meshio

    sys.path.insert(0, str(ROOT / "meshes"))
    from make_meshes import icosphere

    pts, tris = icosphere(3)
    fine = tmp_path / "icosphere3.stl"
    meshio.write(fine, meshio.Mesh(pts, [("triangle", tris)]))
    radius, thickness = 0.5, 0.01
    ball = settled_cloth({"shape": "sphere", "center": [0, 0, 0], "radius": radius}, radius, thickness)
    mesh = settled_cloth({"shape": "mesh", "file": str(fine), "scale": radius, "resolution": 48}, radius, thickness)
    target = radius + thickness
    for x in (ball, mesh):
        d = np.linalg.norm(x, axis=1)
        touching = d < target + 0.02 * radius
        assert touching.sum() > 20  # it settled on the top of the ball
        assert d[touching].mean() == pytest.approx(target, rel=0.01)


@pytest.mark.parametrize("content, message", [
    (None, "file not found"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "holds no triangle"),
], ids=["missing", "no triangles"])
def test_bad_collider_mesh_is_one_line_and_exit_2(tmp_path, content, message):
    if content is not None:
        (tmp_path / "bad.obj").write_text(content)
    scene = tmp_path / "scene.toml"
    scene.write_text('[simulation]\nduration = 0.1\n[[body]]\ntype = "points"\npositions = [[0, 1, 0]]\n'
                     '[[collider]]\nshape = "mesh"\nfile = "bad.obj"\n')
    r = subprocess.run([sys.executable, "-m", "softbody", "run", str(scene), "--out", str(tmp_path / "out"),
                        "--quiet"], capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert str(scene) in lines[0] and "collider[0].file" in lines[0] and "bad.obj" in lines[0]
    assert message in lines[0]


def test_a_body_that_starts_inside_a_collider_is_warned_of():
    """A node whose centre starts below a collider's surface is one OverlapWarning naming the body, node, depth
    and collider (examples/cloth_on_mesh.toml once started 3 cm inside its blob); one that starts clear is not."""
    import warnings

    from softbody.model import Model
    from softbody.scene import make_scene
    from softbody.simulation import OverlapWarning, warn_initial_overlap

    def scene(y):
        return make_scene(simulation={"duration": 0.1},
                          body=[{"name": "dots", "type": "points", "positions": [[0, 1, 0], [0, y, 0]]}],
                          collider=[{"name": "ball", "shape": "sphere", "center": [0, 0, 0], "radius": 0.5}])

    with pytest.warns(OverlapWarning, match=r"body 'dots' node 1 starts 0.2 m inside collider 'ball'"):
        warn_initial_overlap(Model.from_scene(scene(0.3)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_initial_overlap(Model.from_scene(scene(0.6)))
