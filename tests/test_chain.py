"""docs/validation.md section 3: static extensions of a hanging spring chain."""
import numpy as np
import pytest

N, M, K, G = 8, 0.05, 50.0, 9.81


def test_hanging_chain_static_extensions():
    data = {"simulation": {"duration": 20.0, "dt": "auto", "precision": "f64", "gravity": [0, -G, 0]},
            "body": [{"type": "rope", "name": "chain", "start": [0, 0, 0], "end": [0, -N * 0.1, 0],
                      "nodes": N + 1, "node_mass": M, "stiffness": K, "damping": 5.0, "pin": ["start"]}]}
    from softbody.scene import parse_scene
    from softbody.simulation import Simulation

    sim = Simulation(parse_scene(data))
    states = []

    class Keep:
        def frame(self, index, t, x, v, energy):
            states.append((x.copy(), v.copy()))

        def probe_rows(self, rows):
            pass

    assert sim.run(observer=Keep()).status == "ok"
    x, v = states[-1]
    assert np.abs(v).max() < 1e-6  # settled
    lengths = np.linalg.norm(np.diff(x, axis=0), axis=1)
    i = np.arange(1, N + 1)
    expected = (N - i + 1) * M * G / K
    np.testing.assert_allclose(lengths - 0.1, expected, rtol=0.005)
    assert (lengths - 0.1).sum() == pytest.approx(N * (N + 1) * M * G / (2 * K), rel=0.005)
