"""Known answers of docs/validation.md, written once: used by ``softbody validate`` and the tests."""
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


def overlap_ends_restitution(zeta):
    """Restitution of a spring-dashpot allowed to pull until the overlap returns to zero."""
    return math.exp(-math.pi * zeta / math.sqrt(1 - zeta * zeta))


def peak_penetration(v, omega, zeta):
    """Largest overlap of a linear spring-dashpot hit at speed v (force allowed to pull)."""
    if zeta == 0:
        return v / omega
    return (v / omega) * math.exp(-zeta * math.acos(zeta) / math.sqrt(1 - zeta * zeta))


def chain_mode(N, j=1):
    """Angular frequency factor and shape of mode j of a fixed-free chain of N equal masses.

    Returns (f, phi): omega_j = f sqrt(k / m), phi[n - 1] = sin(n (2j - 1) pi / (2N + 1)), n = 1..N.
    """
    n = np.arange(1, N + 1)
    return 2 * math.sin((2 * j - 1) * math.pi / (2 * (2 * N + 1))), np.sin(n * (2 * j - 1) * math.pi / (2 * N + 1))


def chain_equilibrium_extensions(N, m, g, k):
    """Static extension of each spring i = 1..N of a hanging chain, counted from the top."""
    i = np.arange(1, N + 1)
    return (N - i + 1) * m * g / k
