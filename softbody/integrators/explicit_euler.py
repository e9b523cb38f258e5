"""Explicit (forward) Euler: x' = x + h v, v' = v + h f(x, v) / m, both from the old state.

First order.  Undamped it is unstable at every step size: each step multiplies the energy of
the oscillator by (1 + w^2 h^2).  With damping ratio zeta < 1 it is stable for w h < 2 zeta.
Kept for comparison; use symplectic Euler instead.  It is symplectic Euler's pass with the
position update moved before the velocity update.
"""

from .. import methods
from . import register
from .symplectic_euler import SymplecticEuler


@register
class ExplicitEuler(methods.ExplicitEuler, SymplecticEuler):
    velocity_first = False
