"""Velocity Verlet: x' = x + h v + h^2/2 a,  v' = v + h/2 (a + a').

Second order, symplectic when forces depend on x only; stable for w h < 2 undamped.  With
velocity-dependent forces (dampers, friction) a' is evaluated at the predicted velocity
v + h a, which keeps second order.  a' is kept for the next step (one force evaluation a
step; the first step's a is computed once before it).

Passes: (1) node-local drift x' and prediction (slot 2 holds the predicted v); (2) springs at
(x', v_pred) (and the contact grid); (3) forces on each node, then the velocity update into ``dst``.
"""
import taichi as ti

from .. import methods
from . import register
from .base import Integrator

PRED = 2  # slot of the predicted velocities


@register
class VelocityVerlet(methods.VelocityVerlet, Integrator):
    slots = 3
    scratch = ("acc",)

    def make_passes(self, fields, model, forces):
        node_force = forces.node_force
        X, V, inv_m, acc = fields.node_x, fields.node_v, fields.node_inv_m, fields.scratch["acc"]
        dissipated = fields.node_dissipated

        @ti.func
        def drift(i, src, dst, t, h):
            x, v, a = X[src, i], V[src, i], acc[i]
            X[dst, i] = x + h * v + 0.5 * h * h * a
            V[PRED, i] = v + h * a

        @ti.func
        def kick(i, src, dst, t, h):
            v = V[src, i]
            if inv_m[i] > 0:
                force, power = node_force(i, X[dst, i], V[PRED, i], t + h, h, dst, PRED)
                a1 = inv_m[i] * force
                v += 0.5 * h * (acc[i] + a1)
                acc[i] = a1
                dissipated[i] = dissipated[i] + h * power  # a plain store: see base.team_kernel
            V[dst, i] = v

        return [(drift, "nodes"), *forces.passes("dst", PRED), (kick, "nodes")]

    def make_prime(self, fields, model, forces):
        node_force = forces.node_force
        X, V, inv_m, acc = fields.node_x, fields.node_v, fields.node_inv_m, fields.scratch["acc"]

        @ti.func
        def prime(i, src, dst, t, h):
            a = ti.Vector.zero(X.dtype, 3)
            if inv_m[i] > 0:
                force, power = node_force(i, X[src, i], V[src, i], t, h, src, src)
                a = inv_m[i] * force
            acc[i] = a

        return [*forces.passes(), (prime, "nodes")]
