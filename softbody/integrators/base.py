"""What every integrator shares: launch strategy, double buffering, probes, the stability limit.

An integrator is a list of passes.  Each pass is a pair (ti.func ``pass_(i, src, dst, t, h)``,
kind) run for every i of its kind: "nodes", "springs", "cells" (the contact grid's buckets),
"scan" (blocks of buckets), "checks" (blocks of nodes), "triangles" (the contact triangles, in groups of
one or two), "faces" (the faces carrying air or pressure loads, kernels/faces.py) or
"once"; a pass may read anything written by an earlier pass of the same step (state slot ``src``
holds the step's start, ``dst`` receives its end, slots 2 and up hold stage states).  Every force evaluation is ``forces.passes(...)`` followed
by a node pass that calls ``forces.node_force``; ``forces.after_step`` follows the integrator's
passes.  The base class runs the passes in one of three ways:

- serial: one kernel launch advances up to a frame of steps in a serialized loop (cheap
  launches, best for small scenes);
- team (parallel on a CPU): one launch advances up to TEAM_STEPS steps on every thread, the
  threads sharing out each pass and waiting for each other between passes (:func:`team_kernel`);
- parallel on a GPU: one launch a step, each pass a parallel loop.

A pass writes what item i owns with plain stores, never ``a[i] += x``: in a parallel loop Taichi
compiles that to an atomic add (it cannot tell that i is owned), and on two threads those made
the benchmark cloth 1.4x slower.  Forces are gathered, so every way gives the same bits.  The
stability limit of a method comes from its step on the linear test oscillator
(``oscillator_step``, NumPy): the largest omega h whose amplification matrix has spectral radius <= 1.
"""
import time

import numpy as np
import taichi as ti

from .. import methods
from ..kernels.fields import COUNT
from ..kernels.upload import fill
from ..runtime import real


class Integrator(methods.Method):
    """The kernels of a method; its theory (oscillator step, stability limit) from :class:`softbody.methods.Method`."""

    #: state slots needed (2 = just the double buffer)
    slots = 2
    #: names of per-node vector fields the integrator keeps between passes or steps
    scratch = ()
    #: True when the springs of grid bodies may run as stencils (the method evaluates forces only
    #: through ``Forces.node_force``); False puts every spring on the CSR path
    stencils = True

    # ------------------------------------------------------------------ kernels
    def make_passes(self, fields, model, forces):
        """The passes of one step: a list of (ti.func ``(i, src, dst, t, h)``, kind)."""
        raise NotImplementedError

    def make_prime(self, fields, model, forces):
        """Passes run once before the first step (e.g. the initial acceleration); none by default."""
        return []

    def __init__(self, fields, model, serial: bool, settings=None):
        """``settings`` is the scene's ``[simulation]`` table, for method-specific keys."""
        self.fields, self.model, self.serial = fields, model, serial
        self.src = 0  # slot holding the current state
        self.primed = False  # set again whenever the state is replaced from outside
        self._build(fields, model)

    def _build(self, fields, model):
        from ..kernels.forces import Forces

        f = real()
        forces = self.forces = Forces(fields, model)
        size = forces.sizes
        steps = forces.before_step + self.make_passes(fields, model, forces) + forces.after_step
        passes = [p for p in steps if size[p[1]] > 0]
        # each pass runs to its kind's true count, read at run time (kernels/fields.py, "Bucketed fields")
        cnt, kinds = fields.counts, [COUNT[p[1]] for p in passes]
        funcs = [p[0] for p in passes]
        prime = [p for p in self.make_prime(fields, model, forces) if size[p[1]] > 0]
        prime_funcs, prime_kinds = [p[0] for p in prime], [COUNT[p[1]] for p in prime]
        last = len(passes) - 1  # a node pass: probes are recorded there
        record = make_recorder(fields)
        #: the step's and the prime's (pass, kind) lists and the probe recorder, for batched kernels (softbody.batch)
        self.pass_list, self.prime_list, self.record = passes, prime, record

        @ti.kernel
        def run_serial(steps: ti.i32, src0: ti.i32, s0: ti.i32, lo: ti.i32, t0: f, h: f):
            ti.loop_config(serialize=True)
            for s_ in range(steps):  # steps s0 .. s0 + steps - 1 of the call (the team kernel's arguments)
                s = s0 + s_
                src = (src0 + s) % 2
                t = t0 + (lo + s) * h
                for p in ti.static(range(len(funcs))):
                    for i in range(cnt[kinds[p]]):
                        funcs[p](i, src, 1 - src, t, h)
                        if ti.static(p == last):
                            record(i, 1 - src, s)

        #: threads of the team kernel (0: serial, or one parallel launch a step on a GPU)
        self.team = 0 if self.serial else team_size()
        if self.team == 1:  # a one-thread CPU runtime: a team of one is the serial kernel with barriers
            self.serial, self.team = True, 0
        if self.team:
            run_parallel, self.team_leaves = team_kernel(self.team, funcs, [size[p[1]] for p in passes], cnt, kinds,
                                                         record, last, f)
        else:
            @ti.kernel
            def run_parallel(steps: ti.i32, src0: ti.i32, s0: ti.i32, lo: ti.i32, t0: f, h: f):
                for p in ti.static(range(len(funcs))):  # one step (steps: 0 or 1), each pass a parallel loop
                    for i in range(steps * cnt[kinds[p]]):
                        src = (src0 + s0) % 2
                        t = t0 + (lo + s0) * h  # the serial kernel's expression, for identical bits
                        funcs[p](i, src, 1 - src, t, h)
                        if ti.static(p == last):
                            record(i, 1 - src, s0)

        @ti.kernel
        def run_prime(src: ti.i32, t: f, h: f):
            for p in ti.static(range(len(prime_funcs))):
                for i in range(cnt[prime_kinds[p]]):
                    prime_funcs[p](i, src, src, t, h)

        self._run_serial, self._run_parallel, self._run_prime = run_serial, run_parallel, run_prime
        #: picks the team or the serial kernel for each launch of a team run by their measured speed
        self.pace = Pace(run_parallel, run_serial) if self.team else None

    def advance(self, steps: int, step0: int, h: float, lo: int = 0) -> None:
        """Advance ``steps`` steps of size ``h`` starting at step number ``step0``.

        The time of step ``step0 + s`` is ``(step0 - lo) * h + (lo + s) * h``: ``lo`` steps into
        a launch that began at step ``step0 - lo``, so a launch cut into several calls gives the
        bits of one call.  Probe samples of step s (0-based within this call) land in
        ``fields.probe_buf[s]``.
        """
        if not self.primed:
            self._run_prime(self.src, step0 * h, h)
            self.primed = True
        t0 = (step0 - lo) * h
        if self.serial:
            self._run_serial(steps, self.src, 0, lo, t0, h)
        else:
            per_launch = TEAM_STEPS if self.team else 1
            for s0 in range(0, steps, per_launch):
                n = min(per_launch, steps - s0)
                if self.team:
                    self.pace.launch(n, self.src, s0, lo, t0, h)
                else:
                    self._run_parallel(n, self.src, s0, lo, t0, h)
        self.src = (self.src + steps) % 2

    def reset(self) -> None:
        """Forget everything carried between steps (the state was replaced from outside)."""
        self.src = 0
        self.primed = False

    def carried_fields(self) -> dict:
        """Taichi fields, by name, whose contents carry from one step to the next (saved by checkpoints)."""
        return dict(self.fields.scratch)

    def stats(self) -> dict:
        """Solver figures for summary.json (none for explicit methods)."""
        return {}

    def warmup(self) -> None:
        """Compile the kernels without advancing (so set-up time and run time stay apart)."""
        self._run_prime(self.src, 0.0, 1.0)  # compiles it; advance primes again with the real state
        if self.serial or self.team:  # a team run also runs serial launches (Pace)
            self._run_serial(0, self.src, 0, 0, 0.0, 1.0)
        if not self.serial:
            self._run_parallel(0, self.src, 0, 0, 0.0, 1.0)
        ti.sync()


#: steps one team launch runs at most (it keeps a row of counters per pass of each step)
TEAM_STEPS = 64
#: each pass is cut into up to this many chunks per thread: the imbalance left at a barrier
TEAM_CHUNKS = 16
#: ... of at least this many items (a chunk is claimed with one atomic add)
TEAM_MIN_CHUNK = 16
#: Taichi cuts a CPU parallel loop into tasks of at least 512 iterations (adaptive block_dim,
#: taichi 1.7.4), so the team loop runs team x 512 iterations and only each task's first one works
TEAM_SPLIT = 512
#: polls of a barrier's counter after which a waiting thread leaves the launch (2^15 polls took 0.07 to
#: 0.2 ms on one core here, so about 1 ms; a balanced pass waits far less)
#: (see :func:`team_kernel`)
SPIN_LIMIT = 1 << 18
#: counters sit one cache line (16 int32) apart, so threads do not share lines
LINE = 16


def team_size() -> int:
    """Threads of the CPU runtime (0 on a GPU: the team kernel is for CPUs)."""
    from taichi.lang import impl

    cfg = impl.current_cfg()
    return int(cfg.cpu_max_num_threads) if cfg.arch in (ti.x64, ti.arm64) else 0


# A thread that has polled a barrier SPIN_LIMIT times leaves the launch (Taichi kernels cannot
# sleep or yield, so leaving is how a thread gives its core back): it holds no chunk then, and
# the threads still in the launch claim its chunks as they would a late thread's.  The other
# thread was descheduled, so another process wants the cores; the core freed takes that process
# or the thread left behind, and the launch ends at about the serial kernel's speed instead of
# spinning against the competitor.  ``leaves`` counts the threads that left.
#
# Why: a parallel loop a pass costs a wake-up of the other thread per loop, and on this 2-core
# VM an idle core can take ~3.5 ms to wake; here the threads wake once per launch and then
# spin (benchmark cloth, ms/frame, against serial: dim 32 0.85 vs 0.99, dim 64 2.25 vs 3.95,
# dim 128 8.6 vs 16.0; one parallel loop a pass, 16 steps unrolled a launch: 1.06, 3.5, 9.0).
def team_kernel(team, funcs, counts, cnt, kinds, record, last, f):
    """One launch for many steps on a CPU: a parallel loop of ``team`` tasks, one a thread, that
    run every pass of every step themselves and wait for each other between passes.

    Each pass is cut into chunks, and thread w owns the w-th of ``team`` blocks of them: it claims
    its own chunks first, in order (the same nodes every step: they stay in its cache), then
    helps with the others' (one atomic counter a block).  A pass ends when all its chunks are done
    (a shared counter the threads spin on).  A thread that starts late, or never, holds nobody up
    for longer than a chunk: the others take its chunks, so a lone thread runs the whole launch.
    Which thread computes a node changes nothing: forces are gathered, so the bits are the serial
    kernel's.  Taichi's integer atomics are sequentially consistent, so a thread past a barrier
    sees everything written before it.  Waiting threads leave: see the note above.

    ``counts``: the passes' true item counts; the chunk layout (:func:`_team_lay`) and pass p's count
    (``cnt[kinds[p]]``) are read at run time, so no size is baked in (kernels/fields.py, "Bucketed fields").
    """
    n_pass = len(funcs)
    lay = _team_lay(team, counts)
    done, arrive, gate = team * LINE, (team + 1) * LINE, (team + 1) * LINE + 1  # done; a guarded pass's arrivals, verdict
    guards = [getattr(fn, "guard", None) for fn in funcs]  # a field: the pass runs while it is not 0
    guarded = [g is not None for g in guards]
    ctr = ti.field(ti.i32, shape=(TEAM_STEPS * n_pass, (team + 2) * LINE))
    leaves = ti.field(ti.i32, shape=())  # threads that left a launch, all launches together

    @ti.kernel
    def run(steps: ti.i32, src0: ti.i32, s0: ti.i32, into: ti.i32, t0: f, h: f):
        ti.loop_config(serialize=True)
        for r in range(steps * n_pass):
            for k in range(team + 2):
                ctr[r, k * LINE] = 0
            ctr[r, gate] = 0
        ti.loop_config(block_dim=TEAM_SPLIT)
        for j in range(team * TEAM_SPLIT):  # one task of TEAM_SPLIT iterations a thread (see TEAM_SPLIT)
            w = j // TEAM_SPLIT
            n_steps = steps if j % TEAM_SPLIT == 0 else 0
            stay = 1  # 0 once this thread has waited SPIN_LIMIT polls at a barrier: it leaves the launch
            for s_ in range(n_steps):
                if stay == 0:
                    break
                s = s0 + s_
                src = (src0 + s) % 2
                t = t0 + (into + s) * h  # the serial kernel's expression, for identical bits
                for p in ti.static(range(n_pass)):
                    r = s_ * n_pass + p
                    go = stay
                    if ti.static(guarded[p]):  # the first to arrive posts whether it runs
                        verdict = 0
                        if stay:
                            if ti.atomic_add(ctr[r, arrive], 1) == 0:
                                verdict = 2 if ti.static(guards[p])[None] != 0 else 1
                                ti.atomic_add(ctr[r, gate], verdict)
                            polls = 0
                            while verdict == 0 and stay:
                                verdict = ti.atomic_add(ctr[r, gate], 0)
                                polls += 1
                                if polls > SPIN_LIMIT and verdict == 0:
                                    stay = 0
                                    ti.atomic_add(leaves[None], 1)
                        go = 1 if verdict == 2 else 0
                    for o_ in range(team * go):
                        o = (w + o_) % team
                        first, n_own, z = lay[p, 2 + o], lay[p, 3 + o] - lay[p, 2 + o], lay[p, 0]  # block o's chunks
                        while True:
                            c = ti.atomic_add(ctr[r, o * LINE], 1)
                            if c >= n_own:
                                break
                            lo = (first + c) * z
                            for i in range(lo, ti.min(lo + z, cnt[kinds[p]])):
                                funcs[p](i, src, 1 - src, t, h)
                                if ti.static(p == last):
                                    record(i, 1 - src, s)
                            ti.atomic_add(ctr[r, done], 1)
                    polls = 0
                    while go and ti.atomic_add(ctr[r, done], 0) < lay[p, 1]:
                        polls += 1
                        if polls > SPIN_LIMIT:
                            stay, go = 0, 0
                            ti.atomic_add(leaves[None], 1)

    return run, leaves


def _team_lay(team, counts):
    """The i32 field (passes, team + 3) of :func:`_team_layout`, a row a pass: items a chunk, chunks, then the
    team + 1 bounds (read at run time: the layout of another size is data, not code)."""
    chunk, n_chunks, bounds = _team_layout(team, counts)
    lay = ti.field(ti.i32, shape=(max(len(counts), 1), team + 3))
    rows = [[z, n] + b for z, n, b in zip(chunk, n_chunks, bounds)] or [[0] * (team + 3)]
    fill([(lay, np.array(rows, np.int32))])
    return lay


def _team_layout(team, counts):
    """Per pass: items a chunk, chunks, and the first chunk of each thread's block (team + 1 bounds)."""
    chunk = [max(TEAM_MIN_CHUNK, -(-c // (team * TEAM_CHUNKS))) for c in counts]
    n_chunks = [-(-c // z) for c, z in zip(counts, chunk)]
    return chunk, n_chunks, [[(w * n) // team for w in range(team + 1)] for n in n_chunks]


#: a team run tries the kernel it is not using after this many launches, and after up to
#: PACE_MAX while that one keeps losing
PACE_EVERY, PACE_MAX = 8, 128
#: launches a trial of the other kernel lasts; its fastest counts
PACE_TRIAL = 2


class Pace:
    """Runs each launch of a team run on the team kernel or the serial kernel, whichever ran faster
    per step (wall clock) when last measured, trying the other one every PACE_EVERY launches.

    Why: when other processes keep the cores busy, a thread of the team can be descheduled while
    the others spin at a barrier waiting for it, and a team launch then takes longer than the
    serial kernel on one thread (2.2x the serial time at dim 64 with the machine's load at 5).
    Both kernels give the same bits (forces are gathered, the steps' times and slots are computed
    alike), so switching between them changes nothing but the speed.

    A kernel's time is the fastest of its last PACE_TRIAL launches, and a trial lasts PACE_TRIAL
    launches: the first team launch after serial ones also wakes the idle core (milliseconds on this
    VM), and one launch can be slowed by anything. Counting single launches, one slow team launch
    handed the run to the serial kernel, and every later trial of the team lost to its cold first
    launch (each lost trial doubles the wait before the next), so a quiet machine ran on one core.
    """

    def __init__(self, team, serial, clock=time.perf_counter):
        self.kernels = {"team": team, "serial": serial}
        self.clock = clock  # seconds (a test gives a clock of its own)
        self.per_step = {"team": 0.0, "serial": float("inf")}  # team first, until the serial one is timed
        #: launches until the other kernel is tried; doubles (to PACE_MAX) each time it loses
        self.countdown, self.interval = PACE_EVERY, PACE_EVERY
        #: launches run by each kernel (for reports and tests)
        self.used = {"team": 0, "serial": 0}
        self._trial, self._left = None, 0  # the kernel on trial and its launches left
        self._recent = {"team": [], "serial": []}  # each kernel's last PACE_TRIAL times per step

    def best(self) -> str:
        return min(self.per_step, key=self.per_step.get)

    def launch(self, steps: int, src: int, s0: int, lo: int, t0: float, h: float) -> None:
        if not self._left:
            self.countdown -= 1
            if not self.countdown:
                self._trial, self._left = ("serial" if self.best() == "team" else "team"), PACE_TRIAL
        mode = self._trial if self._left else self.best()
        start = self.clock()
        self.kernels[mode](steps, src, s0, lo, t0, h)
        recent = self._recent[mode]
        recent.append((self.clock() - start) / max(steps, 1))
        del recent[:-PACE_TRIAL]
        self.per_step[mode] = min(recent)
        self.used[mode] += 1
        if not self._left:
            return
        self._left -= 1
        if not self._left:  # the trial is over: it lost (the wait doubles) or took over (back to PACE_EVERY)
            lost = self.best() != mode
            self.interval = min(2 * self.interval, PACE_MAX) if lost else PACE_EVERY
            self.countdown = self.interval


def make_recorder(fields):
    """ti.func ``(i, slot, s)`` copying a probed node's state into ``probe_buf[s]``."""
    has_probes = fields.n_probes > 0
    X, V, slot_of, buf = fields.node_x, fields.node_v, fields.probe_slot, fields.probe_buf

    @ti.func
    def record(i, slot, s):
        if ti.static(has_probes):
            p = slot_of[i]
            if p >= 0:
                x, v = X[slot, i], V[slot, i]
                buf[s, p] = ti.Vector([x[0], x[1], x[2], v[0], v[1], v[2]])

    return record
