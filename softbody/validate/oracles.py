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


def cantilever_tip(load: float, length: float = 1.0, steps: int = 1000):
    """Tip (drop, reach) of a clamped beam of length L bent by its own weight: the elastica.

    ``load`` is q L^3 / B (q the weight per length, B the bending rigidity, the beam inextensible).
    The angle theta(s) below the horizontal obeys B theta'' = -q (L - s) cos theta with theta(0) = 0
    and no moment at the tip, theta'(L) = 0; the root curvature theta'(0) is found by bisection
    (shooting, RK4 in s), then drop = int sin theta ds and reach = int cos theta ds.  Small loads
    give the Euler-Bernoulli drop q L^4 / (8 B).
    """
    ds = 1.0 / steps

    def shoot(k0):
        def rate(s, y):  # y = (theta, theta', drop, reach), s and lengths in units of L
            return np.array([y[1], -load * (1.0 - s) * math.cos(y[0]), math.sin(y[0]), math.cos(y[0])])

        y, s = np.array([0.0, k0, 0.0, 0.0]), 0.0
        for _ in range(steps):
            a = rate(s, y)
            b = rate(s + ds / 2, y + ds / 2 * a)
            c = rate(s + ds / 2, y + ds / 2 * b)
            d = rate(s + ds, y + ds * c)
            y, s = y + ds / 6 * (a + 2 * b + 2 * c + d), s + ds
        return y

    lo, hi = 0.0, load / 2  # theta'(L) < 0 at lo; >= 0 at hi (cos theta <= 1)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if shoot(mid)[1] < 0 else (lo, mid)
    y = shoot(0.5 * (lo + hi))
    return y[2] * length, y[3] * length


#: the first zero of the Bessel function J0
J0_FIRST_ZERO = 2.404825557695773


def bessel_j0(x):
    """J0(x) by its power series, sum (-1)^m (x/2)^(2m) / (m!)^2 (to round-off for |x| <= 5)."""
    x = np.asarray(x, dtype=np.float64)
    term, total = np.ones_like(x), np.ones_like(x)
    for m in range(1, 40):
        term = -term * (x / 2) ** 2 / (m * m)
        total = total + term
    return total


def hanging_chain_omega(g: float, length: float) -> float:
    """Lowest angular frequency of a heavy chain (or rope) of length L hanging from its top and
    swinging sideways in a plane: omega_1 = (j_0,1 / 2) sqrt(g / L), the sideways displacement
    J0(j_0,1 sqrt(z / L)) at height z above the free end (Bernoulli, 1732)."""
    return J0_FIRST_ZERO / 2 * math.sqrt(g / length)
