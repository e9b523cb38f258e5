"""Rigid bodies against mesh colliders (issue 14 item 1), through the collider's distance grid, in f64.

The collider is a closed cube mesh (half size 0.5 m, top face y = 0.5).  Above the top face, and just
below it, away from its edges by more than a grid cell, the signed distance is y - 0.5 exactly and
trilinear interpolation of it is exact, so contact points, normals and depths have hand answers.
"""
import math

import numpy as np
import pytest
from test_rigid import G, box, columns, scene, sphere

from softbody.scene import parse_scene
from softbody.simulation import Simulation

CUBE_V = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
# outward-facing quads of the cube (vertex index = 4 (x > 0) + 2 (y > 0) + (z > 0)), as triangle pairs
CUBE_F = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]


def cube_obj(path):
    lines = [f"v {x} {y} {z}" for x, y, z in CUBE_V]
    for a, b, c, d in CUBE_F:
        lines += [f"f {a + 1} {b + 1} {c + 1}", f"f {a + 1} {c + 1} {d + 1}"]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def mesh_floor(tmp_path):
    return {"name": "cube", "shape": "mesh", "file": cube_obj(tmp_path / "cube.obj"), "resolution": 16}


def capsule(name, x, r, length, q):
    return {"name": name, "shape": "capsule", "radius": r, "length": length, "mass": 1.0, "position": list(x),
            "orientation": list(q)}


def test_contacts_against_a_mesh_cube_match_the_hand_values(tmp_path):
    a = math.radians(10)
    q_box = [math.cos(a / 2), 0, 0, math.sin(a / 2)]  # 10 degrees about z
    q_cap = [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)]  # the axis along x
    hb = np.array([0.15, 0.1, 0.12])
    bodies = [sphere("ball", [0.1, 0.58, -0.05], r=0.1),
              box("crate", [-0.2, 0.60, 0.2], hb, q=q_box),
              capsule("pill", [0.2, 0.545, 0.25], 0.05, 0.3, q_cap)]
    data = scene(bodies, 0.01, 1e-3, collider=[mesh_floor(tmp_path)])
    sim = Simulation(parse_scene(data))
    found = {}
    for a_, b, p, n, d, *_ in sim.rigid.contacts(0.0, 1e-3):
        assert a_ == -1  # the mesh collider
        found.setdefault(b, []).append((p, n, d))
    up = np.array([0.0, 1.0, 0.0])
    # the sphere: depth r - (y - 0.5), the point midway between the surfaces
    (p, n, d), = found[0]
    np.testing.assert_allclose(n, up, atol=1e-9)
    assert d == pytest.approx(0.1 - 0.08, abs=1e-9)
    np.testing.assert_allclose(p, [0.1, 0.58 - (0.1 - 0.5 * d), -0.05], atol=1e-9)
    # the box: of its four lowest corners those deeper than -margin (the two of the lower edge, 2.5 cm
    # into the cube; the next two are 2.8 cm above it), each at depth 0.5 - y, the point half the depth
    # above the corner
    c, s = math.cos(a), math.sin(a)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    corners = np.array([[sx, sy, sz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)]) * hb @ Rz.T
    corners += [-0.2, 0.60, 0.2]
    depth = 0.5 - corners[:, 1]
    margin = 0.01 + 0.0  # impulse.margin; the bodies are at rest
    expect = sorted([k for k in np.argsort(-depth, kind="stable")[:4] if depth[k] > -margin])
    got = found[1]
    assert len(got) == len(expect) >= 2
    for (p, n, d) in got:
        k = int(np.argmin(np.linalg.norm(corners + 0.5 * depth[:, None] * up - p, axis=1)))
        assert k in expect
        np.testing.assert_allclose(n, up, atol=1e-9)
        assert d == pytest.approx(depth[k], abs=1e-9)
        np.testing.assert_allclose(p, corners[k] + 0.5 * depth[k] * up, atol=1e-9)
    # the capsule: both cap centres at y = 0.545, depth 0.05 - 0.045 each
    got = sorted(found[2], key=lambda c: c[0][0])
    assert len(got) == 2
    for (p, n, d), x in zip(got, (0.05, 0.35)):
        np.testing.assert_allclose(n, up, atol=1e-9)
        assert d == pytest.approx(0.005, abs=1e-9)
        np.testing.assert_allclose(p, [x, 0.545 - (0.05 - 0.5 * d), 0.25], atol=1e-9)


def test_box_and_sphere_come_to_rest_on_a_mesh_cube(tmp_path):
    """Dropped 5 cm onto the mesh cube, a box and a sphere rest on its top face within the slop."""
    slop = 1e-3
    bodies = [box("crate", [-0.2, 0.5 + 0.1 + 0.05, 0.0], [0.15, 0.1, 0.12], mu=0.6),
              sphere("ball", [0.25, 0.5 + 0.1 + 0.05, 0.0], r=0.1, mu=0.6)]
    data = scene(bodies, 1.5, 1 / 240, gravity=(0, -G, 0), collider=[mesh_floor(tmp_path)],
                 impulse={"slop": slop})
    res = Simulation(parse_scene(data)).run()
    for name, rest in (("crate", 0.6), ("ball", 0.6)):
        t, x, q, v, w = columns(res.rigids[name])
        late = t > 1.0
        assert np.abs(v[late]).max() < 1e-3 and np.abs(w[late]).max() < 1e-2
        assert rest - slop <= x[-1, 1] <= rest + 1e-6
        assert abs(x[-1, 0] - x[0, 0]) < 1e-4  # no slide on a level face
