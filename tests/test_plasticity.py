"""Plasticity (issue 17): rest lengths creep beyond the yield strain, and only there.

Oracle (kernels/damage.py): with strain eps = (l - L) / L, yield strain y and rate r,
dL/dt = r (l - (1 + y) L) for eps > y, r (l - (1 - y) L) for eps < -y, 0 otherwise.  A spring
held at length l from L0 follows L(t) = L* + (L0 - L*) exp(-r (1 +- y) t), L* = l / (1 +- y):
its strain relaxes toward the yield strain and never below it.
"""
import math

import numpy as np
import pytest

from conftest import Frames
from softbody.scene import parse_scene
from softbody.simulation import Simulation

Y, RATE, L0 = 0.1, 2.0, 0.1


def held(lengths, duration=1.0, dt=1e-3, **body):
    """Springs of rest length L0 between pinned node pairs held ``lengths`` apart (and one free node)."""
    positions, springs = [], []
    for s, l in enumerate(lengths):
        positions += [[0.0, 0.0, 0.3 * s], [l, 0.0, 0.3 * s]]
        springs.append([2 * s, 2 * s + 1, 100.0, 0.0, L0])
    positions.append([0.0, 1.0, 0.0])
    return {"simulation": {"duration": duration, "dt": dt, "precision": "f64", "gravity": [0.0, 0.0, 0.0]},
            "body": [{"type": "points", "name": "p", "positions": positions, "springs": springs,
                      "pin": list(range(2 * len(lengths))), "yield_strain": Y, "plastic_rate": RATE, **body}]}


def analytic(l: float, t: float) -> float:
    side = 1 + Y if l > L0 else 1 - Y
    target = l / side
    return target + (L0 - target) * math.exp(-RATE * side * t)


def test_held_stretch_creeps_as_the_ode_says_and_not_below_yield():
    lengths = [0.13, 0.105, 0.07, 0.1 * (1 + Y)]  # beyond yield, within it, compressed beyond, at yield
    sim = Simulation(parse_scene(held(lengths)))
    dt = sim.timing.dt
    for steps in (100, 400, 500):
        sim.step(steps)
        t = sim.steps_done * dt
        rest = sim.solver.damage.rest()
        assert rest[0] == pytest.approx(analytic(0.13, t), rel=1e-12)
        assert rest[2] == pytest.approx(analytic(0.07, t), rel=1e-12)
        assert rest[1] == L0 and rest[3] == L0  # bit for bit: never changes within the yield strain
        assert (0.13 - rest[0]) / rest[0] > Y and (0.07 - rest[2]) / rest[2] < -Y  # it never crosses the yield
    # after 1 s the stretched spring has crept most of the way to l / (1 + y)
    assert (rest[0] - L0) / (0.13 / (1 + Y) - L0) == pytest.approx(1 - math.exp(-RATE * (1 + Y)), rel=1e-12)
    summary = sim.run().summary
    assert summary["plastic_springs"] == 2 and summary["plastic_max_rest_change"] > 0.015


def test_vibration_within_yield_leaves_rest_lengths_alone():
    """A free mass ringing on a spring at 0.9 of the yield strain: rest lengths stay bit for bit."""
    data = {"simulation": {"duration": 0.5, "dt": 1e-4, "precision": "f64", "gravity": [0.0, 0.0, 0.0]},
            "body": [{"type": "points", "name": "p", "positions": [[0, 0, 0], [L0 * (1 + 0.9 * Y), 0, 0]],
                      "masses": [1.0, 0.01], "pin": [0], "springs": [[0, 1, 100.0, 0.0, L0]],
                      "yield_strain": Y, "plastic_rate": RATE}],
            "probe": [{"name": "tip", "body": "p", "node": 1}]}
    sim = Simulation(parse_scene(data))
    result = sim.run()
    x = result.probes["tip"][:, 1]
    assert x.min() < L0 * (1 - 0.85 * Y)  # it swings to the compressed side too
    assert sim.solver.damage.rest()[0] == L0 and result.summary["plastic_springs"] == 0


def test_stretch_beyond_yield_sets_a_longer_rest_length_and_it_stays():
    """Two masses flung apart stretch their spring beyond yield, then ring down about a longer rest length."""
    data = {"simulation": {"duration": 1.0, "dt": 1e-4, "integrator": "rk4", "precision": "f64",
                           "gravity": [0.0, 0.0, 0.0]},
            "body": [{"type": "points", "name": "p", "positions": [[0, 0, 0], [L0, 0, 0]],
                      "masses": [0.01, 0.01], "springs": [[0, 1, 100.0, 0.2, L0]],
                      "velocities": [[-3.0, 0, 0], [3.0, 0, 0]], "yield_strain": Y, "plastic_rate": 20.0}],
            "probe": [{"name": "a", "body": "p", "node": 0}, {"name": "b", "body": "p", "node": 1}]}
    rec = Frames()
    sim = Simulation(parse_scene(data))
    result = sim.run(observer=rec)
    rest = sim.solver.damage.rest()[0]
    assert rest > L0 * 1.03  # a permanent set (3.6 % here)
    # at rest again, the spring sits at its new rest length
    a, b = result.probes["a"][-1], result.probes["b"][-1]
    assert np.abs(b[4:7] - a[4:7]).max() < 1e-6
    assert b[1] - a[1] == pytest.approx(rest, rel=1e-6)
    # the energy the flow took is in the dissipated column: kinetic + elastic + dissipated = the start's
    e0, e1 = rec.energy[0], rec.energy[-1]
    assert e1[0] + e1[2] + e1[4] == pytest.approx(e0[0] + e0[2], rel=1e-8)


def test_snapshot_continues_plastic_flow_bit_for_bit():
    sim = Simulation(parse_scene(held([0.13, 0.07], duration=0.2)))
    sim.step(50)
    snap = sim.snapshot()
    assert "damage/spring_rest" in snap
    sim.step(70)
    end = sim.snapshot()
    sim.load_snapshot(snap)
    sim.step(70)
    again = sim.snapshot()
    assert all(np.array_equal(v, again[k]) for k, v in end.items())
    assert not np.array_equal(snap["damage/spring_rest"], end["damage/spring_rest"])
    sim.restart()  # back to the scene's rest lengths
    assert sim.solver.damage.rest()[0] == L0
