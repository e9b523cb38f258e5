"""The rigid world's kernels (:mod:`softbody.rigid.world`): the step kernel, which generates a step's contacts
and solves them for every step up to the next sample, its finish (integration and the state snapshot) and the
export of the snapshot."""
import taichi as ti

from .kit import Kit
from .layout import CAPACITY, C_NORMAL, C_POINT, N_BODIES, S_Q, S_R, S_V, S_W, S_X


def export_kernels(kit: Kit):
    """(export, export_all): the ti.func writing R, I_w and the state snapshot (STATE_COLUMNS) of every
    body, and a kernel that runs only it."""
    counts, x, v, w, q, R = kit.counts, kit.world.x, kit.world.v, kit.world.w, kit.world.q, kit.world.R
    orient = kit.body.orient

    @ti.func
    def export(out: ti.types.ndarray()):
        for b in range(counts[N_BODIES]):
            orient(b)
            for k in ti.static(range(3)):
                out[b, S_X + k] = x[b][k]
                out[b, S_V + k] = v[b][k]
                out[b, S_W + k] = w[b][k]
                for m in ti.static(range(3)):
                    out[b, S_R + 3 * k + m] = R[b][k, m]
            for k in ti.static(range(4)):
                out[b, S_Q + k] = q[b][k]

    @ti.kernel
    def export_all(out: ti.types.ndarray()):
        ti.loop_config(serialize=True)
        for _ in range(1):
            export(out)

    return export, export_all


def finish_func(kit: Kit, export):
    """ti.func ``finish(nc, h, out, last)``: keep the ``nc`` contacts' keys and impulses for the next step's warm
    start, integrate the pose, carry the angular momentum round, export the state (``last``: the launch's
    last step; R and I_w of a moving body are set here every step); the pose ti.func ``move`` it is made of goes
    on ``kit`` (the soft step's substeps move the bodies themselves)."""
    f, counts, wd = kit.f, kit.counts, kit.world
    x, v, w, q, vp, wp, R, Iw, inv_m, I = wd.x, wd.v, wd.w, wd.q, wd.vp, wd.wp, wd.R, wd.Iw, wd.inv_m, wd.I
    c_key, c_in, c_lam, c_t1, c_t2, c_npts = wd.c_key, wd.c_in, wd.c_lam, wd.c_t1, wd.c_t2, wd.c_npts
    spread, share = kit.patch.spread, kit.patch.share
    o_key, o_lam, o_geo, n_old, c_man, o_man = wd.o_key, wd.o_lam, wd.o_geo, wd.n_old, wd.c_man, wd.o_man
    orient, sleep, s_state = kit.body.orient, kit.sleep, wd.s_state
    sleeping = sleep is not None

    @ti.func
    def move(b, h, dv, dw):
        """Body b's pose over h at velocities v + dv, w + dw; w then keeps b's angular momentum as it turns."""
        x[b] += h * (v[b] + dv)
        Rb = R[b]
        L = Rb @ (I[b] * (Rb.transpose() @ w[b]))
        rot = h * (w[b] + dw)
        angle = rot.norm()
        if angle > 1e-15:
            s = ti.sin(0.5 * angle) / angle
            dq = ti.Vector([ti.cos(0.5 * angle), s * rot[0], s * rot[1], s * rot[2]], dt=f)
            qq = q[b]
            qn = ti.Vector([dq[0] * qq[0] - dq[1] * qq[1] - dq[2] * qq[2] - dq[3] * qq[3],
                            dq[0] * qq[1] + dq[1] * qq[0] + dq[2] * qq[3] - dq[3] * qq[2],
                            dq[0] * qq[2] - dq[1] * qq[3] + dq[2] * qq[0] + dq[3] * qq[1],
                            dq[0] * qq[3] + dq[1] * qq[2] - dq[2] * qq[1] + dq[3] * qq[0]], dt=f)
            q[b] = qn.normalized()
            orient(b)
            w[b] = Iw[b] @ L

    kit.move = move
    soft = kit.soft

    @ti.func
    def finish(nc, h, out: ti.types.ndarray(), last):
        for c in range(nc):
            o_key[c] = c_key[c]
            cnt = c_npts[c]
            if cnt > 0:  # each point keeps its share of its patch's friction (rigid/patch.py)
                lam = c_lam[c]
                Pt = lam[1] * c_t1[c] + lam[2] * c_t2[c]
                rr = spread(c)
                for k in range(c, c + cnt):
                    Pk = share(c, k, Pt, lam[3], rr)
                    o_lam[k] = ti.Vector([c_lam[k][0], Pk[0], Pk[1], Pk[2]], dt=f)
            d = c_in[c]
            o_geo[c] = ti.Vector([d[C_POINT], d[C_POINT + 1], d[C_POINT + 2],
                                  d[C_NORMAL], d[C_NORMAL + 1], d[C_NORMAL + 2]], dt=f)
            o_man[c] = c_man[c]
        n_old[None] = nc
        if ti.static(not soft):  # the soft step moved the bodies in its substeps
            for b in range(counts[N_BODIES]):
                moves = inv_m[b] > 0
                if ti.static(sleeping):
                    moves = moves and s_state[b] == 0
                if moves:
                    move(b, h, vp[b], wp[b])
        if ti.static(sleeping):
            sleep.settle(nc, h)
        if last:
            export(out)

    return finish


def step_kernel(kit: Kit, parts, generate):
    """Kernel ``steps(step0, count, h, slot, margin0, out, tally)``: steps step0 .. step0 + count - 1 of size h (t =
    step h in float64, as a Python loop would have it), each one contact generation (``generate``, the
    ti.func of broad.make_generate; None: no pair to test) and then a step over the contacts it left in the
    contact fields (``parts``: the ti.funcs begin, begin_joints, solve, correct and finish, in turn), their
    number taken from ``n_contacts`` (at most the capacity, ``counts[CAPACITY]``) and tallied in the host array
    ``tally`` (sum, most; and the first count past the capacity, with its time in ``over_t``).  One launch for
    several steps: a launch costs about as much as a step of a small scene."""
    f, nj, wd = kit.f, kit.nj, kit.world
    n_contacts, over_t, counts, n_substeps = wd.n_contacts, wd.over_t, wd.counts, wd.n_substeps
    begin, begin_joints, solve, correct, finish = parts
    has_pairs = generate is not None
    soft = kit.soft
    substeps = kit.substeps

    @ti.kernel
    def steps(step0: ti.i32, count: ti.i32, h64: ti.f64, slot: ti.i32, margin0: f, out: ti.types.ndarray(),
              tally: ti.types.ndarray(dtype=ti.i64, ndim=1)):
        ti.loop_config(serialize=True)
        for s in range(count):
            t = ti.cast(step0 + s, ti.f64) * h64
            h = ti.cast(h64, f)
            if ti.static(has_pairs):
                generate(ti.cast(t, f), h, margin0, 1)
            found, cap = n_contacts[None], counts[CAPACITY]
            nc = ti.min(found, cap)
            tally[0] += nc
            tally[1] = ti.max(tally[1], nc)
            if found > cap and tally[2] == 0:
                tally[2] = found
                over_t[None] = t
            begin(nc, h)
            if ti.static(nj > 0):
                begin_joints(slot)
            if ti.static(soft):
                tally[3] += substeps(nc, h, n_substeps[None])
            else:
                tally[3] += solve(nc, slot, h)
                tally[4] += correct(nc, slot, h)
            finish(nc, h, out, s == count - 1)

    return steps
