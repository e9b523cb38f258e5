"""Classical fourth-order Runge-Kutta on (x, v).

Four force evaluations a step; stable for w h <= 2 sqrt(2) = 2.83 undamped, with a slow
energy loss below it.  Stage states alternate between slots 2 and 3 so no pass reads what
it writes; node-local sums of the stage slopes accumulate in ``kx``, ``kv``.
"""
import taichi as ti

from .. import methods
from . import register
from .base import Integrator


@register
class RK4(methods.RK4, Integrator):
    slots = 4
    scratch = ("kx", "kv")

    def make_passes(self, fields, model, forces):
        node_force = forces.node_force
        X, V, inv_m = fields.node_x, fields.node_v, fields.node_inv_m
        KX, KV = fields.scratch["kx"], fields.scratch["kv"]
        dissipated = fields.node_dissipated

        def stage(read: int, write: int, dt_eval: float, dt_next: float, weight: float, first: bool, final: bool):
            """Slope at the state in slot ``read`` (time t + dt_eval h); next state x0 + dt_next h k."""

            @ti.func
            def pass_(i, src, dst, t, h):
                r = src
                if ti.static(read >= 0):
                    r = read
                w = dst
                if ti.static(not final):
                    w = write
                x0, v0 = X[src, i], V[src, i]
                kx, kv = ti.Vector.zero(X.dtype, 3), ti.Vector.zero(X.dtype, 3)
                if inv_m[i] > 0:
                    force, power = node_force(i, X[r, i], V[r, i], t + dt_eval * h, h, r, r)
                    kx, kv = V[r, i], inv_m[i] * force
                    dissipated[i] = dissipated[i] + h * weight / 6.0 * power  # plain stores: see base.team_kernel
                if ti.static(first):
                    KX[i], KV[i] = kx, kv
                elif ti.static(not final):
                    KX[i] = KX[i] + weight * kx
                    KV[i] = KV[i] + weight * kv
                if ti.static(final):
                    X[w, i] = x0 + h / 6.0 * (KX[i] + kx)
                    V[w, i] = v0 + h / 6.0 * (KV[i] + kv)
                else:
                    X[w, i] = x0 + dt_next * h * kx
                    V[w, i] = v0 + dt_next * h * kv

            return pass_

        stages = [stage(-1, 2, 0.0, 0.5, 1.0, True, False), stage(2, 3, 0.5, 0.5, 2.0, False, False),
                  stage(3, 2, 0.5, 1.0, 2.0, False, False), stage(2, -1, 1.0, 0.0, 1.0, False, True)]
        reads = ["src", 2, 3, 2]  # the slot each stage's forces are evaluated at
        return [p for read, st in zip(reads, stages) for p in (*forces.passes(read, read), (st, "nodes"))]
