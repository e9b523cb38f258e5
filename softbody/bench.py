"""``softbody bench``: the shared cloth benchmark (docs/benchmark.md), timed side by side.

For each size it times, in one process and one run:

- ``softbody``: the scene ``softbody/scenes/benchmark_cloth.toml`` (shipped in the package) through
  the real engine (gathered CSR forces fused with symplectic Euler, serial or parallel by size),
  stepping only (no output);
- ``softbody + sphere/floor``: the same cloth with a sphere and a floor;
- ``softbody + self-collision``: the same cloth with node-node contact on (radius 0.05 m);
- ``taichi scatter``: a naive Taichi version, one parallel loop over springs with atomic adds and
  one over nodes per substep, as most Taichi cloth demos are written;
- ``numpy``: a vectorised NumPy version (also the physics check: mean y after 60 frames must agree
  with softbody's within 1e-3 relative).

Reported: ms per frame (16 substeps) after compilation and WARMUP_S seconds of warm-up frames,
the fastest of REPEATS runs from the initial state (the last one's state is checked), node-steps
per second, and set-up seconds (model, fields, compilation).

The benchmark fixes dt at 1/960 s (16 substeps of a 1/60 s frame).  That is above softbody's own
stability estimate for this cloth (about 0.8 ms: the Gershgorin bound puts omega_max at 490 rad/s,
while the cloth's real highest frequency at rest is about 317 rad/s), so ``Simulation`` would warn
(StabilityWarning) about a dt the benchmark does not let the user change.  The warning is silenced
for the benchmark's own scene only; the output states the fixed dt and the estimate instead, and
the physics check against NumPy shows the runs stay stable.
"""
from __future__ import annotations

import json
import time
import warnings
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import List, Optional

import numpy as np

FRAMES, SUBSTEPS, FRAME_DT = 60, 16, 1.0 / 60
#: the benchmark scene, package data (a pathlib.Path for a package installed as files, as pip does)
BENCH_SCENE = resources.files(__package__) / "scenes" / "benchmark_cloth.toml"


@dataclass
class BenchRow:
    variant: str
    dim: int
    nodes: int
    ms_per_frame: float
    node_steps_per_s: float
    setup_s: float
    mean_y: float
    frames: int
    bytes_per_node: float = float("nan")
    #: s, softbody's stability estimate for the scene (the benchmark's dt is fixed at 1/960 s regardless)
    dt_limit: float = float("nan")


def load_bench_scene(overrides=()):
    """The benchmark scene with ``overrides`` applied (see :func:`scene_overrides`)."""
    from .scene import load_scene

    with resources.as_file(BENCH_SCENE) as path:
        return load_scene(path, overrides)


def cloth_arrays(dim: int):
    """The benchmark's cloth as plain arrays: positions, springs (i, j), rest lengths, pinned mask."""
    from .build.cloth import grid_pairs

    idx = np.arange(dim * dim)
    x = np.stack([0.1 * (idx % dim), np.zeros(dim * dim), 0.1 * (idx // dim)], axis=1)
    pairs = np.concatenate([grid_pairs(dim, dim, *d) for d in ((1, 0), (0, 1), (1, 1), (-1, 1), (2, 0), (0, 2))])
    rest = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    pinned = np.zeros(dim * dim, bool)
    pinned[[0, dim - 1]] = True
    return x, pairs, rest, pinned


def scene_overrides(dim: int, colliders: bool = False, self_collision: bool = False) -> List[str]:
    size = 0.1 * (dim - 1)
    out = [f"body.cloth.resolution=[{dim}, {dim}]", f"body.cloth.size=[{size}, {size}]"]
    if self_collision:
        out += ["body.cloth.self_collision=true", "body.cloth.radius=0.05", "simulation.node_contact_stiffness=1000"]
    if colliders:
        c = size / 2
        out += [f'collider=[{{ name = "ball", shape = "sphere", center = [{c}, {-0.3 * size}, {0.6 * size}], '
                f'radius = {0.25 * size}, stiffness = 1e4, damping = 1.0, friction = 0.3 }}, '
                f'{{ name = "floor", shape = "plane", point = [0, {-0.7 * size}, 0], stiffness = 1e4, '
                f'damping = 1.0, friction = 0.3 }}]']
    return out


#: seconds of frames run before timing: the other core of this VM wakes slowly (~3.5 ms) until
#: it has been woken often, so the first frames after a pause run on one core
WARMUP_S = 0.3
#: timed runs of each variant; the fastest counts (the host's load comes and goes)
REPEATS = 3


def _timed(step, frames: int, sync, reset):
    """Warm up (frames for WARMUP_S seconds, at least one), then REPEATS times ``reset()`` to the
    initial state and time ``frames`` frames from it; returns the fastest, in seconds per frame."""
    start = time.perf_counter()
    while True:
        step()
        sync()
        if time.perf_counter() - start >= WARMUP_S:
            break
    best = float("inf")
    for _ in range(REPEATS):
        reset()
        sync()
        start = time.perf_counter()
        for _ in range(frames):
            step()
        sync()
        best = min(best, (time.perf_counter() - start) / frames)
    return best


def bench_softbody(dim: int, colliders: bool = False, arch: str = "cpu", frames: int = FRAMES,
                   self_collision: bool = False):
    import taichi as ti

    from .simulation import Simulation, StabilityWarning

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        # dt = 1/960 s is the benchmark's, above the (conservative) estimate: stated in the output instead
        warnings.simplefilter("ignore", StabilityWarning)
        sim = Simulation(load_bench_scene(scene_overrides(dim, colliders, self_collision)), arch=arch)
    setup = time.perf_counter() - t0
    integ, h = sim.integrator, sim.timing.dt
    assert sim.timing.steps_per_frame == SUBSTEPS
    state = {"step": 0}

    def step():
        integ.advance(SUBSTEPS, state["step"], h)
        state["step"] += SUBSTEPS

    def reset():
        sim.restart()
        state["step"] = 0

    spf = _timed(step, frames, ti.sync, reset)
    y = float(sim.fields.node_x.to_numpy()[integ.src][:, 1].mean())
    name = ("softbody + sphere/floor" if colliders else "softbody + self-collision" if self_collision
            else "softbody")
    return BenchRow(name, dim, dim * dim, 1e3 * spf, dim * dim * SUBSTEPS / spf, setup, y, frames,
                    sim.fields.nbytes() / (dim * dim), sim.stability.dt_limit)


def bench_numpy(dim: int, frames: int = FRAMES):
    """Vectorised NumPy symplectic Euler in float32, the physics reference."""
    t0 = time.perf_counter()
    x0, pairs, rest, pinned = cloth_arrays(dim)
    x = x0.astype(np.float32)
    v = np.zeros_like(x)
    i, j = pairs[:, 0], pairs[:, 1]
    rest = rest.astype(np.float32)
    k, c, m, h = np.float32(1000.0), np.float32(10.0), np.float32(0.1), np.float32(FRAME_DT / SUBSTEPS)
    g = np.array([0, -9.81, 0], np.float32)
    free = (~pinned)[:, None].astype(np.float32)
    n = len(x)

    def substep():
        nonlocal x, v
        d = x[i] - x[j]
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        u = d / length[:, None]
        s = k * (length - rest) + c * np.einsum("ij,ij->i", u, v[i] - v[j])
        f = (s[:, None] * u).astype(np.float32)
        force = np.zeros_like(x)
        for a in range(3):
            force[:, a] = np.bincount(j, f[:, a], n) - np.bincount(i, f[:, a], n)
        v = v + free * (h * (force / m + g))
        x = x + h * v

    def step():
        for _ in range(SUBSTEPS):
            substep()

    def reset():
        nonlocal x, v
        x, v = x0.astype(np.float32), np.zeros_like(x)

    setup = time.perf_counter() - t0
    spf = _timed(step, frames, lambda: None, reset)
    return BenchRow("numpy", dim, n, 1e3 * spf, n * SUBSTEPS / spf, setup, float(x[:, 1].mean()), frames)


def bench_scatter(dim: int, frames: int = FRAMES):
    """The naive Taichi way: atomics over springs, then integrate, two parallel launches a substep."""
    import taichi as ti

    t0 = time.perf_counter()
    x0, pairs, rest0, pinned0 = cloth_arrays(dim)
    n, s = len(x0), len(pairs)
    X, V, F = (ti.Vector.field(3, ti.f32, n) for _ in range(3))
    ij = ti.Vector.field(2, ti.i32, s)
    rest = ti.field(ti.f32, s)
    pinned = ti.field(ti.i32, n)
    X.from_numpy(x0.astype(np.float32))
    ij.from_numpy(pairs.astype(np.int32))
    rest.from_numpy(rest0.astype(np.float32))
    pinned.from_numpy(pinned0.astype(np.int32))
    h = FRAME_DT / SUBSTEPS

    @ti.kernel
    def springs():
        for e in range(s):
            a, b = ij[e][0], ij[e][1]
            d = X[a] - X[b]
            length = d.norm()
            u = d / length
            f = -(1000.0 * (length - rest[e]) + 10.0 * u.dot(V[a] - V[b])) * u
            F[a] += f
            F[b] -= f

    @ti.kernel
    def integrate():
        for q in range(n):
            if pinned[q] == 0:
                V[q] += h * (F[q] / 0.1 + ti.Vector([0.0, -9.81, 0.0]))
                X[q] += h * V[q]
            F[q] = ti.Vector([0.0, 0.0, 0.0])

    def step():
        for _ in range(SUBSTEPS):
            springs()
            integrate()

    def reset():
        X.from_numpy(x0.astype(np.float32))
        V.fill(0)
        F.fill(0)

    step()
    ti.sync()
    setup = time.perf_counter() - t0
    spf = _timed(step, frames, ti.sync, reset)
    return BenchRow("taichi scatter", dim, n, 1e3 * spf, n * SUBSTEPS / spf, setup,
                    float(X.to_numpy()[:, 1].mean()), frames)


def run_bench(sizes=(32, 64, 128, 256), arch: str = "cpu", numpy_max: int = 128, log=print) -> List[BenchRow]:
    """Time every variant at every size; NumPy only up to ``numpy_max`` (it is slow)."""
    from . import runtime

    runtime.ensure("f32", arch)
    rows: List[BenchRow] = []
    log(f"{'variant':<26}{'dim':>5}{'nodes':>9}{'ms/frame':>10}{'Mnode-steps/s':>15}{'setup s':>9}{'mean y':>10}"
        f"{'B/node':>8}")
    for dim in sizes:
        short = FRAMES if dim <= 64 else 20  # the slow variants get fewer timed frames at large sizes
        here = [bench_softbody(dim, arch=arch), bench_softbody(dim, colliders=True, arch=arch),
                bench_softbody(dim, self_collision=True, arch=arch, frames=short), bench_scatter(dim, frames=short)]
        if dim <= numpy_max:
            here.append(bench_numpy(dim))
        for r in here:
            log(f"{r.variant:<26}{r.dim:>5}{r.nodes:>9}{r.ms_per_frame:>10.2f}{r.node_steps_per_s / 1e6:>15.2f}"
                f"{r.setup_s:>9.2f}{r.mean_y:>10.4f}{r.bytes_per_node:>8.0f}")
        base = here[0]
        for r in here[1:]:
            log(f"{'':<5}{r.variant} / softbody: {r.ms_per_frame / base.ms_per_frame:.2f}x time")
        rows += here
    limits = [r.dt_limit for r in rows if np.isfinite(r.dt_limit)]
    if limits:
        log(f"dt = 1/{round(SUBSTEPS / FRAME_DT)} s ({SUBSTEPS} substeps a frame), fixed by the benchmark: above softbody's "
            f"stability estimate for these scenes ({1e3 * min(limits):.3g} to {1e3 * max(limits):.3g} ms, a conservative "
            f"bound),\nso its dt warning is not shown; the physics check against NumPy tests the result")
    return rows


def check_physics(rows: List[BenchRow]) -> List[str]:
    """Mean y of softbody against the NumPy reference (and the scatter version), 1e-3 relative."""
    problems = []
    for r in rows:
        if r.variant in ("numpy", "taichi scatter") and r.frames == FRAMES:
            ref = next(b for b in rows if b.variant == "softbody" and b.dim == r.dim)
            rel = abs(ref.mean_y - r.mean_y) / abs(r.mean_y)
            if not rel <= 1e-3:
                problems.append(f"dim {r.dim}: softbody mean y {ref.mean_y:.5f} vs {r.variant} {r.mean_y:.5f} "
                                f"({rel:.1e} relative, allowed 1e-3)")
    return problems


def plot(rows: List[BenchRow], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for variant in dict.fromkeys(r.variant for r in rows):
        pts = [(r.nodes, r.ms_per_frame) for r in rows if r.variant == variant]
        ax.loglog(*zip(*pts), "o-", label=variant)
    ax.set_xlabel("nodes")
    ax.set_ylabel("ms per frame (16 substeps)")
    ax.set_title("Shared cloth benchmark, every variant timed in one run (lower is better)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(sizes, json_path: Optional[str], plot_path: Optional[str], arch: str = "cpu") -> int:
    rows = run_bench(sizes, arch=arch)
    problems = check_physics(rows)
    for p in problems:
        print(f"physics check failed: {p}")
    if json_path:
        Path(json_path).write_text(json.dumps([asdict(r) for r in rows], indent=1))
    if plot_path:
        plot(rows, Path(plot_path))
    return 1 if problems else 0


def parse_sizes(text: str) -> List[int]:
    """``"32,64"`` -> [32, 64]; anything else is a ValueError with a one-line message."""
    try:
        sizes = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        sizes = []
    if not sizes or min(sizes) < 3 or max(sizes) > 2048:
        raise ValueError(f"--sizes: give cloth dims between 3 and 2048, comma separated (e.g. 32,64,128); got {text!r}")
    return sizes
