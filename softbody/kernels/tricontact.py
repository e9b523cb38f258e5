"""Node-triangle penalty contact, so cloth layers cannot pass through each other.

Node contact alone lets a node slip between the nodes of a coarse sheet; this adds the sheet's
triangles.  A node p touches a surface triangle T = (a, b, c) (a cloth triangle or shell face,
:attr:`~softbody.model.Model.tri_nodes`) when the rules of node-node contact let p and T's body
touch (``self_collision`` for its own body, ``body_contact`` for another), p is not a corner of
T, its projection on T's plane falls inside T (barycentric weights w_a, w_b, w_c >= 0) and its
distance |s| to that plane is below r_p + r_T (the two contact thicknesses, as for two nodes).
p is pushed out on the side it is on, n = sign(s) n_T, by

    F = n max(0, k (r_p + r_T - |s|) - c n . (v_p - w_a v_a - w_b v_b - w_c v_c))

(never pulling; k, c = ``node_contact_stiffness``, ``node_contact_damping``), and corner q of T
gets -w_q F, so the pair exerts no net force, nor torque about the contact point.

Pairs are found from the triangle side in the node grid of :mod:`.selfcontact` (rebuilt for the
same state just before): consecutive triangles that share a corner go in twos (a cloth quad, a
split shell quad; :func:`tri_groups`), and each group scans the grid cells that its bounding box,
grown by r_T plus the largest radius, overlaps (half the cell visits of one triangle at a time on
the benchmark cloth); only the nodes inside that box are tested against its triangles.

Forces reach the nodes through a fixed-point accumulator: the three corner reactions of a pair are
rounded to whole multiples of a quantum (a power of two, 2^-40 of the penalty force at full depth),
p's force is minus their sum, and all four are added with integer atomics.  Integer sums are exact
in any order, so the result is the same bit for bit serial or parallel, and each pair's forces
cancel exactly: momentum changes only by the rounding of one integer-to-float conversion per node.
(A float gather would have to find every pair twice, from the node through a second grid of
triangles and from the triangle for its corners.)  The cost grows linearly with the number of
triangles; nothing is compiled unless a colliding body has triangles that node-node contact does
not already cover (:func:`cover_radius`: a fine cloth whose contact thickness is half its spacing,
like the benchmark cloth's, needs none).
"""
import numpy as np
import taichi as ti

from ..runtime import bucket, real
from .upload import fill_padded

#: the fixed-point quantum is 2^-QUANTUM_BITS of the penalty force at full depth (k 2 r_max)
QUANTUM_BITS = 40
#: per-pair contributions are clamped to this many quanta (2^20 times the penalty force at full
#: depth), so that sums stay inside int64 short of a blow-up
CLAMP = 2.0 ** 60


#: a triangle is left to node-node contact when every point of it lies within this fraction of the
#: contact distance of one of its corners (at rest; the margin is for stretch)
COVERED = 0.8


def contact_triangles(model) -> np.ndarray:
    """(t, 3) the triangles of colliding bodies that node-triangle contact must handle: all but those
    whose corners' contact balls (reach: r_T + the smallest colliding radius) cover them at rest."""
    group, tris = model.contact_group, model.tri_nodes
    if not len(tris):
        return tris
    tris = tris[(group[tris] >= 0).all(1)]
    if not len(tris):
        return tris
    reach = model.node_radius[tris[:, 0]] + model.node_radius[group >= 0].min()
    return tris[cover_radius(model.node_x[tris]) > COVERED * reach]


def cover_radius(corners: np.ndarray) -> np.ndarray:
    """Per triangle (corners (t, 3, 3)), the largest distance from a point of it to its nearest corner.

    That is the circumradius of an acute triangle, half the longest edge of any other.  When it is
    below the contact distance the corners' contact balls cover the triangle, so no node can cross
    it without touching a corner.
    """
    a, b, c = (np.linalg.norm(corners[:, (k + 1) % 3] - corners[:, (k + 2) % 3], axis=1) for k in range(3))
    edges = np.sort(np.stack([a, b, c], axis=1), axis=1)
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    acute = edges[:, 2] ** 2 < edges[:, 0] ** 2 + edges[:, 1] ** 2
    circum = np.divide(a * b * c, 4 * area, out=np.full(len(area), np.inf), where=area > 0)
    return np.where(acute, circum, 0.5 * edges[:, 2])


class TriangleContact:
    """Fields and passes of node-triangle contact over the node grid ``grid`` (a SelfContact).

    ``passes(xs, vs)`` clears the accumulators and adds every pair's forces at the positions of
    slot ``xs`` and velocities of slot ``vs``; ``node_force(i) -> (force, power, pen)`` then reads
    node i's share.  ``n_groups`` is the size of the "triangles" pass kind: one per group of two
    triangles that share a corner, or of one (0: nothing compiled).
    """

    def __init__(self, fields, model, grid):
        tris = contact_triangles(model)
        self.enabled = bool(grid.enabled and len(tris))
        groups = tri_groups(tris)
        self.n_groups = len(groups) if self.enabled else 0
        if not self.enabled:
            return
        self.grid = grid
        self.k_c, self.c_c, self.body_contact = model.node_contact_k, model.node_contact_c, model.body_contact
        self.damped = self.c_c > 0
        self.r_max = grid.r_max
        self.quantum = 2.0 ** (np.floor(np.log2(self.k_c * 2 * self.r_max)) - QUANTUM_BITS)  # N (and W for the power)
        self.pen_quantum = 2.0 ** (np.floor(np.log2(2 * self.r_max)) - QUANTUM_BITS)  # m
        self.inv_q, self.inv_pen_q = 1.0 / self.quantum, 1.0 / self.pen_quantum
        # a bucket's rows (kernels/fields.py, "Bucketed fields"): the pair pass runs to the true group count
        self.tri = ti.Vector.field(3, ti.i32, shape=bucket(len(tris)))
        self.group_tris = ti.Vector.field(2, ti.i32, shape=bucket(len(groups)))  # triangle indices; -1: no second
        fill_padded([(self.tri, tris.astype(np.int32)), (self.group_tris, groups.astype(np.int32))])
        self.acc = ti.Vector.field(4, ti.i64, shape=fields.rows)  # force (xyz) and damper power (w), in quanta
        self.pen_acc = ti.field(ti.i64, shape=fields.rows)  # deepest penetration into a triangle, in pen quanta
        self.X, self.V, self.radius_of = fields.node_x, fields.node_v, fields.node_radius
        self.node_force = self._make_node_force()

    def passes(self, xs="src", vs="src", energy=None):
        """The passes (none when disabled); with ``energy`` (a 0-d f64 field) the pair pass adds each
        pair's penalty energy 1/2 k pen^2 to it (for energy.csv: run them serially, the sum keeps one order)."""
        if not self.enabled:
            return []
        touch = self._make_touch(self._make_contact(energy))
        return [(self._make_clear(), "nodes"), (self._make_pair(xs, vs, self._make_frame(), touch), "triangles")]

    def _make_clear(self):
        acc, pen_acc = self.acc, self.pen_acc

        @ti.func
        def clear(i, src, dst, t, h):
            acc[i] = ti.Vector.zero(ti.i64, 4)
            pen_acc[i] = 0

        return clear

    def _make_frame(self):
        tri, X, radius_of, r_max = self.tri, self.X, self.radius_of, self.r_max

        @ti.func
        def frame(e, sx):
            """Triangle e at slot sx: (corners, corner a, edges b - a and c - a, unit normal,
            (d00, d01, d11, det) of the barycentric solve, grown box lo and hi, not collapsed)."""
            abc = tri[e]
            xa = X[sx, abc[0]]
            e1, e2 = X[sx, abc[1]] - xa, X[sx, abc[2]] - xa
            d00, d01, d11 = e1.dot(e1), e1.dot(e2), e2.dot(e2)
            nrm = e1.cross(e2)
            area2 = nrm.norm()
            grow = radius_of[abc[0]] + r_max
            lo = ti.min(xa, xa + e1, xa + e2) - grow
            hi = ti.max(xa, xa + e1, xa + e2) + grow
            ok = area2 > 1e-6 * (d00 + d11)  # a collapsed triangle touches nothing
            return (abc, xa, e1, e2, nrm / ti.max(area2, 1e-30), ti.Vector([d00, d01, d11, d00 * d11 - d01 * d01]),
                    lo, hi, ok)

        return frame

    def _make_touch(self, contact):
        node_group, body_self, radius_of = self.grid.node_group, self.grid.body_self, self.radius_of
        body_contact = self.body_contact

        @ti.func
        def touch(q, j, xp, g_p, sv, abc, xa, e1, e2, n_t, dd):
            """Node j (grid entry q, at xp, of group g_p) against triangle abc: add the pair's forces if
            they touch.  Every test is evaluated and combined before one (rarely taken) branch: cheaper
            here than a chain of unpredictable ones."""
            g_t = node_group[abc[0]]
            allowed = (body_self[g_t] == 1) if g_p == g_t else ti.static(body_contact)
            dp = xp - xa
            s = dp.dot(n_t)
            pen = radius_of[j] + radius_of[abc[0]] - ti.abs(s)
            d20, d21 = dp.dot(e1), dp.dot(e2)
            nb = dd[2] * d20 - dd[1] * d21
            nc = dd[0] * d21 - dd[1] * d20
            if allowed and (abc != j).all() and pen > 0 and nb >= 0 and nc >= 0 and nb + nc <= dd[3]:
                wb, wc = nb / dd[3], nc / dd[3]
                contact(q, j, sv, abc, n_t if s >= 0 else -n_t, pen, 1.0 - wb - wc, wb, wc)

        return touch

    def _make_contact(self, energy):
        f = real()
        energy_on = energy is not None
        k_c, c_c, damped, inv_pen_q = self.k_c, self.c_c, self.damped, self.inv_pen_q
        acc, pen_acc, V, sorted_v = self.acc, self.pen_acc, self.V, self.grid.sorted_v
        quanta = self._make_quanta()

        @ti.func
        def contact(q, j, sv, abc, u, pen, wa, wb, wc):
            """Node j (grid entry q) in triangle abc at depth pen, pushed along u."""
            if ti.static(energy_on):
                energy[None] += 0.5 * k_c * ti.cast(pen, ti.f64) ** 2
            fn = k_c * pen
            power = ti.cast(0.0, f)
            if ti.static(damped):
                rate = u.dot(sorted_v[q] - wa * V[sv, abc[0]] - wb * V[sv, abc[1]] - wc * V[sv, abc[2]])
                fn -= c_c * rate
                if fn > 0:
                    power = c_c * rate * rate
            if fn > 0:
                F = fn * u
                qa, qb, qc = quanta(-wa * F), quanta(-wb * F), quanta(-wc * F)
                qp = -(qa + qb + qc)
                acc[abc[0]] += ti.Vector([qa[0], qa[1], qa[2], 0], ti.i64)
                acc[abc[1]] += ti.Vector([qb[0], qb[1], qb[2], 0], ti.i64)
                acc[abc[2]] += ti.Vector([qc[0], qc[1], qc[2], 0], ti.i64)
                acc[j] += ti.Vector([qp[0], qp[1], qp[2], quanta(power)], ti.i64)
            ti.atomic_max(pen_acc[j], ti.cast(ti.round(pen * inv_pen_q), ti.i64))

        return contact

    def _make_quanta(self):
        inv_q = self.inv_q

        @ti.func
        def quanta(u):
            return ti.cast(ti.round(ti.math.clamp(u * inv_q, -CLAMP, CLAMP)), ti.i64)

        return quanta

    def _make_pair(self, xs, vs, frame, touch):
        from .springs import slot

        grid, group_tris = self.grid, self.group_tris
        bucket, start, inv_cell = grid.bucket, grid.start, grid.inv_cell
        sorted_nodes, sorted_cell, sorted_group = grid.sorted_nodes, grid.sorted_cell, grid.sorted_group
        sorted_x = grid.sorted_x

        @ti.func
        def pair(g, src, dst, t, h):
            """The one or two triangles of group g against the nodes in the cells around them."""
            sx, sv = slot(xs, src, dst), slot(vs, src, dst)
            t0, t1 = group_tris[g][0], group_tris[g][1]
            abc0, xa0, e10, e20, n0, dd0, lo0, hi0, ok0 = frame(t0, sx)
            abc1, xa1, e11, e21, n1, dd1, lo1, hi1, ok1 = frame(ti.max(t1, t0), sx)
            ok1 = ok1 and t1 >= 0
            lo = ti.min(lo0, lo1) if ok1 else lo0
            hi = ti.max(hi0, hi1) if ok1 else hi0
            if not ok0:
                lo, hi = lo1, hi1
            if ok0 or ok1:
                c_lo = ti.cast(ti.floor(lo * inv_cell), ti.i32)
                c_hi = ti.cast(ti.floor(hi * inv_cell), ti.i32)
                for cz in range(c_lo[2], c_hi[2] + 1):
                    for cy in range(c_lo[1], c_hi[1] + 1):
                        for cx in range(c_lo[0], c_hi[0] + 1):
                            cell = ti.Vector([cx, cy, cz])
                            bk = bucket(cell)
                            for q in range(start[bk], start[bk + 1]):
                                if (sorted_cell[q] == cell).all():
                                    xp = sorted_x[q]
                                    if (xp >= lo).all() and (xp <= hi).all():
                                        j, g_p = sorted_nodes[q], sorted_group[q]
                                        if ok0:
                                            touch(q, j, xp, g_p, sv, abc0, xa0, e10, e20, n0, dd0)
                                        if ok1:
                                            touch(q, j, xp, g_p, sv, abc1, xa1, e11, e21, n1, dd1)

        return pair

    def _make_node_force(self):
        f = real()
        acc, pen_acc, quantum, pen_quantum = self.acc, self.pen_acc, self.quantum, self.pen_quantum

        @ti.func
        def node_force(i):
            """(force, power, pen) on node i from every node-triangle pair it is part of."""
            a = ti.cast(acc[i], f)
            return (ti.Vector([a[0], a[1], a[2]]) * quantum, a[3] * quantum,
                    ti.cast(pen_acc[i], f) * pen_quantum)

        return node_force


def tri_groups(tris: np.ndarray) -> np.ndarray:
    """(g, 2) int64 groups of triangle indices, in index order: along each run of consecutive
    triangles that share a corner with the next (a cloth's or a split quad's halves), the 1st and
    2nd go together, the 3rd and 4th, and so on; every other triangle alone (second entry -1)."""
    share = (tris[:-1, :, None] == tris[1:, None, :]).any(axis=(1, 2))  # triangle i shares a corner with i + 1
    i = np.arange(len(share))
    run_start = np.maximum.accumulate(np.where(share & np.r_[True, ~share[:-1]], i, 0))
    mates = i[share & ((i - run_start) % 2 == 0)]
    alone = np.ones(len(tris), dtype=bool)
    alone[mates] = alone[mates + 1] = False
    single = np.flatnonzero(alone)
    groups = np.concatenate([np.stack([mates, mates + 1], 1), np.stack([single, np.full(len(single), -1)], 1)])
    return groups[np.argsort(groups[:, 0], kind="stable")]
