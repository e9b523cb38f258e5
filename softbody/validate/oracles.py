"""Known answers from VALIDATION.md, written once and used by the tests (and by validate)."""
import math

import numpy as np


def damped_oscillator(t, x0, v0, omega, zeta):
    """Displacement of the linear oscillator x'' + 2 zeta omega x' + omega^2 x = 0 (all regimes)."""
    t = np.asarray(t, dtype=np.float64)
    b = zeta * omega
    if zeta < 1:
        wd = omega * math.sqrt(1 - zeta * zeta)
        return np.exp(-b * t) * (x0 * np.cos(wd * t) + (v0 + b * x0) / wd * np.sin(wd * t))
    if zeta == 1:
        return np.exp(-omega * t) * (x0 + (v0 + omega * x0) * t)
    ws = omega * math.sqrt(zeta * zeta - 1)
    return np.exp(-b * t) * (x0 * np.cosh(ws * t) + (v0 + b * x0) / ws * np.sinh(ws * t))


def force_ends_restitution(zeta):
    """Restitution and contact time (units of 1/omega_n) of a clipped (never pulling) spring-dashpot."""
    b = zeta
    wd = math.sqrt(1 - zeta * zeta)
    if b < 1 / math.sqrt(2):
        phase = math.pi - math.atan(2 * b * wd / (wd * wd - b * b))
    else:
        phase = math.atan(2 * b * wd / (b * b - wd * wd))
    return math.exp(-(b / wd) * phase), phase / wd
