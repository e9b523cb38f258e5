"""The rigid step's solver ti.funcs (:mod:`softbody.rigid.world`): a contact patch's and a joint's
sequential-impulse sweep, the joints' set-up, the velocity sweeps of a step and the position correction."""
from types import SimpleNamespace

import taichi as ti

from .kit import Kit
from .layout import BETA, C_FRICTION, C_NORMAL, C_SURFACE_V, TOLERANCE


def row_funcs(kit: Kit) -> SimpleNamespace:
    """ti.funcs of one contact row, for the sweeps of :func:`solver_funcs`. A contact row k (0: a point's normal
    n; 1, 2, 3 at a patch's first point: its tangents t1, t2 and its twist about n) reads the Jacobians the
    set-up keeps (``c_ja``, ``c_jb``: r x d, n for the twist; ``c_ka``, ``c_kb``: I_w^-1 of them), so the
    relative velocity is d . (v_b - v_a) + (r_b x d) . w_b - (r_a x d) . w_a (d = 0 for the twist), and an
    impulse P changes v by P d / m and w by P I_w^-1 (r x d): the same as v + w x r and I_w^-1 (r x P).
    """
    f, wd = kit.f, kit.world
    c_ja, c_jb, c_ka, c_kb = wd.c_ja, wd.c_jb, wd.c_ka, wd.c_kb
    v, w, inv_m = wd.v, wd.w, wd.inv_m
    c_in, c_mass, c_lam, c_t1, c_t2, c_vs = wd.c_in, wd.c_mass, wd.c_lam, wd.c_t1, wd.c_t2, wd.c_vs

    @ti.func
    def ends(c, a, b, d):
        """(v_a, w_a, 1/m_a, v_b, w_b, 1/m_b) of contact c's bodies as locals (a collider: its surface velocity,
        no spin, no inverse mass; its Jacobians are zero), so a contact's rows work in registers."""
        va = ti.Vector([d[C_SURFACE_V], d[C_SURFACE_V + 1], d[C_SURFACE_V + 2]], dt=f)
        wa, ia = ti.Vector.zero(f, 3), ti.cast(0.0, f)
        if a >= 0:
            va, wa, ia = v[a], w[a], inv_m[a]
        return va, wa, ia, v[b], w[b], inv_m[b]

    @ti.func
    def row(c, k, d, va, wa, ia, vb, wb, ib, target, lam, lo, hi, m):
        """Row k (direction d) of contact c: the relative velocity, the accumulated impulse clamped to
        [lo, hi], the velocities after the change; returns them and the new impulse."""
        rel = (d.dot(vb) + c_jb[c, k].dot(wb)) - (d.dot(va) + c_ja[c, k].dot(wa))
        new = ti.min(ti.max(lam + m * (target - rel), lo), hi)
        P = new - lam
        vb += (ib * P) * d
        wb += P * c_kb[c, k]
        va -= (ia * P) * d
        wa -= P * c_ka[c, k]
        return va, wa, vb, wb, new

    @ti.func
    def friction(c, a, b, cnt, va, wa, ia, vb, wb, ib, load, moment, tol):
        """The friction rows of the patch at contact c of ``cnt`` points (tangents t1, t2 with |lambda_t| <= mu
        ``load``, the twist with |lambda_tw| <= mu ``moment``), after its normal rows; the bodies' velocities
        written back; 1 if a row changed its relative velocity by more than ``tol``."""
        if a < 0:
            va = c_vs[c]
        mu = c_in[c][C_FRICTION]
        m = c_mass[c]
        lam = c_lam[c]
        old = lam
        for k in ti.static(range(1, 3)):
            t = c_t1[c] if k == 1 else c_t2[c]
            va, wa, vb, wb, lam[k] = row(c, k, t, va, wa, ia, vb, wb, ib, 0.0, lam[k], -mu * load, mu * load, m[k])
        if cnt > 1:
            va, wa, vb, wb, lam[3] = row(c, 3, ti.Vector.zero(f, 3), va, wa, ia, vb, wb, ib, 0.0, lam[3], -mu * moment,
                                         mu * moment, m[3])
        c_lam[c] = lam
        v[b], w[b] = vb, wb
        if a >= 0:
            v[a], w[a] = va, wa
        dl = ti.abs(lam - old)  # a row's impulse change / its effective mass: its change of relative velocity
        busy = 0
        if dl[1] > tol * m[1] or dl[2] > tol * m[2] or dl[3] > tol * m[3]:
            busy = 1
        return busy

    return SimpleNamespace(ends=ends, row=row, friction=friction)


def solver_funcs(kit: Kit) -> SimpleNamespace:
    """ti.funcs of one sequential-impulse sweep over the patch at contact c and joint j, made of the contact
    rows of :func:`row_funcs`."""
    f, wd, split = kit.f, kit.world, kit.split
    settings, c_ab, c_in = wd.settings, wd.c_ab, wd.c_in
    c_mass, c_lam, c_target = wd.c_mass, wd.c_lam, wd.c_target
    c_npts, c_rho = wd.c_npts, wd.c_rho
    j_kind, j_idx, j_ra, j_rb, j_n, j_c, j_mass, j_lam = (wd.j_kind, wd.j_idx, wd.j_ra, wd.j_rb, wd.j_n, wd.j_c,
                                                          wd.j_mass, wd.j_lam)
    end_vel, end_push = kit.ends.vel, kit.ends.push
    rows = row_funcs(kit)
    ends, row, friction = rows.ends, rows.row, rows.friction

    @ti.func
    def solve_patch(c, tol):
        """Sweep the patch that starts at contact c (rigid/patch.py): each point's normal row, then the
        patch's tangent rows (|lambda_t| <= mu sum lambda_n) and twist row (|lambda_tw| <= mu sum lambda_n rho);
        1 if a row changed its relative velocity by more than ``tol``."""
        a, b = c_ab[c][0], c_ab[c][1]
        cnt = c_npts[c]
        va, wa, ia, vb, wb, ib = ends(c, a, b, c_in[c])
        big = ti.cast(3.0e38, f)
        busy = 0
        load, moment = ti.cast(0.0, f), ti.cast(0.0, f)  # sum lambda_n, sum lambda_n rho
        for k in range(c, c + cnt):
            d = c_in[k]
            n = ti.Vector([d[C_NORMAL], d[C_NORMAL + 1], d[C_NORMAL + 2]], dt=f)
            if a < 0:
                va = ti.Vector([d[C_SURFACE_V], d[C_SURFACE_V + 1], d[C_SURFACE_V + 2]], dt=f)
            m = c_mass[k][0]
            old = c_lam[k][0]
            va, wa, vb, wb, lam = row(k, 0, n, va, wa, ia, vb, wb, ib, c_target[k], old, 0.0, big, m)
            c_lam[k][0] = lam
            load += lam
            moment += lam * c_rho[k]
            if ti.abs(lam - old) > tol * m:
                busy = 1
        if friction(c, a, b, cnt, va, wa, ia, vb, wb, ib, load, moment, tol) > 0:
            busy = 1
        return busy

    @ti.func
    def solve_joint(j, slot, h, tol):
        """Sweep joint j; 1 if its relative velocity changed by more than ``tol``."""
        ka, kb = j_kind[j][0], j_kind[j][1]
        ia, ib = j_idx[j][0], j_idx[j][1]
        n = j_n[j]
        rel = (end_vel(kb, ib, j_rb[j], slot) - end_vel(ka, ia, j_ra[j], slot)).dot(n)
        target = ti.cast(0.0, f)
        if ti.static(not split):
            target = -settings[BETA] * j_c[j]
        dl = j_mass[j] * (target - rel)
        j_lam[j] += dl
        end_push(kb, ib, j_rb[j], dl * n, slot, h)
        end_push(ka, ia, j_ra[j], -dl * n, slot, h)
        return 1 if ti.abs(target - rel) > tol and j_mass[j] > 0 else 0

    return SimpleNamespace(patch=solve_patch, joint=solve_joint)


def begin_joints_func(kit: Kit):
    """ti.func ``begin_joints(slot)``: each joint's lever arms, direction, error and effective mass."""
    f, nj, wd = kit.f, kit.nj, kit.world
    j_kind, j_idx, j_pa, j_pb, j_ra, j_rb, j_n = wd.j_kind, wd.j_idx, wd.j_pa, wd.j_pb, wd.j_ra, wd.j_rb, wd.j_n
    j_rest, j_c, j_mass, j_lam, j_plam = wd.j_rest, wd.j_c, wd.j_mass, wd.j_lam, wd.j_plam
    end_point, end_term = kit.ends.point, kit.ends.term

    @ti.func
    def begin_joints(slot):
        for j in range(nj):
            pa, ra = end_point(j_kind[j][0], j_idx[j][0], j_pa[j], slot)
            pb, rb = end_point(j_kind[j][1], j_idx[j][1], j_pb[j], slot)
            dd = pb - pa
            length = dd.norm()
            n = ti.Vector([0.0, 1.0, 0.0], dt=f)
            if length > 1e-12:
                n = dd / length
            j_ra[j], j_rb[j], j_n[j] = ra, rb, n
            j_c[j] = length - j_rest[j]
            kk = end_term(j_kind[j][0], j_idx[j][0], ra, n) + end_term(j_kind[j][1], j_idx[j][1], rb, n)
            j_mass[j] = 1.0 / kk if kk > 0 else 0.0
            j_lam[j] = 0.0
            j_plam[j] = 0.0

    return begin_joints


def solve_func(kit: Kit):
    """ti.func ``solve(nc, slot, h)``: at most ``iterations`` sweeps over the contacts, then the joints, ending
    after a sweep that changed no row's relative velocity by more than ``tolerance`` h (``tolerance`` an
    acceleration, so the velocity a step may leave unsettled shrinks with the step); returns the sweeps made."""
    f, nj, n_iterations, settings = kit.f, kit.nj, kit.world.n_iterations, kit.world.settings
    solve_patch, solve_joint, c_npts = kit.solvers.patch, kit.solvers.joint, kit.world.c_npts

    @ti.func
    def solve(nc, slot, h):
        tol = settings[TOLERANCE] * h  # an acceleration: the change of velocity it gives in a step
        sweeps, busy = 0, 1
        while busy > 0 and sweeps < n_iterations[None]:
            busy = 0
            c = 0
            while c < nc:
                busy += solve_patch(c, tol)
                c += c_npts[c]
            if ti.static(nj > 0):
                for j in range(nj):
                    busy += solve_joint(j, slot, h, tol)
            sweeps += 1
        return sweeps

    return solve


def correct_func(kit: Kit):
    """ti.func ``correct(nc, slot, h)``: the split pseudo-velocity sweeps (nothing with ``correction = "velocity"``);
    soft joint nodes move by theirs."""
    f, wd, nj, split, node_joints, X = kit.f, kit.world, kit.nj, kit.split, kit.node_joints, kit.X
    settings, n_iterations = wd.settings, wd.n_iterations
    c_ab, c_in, c_mass, c_ptarget, c_plam = wd.c_ab, wd.c_in, wd.c_mass, wd.c_ptarget, wd.c_plam
    j_kind, j_idx, j_ra, j_rb, j_n, j_c, j_mass, j_plam = (wd.j_kind, wd.j_idx, wd.j_ra, wd.j_rb, wd.j_n, wd.j_c,
                                                           wd.j_mass, wd.j_plam)
    joint_nodes, n_jn, node_vp = wd.joint_nodes, wd.n_joint_nodes, wd.node_vp
    end_pvel, end_ppush = kit.ends.pvel, kit.ends.ppush
    vp, wp, inv_m, c_ja, c_jb, c_ka, c_kb = wd.vp, wd.wp, wd.inv_m, wd.c_ja, wd.c_jb, wd.c_ka, wd.c_kb

    @ti.func
    def row_pvel(c, a, b, n):
        """The normal row's relative pseudo velocity (split correction)."""
        out = n.dot(vp[b]) + c_jb[c, 0].dot(wp[b])
        if a >= 0:
            out -= n.dot(vp[a]) + c_ja[c, 0].dot(wp[a])
        return out

    @ti.func
    def row_ppush(c, a, b, n, P):
        vp[b] += (inv_m[b] * P) * n
        wp[b] += P * c_kb[c, 0]
        if a >= 0:
            vp[a] -= (inv_m[a] * P) * n
            wp[a] -= P * c_ka[c, 0]

    @ti.func
    def correct(nc, slot, h):
        sweeps = 0
        if ti.static(split):
            if ti.static(node_joints):
                for k in range(n_jn):
                    node_vp[joint_nodes[k]] = ti.Vector.zero(f, 3)
            tol = settings[TOLERANCE] * h
            busy = 1
            while busy > 0 and sweeps < n_iterations[None]:
                busy = 0
                sweeps += 1
                for c in range(nc):
                    if c_ptarget[c] > 0:
                        a, b = c_ab[c][0], c_ab[c][1]
                        d = c_in[c]
                        n = ti.Vector([d[C_NORMAL], d[C_NORMAL + 1], d[C_NORMAL + 2]], dt=f)
                        vn = row_pvel(c, a, b, n)
                        new = ti.max(c_plam[c] + c_mass[c][0] * (c_ptarget[c] - vn), 0.0)
                        row_ppush(c, a, b, n, new - c_plam[c])
                        if ti.abs(new - c_plam[c]) > tol * c_mass[c][0]:
                            busy += 1
                        c_plam[c] = new
                for j in range(nj):
                    ka, kb = j_kind[j][0], j_kind[j][1]
                    ia, ib = j_idx[j][0], j_idx[j][1]
                    n = j_n[j]
                    rel = (end_pvel(kb, ib, j_rb[j]) - end_pvel(ka, ia, j_ra[j])).dot(n)
                    dl = j_mass[j] * (-settings[BETA] * j_c[j] - rel)
                    j_plam[j] += dl
                    end_ppush(kb, ib, j_rb[j], dl * n)
                    end_ppush(ka, ia, j_ra[j], -dl * n)
                    if ti.abs(-settings[BETA] * j_c[j] - rel) > tol and j_mass[j] > 0:
                        busy += 1
            if ti.static(node_joints):
                for k in range(n_jn):
                    i = joint_nodes[k]
                    X[slot, i] += h * node_vp[i]
        return sweeps

    return correct
