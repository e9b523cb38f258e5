"""Spring forces in two deterministic passes: one over springs, one gather over each node's row.

Spring (i, j) pushes node i with -dir (k (l - l0) + c dir . (v_i - v_j)), dir = (x_i - x_j) / l,
and node j with the opposite.  The spring pass evaluates each spring once and stores the force
on its first end (the lower node index, see :class:`softbody.model.Model`); the node pass sums
its CSR row in neighbour order: the springs where it is the second end (negated), then those
where it is the first (two loops, no sign array, no branch).  No float atomics,
so results are the same bit for bit serial or parallel; each spring's square root and division
is done once instead of once per end (1.35x faster on the benchmark cloth than gathering both).
Damping code is compiled only when some spring is damped.
"""
import taichi as ti

from ..runtime import real


def make_springs(fields, damped: bool):
    """Returns ``(spring_pass, spring_sum)``.

    ``spring_pass(xs, vs)`` builds a pass ``(e, src, dst, t, h)`` evaluating spring e at the
    positions of slot ``xs`` and velocities of slot ``vs`` (each "src", "dst" or a slot number);
    ``spring_sum(i) -> Vector(4)`` is node i's spring force (xyz) and its half of the damper power (w)
    from the latest spring pass.
    """
    f = real()
    X, V = fields.node_x, fields.node_v
    ij, k, c, rest, out = fields.spring_ij, fields.spring_k, fields.spring_c, fields.spring_rest, fields.spring_f
    off, split, spring_of = fields.adj_offset, fields.adj_split, fields.adj_spring

    def spring_pass(xs="src", vs="src"):
        @ti.func
        def pass_(e, src, dst, t, h):
            sx, sv = slot(xs, src, dst), slot(vs, src, dst)
            a, b = ij[e][0], ij[e][1]
            d = X[sx, a] - X[sx, b]
            length = d.norm()
            res = ti.Vector.zero(f, 4)
            if length > 1e-12:
                u = d / length
                s = k[e] * (length - rest[e])
                power = ti.cast(0.0, f)
                if ti.static(damped):
                    rate = u.dot(V[sv, a] - V[sv, b])
                    s += c[e] * rate
                    power = c[e] * rate * rate
                res = ti.Vector([-s * u[0], -s * u[1], -s * u[2], power])
            out[e] = res

        return pass_

    @ti.func
    def spring_sum(i):
        acc = ti.Vector.zero(f, 4)
        for q in range(off[i], split[i]):  # node i is the second end: the stored force, negated
            r = out[spring_of[q]]
            acc += ti.Vector([-r[0], -r[1], -r[2], 0.5 * r[3]])
        for q in range(split[i], off[i + 1]):  # node i is the first end
            r = out[spring_of[q]]
            acc += ti.Vector([r[0], r[1], r[2], 0.5 * r[3]])
        return acc

    return spring_pass, spring_sum


@ti.func
def slot(which: ti.template(), src, dst):
    """The state slot named by ``which`` ("src", "dst" or a number), resolved at compile time."""
    r = src
    if ti.static(which == "dst"):
        r = dst
    elif ti.static(not isinstance(which, str)):
        r = which
    return r
