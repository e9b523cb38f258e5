"""Taichi fields for a model: static data (``Fields``) and the double-buffered state.

Arrays follow the naming ``<element>_<quantity>``.  State ``node_x`` and ``node_v`` have shape
(slots, N): a substep reads slot ``src`` and writes slot ``1 - src``; multi-stage integrators
keep their stage states in slots 2 and up.

**Bucketed fields.**  Taichi's offline cache keys a kernel on its code, every Python int baked into it
and the shape of every field it reads, so, as in the rigid world (``softbody/rigid/world.py``), the fields
that grow with the scene hold a bucket's rows (:func:`softbody.runtime.bucket`: the least power of two, at
least 16, that holds 1.5 times the count; above 65536 rows the exact count): N = bucket(n) node rows, bucket(s) CSR spring rows, bucket(e)
adjacency entries, bucket(steps a launch) and bucket(probed nodes) probe rows and columns, and in a batch
the copies' collider and gravity rows (softbody.batch); the contact grid, the triangles of node-triangle
contact and the loaded faces theirs (:mod:`.selfcontact`, :mod:`.tricontact`, :mod:`.faces`).  Every
loop over the items of a pass kind runs to its true count, read at run time from the i32 field
``counts`` (slot ``COUNT[kind]``, filled once from ``Forces.sizes`` by
:class:`~softbody.kernels.forces.Forces`).  So a scene that differs from another only in its sizes,
within the same buckets (a 40 x 40 and a 41 x 41 cloth: 1600 and 1681 nodes, 4096 rows), loads every
kernel from the cache.  The padding rows are never read or written by a step; uploads are padded
(``fill_padded``), and what reads the fields back returns the true rows (:meth:`Fields.state`,
:meth:`Fields.pen_max`, the solver's checkpoint arrays).  The cost is memory: the node and spring
fields hold 1.5 to 3 times the rows a scene needs (4096 for 1366 to 2730 nodes).
"""
import numpy as np
import taichi as ti

from ..model import Model
from ..runtime import bucket, np_real, real
from .damage import Damage
from .upload import fill_padded

#: the pass kinds (:mod:`softbody.integrators.base`), in the order of their slots in ``Fields.counts``
KINDS = ("nodes", "springs", "cells", "scan", "checks", "triangles", "faces", "once")
#: a kind's slot in ``Fields.counts``
COUNT = {kind: slot for slot, kind in enumerate(KINDS)}


class Fields:
    """Device copy of a :class:`Model` plus the simulation state.

    Springs run on two paths: the stencils of grid bodies (:mod:`softbody.builders.stencil`; with
    ``stencils``, for integrators that evaluate forces through ``Forces.node_force``) and the
    general CSR path for the others (all of them without ``stencils``).  The ``spring_*`` and
    ``adj_*`` fields hold the CSR path's springs only (:meth:`Model.csr`); with none, they and the
    code that reads them shrink to nothing.

    Attributes (n nodes, s CSR springs, e = 2 s adjacency entries, c colliders, p probes; the shapes given as
    n, s, e, copies, steps and slots are those counts' buckets, the module docstring's "Bucketed fields")
    ----------
    node_x, node_v : Vector(3) (slots, n)  state, double buffered in slots 0 and 1 (m, m/s);
        further slots hold an integrator's stage states
    node_inv_m : (n,) inverse mass (0 for pinned nodes); node_m : (n,) mass (kg), for the weight;
        node_radius : (n,) (m)
    adj_offset : (n + 1,) i32; adj_node, adj_spring : (e,) i32 CSR adjacency (neighbour, spring),
        rows sorted by neighbour; adj_split : (n,) i32 the first entry of row i whose neighbour is
        above i, i.e. where node i is the spring's first end (springs run from lower to higher index)
    spring_ij : Vector(2, i32) (s,); spring_k, spring_c, spring_rest : (s,)
    spring_f : Vector(4) (s,)  force on each spring's first end (xyz) and damper power (w), from
        the latest spring pass
    n_csr : int, s; csr : the :class:`~softbody.model.Csr` they came from
    node_stencil : (n,) i32 each node's stencil directions and group (``Stencils.node_mask``);
        stencil_groups : the groups' directions (empty without stencils)
    col_* : (c,) collider centre, rotation, parameters, velocities, k, c, mu; in a batch whose copies
        have colliders of their own (``model.per_copy``, :class:`softbody.copies.PerCopy`), (c * copies,) bucketed
        with copy j's collider ci in row ci + c j, and col_ebs Vector(3) its restitution, Baumgarte
        rate and slop
    node_copy : (n,) i32 each node's copy, and copy_g Vector(3) (copies,) each copy's gravity (m/s^2): only
        in a batch whose copies differ in gravity or colliders (copy_g when they differ in gravity)
    col_sdf : list (c,) of a mesh collider's distance grid, a (nx, ny, nz) field, or None
    node_pen_max : (n,) largest penetration seen by each node (m)
    node_dissipated : (n,) energy dissipated by each node's dampers and friction (J)
    probe_slot : (n,) i32, recording slot of a probed node or -1; probe_buf : Vector(6) (steps, slots)
    counts : (len(KINDS),) i32, the true number of items of each pass kind (slot ``COUNT[kind]``)
    rows : int, N, the node fields' rows
    """

    def __init__(self, model: Model, probe_steps: int, slots: int = 2, scratch=(), stencils: bool = True):
        f = real()
        csr = self.csr = model.csr(stencils)
        n, s, e, c = model.n_nodes, len(csr.ij), len(csr.adj_node), len(model.colliders)
        self.n_nodes, self.n_csr = n, s
        self.stencil_groups = list(model.stencils.groups) if stencils else []
        N = self.rows = bucket(n)
        S, E = (bucket(s), bucket(e)) if s else (1, 1)
        self.counts = ti.field(ti.i32, shape=len(KINDS))
        vec = lambda shape: ti.Vector.field(3, dtype=f, shape=shape)  # noqa: E731
        self.node_x, self.node_v = vec((slots, N)), vec((slots, N))
        #: per-node vector fields an integrator asked for (e.g. Verlet's acceleration)
        self.scratch = {name: vec(N) for name in scratch}
        self.node_inv_m = ti.field(f, shape=N)
        self.node_m = ti.field(f, shape=N)
        self.node_radius = ti.field(f, shape=N)
        self.node_pen_max = ti.field(f, shape=N)
        self.node_dissipated = ti.field(f, shape=N)
        rows = N if s else 0  # no CSR springs: no rows
        self.adj_offset = ti.field(ti.i32, shape=rows + 1)
        self.adj_node = ti.field(ti.i32, shape=E)
        self.adj_spring = ti.field(ti.i32, shape=E)
        self.adj_split = ti.field(ti.i32, shape=max(rows, 1))
        self.node_stencil = ti.field(ti.i32, shape=N if self.stencil_groups else 1)
        self.spring_ij = ti.Vector.field(2, dtype=ti.i32, shape=S)
        self.spring_k, self.spring_c, self.spring_rest = (ti.field(f, shape=S) for _ in range(3))
        self.spring_f = ti.Vector.field(4, dtype=f, shape=S)
        per_copy = model.per_copy
        copy_cols = per_copy is not None and per_copy.colliders is not None
        col_rows = per_copy.colliders if copy_cols else model.colliders
        # a row a collider (each compiled in); a batch's copies' rows, as many as copies: a bucket of them
        cs = bucket(len(col_rows)) if copy_cols else max(len(col_rows), 1)
        self.col_c0, self.col_v, self.col_w = vec(cs), vec(cs), vec(cs)
        self.col_R0 = ti.Matrix.field(3, 3, dtype=f, shape=cs)
        self.col_p = ti.Vector.field(4, dtype=f, shape=cs)
        self.col_k, self.col_c, self.col_mu = (ti.field(f, shape=cs) for _ in range(3))
        self.col_sdf = [None if col.sdf is None else ti.field(f, shape=col.sdf.values.shape) for col in model.colliders]
        # one recording slot per distinct probed node; probe p reads slot probe_slot_of[p]
        probed, self.probe_slot_of = np.unique(model.probe_node, return_inverse=True)
        self.n_probes = len(model.probe_node)
        self.probe_slot = ti.field(ti.i32, shape=N)
        self._probe_columns = bucket(len(probed))
        self.make_probe_buf(probe_steps)

        # one kernel fills them all (kernels/upload.py); from_numpy would compile one per field
        up = []
        put = lambda fld, arr: up.append((fld, arr))  # noqa: E731
        fr = np_real()
        inv_m = np.where(model.node_pinned, 0.0, 1.0 / model.node_m)
        put(self.node_inv_m, inv_m.astype(fr))
        put(self.node_m, model.node_m.astype(fr))
        put(self.node_radius, model.node_radius.astype(fr))
        if e:
            put(self.adj_offset, csr.adj_offset.astype(np.int32))
            put(self.adj_split, csr.adj_split.astype(np.int32))
            put(self.adj_node, csr.adj_node.astype(np.int32))
            put(self.adj_spring, csr.adj_spring.astype(np.int32))
            put(self.spring_ij, csr.ij.astype(np.int32))
            for fld, arr in ((self.spring_k, csr.k), (self.spring_c, csr.c), (self.spring_rest, csr.rest)):
                put(fld, arr.astype(fr))
        self._stencil_tables(model, put)
        if per_copy is not None:
            self._per_copy(per_copy, put)
        if c:
            for fld, attr in ((self.col_c0, "c0"), (self.col_v, "v"), (self.col_w, "w"), (self.col_R0, "R0"),
                              (self.col_p, "p"), (self.col_k, "k"), (self.col_c, "c"), (self.col_mu, "mu")):
                put(fld, np.array([getattr(col, attr) for col in col_rows], dtype=fr))
            for fld, col in zip(self.col_sdf, model.colliders):
                if fld is not None:
                    put(fld, col.sdf.values.astype(fr))
        slot = np.full(n, -1, dtype=np.int32)
        slot[probed] = np.arange(len(probed))
        put(self.probe_slot, slot)
        for fld, state in ((self.node_x, model.node_x), (self.node_v, model.node_v)):
            full = np.zeros(fld.shape + (3,), dtype=fr)  # set_state(x, v, 0): slot 0, the others 0
            full[0, :n] = state
            put(fld, full)
        fill_padded(up)
        #: tearing and plasticity of the CSR springs (:mod:`.damage`), None when no spring tears or yields
        self.damage = Damage(self, model) if s and (model.tears or model.yields) else None

    def make_probe_buf(self, steps: int) -> None:
        """A new ``probe_buf`` for launches of up to ``steps`` steps (before the kernels that record into it are
        made).  The solver makes one for a step a launch when soft and rigid bodies hand over every step: it is
        downloaded after every launch, and a frame's bucket of rows made tear_sheet's run 1.6 times as slow."""
        self.probe_buf = ti.Vector.field(6, dtype=real(), shape=(bucket(steps), self._probe_columns))

    def _per_copy(self, per_copy, put) -> None:
        """The node -> copy map, and each copy's gravity and impulse constants where they differ (``model.per_copy``)."""
        self.node_copy = ti.field(ti.i32, shape=self.rows)
        put(self.node_copy, per_copy.node_copy.astype(np.int32))
        if per_copy.gravity is not None:
            self.copy_g = ti.Vector.field(3, dtype=real(), shape=bucket(len(per_copy.gravity)))
            put(self.copy_g, per_copy.gravity.astype(np_real()))
        if per_copy.colliders is not None:
            self.col_ebs = ti.Vector.field(3, dtype=real(), shape=bucket(len(per_copy.colliders)))
            put(self.col_ebs, np.array([(c.e, c.beta, c.slop) for c in per_copy.colliders], dtype=np_real()))

    def _stencil_tables(self, model: Model, put) -> None:
        """Each stencil group's directions, read by the stencil loops (kernels/stencil.py): the code
        is the same for every group and parameter, so one compiled kernel serves every grid body."""
        groups, f = self.stencil_groups, real()
        n_groups, n_dirs = max(len(groups), 1), max([len(g) for g in groups] + [1])
        self.stencil_off = ti.field(ti.i32, shape=(n_groups, n_dirs))
        self.stencil_par = ti.Vector.field(3, dtype=f, shape=(n_groups, n_dirs))  # k, c, rest
        self.stencil_len = ti.Vector.field(3, dtype=ti.i32, shape=n_groups)  # directions, lowest and highest offset
        if groups:
            off, par = np.zeros((n_groups, n_dirs), np.int32), np.zeros((n_groups, n_dirs, 3))
            for g, dirs in enumerate(groups):
                off[g, :len(dirs)] = [d[0] for d in dirs]
                par[g, :len(dirs)] = [d[1:] for d in dirs]
            put(self.node_stencil, model.stencils.node_mask)
            put(self.stencil_off, off)
            put(self.stencil_par, par.astype(np_real()))
            put(self.stencil_len, np.array([[len(d), d[0][0], d[-1][0]] for d in groups], np.int32))

    def nbytes(self) -> int:
        """Bytes held by these fields (static data, state slots and scratch)."""
        total = 0
        for value in list(vars(self).values()) + list(self.scratch.values()) + [s for s in self.col_sdf if s]:
            if isinstance(value, (ti.Field, ti.MatrixField)):
                width = value.n * value.m if isinstance(value, ti.MatrixField) else 1
                size = 8 if value.dtype in (ti.f64, ti.i64) else 4
                total += int(np.prod(value.shape)) * width * size
        return total

    def set_state(self, x: np.ndarray, v: np.ndarray, buf: int) -> None:
        n = self.n_nodes
        xs, vs = self.node_x.to_numpy(), self.node_v.to_numpy()
        xs[buf, :n], vs[buf, :n] = x, v  # cast to the field's precision here
        self.node_x.from_numpy(xs)
        self.node_v.from_numpy(vs)

    def state(self, buf: int):
        """(x, v) of buffer ``buf`` as float64 NumPy arrays (the true n rows)."""
        n = self.n_nodes
        return (self.node_x.to_numpy()[buf, :n].astype(np.float64), self.node_v.to_numpy()[buf, :n].astype(np.float64))

    def pen_max(self) -> np.ndarray:
        """``node_pen_max`` of the n nodes (the true rows)."""
        return self.node_pen_max.to_numpy()[:self.n_nodes]

    def set_counts(self, sizes: dict) -> None:
        """Fill ``counts`` with the true number of items of each pass kind (``sizes[kind]``, 0 for those absent)."""
        fill_padded([(self.counts, np.array([sizes.get(kind, 0) for kind in KINDS], dtype=np.int32))])
