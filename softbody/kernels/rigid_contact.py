"""Two-way penalty contact between soft nodes and rigid bodies.

Each rigid body is unrolled at compile time with only its own shape's distance code (shared with
the colliders, :func:`.contact.make_shape_distance`).  For node i at x with radius r and body b at
pose (x_b, R_b), velocity v_b and angular velocity w_b:

- penetration d = r - phi(R_b^T (x - x_b)), outward normal n = R_b n_local;
- normal force f_n = max(0, k d - c (v - v_s) . n) with the body's surface velocity
  v_s = v_b + w_b x (x - x_b), and Coulomb friction |f_t| <= mu f_n against the slip, capped as
  for colliders (at the force that stops the slip within the step);
- the node takes F = f_n n + f_t, and the body the reaction -F applied at x, so its torque about
  the centre of mass is (x - x_b) x (-F).

``k``, ``c`` and ``mu`` are the body's ``stiffness``, ``damping`` and ``friction``.  The reaction
is stored per node and body (``RigidWorld.node_force``, ``node_torque``; no atomics); the rigid
world sums it over nodes in index order before its own step.  Both sides see the state at the
start of the step, so node and body take equal and opposite impulses h F and the momentum of
the pair is conserved to round-off (for integrators that evaluate the force once a step:
symplectic and explicit Euler, Verlet; RK4 keeps its last stage's reaction).
"""
import numpy as np
import taichi as ti

from ..runtime import np_real, real
from .contact import make_shape_distance


def make_rigid_contact(fields, world, offset: int = 0):
    """ti.func ``rigid_force(i, x, v, force, inv_m, h) -> (force', power, pen)`` for ``world``'s bodies.

    Adds the rigid bodies' contact and friction forces to the force ``force`` already acting on
    node i at (x, v), records their reactions in ``world.node_force`` / ``node_torque``, and
    returns the damper/friction power and the largest penetration.  ``offset``: the world's first
    node among the fields' (a batch copy's world, :func:`make_copies_rigid_contact`), so that its
    reactions are kept by its own node numbers.
    """
    f = real()
    bodies = world.bodies
    shape_distance = make_shape_distance()
    radius = fields.node_radius
    BX, BV, BW, BR = world.x, world.v, world.w, world.R
    react_f, react_t = world.node_force, world.node_torque
    kinds = [b.kind for b in bodies]
    shapes = [tuple(float(a) for a in b.p) for b in bodies]
    damped = [b.damping > 0 for b in bodies]
    friction = [b.friction > 0 for b in bodies]
    #: per body: penalty stiffness, damping and friction coefficient (fields: no recompile for new values)
    params = ti.Vector.field(3, dtype=f, shape=len(bodies))
    params.from_numpy(np.array([[b.stiffness, b.damping, b.friction] for b in bodies], dtype=np_real()))

    @ti.func
    def rigid_force(i, x, v, force, inv_m, h):
        power = ti.cast(0.0, f)
        pen_max = ti.cast(0.0, f)
        for b in ti.static(range(len(bodies))):
            r = x - BX[b]
            phi, n_local = shape_distance(kinds[b], ti.Vector(shapes[b], dt=f), BR[b].transpose() @ r)
            pen = radius[i] - phi
            push = ti.Vector.zero(f, 3)
            if pen > 0:
                pen_max = ti.max(pen_max, pen)
                n = BR[b] @ n_local
                k, c, mu = params[b][0], params[b][1], params[b][2]
                vs = BV[b] + BW[b].cross(r)
                vrel = v - vs
                vn = vrel.dot(n)
                fn = k * pen
                if ti.static(damped[b]):
                    fn -= c * vn
                if fn > 0:
                    push = fn * n
                    if ti.static(damped[b]):
                        power += c * vn * vn
                    if ti.static(friction[b]):
                        slip = vrel - vn * n
                        trial = v + h * inv_m * (force + push) - vs  # relative velocity after the step, no friction
                        trial_t = trial - trial.dot(n) * n
                        speed = trial_t.norm()
                        if speed > 0:
                            ft = ti.min(mu * fn, speed / (h * inv_m))
                            push -= ft / speed * trial_t
                            power += ft * slip.norm()
            force += push
            react_f[i - offset, b] = -push
            react_t[i - offset, b] = r.cross(-push)
        return force, power, pen_max

    return rigid_force


def make_copies_rigid_contact(fields, worlds, offsets):
    """``rigid_force`` (as :func:`make_rigid_contact`) for a batch whose copy j has its own rigid world
    ``worlds[j]`` over its nodes from ``offsets[j]``: node i meets only the bodies of its copy
    (``fields.node_copy``), with the arithmetic of its run alone."""
    f = real()
    per_copy = [make_rigid_contact(fields, w, o) for w, o in zip(worlds, offsets)]
    node_copy = fields.node_copy

    @ti.func
    def rigid_force(i, x, v, force, inv_m, h):
        power = ti.cast(0.0, f)
        pen = ti.cast(0.0, f)
        j = node_copy[i]
        for q in ti.static(range(len(per_copy))):
            if j == q:
                force, power, pen = per_copy[q](i, x, v, force, inv_m, h)
        return force, power, pen

    return rigid_force
