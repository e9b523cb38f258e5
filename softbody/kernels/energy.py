"""Energy terms of the current state, for energy.csv (serial loops: deterministic sums)."""
import taichi as ti

from ..runtime import real
from .contact import make_contact
from .fields import COUNT
from .stencil import make_stencil


def make_energy_kernel(fields, model, forces=None):
    """Kernel ``energy(buf, t)`` filling ``out[0:5]`` = kinetic, gravity, elastic, contact, dissipated (J).

    Pinned nodes carry no kinetic or gravitational energy (they never move).  The dissipated
    energy includes what torn and yielding springs gave up (:mod:`.damage`).  Contact is the
    penalty energy 1/2 k d^2 of the colliders and, when ``forces`` (the integrator's
    :class:`~softbody.kernels.forces.Forces`) has node-node or node-triangle contact, of those
    pairs too: the kernel rebuilds the contact grid for the state it is given (the next force
    evaluation rebuilds it again for its own).
    """
    f = real()
    out = ti.field(ti.f64, shape=5)
    X, V, inv_m, r = fields.node_x, fields.node_v, fields.node_inv_m, fields.node_radius
    ij, k, rest, diss = fields.spring_ij, fields.spring_k, fields.spring_rest, fields.node_dissipated
    cnt, NODES, SPRINGS = fields.counts, COUNT["nodes"], COUNT["springs"]  # the true counts, read at run time
    _, stencil_energy, _ = make_stencil(fields, model.spring_damped)
    has_stencil = bool(fields.stencil_groups)
    g = ti.Vector(list(model.gravity), dt=ti.f64)
    has_contact = bool(model.colliders)
    contact_energy = make_contact(fields, model.colliders).energy if has_contact else None
    node_contact = forces is not None and forces.node_contact
    nodes = forces.nodes if node_contact else None
    tri_energy = ti.field(ti.f64, shape=())
    grid = nodes.passes() + forces.tris.passes(energy=tri_energy) if node_contact else []
    grid_funcs, grid_kinds = [p[0] for p in grid], [COUNT[p[1]] for p in grid]
    damage = fields.damage  # springs that tear or yield: the elastic energy they gave up is dissipated
    lost = damage.spring_lost if damage is not None else None
    has_damage = damage is not None

    @ti.kernel
    def energy(buf: ti.i32, t: f):
        for q in range(5):
            out[q] = 0.0
        tri_energy[None] = 0.0
        for p in ti.static(range(len(grid_funcs))):  # the contact grid (and triangle pairs) of buf
            ti.loop_config(serialize=True)
            for i in range(cnt[grid_kinds[p]]):
                grid_funcs[p](i, buf, buf, t, 0.0)
        ti.loop_config(serialize=True)
        for i in range(cnt[NODES]):
            out[4] += ti.cast(diss[i], ti.f64)
            if inv_m[i] > 0:
                m = 1.0 / ti.cast(inv_m[i], ti.f64)
                x = ti.cast(X[buf, i], ti.f64)
                out[0] += 0.5 * m * ti.cast(V[buf, i], ti.f64).norm_sqr()
                out[1] -= m * g.dot(x)
                if ti.static(has_contact):
                    out[3] += ti.cast(contact_energy(X[buf, i], r[i], t, i), ti.f64)
            if ti.static(node_contact):
                out[3] += ti.cast(nodes.contact_energy(i, X[buf, i], buf), ti.f64)
            if ti.static(has_stencil):  # the springs each node starts on a stencil
                out[2] += stencil_energy(i, buf)
        ti.loop_config(serialize=True)
        for e in range(cnt[SPRINGS]):
            a, b = ij[e][0], ij[e][1]
            stretch = ti.cast((X[buf, a] - X[buf, b]).norm() - rest[e], ti.f64)
            out[2] += 0.5 * ti.cast(k[e], ti.f64) * stretch * stretch
            if ti.static(has_damage):
                out[4] += ti.cast(lost[e], ti.f64)
        out[3] += tri_energy[None]

    def evaluate(buf: int, t: float):
        energy(buf, t)
        return out.to_numpy()

    return evaluate
