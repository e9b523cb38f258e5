"""Batched runs: many variants of one scene side by side as copies in one simulation.

A batch is a list of scenes of the same topology (:func:`batch_key`: the same nodes, springs,
pins, probes, collider shapes and responses, integrator and precision) whose per-node and
per-spring data differ: stiffness, damping, masses, radii, initial positions and velocities; each
its own ``dt`` and substeps a frame; and each its own gravity and collider pose, motion, size,
stiffness, damping, friction and restitution (:class:`~softbody.copies.PerCopy`).  Their models are concatenated
(:func:`concat_models`) into one set of Taichi fields, and one kernel launch advances every copy by one frame of its own steps: the
launch loops over the copies outermost (in parallel: copies never see each other) and, for each,
runs the integrator's own passes over that copy's contiguous node and spring ranges with that
copy's step size, start time, step count and buffer parity, read from small per-copy fields.  So
the arithmetic of every node is the one its run alone does, bit for bit, and no work is masked:
copies with different dt cost what their steps cost.  Each copy then has its own watchdog, frames,
probes and energies; a copy that diverges stops (its step count goes to 0) and the others go on.

That is the copies layout.  Where the batch allows it (:func:`softbody.kernels.lanes.lane_reason`), the copies
run as the lanes of vectors instead (:class:`~softbody.kernels.lanes.LaneKernels`: eight f32 copies a vector
element, the same bits), where a group of lanes runs as many steps as its busiest lane and the others are
masked; ``lanes=False`` keeps the copies layout.

Soft bodies coupled to rigid bodies: each copy has a rigid world of its own (:class:`CopyWorlds`,
built on the copy's own model and stepped with the copy's own dt), and a node meets only the
bodies of its copy; such a batch hands over between the soft and the rigid step after every step,
as a run alone does.

Not batched (:func:`batch_key` is None, such a scene runs alone): joints that hold soft nodes,
scenes of rigid bodies only, node-node and node-triangle contact (the contact grid spans
all nodes), stencil springs, air and pressure (face passes), tearing and plasticity (the damage pass
and its state), the implicit Euler method (its CG solve reduces over all nodes) and
scenes without soft nodes.  What the kernels switch on at compile time stays in the key: each
collider's shape, response, whether it moves, whether it has friction (mu > 0) and damping (c > 0).
When every copy has the same gravity and colliders, they are compiled as for a run alone (gravity a
constant, the colliders one row each); when copies differ in them, the joined model carries a
:class:`~softbody.copies.PerCopy` and the kernels read each node's copy's gravity and collider rows instead; each copy
sees its colliders at its own time.
"""
from __future__ import annotations

import dataclasses
import time
from typing import List, Optional, Sequence

import numpy as np

from . import simulation
from .copies import Unbatchable, batch_key, concat_models, split_evenly, step_cost  # noqa: F401  (re-exported)
from .model import Model
from .simulation import RunResult, emit_rigid, plan_timing, rigid_arrays, setup_split
from .watchdog import Watchdog
from .stability import estimate_many
from .taichi_front import LEDGER


#: summary.json keys only a batched run has: the layout that ran ("lanes" or "copies"), the copies of the batch,
#: and the lanes of a vector or why the batch did not run on lanes
BATCH_KEYS = ("batch_layout", "batch_copies", "batch_lanes", "batch_not_lanes")


@dataclasses.dataclass
class Copy:
    """One copy of a batch: its own model, stability estimate, timing and place in the batch's arrays."""

    model: Model
    stability: object
    timing: object
    nodes: slice
    springs: slice
    probes: slice  # its probes among the batch's
    steps_done: int = 0
    frame: int = 0
    src: int = 0
    status: str = "ok"
    message: str = ""
    watchdog: Optional[Watchdog] = None
    pen: Optional[np.ndarray] = None  # the deepest penetration of each node so far, as of the latest frame

    @property
    def running(self) -> bool:
        return self.status == "ok" and self.steps_done < self.timing.total_steps


class BatchSimulation:
    """Scenes of one topology (:func:`batch_key`) run side by side as copies of one simulation.

    ``softbody.Simulation([scene, scene2, ...])`` makes one.  :meth:`run` runs every copy to its
    end and returns a :class:`~softbody.simulation.RunResult` per scene, each bit for bit what
    ``Simulation(scene).run()`` gives (frames, probes, energies, status), apart from wall times.
    With ``lanes`` (the default) the copies run as the lanes of vectors where the batch allows it
    (:mod:`softbody.kernels.lanes`); ``layout`` says which ran ("lanes" or "copies") and ``not_lanes`` why not.

    Examples
    --------
    >>> import softbody
    >>> scenes = [softbody.load_scene("examples/jelly_block.toml", [f"body.jelly.stiffness={k}"]) for k in (400, 800)]
    >>> results = softbody.Simulation(scenes).run()  # doctest: +SKIP
    >>> [r.status for r in results]  # doctest: +SKIP
    ['ok', 'ok']
    """

    def __init__(self, scenes: Sequence, arch: str = "cpu", fresh_runtime: bool = False, lanes: bool = True):
        t0, kernels0 = time.perf_counter(), LEDGER.counts()
        self.scenes = list(scenes)
        if not self.scenes:
            raise Unbatchable("a batch needs at least one scene")
        models = [Model.from_scene(s) for s in self.scenes]
        keys = [batch_key(m) for m in models]
        for k, (key, s) in enumerate(zip(keys, self.scenes)):
            if key is None:
                raise Unbatchable(f"{s.source}: cannot be batched (joints on soft nodes, node contact, stencils, air or pressure, "
                                  "tearing or plasticity, implicit_euler "
                                  "or no soft nodes); run it alone")
            if key != keys[0]:
                raise Unbatchable(f"{s.source}: scene {k} of the batch differs from scene 0 in topology (nodes, springs, "
                                  "pins, probes, collider shapes, responses, motion or friction, integrator or precision)")
        from . import integrators
        self.cls = integrators.get(models[0].settings.integrator)
        self.copies = self._copies(models)
        self.model = concat_models(models)
        self._build(arch, fresh_runtime, lanes)
        self.setup_s = time.perf_counter() - t0
        #: a copy's share of the set-up's split (simulation.setup_split)
        self.setup = setup_split(self.setup_s, kernels0, 1.0 / len(self.copies))

    def _copies(self, models) -> List[Copy]:
        copies, n, s, p = [], 0, 0, 0
        for m, stab in zip(models, estimate_many(models, self.cls.omega_h_limit)):
            tm = plan_timing(m.settings, stab)
            copies.append(Copy(m, stab, tm, slice(n, n + m.n_nodes), slice(s, s + m.n_springs),
                               slice(p, p + len(m.probe_node))))
            n, s, p = n + m.n_nodes, s + m.n_springs, p + len(m.probe_node)
        return copies

    def _build(self, arch: str, fresh: bool, lanes: bool) -> None:
        from . import runtime
        from .kernels.fields import Fields
        from .kernels.lanes import LaneKernels, lane_reason

        precision = self.model.settings.precision
        runtime.RUNTIME.acquire(self, precision, arch, fresh=fresh)
        cls = self.cls
        m0 = self.copies[0].model
        #: why the copies do not run as lanes ("" when they do; "--no-lanes" when lanes were turned off)
        self.not_lanes = (lane_reason(m0, self.model.colliders, m0.settings.integrator) or "") if lanes else "lanes off"
        #: the layout that runs ("lanes": L copies a vector element, kernels/lanes.py; "copies": side by side)
        self.layout = "copies" if self.not_lanes else "lanes"
        if not self.not_lanes:
            self.fields, self.worlds = None, []
            self.kernels = LaneKernels(self.copies, precision)
            return
        spf = max(c.timing.steps_per_frame for c in self.copies)
        self.fields = Fields(self.model, spf, cls.slots, cls.scratch, cls.stencils)
        self.worlds = self._rigid_worlds()
        self.fields.rigid = CopyWorlds(self.worlds, [c.nodes.start for c in self.copies]) if self.worlds else None
        if self.fields.n_csr != self.model.n_springs:
            raise Unbatchable("stencil springs cannot be batched")
        self.integrator = cls(self.fields, self.model, True, self.model.settings)
        self.kernels = BatchKernels(self.fields, self.model, self.integrator, self.copies)

    def _rigid_worlds(self) -> list:
        """Each copy's own rigid world (on its own model, with its own dt), or [] without rigid bodies."""
        if not self.copies[0].model.rigid_bodies:
            return []
        from .rigid.world import RigidWorld

        return [RigidWorld(c.model, self.fields, c.timing.dt) for c in self.copies]

    # ------------------------------------------------------------------ running
    def run(self, observers: Optional[Sequence] = None, should_stop=None, watchdog: bool = True) -> List[RunResult]:
        """Run every copy to its end; ``observers`` (a :class:`~softbody.simulation.Recorder` per scene, or
        None) get each copy's frames, probe rows and energies; ``should_stop()`` is polled between frames."""
        observers = list(observers) if observers is not None else [None] * len(self.copies)
        #: per copy, blocks of probe samples: (t (k,), samples (k, probes, 6)), joined into RunResult.probes at the end
        self._probe_blocks = [[] for _ in self.copies]
        self._rigid_samples = [[] for _ in self.worlds]  # per copy: (t, (bodies, 13)) pairs (simulation.emit_rigid)
        self._start(observers)
        wall = 0.0
        while any(c.running for c in self.copies):
            if should_stop is not None and should_stop():
                for c in self.copies:
                    if c.running:
                        c.status = "interrupted"
                        c.message = f"interrupted at t = {c.steps_done * c.timing.dt:.6g} s (step {c.steps_done})"
                break
            wall += self._frame(observers, watchdog)
        pen = self.kernels.pen()
        work = [c.steps_done * c.model.n_nodes for c in self.copies]
        return [self._result(k, wall, pen[k], work) for k in range(len(self.copies))]

    def _start(self, observers) -> None:
        """The probes at t = 0 and frame 0 of every copy."""
        k = self.kernels
        k.set_times([0.0] * len(self.copies))
        k.prime()
        energies = k.energies()
        for j, (c, obs, (xc, vc)) in enumerate(zip(self.copies, observers, k.states())):
            if self.worlds:
                self._emit_rigid(j, [(0.0, self.worlds[j].state())], obs)
            self._start_probes(j, xc, vc, obs)
            if obs is not None:
                obs.frame(0, 0.0, xc, vc, energies[j])

    def _frame(self, observers, watchdog: bool) -> float:
        """One frame of every running copy: one launch, then each copy's probes, watchdog and frame; the wall time."""
        counts = [min((c.steps_done // c.timing.steps_per_frame + 1) * c.timing.steps_per_frame,
                      c.timing.total_steps) - c.steps_done if c.running else 0 for c in self.copies]
        start = time.perf_counter()
        if self.worlds:
            self._steps_coupled(counts, observers)
        else:
            self._steps(counts, observers)
        states = self.kernels.states()
        wall = time.perf_counter() - start
        energies = self.kernels.energies()
        pen = self.kernels.pen()
        for j, (obs, n, (x, v)) in enumerate(zip(observers, counts, states)):
            if n:
                self._check_and_write(j, obs, x, v, energies[j], pen[j], watchdog)
        return wall

    def _steps(self, counts, observers) -> None:
        """``counts[j]`` steps of every copy j in one launch, and their probe samples."""
        self.kernels.launch(counts)
        buf = self.kernels.probe_samples() if self.model.probe_names else None
        for j, (c, obs, n) in enumerate(zip(self.copies, observers, counts)):
            if n:
                self._stepped(j, c, n, buf, obs)
        self.kernels.set_times([c.steps_done * c.timing.dt for c in self.copies])

    def _steps_coupled(self, counts, observers) -> None:
        """``counts[j]`` steps of every copy j, soft and rigid handing over after every step as in a run alone
        (:meth:`softbody.solver.Solver.advance`): a launch of one soft step of every copy that still has
        steps, then each such copy's rigid world steps with its own dt."""
        left = list(counts)
        while any(left):
            ones = [1 if n else 0 for n in left]
            self._steps(ones, observers)
            for j, (c, obs, one) in enumerate(zip(self.copies, observers, ones)):
                if one:
                    world = self.worlds[j]
                    world.advance(1, c.steps_done - 1, c.timing.dt, c.timing.probe_every, c.src)
                    self._emit_rigid(j, world.samples, obs)
                    left[j] -= 1

    def _stepped(self, j: int, c: Copy, n: int, buf, obs) -> None:
        """Copy j has made ``n`` steps in the launch: its probe samples of them (from ``buf``) and its step count."""
        step, dt, every = c.steps_done, c.timing.dt, c.timing.probe_every
        if buf is not None:
            names = c.model.probe_names
            kept = np.arange(n)
            kept = kept[(step + kept + 1) % every == 0]
            block = buf[kept, c.probes].astype(np.float64)  # (kept, probes, 6): this copy's only
            times = (step + kept + 1) * dt  # int times float, as Python's (step + s + 1) * dt
            self._probe_blocks[j].append((times, block))
            if getattr(obs, "probe_rows", None) is not None and len(kept):
                samples, ts = block.tolist(), times.tolist()
                obs.probe_rows([(t, name, row[p]) for t, row in zip(ts, samples) for p, name in enumerate(names)])
        c.steps_done = step + n

    def _emit_rigid(self, j: int, samples, obs) -> None:
        """Copy j's rigid ``samples`` ((t, state) of its world), kept and handed to ``obs``; samples emptied."""
        emit_rigid(self.worlds[j].bodies, samples, self._rigid_samples[j], obs)

    def _check_and_write(self, j: int, obs, x, v, energy, pen, watchdog: bool) -> None:
        from .simulation import check_rigid
        from .watchdog import Diverged

        c = self.copies[j]
        t = c.steps_done * c.timing.dt
        c.pen = pen
        if watchdog:
            if c.watchdog is None:
                c.watchdog = Watchdog(c.model, c.stability, c.timing, lambda c=c: c.pen)
            try:
                c.watchdog.check(x, v, t, c.steps_done)
                if self.worlds:
                    check_rigid(self.worlds[j], t, c.steps_done)
            except Diverged as e:
                c.status, c.message = "diverged", str(e)
                c.frame += 1  # counted as Simulation.run counts it, never written
                return
        c.frame += 1
        if obs is not None:
            obs.frame(c.frame, t, x, v, energy)

    def _start_probes(self, j: int, xc: np.ndarray, vc: np.ndarray, obs) -> None:
        """Copy j's probe samples at t = 0 (its state ``xc``, ``vc``), kept and handed to ``obs``."""
        m = self.copies[j].model
        block = np.array([np.concatenate([xc[n], vc[n]]) for n in m.probe_node]).reshape(1, -1, 6)
        self._probe_blocks[j].append((np.zeros(1), block))
        if getattr(obs, "probe_rows", None) is not None and m.probe_names:
            obs.probe_rows([(0.0, name, block[0, p]) for p, name in enumerate(m.probe_names)])

    def _result(self, j: int, wall: float, pen: np.ndarray, work: List[int]) -> RunResult:
        """Copy ``j``'s RunResult, its summary that of its run alone (the group's wall time shared by node steps)."""
        from .solver import SERIAL_MAX_NODES

        c, m = self.copies[j], self.copies[j].model
        share = wall * work[j] / max(sum(work), 1)
        mode = m.settings.execution
        serial = mode == "serial" or (mode == "auto" and m.n_nodes <= SERIAL_MAX_NODES) or _threads() <= 1
        tm, sim = c.timing, m.settings
        summary = {"scene": sim.name, "integrator": sim.integrator, "dt": tm.dt, "steps": c.steps_done,
                   "steps_per_frame": tm.steps_per_frame, "frames": c.frame + 1 if c.status != "diverged" else c.frame,
                   "nodes": m.n_nodes, "springs": m.n_springs, "precision": sim.precision,
                   "execution": "serial" if serial else "parallel", "setup_s": self.setup_s / len(self.copies),
                   **self.setup, "sim_wall_s": share, "node_steps_per_s": work[j] / share if share > 0 else 0.0,
                   "max_penetration": float(np.nanmax(pen, initial=0.0)), "stability": c.stability.as_dict(),
                   "status": c.status, "message": c.message, "batch_layout": self.layout,
                   "batch_copies": len(self.copies)}
        if self.layout == "lanes":
            summary["batch_lanes"] = self.kernels.lanes
        elif self.not_lanes:
            summary["batch_not_lanes"] = self.not_lanes
        rigids = {}
        if self.worlds:
            summary.update(self.worlds[j].stats())
            rigids = rigid_arrays(self.worlds[j].bodies, self._rigid_samples[j])
        blocks = self._probe_blocks[j]
        t = np.concatenate([b[0] for b in blocks]) if blocks else np.zeros(0)
        samples = np.concatenate([b[1] for b in blocks]) if blocks else np.zeros((0, len(m.probe_names), 6))
        probes = {n: np.column_stack([t, samples[:, p]]) for p, n in enumerate(m.probe_names)}
        return RunResult(status=c.status, message=c.message, summary=summary, probes=probes, rigids=rigids)

    def state(self, j: int):
        """Node positions and velocities ((n, 3) float64, the user's numbering) of copy ``j`` now."""
        x, v = self.kernels.states()[j]
        return self.copies[j].model.to_user(x), self.copies[j].model.to_user(v)


simulation.BATCH[:] = [BatchSimulation]


class CopyWorlds:
    """The rigid worlds of a batch's copies, one a copy (its nodes from ``offsets[j]``), as the node force
    pass sees them (``fields.rigid``, :mod:`softbody.kernels.forces`)."""

    coupled = True

    def __init__(self, worlds: list, offsets: Sequence[int]):
        self.worlds, self.offsets = worlds, list(offsets)

    def make_soft_contact(self, fields):
        """The node force pass's ``rigid_force``: node i against the bodies of its own copy only."""
        from .kernels.rigid_contact import make_copies_rigid_contact

        return make_copies_rigid_contact(fields, self.worlds, self.offsets)


def _threads() -> int:
    from .integrators.base import team_size

    return team_size()


class BatchKernels:
    """The batch's kernels: one frame of every copy in one launch (the integrator's passes over each
    copy's ranges), the prime passes, and every copy's energies (kernels/energy.py's sums, per copy).

    The per-copy fields hold a bucket of rows (:func:`softbody.runtime.bucket` of the copies) and the
    kernels loop to the true number of copies, read from ``n_copies`` at run time: a batch of another
    size compiles nothing new (kernels/fields.py, "Bucketed fields")."""

    def __init__(self, fields, model: Model, integrator, copies: Sequence[Copy]):
        import taichi as ti

        self.fields = fields
        from .kernels.upload import fill
        from .runtime import bucket, np_real, real

        f, n = real(), len(copies)
        rows = self.rows = bucket(n)
        kinds = {p[1] for p in integrator.pass_list + integrator.prime_list}
        if not kinds <= {"nodes", "springs"}:
            raise Unbatchable(f"passes of kind {sorted(kinds - {'nodes', 'springs'})} cannot be batched")
        self.ranges = ti.field(ti.i32, shape=(rows, 4))  # nodes lo, hi; springs lo, hi
        self.steps, self.src = ti.field(ti.i32, shape=rows), ti.field(ti.i32, shape=rows)
        self.h, self.t = ti.field(f, shape=rows), ti.field(f, shape=rows)
        self.out = ti.field(ti.f64, shape=(rows, 5))
        self.n_copies = ti.field(ti.i32, shape=())
        self.copies = copies
        r = np.array([[c.nodes.start, c.nodes.stop, c.springs.start, c.springs.stop] for c in copies], np.int32)
        self.real = np_real()  # the dtype of h and t (asking the fields, by to_numpy, costs a kernel each)
        fill([(self.ranges, self.padded(r)), (self.n_copies, np.array(n, np.int32)),
              (self.h, self.padded(np.array([c.timing.dt for c in copies]).astype(self.real)))])
        self._step = _step_kernel(integrator, self, f)
        self._prime = _prime_kernel(integrator, self, f)
        self._energy = _energy_kernel(fields, model, integrator.forces, self, f)

    def padded(self, a) -> np.ndarray:
        """A per-copy array padded to the fields' rows."""
        from .kernels.upload import pad

        return pad(a, self.rows)

    def set_times(self, times) -> None:
        """Each copy's time now (its step count times its dt) and buffer parity."""
        self.t.from_numpy(self.padded(np.array(times).astype(self.real)))
        self.src.from_numpy(self.padded(np.array([c.src for c in self.copies], np.int32)))

    def prime(self) -> None:
        self._prime()

    def launch(self, counts) -> None:
        """``counts[j]`` steps of copy j from its current step (times set by :meth:`set_times`); each copy's
        buffer parity follows."""
        self.steps.from_numpy(self.padded(np.array(counts, np.int32)))
        self._step()
        for c, n in zip(self.copies, counts):
            c.src = (c.src + n) % 2

    def states(self):
        """Per copy (x, v) now, (n, 3) float64 each, in simulation order."""
        f = self.fields
        x, v = f.node_x.to_numpy().astype(np.float64), f.node_v.to_numpy().astype(np.float64)
        return [(x[c.src, c.nodes], v[c.src, c.nodes]) for c in self.copies]

    def pen(self):
        """Per copy: the deepest penetration each node has seen (n,)."""
        pen = self.fields.node_pen_max.to_numpy()
        return [pen[c.nodes] for c in self.copies]

    def probe_samples(self) -> np.ndarray:
        """(steps, probes, 6) the last launch's probe samples, probes in the batch's order (copy by copy)."""
        return self.fields.probe_buf.to_numpy()[:, self.fields.probe_slot_of]

    def energies(self) -> np.ndarray:
        """(copies, 5) kinetic, gravity, elastic, contact, dissipated of every copy at its time and slot (J)."""
        self._energy()
        return self.out.to_numpy()[:len(self.copies)]


def _step_kernel(integrator, b: BatchKernels, f):
    import taichi as ti

    funcs = [p[0] for p in integrator.pass_list]
    col = [0 if p[1] == "nodes" else 2 for p in integrator.pass_list]
    last, record, n_copies = len(funcs) - 1, integrator.record, b.n_copies
    ranges, steps, src0, t0, h = b.ranges, b.steps, b.src, b.t, b.h

    @ti.kernel
    def step():
        for j in range(n_copies[None]):  # copies in parallel; each copy's steps as the serial kernel runs them
            hj, tj, sj = h[j], t0[j], src0[j]
            for s in range(steps[j]):
                src = (sj + s) % 2
                t = tj + s * hj  # the serial kernel's t0 + (lo + s) * h with lo = 0
                for p in ti.static(range(len(funcs))):
                    for i in range(ranges[j, col[p]], ranges[j, col[p] + 1]):
                        funcs[p](i, src, 1 - src, t, hj)
                        if ti.static(p == last):
                            record(i, 1 - src, s)

    return step


def _prime_kernel(integrator, b: BatchKernels, f):
    import taichi as ti

    funcs = [p[0] for p in integrator.prime_list]
    col = [0 if p[1] == "nodes" else 2 for p in integrator.prime_list]
    ranges, src0, t0, h, n_copies = b.ranges, b.src, b.t, b.h, b.n_copies

    @ti.kernel
    def prime():
        for j in range(n_copies[None]):
            for p in ti.static(range(len(funcs))):
                for i in range(ranges[j, col[p]], ranges[j, col[p] + 1]):
                    funcs[p](i, src0[j], src0[j], t0[j], h[j])

    return prime


def _energy_kernel(fields, model: Model, forces, b: BatchKernels, f):
    """kernels/energy.py's kernel, each copy's sums over its own nodes and springs in the same order."""
    import taichi as ti

    from .kernels.contact import make_contact
    from .kernels.forces import per_copy_colliders
    from .runtime import np_real

    X, V, inv_m, r = fields.node_x, fields.node_v, fields.node_inv_m, fields.node_radius
    ij, k, rest, diss = fields.spring_ij, fields.spring_k, fields.spring_rest, fields.node_dissipated
    g = ti.Vector(list(model.gravity), dt=ti.f64)
    G = None  # each copy's gravity, where they differ
    if model.per_copy is not None and model.per_copy.gravity is not None:
        G = ti.Vector.field(3, dtype=ti.f64, shape=b.rows)
        # a run alone's g is a constant of the kernel's default precision, widened to f64: the same here
        G.from_numpy(b.padded(model.per_copy.gravity.astype(np_real()).astype(np.float64)))
    copy_g = G is not None
    has_contact = bool(model.colliders)
    contact_energy = make_contact(fields, model.colliders, per_copy_colliders(model)).energy if has_contact else None
    ranges, src, tt, out, n_copies = b.ranges, b.src, b.t, b.out, b.n_copies

    @ti.kernel
    def energy():
        for j in range(n_copies[None]):
            buf, t = src[j], tt[j]
            for q in range(5):
                out[j, q] = 0.0
            for i in range(ranges[j, 0], ranges[j, 1]):
                out[j, 4] += ti.cast(diss[i], ti.f64)
                if inv_m[i] > 0:
                    m = 1.0 / ti.cast(inv_m[i], ti.f64)
                    x = ti.cast(X[buf, i], ti.f64)
                    out[j, 0] += 0.5 * m * ti.cast(V[buf, i], ti.f64).norm_sqr()
                    if ti.static(copy_g):
                        out[j, 1] -= m * G[j].dot(x)
                    else:
                        out[j, 1] -= m * g.dot(x)
                    if ti.static(has_contact):
                        out[j, 3] += ti.cast(contact_energy(X[buf, i], r[i], t, i), ti.f64)
            for e in range(ranges[j, 2], ranges[j, 3]):
                a, c = ij[e][0], ij[e][1]
                stretch = ti.cast((X[buf, a] - X[buf, c]).norm() - rest[e], ti.f64)
                out[j, 2] += 0.5 * ti.cast(k[e], ti.f64) * stretch * stretch

    return energy


def run_batch(scenes: Sequence, outs: Sequence, arch: str = "cpu", should_stop=None, lanes: bool = True) -> List[RunResult]:
    """Run ``scenes`` as one batch, writing each scene's output folder ``outs[j]`` as :func:`softbody.run` would
    (``lanes``: as :class:`BatchSimulation`)."""
    from pathlib import Path

    from .io.writer import RunWriter, picture_keys

    sim = BatchSimulation(scenes, arch=arch, fresh_runtime=True, lanes=lanes)
    writers = []
    for c, out in zip(sim.copies, outs):
        Path(out).mkdir(parents=True, exist_ok=True)
        writers.append(RunWriter(Path(out), c.model.settings.name, c.model, pvd_every_frame=False,
                                 rigid=sim.worlds[len(writers)] if sim.worlds else None))
    start = time.perf_counter()
    results = sim.run(observers=writers, should_stop=should_stop)
    # the batch's time outside its steps (frames and tables written), shared as its steps are (sim_wall_s)
    stepping = sum(res.summary["sim_wall_s"] for res in results)
    writing = max(time.perf_counter() - start - stepping, 0.0)
    for scene, c, w, res in zip(scenes, sim.copies, writers, results):
        share = res.summary["sim_wall_s"] / stepping if stepping > 0 else 1.0 / len(results)
        res.summary.update(out_dir=str(w.out), pvd=str(w.pvd.path), checkpoints=0, checkpoint_bytes=0,
                           resumed_from_step=0, **picture_keys(scene, c.model), write_s=writing * share)
        w.close(res.summary)
    return results
