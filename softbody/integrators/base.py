"""What every integrator shares: launch strategy, double buffering, probes, the stability limit.

An integrator is a list of passes.  Each pass is a pair (ti.func ``pass_(i, src, dst, t, h)``,
kind) run for every i of its kind: "nodes", "springs", "cells" (the contact grid's buckets),
"triangles" (the contact triangles, in groups of one or two) or "once"; a pass may read anything
written by an earlier pass of the same step (state slot ``src`` holds the step's start, ``dst`` receives its
end, slots 2 and up hold stage states).  Every force evaluation is ``forces.passes(...)`` followed
by a node pass that calls ``forces.node_force``; ``forces.after_step`` follows the integrator's
passes.  The base class runs the passes in one of two ways:

- serial: one kernel launch advances up to a frame of steps in a serialized loop (cheap
  launches, best for small scenes: ~0.03 ms a launch here against ~0.3 ms for a parallel one);
- parallel: one launch per step, each pass a parallel loop over nodes (best for large scenes).

Forces are gathered, so both give the same bits.  The stability limit of a method comes from
its step on the linear test oscillator (``oscillator_step``, NumPy): the largest omega h whose
amplification matrix has spectral radius <= 1.
"""
import math
from functools import lru_cache

import numpy as np
import taichi as ti

from ..runtime import real


#: parallel execution unrolls up to this many steps into one kernel, each pass of each step still a
#: parallel loop: a launch costs ~0.1 ms here, as much as a 4096-node substep (benchmark cloth,
#: ms/frame at dim 64: 4.84 one step a launch, 2.84 with 8, 2.66 with 16; dim 128: 10.4, 9.0, 8.6) ...
MAX_CHUNK = 16
#: ... and up to this many loops' worth of code in all, which bounds the compile time: ~0.1 s a loop
#: of springs; a collider's contact code costs about COLLIDER_WEIGHT loops more in every pass (the
#: dim 64 cloth with a sphere and a floor took 28 s to compile 16 steps, 2.8 s for 2); node-node
#: contact (~7 s a step) is never unrolled
MAX_LOOPS = 72
COLLIDER_WEIGHT = 8


class Integrator:
    name = "base"
    #: state slots needed (2 = just the double buffer)
    slots = 2
    #: names of per-node vector fields the integrator keeps between passes or steps
    scratch = ()
    #: True when no omega h is unstable (then the dt limit is infinite)
    unconditionally_stable = False

    # ------------------------------------------------------------------ theory (NumPy)
    @staticmethod
    def oscillator_step(state: np.ndarray, a: float, zeta: float) -> np.ndarray:
        """One step of the method on x' = y, y' = -x - 2 zeta y (time in units of 1/omega).

        ``state`` holds (x, y, extra...) with y = v / omega; ``a`` = omega h.
        """
        raise NotImplementedError

    state_size = 2

    @classmethod
    def amplification(cls, a: float, zeta: float) -> np.ndarray:
        """Matrix of one step on the test oscillator (columns: the step applied to unit states)."""
        eye = np.eye(cls.state_size)
        return np.stack([cls.oscillator_step(eye[:, k], a, zeta) for k in range(cls.state_size)], axis=1)

    @classmethod
    def spectral_radius(cls, a: float, zeta: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(cls.amplification(a, zeta)))))

    @classmethod
    def omega_h_limit(cls, zeta) -> np.ndarray:
        """Largest stable omega h for each damping ratio in ``zeta`` (0 if none, inf if all)."""
        zeta = np.asarray(zeta, dtype=np.float64)
        if cls.unconditionally_stable:
            return np.full(zeta.shape, np.inf)
        keys = np.round(zeta, 6)
        uniq, inverse = np.unique(keys, return_inverse=True)
        return np.array([_limit(cls, float(z)) for z in uniq])[inverse].reshape(zeta.shape)

    # ------------------------------------------------------------------ kernels
    def make_passes(self, fields, model, forces):
        """The passes of one step: a list of (ti.func ``(i, src, dst, t, h)``, kind)."""
        raise NotImplementedError

    def make_prime(self, fields, model, forces):
        """Passes run once before the first step (e.g. the initial acceleration); none by default."""
        return []

    def __init__(self, fields, model, serial: bool, settings=None, launch_steps: int = MAX_CHUNK):
        """``settings`` is the scene's ``[simulation]`` table, for method-specific keys;
        ``launch_steps`` the steps of a typical :meth:`advance` (a frame), to size the parallel chunk."""
        self.fields, self.model, self.serial = fields, model, serial
        self.launch_steps = launch_steps
        self.src = 0  # slot holding the current state
        self.primed = False  # set again whenever the state is replaced from outside
        self._build(fields, model)

    def _build(self, fields, model):
        from ..kernels.forces import Forces

        f = real()
        forces = Forces(fields, model)
        size = forces.sizes
        passes = [p for p in self.make_passes(fields, model, forces) + forces.after_step if size[p[1]] > 0]
        funcs, counts = [p[0] for p in passes], [size[p[1]] for p in passes]
        prime = [p for p in self.make_prime(fields, model, forces) if size[p[1]] > 0]
        prime_funcs, prime_counts = [p[0] for p in prime], [size[p[1]] for p in prime]
        last = len(passes) - 1  # a node pass: probes are recorded there
        record = make_recorder(fields)

        @ti.kernel
        def run_serial(steps: ti.i32, src0: ti.i32, t0: f, h: f):
            ti.loop_config(serialize=True)
            for s in range(steps):
                src = (src0 + s) % 2
                t = t0 + s * h
                for p in ti.static(range(len(funcs))):
                    for i in range(counts[p]):
                        funcs[p](i, src, 1 - src, t, h)
                        if ti.static(p == last):
                            record(i, 1 - src, s)

        #: parallel execution: steps per launch, unrolled (see MAX_CHUNK)
        heavy = len(model.colliders) + bool(getattr(fields, "rigid", None))
        weight = MAX_LOOPS if forces.node_contact else len(funcs) * (1 + COLLIDER_WEIGHT * heavy)
        self.chunk = max(1, min(MAX_CHUNK, self.launch_steps, MAX_LOOPS // max(weight, 1)))

        def parallel_kernel(chunk):
            @ti.kernel
            def run(active: ti.i32, src0: ti.i32, s0: ti.i32, t0: f, h: f):
                for c in ti.static(range(chunk)):  # unrolled: every pass of every step a parallel loop
                    for p in ti.static(range(len(funcs))):
                        for i in range(active * counts[p]):
                            src = (src0 + c) % 2
                            t = t0 + (s0 + c) * h  # the serial kernel's expression, for identical bits
                            funcs[p](i, src, 1 - src, t, h)
                            if ti.static(p == last):
                                record(i, 1 - src, s0 + c)

            return run

        run_step = parallel_kernel(1)
        run_chunk = parallel_kernel(self.chunk) if self.chunk > 1 else run_step

        @ti.kernel
        def run_prime(src: ti.i32, t: f, h: f):
            for p in ti.static(range(len(prime_funcs))):
                for i in range(prime_counts[p]):
                    prime_funcs[p](i, src, src, t, h)

        self._run_serial, self._run_step, self._run_chunk, self._run_prime = run_serial, run_step, run_chunk, run_prime

    def advance(self, steps: int, step0: int, h: float) -> None:
        """Advance ``steps`` steps of size ``h`` starting at step number ``step0``.

        Probe samples of step s (0-based within this call) land in ``fields.probe_buf[s]``.
        """
        if not self.primed:
            self._run_prime(self.src, step0 * h, h)
            self.primed = True
        if self.serial:
            self._run_serial(steps, self.src, step0 * h, h)
        else:
            s = 0
            while steps - s >= self.chunk:
                self._run_chunk(1, (self.src + s) % 2, s, step0 * h, h)
                s += self.chunk
            for s in range(s, steps):
                self._run_step(1, (self.src + s) % 2, s, step0 * h, h)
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
        if self.serial:
            self._run_serial(0, self.src, 0.0, 1.0)
        else:  # the kernels a frame will use: chunks, and single steps for what is left over
            self._run_chunk(0, self.src, 0, 0.0, 1.0)
            if self.launch_steps % self.chunk:
                self._run_step(0, self.src, 0, 0.0, 1.0)
        ti.sync()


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


@lru_cache(maxsize=None)
def _limit(cls, zeta: float) -> float:
    """Largest a with spectral radius <= 1: scan up, then bisect the first crossing."""
    tol = 1e-9
    grid = np.linspace(1e-4, 12.0, 1200)
    stable = [cls.spectral_radius(a, zeta) <= 1 + tol for a in grid]
    if not stable[0]:
        return 0.0
    if all(stable):
        return math.inf
    k = stable.index(False)
    lo, hi = grid[k - 1], grid[k]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if cls.spectral_radius(mid, zeta) <= 1 + tol else (lo, mid)
    return lo
