"""The attempts of docs/benchmark.md, "Under contention": variants of the team run timed beside auto and serial.

    python benchmarks/contended.py DIMS BUSY VARIANTS [ROUNDS]
    python benchmarks/contended.py 64,128,256 2 auto,serial,serial2,loops,spin14,warp 16

BUSY busy processes (Python loops) compete while every variant of a size is timed in ROUNDS interleaved
rounds (bench.core.timed_together; frames a round as ``softbody bench --contended``).  Variants:

- ``auto``, ``serial``, ``parallel``: the scene's ``simulation.execution``; ``serial2`` a second serial
  row, the noise floor;
- ``early``: Pace's first trial of the serial kernel after PACE_TRIAL team launches instead of PACE_EVERY;
- ``gated``: the serial kernel for every launch while every core has another runnable task
  (``procs_running`` of /proc/stat less this thread, mean of the last 4 launches), else Pace;
- ``loops``: no team kernel: Taichi's parallel range-for, a loop a pass, one launch a step;
- ``spinK``: the team kernel with SPIN_LIMIT 2**K;
- ``warp``: warp's CPU cloth (bench --peers' kernels), where installed.

Prints, per size, each variant's fastest and median ms per frame, its median over serial's, whether
softbody's rows ended with serial's bits, and the launches each Pace gave each kernel.
"""
import os
import subprocess
import sys
import time

import numpy as np

import softbody.integrators.base as base
from softbody import runtime
from softbody.bench import cloth, core, peers


def others_running() -> int:
    """Runnable tasks on the machine now, less this thread (``procs_running`` of /proc/stat)."""
    with open("/proc/stat") as f:
        for line in f:
            if line.startswith("procs_running"):
                return int(line.split()[1]) - 1
    return 0


class EarlyPace(base.Pace):
    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.countdown = base.PACE_TRIAL + 1


class GatedPace(base.Pace):
    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.samples = []

    def launch(self, steps, src, s0, lo, t0, h):
        self.samples = (self.samples + [others_running()])[-4:]
        if sum(self.samples) / len(self.samples) >= (os.cpu_count() or 1):
            self.used["serial"] += 1
            return self.kernels["serial"](steps, src, s0, lo, t0, h)
        return super().launch(steps, src, s0, lo, t0, h)


def patched(name, value, dim):
    """A parallel softbody case built while ``base.<name>`` is ``value``."""
    old = getattr(base, name)
    setattr(base, name, value)
    try:
        return cloth.softbody_case(dim, execution="parallel")
    finally:
        setattr(base, name, old)


def make(v: str, dim: int):
    if v == "warp":
        return peers.warp_case(dim)
    if v == "serial2":
        return cloth.softbody_case(dim, execution="serial")
    if v == "early":
        return patched("Pace", EarlyPace, dim)
    if v == "gated":
        return patched("Pace", GatedPace, dim)
    if v == "loops":
        return patched("team_size", lambda: 0, dim)
    if v.startswith("spin"):
        return patched("SPIN_LIMIT", 1 << int(v[4:]), dim)
    return cloth.softbody_case(dim, execution=v)


def main(dims, busy: int, variants, rounds: int) -> None:
    runtime.ensure("f32", "cpu")
    ser = variants.index("serial")
    procs = [subprocess.Popen([sys.executable, "-c", cloth.BUSY]) for _ in range(busy)]
    try:
        time.sleep(1.0)
        print(f"{busy} busy, load {os.getloadavg()[0]:.2f}", flush=True)
        for dim in dims:
            cases = [make(v, dim) for v in variants]
            frames = cloth.contended_frames(dim)
            runs = core.timed_together(cases, frames, rounds)
            ys = [c.row(min(r), frames).mean_y for c, r in zip(cases, runs)]
            same = all(y == ys[ser] for v, y in zip(variants, ys) if v != "warp")
            print(f"dim {dim:4d} " + "  ".join(f"{v} {1e3 * min(r):7.2f}/{1e3 * np.median(r):7.2f}"
                                               for v, r in zip(variants, runs)), "| median/serial",
                  " ".join(f"{v} {np.median(r) / np.median(runs[ser]):.2f}" for v, r in zip(variants, runs)),
                  "| bits", same, "|", "; ".join(f"{v}: {c.note()}" for v, c in zip(variants, cases) if c.note()),
                  flush=True)
    finally:
        for p in procs:
            p.kill()
            p.wait()
    print(f"load at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main([int(d) for d in sys.argv[1].split(",")], int(sys.argv[2]), sys.argv[3].split(","),
         int(sys.argv[4]) if len(sys.argv) > 4 else 12)
