"""Explicit (forward) Euler: x' = x + h v, v' = v + h f(x, v) / m, both from the old state.

First order.  Undamped it is unstable at every step size: each step multiplies the energy of
the oscillator by (1 + w^2 h^2).  With damping ratio zeta < 1 it is stable for w h < 2 zeta.
Kept for comparison; use symplectic Euler instead.
"""
import numpy as np
import taichi as ti

from . import register
from .base import Integrator


@register
class ExplicitEuler(Integrator):
    name = "explicit_euler"

    @staticmethod
    def oscillator_step(state, a, zeta):
        x, y = state
        return np.array([x + a * y, y + a * (-x - 2 * zeta * y)])

    def make_passes(self, fields, model, forces):
        node_force = forces.node_force
        X, V, inv_m = fields.node_x, fields.node_v, fields.node_inv_m
        pen_max, dissipated = fields.node_pen_max, fields.node_dissipated

        @ti.func
        def step(i, src, dst, t, h):
            x, v = X[src, i], V[src, i]
            if inv_m[i] > 0:
                force, power, pen = node_force(i, x, v, t, h)
                x += h * v
                v += h * inv_m[i] * force
                dissipated[i] += h * power
                pen_max[i] = ti.max(pen_max[i], pen)
            X[dst, i] = x
            V[dst, i] = v

        return [*forces.passes(), (step, "nodes")]
