"""Node-node penalty contact between soft nodes, found with a uniform spatial hash grid and kept
in per-node candidate lists between rebuilds.

Two nodes i, j touch when closer than r_i + r_j; the force on i is n max(0, k d + c d'),
d = r_i + r_j - |x_i - x_j|, n = (x_i - x_j)/|x_i - x_j| (never pulling).  Nodes joined by a
spring never touch each other, and a pair touches only if both belong to a body with
``self_collision = true`` (same body) or ``[simulation] body_contact = true`` (different bodies).

**Candidate lists (a skin).**  Each node keeps the nodes that were within r_i + r_j + s of it when
the lists were last built (s, the skin, is SKIN times the largest contact distance), not joined to
it by a spring, in index order.  Every force evaluation first measures how far the nodes have moved
since: with e the largest |(x_i - x_i^0) - (x_ref - x_ref^0)| over the nodes (x^0: the positions at the
last build; ref: one fixed node, so that a body translating as a whole moves nothing), no pair
outside the lists can touch while 2 e < s, since |x_i - x_j| changed by at most 2 e.  Only when
2 e >= s are the grid and the lists built again.  The force sums run over the list in index order
and add only pairs that touch, so the result depends neither on when the lists were built nor on
s nor on the grid: rebuilding every evaluation gives the same bits, and so does a run resumed from
a checkpoint (which rebuilds at its first evaluation).  A node with more than LIST_LEN candidates
gathers from the grid instead, still in index order.  With node-triangle contact (:mod:`.tricontact`,
which searches the grid every evaluation) the grid is rebuilt every evaluation and s is 0.

The grid is built in Taichi, in passes that run in parallel:

1. ``clear``: zero the bucket counts (one pass over the table);
2. ``count``: each node finds its cell and bucket and takes a place in it (an integer atomic add:
   the order within a bucket is the order the threads came in);
3. ``block_sum``, ``block_scan``, ``bucket_start``: a prefix sum of the counts, in blocks of
   SCAN_BLOCK buckets (sum each block, add up the blocks' sums serially, then each block's starts);
4. ``place``: each node writes its index, cell, group, position and velocity at its place;
5. ``order`` (with node-triangle contact only): each bucket sorts its few nodes by index, so every
   bucket lists its nodes in index order whichever thread came first;
6. ``fill``: each node's candidate list, from the 2 x 2 x 2 cells nearest it (cells are twice the
   contact distance plus the skin).

The force on i is computed by i itself and the force on j by j, with exactly negated inputs, so
pair forces cancel to round-off and momentum is conserved; the bits are the same serial or
parallel.  Cost grows linearly with the node count.

The table's size, its blocks, the node count and the check's fixed node are read at run time
(``fields.counts``, slots "cells", "scan", "nodes", "checks", and ``ref_node``), and the fields hold
the node fields' bucket of rows N (the table 2 N, which holds any table of N nodes): so scenes in
one bucket share the compiled passes (kernels/fields.py, "Bucketed fields").
"""
import numpy as np
import taichi as ti

from ..runtime import bucket as rows_of, real
from .fields import COUNT
from .stencil import make_stencil
from .upload import fill_padded

CELLS, SCAN, CHECKS, NODES = COUNT["cells"], COUNT["scan"], COUNT["checks"], COUNT["nodes"]

PRIMES = (73856093, 19349663, 83492791)
#: buckets per block of the parallel prefix sum
SCAN_BLOCK = 256
#: the skin of the candidate lists, as a fraction of the largest contact distance (module docstring)
SKIN = 0.5
#: candidates a node's list holds; a node with more gathers from the grid
LIST_LEN = 16
#: nodes per block of the displacement check
CHECK_BLOCK = 256


class SelfContact:
    """Fields and passes of node-node contact.

    ``passes(xs, vs)`` checks how far the nodes in slot ``xs`` moved and, when needed, rebuilds the
    grid and the candidate lists from them (velocities in ``vs``); ``contact_force(i, x, v, sx, sv) ->
    (force, power, pen)`` then gathers node i's contacts (the others' positions and velocities from
    slots ``sx`` and ``sv``), and ``contact_energy(i, x, sx)`` node i's half of their penalty energy (for
    energy.csv).  ``lists=False`` (node-triangle contact searches the grid too) rebuilds both every time.
    """

    def __init__(self, fields, model, lists: bool = True):
        group, self_flags = model.contact_group, model.self_collision
        active = group >= 0
        self.enabled = bool(active.any())
        self.r_max = float(model.node_radius[active].max()) if self.enabled else 0.25
        self.reach_max = 2.0 * self.r_max
        self.skin = SKIN * self.reach_max if lists else 0.0
        self.ref = int(np.flatnonzero(active)[0]) if self.enabled else 0  # the displacement check's fixed node
        self.n, self.n_checks = model.n_nodes, max(1, -(-model.n_nodes // CHECK_BLOCK))
        # cells twice the largest list distance: a node's candidates lie in the 2 x 2 x 2 cells nearest it
        self.cell = 2.0 * (self.reach_max + self.skin)
        self.inv_cell = 1.0 / self.cell
        self.table = 1 << int(np.ceil(np.log2(max(2 * int(active.sum()), 16))))
        self.n_blocks = max(1, self.table // SCAN_BLOCK)
        self.block_len = self.table // self.n_blocks
        self.k_c, self.c_c, self.body_contact = model.node_contact_k, model.node_contact_c, model.body_contact
        self.damped = self.c_c > 0
        self.X, self.V, self.radius_of = fields.node_x, fields.node_v, fields.node_radius
        self.rows, self.counts = fields.rows, fields.counts  # N, and the true sizes (module docstring)
        self._allocate(fields.rows, group, self_flags)
        self.bucket = self._make_bucket()
        self.joined = make_joined(fields)
        gather_force = self._make_gather(self._make_force_term())
        gather_energy = self._make_gather(self._make_energy_term())
        self.contact_force, self.contact_energy = self._make_contact_funcs(gather_force, gather_energy)

    def _allocate(self, n, group, self_flags):
        """The grid's fields, ``n`` rows a node (the node fields' bucket, kernels/fields.py).  The grid, for
        node-triangle contact (:mod:`.tricontact`) too: a node in
        cell c is listed at start[bucket(c)]:start[bucket(c) + 1] (with other cells' nodes: compare sorted_cell)."""
        f = real()
        self.node_group = ti.field(ti.i32, shape=n)
        self.body_self = ti.field(ti.i32, shape=rows_of(len(self_flags)))  # a row a body (a batch's copies: many)
        self.ref_node = ti.field(ti.i32, shape=())  # the displacement check's fixed node
        fill_padded([(self.node_group, np.concatenate([group, np.full(n - len(group), -1)]).astype(np.int32)),
                     (self.body_self, self_flags.astype(np.int32)), (self.ref_node, np.array(self.ref, np.int32))])
        self.node_bucket = ti.field(ti.i32, shape=n)
        self.node_place = ti.field(ti.i32, shape=n)  # the node's place in its bucket
        self.node_cell = ti.Vector.field(3, ti.i32, shape=n)
        self.node_side = ti.Vector.field(3, ti.i32, shape=n)  # per axis, the nearer neighbouring cell: -1 or +1
        cap = max(2 * n, self.table)  # 2 N holds any table of N nodes when N is a bucket (runtime.bucket)
        self.count = ti.field(ti.i32, shape=cap)
        self.start = ti.field(ti.i32, shape=cap + 1)
        self.block_start = ti.field(ti.i32, shape=max(1, cap // SCAN_BLOCK))
        self.sorted_nodes = ti.field(ti.i32, shape=n)
        self.sorted_x, self.sorted_v = (ti.Vector.field(3, f, shape=n) for _ in range(2))  # bucket order: compact reads
        self.sorted_cell = ti.Vector.field(3, ti.i32, shape=n)
        self.sorted_group = ti.field(ti.i32, shape=n)
        # the candidate lists: n_cand[i] entries of cand[i, :] (-1: more than LIST_LEN, gather from the grid)
        self.cand = ti.field(ti.i32, shape=(n, LIST_LEN))
        self.n_cand = ti.field(ti.i32, shape=n)
        self.x_ref = ti.Vector.field(3, f, shape=n)  # positions at the last build
        self.moved = ti.field(f, shape=max(1, -(-n // CHECK_BLOCK)))  # per block of nodes, the largest squared move
        self.rebuild = ti.field(ti.i32, shape=())  # 1: this evaluation rebuilds the grid and the lists
        self.valid = ti.field(ti.i32, shape=())  # 0 until the lists are first built
        self.builds = ti.field(ti.i32, shape=2)  # evaluations that rebuilt, and all evaluations (stats)

    def _make_bucket(self):
        """ti.func ``bucket(c)``: the hash table bucket of grid cell c."""
        cnt = self.counts

        @ti.func
        def bucket(c):
            # x enters linearly: cells next to each other along x have consecutive buckets, so their
            # nodes lie next to each other in the sorted arrays and one loop visits both
            h = ((c[1] * PRIMES[1]) ^ (c[2] * PRIMES[2])) + c[0]
            return h & (cnt[CELLS] - 1)

        return bucket

    def passes(self, xs="src", vs="src"):
        """The grid passes (module docstring, 1 to 5) for positions in slot ``xs``, velocities in ``vs``."""
        check, decide = self._check_passes(xs)
        clear, count_nodes = self._count_passes(xs)
        block_sum, block_scan, bucket_start = self._scan_passes()
        place, order = self._sort_passes(xs, vs)
        fill = self._fill_pass(xs)
        build = [(clear, "cells"), (count_nodes, "nodes"), (block_sum, "scan"), (block_scan, "once"),
                 (bucket_start, "scan"), (place, "nodes")]
        if not self.skin:  # node-triangle contact walks the buckets in order; the lists are sorted anyway
            build.append((order, "cells"))
        build.append((fill, "nodes"))
        return [(check, "checks"), (decide, "once")] + [(self._guarded(p), kind) for p, kind in build]

    def _guarded(self, pass_):
        """``pass_`` run only when this evaluation rebuilds."""
        rebuild = self.rebuild

        @ti.func
        def run(i, src, dst, t, h):
            if rebuild[None] != 0:
                pass_(i, src, dst, t, h)

        run.guard = rebuild  # the team kernel skips the pass, its barrier too, when it is 0 (integrators.base)
        return run

    def _check_passes(self, xs):
        """``check`` (a block of nodes each) and ``decide``: whether the lists still hold every pair that can touch."""
        from .springs import slot

        f = real()
        X, x_ref, moved, node_group = self.X, self.x_ref, self.moved, self.node_group
        rebuild, valid, ref_node, cnt, builds = self.rebuild, self.valid, self.ref_node, self.counts, self.builds
        limit = 0.25 * self.skin * self.skin  # rebuild when (2 e)^2 >= s^2

        @ti.func
        def check(k, src, dst, t, h):
            r = slot(xs, src, dst)
            ref = ref_node[None]
            d_ref = X[r, ref] - x_ref[ref]
            worst = ti.cast(0.0, f)
            for i in range(k * CHECK_BLOCK, ti.min((k + 1) * CHECK_BLOCK, cnt[NODES])):
                if node_group[i] >= 0:
                    worst = ti.max(worst, (X[r, i] - x_ref[i] - d_ref).norm_sqr())
            moved[k] = worst

        @ti.func
        def decide(q, src, dst, t, h):
            worst = ti.cast(0.0, f)
            for k in range(cnt[CHECKS]):
                worst = ti.max(worst, moved[k])
            rebuild[None] = 1 if valid[None] == 0 or worst >= limit else 0
            valid[None] = 1
            builds[0] += rebuild[None]
            builds[1] += 1

        return check, decide

    def _count_passes(self, xs):
        """``clear`` and ``count_nodes``: every node's cell, bucket and place in it."""
        from .springs import slot

        X, inv_cell, bucket = self.X, self.inv_cell, self.bucket
        count, node_group, node_side = self.count, self.node_group, self.node_side
        node_cell, node_bucket, node_place = self.node_cell, self.node_bucket, self.node_place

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
                node_place[i] = ti.atomic_add(count[b], 1)

        return clear, count_nodes

    def _scan_passes(self):
        """``block_sum``, ``block_scan`` and ``bucket_start``: the prefix sum of the bucket counts."""
        count, start, block_start, cnt = self.count, self.start, self.block_start, self.counts

        @ti.func
        def block_sum(k, src, dst, t, h):
            acc = 0
            block_len = cnt[CELLS] // cnt[SCAN]
            for b in range(k * block_len, (k + 1) * block_len):
                acc += count[b]
            block_start[k] = acc

        @ti.func
        def block_scan(q, src, dst, t, h):
            acc = 0
            for k in range(cnt[SCAN]):
                here = block_start[k]
                block_start[k] = acc
                acc += here
            start[cnt[CELLS]] = acc

        @ti.func
        def bucket_start(k, src, dst, t, h):
            acc = block_start[k]
            block_len = cnt[CELLS] // cnt[SCAN]
            for b in range(k * block_len, (k + 1) * block_len):
                start[b] = acc
                acc += count[b]

        return block_sum, block_scan, bucket_start

    def _sort_passes(self, xs, vs):
        """``place`` and ``order``: the nodes' entries in bucket order, each bucket sorted by node index."""
        from .springs import slot

        X, V, damped, start = self.X, self.V, self.damped, self.start
        node_bucket, node_place, node_cell = self.node_bucket, self.node_place, self.node_cell
        node_group = self.node_group
        sorted_nodes, sorted_cell, sorted_group = self.sorted_nodes, self.sorted_cell, self.sorted_group
        sorted_x, sorted_v = self.sorted_x, self.sorted_v

        @ti.func
        def place(i, src, dst, t, h):
            b = node_bucket[i]
            if b >= 0:
                q = start[b] + node_place[i]
                sorted_nodes[q] = i
                sorted_cell[q] = node_cell[i]
                sorted_group[q] = node_group[i]
                sorted_x[q] = X[slot(xs, src, dst), i]
                if ti.static(damped):
                    sorted_v[q] = V[slot(vs, src, dst), i]

        @ti.func
        def order(b, src, dst, t, h):
            # insertion sort by node index; a bucket's nodes are close in index, so one thread
            # usually placed them all, in order, and nothing moves
            lo, hi = start[b], start[b + 1]
            for q in range(lo + 1, hi):
                j = sorted_nodes[q]
                if j < sorted_nodes[q - 1]:
                    cell_j, group_j, x_j, v_j = sorted_cell[q], sorted_group[q], sorted_x[q], sorted_v[q]
                    r = q
                    while r > lo:
                        if sorted_nodes[r - 1] < j:
                            break
                        sorted_nodes[r] = sorted_nodes[r - 1]
                        sorted_cell[r] = sorted_cell[r - 1]
                        sorted_group[r] = sorted_group[r - 1]
                        sorted_x[r] = sorted_x[r - 1]
                        sorted_v[r] = sorted_v[r - 1]
                        r -= 1
                    sorted_nodes[r] = j
                    sorted_cell[r], sorted_group[r], sorted_x[r], sorted_v[r] = cell_j, group_j, x_j, v_j

        return place, order

    def _make_block_loop(self, visit):
        """ti.func ``loop(i, x, state) -> state``: ``state = visit(i, j, q, x, state)`` for every node j at
        grid entry q, in the 2 x 2 x 2 cells nearest node i's cell at the last build, that i may touch."""
        cnt, body_contact, bucket = self.counts, self.body_contact, self.bucket
        node_group, node_cell, node_side, body_self = self.node_group, self.node_cell, self.node_side, self.body_self
        start, sorted_nodes, sorted_group, sorted_cell = self.start, self.sorted_nodes, self.sorted_group, self.sorted_cell

        @ti.func
        def loop(i, x, state):
            gi = node_group[i]
            # the 2 x 2 x 2 block of cells around i: its own cell and, per axis, the nearer neighbour,
            # visited as 4 pairs of cells side by side along x (buckets b and b + 1: sorted entries
            # start[b] to start[b + 2], wrapping round from the last bucket to the first)
            ci, side = node_cell[i], node_side[i]
            table = cnt[CELLS]
            total = start[table]
            for dz, dy in ti.static(ti.ndrange(2, 2)):
                c = ci + ti.Vector([ti.min(0, side[0]), dy * side[1], dz * side[2]])  # the pair's lower x
                b = bucket(c)
                lo = start[b]
                b1 = (b + 1) & (table - 1)
                hi = start[b + 1] + start[b1 + 1] - start[b1]
                for q_ in range(lo, hi):
                    q = q_ - total if q_ >= total else q_
                    cq = sorted_cell[q]
                    if cq[1] == c[1] and cq[2] == c[2] and (cq[0] == c[0] or cq[0] == c[0] + 1):
                        j, gj = sorted_nodes[q], sorted_group[q]
                        if j != i and ((gi == gj and body_self[gi] == 1) or (gi != gj and ti.static(body_contact))):
                            state = visit(i, j, q, x, state)
            return state

        return loop

    def _fill_pass(self, xs):
        """``fill``: node i's candidate list, in index order, and its position at this build."""
        from .springs import slot

        X, x_ref, cand, n_cand, node_group = self.X, self.x_ref, self.cand, self.n_cand, self.node_group
        sorted_x, radius_of, joined, skin = self.sorted_x, self.radius_of, self.joined, self.skin

        @ti.func
        def add(i, j, q, x, count):
            reach = radius_of[i] + radius_of[j] + skin
            if (x - sorted_x[q]).norm_sqr() < reach * reach:
                if not joined(i, j):
                    if count < LIST_LEN:  # insertion by index
                        r = count
                        while r > 0:
                            if cand[i, r - 1] < j:
                                break
                            cand[i, r] = cand[i, r - 1]
                            r -= 1
                        cand[i, r] = j
                    count += 1
            return count

        loop = self._make_block_loop(add)

        @ti.func
        def fill(i, src, dst, t, h):
            x = X[slot(xs, src, dst), i]
            x_ref[i] = x
            if node_group[i] >= 0:
                count = loop(i, x, 0)
                n_cand[i] = count if count <= LIST_LEN else -1

        return fill

    def _make_gather(self, term):
        """ti.func ``(i, x, v, sx, sv) -> Vector(5)``: over every node j touching node i (j's position and
        velocity from slots sx and sv), in index order, the sums of ``term(d, dist, pen, v, v_j) -> Vector(4)``
        (d = x - x_j) and the deepest pen."""
        f = real()
        X, V, radius_of, joined, n = self.X, self.V, self.radius_of, self.joined, self.rows  # n: no node
        node_group, cand, n_cand = self.node_group, self.cand, self.n_cand

        @ti.func
        def pair(acc, i, j, x, v, sx, sv):
            d = x - X[sx, j]
            reach = radius_of[i] + radius_of[j]
            if d.norm_sqr() < reach * reach:
                dist = d.norm()
                if dist > 1e-12:
                    pen = reach - dist
                    r = term(d, dist, pen, v, V[sv, j])
                    acc += ti.Vector([r[0], r[1], r[2], r[3], 0.0])
                    acc[4] = ti.max(acc[4], pen)
            return acc

        @ti.func
        def next_touching(i, j, q, x, state):
            """state = (the least touching j above state[1] found so far, state[1], sx)."""
            if j > state[1] and j < state[0]:
                d = x - X[state[2], j]
                reach = radius_of[i] + radius_of[j]
                if d.norm_sqr() < reach * reach:
                    if not joined(i, j):
                        state[0] = j
            return state

        loop = self._make_block_loop(next_touching)

        @ti.func
        def gather(i, x, v, sx, sv):
            acc = ti.Vector.zero(f, 5)
            if node_group[i] >= 0:
                m = n_cand[i]
                if m >= 0:
                    for c in range(m):
                        acc = pair(acc, i, cand[i, c], x, v, sx, sv)
                else:  # more candidates than a list holds: the touching ones from the grid, in index order
                    last = -1
                    while True:
                        j = loop(i, x, ti.Vector([n, last, sx]))[0]
                        if j == n:
                            break
                        acc = pair(acc, i, j, x, v, sx, sv)
                        last = j
            return acc

        return gather

    def _make_force_term(self):
        """The ``term`` of the contact force (see _make_gather)."""
        f = real()
        k_c, c_c, damped = self.k_c, self.c_c, self.damped

        @ti.func
        def force_term(d, dist, pen, v, v_j):
            """The force on the node (xyz) and its half of the damper power (w)."""
            u = d / dist
            fn = k_c * pen
            power = ti.cast(0.0, f)
            if ti.static(damped):
                rate = u.dot(v - v_j)
                fn -= c_c * rate
                if fn > 0:
                    power = 0.5 * c_c * rate * rate
            F = ti.max(fn, 0.0) * u
            return ti.Vector([F[0], F[1], F[2], power])

        return force_term

    def _make_energy_term(self):
        """The ``term`` of the penalty energy (see _make_gather)."""
        k_c = self.k_c

        @ti.func
        def energy_term(d, dist, pen, v, v_j):
            """The node's half of the pair's penalty energy 1/2 k pen^2."""
            return ti.Vector([0.25 * k_c * pen * pen, 0.0, 0.0, 0.0])

        return energy_term

    @staticmethod
    def _make_contact_funcs(gather_force, gather_energy):
        """The ti.funcs ``contact_force`` and ``contact_energy`` (class docstring)."""
        f = real()

        @ti.func
        def contact_force(i, x, v, sx, sv):
            """(force, power, pen) on node i from every node it touches."""
            acc = gather_force(i, x, v, sx, sv)
            return ti.Vector([acc[0], acc[1], acc[2]]), acc[3], acc[4]

        @ti.func
        def contact_energy(i, x, sx):
            """Node i's half of the penalty energy of its contacts with other nodes (J)."""
            return gather_energy(i, x, ti.Vector.zero(f, 3), sx, sx)[0]

        return contact_force, contact_energy


def make_joined(fields):
    """ti.func ``joined(i, j)``: True when a spring joins nodes i and j (on a stencil or the CSR path)."""
    off, nb = fields.adj_offset, fields.adj_node
    has_csr, has_stencil = fields.n_csr > 0, bool(fields.stencil_groups)
    _, _, stencil_joined = make_stencil(fields, False)

    @ti.func
    def joined(i, j):
        found = False
        if ti.static(has_stencil):
            found = stencil_joined(i, j)
        if ti.static(has_csr):
            for q in range(off[i], off[i + 1]):
                if nb[q] == j:
                    found = True
        return found

    return joined
