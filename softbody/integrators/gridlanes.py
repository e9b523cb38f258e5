"""A cloth as vector lanes: its rows cut into L bands, band l in lane l, so eight nodes advance in one AVX2 operation.

A cloth body is a lattice of H rows of W nodes whose springs are families along fixed lattice offsets (structural,
shear, bend), each with one k, c and rest length (:mod:`softbody.builders.stencil` finds them).  Here its rows are
cut into L bands of Hb = ceil(H / L) rows; row l Hb + r is row r of band l, and lane l of a
``ti.Vector.field(L)`` element holds band l: element (r, c) holds node (l Hb + r, c) of every band side by side.
A node's neighbour (dr, dc) in the same band is lane l of element (r + dr, c + dc), a whole element read as it is;
across a band's edge it is lane l -+ 1 of a row of the band before or after.  So the element grid has REACH halo
rows above and below (and REACH ghost columns each side): a halo pass at the start of each step copies the
previous band's last rows into the rows above, one lane over, and the next band's first rows into those below,
and the node pass reads every neighbour as a whole element with no branch and no shift (an absent one, beyond
the cloth's rows or columns, is masked), which LLVM packs into 8-wide square roots, divisions and
multiply-adds.

Each node gathers its stencil springs as kernels/stencil.py's ``stencil_sum`` does (each spring evaluated at both
ends with the CSR path's expression, the directions in increasing index offset, an absent spring skipped, the
branches as selects), and the step is symplectic Euler's: so the lanes give kernels/stencil.py's path bit for bit
(stencil.ENABLED), and the CSR path to rounding (the stencil families take their median rest length, within
REST_TOL of every spring's).  The team of threads (:func:`~softbody.integrators.base.team_kernel`) and
:class:`~softbody.integrators.base.Pace` run the lane pass as they run any pass, so serial and parallel agree bit
for bit.  The state lives in the lanes between the calls of :meth:`GridLanes.advance`, which copies it in when the
state was replaced from outside (``primed`` False) and out into the node fields after its steps, so everything
else (frames, energies, checkpoints, the watchdog) reads the node fields as for any integrator.

Taken where it applies (:func:`grid_lanes_plan`): symplectic Euler on a CPU, one cloth body whose every spring is
on a full family (no holes, no border springs of their own k), still penalty planes and spheres as its only
colliders (kernels/lanes.py's contact, the last force as in kernels/forces.py), no rigid bodies, node contact, air,
pressure, tearing or plasticity; and not while the scalar stencil path is asked for (``stencil.ENABLED``, which
the tests compare with the CSR path).  :data:`ENABLED` False turns it off (the benchmark's ``softbody csr`` row).
"""

from typing import NamedTuple, Optional

import numpy as np
import taichi as ti

from ..kernels.lanes import COLUMNS, collider_rows, lane_contact
from ..runtime import bucket, np_real, real
from . import base
from .base import Pace, TEAM_STEPS, team_kernel
from .symplectic_euler import SymplecticEuler

#: True runs a cloth that qualifies (:func:`grid_lanes_plan`) on lanes; False keeps it on the CSR path
ENABLED = True
#: lanes of a vector (AVX2: 8 f32, 4 f64)
LANES = {"f32": 8, "f64": 4}
#: rows and columns of a band's edge whose neighbours may lie outside the element grid (bend springs reach 2)
REACH = 2
#: elements the lane fields hold at least (480 B each in f32): every cloth up to about 256 x 256 shares one
#: compiled set of kernels
MIN_ROWS = 1 << 14


class Plan(NamedTuple):
    """A cloth on lanes: H rows of W nodes, Hb rows a band, and its directions (dr, dc, k, c, rest) in increasing
    index offset dr W + dc."""

    H: int
    W: int
    Hb: int
    dirs: tuple


def grid_lanes_plan(model, integrator_cls, serial: bool) -> Optional[Plan]:
    """The :class:`Plan` of ``model`` on lanes, or None where it does not qualify (module docstring)."""
    from ..builders import stencil

    from ..kernels.lanes import lane_colliders_reason

    s = model.settings
    if (not ENABLED or stencil.ENABLED or integrator_cls is not SymplecticEuler or len(model.bodies) != 1
            or lane_colliders_reason(model.colliders) is not None or model.rigid_bodies or model.joints or model.surface_loads is not None or model.tears or model.yields
            or (model.contact_group >= 0).any() or model.body_contact or s.precision not in LANES):
        return None
    from .. import runtime

    body = model.bodies[0]
    grid = getattr(body, "grid", None)
    if grid is None or grid[2] != 1 or runtime.RUNTIME.config[1] != "cpu" or model.per_copy is not None:
        return None
    W, H = int(grid[0]), int(grid[1])
    L = LANES[s.precision]
    if H < 2 * L or W < 2 * REACH + 1 or not model.n_springs:
        return None
    families = stencil.families_of(grid, model.spring_ij, model.spring_k, model.spring_c, model.spring_rest)
    dirs, covered = [], 0
    for o, k, c, rest, members in families:
        dr = int(round(o / W))
        dc = o - dr * W
        if abs(dc) > REACH or abs(dr) > REACH or len(members) != (W - abs(dc)) * (H - abs(dr)):
            return None  # a family with holes, or reaching further than a band's edge rows
        covered += len(members)
        dirs += [(dr, dc, k, c, rest), (-dr, -dc, k, c, rest)]
    if covered != model.n_springs:
        return None  # springs of their own k, c or rest stay on the CSR path: the whole body does
    dirs.sort(key=lambda d: d[0] * W + d[1])
    return Plan(H, W, -(-H // L), tuple(dirs))


class GridLanes(SymplecticEuler):
    """Symplectic Euler on a cloth's lanes (module docstring); made by :func:`make_integrator` with its plan."""

    plan: Plan = None

    def _build(self, fields, model):
        from ..kernels.forces import Forces
        from ..kernels.upload import fill

        f, fr, p = real(), np_real(), self.plan
        L = self.lanes = LANES[model.settings.precision]
        self.forces = Forces(fields, model)  # the energy kernel's (solver.py); its passes are not run here
        self.pass_list, self.prime_list = [], []
        H, W, Hb = p.H, p.W, p.Hb
        # elements with REACH halo rows and ghost columns each side; a cloth of another size within the bucket
        # compiles nothing
        rows = max(bucket((Hb + 2 * REACH) * (W + 2 * REACH)), MIN_ROWS)
        lane = lambda shape: ti.Vector.field(L, dtype=f, shape=shape)  # noqa: E731
        self.X, self.V = lane((2, 3, rows)), lane((2, 3, rows))
        self.inv_m, self.mass, self.diss = lane(rows), lane(rows), lane(rows)
        self.radius, self.pen = lane((1, rows)), lane(rows)  # the contact's (a group of one: kernels/lanes.py)
        self.col = lane((1, max(len(model.colliders), 1), COLUMNS))
        self.par = ti.Vector.field(3, dtype=f, shape=len(p.dirs))  # each direction's k, c, rest
        self.sizes = ti.field(ti.i32, shape=4)  # H, W, Hb, W + 2 REACH
        probed = np.unique(model.probe_node)
        self.probe_at = ti.Vector.field(2, ti.i32, shape=max(len(probed), 1))  # element, lane of each recording slot
        row, col = probed // W, probed % W
        at = np.stack([(row % Hb + REACH) * (W + 2 * REACH) + col + REACH, row // Hb], axis=1) if len(probed) \
            else np.zeros((1, 2), np.int64)
        self.counts = ti.field(ti.i32, shape=2)  # the halo pass's items, the node pass's
        counts = [2 * REACH * W, Hb * W]
        cols = np.repeat(collider_rows(model.colliders)[None, :, :, None], L, axis=3)
        fill([(self.par, np.array([d[2:] for d in p.dirs]).astype(fr)), (self.probe_at, at.astype(np.int32)),
              (self.col, cols.astype(fr)),
              (self.sizes, np.array([H, W, Hb, W + 2 * REACH], np.int32)), (self.counts, np.array(counts, np.int32)),
              (fields.spring_rest, _family_rest(fields.csr.ij, p, fields.spring_rest.shape[0]).astype(fr))])
        passes = _Passes(self, fields, model, f)
        halo, step, record = passes.halo(), passes.step(), passes.record(len(probed))
        cnt = self.counts

        @ti.kernel
        def run_serial(steps: ti.i32, src0: ti.i32, s0: ti.i32, lo: ti.i32, t0: f, h: f):
            ti.loop_config(serialize=True)
            for s_ in range(steps):
                s = s0 + s_
                src = (src0 + s) % 2
                for i in range(cnt[0]):
                    halo(i, src, 1 - src, t0, h)
                for i in range(cnt[1]):
                    step(i, src, 1 - src, t0, h)
                    record(i, 1 - src, s)

        self.team = 0 if self.serial else base.team_size()
        if self.team == 1:
            self.serial, self.team = True, 0
        self._run_serial = run_serial
        if self.team:
            run_team, self.team_leaves = team_kernel(self.team, [halo, step], counts, cnt, [0, 1], record, 1, f)
            self.pace = Pace(run_team, run_serial)
        self._pack, self._unpack = passes.pack(), passes.unpack()

    @property
    def primed(self) -> bool:
        return self._primed

    @primed.setter
    def primed(self, value: bool) -> None:
        """Set from outside whenever the node fields were replaced (set_state, a reset, a checkpoint loaded): the
        lanes take the state from the node fields again before the next step."""
        self._primed, self._packed = value, False

    def advance(self, steps: int, step0: int, h: float, lo: int = 0) -> None:
        """As :meth:`Integrator.advance`; the state is copied into the lanes first when it was replaced from
        outside (``primed`` set), and out into the node fields after the steps."""
        if not self._packed:
            self._pack(self.src)
            self._primed = self._packed = True
        t0 = (step0 - lo) * h
        if self.serial:
            self._run_serial(steps, self.src, 0, lo, t0, h)
        else:
            for s0 in range(0, steps, TEAM_STEPS):
                self.pace.launch(min(TEAM_STEPS, steps - s0), self.src, s0, lo, t0, h)
        self.src = (self.src + steps) % 2
        self._unpack(self.src)

    def warmup(self) -> None:
        self._pack(self.src)
        self._run_serial(0, self.src, 0, 0, 0.0, 1.0)
        if self.team:
            self.pace.kernels["team"](0, self.src, 0, 0, 0.0, 1.0)
        self._unpack(self.src)
        ti.sync()


def make_integrator(cls, fields, model, serial: bool, settings):
    """The integrator of ``cls`` for ``model``: :class:`GridLanes` where the model qualifies (:func:`grid_lanes_plan`)."""
    plan = grid_lanes_plan(model, cls, serial)
    if plan is None:
        return cls(fields, model, serial, settings)
    lanes = type("GridLanes", (GridLanes,), {"plan": plan})
    return lanes(fields, model, serial, settings)


def _family_rest(ij: np.ndarray, plan: Plan, rows: int) -> np.ndarray:
    """The CSR springs' rest lengths (springs ``ij``) as the lanes see them, each its family's (the energy kernel
    reads them)."""
    W = plan.W
    d = ij[:, 1] - ij[:, 0]
    by_offset = {dr * W + dc: rest for dr, dc, _, _, rest in plan.dirs}
    out = np.zeros(rows)
    out[:len(d)] = [by_offset[int(o)] for o in d]
    return out


class _Passes:
    """The lane pass (``step``), the probe recorder and the copies between the node fields and the lanes."""

    def __init__(self, lk: GridLanes, fields, model, f):
        self.lk, self.fields, self.f = lk, fields, f
        self.damped = bool(model.spring_damped)
        self.g = list(model.gravity)
        self.contact = lane_contact(lk, model, f) if model.colliders else None

    def halo(self):
        """ti.func ``(i, src, dst, t, h)``: halo element i of slot ``src``: the REACH rows above each band are the
        previous band's last rows one lane over, the REACH rows below the next band's first rows."""
        lk, L = self.lk, self.lk.lanes
        X, V, sizes = lk.X, lk.V, lk.sizes

        @ti.func
        def halo(i, src, dst, t, h):
            W, Hb, Wg = sizes[1], sizes[2], sizes[3]
            k, c = i // W, i % W
            up = k < REACH  # rows -REACH .. -1 (else Hb .. Hb + REACH - 1)
            r = k - REACH if up else Hb + k - REACH
            e, from_e = (r + REACH) * Wg + c + REACH, (r + REACH + (Hb if up else -Hb)) * Wg + c + REACH
            for a in ti.static(range(3)):
                for F in ti.static((X, V)):
                    v = F[src, a, from_e]
                    out = v
                    if up:  # lane q holds band q - 1's row
                        for q in ti.static(range(1, L)):
                            out[q] = v[q - 1]
                    else:  # lane q holds band q + 1's row
                        for q in ti.static(range(L - 1)):
                            out[q] = v[q + 1]
                    F[src, a, e] = out

        return halo

    def step(self):
        """ti.func ``(i, src, dst, t, h)``: the node pass of element i (band row i // W, column i % W), each
        neighbour a whole element (the halos and ghost columns hold what lies beyond a band's rows and the grid)."""
        lk, f, L, damped, dirs = self.lk, self.f, self.lk.lanes, self.damped, self.lk.plan.dirs
        X, V, inv_m, mass, diss, par, sizes, pen_max = lk.X, lk.V, lk.inv_m, lk.mass, lk.diss, lk.par, lk.sizes, lk.pen
        g = ti.Vector(self.g, dt=f)
        band = ti.Vector(list(range(L)))
        contact, has_contact = self.contact, self.contact is not None

        @ti.func
        def step(i, src, dst, t, h):
            H, W, Hb, Wg = sizes[0], sizes[1], sizes[2], sizes[3]
            r, c = i // W, i % W
            e = (r + REACH) * Wg + c + REACH
            x0, x1, x2 = X[src, 0, e], X[src, 1, e], X[src, 2, e]
            v0, v1, v2 = V[src, 0, e], V[src, 1, e], V[src, 2, e]
            zero = ti.Vector.zero(f, L)
            fx, fy, fz, pw = zero, zero, zero, zero
            for q in ti.static(range(len(dirs))):
                dr, dc = ti.static(dirs[q][0], dirs[q][1])
                grow = band * Hb + r + dr
                valid = (grow >= 0) & (grow < H) & (c + dc >= 0) & (c + dc < W)
                ej = e + dr * Wg + dc
                y0, y1, y2 = X[src, 0, ej], X[src, 1, ej], X[src, 2, ej]
                p = par[q]
                d0, d1, d2 = x0 - y0, x1 - y1, x2 - y2
                length = ti.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                long = length > 1e-12
                u0, u1, u2 = d0 / length, d1 / length, d2 / length
                s = p[0] * (length - p[2])
                power = zero
                if ti.static(damped):
                    w0, w1, w2 = V[src, 0, ej], V[src, 1, ej], V[src, 2, ej]
                    rate = u0 * (v0 - w0) + u1 * (v1 - w1) + u2 * (v2 - w2)
                    s += p[1] * rate
                    power = p[1] * rate * rate
                # kernels/stencil.py's spring(): zero when the ends coincide, added all the same
                fx = ti.select(valid, fx + ti.select(long, -s * u0, zero), fx)
                fy = ti.select(valid, fy + ti.select(long, -s * u1, zero), fy)
                fz = ti.select(valid, fz + ti.select(long, -s * u2, zero), fz)
                pw = ti.select(valid, pw + ti.select(long, 0.5 * power, zero), pw)
            m, im = mass[e], inv_m[e]
            fx, fy, fz = fx + g[0] * m, fy + g[1] * m, fz + g[2] * m
            free = im > 0
            if ti.static(has_contact):  # last, as in forces.py's node_force: friction is capped using every other force
                fx, fy, fz, p_c, pen = contact(0, e, x0, x1, x2, v0, v1, v2, fx, fy, fz, im, h)
                pw += p_c
                pen_max[e] = ti.select(free, ti.max(pen_max[e], ti.max(zero, pen)), pen_max[e])
            hm = h * im
            n0, n1, n2 = v0 + hm * fx, v1 + hm * fy, v2 + hm * fz
            X[dst, 0, e] = ti.select(free, x0 + h * n0, x0)
            X[dst, 1, e] = ti.select(free, x1 + h * n1, x1)
            X[dst, 2, e] = ti.select(free, x2 + h * n2, x2)
            V[dst, 0, e] = ti.select(free, n0, v0)
            V[dst, 1, e] = ti.select(free, n1, v1)
            V[dst, 2, e] = ti.select(free, n2, v2)
            diss[e] = ti.select(free, diss[e] + h * pw, diss[e])

        return step

    def places(self):
        """ti.funcs ``element(i) -> e``, the element of node-pass item i (band row i // W, column i % W, inside the
        halo and ghost columns), and ``node(i, q) -> n``, the cloth node in lane q of item i (-1 past the last row)."""
        sizes = self.lk.sizes

        @ti.func
        def element(i):
            W, Wg = sizes[1], sizes[3]
            return (i // W + REACH) * Wg + i % W + REACH

        @ti.func
        def node(i, q: ti.template()):
            H, W, Hb = sizes[0], sizes[1], sizes[2]
            row = q * Hb + i // W
            n = -1
            if row < H:
                n = row * W + i % W
            return n

        return element, node

    def record(self, slots: int):
        """ti.func ``(i, slot, s)``: the probed nodes of element i into ``probe_buf[s]`` (their recording slots)."""
        lk, L, X, V, at, buf = self.lk, self.lk.lanes, self.lk.X, self.lk.V, self.lk.probe_at, self.fields.probe_buf
        element, _ = self.places()

        @ti.func
        def record(i, slot, s):
            if ti.static(slots > 0):
                e = element(i)
                for p in range(slots):
                    if at[p][0] == e:
                        out = ti.Vector.zero(lk.X.dtype, 6)
                        for q in ti.static(range(L)):
                            if at[p][1] == q:
                                out = ti.Vector([X[slot, 0, e][q], X[slot, 1, e][q], X[slot, 2, e][q],
                                                 V[slot, 0, e][q], V[slot, 1, e][q], V[slot, 2, e][q]])
                        buf[s, p] = out

        return record

    def pack(self):
        """Kernel ``(src)``: the node fields' state slot ``src``, masses and dissipated energies into the lanes."""
        lk, fd, L = self.lk, self.fields, self.lk.lanes
        X, V, inv_m, mass, diss, sizes, radius, pen = lk.X, lk.V, lk.inv_m, lk.mass, lk.diss, lk.sizes, lk.radius, lk.pen
        element, node = self.places()

        @ti.kernel
        def pack(src: ti.i32):
            for i in range(sizes[2] * sizes[1]):
                e = element(i)
                for q in ti.static(range(L)):
                    n = node(i, q)
                    if n >= 0:
                        for a in ti.static(range(3)):
                            X[src, a, e][q] = fd.node_x[src, n][a]
                            V[src, a, e][q] = fd.node_v[src, n][a]
                        inv_m[e][q], mass[e][q], diss[e][q] = fd.node_inv_m[n], fd.node_m[n], fd.node_dissipated[n]
                        radius[0, e][q], pen[e][q] = fd.node_radius[n], fd.node_pen_max[n]

        return pack

    def unpack(self):
        """Kernel ``(src)``: the lanes' state slot ``src`` and dissipated energies into the node fields."""
        lk, fd, L = self.lk, self.fields, self.lk.lanes
        X, V, diss, sizes, pen = lk.X, lk.V, lk.diss, lk.sizes, lk.pen
        element, node = self.places()

        @ti.kernel
        def unpack(src: ti.i32):
            for i in range(sizes[2] * sizes[1]):
                e = element(i)
                for q in ti.static(range(L)):
                    n = node(i, q)
                    if n >= 0:
                        fd.node_x[src, n] = ti.Vector([X[src, 0, e][q], X[src, 1, e][q], X[src, 2, e][q]])
                        fd.node_v[src, n] = ti.Vector([V[src, 0, e][q], V[src, 1, e][q], V[src, 2, e][q]])
                        fd.node_dissipated[n] = diss[e][q]
                        fd.node_pen_max[n] = pen[e][q]

        return unpack
