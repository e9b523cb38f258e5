"""Spring forces of grid bodies by index arithmetic: each node gathers its own stencil springs.

The springs of a grid body that share their family's k, c and rest length
(:mod:`softbody.builders.stencil`) need no spring arrays, no CSR rows and no per-spring force buffer:
node i reads its mask (which directions exist, and its group), and for each direction q of the
group (offset o, k, c, rest, read from the small tables ``stencil_off``, ``stencil_par`` of
:class:`~softbody.kernels.fields.Fields`) the spring to node i + o.  Each spring is
evaluated at both its ends (twice the arithmetic of the CSR path's one evaluation a spring, but no
memory traffic beyond the nodes' own state), with the CSR path's expression: at node i,
d = x_i - x_j, so the two ends get forces equal and opposite bit for bit, and each end half the
damper power.  The directions run in increasing offset, so a node sums its springs in the order
of its neighbours' indices, as the CSR path does.  The code does not depend on the groups or their
parameters (they are data), so one compiled kernel serves every grid body; it is compiled only
when a scene has stencil springs.
"""
import taichi as ti

from ..builders.stencil import GROUP_SHIFT
from ..runtime import real


def make_stencil(fields, damped: bool):
    """``(stencil_sum, stencil_energy, stencil_joined)`` ti.funcs over ``fields.stencil_groups``.

    ``stencil_sum(i, sx, sv) -> Vector(4)``: the force (xyz) of node i's stencil springs at the
    positions of state slot ``sx`` and velocities of slot ``sv``, and its half of their damper
    power (w).  ``stencil_energy(i, buf) -> f64``: the elastic energy of the springs node i
    starts (positive offsets).  ``stencil_joined(i, j)``: a stencil spring joins nodes i and j.
    """
    f = real()
    X, V, mask = fields.node_x, fields.node_v, fields.node_stencil
    off, par, length_of = fields.stencil_off, fields.stencil_par, fields.stencil_len

    @ti.func
    def spring(i, j, k, c, rest, sx, sv):
        """The CSR path's expression for the spring from j to i (springs.make_springs), half the power."""
        d = X[sx, i] - X[sx, j]
        length = d.norm()
        res = ti.Vector.zero(f, 4)
        if length > 1e-12:
            u = d / length
            s = k * (length - rest)
            power = ti.cast(0.0, f)
            if ti.static(damped):
                rate = u.dot(V[sv, i] - V[sv, j])
                s += c * rate
                power = c * rate * rate
            res = ti.Vector([-s * u[0], -s * u[1], -s * u[2], 0.5 * power])
        return res

    @ti.func
    def stencil_sum(i, sx, sv):
        acc = ti.Vector.zero(f, 4)
        m = mask[i]
        g = (m >> GROUP_SHIFT) - 1
        if g >= 0:
            for q in range(length_of[g][0]):
                if m & (1 << q):
                    p = par[g, q]
                    acc += spring(i, i + off[g, q], p[0], p[1], p[2], sx, sv)
        return acc

    @ti.func
    def stencil_energy(i, buf):
        e = ti.cast(0.0, ti.f64)
        m = mask[i]
        g = (m >> GROUP_SHIFT) - 1
        if g >= 0:
            for q in range(length_of[g][0]):
                if off[g, q] > 0 and (m & (1 << q)) != 0:
                    p = par[g, q]
                    stretch = ti.cast((X[buf, i] - X[buf, i + off[g, q]]).norm() - p[2], ti.f64)
                    e += 0.5 * ti.cast(p[0], ti.f64) * stretch * stretch
        return e

    @ti.func
    def stencil_joined(i, j):
        found = False
        m = mask[i]
        g = (m >> GROUP_SHIFT) - 1
        if g >= 0:
            for q in range(length_of[g][0]):
                if off[g, q] == j - i and (m & (1 << q)) != 0:
                    found = True
        return found

    return stencil_sum, stencil_energy, stencil_joined
