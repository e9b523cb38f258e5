"""The total force on one node: springs + gravity + contact.

Forces come in two passes (see ``springs``): ``forces.spring_pass(xs, vs)`` evaluates every
spring at the chosen state slots, then ``forces.node_force(i, x, v, t, h)`` adds node i's share
to gravity and contact.  An integrator runs a spring pass before every force evaluation.
"""
import taichi as ti

from ..runtime import real
from .contact import make_contact
from .springs import make_springs


class Forces:
    """``spring_pass`` (a pass factory) and ``node_force`` (a ti.func) for one model.

    ``node_force(i, x, v, t, h) -> (force, power, pen)`` on free node i at (x, v): ``power`` is
    the rate of energy loss in node i's share of dampers and friction, ``pen`` its largest
    collider penetration.  Contact code is compiled only when the scene has colliders.
    """

    def __init__(self, fields, model):
        f = real()
        self.spring_pass, spring_sum = make_springs(fields, model.spring_damped)
        self.n_springs = model.n_springs
        has_contact = bool(model.colliders)
        contact_force = make_contact(fields, model.colliders)[0] if has_contact else None
        g = ti.Vector(list(model.gravity), dt=f)
        inv_m = fields.node_inv_m

        @ti.func
        def node_force(i, x, v, t, h):
            sp = spring_sum(i)
            force = ti.Vector([sp[0], sp[1], sp[2]]) + g / inv_m[i]
            power = sp[3]
            pen = ti.cast(0.0, f)
            if ti.static(has_contact):
                force, p_c, pen = contact_force(i, x, v, force, inv_m[i], h, t)
                power += p_c
            return force, power, pen

        self.node_force = node_force
