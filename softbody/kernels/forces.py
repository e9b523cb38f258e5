"""The total force on one node: springs + gravity + contact, as one ti.func."""
import taichi as ti

from ..runtime import real
from .contact import make_contact
from .springs import make_spring_force


def make_node_force(fields, model):
    """ti.func ``(i, x, v, xs, vs, t, h) -> (force, power, pen)`` on free node i at (x, v).

    Neighbours are read from state slots ``xs`` (positions) and ``vs`` (velocities).

    ``power`` is the rate of energy loss in node i's share of dampers and friction, ``pen`` its
    largest collider penetration.  Contact code is compiled only when the scene has colliders.
    """
    f = real()
    spring_force = make_spring_force(fields, model.spring_damped)
    has_contact = bool(model.colliders)
    contact_force = make_contact(fields, model.colliders)[0] if has_contact else None
    g = ti.Vector(list(model.gravity), dt=f)
    inv_m = fields.node_inv_m

    @ti.func
    def node_force(i, x, v, xs, vs, t, h):
        sp = spring_force(i, x, v, xs, vs)
        force = ti.Vector([sp[0], sp[1], sp[2]]) + g / inv_m[i]
        power = sp[3]
        pen = ti.cast(0.0, f)
        if ti.static(has_contact):
            force, p_c, pen = contact_force(i, x, v, force, inv_m[i], h, t)
            power += p_c
        return force, power, pen

    return node_force
