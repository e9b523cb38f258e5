"""A batch's copies as the lanes of vectors: L copies of one topology advance in one element's L lanes.

Every per-node and per-spring quantity of a group of L copies is one ``ti.Vector.field(L)`` element, a
lane a copy: ``X[g, slot, i, a]`` holds coordinate a of node i of the group's L copies side by side.  The
passes are those of :mod:`.springs`, :mod:`.forces`, :mod:`.contact` and the symplectic and explicit Euler
steps, each written once more on lane vectors, expression for expression (the same operations in the same
order, each branch a ``ti.select`` of both sides), so every lane's arithmetic is that of its copy run alone,
bit for bit.  Taichi 1.7.4 stores an element's L components side by side with no reload between them, so
LLVM packs them into one AVX2 operation (L = 8 f32 or 4 f64 lanes).

Each lane has its own data (masses, radii, springs' k, c and rest lengths, gravity, colliders' pose,
size, stiffness, damping and friction), its own step size and its own step count a launch: a group runs
as many steps as its busiest lane, and a lane past its own count is masked (its state, pen and dissipated
energy carried over unchanged), so a lane that has finished or diverged costs only masked arithmetic.
All lanes of a group flip buffer slots together.

What lanes cover (:func:`lane_reason` says why a batch cannot use them): the symplectic and explicit
Euler methods, CSR springs, pins, gravity, probes and still penalty colliders that are planes or spheres.
Everything else runs on the batch's copies layout (:mod:`softbody.batch`).
"""
import numpy as np
import taichi as ti

from ..colliders import PLANE, SPHERE
from ..runtime import bucket, np_real, real
from .upload import Filler, fill

#: lanes of a vector register (AVX2: 256 bits) by precision
LANES = {"f32": 8, "f64": 4}
#: a collider's lane columns: centre (3), normal (3, planes), radius (spheres), k, c, mu
C0, NORMAL, RADIUS, K, C, MU = 0, 3, 6, 7, 8, 9
COLUMNS = 10
#: the integrators the lanes run, with whether v is updated before x
METHODS = {"symplectic_euler": True, "explicit_euler": False}


def lane_colliders_reason(colliders):
    """Why the lanes cannot take ``colliders``, or None when they can (still penalty planes and spheres)."""
    for c in colliders:
        if c.kind not in (PLANE, SPHERE) or c.moving or c.response != "penalty":
            return f"collider {c.name!r} (lanes take still penalty planes and spheres)"
    return None


def lane_contact(holder, model, f):
    """The lanes' contact ti.func (:meth:`_Make.contact`) over ``model``'s colliders, their data in ``holder.col``
    ((groups, colliders, COLUMNS) lanes, :func:`collider_rows`) and the nodes' radii in ``holder.radius``."""
    return _Make(holder, model, True, f).contact()


def lane_reason(model, colliders, integrator: str):
    """Why a batch of copies of ``model`` (one copy's model) cannot run on lanes, or None when it can."""
    if integrator not in METHODS:
        return f"the {integrator} method (lanes run symplectic_euler and explicit_euler)"
    if model.rigid_bodies:
        return "rigid bodies"
    return lane_colliders_reason(colliders)


class LaneKernels:
    """The lane fields and kernels of a batch's copies (:class:`softbody.batch.Copy` list ``copies``, each with
    its own model and timing), with the interface of :class:`softbody.batch.BatchKernels`: ``launch(counts)``,
    ``prime()``, ``set_times(times)``, ``energies()``, ``states()``, ``pen()`` and ``probe_samples()``.

    Copies go into groups of L in order of their total steps (the busiest together), so a group's lanes
    have about the same number of steps and little is masked."""

    def __init__(self, copies, precision: str):
        f, fr = real(), np_real()
        L = self.lanes = LANES[precision]
        self.copies = copies
        m0 = copies[0].model
        csr = m0.csr(True)
        self.n, self.s = m0.n_nodes, len(csr.ij)
        order = sorted(range(len(copies)), key=lambda j: -copies[j].timing.total_steps)
        self.groups = [order[a:a + L] for a in range(0, len(order), L)]
        G, N, S = bucket(len(self.groups)), bucket(self.n), bucket(max(self.s, 1))
        E = bucket(max(len(csr.adj_spring), 1))
        n_col = max(len(m0.colliders), 1)
        spf = bucket(max(c.timing.steps_per_frame for c in copies))
        lane = lambda shape, dtype=f: ti.Vector.field(L, dtype=dtype, shape=shape)  # noqa: E731
        self.X, self.V = lane((G, 2, N, 3)), lane((G, 2, N, 3))
        self.inv_m, self.mass, self.radius = lane((G, N)), lane((G, N)), lane((G, N))
        self.pen_max, self.dissipated = lane((G, N)), lane((G, N))
        self.k, self.c, self.rest = lane((G, S)), lane((G, S)), lane((G, S))
        self.spring_f = lane((G, S, 4))
        self.gravity, self.col = lane((G, 3)), lane((G, n_col, COLUMNS))
        self.h, self.steps = lane(G), lane(G, ti.i32)
        # a row a group's probed node (g P + p), a column a step: the bucket of their product, not of each
        self.n_probed = max(len(np.unique(m0.probe_node)), 1)
        self.probe_buf = lane((bucket(len(self.groups) * self.n_probed), spf, 6))
        self.out = lane((G, 5), ti.f64)
        self.group_steps, self.slot = ti.field(ti.i32, shape=G), ti.field(ti.i32, shape=G)
        self.free, self.probe_of = ti.field(ti.i32, shape=N), ti.field(ti.i32, shape=N)
        self.ij, self.spring_of = ti.Vector.field(2, ti.i32, shape=S), ti.field(ti.i32, shape=E)
        self.adj_offset, self.adj_split = ti.field(ti.i32, shape=N + 1), ti.field(ti.i32, shape=N)
        self.counts = ti.field(ti.i32, shape=3)  # groups, nodes, springs
        self._upload(csr, fr)
        self.parity = np.zeros(len(self.groups), np.int32)
        self._launch_fill = Filler([self.steps, self.group_steps])
        make = _Make(self, m0, METHODS[m0.settings.integrator], f)
        self._step, self._energy = make.step(), make.energy()

    # ------------------------------------------------------------------ data
    def _lanes(self, per_copy, rows: int, dtype) -> np.ndarray:
        """(G, rows, ..., L): ``per_copy(j)`` (an array of ``rows`` rows) of every copy in its group's lane; a
        group's empty lanes repeat its first copy (they are masked: they never step)."""
        G, L = self.X.shape[0], self.lanes
        first = np.asarray(per_copy(self.groups[0][0]))
        out = np.zeros((G, rows) + first.shape[1:] + (L,), dtype)
        for g, members in enumerate(self.groups):
            for lane in range(L):
                out[g, :len(first), ..., lane] = per_copy(members[min(lane, len(members) - 1)])
        return out

    def _upload(self, csr, fr) -> None:
        copies, N, S = self.copies, self.X.shape[2], self.k.shape[1]
        models = [c.model for c in copies]
        csrs = [m.csr(True) for m in models]
        x = self._lanes(lambda j: models[j].node_x, N, fr)
        v = self._lanes(lambda j: models[j].node_v, N, fr)
        both = lambda a: np.stack([a, np.zeros_like(a)], axis=1)  # noqa: E731  slot 0 the state, slot 1 zeros
        inv_m = self._lanes(lambda j: np.where(models[j].node_pinned, 0.0, 1.0 / models[j].node_m), N, fr)
        col = self._lanes(lambda j: collider_rows(models[j].colliders), self.col.shape[1], fr)
        m0 = models[0]
        probed = np.full(N, -1, np.int32)
        slots, self.probe_slot_of = np.unique(m0.probe_node, return_inverse=True)
        probed[slots] = np.arange(len(slots))
        pad = lambda a, rows: np.concatenate([a, np.zeros((rows - len(a),) + a.shape[1:], a.dtype)])  # noqa: E731
        fill([(self.X, both(x)), (self.V, both(v)), (self.inv_m, inv_m),
              (self.mass, self._lanes(lambda j: models[j].node_m, N, fr)),
              (self.radius, self._lanes(lambda j: models[j].node_radius, N, fr)),
              (self.k, self._lanes(lambda j: csrs[j].k, S, fr)), (self.c, self._lanes(lambda j: csrs[j].c, S, fr)),
              (self.rest, self._lanes(lambda j: csrs[j].rest, S, fr)),
              (self.gravity, self._lanes(lambda j: np.asarray(models[j].gravity)[:, None], 3, fr)[:, :, 0]),
              (self.col, col), (self.h, self._lanes(lambda j: [copies[j].timing.dt], 1, fr)[:, 0]),
              (self.free, pad((~m0.node_pinned).astype(np.int32), N)), (self.probe_of, probed),
              (self.ij, pad(csr.ij.astype(np.int32), S)),
              (self.spring_of, pad(csr.adj_spring.astype(np.int32), self.spring_of.shape[0])),
              (self.adj_offset, pad(csr.adj_offset.astype(np.int32), N + 1)),
              (self.adj_split, pad(csr.adj_split.astype(np.int32), N)),
              (self.counts, np.array([len(self.groups), self.n, self.s], np.int32))])

    # ------------------------------------------------------------------ the batch's interface
    def set_times(self, times) -> None:
        """Nothing to do: still colliders do not read the time, and the lanes keep their own slots."""

    def prime(self) -> None:
        """Nothing to do: the Euler methods have no prime pass."""

    def launch(self, counts) -> None:
        """``counts[j]`` steps of copy j, each group as many as its busiest lane."""
        steps = np.zeros(self.steps.shape + (self.lanes,), np.int32)  # empty lanes never step
        for g, members in enumerate(self.groups):
            steps[g, :len(members)] = [counts[j] for j in members]
        busiest = np.zeros(self.group_steps.shape[0], np.int32)
        busiest[:len(self.groups)] = steps[:len(self.groups)].max(axis=1)
        self._launch_fill([steps, busiest])
        self._step()
        self.parity = (self.parity + busiest[:len(self.groups)]) % 2

    def energies(self) -> np.ndarray:
        """(copies, 5) kinetic, gravity, elastic, contact, dissipated of every copy now (J)."""
        self._energy()
        return self._per_copy(self.out.to_numpy(), lambda a, g: a[g])

    def states(self):
        """Per copy (x, v) now, (n, 3) float64 each, in simulation order."""
        X, V, n = self.X.to_numpy(), self.V.to_numpy(), self.n
        xs = self._per_copy(X, lambda a, g: a[g, self.parity[g], :n].astype(np.float64))
        vs = self._per_copy(V, lambda a, g: a[g, self.parity[g], :n].astype(np.float64))
        return list(zip(xs, vs))

    def pen(self):
        """Per copy: the deepest penetration each node has seen (n,)."""
        return self._per_copy(self.pen_max.to_numpy(), lambda a, g: a[g, :self.n])

    def probe_samples(self) -> np.ndarray:
        """(steps, probes, 6) the last launch's probe samples, probes in the batch's order (copy by copy)."""
        P = self.n_probed
        buf = self.probe_buf.to_numpy()  # (groups x probed nodes, steps, 6, L)
        per = self._per_copy(buf, lambda a, g: a[g * P + self.probe_slot_of].swapaxes(0, 1))  # (steps, probes, 6)
        return np.concatenate(per, axis=1)

    def _per_copy(self, a: np.ndarray, take) -> list:
        """``take(a, g)[..., lane]`` of every copy, in the copies' order."""
        out = [None] * len(self.copies)
        for g, members in enumerate(self.groups):
            part = take(a, g)
            for lane, j in enumerate(members):
                out[j] = part[..., lane]
        return out


def collider_rows(colliders) -> np.ndarray:
    """(colliders, COLUMNS) a copy's colliders' lane columns (kernels/contact.py's geometry: a plane's normal
    is the second column of its rotation)."""
    rows = np.zeros((max(len(colliders), 1), COLUMNS))
    for ci, c in enumerate(colliders):
        rows[ci, C0:C0 + 3] = c.c0
        rows[ci, NORMAL:NORMAL + 3] = np.asarray(c.R0)[:, 1]
        rows[ci, RADIUS] = c.p[0]
        rows[ci, K], rows[ci, C], rows[ci, MU] = c.k, c.c, c.mu
    return rows


@ti.func
def as64(a):
    return ti.cast(a, ti.f64)


@ti.func
def _norm(x, y, z):
    """|(x, y, z)| lane by lane as Taichi's ``Vector.norm`` computes it: sqrt((x x + y y) + z z)."""
    return ti.sqrt(x * x + y * y + z * z)


class _Make:
    """The step and energy kernels of a :class:`LaneKernels` (its fields, one copy's model for what is compiled
    in: damping, the colliders' kinds, friction and damping, probes)."""

    def __init__(self, lk: LaneKernels, model, velocity_first: bool, f):
        self.lk, self.f, self.velocity_first = lk, f, velocity_first
        self.damped = bool(model.spring_damped)
        cols = model.colliders
        self.kinds = [c.kind for c in cols]
        self.friction = [c.mu > 0 for c in cols]
        self.col_damped = [c.c > 0 for c in cols]
        self.probes = len(model.probe_node) > 0

    def geometry(self):
        """ti.func ``(ci, g, x, y, z) -> (phi, nx, ny, nz)`` of collider ci (compile-time) of group g's lanes
        (kernels/contact.py's ``geometry`` of a still plane or sphere)."""
        col, kinds, f, L = self.lk.col, self.kinds, self.f, self.lk.lanes

        @ti.func
        def geometry(ci: ti.template(), g, x, y, z):
            qx, qy, qz = x - col[g, ci, C0], y - col[g, ci, C0 + 1], z - col[g, ci, C0 + 2]
            zero = ti.Vector.zero(f, L)
            phi, nx, ny, nz = zero, zero, zero + 1.0, zero
            if ti.static(kinds[ci] == PLANE):
                nx, ny, nz = col[g, ci, NORMAL], col[g, ci, NORMAL + 1], col[g, ci, NORMAL + 2]
                phi = nx * qx + ny * qy + nz * qz
            else:  # a sphere
                r = _norm(qx, qy, qz)
                phi = r - col[g, ci, RADIUS]
                out = r > 1e-12
                nx, ny, nz = ti.select(out, qx / r, nx), ti.select(out, qy / r, ny), ti.select(out, qz / r, nz)
            return phi, nx, ny, nz

        return geometry

    def contact(self):
        """ti.func ``(g, i, x, y, z, vx, vy, vz, fx, fy, fz, inv_m, h) -> (fx, fy, fz, power, pen)``:
        kernels/contact.py's ``contact_force`` on lanes (still colliders: the relative velocity is v)."""
        lk, f, geometry = self.lk, self.f, self.geometry()
        col, radius, L = lk.col, lk.radius, lk.lanes
        n_col, friction, damped = len(self.kinds), self.friction, self.col_damped

        @ti.func
        def contact(g, i, x, y, z, vx, vy, vz, fx, fy, fz, inv_m, h):
            pen_max, power = ti.Vector.zero(f, L), ti.Vector.zero(f, L)
            for ci in ti.static(range(n_col)):
                phi, nx, ny, nz = geometry(ci, g, x, y, z)
                pen = radius[g, i] - phi
                inside = pen > 0
                pen_max = ti.select(inside, ti.max(pen_max, pen), pen_max)
                vn = vx * nx + vy * ny + vz * nz
                fn = col[g, ci, K] * pen
                if ti.static(damped[ci]):
                    fn -= col[g, ci, C] * vn
                push = inside & (fn > 0)
                fx = ti.select(push, fx + fn * nx, fx)
                fy = ti.select(push, fy + fn * ny, fy)
                fz = ti.select(push, fz + fn * nz, fz)
                if ti.static(damped[ci]):
                    power = ti.select(push, power + col[g, ci, C] * vn * vn, power)
                if ti.static(friction[ci]):
                    hm = h * inv_m
                    sx, sy, sz = vx - vn * nx, vy - vn * ny, vz - vn * nz  # the slip
                    tx, ty, tz = vx + hm * fx, vy + hm * fy, vz + hm * fz  # the velocity after the step, no friction
                    tn = tx * nx + ty * ny + tz * nz
                    tx, ty, tz = tx - tn * nx, ty - tn * ny, tz - tn * nz
                    speed = _norm(tx, ty, tz)
                    slide = push & (speed > 0)
                    ft = ti.min(col[g, ci, MU] * fn, speed / hm)
                    fx = ti.select(slide, fx - ft / speed * tx, fx)
                    fy = ti.select(slide, fy - ft / speed * ty, fy)
                    fz = ti.select(slide, fz - ft / speed * tz, fz)
                    power = ti.select(slide, power + ft * _norm(sx, sy, sz), power)
            return fx, fy, fz, power, pen_max

        return contact

    def spring(self):
        """ti.func ``(g, e, src)``: kernels/springs.py's ``spring_pass`` of spring e on group g's lanes."""
        lk, f, L, damped = self.lk, self.f, self.lk.lanes, self.damped
        X, V, F, ij, k, c, rest = lk.X, lk.V, lk.spring_f, lk.ij, lk.k, lk.c, lk.rest

        @ti.func
        def spring(g, e, src):
            a, b = ij[e][0], ij[e][1]
            dx, dy, dz = X[g, src, a, 0] - X[g, src, b, 0], X[g, src, a, 1] - X[g, src, b, 1], X[g, src, a, 2] - X[g, src, b, 2]
            length = _norm(dx, dy, dz)
            ok = length > 1e-12
            ux, uy, uz = dx / length, dy / length, dz / length
            s = k[g, e] * (length - rest[g, e])
            zero = ti.Vector.zero(f, L)
            power = zero
            if ti.static(damped):
                rate = (ux * (V[g, src, a, 0] - V[g, src, b, 0]) + uy * (V[g, src, a, 1] - V[g, src, b, 1])
                        + uz * (V[g, src, a, 2] - V[g, src, b, 2]))
                s += c[g, e] * rate
                power = c[g, e] * rate * rate
            F[g, e, 0] = ti.select(ok, -s * ux, zero)
            F[g, e, 1] = ti.select(ok, -s * uy, zero)
            F[g, e, 2] = ti.select(ok, -s * uz, zero)
            F[g, e, 3] = ti.select(ok, power, zero)

        return spring

    def node(self):
        """ti.func ``(g, i, src, s, act, h)``: the node pass of node i on group g's lanes (``spring_sum``, the
        weight, the contact, the Euler update; lanes not in ``act`` keep their state), and its probe sample."""
        lk, f, L, velocity_first = self.lk, self.f, self.lk.lanes, self.velocity_first
        X, V, F = lk.X, lk.V, lk.spring_f
        off, split, spring_of, free, probe_of, buf = lk.adj_offset, lk.adj_split, lk.spring_of, lk.free, lk.probe_of, lk.probe_buf
        n_probed = lk.n_probed
        inv_m, mass, grav, pen_max, diss = lk.inv_m, lk.mass, lk.gravity, lk.pen_max, lk.dissipated
        has_contact, probes = bool(self.kinds), self.probes
        contact = self.contact() if has_contact else None

        @ti.func
        def node(g, i, src, s, act, hh):
            x, y, z = X[g, src, i, 0], X[g, src, i, 1], X[g, src, i, 2]
            vx, vy, vz = V[g, src, i, 0], V[g, src, i, 1], V[g, src, i, 2]
            if free[i]:
                zero = ti.Vector.zero(f, L)
                fx, fy, fz, power = zero, zero, zero, zero
                for q in range(off[i], split[i]):  # node i is the second end: the stored force, negated
                    e = spring_of[q]
                    fx, fy, fz, power = fx + -F[g, e, 0], fy + -F[g, e, 1], fz + -F[g, e, 2], power + 0.5 * F[g, e, 3]
                for q in range(split[i], off[i + 1]):  # node i is the first end
                    e = spring_of[q]
                    fx, fy, fz, power = fx + F[g, e, 0], fy + F[g, e, 1], fz + F[g, e, 2], power + 0.5 * F[g, e, 3]
                m = mass[g, i]
                fx, fy, fz = fx + grav[g, 0] * m, fy + grav[g, 1] * m, fz + grav[g, 2] * m
                im = inv_m[g, i]
                if ti.static(has_contact):
                    fx, fy, fz, p_c, pen = contact(g, i, x, y, z, vx, vy, vz, fx, fy, fz, im, hh)
                    power += p_c
                    pen_max[g, i] = ti.select(act, ti.max(pen_max[g, i], ti.max(zero, pen)), pen_max[g, i])
                hm = hh * im
                nx, ny, nz, nvx, nvy, nvz = x, y, z, vx, vy, vz
                if ti.static(velocity_first):
                    nvx, nvy, nvz = vx + hm * fx, vy + hm * fy, vz + hm * fz
                    nx, ny, nz = x + hh * nvx, y + hh * nvy, z + hh * nvz
                else:
                    nx, ny, nz = x + hh * vx, y + hh * vy, z + hh * vz
                    nvx, nvy, nvz = vx + hm * fx, vy + hm * fy, vz + hm * fz
                diss[g, i] = ti.select(act, diss[g, i] + hh * power, diss[g, i])
                x, y, z = ti.select(act, nx, x), ti.select(act, ny, y), ti.select(act, nz, z)
                vx, vy, vz = ti.select(act, nvx, vx), ti.select(act, nvy, vy), ti.select(act, nvz, vz)
            dst = 1 - src
            X[g, dst, i, 0], X[g, dst, i, 1], X[g, dst, i, 2] = x, y, z
            V[g, dst, i, 0], V[g, dst, i, 1], V[g, dst, i, 2] = vx, vy, vz
            if ti.static(probes):
                p = probe_of[i]
                if p >= 0:
                    for a in ti.static(range(3)):
                        buf[g * n_probed + p, s, a] = X[g, dst, i, a]
                        buf[g * n_probed + p, s, 3 + a] = V[g, dst, i, a]

        return node

    def step(self):
        """The kernel advancing every group by its launch's steps: the spring pass (kernels/springs.py's
        ``spring_pass``), then the node pass (``spring_sum``, the weight, the contact, the Euler update)."""
        lk = self.lk
        cnt, h, steps, group_steps, slot = lk.counts, lk.h, lk.steps, lk.group_steps, lk.slot
        spring, node = self.spring(), self.node()

        @ti.kernel
        def step():
            for g in range(cnt[0]):  # groups in parallel; each group's steps as the serial kernel runs them
                for s in range(group_steps[g]):
                    src = (slot[g] + s) % 2
                    act = s < steps[g]
                    hh = h[g]
                    for e in range(cnt[2]):
                        spring(g, e, src)
                    for i in range(cnt[1]):
                        node(g, i, src, s, act, hh)
                slot[g] = (slot[g] + group_steps[g]) % 2

        return step

    def energy(self):
        """The kernel of every lane's energies (kernels/energy.py's sums, in its order, on lanes of f64)."""
        lk, f, L = self.lk, self.f, self.lk.lanes
        X, V, ij, k, rest, free, inv_m = lk.X, lk.V, lk.ij, lk.k, lk.rest, lk.free, lk.inv_m
        grav, diss, col, radius, out, cnt, slot = lk.gravity, lk.dissipated, lk.col, lk.radius, lk.out, lk.counts, lk.slot
        n_col, geometry = len(self.kinds), self.geometry()

        @ti.func
        def contact_energy(g, i, x, y, z):
            e = ti.Vector.zero(f, L)
            for ci in ti.static(range(n_col)):
                phi, nx, ny, nz = geometry(ci, g, x, y, z)
                pen = radius[g, i] - phi
                e = ti.select(pen > 0, e + 0.5 * col[g, ci, K] * pen * pen, e)
            return e

        @ti.kernel
        def energy():
            for g in range(cnt[0]):
                b = slot[g]
                kin, pot, ela = ti.Vector.zero(ti.f64, L), ti.Vector.zero(ti.f64, L), ti.Vector.zero(ti.f64, L)
                con, dis = ti.Vector.zero(ti.f64, L), ti.Vector.zero(ti.f64, L)
                for i in range(cnt[1]):
                    dis += as64(diss[g, i])
                    if free[i]:
                        m = 1.0 / as64(inv_m[g, i])
                        x, y, z = as64(X[g, b, i, 0]), as64(X[g, b, i, 1]), as64(X[g, b, i, 2])
                        vx, vy, vz = as64(V[g, b, i, 0]), as64(V[g, b, i, 1]), as64(V[g, b, i, 2])
                        kin += 0.5 * m * (vx * vx + vy * vy + vz * vz)
                        pot -= m * (as64(grav[g, 0]) * x + as64(grav[g, 1]) * y + as64(grav[g, 2]) * z)
                        if ti.static(n_col > 0):
                            con += as64(contact_energy(g, i, X[g, b, i, 0], X[g, b, i, 1], X[g, b, i, 2]))
                for e in range(cnt[2]):
                    a, c = ij[e][0], ij[e][1]
                    dx, dy, dz = X[g, b, a, 0] - X[g, b, c, 0], X[g, b, a, 1] - X[g, b, c, 1], X[g, b, a, 2] - X[g, b, c, 2]
                    stretch = as64(_norm(dx, dy, dz) - rest[g, e])
                    ela += 0.5 * as64(k[g, e]) * stretch * stretch
                out[g, 0], out[g, 1], out[g, 2], out[g, 3], out[g, 4] = kin, pot, ela, con, dis

        return energy
