"""The total force on one node: springs + gravity + air and gas pressure on faces + node-node, node-triangle,
rigid-body and collider contact.

Forces come in passes: ``forces.passes(xs, vs)`` evaluates every spring at the chosen state slots
(and, when a body self-collides, rebuilds the contact grid and adds up the node-triangle pairs), then
``forces.node_force(i, x, v, t, h, sx, sv)`` sums node i's share with gravity and contact (``sx``, ``sv``:
the state slots of the positions and velocities the passes used, where the stencil springs of grid
bodies, :mod:`.stencil`, read node i's neighbours).  An integrator runs ``forces.before_step``
(tearing and plasticity, :mod:`.damage`) first in every step, ``forces.passes`` before every force
evaluation, and ``forces.after_step`` (the impulse and projection colliders) after its last pass.
"""
import taichi as ti

from ..runtime import real
from .contact import make_contact
from .faces import FaceLoads
from .selfcontact import SelfContact
from .springs import make_springs
from .stencil import make_stencil
from .tricontact import TriangleContact, contact_triangles


class Forces:
    """``passes`` (a pass-list factory) and ``node_force`` (a ti.func) for one model.

    ``node_force(i, x, v, t, h, sx, sv) -> (force, power)`` on free node i at (x, v), its
    neighbours read from slots ``sx`` and ``sv`` (those of x and v): ``power`` is the
    rate of energy loss in node i's share of dampers and friction; the deepest penetration
    (colliders, rigid bodies, other nodes) goes into ``node_pen_max[i]`` (only when the scene
    has contact).  Contact code is compiled only when the scene has colliders; rigid-body
    contact (:mod:`.rigid_contact`) only when it has rigid bodies and soft nodes
    (``fields.rigid.coupled``).  ``after_step`` is a list of (pass, kind) for the end of a step:
    the colliders with ``response = "impulse"`` or ``"projection"`` (empty when there are none).
    """

    def __init__(self, fields, model):
        spring_pass, springs_of = make_spring_total(fields, model.spring_damped)
        nodes = SelfContact(fields, model, lists=not len(contact_triangles(model)))
        tris = TriangleContact(fields, model, nodes)
        self_contact = nodes.enabled
        #: the node-node and node-triangle contact (their fields and passes; the energy kernel uses them)
        self.nodes, self.tris = nodes, tris
        #: True when node-node contact is compiled
        self.node_contact = self_contact
        #: air and pressure on surface triangles (kernels/faces.py; ``faces.enabled`` False without any)
        faces = self.faces = FaceLoads(fields, model)
        #: loop sizes of the pass kinds
        self.sizes = {"nodes": model.n_nodes, "springs": fields.n_csr, "cells": nodes.table,
                      "scan": nodes.n_blocks, "checks": nodes.n_checks, "triangles": tris.n_groups, "once": 1,
                      "faces": faces.n_faces}
        fields.set_counts(self.sizes)  # the kernels read them at run time (kernels/fields.py, "Bucketed fields")

        def passes(xs="src", vs="src"):
            """What to run before ``node_force``: the spring pass, the face loads and, if needed, the
            contact grid and pairs."""
            grid = nodes.passes(xs, vs) + tris.passes(xs, vs) if self_contact else []
            return [(spring_pass(xs, vs), "springs")] + faces.passes(xs, vs) + grid

        self.passes = passes
        contact = make_contact(fields, model.colliders, per_copy_colliders(model)) if model.colliders else None
        self.node_force = self._make_node_force(fields, model, springs_of, contact)
        #: passes run at the start of every step, before the integrator's: the springs' tearing and
        #: plastic flow (kernels/damage.py; empty when no spring tears or yields)
        self.before_step = [] if fields.damage is None else [(fields.damage.spring_pass, "springs")]
        self.after_step = self._make_after_step(fields, model, contact)

    def _make_node_force(self, fields, model, springs_of, contact):
        """The ti.func ``node_force`` (class docstring): springs, gravity, face loads, then the contacts."""
        f = real()
        nodes, tris, faces = self.nodes, self.tris, self.faces
        self_contact, tri_contact, loaded = nodes.enabled, tris.enabled, faces.enabled
        has_contact = contact is not None
        rigid = getattr(fields, "rigid", None)
        coupled = rigid is not None and rigid.coupled
        # a world (rigid/world.py) or a batch's copies, each with a world of its own (softbody.batch.CopyWorlds)
        rigid_force = rigid.make_soft_contact(fields) if coupled else None
        weight = make_weight(fields, model)
        inv_m, pen_max = fields.node_inv_m, fields.node_pen_max
        any_contact = self_contact or coupled or has_contact

        @ti.func
        def node_force(i, x, v, t, h, sx, sv):
            sp = springs_of(i, sx, sv)
            force = ti.Vector([sp[0], sp[1], sp[2]]) + weight(i)
            power = sp[3]
            if ti.static(loaded):
                f_a, p_a = faces.node_force(i, v)
                force += f_a
                power += p_a
            pen = ti.cast(0.0, f)
            if ti.static(self_contact):
                f_n, p_n, pen_n = nodes.contact_force(i, x, v, sx, sv)
                force += f_n
                power += p_n
                pen = pen_n
            if ti.static(tri_contact):
                f_t, p_t, pen_t = tris.node_force(i)
                force += f_t
                power += p_t
                pen = ti.max(pen, pen_t)
            if ti.static(coupled):
                force, p_r, pen_r = rigid_force(i, x, v, force, inv_m[i], h)
                power += p_r
                pen = ti.max(pen, pen_r)
            if ti.static(has_contact):  # last: friction is capped using every other force
                force, p_c, pen_c = contact.force(i, x, v, force, inv_m[i], h, t)
                power += p_c
                pen = ti.max(pen, pen_c)
            if ti.static(any_contact):
                pen_max[i] = ti.max(pen_max[i], pen)
            return force, power

        return node_force

    @staticmethod
    def _make_after_step(fields, model, contact):
        """The end-of-step passes: the colliders with ``response = "impulse"`` or ``"projection"``."""
        if not any(c.response != "penalty" for c in model.colliders):
            return []
        X, V, inv_m, pen_max = fields.node_x, fields.node_v, fields.node_inv_m, fields.node_pen_max

        @ti.func
        def respond_pass(i, src, dst, t, h):
            if inv_m[i] > 0:
                x, v, pen = contact.respond(i, X[dst, i], V[dst, i], t + h)
                X[dst, i] = x
                V[dst, i] = v
                pen_max[i] = ti.max(pen_max[i], pen)

        return [(respond_pass, "nodes")]


def make_spring_total(fields, damped: bool):
    """``(spring_pass, springs_of)``: the CSR spring pass and the ti.func ``springs_of(i, sx, sv) ->
    Vector(4)``, node i's spring force and half damper power, stencil springs (neighbours at slots
    ``sx``, ``sv``) then CSR ones; only the paths the fields hold are compiled."""
    f = real()
    spring_pass, spring_sum = make_springs(fields, damped)
    stencil_sum, _, _ = make_stencil(fields, damped)
    has_csr, has_stencil = fields.n_csr > 0, bool(fields.stencil_groups)

    @ti.func
    def springs_of(i, sx, sv):
        sp = ti.Vector.zero(f, 4)
        if ti.static(has_stencil):
            sp = stencil_sum(i, sx, sv)
        if ti.static(has_csr):
            sp += spring_sum(i)
        return sp

    return spring_pass, springs_of


def per_copy_colliders(model) -> bool:
    """True on a batch's joined model whose copies have colliders of their own (:class:`softbody.copies.PerCopy`)."""
    return model.per_copy is not None and model.per_copy.colliders is not None


def make_weight(fields, model):
    """ti.func ``weight(i)``: gravity times node i's mass, the scene's gravity compiled in, or in a batch whose
    copies differ in gravity (:class:`softbody.copies.PerCopy`) that of node i's copy (``fields.copy_g``)."""
    mass = fields.node_m
    if model.per_copy is not None and model.per_copy.gravity is not None:
        G, node_copy = fields.copy_g, fields.node_copy

        @ti.func
        def weight_of_copy(i):
            return G[node_copy[i]] * mass[i]

        return weight_of_copy
    g = ti.Vector(list(model.gravity), dt=real())

    @ti.func
    def weight(i):
        return g * mass[i]

    return weight
