"""Friction by contact patch: the points of a pair that share a normal are one patch, with one
friction anchor at their centre.

A patch is a run of a pair's points (a pair's points are generated together) whose normals are
alike (within ``MATCH_COS`` of the first one's): a box face on the floor is one patch of four points,
a sphere one of one. Each point keeps its own normal row (lambda_n >= 0); the patch has two tangent
rows at its centre c (t1 along the slip there, t2 = n x t1; |lambda_t| <= mu sum lambda_n) and, with
more than one point, a twist row about the mean normal n (|lambda_tw| <= mu sum lambda_n rho_i, rho_i
a point's distance from c across n: each point's friction at its limit, round the centre).

Three friction rows a patch instead of two a point (eight for a box face) cost less and leave no
impulses the sweeps cannot see: two rows a point over four points are eight unknowns for the three
(net force across n, twist about n) that move the bodies, and what they leave over (points pushing
against each other) changes no velocity, so a carried impulse may drift in it. A patch's three rows
pin it down. Friction is still carried at ``warm_friction`` (0.9): at 1 a tall tower of boxes does
not converge within ``iterations`` sweeps (README, "Rigid bodies").

The first point of a patch holds what the patch has: its point count (``c_npts``; 0 at the others),
centre (``c_pc``), tangents (``c_t1``, ``c_t2``), surface velocity at the centre (``c_vs``; a
collider's), friction rows 1, 2 and twist row 3 in the Jacobian, mass and impulse fields.  Last
step's friction is kept per point (``o_lam``: a world vector, so the warm start of the next step
finds it whatever became of the patch): the patch's impulse shared out, each point its share of the
force and of the twist, so that summed over the points they give the patch's force and twist again.
"""
from types import SimpleNamespace

import taichi as ti

from .layout import C_NORMAL, C_POINT, C_SURFACE_V, MATCH_COS


@ti.func
def row3(d, col: ti.template()):
    """Columns col..col+2 of a contact row as a 3-vector."""
    return ti.Vector([d[col], d[col + 1], d[col + 2]])


def make_patch_funcs(kit):
    """SimpleNamespace(group, frame, setup, spread, share, gather): the patches' ti.funcs of the world behind ``kit``."""
    f, wd = kit.f, kit.world
    c_in, c_key, c_npts, c_pc, c_rho = wd.c_in, wd.c_key, wd.c_npts, wd.c_pc, wd.c_rho
    c_t1, c_t2 = wd.c_t1, wd.c_t2
    frame, setup = _setup_funcs(kit)

    @ti.func
    def group(nc):
        """Mark the patches of the ``nc`` contacts: c_npts[first] = its points, 0 at the others."""
        c = 0
        while c < nc:
            n0 = row3(c_in[c], C_NORMAL)
            end = c + 1
            while end < nc and c_key[end][0] == c_key[c][0] and row3(c_in[end], C_NORMAL).dot(n0) > MATCH_COS:
                c_npts[end] = 0
                end += 1
            c_npts[c] = end - c
            c = end

    @ti.func
    def spread(c):
        """The sum of rho^2 over the points of the patch that starts at c (what :func:`share` divides a twist by)."""
        rr = ti.cast(0.0, f)
        for i in range(c, c + c_npts[c]):
            rr += c_rho[i] * c_rho[i]
        return rr

    @ti.func
    def share(c, k, Pt, twist, rr):
        """Point k's share of the friction of the patch that starts at c (force Pt, twist about n; ``rr`` its
        :func:`spread`, summed once a patch rather than once a point)."""
        cnt = c_npts[c]
        n = c_t1[c].cross(c_t2[c])
        out = Pt / cnt
        if cnt > 1:
            if rr > 0:
                rho = row3(c_in[k], C_POINT) - c_pc[c]
                out += (twist / rr) * n.cross(rho - rho.dot(n) * n)
        return out

    @ti.func
    def gather(c, Pk, k):
        """The twist about the patch's normal of point k's friction Pk (the inverse of :func:`share`)."""
        n = c_t1[c].cross(c_t2[c])
        rho = row3(c_in[k], C_POINT) - c_pc[c]
        return rho.cross(Pk).dot(n)

    return SimpleNamespace(group=group, frame=frame, setup=setup, spread=spread, share=share, gather=gather)


def _setup_funcs(kit):
    """(frame, setup): the ti.funcs that find a patch's centre, mean normal and surface velocity and set up its
    friction rows, for :func:`make_patch_funcs`."""
    f, wd = kit.f, kit.world
    x, Iw, inv_m = wd.x, wd.Iw, wd.inv_m
    c_ab, c_in, c_npts, c_pc, c_vs, c_rho = wd.c_ab, wd.c_in, wd.c_npts, wd.c_pc, wd.c_vs, wd.c_rho
    c_t1, c_t2, c_mass = wd.c_t1, wd.c_t2, wd.c_mass
    c_ja, c_jb, c_ka, c_kb = wd.c_ja, wd.c_jb, wd.c_ka, wd.c_kb
    vel, perpendicular = kit.body.vel, kit.body.perpendicular

    @ti.func
    def frame(c):
        """(centre, mean normal, surface velocity at the centre) of the patch that starts at contact c."""
        cnt = c_npts[c]
        pc, ns, vs = ti.Vector.zero(f, 3), ti.Vector.zero(f, 3), ti.Vector.zero(f, 3)
        for k in range(c, c + cnt):
            d = c_in[k]
            pc += row3(d, C_POINT)
            ns += row3(d, C_NORMAL)
            vs += row3(d, C_SURFACE_V)
        return pc / cnt, ns.normalized(), vs / cnt

    @ti.func
    def setup(c):
        """The friction rows of the patch that starts at contact c (its normal rows are set up per point)."""
        a, b = c_ab[c][0], c_ab[c][1]
        cnt = c_npts[c]
        pc, n, vs = frame(c)
        c_pc[c], c_vs[c] = pc, vs
        ra = ti.Vector.zero(f, 3)
        if a >= 0:
            ra = pc - x[a]
        rb = pc - x[b]
        vrel = vel(b, rb, ti.Vector.zero(f, 3)) - vel(a, ra, vs)
        slip = vrel - vrel.dot(n) * n
        t1 = perpendicular(n)
        if slip.norm() > 1e-9:
            t1 = slip.normalized()
        t2 = n.cross(t1)
        c_t1[c], c_t2[c] = t1, t2
        for k in range(c, c + cnt):
            rho = row3(c_in[k], C_POINT) - pc
            c_rho[k] = (rho - rho.dot(n) * n).norm()
        mass = c_mass[c]
        for k in ti.static(range(1, 4)):  # tangent rows 1, 2 (linear and angular), the twist row 3 (angular only)
            ja, jb = n, n
            if ti.static(k < 3):
                dirk = t1 if k == 1 else t2
                ja, jb = ra.cross(dirk), rb.cross(dirk)
            kb = Iw[b] @ jb
            kk = jb.dot(kb)
            if ti.static(k < 3):
                kk += inv_m[b]
            ka = ti.Vector.zero(f, 3)
            if a >= 0:
                ka = Iw[a] @ ja
                kk += ja.dot(ka)
                if ti.static(k < 3):
                    kk += inv_m[a]
            else:
                ja = ti.Vector.zero(f, 3)
            c_ja[c, k], c_jb[c, k], c_ka[c, k], c_kb[c, k] = ja, jb, ka, kb
            ok = kk > 0
            if ti.static(k == 3):
                ok = ok and cnt > 1  # one point: no twist
            mass[k] = 0.0
            if ok:
                mass[k] = 1.0 / kk
        c_mass[c] = mass

    return frame, setup
