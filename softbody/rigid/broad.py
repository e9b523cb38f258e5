"""Contact generation of a rigid world in one Taichi kernel: broad phase, narrow phase, contact list.

The candidate pairs are fixed when the world is made, in the order the solver sweeps them:
collider-body pairs (by collider, then dynamic body), then body pairs i < j with at least one
dynamic body.  Every step the kernel

1. puts each collider at its pose at time t (c0 + v t, Rot(w t) R0);
2. tests each candidate pair's bounding spheres, fattened by the speculative margin
   ``impulse.margin + (speed_a + speed_b) h`` (speed = |v| + |w| radius), against a plane's
   half space for a plane;
3. runs the narrow phase (:mod:`.narrow`; :mod:`.mesh_contact` for a mesh collider) on the pairs that pass and appends their contacts to
   the world's contact fields (``c_ab``, ``c_in``) with a counter, in pair order and, within a
   pair, in the narrow phase's point order; ``c_key`` gets each point's identity (pair index,
   narrow-phase feature id), so the keys come sorted by pair (what the warm start's search of
   last step's contacts relies on).

The loop is serialized, so the contact list (and so the whole step) repeats bit for bit; it is
an all-pairs loop with a bounding-sphere test, cheap next to the solve up to a few hundred bodies.
The number of contacts found goes to ``n_contacts`` even past the capacity (the rows past it are
not written), so the caller can stop with a clear error.
"""
import taichi as ti

from ..colliders import MESH, PLANE
from .layout import C_DEPTH, C_FRICTION, C_NORMAL, C_POINT, C_RESTITUTION, C_SURFACE_V
from .mesh_contact import make_mesh_collide
from .narrow import make_narrow


def make_generate(wd, f, kind_pairs):
    """Kernel ``generate(t, h, margin0)`` over world ``wd``'s pair and shape fields (see RigidWorld._contact_fields)."""
    narrow = make_narrow(f, kind_pairs)
    collide = narrow.collide
    has_mesh = bool(wd.mesh_ids)
    mesh_collide = make_mesh_collide(f, wd.col_sdf, wd.mesh_ids, narrow) if has_mesh else None
    n_pairs, n_col, cap = wd.n_pairs, wd.n_col, wd.capacity
    x, v, w, R = wd.x, wd.v, wd.w, wd.R
    b_kind, b_p, b_radius = wd.b_kind, wd.b_p, wd.b_radius
    col_c0, col_R0, col_v, col_w, col_c, col_R = wd.col_c0, wd.col_R0, wd.col_v, wd.col_w, wd.col_c, wd.col_R
    pr_a, pr_b, pr_e, pr_mu = wd.pr_a, wd.pr_b, wd.pr_e, wd.pr_mu
    c_ab, c_key, c_in, n_contacts = wd.c_ab, wd.c_key, wd.c_in, wd.n_contacts

    rotation_vector, shape_a = _shape_funcs(wd, f)

    @ti.kernel
    def generate(t: f, h: f, margin0: f):
        ti.loop_config(serialize=True)
        for _ in range(1):
            if ti.static(n_col > 0):
                for ci in range(n_col):
                    col_c[ci] = col_c0[ci] + col_v[ci] * t
                    col_R[ci] = rotation_vector(col_w[ci] * t) @ col_R0[ci]
            n = 0
            for k in range(n_pairs):
                a, b = pr_a[k], pr_b[k]
                ka, pa, ca, Ra, va, wa, rad_a = shape_a(a)
                xb, rad_b = x[b], b_radius[b]
                margin = margin0 + (va.norm() + wa.norm() * rad_a + v[b].norm() + w[b].norm() * rad_b) * h
                near = False
                if ka == PLANE:
                    near = (xb - ca).dot(ti.Vector([Ra[0, 1], Ra[1, 1], Ra[2, 1]], dt=f)) < rad_b + margin
                else:
                    near = (xb - ca).norm() < rad_a + rad_b + margin
                if near:
                    cnt, P, N, D, F = collide(ka, pa, ca, Ra, b_kind[b], b_p[b], xb, R[b], margin)
                    if ti.static(has_mesh):
                        if ka == MESH:  # no pair test above: the collider's distance grid (.mesh_contact)
                            cnt, P, N, D, F = mesh_collide(-1 - a, ca, Ra, pa, b_kind[b], b_p[b], xb, R[b], margin)
                    for m in range(cnt):
                        if n < cap:
                            c_ab[n] = ti.Vector([a, b])
                            c_key[n] = ti.Vector([k, F[m]])
                            p = ti.Vector([P[m, 0], P[m, 1], P[m, 2]], dt=f)
                            vs = ti.Vector.zero(f, 3)
                            if a < 0:  # a collider's surface velocity at the point
                                vs = va + wa.cross(p - ca)
                            for j in ti.static(range(3)):
                                c_in[n][C_POINT + j] = p[j]
                                c_in[n][C_NORMAL + j] = N[m, j]
                                c_in[n][C_SURFACE_V + j] = vs[j]
                            c_in[n][C_DEPTH] = D[m]
                            c_in[n][C_RESTITUTION] = pr_e[k]
                            c_in[n][C_FRICTION] = pr_mu[k]
                        n += 1
            n_contacts[None] = n

    return generate


def _shape_funcs(wd, f):
    """(rotation_vector(r), shape_a(a)) over world ``wd``'s shape fields."""
    n_col, x, v, w, R = wd.n_col, wd.x, wd.v, wd.w, wd.R
    b_kind, b_p, b_radius = wd.b_kind, wd.b_p, wd.b_radius
    col_kind, col_p, col_v, col_w, col_radius, col_c, col_R = (wd.col_kind, wd.col_p, wd.col_v, wd.col_w,
                                                               wd.col_radius, wd.col_c, wd.col_R)

    @ti.func
    def rotation_vector(r):
        """Rodrigues' formula, as colliders.rotation_vector."""
        out = ti.Matrix.identity(f, 3)
        angle = r.norm()
        if angle >= 1e-15:
            k = r / angle
            K = ti.Matrix([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]], dt=f)
            out = out + ti.sin(angle) * K + (1 - ti.cos(angle)) * (K @ K)
        return out

    @ti.func
    def shape_a(a):
        """Kind, parameters, centre, rotation, velocity, angular velocity and bounding radius of a pair's
        first shape: body a, or collider -1 - a."""
        ka = 0
        pa = ti.Vector.zero(f, 4)
        ca = ti.Vector.zero(f, 3)
        Ra = ti.Matrix.identity(f, 3)
        va = ti.Vector.zero(f, 3)
        wa = ti.Vector.zero(f, 3)
        rad_a = ti.cast(0.0, f)
        if a >= 0:
            ka, pa, ca, Ra, va, wa, rad_a = b_kind[a], b_p[a], x[a], R[a], v[a], w[a], b_radius[a]
        else:
            if ti.static(n_col > 0):
                ci = -1 - a
                ka, pa, ca, Ra = col_kind[ci], col_p[ci], col_c[ci], col_R[ci]
                va, wa, rad_a = col_v[ci], col_w[ci], col_radius[ci]
        return ka, pa, ca, Ra, va, wa, rad_a

    return rotation_vector, shape_a
