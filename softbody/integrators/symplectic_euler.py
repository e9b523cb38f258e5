"""Symplectic (semi-implicit) Euler: v first, then x with the new v.

v' = v + h f(x, v) / m;  x' = x + h v'.  First order; for the undamped oscillator it keeps
E_h = 1/2 (v^2 + w^2 x^2 - w^2 h v x) constant and is stable for w h < 2; with damping ratio
zeta the limit is w h < 2 (sqrt(1 + zeta^2) - zeta)  (1.81 at zeta 0.1, 1.24 at 0.5).
"""
import taichi as ti

from .. import methods
from . import register
from .base import Integrator


@register
class SymplecticEuler(methods.SymplecticEuler, Integrator):
    #: update v before x (symplectic Euler); False gives explicit Euler
    velocity_first = True

    def make_passes(self, fields, model, forces):
        node_force = forces.node_force
        X, V, inv_m = fields.node_x, fields.node_v, fields.node_inv_m
        dissipated = fields.node_dissipated
        velocity_first = self.velocity_first

        @ti.func
        def step(i, src, dst, t, h):
            x, v = X[src, i], V[src, i]
            if inv_m[i] > 0:
                force, power = node_force(i, x, v, t, h, src, src)
                if ti.static(velocity_first):
                    v += h * inv_m[i] * force
                    x += h * v
                else:
                    x += h * v
                    v += h * inv_m[i] * force
                dissipated[i] = dissipated[i] + h * power  # a plain store: see base.team_kernel
            X[dst, i] = x
            V[dst, i] = v

        return [*forces.passes(), (step, "nodes")]
