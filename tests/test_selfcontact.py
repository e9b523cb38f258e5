"""Node-node contact (spatial hash grid): layers never pass through each other; momentum is kept."""
import numpy as np
import pytest

from softbody.scene import parse_scene
from conftest import Frames


def run(data):
    from softbody.simulation import Simulation

    sim = Simulation(parse_scene(data))
    frames = Frames()
    result = sim.run(observer=frames)
    assert result.status == "ok", result.message
    return sim, frames


def cloth(name, y, n=14, size=0.6, offset=0.0):
    return {"type": "cloth", "name": name, "origin": [-size / 2 + offset, y, -size / 2 + offset], "size": [size, size],
            "resolution": [n, n], "mass": 0.05, "stiffness": 300.0, "damping": 0.02, "radius": 0.025,
            "shear": {"stiffness": 50.0, "damping": 0.01}, "bend": {"stiffness": 1.0}}


def interior(n):
    """Mask of the interior nodes of an n x n grid (an upper node beside an edge is not 'below')."""
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    return ((i > 0) & (i < n - 1) & (j > 0) & (j < n - 1)).ravel()


def below_layer(upper, lower, spacing):
    """How far the deepest upper-layer node sits below the lower layer (m; <= 0 when never).

    ``lower`` holds the lower layer's interior nodes; an upper node counts when it is within
    ``spacing`` of one of them horizontally.
    """
    worst = -np.inf
    for p in upper:
        d = np.hypot(lower[:, 0] - p[0], lower[:, 2] - p[2])
        near = d < spacing
        if near.any():
            worst = max(worst, float(lower[near, 1].max() - p[1]))
    return worst


def test_two_cloths_dropped_on_each_other_never_interpenetrate():
    # the lower sheet is a trampoline pinned at its corners; without contact the upper one falls through
    data = {"simulation": {"duration": 0.8, "frame_rate": 30, "body_contact": True, "node_contact_stiffness": 500.0,
                           "node_contact_damping": 0.02},
            "body": [{**cloth("lower", 0.05), "pin": ["corners"]}, cloth("upper", 0.35, offset=0.1)]}
    sim, frames = run(data)
    lo, hi = (slice(sim.model.body_offset[b], sim.model.body_offset[b + 1]) for b in (0, 1))
    spacing = 0.6 / 13
    for x in frames.x:
        assert below_layer(x[hi], x[lo][interior(14)], 0.5 * spacing) < 0  # every upper node stays above the lower sheet
    assert frames.x[-1][hi, 1].mean() < 0.15  # it fell onto the lower sheet (it started at 0.35)
    data["simulation"]["body_contact"] = False  # the check can fail: without contact it falls through
    _, free = run(data)
    assert max(below_layer(x[hi], x[lo][interior(14)], 0.5 * spacing) for x in free.x) > 0.1


def test_layers_of_one_self_colliding_body_never_cross():
    # one body made of two unconnected 12 x 12 layers, the top one falling onto the bottom one
    n, size = 12, 0.5
    g = np.linspace(-size / 2, size / 2, n)
    gx, gz = np.meshgrid(g, g)
    layer = lambda y: np.stack([gx.ravel(), np.full(n * n, y), gz.ravel()], 1)  # noqa: E731
    pos = np.concatenate([layer(0.03), layer(0.3)])
    springs = []
    for base in (0, n * n):
        for j in range(n):
            for i in range(n):
                a = base + j * n + i
                if i + 1 < n:
                    springs.append([a, a + 1])
                if j + 1 < n:
                    springs.append([a, a + n])
    corners = [0, n - 1, n * n - n, n * n - 1]  # the bottom layer hangs from its corners
    data = {"simulation": {"duration": 0.8, "frame_rate": 30, "node_contact_stiffness": 500.0},
            "body": [{"type": "points", "name": "folded", "positions": pos.tolist(), "springs": springs,
                      "mass": 0.1, "stiffness": 300.0, "damping": 0.02, "radius": 0.025, "self_collision": True,
                      "pin": corners}]}
    _, frames = run(data)
    for x in frames.x:
        assert below_layer(x[n * n:], x[:n * n][interior(n)], 0.5 * size / (n - 1)) < 0
    data["body"][0]["self_collision"] = False  # the check can fail: without contact it falls through
    _, free = run(data)
    assert max(below_layer(x[n * n:], x[:n * n][interior(n)], 0.5 * size / (n - 1)) for x in free.x) > 0.1


def test_block_collision_conserves_momentum():
    block = {"type": "block", "size": [0.2, 0.2, 0.2], "resolution": [4, 4, 4], "mass": 1.0, "stiffness": 2000.0,
             "damping": 0.5, "radius": 0.02}
    data = {"simulation": {"duration": 0.6, "frame_rate": 30, "gravity": [0, 0, 0], "body_contact": True,
                           "node_contact_stiffness": 3000.0, "node_contact_damping": 0.5, "precision": "f64"},
            "body": [{**block, "name": "a", "origin": [-0.3, 0, 0], "velocity": [1.0, 0, 0]},
                     {**block, "name": "b", "origin": [0.05, 0.05, 0.0]}]}
    sim, frames = run(data)
    m = sim.model.node_m[:, None]
    p0, p1 = (m * frames.v[0]).sum(0), (m * frames.v[-1]).sum(0)
    b = slice(sim.model.body_offset[1], sim.model.body_offset[2])
    assert (m[b] * frames.v[-1][b]).sum(0)[0] > 0.3  # they did collide: b was pushed
    assert np.linalg.norm(p1 - p0) <= 0.005 * np.linalg.norm(p0)


def test_self_contact_needs_a_radius():
    from softbody.scene import SceneError
    from softbody.simulation import Simulation

    data = {"simulation": {"duration": 0.1}, "body": [{**cloth("c", 0.0), "radius": 0.0, "self_collision": True}]}
    with pytest.raises(SceneError, match=r"body\[0\].radius"):
        Simulation(parse_scene(data))


@pytest.mark.parametrize("execution", ["serial", "parallel"])
def test_contact_grid_finds_every_pair_once(execution):
    """Node-node forces against all pairs in NumPy, for a cloud packed into few cells (a 128-bucket
    table: hash collisions, and pairs of buckets wrapping round from the last to the first)."""
    from softbody.simulation import Simulation

    rng = np.random.default_rng(7)
    x = rng.uniform(-0.25, 0.25, size=(60, 3))
    k, r, h = 1000.0, 0.05, 1e-6
    data = {"simulation": {"duration": 0.01, "dt": h, "gravity": [0, 0, 0], "node_contact_stiffness": k,
                           "precision": "f64", "execution": execution},
            "body": [{"type": "points", "positions": x.tolist(), "node_mass": 0.01, "radius": r,
                      "self_collision": True}]}
    sim = Simulation(parse_scene(data))
    sim.integrator.advance(1, 0, h)
    x0 = sim.model.node_x
    v1 = sim.fields.state(sim.integrator.src)[1]
    d = x0[:, None, :] - x0[None, :, :]
    dist = np.linalg.norm(d, axis=2) + np.eye(len(x0))
    pen = np.where(dist < 2 * r, 2 * r - dist, 0.0)
    np.fill_diagonal(pen, 0.0)
    expected = (k * pen / dist)[:, :, None] * d
    assert (pen > 0).sum() > 40  # many pairs touch
    np.testing.assert_allclose(sim.model.node_m[:, None] * v1 / h, expected.sum(axis=1), rtol=1e-9, atol=1e-9)


def test_contact_grid_is_deterministic_serial_and_parallel():
    data = {"simulation": {"duration": 0.3, "frame_rate": 30, "body_contact": True, "execution": "serial"},
            "body": [{**cloth("lower", 0.05), "pin": ["corners"]}, cloth("upper", 0.2, offset=0.1)]}
    _, serial = run(data)
    data["simulation"]["execution"] = "parallel"
    _, parallel = run(data)
    assert all(np.array_equal(a, b) for a, b in zip(serial.x, parallel.x))



def test_candidate_lists_change_no_bits_only_the_work(monkeypatch):
    """The skin saves work and nothing else: rebuilding the lists at every force evaluation (skin 0)
    and gathering from the grid (lists too short for any node) give the same frames bit for bit,
    while the default skin rebuilt at under half of the evaluations."""
    from softbody.kernels import selfcontact

    data = {"simulation": {"duration": 0.3, "frame_rate": 30, "body_contact": True, "execution": "serial"},
            "body": [{**cloth("lower", 0.05), "pin": ["corners"]}, cloth("upper", 0.2, offset=0.1)]}
    sim, skin = run(data)
    built, evaluations = sim.integrator.forces.nodes.builds.to_numpy()
    assert 0 < built < 0.5 * evaluations
    monkeypatch.setattr(selfcontact, "SKIN", 0.0)
    sim, every = run(data)
    assert np.all(sim.integrator.forces.nodes.builds.to_numpy() == evaluations)
    monkeypatch.setattr(selfcontact, "SKIN", 0.5)
    monkeypatch.setattr(selfcontact, "LIST_LEN", 1)
    sim, grid = run(data)
    assert (sim.integrator.forces.nodes.n_cand.to_numpy() < 0).any()  # the grid path ran
    assert frames_equal(skin, every) and frames_equal(skin, grid)
    assert skin.x[-1][:, 1].min() < skin.x[0][:, 1].min() - 0.01  # they moved (and touched: the first test)


def frames_equal(a, b) -> bool:
    return len(a.x) == len(b.x) and all(np.array_equal(p, q) for p, q in zip(a.x, b.x))


# ---------------------------------------------------------------- node-triangle contact
def coarse_sheet(name="sheet", pin=("corners",), n=4, size=0.6):
    """A coarse cloth in the x-z plane at y = 0 (0.2 m between nodes): a thin node slips between its nodes."""
    return {"type": "cloth", "name": name, "origin": [-size / 2, 0.0, -size / 2], "size": [size, size],
            "resolution": [n, n], "mass": 0.05, "stiffness": 300.0, "damping": 0.05, "radius": 0.01, "pin": list(pin)}


def patch(name, y, centre=(0.03, -0.03), n=5, size=0.08, velocity=(0.0, 0.0, 0.0)):
    """A small fine cloth (2 cm between nodes) at height y over ``centre`` (x, z), by default over the
    middle of the coarse sheet's central quad, 4 cm and more from the sheet's nodes."""
    return {"type": "cloth", "name": name, "origin": [centre[0] - size / 2, y, centre[1] - size / 2],
            "size": [size, size], "resolution": [n, n], "mass": 0.01, "stiffness": 100.0, "damping": 0.01,
            "radius": 0.005, "velocity": list(velocity)}


def without_triangles(model, b, spec):
    """Body ``b`` of a built model as a `points` body: the same nodes, springs, masses and pins, no triangles."""
    body = model.bodies[b]
    springs = [[int(i), int(j), float(k), float(c), float(r)] for (i, j), k, c, r in
               zip(body.spring_ij, body.spring_k, body.spring_c, body.spring_rest)]
    return {"type": "points", "name": body.name, "positions": body.node_x.tolist(), "springs": springs,
            "masses": body.node_m.tolist(), "pin": np.flatnonzero(body.node_pinned).tolist(), "radius": spec["radius"],
            "self_collision": spec.get("self_collision", False)}


def height_above(points, x, tris):
    """Height (m) of each point above the sheet of triangles ``tris`` under it (x-z projection); nan off the sheet."""
    a, b, c = (x[tris[:, k]] for k in range(3))
    e1, e2 = (b - a)[:, [0, 2]], (c - a)[:, [0, 2]]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    out = np.full(len(points), np.nan)
    for k, p in enumerate(points):
        d = p[[0, 2]] - a[:, [0, 2]]
        wb = (d[:, 0] * e2[:, 1] - d[:, 1] * e2[:, 0]) / det
        wc = (e1[:, 0] * d[:, 1] - e1[:, 1] * d[:, 0]) / det
        wa = 1 - wb - wc
        inside = np.flatnonzero((wa >= 0) & (wb >= 0) & (wc >= 0))
        if len(inside):
            t = inside[0]
            out[k] = p[1] - (wa[t] * a[t, 1] + wb[t] * b[t, 1] + wc[t] * c[t, 1])
    return out


def drop_on_sheet(falling):
    """Scene: ``falling`` (a body) dropped onto the coarse pinned sheet, body contact on."""
    return {"simulation": {"duration": 0.6, "frame_rate": 60, "dt": 2.5e-4, "body_contact": True,
                           "node_contact_stiffness": 500.0, "node_contact_damping": 0.01},
            "body": [coarse_sheet(), falling]}


def heights(sim, frames, tris):
    """Per frame, the height of every node of body 1 above the sheet (body 0) of triangles ``tris``."""
    off = sim.model.body_offset
    return [height_above(x[off[1]:off[2]], x[off[0]:off[1]], tris) for x in frames.x]


# a bead over the middle of a triangle: 9 cm from the sheet's nodes, far beyond the node-node reach of 2 cm
BEAD = {"type": "points", "name": "bead", "positions": [[0.1 / 3, 0.2, -0.1 / 3]], "mass": 0.002, "radius": 0.01}


@pytest.mark.parametrize("falling", [BEAD, patch("patch", 0.15)], ids=["bead", "fine cloth"])
def test_a_node_cannot_pass_through_a_coarse_triangle(falling):
    data = drop_on_sheet(falling)
    sim, frames = run(data)
    tris = sim.model.bodies[0].triangles
    above = heights(sim, frames, tris)
    for h in above:
        assert np.isfinite(h).all() and h.min() > 0  # over the sheet and above it, every frame
    assert min(h.min() for h in above) < 0.03  # it came down onto the triangles (from 15-20 cm up)
    # the check can fail: node-node contact alone (the same sheet as a points body, no triangles) lets it through
    data["body"][0] = without_triangles(sim.model, 0, data["body"][0])
    sim_free, free = run(data)
    assert min(h.min() for h in heights(sim_free, free, tris)) < -0.1


def test_node_triangle_contact_conserves_momentum():
    # a fine patch thrown at a free coarse sheet, out of reach of its nodes, gravity off
    data = {"simulation": {"duration": 0.5, "frame_rate": 60, "gravity": [0, 0, 0], "body_contact": True,
                           "node_contact_stiffness": 500.0, "node_contact_damping": 0.02, "precision": "f64"},
            "body": [coarse_sheet(pin=()), patch("patch", 0.08, velocity=(0.0, -1.0, 0.0))]}
    sim, frames = run(data)
    m = sim.model.node_m[:, None]
    sheet = slice(sim.model.body_offset[0], sim.model.body_offset[1])
    p0, p1 = (m * frames.v[0]).sum(0), (m * frames.v[-1]).sum(0)
    assert (m[sheet] * frames.v[-1][sheet]).sum(0)[1] < -0.3 * abs(p0[1])  # they did collide: the sheet was pushed
    assert np.linalg.norm(p1 - p0) <= 1e-12 * np.linalg.norm(p0)  # to round-off (the pair forces cancel exactly)
    h = heights(sim, frames, sim.model.bodies[0].triangles)
    assert all(np.isfinite(q).all() and q.min() > 0 for q in h)


def test_node_triangle_contact_is_deterministic_serial_and_parallel():
    data = drop_on_sheet(patch("patch", 0.1))
    data["simulation"]["execution"] = "serial"
    sim, serial = run(data)
    assert min(h.min() for h in heights(sim, serial, sim.model.bodies[0].triangles)) < 0.03  # they touched
    data["simulation"]["execution"] = "parallel"
    _, parallel = run(data)
    assert all(np.array_equal(a, b) for a, b in zip(serial.x, parallel.x))
    assert all(np.array_equal(a, b) for a, b in zip(serial.v, parallel.v))


def quad_grid_obj(n, size, y, centre, first):
    """OBJ lines of an n x n grid of quads (n + 1 nodes a side) in the plane at height y; vertices from ``first``."""
    g = np.linspace(-size / 2, size / 2, n + 1)
    lines = [f"v {centre[0] + a} {y} {centre[1] + b}" for b in g for a in g]
    k = lambda i, j: first + j * (n + 1) + i + 1  # noqa: E731  (OBJ counts from 1)
    lines += [f"f {k(i, j)} {k(i, j + 1)} {k(i + 1, j + 1)} {k(i + 1, j)}" for j in range(n) for i in range(n)]
    return lines


def test_layers_of_a_self_colliding_mesh_shell_never_cross(tmp_path):
    # one mesh body of two unconnected quad sheets: a coarse one (0.2 m quads) pinned at its corners and a fine
    # patch (2 cm quads) falling onto the middle of one of its triangles; only self_collision joins them
    obj = tmp_path / "layers.obj"
    sheet, patch_ = quad_grid_obj(3, 0.6, 0.0, (0.0, 0.0), 0), quad_grid_obj(4, 0.08, 0.15, (0.03, -0.03), 16)
    obj.write_text("\n".join(sheet + patch_))
    spec = {"type": "mesh", "name": "layers", "file": str(obj), "mass": 0.05, "stiffness": 200.0, "damping": 0.02,
            "radius": 0.008, "self_collision": True, "pin": [0, 3, 12, 15]}
    data = {"simulation": {"duration": 0.5, "frame_rate": 60, "dt": 2.5e-4, "node_contact_stiffness": 500.0},
            "body": [spec]}
    sim, frames = run(data)
    body = sim.model.bodies[0]  # simulated in Z-order: look at it in the file's numbering
    tris = body.order[body.triangles]
    assert len(tris) == 2 * (9 + 16)  # the quads, split
    sheet_tris = tris[(tris < 16).all(1)]
    xs = [body.user_order(x) for x in frames.x]
    above = [height_above(x[16:], x[:16], sheet_tris) for x in xs]
    for h in above:
        assert np.isfinite(h).all() and h.min() > 0
    assert min(h.min() for h in above) < 0.03  # it came down onto the sheet
    data["body"][0] = without_triangles(sim.model, 0, spec)  # node-node contact alone lets it through
    _, free = run(data)  # a points body with the mesh's nodes in the mesh's simulation order
    assert min(height_above(x[16:], x[:16], sheet_tris).min() for x in map(body.user_order, free.x)) < -0.1


def test_triangles_covered_by_node_contact_are_left_to_it():
    """Node-triangle contact is built only for triangles a node could cross without touching a corner."""
    from softbody.bench import BENCH_SCENE, scene_overrides
    from softbody.kernels.tricontact import contact_triangles, cover_radius
    from softbody.model import Model
    from softbody.scene import load_scene

    right, equilateral, obtuse = [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], [[0, 0, 0], [1, 0, 0], [0.5, 3 ** 0.5 / 2, 0]], \
        [[0, 0, 0], [1, 0, 0], [0.5, 0.1, 0]]
    assert np.allclose(cover_radius(np.array([right, equilateral, obtuse], float)), [0.1 / 2 ** 0.5, 1 / 3 ** 0.5, 0.5])
    # the benchmark cloth with self-collision: radius half the 0.1 m spacing, every triangle covered
    bench = Model.from_scene(load_scene(BENCH_SCENE, scene_overrides(8, self_collision=True)))
    assert len(bench.tri_nodes) == 2 * 7 * 7 and len(contact_triangles(bench)) == 0
    coarse = Model.from_scene(parse_scene(drop_on_sheet(BEAD)))  # 0.2 m spacing, 1 cm thick: all needed
    assert len(contact_triangles(coarse)) == len(coarse.tri_nodes) == 2 * 3 * 3


def blocks_colliding():
    block = {"type": "block", "size": [0.2, 0.2, 0.2], "resolution": [4, 4, 4], "mass": 1.0, "stiffness": 2000.0,
             "radius": 0.02}
    return {"simulation": {"duration": 0.5, "frame_rate": 200, "dt": 5e-5, "gravity": [0, 0, 0], "body_contact": True,
                           "node_contact_stiffness": 3000.0, "precision": "f64"},
            "body": [{**block, "name": "a", "origin": [-0.3, 0, 0], "velocity": [1.0, 0, 0]},
                     {**block, "name": "b", "origin": [0.05, 0.05, 0.0]}]}


def bead_thrown_at_sheet():
    # the bead hits the middle of a triangle, out of reach of the sheet's nodes: node-triangle contact only
    bead = {**BEAD, "positions": [[0.1 / 3, 0.05, -0.1 / 3]], "velocity": [0.0, -1.0, 0.0]}
    return {"simulation": {"duration": 0.2, "frame_rate": 400, "dt": 2e-5, "gravity": [0, 0, 0], "body_contact": True,
                           "node_contact_stiffness": 500.0, "precision": "f64"},
            "body": [{**coarse_sheet(pin=()), "damping": 0.0}, bead]}


@pytest.mark.parametrize("scene", [blocks_colliding, bead_thrown_at_sheet], ids=["node-node", "node-triangle"])
def test_energy_csv_counts_contact_between_nodes(scene):
    """Undamped, gravity off: kinetic + elastic + contact stays put through the impact (symplectic Euler,
    small dt), and the contact term is needed for that."""
    _, frames = run(scene())
    E = np.array(frames.energy)  # kinetic, gravity, elastic, contact, dissipated
    total = E[:, 0] + E[:, 2] + E[:, 3]
    assert E[:, 4].max() == 0.0
    assert np.abs(total - total[0]).max() < 0.005 * total[0]
    assert np.abs(E[:, 0] + E[:, 2] - total[0]).max() > 0.05 * total[0]  # without it, 5 % or more goes missing
