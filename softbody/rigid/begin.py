"""The first part of a rigid step, the ti.func ``begin(nc, h)``, in four phases:

1. **set-up** of the ``nc`` generated contacts: lever arms, normal rows, effective masses; the patches
   (:mod:`.patch`) and their friction rows;
2. **collision phase** (only in a scene with some restitution above 0; Guendelman, Bridson and Fedkiw
   2003): sweeps over the body pairs in contact order; a pair with a point that approaches faster
   than ``restitution_threshold`` and touches within the step takes its own restitution impulses
   (target -e v_n at each approaching point, friction by patch, solved over the pair's points
   alone), so the velocities it leaves with meet the next pair in the next test: momentum runs along
   a touching row pair by pair (Newton's cradle).  Sweeps repeat until no pair approaches, at most
   ``collision_iterations`` times; what still approaches then is stopped inelastically below;
3. **external forces**: gravity and the soft nodes' reaction, v += h (g + F / m), w += h I_w^-1 T.
   After the collision phase, so a body resting under gravity never bounces;
4. **contact phase set-up**, inelastic: the target is depth / h for a contact still separated by
   the gap -depth (it may close, not overshoot: a speculative contact), Baumgarte
   beta max(depth - slop, 0) with ``correction = "velocity"``, else 0; then the **warm start**
   from last step's impulses (see :func:`_warm_funcs`).
"""
import taichi as ti

from .layout import (BETA, C_DEPTH, C_FRICTION, C_NORMAL, C_POINT, C_RESTITUTION, C_SURFACE_V, GRAVITY, MATCH_COS,
                     MAX_POINTS, N_BODIES, SLOP, THRESHOLD, WARM, WARM_T)
from .pairs import make_first_of_pair
from .patch import row3


def make_begin(kit):
    """The ti.func ``begin(nc, h)`` of the world behind ``kit`` (world._Kit), called in its step kernel."""
    f, wd = kit.f, kit.world
    settings = wd.settings
    setup, targets = _setup_funcs(kit)
    restitution = kit.restitution
    collisions = _collision_func(kit) if restitution else None
    forces = kit.forces = _force_func(kit)
    soft = kit.soft  # the soft step (rigid/soft.py) takes gravity in each substep
    warm = _warm_funcs(kit)

    group, patch_setup, c_npts = kit.patch.group, kit.patch.setup, wd.c_npts

    @ti.func
    def begin(nc, h):
        for c in range(nc):
            setup(c)
        group(nc)
        for c in range(nc):
            if c_npts[c] > 0:
                patch_setup(c)
        if ti.static(restitution):
            collisions(nc, h)
        if ti.static(not soft):
            forces(h)
        for c in range(nc):
            targets(c, h)
        if settings[WARM] > 0:
            warm(nc)

    return begin



def _setup_funcs(kit):
    """(setup(c), targets(c, h)): contact c's arms, tangents and masses; its contact-phase targets."""
    f, wd, split = kit.f, kit.world, kit.split
    settings, x, c_ab, c_in = wd.settings, wd.x, wd.c_ab, wd.c_in
    c_ra, c_rb, c_mass = wd.c_ra, wd.c_rb, wd.c_mass
    c_lam, c_target, c_ptarget, c_plam = wd.c_lam, wd.c_target, wd.c_ptarget, wd.c_plam
    c_ja, c_jb, c_ka, c_kb, inv_m, Iw = wd.c_ja, wd.c_jb, wd.c_ka, wd.c_kb, wd.inv_m, wd.Iw

    @ti.func
    def setup(c):
        """Contact c's lever arms and normal row (its patch's friction rows: rigid/patch.py)."""
        a, b = c_ab[c][0], c_ab[c][1]
        d = c_in[c]
        p, n = row3(d, C_POINT), row3(d, C_NORMAL)
        ra = ti.Vector.zero(f, 3)
        if a >= 0:
            ra = p - x[a]
        rb = p - x[b]
        c_ra[c], c_rb[c] = ra, rb
        jb = rb.cross(n)  # the row's Jacobians (world._solver_funcs) and effective mass
        kb = Iw[b] @ jb
        kk = inv_m[b] + jb.dot(kb)
        ja = ti.Vector.zero(f, 3)
        ka = ti.Vector.zero(f, 3)
        if a >= 0:
            ja = ra.cross(n)
            ka = Iw[a] @ ja
            kk += inv_m[a] + ja.dot(ka)
        c_ja[c, 0], c_jb[c, 0], c_ka[c, 0], c_kb[c, 0] = ja, jb, ka, kb
        mass = ti.Vector.zero(f, 4)
        if kk > 0:
            mass[0] = 1.0 / kk
        c_mass[c] = mass

    @ti.func
    def targets(c, h):
        depth = c_in[c][C_DEPTH]
        target = ti.cast(0.0, f)
        if depth < 0:
            target = depth / h
        elif ti.static(not split):
            target = settings[BETA] * ti.max(depth - settings[SLOP], 0.0)
        c_target[c] = target
        c_lam[c] = ti.Vector.zero(f, 4)
        c_plam[c] = 0.0
        c_ptarget[c] = settings[BETA] * ti.max(depth - settings[SLOP], 0.0)

    return setup, targets


def _collision_func(kit):
    """collisions(nc, h): the collision phase (module docstring, phase 2)."""
    f, wd, soft = kit.f, kit.world, kit.soft
    settings, c_ab, c_in, c_ra, c_rb, c_key = wd.settings, wd.c_ab, wd.c_in, wd.c_ra, wd.c_rb, wd.c_key
    gravity_approach = _gravity_approach_func(kit) if soft else None
    c_lam, c_target, n_iterations, n_collision = wd.c_lam, wd.c_target, wd.n_iterations, wd.n_collision
    vel, solve_patch, c_npts = kit.body.vel, kit.solvers.patch, wd.c_npts

    @ti.func
    def approach(c):
        """Contact c's normal velocity (b relative to a)."""
        a, b = c_ab[c][0], c_ab[c][1]
        d = c_in[c]
        rel = vel(b, c_rb[c], ti.Vector.zero(f, 3)) - vel(a, c_ra[c], row3(d, C_SURFACE_V))
        return rel.dot(row3(d, C_NORMAL))

    @ti.func
    def impact_target(c, h):
        """-e v_n if contact c hits within the step faster than the threshold (else -1: no impact); the
        inelastic target of the contact phase as the second value."""
        d = c_in[c]
        vn, depth = approach(c), d[C_DEPTH]
        hit = ti.cast(-1.0, f)
        closes = vn * h < depth
        if ti.static(soft):
            closes = (vn + ti.min(gravity_approach(c), 0.0) * h) * h <= depth
        if d[C_RESTITUTION] > 0 and vn < -settings[THRESHOLD] and closes:
            hit = -d[C_RESTITUTION] * vn
        rest = ti.cast(0.0, f)
        if depth < 0:
            rest = depth / h
        return hit, rest

    @ti.func
    def pair_end(c, nc):
        """One past the last contact of contact c's pair (a pair's contacts are generated together)."""
        end = c + 1
        while end < nc and c_key[end][0] == c_key[c][0]:
            end += 1
        return end

    @ti.func
    def collide_pair(c, end, h):
        """Restitution impulses of the pair's contacts c..end-1 if one of them hits; 1 if it did."""
        hits = 0
        for k in range(c, end):
            hit, rest = impact_target(k, h)
            if hit >= 0:
                hits += 1
            c_target[k] = ti.max(hit, rest)
            c_lam[k] = ti.Vector.zero(f, 4)
        if hits > 0:
            sweeps = n_iterations[None] if end - c > 1 else 1  # one point: one sweep is exact
            for _it in range(sweeps):
                k = c
                while k < end:
                    solve_patch(k, 0.0)
                    k += c_npts[k]
        return ti.min(hits, 1)

    @ti.func
    def collisions(nc, h):
        busy = 1
        sweep = 0
        while busy > 0 and sweep < n_collision[None]:
            busy = 0
            sweep += 1
            c = 0
            while c < nc:
                end = pair_end(c, nc)
                busy += collide_pair(c, end, h)
                c = end

    return collisions


def _gravity_approach_func(kit):
    """ti.func ``gravity_approach(c)``, for the collision phase of the soft step (:func:`_collision_func`)."""
    f, wd = kit.f, kit.world
    settings, c_ab, c_in, inv_m = wd.settings, wd.c_ab, wd.c_in, wd.inv_m

    @ti.func
    def gravity_approach(c):
        """The relative acceleration gravity gives contact c's bodies along its normal: the soft step moves the
        bodies in its substeps, gravity included, and a contact that closes there would stop inelastically, so
        what gravity can add to the approach within the step counts (rigid/soft.py)."""
        a, b = c_ab[c][0], c_ab[c][1]
        d = c_in[c]
        g = ti.Vector([settings[GRAVITY], settings[GRAVITY + 1], settings[GRAVITY + 2]], dt=f)
        gn = ti.cast(0.0, f)
        if inv_m[b] > 0:
            gn += g.dot(row3(d, C_NORMAL))
        if a >= 0:
            if inv_m[a] > 0:
                gn -= g.dot(row3(d, C_NORMAL))
        return gn

    return gravity_approach


def _force_func(kit):
    """forces(h): gravity and the soft nodes' reaction on every dynamic body; pseudo velocities zeroed."""
    f, wd, counts, n_nodes, coupled = kit.f, kit.world, kit.counts, kit.n_nodes, kit.coupled
    settings, v, w, vp, wp, Iw, inv_m = wd.settings, wd.v, wd.w, wd.vp, wd.wp, wd.Iw, wd.inv_m
    node_force, node_torque, s_state, sleeping = wd.node_force, wd.node_torque, wd.s_state, kit.sleep is not None

    @ti.func
    def forces(h):
        for b in range(counts[N_BODIES]):
            vp[b] = ti.Vector.zero(f, 3)
            wp[b] = ti.Vector.zero(f, 3)
            moves = inv_m[b] > 0
            if ti.static(sleeping):
                moves = moves and s_state[b] == 0  # asleep: no gravity (rigid/sleep.py)
            if moves:
                force = ti.Vector.zero(f, 3)
                torque = ti.Vector.zero(f, 3)
                if ti.static(coupled):
                    for i in range(n_nodes):
                        force += node_force[i, b]
                        torque += node_torque[i, b]
                g = ti.Vector([settings[GRAVITY], settings[GRAVITY + 1], settings[GRAVITY + 2]], dt=f)
                v[b] += h * (g + inv_m[b] * force)
                w[b] += h * (Iw[b] @ torque)

    return forces


def _match_funcs(kit):
    """(by_key(c, n_o), nearest(c, n_o)): the old contact (of n_o) that contact c takes over, or -1:
    the one of the same (pair, feature) key, or the nearest of the pair with a like normal; unused ones only."""
    f, wd = kit.f, kit.world
    c_in, c_key, o_key, o_geo, o_used = wd.c_in, wd.c_key, wd.o_key, wd.o_geo, wd.o_used
    first_of_pair = make_first_of_pair(o_key)

    @ti.func
    def by_key(c, n_o):
        key = c_key[c]
        lo = first_of_pair(key[0], n_o)
        found = -1
        for i in range(lo, ti.min(lo + MAX_POINTS, n_o)):
            if found < 0 and o_used[i] == 0 and o_key[i][0] == key[0] and o_key[i][1] == key[1]:
                found = i
        return found

    @ti.func
    def nearest(c, n_o):
        key = c_key[c]
        lo = first_of_pair(key[0], n_o)
        d = c_in[c]
        p, n = row3(d, C_POINT), row3(d, C_NORMAL)
        found = -1
        best = ti.cast(0.0, f)
        for i in range(lo, ti.min(lo + MAX_POINTS, n_o)):
            g = o_geo[i]
            if o_used[i] == 0 and o_key[i][0] == key[0]:
                dist = (p - ti.Vector([g[0], g[1], g[2]], dt=f)).norm()
                alike = n.dot(ti.Vector([g[3], g[4], g[5]], dt=f)) > MATCH_COS
                if alike and (found < 0 or dist < best):
                    found = i
                    best = dist
        return found

    return by_key, nearest


def _warm_funcs(kit):
    """warm(nc): the warm start.

    A contact that was there last step starts from its normal impulse, scaled by ``impulse.warm_start``;
    its share of its patch's friction (kept as a world vector, rigid/patch.py) is scaled further by
    ``impulse.warm_friction`` and summed over the new patch's points into a force at its centre, on this
    step's tangents, and a twist, each clamped to its limit.  It is the old contact of the same (pair,
    feature); failing that, the nearest one left of the pair whose normal is alike (a point clipped
    on flush faces, whose lines change, and whose place may jump along an edge as the faces shift by
    round-off); each old one at most once.
    """
    wd = kit.world
    c_src, o_used, n_old, c_npts = wd.c_src, wd.o_used, wd.n_old, wd.c_npts
    by_key, nearest = _match_funcs(kit)
    apply = _apply_func(kit)

    @ti.func
    def warm(nc):
        n_o = n_old[None]
        for i in range(n_o):
            o_used[i] = 0
        for c in range(nc):
            found = by_key(c, n_o)
            if found >= 0:
                o_used[found] = 1
            c_src[c] = found
        for c in range(nc):
            if c_src[c] < 0:
                found = nearest(c, n_o)
                if found >= 0:
                    o_used[found] = 1
                c_src[c] = found
        for c in range(nc):
            if c_npts[c] > 0:
                apply(c)

    return warm


def _apply_func(kit):
    """apply(c): the warm start of one patch, for :func:`_warm_funcs`."""
    f, wd = kit.f, kit.world
    settings, c_ab, c_in, c_ra, c_rb, c_t1, c_t2, c_lam = (wd.settings, wd.c_ab, wd.c_in, wd.c_ra, wd.c_rb, wd.c_t1,
                                                            wd.c_t2, wd.c_lam)
    c_src, o_lam = wd.c_src, wd.o_lam
    x, w, c_npts, c_rho, c_pc, c_ka, c_kb = wd.x, wd.w, wd.c_npts, wd.c_rho, wd.c_pc, wd.c_ka, wd.c_kb
    push, gather = kit.body.push, kit.patch.gather

    @ti.func
    def apply(c):
        """The warm start of the patch that starts at contact c: each point's normal impulse, the friction
        its points kept (summed into a force at the centre and a twist) on this step's rows, within the limits."""
        a, b = c_ab[c][0], c_ab[c][1]
        cnt = c_npts[c]
        Pt, twist = ti.Vector.zero(f, 3), ti.cast(0.0, f)
        load, moment = ti.cast(0.0, f), ti.cast(0.0, f)
        for k in range(c, c + cnt):
            src = c_src[k]
            if src >= 0:
                old = o_lam[src]
                ln = settings[WARM] * ti.max(old[0], 0.0)
                c_lam[k][0] = ln
                load += ln
                moment += ln * c_rho[k]
                Pk = settings[WARM] * settings[WARM_T] * ti.Vector([old[1], old[2], old[3]], dt=f)
                Pt += Pk
                twist += gather(c, Pk, k)
                P = ln * row3(c_in[k], C_NORMAL)
                push(b, c_rb[k], P)
                push(a, c_ra[k], -P)
        mu = c_in[c][C_FRICTION]
        limit = mu * load
        l1 = ti.min(ti.max(Pt.dot(c_t1[c]), -limit), limit)
        l2 = ti.min(ti.max(Pt.dot(c_t2[c]), -limit), limit)
        lt = ti.cast(0.0, f)
        if cnt > 1:
            lt = ti.min(ti.max(twist, -mu * moment), mu * moment)
        c_lam[c][1], c_lam[c][2], c_lam[c][3] = l1, l2, lt
        pc = c_pc[c]
        rb = pc - x[b]
        ra = ti.Vector.zero(f, 3)
        if a >= 0:
            ra = pc - x[a]
        P = l1 * c_t1[c] + l2 * c_t2[c]
        push(b, rb, P)
        push(a, ra, -P)
        w[b] += lt * c_kb[c, 3]  # b is always a body (a collider is always a)
        if a >= 0:
            w[a] -= lt * c_ka[c, 3]

    return apply
