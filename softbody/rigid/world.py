"""The rigid world: state in Taichi fields, one serialized kernel for a run of steps (up to the next sample).

A step of size h:

1. contacts are generated (one Taichi kernel, :mod:`.broad` and :mod:`.narrow`) and set up; in a
   scene with restitution a collision phase gives each hitting pair its restitution impulses, pair
   by pair in contact order, until none approaches (:mod:`.begin`: impact-ordered restitution, so a
   touching row passes momentum along); then every dynamic body takes gravity and the reaction of
   the soft nodes pushing on it (force and torque, :mod:`softbody.kernels.rigid_contact`):
   v += h (g + F / m), w += h I_w^-1 T, with the world inverse inertia I_w^-1 = R diag(1 / I) R^T;
2. the contact phase, inelastic: sequential impulses on
   C = (x_b + r_b - x_a - r_a) . n at each point: accumulated lambda_n clamped to [0, inf); friction
   by patch (:mod:`.patch`: a pair's points with a like normal), two tangent rows at the patch's
   centre (t1 along the slip there) with |lambda_t| <= mu sum lambda_n and a twist row about its
   normal with |lambda_tw| <= mu sum lambda_n rho (rho a point's distance from the centre); and the
   velocity target
   - depth / h for a contact still separated by the gap -depth (it may close, not overshoot:
     speculative contacts, so a fast body stops at the surface instead of passing through),
   - beta max(depth - slop, 0) (Baumgarte) with ``correction = "velocity"``, else 0;
   ``[[joint]]`` distance constraints (lambda unbounded) in the same sweeps;
   a contact that persists from the last step (the same pair and narrow-phase feature id:
   box corner, clipped point, capsule end, ...; else the nearest left of the pair with a like
   normal) starts from last step's impulses (warm start:
   lambda_n >= 0; each point's share of its patch's friction, kept as a world vector, summed
   into the new patch's force and twist within the limits), so resting stacks converge over steps;
3. with ``correction = "split"`` (the default) the Baumgarte bias drives separate pseudo
   velocities that move positions only, so depth decays as (1 - beta h)^n and no energy is added;
4. x += h (v + v_pseudo); q = exp(h (w + w_pseudo) / 2) q, normalised; w = I_w'^-1 (I_w w), so
   torque-free bodies keep their angular momentum as they turn.

Contacts and joints are swept in a fixed order (collider-body pairs by collider then body,
then body pairs i < j; a patch's points in generation order, then its friction), so runs repeat
bit for bit.

**Bucketed fields.**  Taichi's offline cache keys a kernel on its code, every Python int baked into it and
every field's shape, so the fields that grow with the scene have shapes rounded up to a bucket and the
kernels read the true sizes at run time: then scenes of rigid bodies that differ only in how many bodies,
candidate pairs and contacts they have share every compiled kernel.  The body fields hold B =
:func:`~softbody.runtime.bucket` (nb) rows (the least power of two, at least 16, that holds 3 nb / 2: 55 and 78
bodies, a 10- and a 12-row pyramid, both take 128); the collider-body pair fields n_col B; the contact fields
the capacity's bound at B, CONTACTS_BASE + (CONTACTS_PER_BODY + 4 n_col) B; the broad phase's hash table 2 B,
at least its true size T (the power of two >= 2 nb, which the hash uses: a cell's bucket is as before).  The
true nb, collider-body pairs, capacity and T are in the i32 field ``counts`` (slots of :mod:`.layout`), every
loop runs to them, and the padding is never read or written by a step; what reads fields back
(:meth:`RigidWorld.state`, :meth:`~RigidWorld.carried_arrays`, ...) returns the true rows, and uploads are
padded.  Fields sized by joints, colliders, mesh grids and soft nodes keep their sizes (baked in: such scenes
share kernels only at equal counts of those).
"""

import math
import time
from typing import Dict, List, Tuple

import numpy as np
import taichi as ti

from ..builders.rigid import NODE_END
from ..colliders import MESH, PLANE, bounding_radius
from ..kernels.upload import Filler, fill, fill_padded, pad
from ..runtime import bucket, np_real, real
from .begin import make_begin
from .broad import make_generate
from .contacts import collide
from .layout import (BETA, C_DEPTH, C_FRICTION, C_NORMAL, C_POINT, C_RESTITUTION, C_SURFACE_V, CAPACITY,
                     CONTACT_COLUMNS, GRAVITY, MANIFOLD_COLUMNS, N_BODIES, N_COL_PAIRS, N_COUNTS, N_SETTINGS,
                     PUSH_SPEED, REUSE, SLEEP_SPEED, SLEEP_TIME, SLOP, SOFT_HERTZ, SOFT_ZETA, STATE_COLUMNS, S_Q, S_R,
                     S_V, S_W, S_X, TABLE, THRESHOLD, TOLERANCE, WARM, WARM_T)
from .kit import Kit, body_funcs, joint_end_funcs
from .pairs import MAX_BODIES, plan_pairs
from .patch import make_patch_funcs
from .sleep import ASLEEP, make_sleep
from .soft import soft_funcs
from .solve import begin_joints_func, correct_func, solve_func, solver_funcs
from .step import export_kernels, finish_func, step_kernel

#: the contact capacity: a base and at most this many contacts a body (plus 4 a collider-body pair, and
#: never more than every candidate pair's most); a step that finds more stops with an error
CONTACTS_BASE, CONTACTS_PER_BODY = 64, 16


class RigidWorld:
    """Rigid bodies and joints of a scene, stepped by :meth:`advance`.

    Parameters
    ----------
    model : Model
        The scene's model: rigid bodies, joints and ``[impulse]`` settings, and the soft bodies,
        colliders and gravity they meet.
    soft : Fields or None
        The soft bodies' Taichi fields, needed when joints hold soft nodes or soft nodes touch
        rigid bodies (None for a scene without soft nodes).
    dt : float
        The step, to check ``impulse.beta`` < 1 / dt.

    Attributes
    ----------
    bodies : list of RigidArrays
    coupled : bool, soft nodes and rigid bodies push on each other
    substeps : bool, the soft integrator must hand over after every step (coupling or node joints)
    node_force, node_torque : Vector(3) fields (n_nodes, bodies), the force and torque about the
        body's centre that node i puts on body r, written by the soft node pass
    """

    def __init__(self, model, soft, dt: float):
        self.model, self.soft = model, soft
        cfg = self.cfg = model.impulse
        error = model.settings.error
        if cfg.beta * dt >= 1.0:
            raise error("impulse.beta", f"must be below 1/dt = {1.0 / dt:.4g} 1/s (docs/validation.md section 5), "
                        f"got {cfg.beta:g}")
        self.bodies = model.rigid_bodies
        self.nb = len(self.bodies)
        self.coupled = self.nb > 0 and model.n_nodes > 0
        self.joints = model.joints
        self.node_joints = any(kind == NODE_END for j in self.joints for kind in j[0])
        self.substeps = self.coupled or self.node_joints
        #: islands of still bodies sleep (rigid/sleep.py): a pure rigid scene only (by default wherever they may)
        may = self.nb > 0 and not (self.coupled or self.joints)
        if cfg.sleep and not may and self.nb > 0:
            raise error("impulse.sleep", "bodies sleep only in a scene of rigid bodies without joints or soft bodies; "
                        "set sleep = false")
        self.sleep = may and cfg.sleep is not False
        if cfg.schedule == "soft_step" and (self.coupled or self.joints):
            raise error("impulse.schedule", "the soft step takes a scene of rigid bodies without joints or soft "
                        'bodies; set schedule = "pgs"')
        self.body_radius = np.array([b.bounding_radius for b in self.bodies])
        self.dynamic = np.array([not b.fixed for b in self.bodies], dtype=bool)
        self._pairs()
        self._fields()  # the initial state included
        self._build()
        self._after_state()
        self.reset_counters()

    # ------------------------------------------------------------------ set-up
    def _pairs(self):
        if self.nb > MAX_BODIES:
            raise self.model.settings.error("rigid", f"at most {MAX_BODIES} rigid bodies, got {self.nb}")
        self.b_kinds = np.array([b.kind for b in self.bodies], dtype=np.int32)
        self.c_kinds = np.array([c.kind for c in self.model.colliders], dtype=np.int32)
        e = np.array([b.restitution for b in self.bodies], dtype=np.float64)
        plan = self.plan = plan_pairs(self.b_kinds, self.dynamic, e, self.c_kinds)
        self.col_pairs = [(ci, np.flatnonzero(self.dynamic)) for ci in range(len(self.model.colliders))]
        self.n_col_pairs, self.n_body_pairs = len(plan.col_a), plan.n_body_pairs
        self.kind_pairs, self.restitution = plan.kind_pairs, plan.restitution
        bound = CONTACTS_BASE + CONTACTS_PER_BODY * self.nb + 4 * self.n_col_pairs
        self.capacity = max(min(plan.most, bound), 1)
        #: bucketed rows (module docstring, "Bucketed fields") of the body, collider-body pair and contact fields;
        #: the hash table's true size T, the least power of two >= 2 nb (so at most 2 self.rows)
        n_col = len(self.model.colliders)
        self.rows = bucket(self.nb)  # module docstring, "Bucketed fields"
        self.pair_rows = max(n_col * self.rows, 1)
        self.contact_rows = max(CONTACTS_BASE + (CONTACTS_PER_BODY + 4 * n_col) * self.rows, self.capacity)
        self.table = 1 << max(int(2 * max(self.nb, 1) - 1).bit_length(), 1)
        self.col_radius_list = [bounding_radius(c) for c in self.model.colliders]

    @property
    def body_pairs(self):
        """(i, j): every body pair i < j with a dynamic body, as two arrays (the NumPy reference's all-pairs loop)."""
        I, J = np.triu_indices(self.nb, 1)
        keep = self.dynamic[I] | self.dynamic[J]
        return I[keep], J[keep]

    def _fields(self):
        f = real()
        nb, cap, nj = self.rows, self.contact_rows, max(len(self.joints), 1)
        vec = lambda shape, n=3, dt=f: ti.Vector.field(n, dtype=dt, shape=shape)  # noqa: E731
        mat = lambda shape: ti.Matrix.field(3, 3, dtype=f, shape=shape)  # noqa: E731
        self.x, self.v, self.w, self.vp, self.wp = (vec(nb) for _ in range(5))
        #: the soft step's displacement and rotation vector of each body since its step began (rigid/soft.py)
        self.soft_dx, self.soft_dth = vec(nb), vec(nb)
        self.q = vec(nb, 4)
        self.R, self.Iw = mat(nb), mat(nb)
        self.inv_m = ti.field(f, shape=nb)
        self.inv_I, self.I = vec(nb), vec(nb)
        self.c_ab = vec(cap, 2, ti.i32)
        self.c_in = vec(cap, CONTACT_COLUMNS)
        self.c_ra, self.c_rb, self.c_t1, self.c_t2 = (vec(cap) for _ in range(4))
        #: effective masses of a contact's rows: normal; and at the first point of a patch (rigid/patch.py)
        #: its tangent rows t1, t2 and twist row
        self.c_mass = vec(cap, 4)
        #: per contact and row k (normal, t1, t2, twist; direction d, for the twist the patch's normal n): the
        #: angular Jacobians r_a x d, r_b x d (n, n) and I_w^-1 of them for a and b, set once a step
        #: (rigid/begin.py, rigid/patch.py) so a sweep is a few dot products
        self.c_ja, self.c_jb, self.c_ka, self.c_kb = (vec((cap, 4)) for _ in range(4))
        self.c_lam = vec(cap, 4)  # accumulated impulses: normal; t1, t2, twist at a patch's first point
        #: patches (rigid/patch.py), at a patch's first point: its points (0 at the others), centre, surface
        #: velocity there; each point's distance from its patch's centre across the normal
        self.c_npts, self.c_rho = ti.field(ti.i32, shape=cap), ti.field(f, shape=cap)
        self.c_pc, self.c_vs = vec(cap), vec(cap)
        self.c_key = vec(cap, 2, ti.i32)  # identity: (pair index, narrow-phase feature id), written by broad
        #: last step's contacts for the warm start: keys (sorted by pair, as generated), impulses
        #: (normal, then the point's share of its patch's friction as a world vector), point and normal,
        #: and their number
        self.o_key, self.o_lam, self.o_geo = vec(cap, 2, ti.i32), vec(cap, 4), vec(cap, 6)
        self.n_old = ti.field(ti.i32, shape=())
        #: kept manifolds (rigid/broad.py): each contact's points and normal in its shapes' frames and their pose
        #: when the narrow phase made it; last step's
        self.c_man, self.o_man = vec(cap, MANIFOLD_COLUMNS), vec(cap, MANIFOLD_COLUMNS)
        #: scratch of the warm start: the old contact a new one takes over (-1: none), old ones taken
        self.c_src, self.o_used = ti.field(ti.i32, shape=cap), ti.field(ti.i32, shape=cap)
        self.c_target, self.c_ptarget, self.c_plam = (ti.field(f, shape=cap) for _ in range(3))
        self.j_kind, self.j_idx = vec(nj, 2, ti.i32), vec(nj, 2, ti.i32)
        self.j_pa, self.j_pb, self.j_ra, self.j_rb, self.j_n = (vec(nj) for _ in range(5))
        self.j_rest, self.j_c, self.j_mass, self.j_lam, self.j_plam = (ti.field(f, shape=nj) for _ in range(5))
        n = self.model.n_nodes
        self.node_force = self.node_torque = None
        if self.coupled:
            self.node_force, self.node_torque = vec((n, self.nb)), vec((n, self.nb))
        jn = sorted({idx for kinds, ids, *_ in self.joints for kind, idx in zip(kinds, ids) if kind == NODE_END})
        self.joint_nodes = ti.field(ti.i32, shape=max(len(jn), 1))
        self.n_joint_nodes = len(jn)
        self.node_vp = vec(max(n, 1)) if jn else None
        fr = np_real()
        up = []  # one kernel fills them all (softbody/kernels/upload.py)
        if jn:
            up.append((self.joint_nodes, np.array(jn, dtype=np.int32)))
        if self.nb:
            B = self.bodies
            up += [(self.inv_m, np.array([b.inv_mass for b in B], dtype=fr)),
                   (self.inv_I, np.array([b.inv_inertia for b in B], dtype=fr)),
                   (self.I, np.array([b.inertia for b in B], dtype=fr))]
        if self.joints:
            kinds, ids, pa, pb, rest = (np.array([j[k] for j in self.joints]) for k in range(5))
            up += [(self.j_kind, kinds.astype(np.int32)), (self.j_idx, ids.astype(np.int32)),
                   (self.j_pa, pa.astype(fr)), (self.j_pb, pb.astype(fr)), (self.j_rest, rest.astype(fr))]
        #: sleep (rigid/sleep.py): each body's state (0 awake, 1 asleep), time still and island; scratch
        self.s_state, self.s_island, self.s_parent = (ti.field(ti.i32, shape=nb) for _ in range(3))
        self.s_still, self.s_least = ti.field(f, shape=nb), ti.field(f, shape=nb)
        up += self._solver_fields()
        up += list(zip(self._state_fields(), self._initial_state()))
        fill_padded(up)
        self._fill_state = None  # a Filler of the state, made when reset or a checkpoint restore needs it
        self._fill_warm = None  # and one of last step's contacts (o_key, o_lam, n_old)
        self._contact_fields()
        #: the state after the last step (read without a download): see STATE_COLUMNS
        self.snapshot = np.zeros((max(self.nb, 1), STATE_COLUMNS), dtype=fr)

    def _solver_fields(self):
        """The fields of the solver's settings and counts, made; (field, array) pairs that fill them."""
        fr = np_real()
        #: solver settings as fields, so kernels compile once for any value (slots BETA, SLOP,
        #: THRESHOLD, GRAVITY); and the iteration count
        self.settings = ti.field(real(), shape=N_SETTINGS)
        self.n_iterations = ti.field(ti.i32, shape=())
        self.n_collision = ti.field(ti.i32, shape=())  # the collision phase's most sweeps (rigid/begin.py)
        #: the soft step's substeps and most biased sweeps a substep (rigid/soft.py)
        self.n_substeps, self.n_sub_iterations = ti.field(ti.i32, shape=()), ti.field(ti.i32, shape=())
        #: the true sizes the kernels loop to (module docstring, "Bucketed fields"; slots of rigid/layout.py)
        self.counts = ti.field(ti.i32, shape=N_COUNTS)
        counts = np.zeros(N_COUNTS, dtype=np.int32)
        counts[N_BODIES], counts[N_COL_PAIRS], counts[CAPACITY], counts[TABLE] = (self.nb, self.n_col_pairs,
                                                                                  self.capacity, self.table)
        settings = np.zeros(N_SETTINGS, dtype=fr)
        settings[BETA], settings[SLOP] = self.cfg.beta, self.cfg.slop
        settings[THRESHOLD] = self.cfg.restitution_threshold
        settings[GRAVITY:GRAVITY + 3] = self.model.gravity
        settings[WARM], settings[WARM_T] = self.cfg.warm_start, self.cfg.warm_friction
        settings[SLEEP_TIME], settings[SLEEP_SPEED] = self.cfg.sleep_time, self.cfg.sleep_speed
        settings[TOLERANCE], settings[REUSE] = self.cfg.tolerance, self.cfg.reuse_distance
        settings[SOFT_HERTZ], settings[SOFT_ZETA] = self.cfg.contact_hertz, self.cfg.damping_ratio
        settings[PUSH_SPEED] = self.cfg.push_speed
        return [(self.settings, settings), (self.n_iterations, np.array(self.cfg.iterations, dtype=np.int32)),
                (self.n_collision, np.array(self.cfg.collision_iterations, dtype=np.int32)),
                (self.n_substeps, np.array(self.cfg.substeps, dtype=np.int32)),
                (self.n_sub_iterations, np.array(self.cfg.substep_iterations, dtype=np.int32)), (self.counts, counts)]

    def _contact_fields(self):
        """The shapes and candidate pairs that contact generation (broad.make_generate) reads.

        Pairs in the sweep order: collider-body pairs (a = -1 - collider), then body pairs i < j.
        """
        f, fr, B, cols = real(), np_real(), self.bodies, self.model.colliders
        e_b = np.array([b.restitution for b in B], dtype=np.float64)
        mu_b = np.array([b.friction for b in B], dtype=np.float64)
        pa, pb = self.plan.col_a, self.plan.col_b
        self.n_col = len(cols)
        np_, nb, nc = self.pair_rows, self.rows, max(self.n_col, 1)
        self.pr_a, self.pr_b = ti.field(ti.i32, shape=np_), ti.field(ti.i32, shape=np_)
        self.pr_e, self.pr_mu = ti.field(f, shape=np_), ti.field(f, shape=np_)
        #: per body: restitution, friction (float64: a pair's is sqrt(mu_a mu_b) in float64), dynamic (0, 1)
        self.b_e, self.b_mu, self.b_dyn = ti.field(f, shape=nb), ti.field(ti.f64, shape=nb), ti.field(ti.i32, shape=nb)
        #: the broad phase's grid (rigid/broad.py): each body's cell, bucket starts and fill cursors, bodies
        #: by bucket, a body's candidates and the last body that took each (2 buckets a body row; the hash uses the
        #: first self.table)
        buckets = 2 * nb
        self.g_cell = ti.Vector.field(3, dtype=ti.i32, shape=nb)
        self.g_start, self.g_fill = ti.field(ti.i32, shape=buckets + 1), ti.field(ti.i32, shape=buckets)
        self.g_list, self.g_cand, self.g_seen = (ti.field(ti.i32, shape=nb) for _ in range(3))
        self.b_kind, self.b_radius = ti.field(ti.i32, shape=nb), ti.field(f, shape=nb)
        self.b_p = ti.Vector.field(4, dtype=f, shape=nb)
        self.col_kind, self.col_radius = ti.field(ti.i32, shape=nc), ti.field(f, shape=nc)
        self.col_p = ti.Vector.field(4, dtype=f, shape=nc)
        self.col_c0, self.col_v, self.col_w, self.col_c = (ti.Vector.field(3, dtype=f, shape=nc) for _ in range(4))
        self.col_R0, self.col_R = (ti.Matrix.field(3, 3, dtype=f, shape=nc) for _ in range(2))
        #: mesh colliders' distance grids (rigid/mesh_contact.py), for the collider indices mesh_ids
        self.mesh_ids = [k for k, c in enumerate(cols) if c.kind == MESH]
        self.col_sdf = [ti.field(f, shape=cols[k].sdf.values.shape) for k in self.mesh_ids]
        self.n_contacts = ti.field(ti.i32, shape=())
        #: the step kernel's tally since the last read (contacts: sum, most, the first count past the capacity;
        #: velocity and position sweeps made; a host array the kernel writes, read and zeroed without a launch)
        #: and the time of the step past the capacity
        self.tally, self.over_t = np.zeros(5, dtype=np.int64), ti.field(ti.f64, shape=())
        up = []
        if self.n_col_pairs:
            up += [(self.pr_a, pa), (self.pr_b, pb), (self.pr_e, e_b[pb].astype(fr)), (self.pr_mu, mu_b[pb].astype(fr))]
        if self.nb:
            up += [(self.b_e, e_b.astype(fr)), (self.b_mu, mu_b), (self.b_dyn, self.dynamic.astype(np.int32)),
                   (self.b_kind, np.array([b.kind for b in B], dtype=np.int32)),
                   (self.b_radius, self.body_radius.astype(fr)), (self.b_p, np.array([b.p for b in B], dtype=fr))]
        up += [(g, cols[k].sdf.values.astype(fr)) for g, k in zip(self.col_sdf, self.mesh_ids)]
        if up:
            fill_padded(up)
        self._colliders_seen = None
        self._upload_colliders()

    def _upload_colliders(self):
        """Collider kinds, shapes and motion into the fields contact generation reads (again after a
        scripted move: Simulation.move_collider replaces the model's entry)."""
        cols = self.model.colliders
        if not self.n_col or (self._colliders_seen is not None
                              and all(a is b for a, b in zip(self._colliders_seen, cols))):
            return
        fr = np_real()
        fill([(self.col_kind, np.array([c.kind for c in cols], dtype=np.int32)),
              (self.col_radius, np.array(self.col_radius_list, dtype=fr)),
              (self.col_p, np.array([c.p for c in cols], dtype=fr)),
              (self.col_c0, np.array([c.c0 for c in cols], dtype=fr)),
              (self.col_R0, np.array([c.R0 for c in cols], dtype=fr)),
              (self.col_v, np.array([c.v for c in cols], dtype=fr)),
              (self.col_w, np.array([c.w for c in cols], dtype=fr))])
        self._colliders_seen = list(cols)

    def _state_fields(self):
        return self.x, self.q, self.v, self.w

    def _initial_state(self):
        """x, q, v, w of every body at t = 0 (one row of zeros for a world of joints only)."""
        if not self.nb:
            return [np.zeros((1, fld.n)) for fld in self._state_fields()]
        return [np.array([getattr(b, a) for b in self.bodies]) for a in ("x0", "q0", "v0", "w0")]

    def _set_state(self, arrays) -> None:
        """Write x, q, v, w (true rows; one kernel, compiled on first use) and what follows from them."""
        if self._fill_state is None:
            self._fill_state = Filler(self._state_fields())
        self._fill_state([pad(a, self.rows) for a in arrays])
        self.n_old[None] = 0  # a new state: no contact carries its impulses over
        self.s_state.fill(0)  # and every body is awake
        self.s_still.fill(0)
        self._after_state()

    def _after_state(self) -> None:
        if self.nb:
            self._export(self.snapshot)  # R, I_w and the state snapshot
        self.samples: List[Tuple[float, tuple]] = []

    def set_state(self, x, q, v, w) -> None:
        """Replace every body's pose and velocities (float64 arrays (b, 3), (b, 4), (b, 3), (b, 3)).

        Quaternions are normalised; a fixed body keeps moving only as the caller puts it.
        """
        q = np.asarray(q, dtype=np.float64)
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        fr = np_real()
        self._set_state([np.asarray(a, dtype=np.float64).astype(fr) for a in (x, q, v, w)])

    def reset(self) -> None:
        """Back to the initial state, with the counters and timers of :meth:`stats` at zero."""
        self._set_state(self._initial_state())
        self.reset_counters()

    def reset_counters(self) -> None:
        """The counters and timers of :meth:`stats` at zero (the state stays)."""
        self.tally[:] = 0
        self.step_s = 0.0
        self.steps = self.contacts_total = self.contacts_max = self.sweeps_total = self.psweeps_total = 0

    def carried_arrays(self) -> Dict[str, np.ndarray]:
        """What carries from one step to the next, for checkpoints (run precision), keyed ``rigid/<name>``.

        Pose and velocities (x, q, v, w), the contact counters of :meth:`stats`, and last step's
        contacts that warm-start the next (``warm_key``: pair, feature id; ``warm_lam``: normal
        impulse and the point's share of its patch's friction impulse as a world vector; ``warm_geo``: point and normal;
        ``warm_count``: how many rows hold one).
        Nothing else carries: R and I_w follow from q, joints and pseudo velocities start from
        zero every step, and the contacts are regenerated from the pose.
        """
        nb, cap = max(self.nb, 1), self.capacity  # the true rows of the bucketed fields
        arrays = {f"rigid/{name}": getattr(self, name).to_numpy()[:nb] for name in ("x", "q", "v", "w")}
        arrays["rigid/counters"] = np.array([self.steps, self.contacts_total, self.contacts_max, self.sweeps_total,
                                             self.psweeps_total], dtype=np.int64)
        arrays["rigid/warm_key"], arrays["rigid/warm_lam"] = self.o_key.to_numpy()[:cap], self.o_lam.to_numpy()[:cap]
        arrays["rigid/warm_geo"], arrays["rigid/warm_man"] = self.o_geo.to_numpy()[:cap], self.o_man.to_numpy()[:cap]
        arrays["rigid/warm_count"] = np.array(self.n_old[None], dtype=np.int32)
        if self.sleep:  # sleep state, time still, island
            for name in ("state", "still", "island"):
                arrays[f"rigid/sleep_{name}"] = getattr(self, f"s_{name}").to_numpy()[:nb]
        return arrays

    def load_carried(self, arrays: Dict[str, np.ndarray]) -> None:
        """Restore :meth:`carried_arrays`; the next :meth:`advance` continues bit for bit (a checkpoint
        written before warm starting has no ``rigid/warm_*``: its next step starts cold)."""
        self._set_state([arrays[f"rigid/{name}"] for name in ("x", "q", "v", "w")])
        counters = [int(c) for c in arrays["rigid/counters"]] + [0, 0]  # written before sweeps were counted: 3
        self.steps, self.contacts_total, self.contacts_max, self.sweeps_total, self.psweeps_total = counters[:5]
        if "rigid/warm_count" in arrays:
            if self._fill_warm is None:
                self._fill_warm = Filler([self.o_key, self.o_lam, self.o_geo, self.n_old, self.o_man])
            old = [pad(arrays[f"rigid/warm_{k}"], self.contact_rows) for k in ("key", "lam", "geo")]
            # written before manifolds were kept: no recorded pose (inf) is near, so the narrow phase runs
            man = np.full((self.capacity, MANIFOLD_COLUMNS), np.inf, dtype=np_real())
            man = pad(arrays.get("rigid/warm_man", man), self.contact_rows)
            self._fill_warm(old + [arrays["rigid/warm_count"], man])
        if self.sleep and "rigid/sleep_state" in arrays:
            fill_padded((getattr(self, f"s_{k}"), arrays[f"rigid/sleep_{k}"]) for k in ("state", "still", "island"))

    def asleep(self) -> np.ndarray:
        """(b,) bool: which bodies sleep now (all False without ``impulse.sleep``)."""
        if not self.sleep:
            return np.zeros(self.nb, dtype=bool)
        return self.s_state.to_numpy()[: self.nb] == ASLEEP

    # ------------------------------------------------------------------ kernels
    def _build(self):
        """Make the kernels of :meth:`_step` and the export of R, I_w and the snapshot (the factories of
        :mod:`.kit`, :mod:`.solve` and :mod:`.step`)."""
        kit = Kit(self)
        kit.sleep = make_sleep(self, kit.f) if self.sleep else None
        kit.body = body_funcs(kit)
        kit.ends = joint_end_funcs(kit)
        kit.patch = make_patch_funcs(kit)
        kit.solvers = solver_funcs(kit)
        export, self._export = export_kernels(kit)
        parts = (make_begin(kit), begin_joints_func(kit), solve_func(kit), correct_func(kit),
                 finish_func(kit, export))
        if kit.soft:
            kit.substeps = soft_funcs(kit).substeps
        gen = make_generate(self, kit.f, self.kind_pairs, kit.sleep) if self.n_col_pairs + self.n_body_pairs else None
        self._generate = gen.kernel if gen is not None else None
        self._step_all = step_kernel(kit, parts, gen.func if gen is not None else None)

    def _generate_contacts(self, t: float, h: float, keep: bool = False) -> None:
        """Generate this step's contacts into the contact fields (one kernel; their number in ``n_contacts``);
        ``keep``: box pairs keep last step's manifolds as the step kernel does (rigid/broad.py)."""
        if self._generate is not None:
            self._upload_colliders()
            self._generate(t, h, self.cfg.margin, int(keep))

    def _find_contacts(self, t: float, h: float, keep: bool = False) -> int:
        """Generate this step's contacts into the contact fields; their number (checked against the capacity)."""
        self._generate_contacts(t, h, keep)
        nc = int(self.n_contacts[None])
        if nc > self.capacity:
            self._over_capacity(nc, t)
        return nc

    def _over_capacity(self, nc: int, t: float):
        raise RuntimeError(f"rigid contacts: {nc} contacts at t = {t:.6g} s exceed the capacity of {self.capacity} "
                           f"({CONTACTS_BASE} + {CONTACTS_PER_BODY} a body + 4 a collider-body pair; softbody/rigid/world.py "
                           "CONTACTS_PER_BODY); the bodies are packed more densely than that allows")

    def _read_tally(self) -> None:
        """Add the step kernel's contact tally to the counters of :meth:`stats` and zero it; a step that found
        more contacts than the capacity (it solved the first ones) is an error."""
        total, most, over, sweeps, psweeps = (int(c) for c in self.tally)
        self.tally[:] = 0
        self.sweeps_total += sweeps
        self.psweeps_total += psweeps
        self.contacts_total += total
        self.contacts_max = max(self.contacts_max, most)
        if over:
            self._over_capacity(over, float(self.over_t[None]))

    # ------------------------------------------------------------------ stepping
    def state(self):
        """(x (b, 3), q (b, 4), v (b, 3), w (b, 3)) as float64 arrays."""
        s = self.snapshot[: self.nb].astype(np.float64)
        return s[:, S_X:S_X + 3], s[:, S_Q:S_Q + 4], s[:, S_V:S_V + 3], s[:, S_W:S_W + 3]

    def rotations(self) -> np.ndarray:
        """(b, 3, 3) local-to-world rotations."""
        return self.snapshot[: self.nb, S_R:S_R + 9].astype(np.float64).reshape(-1, 3, 3)

    def warm(self, h: float, slot: int = 0) -> None:
        """Compile (or load from the offline cache) the step kernel by launching it for no step: nothing changes."""
        self._upload_colliders()
        self._step_all(0, 0, h, slot, self.cfg.margin, self.snapshot, self.tally)

    def advance(self, steps: int, step0: int, h: float, probe_every: int, slot: int = 0) -> None:
        """Advance ``steps`` steps of size ``h`` from step number ``step0``.

        ``slot`` is the soft state slot holding the nodes at the end of the step (joints and
        coupling read and correct it).  Every ``probe_every`` steps a sample (t, state) is
        appended to :attr:`samples`.
        """
        done = 0
        while done < steps:  # one launch up to the next sample (a launch costs more than a small scene's step)
            step = step0 + done
            count = min(steps - done, probe_every - step % probe_every)
            start = time.perf_counter()
            self._upload_colliders()
            self._step_all(step, count, h, slot, self.cfg.margin, self.snapshot, self.tally)
            done += count
            if (step + count) % probe_every == 0:
                self.samples.append(((step + count) * h, self.state()))
            self.step_s += time.perf_counter() - start
        self.steps += steps
        self._read_tally()

    def contacts(self, t: float, h: float, keep: bool = False):
        """The contacts the kernel generates at time ``t`` for a step ``h`` from the current state, as
        :meth:`reference_contacts` lists them (for tests and inspection; the next step makes its own), each from
        the narrow phase, or (``keep``) from last step's manifold where the step kernel would keep it."""
        nc = self._find_contacts(t, h, keep)
        if not nc:
            return []
        ab, data = self.c_ab.to_numpy()[:nc], self.c_in.to_numpy()[:nc].astype(np.float64)
        return [(int(a), int(b), d[C_POINT:C_POINT + 3], d[C_NORMAL:C_NORMAL + 3], float(d[C_DEPTH]),
                 float(d[C_RESTITUTION]), float(d[C_FRICTION]), d[C_SURFACE_V:C_SURFACE_V + 3])
                for (a, b), d in zip(ab, data)]

    def reference_contacts(self, t: float, h: float):
        """Contacts at time ``t`` of the current state by the NumPy reference (:func:`.contacts.collide`, float64):
        list of (a, b, point, normal, depth, e, mu, v_surface), in the kernel's order.

        ``a`` is a body index, or -1 - c for collider c (then ``v_surface`` is its surface velocity).
        Mesh colliders are left out (the kernel samples their distance grid, :mod:`.mesh_contact`;
        tests/test_rigid_mesh.py checks it against hand values).
        """
        if not self.nb:
            return []
        x, q, v, w = self.state()
        Rs = self.rotations()
        speed = np.linalg.norm(v, axis=1) + np.linalg.norm(w, axis=1) * self.body_radius
        rad, B, out = self.body_radius, self.bodies, []
        margin0 = self.cfg.margin
        for ci, bs in self.col_pairs:
            col = self.model.colliders[ci]
            cc, Rc = col.pose(t)
            cspeed = float(np.linalg.norm(col.v) + np.linalg.norm(col.w) * self.col_radius_list[ci])
            margin = margin0 + (speed[bs] + cspeed) * h
            if col.kind == PLANE:
                near = (x[bs] - cc) @ Rc[:, 1] < rad[bs] + margin
            else:
                near = np.linalg.norm(x[bs] - cc, axis=1) < rad[bs] + self.col_radius_list[ci] + margin
            for b, m in zip(bs[near], margin[near]):
                for p, n, d in collide((col.kind, col.p, cc, Rc), (B[b].kind, B[b].p, x[b], Rs[b]), m):
                    vs = col.v + np.cross(col.w, p - cc)
                    out.append((-1 - ci, int(b), p, n, d, B[b].restitution, B[b].friction, vs))
        I, J = self.body_pairs
        if len(I):
            margin = margin0 + (speed[I] + speed[J]) * h
            near = np.linalg.norm(x[I] - x[J], axis=1) < rad[I] + rad[J] + margin
            zero = np.zeros(3)
            for i, j, m in zip(I[near], J[near], margin[near]):
                e = max(B[i].restitution, B[j].restitution)
                mu = math.sqrt(B[i].friction * B[j].friction)
                for p, n, d in collide((B[i].kind, B[i].p, x[i], Rs[i]), (B[j].kind, B[j].p, x[j], Rs[j]), m):
                    out.append((int(i), int(j), p, n, d, e, mu, zero))
        return out

    def non_finite(self):
        """Name of the first body whose state is NaN/Inf, or None."""
        x, q, v, w = self.state()
        bad = ~np.isfinite(np.concatenate([x, q, v, w], axis=1)).all(axis=1)
        return self.bodies[int(np.flatnonzero(bad)[0])].name if bad.any() else None

    def make_soft_contact(self, fields):
        """The node force pass's ``rigid_force``: soft nodes against this world's bodies (kernels/rigid_contact.py)."""
        from ..kernels.rigid_contact import make_rigid_contact

        return make_rigid_contact(fields, self)

    def stats(self) -> dict:
        """Figures for summary.json: bodies, contacts per step, and the time in the step kernel (contact
        generation and solve: one launch runs them both, and several steps)."""
        per_step = (lambda n: n / self.steps if self.steps else 0.0)  # noqa: E731
        return {"rigid_bodies": self.nb, "rigid_joints": len(self.joints), "rigid_iterations": self.cfg.iterations,
                "rigid_schedule": self.cfg.schedule, "rigid_sleep": self.sleep,
                "rigid_sweeps_mean": per_step(self.sweeps_total),
                "rigid_position_sweeps_mean": per_step(self.psweeps_total),
                "rigid_contacts_mean": per_step(self.contacts_total),
                "rigid_contacts_max": self.contacts_max, "rigid_step_s": self.step_s}
