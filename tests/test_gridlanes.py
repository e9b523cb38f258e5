"""A cloth as vector lanes (softbody/integrators/gridlanes.py) against the stencil and CSR paths.

The lanes evaluate kernels/stencil.py's expressions in its order, so they repeat the stencil path bit for bit,
and the CSR path to rounding (bit for bit where the grid's rest lengths round to one value within a family); serial
and on a team of threads alike, and across a checkpoint and resume.
"""
import filecmp
import json

import numpy as np
import pytest

import softbody
from conftest import Frames
from softbody.builders import stencil
from softbody.integrators import gridlanes
from softbody.integrators.gridlanes import GridLanes, grid_lanes_plan
from softbody.model import Model
from softbody.scene import parse_scene


def cloth(resolution=(20, 40), precision="f32", execution="auto", duration=0.15, **body):
    """A pinned, damped cloth with structural, shear and bend springs, probed at two nodes."""
    nx, ny = resolution
    return {"simulation": {"duration": duration, "dt": "auto", "frame_rate": 20, "precision": precision,
                           "execution": execution, "probe_rate": "step"},
            "body": [{"type": "cloth", "name": "c", "origin": [0, 0, 0], "size": [0.05 * (nx - 1), 0.05 * (ny - 1)],
                      "resolution": list(resolution), "node_mass": 0.01, "stiffness": 400.0, "damping": 0.05,
                      "shear": {"stiffness": 100.0, "damping": 0.02}, "bend": {"stiffness": 5.0},
                      "pin": ["corner_top_left", "corner_top_right"], "plane": "xz", **body}],
            "probe": [{"name": "a", "body": "c", "node": nx * (ny // 2) + 3}, {"name": "b", "body": "c", "node": -1}]}


def run(data, lanes=True, stencils=False, monkeypatch=None):
    old = gridlanes.ENABLED, stencil.ENABLED
    gridlanes.ENABLED, stencil.ENABLED = lanes, stencils
    try:
        sim = softbody.Simulation(parse_scene(data), fresh_runtime=True)
    finally:
        gridlanes.ENABLED, stencil.ENABLED = old
    frames = Frames()
    result = sim.run(observer=frames)
    assert result.status == "ok", result.message
    return sim, frames, result


def same(a, b, energy=True):
    """Frames (x, v and, with ``energy``, the energies) equal bit for bit."""
    pairs = [(a.x, b.x), (a.v, b.v)] + ([(a.energy, b.energy)] if energy else [])
    return all(np.array_equal(p, q) for fa, fb in pairs for p, q in zip(fa, fb)) and len(a.x) == len(b.x)


BALL_AND_FLOOR = [{"shape": "sphere", "name": "ball", "center": [0.5, -0.3, 0.8], "radius": 0.35, "stiffness": 800.0,
                   "damping": 0.2, "friction": 0.4},
                  {"shape": "plane", "name": "floor", "point": [0, -0.45, 0], "stiffness": 500.0, "friction": 0.6}]


@pytest.mark.parametrize("precision, resolution, colliders", [("f32", (20, 40), None), ("f32", (33, 17), None),
                                                              ("f64", (21, 30), None), ("f32", (24, 32), BALL_AND_FLOOR),
                                                              ("f64", (24, 32), BALL_AND_FLOOR[:1])])
def test_lanes_repeat_the_stencil_and_csr_paths_bit_for_bit(precision, resolution, colliders):
    """With still colliders too (a ball with friction and damping, a floor): the contact is the lanes' of
    kernels/lanes.py, the last force as in kernels/forces.py."""
    data = cloth(resolution, precision, duration=0.3 if colliders else 0.15, radius=0.01)
    if colliders:
        data["collider"] = colliders
    sim, lanes, res = run(data)
    assert isinstance(sim.integrator, GridLanes)
    _, scalar, res_s = run(data, lanes=False, stencils=True)
    _, csr, res_c = run(data, lanes=False)
    assert same(lanes, scalar, energy=False)  # bit for bit (the energies: below)
    # the grid's rest lengths differ within a family in the last digits (f64; in f32 for some grids) and the
    # lanes (as the stencil path) take the family's median; and the elastic energy sums the springs in another
    # order (spring by spring, not node by node): the CSR path to rounding
    tol = 1e-5 if precision == "f32" else 1e-9
    for x, xc in zip(lanes.x, csr.x):
        assert np.abs(x - xc).max() < tol
    for e, es, ec in zip(lanes.energy, scalar.energy, csr.energy):
        assert np.allclose(e, es, rtol=1e-12, atol=1e-12) and np.allclose(e, ec, rtol=100 * tol, atol=tol)
    for name in ("a", "b"):
        assert np.array_equal(res.probes[name], res_s.probes[name])
        assert np.abs(res.probes[name] - res_c.probes[name]).max() < 10 * tol
    assert res.summary["max_penetration"] == res_s.summary["max_penetration"]
    assert abs(res.summary["max_penetration"] - res_c.summary["max_penetration"]) < tol
    if colliders:
        assert res.summary["max_penetration"] > 0.001  # the ball and floor were met
    assert lanes.x[-1][:, 1].min() < -0.05  # it fell and swung (the comparison is not of a cloth at rest)


@pytest.mark.parametrize("threads", [2, 5])
def test_lanes_repeat_bit_for_bit_serial_and_on_a_team(monkeypatch, threads):
    from softbody.integrators import base

    _, serial, _ = run(cloth((40, 64), execution="serial"))
    monkeypatch.setattr(base, "team_size", lambda: threads)
    sim, team, _ = run(cloth((40, 64), execution="parallel"))
    assert isinstance(sim.integrator, GridLanes) and sim.integrator.team == threads
    assert same(serial, team)


LANES_CLOTH = """[simulation]
duration = 0.4
frame_rate = 30
probe_rate = "step"
[[body]]
name = "c"
type = "cloth"
size = [1.2, 1.6]
resolution = [24, 32]
plane = "xz"
node_mass = 0.01
stiffness = 400.0
damping = 0.05
shear = { stiffness = 100.0, damping = 0.02 }
bend = { stiffness = 5.0 }
pin = ["corner_top_left", "corner_top_right"]
[[probe]]
body = "c"
node = 400
"""


def test_lanes_resume_after_sigterm_bit_for_bit(tmp_path, capsys, monkeypatch):
    """A run stopped by SIGTERM and resumed from its checkpoint writes the bytes of one that was not."""
    from test_reliability import cli, stop_at_frame

    scene = tmp_path / "s.toml"
    scene.write_text(LANES_CLOTH)
    assert isinstance(softbody.Simulation(softbody.load_scene(scene)).integrator, GridLanes)
    full, part = tmp_path / "full", tmp_path / "part"
    assert cli(capsys, "run", scene, "--out", full, "--quiet")[0] == 0
    with monkeypatch.context() as m:
        stop_at_frame(m, 5)
        assert cli(capsys, "run", scene, "--out", part, "--quiet")[0] == 130
    assert cli(capsys, "run", scene, "--out", part, "--quiet", "--resume")[0] == 0
    files = sorted(p.relative_to(full) for p in full.rglob("*") if p.is_file() and p.name != "summary.json")
    assert sum(f.suffix == ".vtu" for f in files) == 13 and any(f.name == "probes.csv" for f in files)
    for f in files:
        assert filecmp.cmp(full / f, part / f, shallow=False), f
    assert json.loads((part / "summary.json").read_text())["resumed_from_step"] > 0


def test_what_the_lanes_do_not_take_stays_on_the_csr_path():
    from softbody import integrators, runtime

    runtime.ensure("f32")
    se = integrators.get("symplectic_euler")
    plan = lambda data: grid_lanes_plan(Model.from_scene(parse_scene(data)), se, False)  # noqa: E731
    assert plan(cloth()) is not None
    ball = {"shape": "sphere", "center": [0, -1, 0], "radius": 0.3}
    assert plan(dict(cloth(), collider=[ball])) is not None  # a still sphere: the lanes' contact
    assert plan(dict(cloth(), collider=[dict(ball, velocity=[0, 1, 0])])) is None  # a moving one is not on lanes
    assert plan(dict(cloth(), collider=[{"shape": "box", "center": [0, -1, 0], "half_extents": [1, 1, 1]}])) is None
    assert plan(cloth((20, 12))) is None  # fewer rows than two a lane
    assert grid_lanes_plan(Model.from_scene(parse_scene(cloth())), integrators.get("verlet"), False) is None
    material = cloth(material={"areal_density": 0.2, "stretch_modulus": 200.0, "damping_time": 1e-3})
    for key in ("node_mass", "stiffness", "damping", "shear", "bend"):
        material["body"][0].pop(key)
    assert plan(material) is None  # its border springs have half the stiffness: not one family
