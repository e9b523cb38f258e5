"""Node-node penalty contact between soft nodes, found with a uniform spatial hash grid.

Two nodes i, j touch when closer than r_i + r_j; the force on i is n max(0, k d + c d'),
d = r_i + r_j - |x_i - x_j|, n = (x_i - x_j)/|x_i - x_j| (never pulling).  Nodes joined by a
spring never touch each other, and a pair touches only if both belong to a body with
``self_collision = true`` (same body) or ``[simulation] body_contact = true`` (different bodies).

The grid is rebuilt before every force evaluation, in Taichi:

1. ``clear``: zero the bucket counts (one pass over the table);
2. ``count``: each node finds its cell and bucket (integer atomics only);
3. ``place``: a serialized prefix sum and placement, so every bucket lists its nodes in index
   order and the force sums, gathered by each node over the 2 x 2 x 2 cells nearest it (cells are
   twice the contact distance), are the same bit for bit serial or parallel.

The force on i is computed by i itself and the force on j by j, with exactly negated inputs, so
pair forces cancel to round-off and momentum is conserved.  Cost grows linearly with the node
count (cell size = the largest contact distance).  Node-triangle contact (:mod:`.tricontact`)
searches the same grid.
"""
import numpy as np
import taichi as ti

from ..runtime import real
from .upload import fill as fill_fields

PRIMES = (73856093, 19349663, 83492791)


class SelfContact:
    """Fields and passes of node-node contact.

    ``passes(xs, vs)`` rebuilds the grid from positions in slot ``xs`` (velocities in ``vs``);
    ``contact_force(i, x, v) -> (force, power, pen)`` then gathers node i's contacts.
    """

    def __init__(self, fields, model):
        f = real()
        group, self_flags, body_contact = model.contact_group, model.self_collision, model.body_contact
        active = group >= 0
        n = model.n_nodes
        self.enabled = bool(active.any())
        # cells twice the largest contact distance: a node's contacts lie in the 2 x 2 x 2 cells nearest it
        self.r_max = float(model.node_radius[active].max()) if self.enabled else 0.25
        reach_max = 2.0 * self.r_max
        cell = 2.0 * reach_max
        table = 1 << int(np.ceil(np.log2(max(2 * int(active.sum()), 16))))
        k_c, c_c = model.node_contact_k, model.node_contact_c
        damped = c_c > 0

        node_group = ti.field(ti.i32, shape=n)
        body_self = ti.field(ti.i32, shape=max(len(self_flags), 1))
        fill_fields([(node_group, group), (body_self, self_flags.astype(np.int32) if len(self_flags) else np.zeros(1, np.int32))])
        node_bucket = ti.field(ti.i32, shape=n)
        node_cell = ti.Vector.field(3, ti.i32, shape=n)
        node_side = ti.Vector.field(3, ti.i32, shape=n)  # per axis, the nearer neighbouring cell: -1 or +1
        count = ti.field(ti.i32, shape=table)
        start = ti.field(ti.i32, shape=table + 1)
        fill = ti.field(ti.i32, shape=table)
        sorted_nodes = ti.field(ti.i32, shape=n)
        sorted_x, sorted_v = (ti.Vector.field(3, f, shape=n) for _ in range(2))  # bucket order: compact reads
        sorted_cell = ti.Vector.field(3, ti.i32, shape=n)
        sorted_group = ti.field(ti.i32, shape=n)
        X, V, off, nb, radius_of = fields.node_x, fields.node_v, fields.adj_offset, fields.adj_node, fields.node_radius

        inv_cell = 1.0 / cell

        @ti.func
        def bucket(c):
            h = (c[0] * PRIMES[0]) ^ (c[1] * PRIMES[1]) ^ (c[2] * PRIMES[2])
            return h & (table - 1)

        def passes(xs="src", vs="src"):
            from .springs import slot

            @ti.func
            def clear(q, src, dst, t, h):
                count[q] = 0

            @ti.func
            def count_nodes(i, src, dst, t, h):
                node_bucket[i] = -1
                if node_group[i] >= 0:
                    # one multiply and comparisons against exact values: the same cells in every kernel
                    u = X[slot(xs, src, dst), i] * inv_cell
                    cf = ti.floor(u)
                    c = ti.cast(cf, ti.i32)
                    node_side[i] = ti.Vector([1 if u[a] >= cf[a] + 0.5 else -1 for a in ti.static(range(3))])
                    b = bucket(c)
                    node_cell[i] = c
                    node_bucket[i] = b
                    ti.atomic_add(count[b], 1)

            @ti.func
            def place(q, src, dst, t, h):
                start[0] = 0
                for b in range(table):
                    start[b + 1] = start[b] + count[b]
                    fill[b] = start[b]
                for i in range(n):  # index order within each bucket: deterministic sums
                    b = node_bucket[i]
                    if b >= 0:
                        sorted_nodes[fill[b]] = i
                        sorted_cell[fill[b]] = node_cell[i]
                        sorted_group[fill[b]] = node_group[i]
                        sorted_x[fill[b]] = X[slot(xs, src, dst), i]
                        sorted_v[fill[b]] = V[slot(vs, src, dst), i]
                        fill[b] = fill[b] + 1  # no atomic (a team kernel would keep one)

            return [(clear, "cells"), (count_nodes, "nodes"), (place, "once")]

        @ti.func
        def joined(i, j):
            found = False
            for q in range(off[i], off[i + 1]):
                if nb[q] == j:
                    found = True
            return found

        @ti.func
        def contact_force(i, x, v):
            """(force, power, pen) on node i from every node it touches."""
            force = ti.Vector.zero(f, 3)
            power = ti.cast(0.0, f)
            pen_max = ti.cast(0.0, f)
            gi = node_group[i]
            if gi >= 0:
                # the 2 x 2 x 2 block of cells around x: the own cell and, per axis, the nearer neighbour
                ci = node_cell[i]
                side = node_side[i]
                for dz, dy, dx in ti.static(ti.ndrange(2, 2, 2)):
                    c = ci + ti.Vector([dx * side[0], dy * side[1], dz * side[2]])
                    b = bucket(c)
                    for q in range(start[b], start[b + 1]):
                        d = x - sorted_x[q]
                        # nested ifs, not "and" (Taichi evaluates both sides): cheap rejections first, the
                        # square root and the row scan of joined() only for pairs that touch
                        if d.norm_sqr() < reach_max * reach_max:
                            j = sorted_nodes[q]
                            gj = sorted_group[q]
                            if j != i and (sorted_cell[q] == c).all() and (
                                    (gi == gj and body_self[gi] == 1) or (gi != gj and ti.static(body_contact))):
                                reach = radius_of[i] + radius_of[j]
                                if d.norm_sqr() < reach * reach:
                                    dist = d.norm()
                                    pen = reach - dist
                                    if dist > 1e-12 and not joined(i, j):
                                        u = d / dist
                                        fn = k_c * pen
                                        if ti.static(damped):
                                            rate = u.dot(v - sorted_v[q])
                                            fn -= c_c * rate
                                            if fn > 0:
                                                power += 0.5 * c_c * rate * rate
                                        if fn > 0:
                                            force += fn * u
                                        pen_max = ti.max(pen_max, pen)
            return force, power, pen_max

        self.passes = passes
        self.contact_force = contact_force
        self.table = table
        # the grid, for node-triangle contact (:mod:`.tricontact`): a node in cell c is listed at
        # start[bucket(c)]:start[bucket(c) + 1] (with other cells' nodes: compare sorted_cell)
        self.cell, self.inv_cell, self.bucket = cell, inv_cell, bucket
        self.start, self.sorted_nodes, self.sorted_cell = start, sorted_nodes, sorted_cell
        self.sorted_group, self.sorted_x, self.sorted_v = sorted_group, sorted_x, sorted_v
        self.node_group, self.body_self = node_group, body_self
