"""The soft step (``[impulse] schedule = "soft_step"``): the contact phase of a rigid step as substeps of soft
contact, after Box2D v3's solver (Catto, "Solver2D", 2024), instead of ``iterations`` sweeps of sequential
impulses and a split position correction.

The step's contacts are generated and set up once (rigid/begin.py: arms, Jacobians, effective masses, patches,
the collision phase of restitution, the warm start from last step's impulses). Then each of ``substeps``
substeps of size hs = h / substeps:

1. gravity: v += hs g (and, after the first, the warm start again: every row's accumulated impulse is
   applied once more, since an accumulated impulse is a substep's);
2. up to ``substep_iterations`` **biased sweeps** (fewer where ``tolerance`` times hs ends them): a
   point's separation is its generated one plus what its bodies moved so far this step,
   s = -depth + n . (dx_b - dx_a) + (r_b x n) . dtheta_b - (r_a x n) . dtheta_a (dx, dtheta: the body's
   displacement and rotation vector since the step began; a collider moves at its surface velocity);
   - a point apart when generated (depth < 0) may close its gap within the step and no more: the
     velocity bound depth / h of the other schedule, in every sweep (bounding it by the substep's s
     instead stopped a fast body within the substeps against the step's speculative normals, and
     Gauss-Seidel left it sliding sideways between two near-parallel ones);
   - one that opened within the step (s > 0) may close again, not overshoot (target -s / hs);
   - a penetration beyond ``slop`` is pushed out at the rate of a spring-damper of ``contact_hertz``
     and ``damping_ratio`` (twice the stiffness against a collider or a fixed body), at most
     ``push_speed``, with the soft row's mass and impulse scales (lambda += s_m m (target - v_n) -
     s_i lambda, clamped to >= 0); within the slop the row is rigid (target 0: soft rows there let a
     tower of boxes sink into itself, load by load);
   then friction by patch as in the other schedule, rigid, |lambda_t| <= mu sum lambda_n;
3. the positions move with the velocities (x += hs v; q by hs w);
4. one **relax sweep**, unbiased (rigid rows), so the push-out of step 2 leaves no velocity behind.

The collision phase of restitution (rigid/begin.py) runs before the substeps, and counts a contact as
closing within the step with what gravity can add to its approach in the step (a contact that closed
within the substeps would stop inelastically, and a bouncing ball would lose its bounce).

The soft spring-damper of a row, with omega = 2 pi hertz and zeta its damping ratio over a substep hs:
a1 = 2 zeta + hs omega, a2 = hs omega a1, a3 = 1 / (1 + a2); bias rate omega / a1, mass scale a2 a3,
impulse scale a3.  The hertz is at most a quarter of the substep rate.

What it leaves out: joints and soft bodies (a scene error: rigid/world.py), ``iterations`` (but the collision
phase's pairs still sweep up to it) and ``correction``.  The README ("Two schedules") gives its figures
against the default schedule; tests/test_rigid_soft.py holds it to the default schedule's known answers.
"""
import math
from types import SimpleNamespace

import taichi as ti

from .layout import (C_DEPTH, C_NORMAL, C_SURFACE_V, N_BODIES, PUSH_SPEED, SLOP, SOFT_HERTZ, SOFT_ZETA,
                     TOLERANCE)
from .patch import row3
from .solve import row_funcs


def soft_funcs(kit) -> SimpleNamespace:
    """SimpleNamespace(substeps): the ti.func ``substeps(nc, h, n)`` of the soft step (module docstring), for
    the step kernel (rigid/step.py); it returns the sweeps made."""
    f, wd, counts, settings = kit.f, kit.world, kit.counts, kit.world.settings
    v, w, inv_m, dx, dth, n_sub_iterations = wd.v, wd.w, wd.inv_m, wd.soft_dx, wd.soft_dth, wd.n_sub_iterations
    forces, move = kit.forces, kit.move
    s_state, sleeping = wd.s_state, kit.sleep is not None
    rows = row_funcs(kit)
    reapply, sweep = _reapply_func(kit, rows), _sweep_func(kit, rows)

    @ti.func
    def integrate(h):
        """Move every awake dynamic body by its velocities over h; add the displacement and rotation to dx, dth."""
        for b in range(counts[N_BODIES]):
            moves = inv_m[b] > 0
            if ti.static(sleeping):
                moves = moves and s_state[b] == 0
            if moves:
                dx[b] += h * v[b]
                dth[b] += h * w[b]
                move(b, h, ti.Vector.zero(f, 3), ti.Vector.zero(f, 3))

    @ti.func
    def substeps(nc, h, n):
        hs = h / n
        tol = settings[TOLERANCE] * hs
        for b in range(counts[N_BODIES]):
            dx[b] = ti.Vector.zero(f, 3)
            dth[b] = ti.Vector.zero(f, 3)
        done = 0
        for i in range(n):
            if i > 0:
                reapply(nc)
            forces(hs)
            busy, sweeps = 1, 0
            while busy > 0 and sweeps < n_sub_iterations[None]:
                busy = sweep(nc, hs, h, i * hs, 1, tol)
                sweeps += 1
            integrate(hs)
            sweep(nc, hs, h, (i + 1) * hs, 0, tol)
            done += sweeps + 1
        return done

    return SimpleNamespace(substeps=substeps)


def _reapply_func(kit, rows):
    """ti.func ``reapply(nc)``: the warm start of a substep after the first, every row's accumulated impulse once
    more (``rows``: solve.row_funcs)."""
    wd, ends = kit.world, rows.ends
    c_ab, c_in, c_lam, c_npts, c_t1, c_t2 = wd.c_ab, wd.c_in, wd.c_lam, wd.c_npts, wd.c_t1, wd.c_t2
    c_ka, c_kb, v, w = wd.c_ka, wd.c_kb, wd.v, wd.w

    @ti.func
    def reapply(nc):
        c = 0
        while c < nc:
            a, b = c_ab[c][0], c_ab[c][1]
            cnt = c_npts[c]
            va, wa, ia, vb, wb, ib = ends(c, a, b, c_in[c])
            for k in range(c, c + cnt):
                n = row3(c_in[k], C_NORMAL)
                P = c_lam[k][0]
                vb += (ib * P) * n
                wb += P * c_kb[k, 0]
                va -= (ia * P) * n
                wa -= P * c_ka[k, 0]
            lam = c_lam[c]
            for r in ti.static(range(1, 3)):
                t = c_t1[c] if r == 1 else c_t2[c]
                vb += (ib * lam[r]) * t
                wb += lam[r] * c_kb[c, r]
                va -= (ia * lam[r]) * t
                wa -= lam[r] * c_ka[c, r]
            wb += lam[3] * c_kb[c, 3]
            wa -= lam[3] * c_ka[c, 3]
            v[b], w[b] = vb, wb
            if a >= 0:
                v[a], w[a] = va, wa
            c += cnt

    return reapply


def _normal_func(kit):
    """ti.func ``normal(k, a, b, va, wa, ia, vb, wb, ib, h, step, elapsed, biased, soft)``: point k's normal row in
    a sweep (module docstring, step 2), its bodies' velocities as locals; returns them, the new impulse and its
    change (``soft``: the row's bias rate, mass and impulse scales)."""
    f, wd = kit.f, kit.world
    settings, c_in, c_mass, c_lam = wd.settings, wd.c_in, wd.c_mass, wd.c_lam
    c_ja, c_jb, c_ka, c_kb, dx, dth = wd.c_ja, wd.c_jb, wd.c_ka, wd.c_kb, wd.soft_dx, wd.soft_dth

    @ti.func
    def separation(k, a, b, elapsed):
        """Point k's separation now: as generated, plus what its bodies (a collider: its surface) moved since."""
        d = c_in[k]
        n = row3(d, C_NORMAL)
        moved = n.dot(dx[b]) + c_jb[k, 0].dot(dth[b])
        if a >= 0:
            moved -= n.dot(dx[a]) + c_ja[k, 0].dot(dth[a])
        else:
            moved -= elapsed * n.dot(row3(d, C_SURFACE_V))
        return moved - d[C_DEPTH]

    @ti.func
    def normal(k, a, b, va, wa, ia, vb, wb, ib, h, step, elapsed, biased, soft):
        d = c_in[k]
        n = row3(d, C_NORMAL)
        s = separation(k, a, b, elapsed)
        target, ms, isc = ti.cast(0.0, f), ti.cast(1.0, f), ti.cast(0.0, f)
        if d[C_DEPTH] < 0:  # apart when generated: it may close its gap within the step, as in the other schedule
            target = d[C_DEPTH] / step
        elif s > 0:
            target = -s / h
        elif biased and s < -settings[SLOP]:
            target = ti.min(soft[0] * (-(s + settings[SLOP])), settings[PUSH_SPEED])
            ms, isc = soft[1], soft[2]
        rel = (n.dot(vb) + c_jb[k, 0].dot(wb)) - (n.dot(va) + c_ja[k, 0].dot(wa))
        old = c_lam[k][0]
        new = ti.max(old + ms * c_mass[k][0] * (target - rel) - isc * old, 0.0)
        P = new - old
        vb += (ib * P) * n
        wb += P * c_kb[k, 0]
        va -= (ia * P) * n
        wa -= P * c_ka[k, 0]
        return va, wa, vb, wb, new, P

    return normal


def _sweep_func(kit, rows):
    """ti.func ``sweep(nc, h, step, elapsed, biased, tol)``: one sweep over the patches, soft normal rows
    (``biased``) or rigid ones (the relax sweep), then the patches' friction and twist rows; ``h`` the substep,
    ``step`` the step, ``elapsed`` the time since the step began (a collider's motion); 1 if a row's impulse
    changed its relative velocity by more than ``tol``."""
    f, wd = kit.f, kit.world
    settings, c_ab, c_in, c_mass, c_lam, c_npts, c_rho = (wd.settings, wd.c_ab, wd.c_in, wd.c_mass, wd.c_lam,
                                                         wd.c_npts, wd.c_rho)
    ends, friction, normal = rows.ends, rows.friction, _normal_func(kit)
    two_pi = 2.0 * math.pi

    @ti.func
    def softness(hertz, h):
        """(bias rate, mass scale, impulse scale) of a spring-damper row at most a quarter of the substep rate."""
        omega = two_pi * ti.min(hertz, 0.25 / h)
        a1 = 2.0 * settings[SOFT_ZETA] + h * omega
        a2 = h * omega * a1
        a3 = 1.0 / (1.0 + a2)
        return ti.Vector([omega / a1, a2 * a3, a3], dt=f)

    @ti.func
    def sweep(nc, h, step, elapsed, biased, tol):
        soft_bodies, soft_fixed = softness(settings[SOFT_HERTZ], h), softness(2.0 * settings[SOFT_HERTZ], h)
        busy = 0
        c = 0
        while c < nc:
            a, b = c_ab[c][0], c_ab[c][1]
            cnt = c_npts[c]
            va, wa, ia, vb, wb, ib = ends(c, a, b, c_in[c])
            soft = soft_bodies
            if ia == 0 or ib == 0:  # against a collider or a fixed body: twice as stiff (Box2D's static softness)
                soft = soft_fixed
            load, moment = ti.cast(0.0, f), ti.cast(0.0, f)
            for k in range(c, c + cnt):
                if a < 0:
                    va = row3(c_in[k], C_SURFACE_V)
                va, wa, vb, wb, new, P = normal(k, a, b, va, wa, ia, vb, wb, ib, h, step, elapsed, biased, soft)
                c_lam[k][0] = new
                if ti.abs(P) > tol * c_mass[k][0]:
                    busy = 1
                load += new
                moment += new * c_rho[k]
            if friction(c, a, b, cnt, va, wa, ia, vb, wb, ib, load, moment, tol) > 0:
                busy = 1
            c += cnt
        return busy

    return sweep
