"""Penalty contact between nodes and rigid colliders.

For each collider (unrolled at compile time, so a scene only compiles the shapes it has):
penetration d = radius - phi(x), normal force f_n = max(0, k d + c d') with d' = -(v - v_c) . n
(it never pulls), and Coulomb friction |f_t| <= mu f_n against the slip velocity relative to
the collider surface (its own velocity v + w x r included).  Friction is regularised near zero
slip: it is capped at the force that would stop the slip within this step, given every other
force on the node, so a resting node sticks instead of creeping or chattering.

Colliders with ``response = "impulse"`` or ``"projection"`` exert no penalty force; they act after
the step (``respond``): impulse replaces the normal velocity of a node inside by
max(-e v_n, beta max(d - slop, 0)) (the Baumgarte push-out of ``[impulse]``) and cuts the
tangential velocity by Coulomb friction, mu times that normal velocity change; projection moves the
node back to the surface (d = 0) and leaves its velocity alone.

In a batch whose copies differ in collider pose, motion, stiffness, damping, friction or restitution
(:class:`softbody.copies.PerCopy`), each copy has its own row of every ``col_*`` field, row
``ci + colliders * copy``, found from the node's copy (``fields.node_copy``), and the impulse
constants are read from ``fields.col_ebs`` instead of being compiled in; elsewhere the row is ``ci``.

A mesh collider's phi is the trilinear interpolant of its distance grid (one field per mesh
collider, ``fields.col_sdf``) and its normal the normalised gradient of that cell's interpolant.
"""
from typing import Callable, NamedTuple

import taichi as ti

from ..colliders import BOX, CAPSULE, MESH, PLANE, SPHERE
from ..runtime import real


def make_shape_distance():
    """ti.func ``shape_distance(kind, p, q) -> (phi, n)`` of an analytic shape in its local frame.

    ``kind`` (PLANE, SPHERE, BOX or CAPSULE, a compile-time constant) and ``p`` follow the
    conventions of :mod:`softbody.colliders`; ``q`` is the point in the shape's frame; ``phi`` is
    the signed distance and ``n`` the outward unit normal, both in that frame.  Colliders and
    rigid bodies (:mod:`.rigid_contact`) share it.
    """
    f = real()

    @ti.func
    def shape_distance(kind: ti.template(), p, q):
        phi = ti.cast(0.0, f)
        n = ti.Vector([0.0, 1.0, 0.0], dt=f)
        if ti.static(kind == PLANE):
            phi = q[1]
        elif ti.static(kind == SPHERE):
            r = q.norm()
            phi = r - p[0]
            if r > 1e-12:
                n = q / r
        elif ti.static(kind == BOX):
            d = ti.abs(q) - ti.Vector([p[0], p[1], p[2]])
            s = ti.Vector([1.0 if q[a] >= 0 else -1.0 for a in ti.static(range(3))], dt=f)
            if d.max() > 0:  # outside: distance to the nearest point of the box
                dd = ti.max(d, 0.0)
                phi = dd.norm()
                n = dd * s / phi
            else:  # inside: leave through the nearest face
                phi = d.max()
                a = 0 if (d[0] >= d[1] and d[0] >= d[2]) else (1 if d[1] >= d[2] else 2)
                n = ti.Vector([s[0] if a == 0 else 0.0, s[1] if a == 1 else 0.0, s[2] if a == 2 else 0.0], dt=f)
        elif ti.static(kind == CAPSULE):
            r = q - ti.Vector([0.0, ti.min(ti.max(q[1], -p[1]), p[1]), 0.0], dt=f)
            length = r.norm()
            phi = length - p[0]
            n = ti.Vector([1.0, 0.0, 0.0], dt=f)
            if length > 1e-12:
                n = r / length
        return phi, n

    return shape_distance


class Contact(NamedTuple):
    """The contact ti.funcs of one scene's colliders (:func:`make_contact`).

    - ``force(i, x, v, f, inv_m, h, t) -> (f', power, pen)``: adds contact and friction forces to
      the force ``f`` already acting on node i, with the damper/friction power and the largest
      penetration;
    - ``energy(x, r, t, i)``: penalty potential 1/2 k d^2 summed over colliders, of node i at x with radius r;
    - ``jacobian(i, x, v, t) -> (S, D)``: -df/dx and -df/dv of the active normal forces, sum of
      k n n^T and c n n^T (friction is left explicit), for implicit integrators;
    - ``respond(i, x, v, t) -> (x', v', pen)``: the impulse and projection colliders acting on
      node i at the end of a step (state x, v at time t), with the largest penetration found.

    The first three see only the penalty colliders, ``respond`` only the others.
    """

    force: Callable
    energy: Callable
    jacobian: Callable
    respond: Callable


class _Statics(NamedTuple):
    """What make_contact's ti.funcs switch on at compile time, per collider (lists indexed by ci)."""

    kinds: list
    moving: list
    friction: list
    damped: list
    penalty: list  # indices of the penalty colliders
    responding: list  # indices of the impulse and projection colliders
    projecting: list
    e_beta_slop: list  # impulse response: restitution, Baumgarte rate and slop

    @classmethod
    def of(cls, colliders):
        return cls(kinds=[c.kind for c in colliders],
                   moving=[c.moving for c in colliders],
                   friction=[c.mu > 0 for c in colliders],
                   damped=[c.c > 0 for c in colliders],
                   penalty=[ci for ci, c in enumerate(colliders) if c.response == "penalty"],
                   responding=[ci for ci, c in enumerate(colliders) if c.response != "penalty"],
                   projecting=[c.response == "projection" for c in colliders],
                   e_beta_slop=[(c.e, c.beta, c.slop) for c in colliders])


def make_contact(fields, colliders, per_copy: bool = False) -> Contact:
    """The :class:`Contact` ti.funcs for ``colliders`` (a list of ColliderArrays; kinds and motion are static);
    ``per_copy``: each batch copy reads its own collider rows (module docstring)."""
    statics = _Statics.of(colliders)
    geometry = make_geometry(fields, statics)
    row = make_row(fields, len(colliders), per_copy)
    return Contact(force=_make_force(fields, statics, geometry, row),
                   energy=_make_energy(fields, statics, geometry, row),
                   jacobian=_make_jacobian(fields, statics, geometry, row),
                   respond=_make_respond(fields, statics, geometry, row, per_copy))


def make_row(fields, n_colliders: int, per_copy: bool):
    """ti.func ``row(ci, i)``: the ``col_*`` row of collider ci (compile-time) seen by node i: ci, or in a
    batch of copies with their own colliders, ci + n_colliders * (node i's copy)."""
    if not per_copy:
        @ti.func
        def row(ci: ti.template(), i):
            return ci

        return row
    node_copy = fields.node_copy

    @ti.func
    def row_of_copy(ci: ti.template(), i):
        return ci + n_colliders * node_copy[i]

    return row_of_copy


def make_rotation():
    """ti.func ``rotation(r) -> R``: the rotation matrix of rotation vector r (Rodrigues)."""
    f = real()

    @ti.func
    def rotation(r):
        angle = r.norm()
        R = ti.Matrix.identity(f, 3)
        if angle > 1e-15:
            a = r / angle
            S = ti.Matrix([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]], dt=f)
            R += ti.sin(angle) * S + (1.0 - ti.cos(angle)) * (S @ S)
        return R

    return rotation


def make_grid_distance():
    """ti.func ``grid_distance(grid, p, q) -> (phi, n)`` of a mesh collider (``p``: cell size, grid origin)."""
    f = real()
    corners = [(a, b, c) for a in (0, 1) for b in (0, 1) for c in (0, 1)]

    @ti.func
    def grid_distance(grid: ti.template(), p, q):
        """Trilinear distance and normalised gradient of a mesh collider's grid at local point q.

        Beyond the grid: the value at the nearest grid point plus the distance to the grid box.
        """
        nx, ny, nz = ti.static(grid.shape)
        u = (q - ti.Vector([p[1], p[2], p[3]])) / p[0]
        uc = ti.min(ti.max(u, 0.0), ti.Vector([nx - 1, ny - 1, nz - 1], dt=f))
        cell = ti.min(ti.cast(ti.floor(uc), ti.i32), ti.Vector([nx - 2, ny - 2, nz - 2]))
        w = uc - ti.cast(cell, f)
        phi = ti.cast(0.0, f)
        g = ti.Vector.zero(f, 3)
        for k in ti.static(range(8)):
            d = ti.static(corners[k])
            value = grid[cell[0] + d[0], cell[1] + d[1], cell[2] + d[2]]
            wx = d[0] * w[0] + (1 - d[0]) * (1.0 - w[0])
            wy = d[1] * w[1] + (1 - d[1]) * (1.0 - w[1])
            wz = d[2] * w[2] + (1 - d[2]) * (1.0 - w[2])
            phi += wx * wy * wz * value
            g += ti.Vector([(2 * d[0] - 1) * wy * wz, (2 * d[1] - 1) * wx * wz, (2 * d[2] - 1) * wx * wy]) * value
        n = ti.Vector([0.0, 1.0, 0.0], dt=f)
        if g.norm() > 1e-12:
            n = g / g.norm()
        return phi + (u - uc).norm() * p[0], n

    return grid_distance


def make_geometry(fields, statics):
    """ti.func ``geometry(ci, r, x, t) -> (phi, n, c)`` of collider ci (a compile-time index), its data in row r."""
    f = real()
    kinds, moving = statics.kinds, statics.moving
    C0, R0, P, CV, CW = fields.col_c0, fields.col_R0, fields.col_p, fields.col_v, fields.col_w
    grids = fields.col_sdf
    rotation = make_rotation()
    grid_distance = make_grid_distance()
    shape_distance = make_shape_distance()

    @ti.func
    def geometry(ci: ti.template(), r, x, t):
        """World signed distance, outward normal and centre of collider ci (row r) at time t."""
        c = C0[r]
        R = R0[r]
        if ti.static(moving[ci]):
            c += CV[r] * t
            R = rotation(CW[r] * t) @ R
        phi = ti.cast(0.0, f)
        n = ti.Vector([0.0, 1.0, 0.0], dt=f)
        # a sphere's orientation changes neither distance nor normal, and a plane's normal is a
        # column of R: no rotation into the local frame and back for the shapes met most often
        if ti.static(kinds[ci] == SPHERE):
            phi, n = shape_distance(SPHERE, P[r], x - c)
        elif ti.static(kinds[ci] == PLANE):
            n = ti.Vector([R[0, 1], R[1, 1], R[2, 1]])
            phi = n.dot(x - c)
        else:
            q = R.transpose() @ (x - c)
            if ti.static(kinds[ci] == MESH):
                phi, n = grid_distance(ti.static(grids[ci]), P[r], q)
            else:
                phi, n = shape_distance(kinds[ci], P[r], q)
            n = R @ n
        return phi, n, c

    return geometry


def _make_force(fields, statics, geometry, row):
    """:attr:`Contact.force` over the penalty colliders."""
    f = real()
    penalty, moving, damped, friction = statics.penalty, statics.moving, statics.damped, statics.friction
    CV, CW, K, CC, MU = fields.col_v, fields.col_w, fields.col_k, fields.col_c, fields.col_mu
    radius = fields.node_radius

    @ti.func
    def contact_force(i, x, v, force, inv_m, h, t):
        power = ti.cast(0.0, f)
        pen_max = ti.cast(0.0, f)
        for ci in ti.static(penalty):
            r = row(ci, i)
            phi, n, c = geometry(ci, r, x, t)
            pen = radius[i] - phi
            if pen > 0:
                pen_max = ti.max(pen_max, pen)
                vc = ti.Vector.zero(f, 3)
                if ti.static(moving[ci]):
                    vc = CV[r] + CW[r].cross(x - c)
                vrel = v - vc
                vn = vrel.dot(n)
                fn = K[r] * pen
                if ti.static(damped[ci]):
                    fn -= CC[r] * vn
                if fn > 0:
                    force += fn * n
                    if ti.static(damped[ci]):
                        power += CC[r] * vn * vn
                    if ti.static(friction[ci]):
                        slip = vrel - vn * n
                        trial = v + h * inv_m * force - vc  # relative velocity after this step without friction
                        trial_t = trial - trial.dot(n) * n
                        speed = trial_t.norm()
                        if speed > 0:
                            ft = ti.min(MU[r] * fn, speed / (h * inv_m))
                            force -= ft / speed * trial_t
                            power += ft * slip.norm()
        return force, power, pen_max

    return contact_force


def _make_energy(fields, statics, geometry, row):
    """:attr:`Contact.energy` over the penalty colliders."""
    f = real()
    penalty, K = statics.penalty, fields.col_k

    @ti.func
    def contact_energy(x, rad, t, i):
        e = ti.cast(0.0, f)
        for ci in ti.static(penalty):
            r = row(ci, i)
            phi, n, c = geometry(ci, r, x, t)
            pen = rad - phi
            if pen > 0:
                e += 0.5 * K[r] * pen * pen
        return e

    return contact_energy


def _make_jacobian(fields, statics, geometry, row):
    """:attr:`Contact.jacobian` over the penalty colliders."""
    f = real()
    penalty, moving = statics.penalty, statics.moving
    CV, CW, K, CC = fields.col_v, fields.col_w, fields.col_k, fields.col_c
    radius = fields.node_radius

    @ti.func
    def contact_jacobian(i, x, v, t):
        S = ti.Matrix.zero(f, 3, 3)
        D = ti.Matrix.zero(f, 3, 3)
        for ci in ti.static(penalty):
            r = row(ci, i)
            phi, n, c = geometry(ci, r, x, t)
            pen = radius[i] - phi
            if pen > 0:
                vc = ti.Vector.zero(f, 3)
                if ti.static(moving[ci]):
                    vc = CV[r] + CW[r].cross(x - c)
                vn = (v - vc).dot(n)
                if K[r] * pen - CC[r] * vn > 0:
                    nn = n.outer_product(n)
                    S += K[r] * nn
                    D += CC[r] * nn
        return S, D

    return contact_jacobian


def _make_respond(fields, statics, geometry, row, per_copy: bool):
    """:attr:`Contact.respond` over the impulse and projection colliders (restitution, Baumgarte rate and
    slop compiled in, or with ``per_copy`` read from ``fields.col_ebs``)."""
    f = real()
    responding, projecting, e_beta_slop = statics.responding, statics.projecting, statics.e_beta_slop
    moving, friction = statics.moving, statics.friction
    CV, CW, MU = fields.col_v, fields.col_w, fields.col_mu
    radius = fields.node_radius
    target_of = _make_target(fields, e_beta_slop, per_copy)

    @ti.func
    def respond(i, x, v, t):
        pen_max = ti.cast(0.0, f)
        for ci in ti.static(responding):
            r = row(ci, i)
            phi, n, c = geometry(ci, r, x, t)
            pen = radius[i] - phi
            if pen > 0:
                pen_max = ti.max(pen_max, pen)
                if ti.static(projecting[ci]):
                    x += pen * n
                else:
                    vc = ti.Vector.zero(f, 3)
                    if ti.static(moving[ci]):
                        vc = CV[r] + CW[r].cross(x - c)
                    vrel = v - vc
                    vn = vrel.dot(n)
                    target = target_of(ci, r, vn, pen)
                    if vn < target:
                        slip = vrel - vn * n
                        if ti.static(friction[ci]):
                            speed = slip.norm()
                            if speed > 0:
                                slip *= ti.max(0.0, 1.0 - MU[r] * (target - vn) / speed)
                        v = vc + target * n + slip
        return x, v, pen_max

    return respond


def _make_target(fields, e_beta_slop, per_copy: bool):
    """ti.func ``target(ci, r, vn, pen)``: the normal velocity an impulse collider ci (row r) leaves a node
    at, max(-e min(vn, 0), beta max(pen - slop, 0)); e, beta and slop compiled in, or read per copy."""
    if per_copy:
        EBS = fields.col_ebs

        @ti.func
        def target_of_copy(ci: ti.template(), r, vn, pen):
            ebs = EBS[r]
            return ti.max(-ebs[0] * ti.min(vn, 0.0), ebs[1] * ti.max(pen - ebs[2], 0.0))

        return target_of_copy

    @ti.func
    def target(ci: ti.template(), r, vn, pen):
        e, beta, slop = ti.static(e_beta_slop[ci])
        return ti.max(-e * ti.min(vn, 0.0), beta * ti.max(pen - slop, 0.0))

    return target
