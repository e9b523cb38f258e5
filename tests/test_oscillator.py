"""docs/validation.md section 1: one node on a spring to a pinned node, no gravity."""
import math

import numpy as np
import pytest
from conftest import simulate
from softbody.validate.oracles import damped_oscillator

M, K = 1.0, 100.0
OMEGA = math.sqrt(K / M)
X0 = 0.1  # initial stretch (m); the amplitude errors are relative to it


def oscillator(zeta, omega_h=0.02, periods=10):
    c = 2 * zeta * math.sqrt(K * M)
    h = omega_h / OMEGA
    data = {"simulation": {"duration": periods * 2 * math.pi / OMEGA, "dt": h, "gravity": [0, 0, 0],
                           "precision": "f64", "probe_rate": "step"},
            "body": [{"type": "points", "name": "osc", "positions": [[0, 0, 0], [1 + X0, 0, 0]],
                      "masses": [1.0, M], "springs": [[0, 1, K, c, 1.0]], "pin": [0]}],
            "probe": [{"name": "p", "body": "osc", "node": 1}]}
    p = simulate(data).probes["p"]
    return p[:, 0], p[:, 1] - 1.0, p[:, 4], h


@pytest.mark.parametrize("zeta", [0.1, 1.0, 2.0], ids=["underdamped", "critical", "overdamped"])
def test_damped_regimes_match_analytic(zeta):
    t, x, _, _ = oscillator(zeta)
    err = np.abs(x - damped_oscillator(t, X0, 0.0, OMEGA, zeta)) / X0
    assert t[-1] == pytest.approx(20 * math.pi / OMEGA, rel=1e-3)
    # symplectic Euler's leading error is ~ (omega h / 2) x0 = 1%, shrinking with damping
    assert err.max() < 0.01


def test_undamped_error_is_first_order():
    # max error 1.1% at omega h = 0.02 (the O(h) offset omega h / 2 plus 10 periods of phase drift);
    # RMS over the run stays under 1%, and halving h halves the error (first order).
    t, x, _, _ = oscillator(0.0)
    err = np.abs(x - damped_oscillator(t, X0, 0.0, OMEGA, 0.0)) / X0
    assert np.sqrt(np.mean(err ** 2)) < 0.01
    t2, x2, _, _ = oscillator(0.0, omega_h=0.01)
    err2 = np.abs(x2 - damped_oscillator(t2, X0, 0.0, OMEGA, 0.0)) / X0
    assert err.max() / err2.max() == pytest.approx(2.0, rel=0.1)


def test_symplectic_euler_keeps_modified_energy():
    t, x, v, h = oscillator(0.0, omega_h=0.2)
    e_h = 0.5 * (v ** 2 + OMEGA ** 2 * x ** 2 - OMEGA ** 2 * h * v * x)
    assert np.ptp(e_h) / e_h[0] < 1e-11  # round-off only
    # the x-first update order keeps the sign-flipped quantity instead: this one must drift
    other = 0.5 * (v ** 2 + OMEGA ** 2 * x ** 2 + OMEGA ** 2 * h * v * x)
    assert np.ptp(other) / other[0] > 0.1
