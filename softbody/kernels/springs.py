"""Spring forces by gathering over each node's CSR row.

Force on node i from spring (i, j): -dir (k (l - l0) + c dir . (v_i - v_j)), dir = (x_i - x_j) / l.
Node i reads its neighbours and writes only itself, so there are no float atomics and the
summation order is fixed.  Damping code is compiled only when some spring is damped.
"""
import taichi as ti

from ..runtime import real


def make_spring_force(fields, damped: bool):
    """A ti.func ``(i, x_i, v_i, xs, vs) -> Vector(4)``: spring force (xyz) and damper power (w).

    Neighbours' positions are read from state slot ``xs`` and their velocities from slot ``vs``.
    """
    f = real()
    X, V = fields.node_x, fields.node_v
    off, nb, k, c, rest = fields.adj_offset, fields.adj_node, fields.adj_k, fields.adj_c, fields.adj_rest

    @ti.func
    def spring_force(i, x_i, v_i, xs, vs):
        force = ti.Vector.zero(f, 3)
        power = ti.cast(0.0, f)
        for e in range(off[i], off[i + 1]):
            j = nb[e]
            d = x_i - X[xs, j]
            length = d.norm()
            if length > 1e-12:
                u = d / length
                s = k[e] * (length - rest[e])
                if ti.static(damped):
                    rate = u.dot(v_i - V[vs, j])
                    s += c[e] * rate
                    power += 0.5 * c[e] * rate * rate  # each node carries half of its springs' loss
                force -= s * u
        return ti.Vector([force[0], force[1], force[2], power])

    return spring_force
