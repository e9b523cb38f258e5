"""What the benches share (softbody/bench/): the benchmark cloth scene, the row of results, the timing loop."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from importlib import resources
from typing import Callable, List

import numpy as np

FRAMES, SUBSTEPS, FRAME_DT = 60, 16, 1.0 / 60
#: the benchmark scene, package data (a pathlib.Path for a package installed as files, as pip does)
BENCH_SCENE = resources.files("softbody") / "scenes" / "benchmark_cloth.toml"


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
    #: the reference this row's mean y is checked against, run for the same number of frames: "numpy",
    #: "numpy + colliders", "softbody" (above REF_MAX), or "" when none; ``check``: "ok", "failed",
    #: "reference" (the row is the reference) or "unchecked"
    ref: str = ""
    ref_mean_y: float = float("nan")
    check: str = "unchecked"
    #: bytes read and written and flops per node-step, counted from the kernels (:func:`traffic`);
    #: NaN where not counted (NumPy, self-collision)
    bytes_per_node_step: float = float("nan")
    flops_per_node_step: float = float("nan")
    #: achieved: bytes_per_node_step x node_steps_per_s (GB/s), flops likewise (GFLOP/s)
    gb_per_s: float = float("nan")
    gflop_per_s: float = float("nan")
    #: this machine's limits, measured once in the same run (bench/limits.py): a stream copy of large
    #: arrays with a Taichi kernel on every thread (GB/s, bytes read + written), the f32 vector peak of a
    #: Taichi kernel of multiply-add chains on 8-lane vectors on every thread, and NumPy's f32 matrix
    #: product (GFLOP/s)
    stream_gb_per_s: float = float("nan")
    vector_peak_gflop_per_s: float = float("nan")
    matmul_gflop_per_s: float = float("nan")
    #: % of the stream copy's GB/s (gb_per_s) and of the vector peak (gflop_per_s) this row reaches
    pct_stream: float = float("nan")
    pct_vector_peak: float = float("nan")
    #: ns of wall time per node-step: 1e9 / node_steps_per_s (set from it)
    ns_per_node_step: float = float("nan")
    #: ms per frame of every timed run, in the order run (``--contended``: the rounds; else empty)
    runs_ms: List[float] = field(default_factory=list)
    #: how a softbody row's springs ran: "lanes" (the cloth as vector lanes, integrators/gridlanes.py), "csr"
    #: or "stencil"; "" for the other programs
    layout: str = ""

    def __post_init__(self):
        if self.node_steps_per_s > 0:
            self.ns_per_node_step = 1e9 / self.node_steps_per_s


def load_bench_scene(overrides=()):
    """The benchmark scene with ``overrides`` applied (see :func:`scene_overrides`)."""
    from ..scene import load_scene

    with resources.as_file(BENCH_SCENE) as path:
        return load_scene(path, overrides)


def cloth_arrays(dim: int):
    """The benchmark's cloth as plain arrays: positions, springs (i, j), rest lengths, pinned mask."""
    from ..builders.cloth import grid_pairs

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


def timed(step, frames: int, sync, reset):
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


@dataclass
class Case:
    """A variant ready to time: ``step()`` one frame, ``sync()`` wait for it, ``reset()`` to the initial
    state, ``row(seconds_per_frame, frames)`` its BenchRow after the runs."""
    step: Callable[[], None]
    sync: Callable[[], None]
    reset: Callable[[], None]
    row: Callable[[float, int], "BenchRow"]
    #: a few words on how it ran (softbody: the launches the team and the serial kernel took)
    note: Callable[[], str] = lambda: ""


def warm_up(case: Case) -> None:
    """Frames of ``case`` for WARMUP_S seconds, at least one."""
    start = time.perf_counter()
    while True:
        case.step()
        case.sync()
        if time.perf_counter() - start >= WARMUP_S:
            return


def timed_together(cases: List[Case], frames: int, rounds: int) -> List[List[float]]:
    """Warm up every case, then ``rounds`` rounds, each timing ``frames`` frames of every case in turn
    from its initial state, round k starting at case k (mod the count): the cases meet the same load,
    side by side, none always after the same neighbour.  Seconds per frame of each run, a list per case."""
    for c in cases:
        warm_up(c)
    out: List[List[float]] = [[] for _ in cases]
    for k in range(rounds):
        for q in range(len(cases)):
            c, runs = cases[(k + q) % len(cases)], out[(k + q) % len(cases)]
            c.reset()
            c.sync()
            start = time.perf_counter()
            for _ in range(frames):
                c.step()
            c.sync()
            runs.append((time.perf_counter() - start) / frames)
    return out


def parse_sizes(text: str) -> List[int]:
    """``"32,64"`` -> [32, 64]; anything else is a ValueError with a one-line message."""
    try:
        sizes = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        sizes = []
    if not sizes or min(sizes) < 3 or max(sizes) > 2048:
        raise ValueError(f"--sizes: give cloth dims between 3 and 2048, comma separated (e.g. 32,64,128); got {text!r}")
    return sizes
