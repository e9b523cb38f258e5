"""The ti.func kit the rigid world's kernels are made from (:mod:`softbody.rigid.world`): what the kernel
factories share (:class:`Kit`), and the ti.funcs of one body and of one joint end.

The factories here and in :mod:`.solve` and :mod:`.step` make closures over the world's fields; the code they
make is what Taichi compiles and caches, so moving them between modules changes no kernel (Taichi's cache key
holds the code, not the file or its lines).
"""
from __future__ import annotations

from types import SimpleNamespace

import taichi as ti

from ..builders.rigid import RIGID_END
from ..runtime import real


class Kit:
    """What the kernel factories share: the world (its fields), the real type, the compile-time
    switches and the soft fields that joints and coupling touch (None without soft nodes).

    :func:`body_funcs`, :func:`joint_end_funcs` and :func:`solver_funcs` hang their ti.funcs
    on it as ``body``, ``ends`` and ``solvers``, for the kernels made after them.
    """

    def __init__(self, world):  # a softbody.rigid.world.RigidWorld
        self.world = world
        self.f = real()
        #: the true sizes, read at run time (``counts[N_BODIES]``, ...: the module docstring, "Bucketed fields");
        #: joints and soft nodes are counted at compile time
        self.counts = world.counts
        self.nj, self.n_nodes = len(world.joints), world.model.n_nodes
        self.split = world.cfg.correction == "split"
        #: the contact phase as substeps of soft contact (rigid/soft.py) instead of sweeps and a split correction
        self.soft = world.cfg.schedule == "soft_step"
        #: some pair has restitution above 0: the step compiles the collision phase (rigid/begin.py)
        self.restitution = world.restitution
        self.coupled, self.node_joints = world.coupled, world.node_joints
        soft = world.soft
        self.X = soft.node_x if soft is not None else None
        self.V = soft.node_v if soft is not None else None
        self.node_inv_m = soft.node_inv_m if soft is not None else None
        self.body = self.ends = self.patch = self.solvers = None
        #: the ti.funcs forces(h) (gravity and the soft nodes' reaction: rigid/begin.py) and move(b, h, dv, dw)
        #: (a body's pose over h at v + dv, w + dw: rigid/step.py)
        self.forces = self.move = None
        self.substeps = None  # the soft step's ti.func (rigid/soft.py), with schedule = "soft_step"
        self.sleep = None  # the ti.funcs of rigid/sleep.py when bodies may sleep


def body_funcs(kit: Kit) -> SimpleNamespace:
    """ti.funcs of one body b (b < 0: a collider): orientation, effective mass term, velocities, impulses."""
    f, wd = kit.f, kit.world
    x, v, w, q, vp, wp, R, Iw = wd.x, wd.v, wd.w, wd.q, wd.vp, wd.wp, wd.R, wd.Iw
    inv_m, inv_I = wd.inv_m, wd.inv_I

    @ti.func
    def quat_matrix(qq):
        a, b, c, d = qq[0], qq[1], qq[2], qq[3]
        return ti.Matrix([[1 - 2 * (c * c + d * d), 2 * (b * c - a * d), 2 * (b * d + a * c)],
                          [2 * (b * c + a * d), 1 - 2 * (b * b + d * d), 2 * (c * d - a * b)],
                          [2 * (b * d - a * c), 2 * (c * d + a * b), 1 - 2 * (b * b + c * c)]], dt=f)

    @ti.func
    def orient(b):
        Rb = quat_matrix(q[b])
        R[b] = Rb
        Iw[b] = Rb @ ti.Matrix([[inv_I[b][0], 0, 0], [0, inv_I[b][1], 0], [0, 0, inv_I[b][2]]], dt=f) @ Rb.transpose()

    @ti.func
    def term(b, r, n):
        """n . (1/m n + I_w^-1 (r x n) x r) of body b (0 for a collider, b < 0)."""
        out = ti.cast(0.0, f)
        if b >= 0:
            out = inv_m[b] + (Iw[b] @ r.cross(n)).cross(r).dot(n)
        return out

    @ti.func
    def vel(b, r, vs):
        out = vs
        if b >= 0:
            out = v[b] + w[b].cross(r)
        return out

    @ti.func
    def pvel(b, r):
        out = ti.Vector.zero(f, 3)
        if b >= 0:
            out = vp[b] + wp[b].cross(r)
        return out

    @ti.func
    def push(b, r, P):
        if b >= 0:
            v[b] += inv_m[b] * P
            w[b] += Iw[b] @ r.cross(P)

    @ti.func
    def ppush(b, r, P):
        if b >= 0:
            vp[b] += inv_m[b] * P
            wp[b] += Iw[b] @ r.cross(P)

    @ti.func
    def perpendicular(n):
        t = ti.Vector([n[1], -n[0], 0.0], dt=f)
        if ti.abs(n[0]) < 0.57:
            t = ti.Vector([0.0, n[2], -n[1]], dt=f)
        return t.normalized()

    return SimpleNamespace(orient=orient, term=term, vel=vel, pvel=pvel, push=push, ppush=ppush,
                           perpendicular=perpendicular)


def joint_end_funcs(kit: Kit) -> SimpleNamespace:
    """ti.funcs of a joint end: a rigid body (index, local point) or a soft node (in state slot ``slot``)."""
    f, x, R = kit.f, kit.world.x, kit.world.R
    node_joints, X, V, node_inv_m, node_vp = kit.node_joints, kit.X, kit.V, kit.node_inv_m, kit.world.node_vp
    term, vel, push, pvel, ppush = kit.body.term, kit.body.vel, kit.body.push, kit.body.pvel, kit.body.ppush

    @ti.func
    def end_point(kind, i, local, slot):
        p = ti.Vector.zero(f, 3)
        r = ti.Vector.zero(f, 3)
        if kind == RIGID_END:
            r = R[i] @ local
            p = x[i] + r
        else:
            if ti.static(node_joints):
                p = X[slot, i]
        return p, r

    @ti.func
    def end_term(kind, i, r, n):
        out = ti.cast(0.0, f)
        if kind == RIGID_END:
            out = term(i, r, n)
        else:
            if ti.static(node_joints):
                out = node_inv_m[i]
        return out

    @ti.func
    def end_vel(kind, i, r, slot):
        out = ti.Vector.zero(f, 3)
        if kind == RIGID_END:
            out = vel(i, r, out)
        else:
            if ti.static(node_joints):
                out = V[slot, i]
        return out

    @ti.func
    def end_push(kind, i, r, P, slot, h):
        if kind == RIGID_END:
            push(i, r, P)
        else:
            if ti.static(node_joints):
                V[slot, i] += node_inv_m[i] * P
                X[slot, i] += h * node_inv_m[i] * P  # the node moved with its old velocity this step

    @ti.func
    def end_pvel(kind, i, r):
        out = ti.Vector.zero(f, 3)
        if kind == RIGID_END:
            out = pvel(i, r)
        else:
            if ti.static(node_joints):
                out = node_vp[i]
        return out

    @ti.func
    def end_ppush(kind, i, r, P):
        if kind == RIGID_END:
            ppush(i, r, P)
        else:
            if ti.static(node_joints):
                node_vp[i] += node_inv_m[i] * P

    return SimpleNamespace(point=end_point, term=end_term, vel=end_vel, push=end_push, pvel=end_pvel,
                           ppush=end_ppush)
