"""Explicit (forward) Euler: x' = x + h v, v' = v + h f(x, v) / m, both from the old state.

First order.  Undamped it is unstable at every step size: each step multiplies the energy of
the oscillator by (1 + w^2 h^2).  With damping ratio zeta < 1 it is stable for w h < 2 zeta.
Kept for comparison; use symplectic Euler instead.  It is symplectic Euler's pass with the
position update moved before the velocity update.
"""
import numpy as np

from . import register
from .symplectic_euler import SymplecticEuler


@register
class ExplicitEuler(SymplecticEuler):
    name = "explicit_euler"
    velocity_first = False

    @staticmethod
    def oscillator_step(state, a, zeta):
        x, y = state
        return np.array([x + a * y, y + a * (-x - 2 * zeta * y)])
