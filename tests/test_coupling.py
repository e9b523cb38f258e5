"""Two-way coupling (issue 5): soft nodes and rigid bodies push on each other through penalty contact."""
import numpy as np
from softbody.scene import parse_scene
from softbody.simulation import Simulation

BALL_M, BALL_R = 0.2, 0.15


def ball_and_cloth(velocity, height, duration, gravity, pin, dt=5e-4, n=8):
    """A 1 m cloth of n x n nodes at y = 0 and a ball above its centre."""
    return {"simulation": {"duration": duration, "dt": dt, "precision": "f64", "gravity": list(gravity),
                           "probe_rate": "step"},
            "body": [{"name": "sheet", "type": "cloth", "origin": [-0.5, 0.0, -0.5], "size": [1.0, 1.0],
                      "resolution": [n, n], "mass": 0.5, "stiffness": 500.0, "damping": 3.0, "radius": 0.08,
                      "pin": list(pin)}],
            "rigid": [{"name": "ball", "shape": "sphere", "radius": BALL_R, "mass": BALL_M,
                       "position": [0.02, height, 0.01], "velocity": list(velocity), "stiffness": 2000.0,
                       "damping": 2.0, "friction": 0.3}]}


def run(data):
    sim = Simulation(parse_scene(data))
    res = sim.run()
    assert res.status == "ok", res.message
    x, v = sim.fields.state(sim.integrator.src)
    return res.rigids["ball"], x, v, sim.model.node_m


def test_ball_thrown_into_free_cloth_conserves_momentum():
    v0 = np.array([0.4, -2.0, 0.3])
    ball, x, v, m = run(ball_and_cloth(v0, 0.3, 0.3, (0, 0, 0), ()))
    p0 = BALL_M * v0
    p1 = BALL_M * ball[-1, 8:11] + m @ v
    assert np.linalg.norm(ball[-1, 8:11] - v0) > 0.5  # they did collide: the ball lost speed to the cloth
    np.testing.assert_allclose(p1, p0, rtol=0, atol=5e-3 * np.linalg.norm(p0))


def test_ball_dropped_on_cloth_pinned_at_corners_is_caught():
    ball, x, v, m = run(ball_and_cloth((0, 0, 0), 0.3, 2.0, (0, -9.81, 0), ("corners",)))
    y = ball[:, 2]
    assert y.min() > -0.5  # never through the sheet
    xb, vb = ball[-1, 1:4], ball[-1, 8:11]
    d = np.linalg.norm(x - xb, axis=1)
    touching = d < BALL_R + 0.08
    assert touching.any()  # resting on the sheet ...
    assert (x[touching, 1] < xb[1]).all()  # ... from above
    # at rest on it: the sheet still swings like a hammock (no air drag), the ball moves with it
    assert np.linalg.norm(vb - v[touching].mean(axis=0)) < 0.05
