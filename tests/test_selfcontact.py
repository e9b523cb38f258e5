"""Node-node contact (spatial hash grid): layers never pass through each other; momentum is kept."""
import numpy as np
import pytest

from softbody.scene import parse_scene


class Frames:
    def __init__(self):
        self.x, self.v = [], []

    def frame(self, index, t, x, v, energy):
        self.x.append(x.copy())
        self.v.append(v.copy())

    def probe_rows(self, rows):
        pass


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


def test_contact_grid_is_deterministic_serial_and_parallel():
    data = {"simulation": {"duration": 0.3, "frame_rate": 30, "body_contact": True, "execution": "serial"},
            "body": [{**cloth("lower", 0.05), "pin": ["corners"]}, cloth("upper", 0.2, offset=0.1)]}
    _, serial = run(data)
    data["simulation"]["execution"] = "parallel"
    _, parallel = run(data)
    assert all(np.array_equal(a, b) for a, b in zip(serial.x, parallel.x))
