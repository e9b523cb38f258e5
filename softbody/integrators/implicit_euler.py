"""Linearly implicit (backward) Euler after Baraff & Witkin (1998).

One linearised backward-Euler solve a step:

    (M + h D + h^2 S) dv = h (f0 - h S v0),   v' = v0 + dv,   x' = x0 + h v'

with S = -df/dx and D = -df/dv of the springs and the active contact normals (friction stays
explicit).  A compressed spring's stiffness block k (u u^T + (1 - l0/l)(I - u u^T)) would be
indefinite, so (1 - l0/l) is clamped at 0, keeping S positive semi-definite and CG applicable.
The system is solved matrix-free by conjugate gradients (warm-started from the last step's
dv), with pinned nodes filtered out (their dv is held at 0).  Stable at every step size; on the
undamped oscillator each step scales the amplitude by 1/sqrt(1 + w^2 h^2).

Every step runs inside one serialized kernel launch per frame (CG needs global dot products
between passes); ``cg_tolerance`` (relative residual) and ``cg_max_iterations`` come from the
scene, and the iteration counts go to summary.json.  (A Jacobi preconditioner was tried on the
stiff validation cloth: 25 % fewer iterations at dt = 1e-2, 15 % more at 1e-3; not kept.)
"""
from typing import NamedTuple

import taichi as ti

from .. import methods
from ..kernels.contact import make_contact
from ..kernels.fields import COUNT
from ..kernels.forces import Forces
from ..runtime import real
from . import register
from .base import Integrator, make_recorder


@register
class ImplicitEuler(methods.ImplicitEuler, Integrator):
    stencils = False  # the CG products walk each node's CSR row (make_spring_product)

    def __init__(self, fields, model, serial: bool, settings=None):
        self.tolerance = getattr(settings, "cg_tolerance", 1e-6)
        self.max_iterations = getattr(settings, "cg_max_iterations", 200)
        super().__init__(fields, model, serial=True)  # see the module docstring

    def _build(self, fields, model):
        f = real()
        n = fields.rows  # the node fields' bucket (kernels/fields.py, "Bucketed fields")
        vec = lambda: ti.Vector.field(3, dtype=f, shape=n)  # noqa: E731
        b, r, p, Ap, dv, pv = (vec() for _ in range(6))
        Jc = ti.Matrix.field(3, 3, dtype=f, shape=n)
        self.iterations = ti.field(ti.i64, shape=3)  # total, steps, max
        work = _Work(b=b, r=r, p=p, Ap=Ap, dv=dv, pv=pv, Jc=Jc, iterations=self.iterations)
        forces = self.forces = Forces(fields, model)
        has_contact = bool(model.colliders)
        contact_jacobian = make_contact(fields, model.colliders).jacobian if has_contact else None
        spring_product = make_spring_product(fields, model)
        matvec = make_matvec(fields, Jc, spring_product)
        self._run = make_step_kernel(fields, model, forces, work, spring_product, matvec, contact_jacobian,
                                     make_recorder(fields))
        self.dv = dv  # the warm start carried from step to step

    def reset(self) -> None:
        super().reset()
        for fld in (self.dv, self.iterations):  # warm start and counters
            fld.fill(0)

    def carried_fields(self) -> dict:
        return {"dv": self.dv, "cg_iterations": self.iterations}

    def advance(self, steps: int, step0: int, h: float, lo: int = 0) -> None:
        self._run(steps, self.src, lo, (step0 - lo) * h, h, self.tolerance, self.max_iterations)
        self.src = (self.src + steps) % 2

    def warmup(self) -> None:
        self._run(0, self.src, 0, 0.0, 1.0, self.tolerance, self.max_iterations)
        ti.sync()

    def stats(self) -> dict:
        total, steps, worst = (int(q) for q in self.iterations.to_numpy())
        return {"cg_iterations": total, "cg_iterations_per_step": total / steps if steps else 0.0,
                "cg_iterations_max": worst, "cg_tolerance": self.tolerance, "cg_max_iterations": self.max_iterations}


class _Work(NamedTuple):
    """The per-node fields of the CG solve: rhs b, residual r, direction p, A p, the solution dv
    (the warm start), the start velocity pv (0 at pinned nodes), the contact block Jc = h D + h^2 S,
    and the iteration counters (total, steps, max)."""

    b: object
    r: object
    p: object
    Ap: object
    dv: object
    pv: object
    Jc: object
    iterations: object


def make_spring_product(fields, model):
    """ti.func ``spring_product(i, src, P, hc, hk)``: node i's row of (hc D + hk S) P over its springs."""
    f = real()
    X = fields.node_x
    off, nb, sp = fields.adj_offset, fields.adj_node, fields.adj_spring
    k, c, rest = fields.spring_k, fields.spring_c, fields.spring_rest
    damped = model.spring_damped

    @ti.func
    def spring_product(i, src, P: ti.template(), hc, hk):
        """sum over node i's springs of (hc c u u^T + hk k S_e) (P_i - P_j), S_e with the PSD clamp."""
        y = ti.Vector.zero(f, 3)
        for q in range(off[i], off[i + 1]):
            j, e = nb[q], sp[q]
            d = X[src, i] - X[src, j]
            length = d.norm()
            if length > 1e-12:
                u = d / length
                dp = P[i] - P[j]
                along = u.dot(dp)
                alpha = ti.max(0.0, 1.0 - rest[e] / length)
                s = hk * k[e] * (along * u + alpha * (dp - along * u))
                if ti.static(damped):
                    s += hc * c[e] * along * u
                y += s
        return y

    return spring_product


def make_matvec(fields, Jc, spring_product):
    """ti.func ``matvec(i, src, P, h)``: node i's row of (M + h D + h^2 S) P (0 at pinned nodes)."""
    f = real()
    inv_m = fields.node_inv_m

    @ti.func
    def matvec(i, src, P: ti.template(), h):
        y = ti.Vector.zero(f, 3)
        if inv_m[i] > 0:
            y = P[i] / inv_m[i] + Jc[i] @ P[i] + spring_product(i, src, P, h, h * h)
        return y

    return matvec


def make_step_kernel(fields, model, forces, work, spring_product, matvec, contact_jacobian, record):
    """Kernel ``run(steps, src0, lo, t0, h, tol, max_it)``: ``steps`` implicit steps, serialized (module docstring)."""
    f, cnt, NODES = real(), fields.counts, COUNT["nodes"]  # the true counts, read at run time
    X, V, inv_m, dissipated = fields.node_x, fields.node_v, fields.node_inv_m, fields.node_dissipated
    b, r, p, Ap, dv, pv, Jc, iterations = work
    node_force, has_contact = forces.node_force, contact_jacobian is not None
    pre = [q for q in forces.before_step + forces.passes() if forces.sizes[q[1]] > 0]  # damage, springs, grid
    pre_funcs, pre_kinds = [q[0] for q in pre], [COUNT[q[1]] for q in pre]
    # the impulse and projection colliders act on each node after its update, as in every integrator
    after = [q[0] for q in forces.after_step]

    @ti.kernel
    def run(steps: ti.i32, src0: ti.i32, lo: ti.i32, t0: f, h: f, tol: f, max_it: ti.i32):
        ti.loop_config(serialize=True)
        for s in range(steps):
            n, src = cnt[NODES], (src0 + s) % 2
            dst = 1 - src
            t = t0 + (lo + s) * h
            for k in ti.static(range(len(pre_funcs))):  # not "p": that is the CG direction field
                for e in range(cnt[pre_kinds[k]]):
                    pre_funcs[k](e, src, dst, t, h)
            for i in range(n):  # explicit forces, contact Jacobians, rhs without the spring S v0
                x, v = X[src, i], V[src, i]
                pv[i] = ti.Vector.zero(f, 3)
                Jc[i] = ti.Matrix.zero(f, 3, 3)
                b[i] = ti.Vector.zero(f, 3)
                if inv_m[i] > 0:
                    force, power = node_force(i, x, v, t, h, src, src)
                    pv[i] = v
                    b[i] = h * force
                    if ti.static(has_contact):
                        S, D = contact_jacobian(i, x, v, t)
                        Jc[i] = h * D + h * h * S
                        b[i] -= h * h * (S @ v)
                    dissipated[i] += h * power
            bb = 0.0
            rr = 0.0
            for i in range(n):
                if inv_m[i] > 0:
                    b[i] -= spring_product(i, src, pv, 0.0, h * h)
                bb += b[i].dot(b[i])
            for i in range(n):
                r[i] = b[i] - matvec(i, src, dv, h)
                if inv_m[i] == 0:
                    r[i] = ti.Vector.zero(f, 3)
                    dv[i] = ti.Vector.zero(f, 3)
                p[i] = r[i]
                rr += r[i].dot(r[i])
            it = 0
            while it < max_it and rr > tol * tol * bb:
                pAp = 0.0
                for i in range(n):
                    Ap[i] = matvec(i, src, p, h)
                    pAp += p[i].dot(Ap[i])
                alpha = rr / pAp
                rr_new = 0.0
                for i in range(n):
                    dv[i] += alpha * p[i]
                    r[i] -= alpha * Ap[i]
                    rr_new += r[i].dot(r[i])
                beta = rr_new / rr
                for i in range(n):
                    p[i] = r[i] + beta * p[i]
                rr = rr_new
                it += 1
            iterations[0] += it
            iterations[1] += 1
            iterations[2] = ti.max(iterations[2], it)
            for i in range(n):
                x, v = X[src, i], V[src, i]
                if inv_m[i] > 0:
                    v += dv[i]
                    x += h * v
                X[dst, i] = x
                V[dst, i] = v
                for a in ti.static(range(len(after))):
                    after[a](i, src, dst, t, h)
                record(i, dst, s)

    return run
