"""Contact generation of a rigid world, the first part of its step kernel: broad phase, narrow phase, contact list.

Every step it

1. puts each collider at its pose at time t (c0 + v t, Rot(w t) R0);
2. tests the collider-body pairs (listed, :mod:`.pairs`) and the body pairs i < j with a dynamic
   body: bounding spheres, fattened by the speculative margin
   ``impulse.margin + (speed_a + speed_b) h`` (speed = |v| + |w| radius), against a plane's half
   space for a plane.  Body pairs come from a uniform grid (:func:`_grid_funcs`): cells as wide as the
   largest fattened bounding diameter plus the margin, hashed; body i meets the bodies j > i of the 27
   cells round its own, in increasing j, so a pair is tested as in an all-pairs loop but only pairs
   that may touch are;
3. runs the narrow phase (:mod:`.narrow`; :mod:`.mesh_contact` for a mesh collider) on the pairs that pass, or
   keeps last step's contacts of a box on a box or a plane that has barely moved against it (below), and
   appends their contacts to the world's contact fields (``c_ab``, ``c_in``) with a counter, in pair order
   (collider pairs, then body pairs by i, then j) and, within a pair, in the narrow phase's point order;
   ``c_key`` gets each point's identity (pair key, :mod:`.pairs`; narrow-phase feature id), so the keys come
   sorted by pair (what the warm start's search of last step's contacts relies on).

**Kept manifolds** (``impulse.reuse_distance`` d, the step kernel only): the narrow phase of a box against a
box or a plane stores each contact's two surface points and its normal in the frames of the pair's shapes
(``c_man``), with the pose of b in a's frame then.  While no point of b within its bounding radius r_b has
moved by d in a's frame since (|dx| + r_b |dR|_F < d), the next steps keep those points, carried with the
bodies: normal R_a n_a, point midway between the two surface points, depth their distance along the
normal, the feature ids as they were; past d the narrow phase runs again.  A resting pile so skips
its separating axes and clipping.  ``generate_only`` (RigidWorld.contacts) keeps them only when asked.

The loop is serialized, so the contact list (and so the whole step) repeats bit for bit.  The grid
suits bodies of like size: one much larger body widens every cell (still correct, slower).  The
number of contacts found goes to ``n_contacts`` even past the capacity (the rows past it are not
written), so the caller can stop with a clear error.
"""
from types import SimpleNamespace

import taichi as ti

from ..colliders import BOX, MESH, PLANE
from .layout import (C_DEPTH, C_FRICTION, C_NORMAL, C_POINT, C_RESTITUTION, C_SURFACE_V, CAPACITY, MAX_POINTS,
                     N_BODIES, N_COL_PAIRS, REUSE, TABLE)
from .mesh_contact import make_mesh_collide
from .narrow import make_narrow
from .pairs import make_first_of_pair


def make_generate(wd, f, kind_pairs, sleep=None):
    """Contact generation over world ``wd``'s pair and shape fields (see RigidWorld._contact_fields): ``func``, the
    ti.func ``generate(t, h, margin0)`` that the step kernel runs first (world._step_kernel), and ``kernel``, a
    kernel of it alone (RigidWorld.contacts, for tests and inspection; compiled only when called);
    ``sleep``: the ti.funcs of :mod:`.sleep` when bodies may sleep (None: no code for it)."""
    counts, n_col, bodies = wd.counts, wd.n_col, wd.n_body_pairs > 0
    b_e, b_mu, b_dyn, g_cand, n_contacts = wd.b_e, wd.b_mu, wd.b_dyn, wd.g_cand, wd.n_contacts
    col_c0, col_R0, col_v, col_w, col_c, col_R = wd.col_c0, wd.col_R0, wd.col_v, wd.col_w, wd.col_c, wd.col_R
    pr_a, pr_b, pr_e, pr_mu = wd.pr_a, wd.pr_b, wd.pr_e, wd.pr_mu
    rotation_vector, shape_a = _shape_funcs(wd, f)
    test = _test_func(wd, f, kind_pairs, shape_a)
    grid = _grid_funcs(wd, f)
    sleeping = sleep is not None

    @ti.func
    def one_pass(h, margin0, reuse):
        """One pass over the pairs in sweep order: the contact count, or -1 as soon as a contact wakes a
        sleeping island (generation starts again)."""
        n_cp, nb = counts[N_COL_PAIRS], counts[N_BODIES]  # the true sizes (world.py, "Bucketed fields")
        n, k, i, s, m = 0, 0, -1, 0, 0
        done = False
        while not done:  # one pair a turn (one inlined narrow phase): collider pairs, then the grid's
            a, b, key, go = 0, 0, 0, False
            e, mu = ti.cast(0.0, f), ti.cast(0.0, f)
            if k < n_cp:
                a, b, key, e, mu, go = pr_a[k], pr_b[k], k, pr_e[k], pr_mu[k], True
                k += 1
            else:
                done = True
                if ti.static(bodies):
                    while s >= m and i < nb - 1:
                        i += 1
                        m = grid.neighbours(i)
                        s = 0
                    if s < m:
                        done = False
                        j = g_cand[s]
                        s += 1
                        if b_dyn[i] + b_dyn[j] > 0:
                            a, b, key, e, go = i, j, n_cp + i * nb + j, ti.max(b_e[i], b_e[j]), True
                            mu = ti.cast(ti.sqrt(b_mu[i] * b_mu[j]), f)  # in float64, as the pair's own figure
            if ti.static(sleeping):
                if go:
                    if sleep.skip(a, b):
                        go = False
            if go:
                before = n
                n = test(n, key, a, b, e, mu, h, margin0, reuse)
                if ti.static(sleeping):
                    if n > before:
                        if sleep.touched(a, b) > 0:
                            n = -1
                            done = True
        return n

    @ti.func
    def generate(t, h, margin0, reuse):
        if ti.static(n_col > 0):
            for ci in range(n_col):
                col_c[ci] = col_c0[ci] + col_v[ci] * t
                col_R[ci] = rotation_vector(col_w[ci] * t) @ col_R0[ci]
        if ti.static(bodies):
            grid.build(h, margin0)
        n = -1
        while n < 0:  # once; again from the start after a wake
            if ti.static(bodies):
                grid.rewind()
            n = one_pass(h, margin0, reuse)
        n_contacts[None] = n

    @ti.kernel
    def generate_only(t: f, h: f, margin0: f, reuse: ti.i32):
        ti.loop_config(serialize=True)
        for _ in range(1):
            generate(t, h, margin0, reuse)

    return SimpleNamespace(func=generate, kernel=generate_only)


def _kept_funcs(wd, f):
    """(keep(n, k, a, ca, Ra, b, xb, Rb, rad_b) -> (n', kept), store(n, ca, Ra, xb, Rb)): the kept manifolds of the
    module docstring.  ``keep`` writes pair k's contacts of last step from row n if b has moved less than
    ``impulse.reuse_distance`` against a since they were made (kept: 1), else leaves them (kept: 0); ``store``
    records the frames' points of the contact the narrow phase just wrote in row n."""
    settings, counts, c_ab, c_key, c_in, c_man = wd.settings, wd.counts, wd.c_ab, wd.c_key, wd.c_in, wd.c_man
    o_key, o_man, n_old = wd.o_key, wd.o_man, wd.n_old
    first_of_pair = make_first_of_pair(o_key)

    @ti.func
    def pose(ca, Ra, xb, Rb):
        """b's centre and rotation in a's frame."""
        RaT = Ra.transpose()
        return RaT @ (xb - ca), RaT @ Rb

    @ti.func
    def keep(n, k, a, ca, Ra, b, xb, Rb, rad_b):
        n_o, cap = n_old[None], counts[CAPACITY]
        lo = first_of_pair(k, n_o)
        cnt = 0
        while lo + cnt < n_o and o_key[lo + cnt][0] == k and cnt < MAX_POINTS:
            cnt += 1
        kept = 0
        if cnt > 0:
            ref = o_man[lo]
            dx, dR = pose(ca, Ra, xb, Rb)
            moved = (dx - ti.Vector([ref[9], ref[10], ref[11]], dt=f)).norm()
            turned = ti.cast(0.0, f)
            for r in ti.static(range(3)):
                for s in ti.static(range(3)):
                    turned += (dR[r, s] - ref[12 + 3 * r + s]) ** 2
            if moved + rad_b * ti.sqrt(turned) < settings[REUSE]:
                kept = 1
                for m in range(cnt):
                    if n < cap:
                        g = o_man[lo + m]
                        pa = ca + Ra @ ti.Vector([g[0], g[1], g[2]], dt=f)
                        pb = xb + Rb @ ti.Vector([g[3], g[4], g[5]], dt=f)
                        nn = Ra @ ti.Vector([g[6], g[7], g[8]], dt=f)
                        p = 0.5 * (pa + pb)
                        c_ab[n] = ti.Vector([a, b])
                        c_key[n] = o_key[lo + m]
                        for j in ti.static(range(3)):
                            c_in[n][C_POINT + j] = p[j]
                            c_in[n][C_NORMAL + j] = nn[j]
                        c_in[n][C_DEPTH] = (pa - pb).dot(nn)
                        c_man[n] = g
                    n += 1
        return n, kept

    @ti.func
    def store(n, ca, Ra, xb, Rb):
        d = c_in[n]
        p = ti.Vector([d[C_POINT], d[C_POINT + 1], d[C_POINT + 2]], dt=f)
        nn = ti.Vector([d[C_NORMAL], d[C_NORMAL + 1], d[C_NORMAL + 2]], dt=f)
        half = 0.5 * d[C_DEPTH] * nn
        RaT = Ra.transpose()
        la, lb, na = RaT @ (p + half - ca), Rb.transpose() @ (p - half - xb), RaT @ nn
        dx, dR = pose(ca, Ra, xb, Rb)
        g = c_man[n]
        for j in ti.static(range(3)):
            g[j], g[3 + j], g[6 + j], g[9 + j] = la[j], lb[j], na[j], dx[j]
            for s in ti.static(range(3)):
                g[12 + 3 * j + s] = dR[j, s]
        c_man[n] = g

    return keep, store


def _test_func(wd, f, kind_pairs, shape_a):
    """ti.func ``test(n, k, a, b, e, mu, h, margin0, reuse) -> n'``: pair (a, b) of key k, restitution e and friction
    mu: the bounding test, the narrow phase (or, with ``reuse``, a kept manifold), its contacts appended from row n
    (below the capacity); the next row."""
    narrow = make_narrow(f, kind_pairs)
    collide = narrow.collide
    has_mesh = bool(wd.mesh_ids)
    mesh_collide = make_mesh_collide(f, wd.col_sdf, wd.mesh_ids, narrow) if has_mesh else None
    x, v, w, R, b_kind, b_p, b_radius, counts = wd.x, wd.v, wd.w, wd.R, wd.b_kind, wd.b_p, wd.b_radius, wd.counts
    c_ab, c_key, c_in = wd.c_ab, wd.c_key, wd.c_in
    boxes = any(tuple(sorted(p)) in ((PLANE, BOX), (BOX, BOX)) for p in kind_pairs)  # kept manifolds' kinds
    keep, store = _kept_funcs(wd, f) if boxes else (None, None)

    @ti.func
    def test(n, k, a, b, e, mu, h, margin0, reuse):
        cap = counts[CAPACITY]
        ka, pa, ca, Ra, va, wa, rad_a = shape_a(a)
        xb, rad_b = x[b], b_radius[b]
        margin = margin0 + (va.norm() + wa.norm() * rad_a + v[b].norm() + w[b].norm() * rad_b) * h
        near = False
        if ka == PLANE:
            near = (xb - ca).dot(ti.Vector([Ra[0, 1], Ra[1, 1], Ra[2, 1]], dt=f)) < rad_b + margin
        else:
            near = (xb - ca).norm() < rad_a + rad_b + margin
        kept, keeps, start = 0, False, n
        if ti.static(boxes):
            keeps = b_kind[b] == BOX and (ka == BOX or ka == PLANE)
            if near and keeps and reuse:
                n, kept = keep(n, k, a, ca, Ra, b, xb, R[b], rad_b)
        if near and kept == 0:
            cnt, P, N, D, F = collide(ka, pa, ca, Ra, b_kind[b], b_p[b], xb, R[b], margin)
            if ti.static(has_mesh):
                if ka == MESH:  # no pair test above: the collider's distance grid (.mesh_contact)
                    cnt, P, N, D, F = mesh_collide(-1 - a, ca, Ra, pa, b_kind[b], b_p[b], xb, R[b], margin)
            for m in range(cnt):
                if n < cap:
                    c_ab[n] = ti.Vector([a, b])
                    c_key[n] = ti.Vector([k, F[m]])
                    for j in ti.static(range(3)):
                        c_in[n][C_POINT + j] = P[m, j]
                        c_in[n][C_NORMAL + j] = N[m, j]
                    c_in[n][C_DEPTH] = D[m]
                    if ti.static(boxes):
                        if keeps:
                            store(n, ca, Ra, xb, R[b])
                n += 1
        for m in range(start, ti.min(n, cap)):  # the pair's own figures: e, mu, a collider's surface velocity
            vs = ti.Vector.zero(f, 3)
            if a < 0:
                vs = va + wa.cross(ti.Vector([c_in[m][C_POINT], c_in[m][C_POINT + 1], c_in[m][C_POINT + 2]], dt=f) - ca)
            for j in ti.static(range(3)):
                c_in[m][C_SURFACE_V + j] = vs[j]
            c_in[m][C_RESTITUTION] = e
            c_in[m][C_FRICTION] = mu
        return n

    return test


def _grid_funcs(wd, f):
    """ti.funcs of the broad phase's grid: ``build(h, margin0)`` hashes every body's cell (the cell edge
    is 2 max(bounding radius + speed h) + margin0, so a pair that may touch is in neighbouring cells);
    ``neighbours(i)`` puts the bodies j > i of the 27 cells round body i's in ``g_cand``, increasing,
    and returns their number.  The bodies and the hash table's size T (a power of 2) are the true ones, read from
    ``counts`` (world.py, "Bucketed fields")."""
    counts, x, v, w, b_radius = wd.counts, wd.x, wd.v, wd.w, wd.b_radius
    g_cell, g_start, g_fill, g_list, g_cand, g_seen = wd.g_cell, wd.g_start, wd.g_fill, wd.g_list, wd.g_cand, wd.g_seen

    @ti.func
    def bucket(c, T):
        return (c[0] * 73856093 ^ c[1] * 19349663 ^ c[2] * 83492791) & (T - 1)

    @ti.func
    def build(h, margin0):
        nb, T = counts[N_BODIES], counts[TABLE]
        big = ti.cast(0.0, f)
        for b in range(nb):
            big = ti.max(big, b_radius[b] + (v[b].norm() + w[b].norm() * b_radius[b]) * h)
        edge = (2 * big + margin0) * (1 + 1e-5) + 1e-9
        for k in range(T + 1):
            g_start[k] = 0
        for b in range(nb):
            c = ti.Vector([0, 0, 0])
            for a in ti.static(range(3)):
                c[a] = ti.cast(ti.floor(ti.min(ti.max(x[b][a] / edge, -1e9), 1e9)), ti.i32)
            g_cell[b] = c
            g_start[bucket(c, T) + 1] += 1
        for k in range(T):
            g_start[k + 1] += g_start[k]
            g_fill[k] = g_start[k]
        for b in range(nb):  # bodies by bucket, increasing within one
            k = bucket(g_cell[b], T)
            g_list[g_fill[k]] = b
            g_fill[k] += 1

    @ti.func
    def rewind():
        """Before a pass over the pairs: no body taken yet."""
        for b in range(counts[N_BODIES]):
            g_seen[b] = -1

    @ti.func
    def neighbours(i):
        T = counts[TABLE]
        m = 0
        ci = g_cell[i]
        for d in range(27):
            c = ci + ti.Vector([d % 3 - 1, (d // 3) % 3 - 1, d // 9 - 1])
            k = bucket(c, T)
            for s in range(g_start[k], g_start[k + 1]):
                j = g_list[s]
                if j > i and g_seen[j] != i:  # a bucket two cells share is read once
                    g_seen[j] = i
                    g_cand[m] = j
                    m += 1
        gap = m // 2  # Shell sort: the candidates in increasing order
        while gap > 0:
            for s in range(gap, m):
                j = g_cand[s]
                r = s
                while r >= gap and g_cand[r - gap] > j:
                    g_cand[r] = g_cand[r - gap]
                    r -= gap
                g_cand[r] = j
            gap //= 2
        return m

    return SimpleNamespace(build=build, rewind=rewind, neighbours=neighbours)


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
