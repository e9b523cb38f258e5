"""docs/validation.md section 2: penalty contact as a clipped linear spring-dashpot, and friction."""
import math

import numpy as np
import pytest
from conftest import one_node, simulate
from softbody.validate.oracles import force_ends_restitution

M, K, V0, G = 1.0, 1.0e4, 1.0, 9.81
OMEGA = math.sqrt(K / M)


def bounce(zeta, steps_in_contact):
    """Node hits the plane y = 0 at V0, gravity off; returns (e, contact time) measured."""
    _, tc = force_ends_restitution(zeta)
    tc /= OMEGA
    c = 2 * zeta * math.sqrt(K * M)
    data = one_node([0, 0.05, 0], [0, -V0, 0], mass=M, duration=0.05 / V0 + 2 * tc,
                    dt=tc / steps_in_contact, gravity=[0, 0, 0])
    data["collider"] = [{"shape": "plane", "stiffness": K, "damping": c}]
    p = simulate(data).probes["p"]
    t, y, vy = p[:, 0], p[:, 2], p[:, 5]
    force = np.where(y < 0, -K * y - c * vy, 0.0)  # f = k d + c d', d = -y
    i = np.flatnonzero(y < 0)[0]  # first sample in contact: interpolate where y crossed 0
    t_in = t[i - 1] + (t[i] - t[i - 1]) * y[i - 1] / (y[i - 1] - y[i])
    j = i + np.flatnonzero(force[i:] <= 0)[0]  # first sample after the force ended
    t_out = t[j - 1] + (t[j] - t[j - 1]) * force[j - 1] / (force[j - 1] - force[j])
    return vy[-1] / V0, t_out - t_in


@pytest.mark.parametrize("zeta", [0.1, 0.2, 0.5])
def test_restitution_matches_force_ends_formula(zeta):
    e_ref, _ = force_ends_restitution(zeta)
    e, _ = bounce(zeta, steps_in_contact=50)
    assert e == pytest.approx(e_ref, rel=0.01)


@pytest.mark.parametrize("zeta", [0.1, 0.2, 0.5])
def test_contact_time_matches_force_ends_formula(zeta):
    _, tc_ref = force_ends_restitution(zeta)
    _, tc = bounce(zeta, steps_in_contact=200)
    assert tc == pytest.approx(tc_ref / OMEGA, rel=0.01)


def test_force_ends_values_from_validation_table():
    # the oracle itself, against the numbers quoted in docs/validation.md section 2
    assert force_ends_restitution(0.1)[0] == pytest.approx(0.7441, abs=1e-4)
    assert force_ends_restitution(0.2)[0] == pytest.approx(0.5717, abs=1e-4)
    assert force_ends_restitution(0.5)[0] == pytest.approx(0.2984, abs=1e-4)
    assert force_ends_restitution(0.2)[1] == pytest.approx(2.795, abs=1e-3)


@pytest.mark.parametrize("shape", [
    {"shape": "plane"},
    {"shape": "sphere", "center": [0, -1.0, 0], "radius": 1.0},
    {"shape": "box", "center": [0, -0.5, 0], "half_extents": [1, 0.5, 1], "rotation": [0, 30, 0]},
    {"shape": "capsule", "a": [-1, -0.5, 0], "b": [1, -0.5, 0], "radius": 0.5},
], ids=lambda s: s["shape"])
def test_resting_penetration_is_mg_over_k(shape):
    r = 0.02
    data = one_node([0, r, 0], mass=M, radius=r, duration=1.0, dt=2e-4, gravity=[0, -G, 0])
    data["simulation"]["probe_rate"] = 10.0
    data["collider"] = [{**shape, "stiffness": K, "damping": 2 * 0.5 * math.sqrt(K * M)}]
    p = simulate(data).probes["p"]
    assert abs(p[-1, 5]) < 1e-9  # at rest
    assert r - p[-1, 2] == pytest.approx(M * G / K, rel=0.01)


def sliding(mu, v0, collider_velocity=(0, 0, 0), duration=1.0):
    d = M * G / K  # start at the resting penetration, so the normal force is m g from the start
    data = one_node([0, -d, 0], [v0, 0, 0], mass=M, duration=duration, dt=1e-4, gravity=[0, -G, 0])
    data["simulation"]["probe_rate"] = 100.0
    data["collider"] = [{"shape": "box", "center": [0, -0.5, 0], "half_extents": [50, 0.5, 50],
                         "stiffness": K, "damping": 2 * 0.5 * math.sqrt(K * M), "friction": mu,
                         "velocity": list(collider_velocity)}]
    return simulate(data).probes["p"]


@pytest.mark.parametrize("mu", [0.2, 0.5])
def test_sliding_node_stops_after_coulomb_distance(mu):
    v0 = 2.0
    p = sliding(mu, v0, duration=1.5)
    assert abs(p[-1, 4]) < 1e-9  # stopped, and stays stopped (no creep)
    assert p[-1, 1] == pytest.approx(v0 ** 2 / (2 * mu * G), rel=0.02)


def test_moving_collider_drags_resting_node():
    mu, u, T = 0.4, 1.0, 1.0
    p = sliding(mu, 0.0, collider_velocity=(u, 0, 0), duration=T)
    assert p[-1, 4] == pytest.approx(u, rel=1e-6)  # carried along once it sticks
    # it slipped at deceleration mu g until it matched the belt: x = u T - u^2 / (2 mu g)
    assert p[-1, 1] == pytest.approx(u * T - u ** 2 / (2 * mu * G), rel=0.02)
