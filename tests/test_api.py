"""The Python API: scenes built in Python, stepping, State in the user's numbering, sweeps of a function."""
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from conftest import ROOT

import softbody
from softbody.scene import SceneError


def drape(resolution=8, duration=0.1, **sim):
    """A small cloth falling onto a moving ball, probed in the middle (a moving collider makes t matter)."""
    return softbody.make_scene(
        "drape", simulation={"duration": duration, "precision": "f64", "probe_rate": "step", **sim},
        body=[{"type": "cloth", "name": "sheet", "origin": [-0.5, 0.3, -0.5], "size": [1.0, 1.0],
               "resolution": [resolution, resolution], "stiffness": 400.0, "damping": 0.05, "radius": 0.01}],
        collider=[{"shape": "sphere", "name": "ball", "center": [0.0, 0.0, 0.0], "radius": 0.3,
                   "velocity": [0.0, 0.5, 0.0], "friction": 0.3}],
        probe=[{"body": "sheet", "node": resolution * resolution // 2}])


def test_make_scene_validates_like_a_file():
    scene = drape()
    assert scene.name == "drape" and scene.probe[0].name == "sheet0"  # default names as in a file
    assert scene.collider[0].name == "ball"
    with pytest.raises(SceneError, match=r"^<python scene 'x'>: body\[0\]\.stiffness: .*greater than 0"):
        softbody.make_scene("x", simulation={"duration": 1.0}, body=[{"type": "rope", "stiffness": -1.0}])
    with pytest.raises(SceneError, match=r"body\[0\]\.stifness: unknown key"):
        softbody.make_scene("x", simulation={"duration": 1.0}, body=[{"type": "rope", "stifness": 1.0}])


@pytest.mark.parametrize("integrator", ["symplectic_euler", "rk4", "implicit_euler"])
def test_step_one_at_a_time_gives_the_bits_of_run(integrator):
    a = softbody.Simulation(drape(integrator=integrator, dt=2e-4))
    result = a.run()
    b = softbody.Simulation(drape(integrator=integrator, dt=2e-4))
    for _ in range(a.timing.total_steps):
        state = b.step(1)
    end = a.state()
    assert state.step == end.step == a.timing.total_steps
    assert np.array_equal(state.node_x, end.node_x) and np.array_equal(state.node_v, end.node_v)
    assert np.array_equal(b.probes["sheet0"], result.probes["sheet0"])
    # some steps of 3, then the rest at once, then one more: the same again
    c = softbody.Simulation(drape(integrator=integrator, dt=2e-4))
    c.step(3)
    c.step(a.timing.total_steps - 3)
    assert np.array_equal(c.state().node_x, end.node_x)


def test_state_is_in_the_users_numbering_and_set_state_round_trips(tmp_path):
    # a mesh body is stored reordered for speed: the State keeps the file's vertex numbering
    scene = softbody.make_scene("shell", base_dir=ROOT, simulation={"duration": 0.05, "precision": "f64"},
                                body=[{"type": "mesh", "name": "torus", "file": "meshes/torus.obj",
                                       "translate": [0, 1, 0]}])
    sim = softbody.Simulation(scene)
    assert sim.model.bodies[0].order is not None  # the case the numbering matters for
    state = sim.state()
    import meshio

    points = meshio.read(ROOT / "meshes" / "torus.obj").points
    np.testing.assert_allclose(state.x("torus"), points + [0, 1, 0], atol=1e-12)
    state.node_v[:] = [0.0, 2.0, 0.0]
    state.x("torus")[0] += [0.0, 0.01, 0.0]
    sim.set_state(state)
    back = sim.state()
    assert np.array_equal(back.node_x, state.node_x) and np.array_equal(back.node_v, state.node_v)
    after = sim.step(10)
    t = 10 * sim.timing.dt
    assert after.t == pytest.approx(t)
    # the centre of mass moves as a free body (springs are internal); symplectic Euler's n steps of h
    # give v t - g h^2 n (n + 1) / 2
    m = sim.model.to_user(sim.model.node_m)
    rise = np.dot(m, after.node_x[:, 1] - state.node_x[:, 1]) / m.sum()
    h = sim.timing.dt
    assert rise == pytest.approx(2.0 * t - 9.81 * h * h * 10 * 11 / 2, rel=1e-9)
    with pytest.raises(ValueError, match="node_x has shape"):
        sim.set_state(softbody.State(t=0, step=0, node_x=np.zeros((3, 3)), node_v=np.zeros((3, 3))))


def test_move_collider_steers_a_moving_collider_and_refuses_a_still_one():
    sim = softbody.Simulation(drape())
    sim.step(5)
    sim.move_collider("ball", center=[2.0, 0.0, 0.0], velocity=[0.0, 0.0, 0.0])
    c, _ = sim.model.colliders[0].pose(sim.steps_done * sim.timing.dt)
    assert np.allclose(c, [2.0, 0.0, 0.0])
    still = softbody.Simulation(softbody.make_scene("s", simulation={"duration": 0.1, "precision": "f64"},
                                                    body=drape().body,
                                                    collider=[{"shape": "plane"}]))
    with pytest.raises(ValueError, match="compiled without motion"):
        still.move_collider("plane0", center=[0, 1, 0])


def test_sweep_of_a_python_function(tmp_path):
    def rope(k):
        return {"simulation": {"duration": 0.2, "precision": "f64"},
                "body": [{"type": "rope", "name": "r", "start": [0, 1, 0], "end": [1, 1, 0], "nodes": 6,
                          "stiffness": k, "pin": "start"}],
                "probe": [{"name": "tip", "body": "r", "node": 5}]}

    df = softbody.sweep(rope, grid={"k": [200.0, 800.0, -1.0]}, metrics={"tip": "probe.tip.y.final"},
                        out=tmp_path / "out", workers=2)
    assert list(df["k"]) == [200.0, 800.0, -1.0]
    assert list(df["status"]) == ["ok", "ok", "invalid"]
    assert "body[0].stiffness" in df["message"][2]
    assert df["tip"][0] < df["tip"][1] < 1.0  # the softer rope hangs lower
    assert (tmp_path / "out" / "runs" / "0000" / "rope_0000.pvd").exists()


def _readme_python():
    text = (ROOT / "README.md").read_text()
    section = text.split("### From Python", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert blocks, "README has no python block under 'From Python'"
    return "\n".join(blocks)


def test_readme_from_python_runs(tmp_path):
    code = _readme_python()
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_python_api_example_runs(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "python_api.py"), str(tmp_path / "o")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    pvd = (tmp_path / "o" / "python_api.pvd").read_text()
    assert pvd.count("<DataSet") == 31 * 3  # sheet, ball and floor in each of 31 frames
    assert "wrote" in proc.stdout
