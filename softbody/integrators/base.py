"""What every integrator shares: kernel launch strategy, double buffering and probe recording.

A one-pass integrator supplies ``make_update(fields, model)``: a ti.func ``update(i, src, dst, t, h)``
that reads node i's state from buffer ``src`` (and its neighbours') and writes buffer ``dst``.
The base class wraps it in two launch strategies:

- serial: one kernel launch advances a whole frame of substeps in a serialized loop (cheap
  launches, best for small scenes: ~0.03 ms a launch here against ~0.3 ms for a parallel one);
- parallel: one parallel-for launch per substep (best for large scenes).

Both are deterministic bit for bit, and equal to each other, because forces are gathered.
"""
import numpy as np
import taichi as ti

from ..runtime import real


class Integrator:
    name = "base"

    @staticmethod
    def omega_h_limit(zeta: np.ndarray) -> np.ndarray:
        """Largest stable omega h of the damped oscillator with damping ratio ``zeta``."""
        raise NotImplementedError

    def make_update(self, fields, model):
        raise NotImplementedError

    def __init__(self, fields, model, serial: bool):
        self.fields, self.model, self.serial = fields, model, serial
        self.src = 0  # buffer holding the current state
        f = real()
        n = model.n_nodes
        update = self.make_update(fields, model)
        has_probes = fields.n_probes > 0
        X, V, slot, buf = fields.node_x, fields.node_v, fields.probe_slot, fields.probe_buf

        @ti.func
        def record(i, dst, s):
            if ti.static(has_probes):
                p = slot[i]
                if p >= 0:
                    x, v = X[dst, i], V[dst, i]
                    buf[s, p] = ti.Vector([x[0], x[1], x[2], v[0], v[1], v[2]])

        @ti.kernel
        def run_serial(steps: ti.i32, src0: ti.i32, t0: f, h: f):
            ti.loop_config(serialize=True)
            for s in range(steps):
                src = (src0 + s) % 2
                t = t0 + s * h
                for i in range(n):
                    update(i, src, 1 - src, t, h)
                    record(i, 1 - src, s)

        @ti.kernel
        def run_step(count: ti.i32, s: ti.i32, src: ti.i32, t0: f, h: f):
            for i in range(count):
                t = t0 + s * h  # the same expression as the serial kernel's, for identical bits
                update(i, src, 1 - src, t, h)
                record(i, 1 - src, s)

        self._run_serial, self._run_step = run_serial, run_step

    def advance(self, steps: int, step0: int, h: float) -> None:
        """Advance ``steps`` substeps of size ``h`` starting at step number ``step0``.

        Probe samples of substep s (0-based within this call) land in ``fields.probe_buf[s]``.
        """
        if self.serial:
            self._run_serial(steps, self.src, step0 * h, h)
        else:
            for s in range(steps):
                self._run_step(self.model.n_nodes, s, (self.src + s) % 2, step0 * h, h)
        self.src = (self.src + steps) % 2

    def warmup(self) -> None:
        """Compile the kernels without advancing (so set-up time and run time stay apart)."""
        if self.serial:
            self._run_serial(0, self.src, 0.0, 1.0)
        else:
            self._run_step(0, 0, self.src, 0.0, 1.0)
        ti.sync()
