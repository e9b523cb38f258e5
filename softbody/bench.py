"""``softbody bench``: the shared cloth benchmark (docs/benchmark.md), timed side by side.

For each size it times, in one process and one run:

- ``softbody``: the scene ``softbody/scenes/benchmark_cloth.toml`` (shipped in the package) through
  the real engine (gathered CSR forces fused with symplectic Euler, serial or parallel by size),
  stepping only (no output);
- ``softbody + sphere/floor``: the same cloth with a sphere and a floor;
- ``softbody + self-collision``: the same cloth with node-node contact on (radius 0.05 m);
- ``taichi scatter``: a naive Taichi version, one parallel loop over springs with atomic adds and
  one over nodes per substep, as most Taichi cloth demos are written;
- ``numpy``: a vectorised NumPy version;
- with ``peers`` (``softbody bench --peers``): ``warp`` (NVIDIA warp's CPU device, two kernels
  of our own: springs with atomic adds, then integrate) and ``newton`` (Newton's ModelBuilder and
  SolverSemiImplicit), each where installed (``pip install '.[peers]'``), said and skipped otherwise.

Every row is checked: its mean y must agree within REL_TOL (1e-3) relative with a reference run of
the same number of frames (an untimed NumPy run of the plain cloth, or of the cloth with the sphere
and floor under softbody's contact law; above REF_MAX, softbody's own plain run); a mismatch is one
line naming the variant and exit code 1.

Reported: ms per frame (16 substeps) after compilation and WARMUP_S seconds of warm-up frames,
the fastest of REPEATS runs from the initial state (the last one's state is checked), node-steps
per second, set-up seconds (model, fields, compilation), and bytes and flops per node-step counted
from the kernels (:func:`traffic`) with the GB/s and GFLOP/s they make, beside this machine's stream
copy bandwidth and matrix-product rate measured in the same run (:func:`machine_limits`).

The benchmark fixes dt at 1/960 s (16 substeps of a 1/60 s frame).  That is above softbody's own
stability estimate for this cloth (about 0.8 ms: the Gershgorin bound puts omega_max at 490 rad/s,
while the cloth's real highest frequency at rest is about 317 rad/s), so ``Simulation`` would warn
(StabilityWarning) about a dt the benchmark does not let the user change.  The warning is silenced
for the benchmark's own scene only; the output states the fixed dt and the estimate instead, and
the physics checks show the runs stay stable.
"""
from __future__ import annotations

import json
import math
import sys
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
    #: this machine's limits, measured once in the same run (:func:`machine_limits`): a stream copy of
    #: large arrays with a Taichi kernel on every thread (GB/s, bytes read + written) and NumPy's f32
    #: matrix product (GFLOP/s)
    stream_gb_per_s: float = float("nan")
    matmul_gflop_per_s: float = float("nan")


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
                   self_collision: bool = False, stencils: bool = False, execution: str = "auto"):
    """One softbody row; ``stencils`` runs the cloth's springs as stencils (build/stencil.py, off by default);
    ``execution`` is the scene's ``simulation.execution`` ("auto": serial up to 500 nodes, else the team)."""
    import taichi as ti

    from .build import stencil
    from .simulation import Simulation, StabilityWarning

    t0 = time.perf_counter()
    old, stencil.ENABLED = stencil.ENABLED, stencils or stencil.ENABLED
    try:
        with warnings.catch_warnings():
            # dt = 1/960 s is the benchmark's, above the (conservative) estimate: stated in the output instead
            warnings.simplefilter("ignore", StabilityWarning)
            over = scene_overrides(dim, colliders, self_collision) + [f'simulation.execution="{execution}"']
            sim = Simulation(load_bench_scene(over), arch=arch)
    finally:
        stencil.ENABLED = old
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
    y = float(sim.fields.node_x.to_numpy()[integ.src, :sim.model.n_nodes, 1].mean())
    name = ("softbody + sphere/floor" if colliders else "softbody + self-collision" if self_collision
            else "softbody stencil" if stencils else "softbody")
    if execution != "auto":
        name += f" {execution}"
    return BenchRow(name, dim, dim * dim, 1e3 * spf, dim * dim * SUBSTEPS / spf, setup, y, frames,
                    sim.fields.nbytes() / (dim * dim), sim.stability.dt_limit)


def collider_arrays(dim: int):
    """The sphere and floor of ``scene_overrides(dim, colliders=True)`` as plain values:
    (centre, radius) of the sphere, the floor's height, and the stiffness, damping and friction both have."""
    size = 0.1 * (dim - 1)
    return (np.array([size / 2, -0.3 * size, 0.6 * size]), 0.25 * size), -0.7 * size, (1e4, 1.0, 0.3)


def numpy_cloth(dim: int, colliders: bool = False):
    """The benchmark cloth in vectorised NumPy, float32 symplectic Euler; with ``colliders``, the sphere
    and floor with softbody's penalty law (docs/benchmark.md): penetration d = -phi (node radius 0),
    f_n = k d - c v.n when positive, then Coulomb friction against the slip after the step, capped at
    the force that stops it in the step (the sphere first, then the floor, each capped using every
    force before it).  Returns ``(step, reset, mean_y)``: one frame, back to the start, mean height."""
    x0, pairs, rest, pinned = cloth_arrays(dim)
    x = x0.astype(np.float32)
    v = np.zeros_like(x)
    i, j = pairs[:, 0], pairs[:, 1]
    rest = rest.astype(np.float32)
    k, c, m, h = np.float32(1000.0), np.float32(10.0), np.float32(0.1), np.float32(FRAME_DT / SUBSTEPS)
    g = np.array([0, -9.81, 0], np.float32)
    free = (~pinned)[:, None].astype(np.float32)
    n = len(x)
    f32 = np.float32
    if colliders:
        (centre, radius), floor_y, (ck, cc, mu) = collider_arrays(dim)
        centre, radius, floor_y, ck, cc, mu = (f32(a) if np.ndim(a) == 0 else a.astype(f32)
                                               for a in (centre, radius, floor_y, ck, cc, mu))
        inv_m = free[:, 0] / m

    def contact(force):
        for kind in ("sphere", "floor"):
            if kind == "sphere":
                r = x - centre
                dist = np.sqrt(np.einsum("ij,ij->i", r, r))
                phi, nrm = dist - radius, r / np.maximum(dist, f32(1e-12))[:, None]
            else:
                phi, nrm = x[:, 1] - floor_y, np.broadcast_to(np.array([0, 1, 0], f32), x.shape)
            pen = -phi
            vn = np.einsum("ij,ij->i", v, nrm)
            fn = ck * pen - cc * vn
            on = (pen > 0) & (fn > 0) & (free[:, 0] > 0)
            if not on.any():
                continue
            fn = np.where(on, fn, f32(0))
            force = force + fn[:, None] * nrm
            trial = v + (h * inv_m)[:, None] * force
            trial_t = trial - np.einsum("ij,ij->i", trial, nrm)[:, None] * nrm
            speed = np.sqrt(np.einsum("ij,ij->i", trial_t, trial_t))
            slip = on & (speed > 0)
            cap = np.divide(speed, h * inv_m, out=np.full(n, np.inf, f32), where=slip)
            ft = np.where(slip, np.minimum(mu * fn, cap), f32(0))
            force = force - (ft / np.where(slip, speed, f32(1)))[:, None] * trial_t
        return force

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
        if colliders:
            force = (force + m * g).astype(f32)
            v = v + free * (h * (contact(force) / m))
        else:
            v = v + free * (h * (force / m + g))
        x = x + h * v

    def step():
        for _ in range(SUBSTEPS):
            substep()

    def reset():
        nonlocal x, v
        x, v = x0.astype(np.float32), np.zeros_like(x)

    return step, reset, lambda: float(x[:, 1].mean())


def bench_numpy(dim: int, frames: int = FRAMES):
    """Vectorised NumPy symplectic Euler in float32 (:func:`numpy_cloth`), timed like the others."""
    t0 = time.perf_counter()
    step, reset, mean_y = numpy_cloth(dim)
    setup = time.perf_counter() - t0
    spf = _timed(step, frames, lambda: None, reset)
    n = dim * dim
    return BenchRow("numpy", dim, n, 1e3 * spf, n * SUBSTEPS / spf, setup, mean_y(), frames)


def numpy_reference(dim: int, frame_counts, colliders: bool = False) -> dict:
    """{frames: mean y after that many frames} from one untimed NumPy run of the cloth (and colliders)."""
    step, _reset, mean_y = numpy_cloth(dim, colliders)
    out, done = {}, 0
    for want in sorted(set(frame_counts)):
        while done < want:
            step()
            done += 1
        out[want] = mean_y()
    return out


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


# ---------------------------------------------------------------------------------------------
# peers (bench --peers): the same cloth in warp (own kernels) and in Newton (SolverSemiImplicit), when
# installed (pip install '.[peers]'); both on the CPU, in this process, timed as the variants above
# ---------------------------------------------------------------------------------------------

#: the peers, in table order, and the module each needs
PEERS = {"warp": "warp", "newton": "newton"}


def have_peer(name: str) -> bool:
    """``name`` ("warp" or "newton") can be imported here."""
    import importlib.util

    return importlib.util.find_spec(PEERS[name]) is not None


def _warp():
    """warp, initialised quietly, its CPU the default device."""
    import contextlib
    import io
    import os
    import sys

    sys.stderr.flush()
    saved = os.dup(2)
    try:  # warp's native library says on fd 2 that there is no CUDA driver: the CPU is all it is asked for
        with open(os.devnull, "w") as null, contextlib.redirect_stdout(io.StringIO()):
            os.dup2(null.fileno(), 2)
            import warp as wp

            wp.config.log_level = wp.LOG_WARNING  # no banner, no "Module ... load" lines
            wp.init()
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    wp.set_device("cpu")
    return wp


def peer_version(name: str) -> str:
    from importlib import metadata

    try:
        return metadata.version({"warp": "warp-lang", "newton": "newton"}[name])
    except metadata.PackageNotFoundError:
        return "?"


_WARP_KERNELS = {}


def _warp_kernels(wp):
    """The two kernels of the warp peer: a scatter pass over springs (atomic adds), then symplectic Euler."""
    if not _WARP_KERNELS:
        @wp.kernel
        def warp_springs(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), ia: wp.array(dtype=wp.int32),
                         ib: wp.array(dtype=wp.int32), rest: wp.array(dtype=wp.float32), k: wp.float32,
                         c: wp.float32, f: wp.array(dtype=wp.vec3)):
            e = wp.tid()
            a = ia[e]
            b = ib[e]
            d = x[a] - x[b]
            length = wp.length(d)
            u = d / length
            fs = u * (k * (length - rest[e]) + c * wp.dot(u, v[a] - v[b]))  # on b; -fs on a
            wp.atomic_sub(f, a, fs)
            wp.atomic_add(f, b, fs)

        @wp.kernel
        def warp_integrate(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), f: wp.array(dtype=wp.vec3),
                           free: wp.array(dtype=wp.float32), inv_m: wp.float32, g: wp.vec3, h: wp.float32):
            q = wp.tid()
            v1 = v[q] + free[q] * h * (f[q] * inv_m + g)
            v[q] = v1
            x[q] = x[q] + h * v1
            f[q] = wp.vec3(0.0, 0.0, 0.0)

        _WARP_KERNELS.update(springs=warp_springs, integrate=warp_integrate)
    return _WARP_KERNELS


def bench_warp(dim: int, frames: int = FRAMES) -> BenchRow:
    """The cloth in NVIDIA warp on its CPU device: one kernel over springs that adds each spring's
    force to its two nodes with atomics, one that integrates (symplectic Euler, f32), two launches a
    substep, as warp's own cloth example is written.  Pinned nodes get no velocity change."""
    t0 = time.perf_counter()
    wp = _warp()
    kern = _warp_kernels(wp)
    x0, pairs, rest0, pinned = cloth_arrays(dim)
    n, s = len(x0), len(pairs)
    x = wp.array(x0.astype(np.float32), dtype=wp.vec3)
    v = wp.zeros(n, dtype=wp.vec3)
    f = wp.zeros(n, dtype=wp.vec3)
    ia = wp.array(pairs[:, 0].astype(np.int32), dtype=wp.int32)
    ib = wp.array(pairs[:, 1].astype(np.int32), dtype=wp.int32)
    rest = wp.array(rest0.astype(np.float32), dtype=wp.float32)
    free = wp.array((~pinned).astype(np.float32), dtype=wp.float32)
    h, g = FRAME_DT / SUBSTEPS, wp.vec3(0.0, -9.81, 0.0)

    def step():
        for _ in range(SUBSTEPS):
            wp.launch(kern["springs"], dim=s, inputs=[x, v, ia, ib, rest, 1000.0, 10.0, f])
            wp.launch(kern["integrate"], dim=n, inputs=[x, v, f, free, 10.0, g, h])

    def reset():
        x.assign(x0.astype(np.float32))
        v.zero_()
        f.zero_()

    step()  # compiles (or loads from warp's kernel cache)
    wp.synchronize()
    reset()
    setup = time.perf_counter() - t0
    spf = _timed(step, frames, wp.synchronize, reset)
    return BenchRow("warp", dim, n, 1e3 * spf, n * SUBSTEPS / spf, setup, float(x.numpy()[:, 1].mean()), frames)


def bench_newton(dim: int, frames: int = FRAMES) -> BenchRow:
    """The cloth in Newton on the CPU: ModelBuilder (y up, gravity -9.81) with one particle a node
    (mass 0 for the two pinned corners, which Newton leaves unmoved) and ``add_spring(i, j, ke=1000,
    kd=10)`` for every spring (rest length from the start positions), SolverSemiImplicit stepping
    ``solver.step(state_in, state_out, control, None, dt)`` 16 times a frame with the forces cleared
    before each.  Newton's damped spring is the benchmark's (k (l - l0) + c u . (v_i - v_j) along u).
    Particle-particle contact is off (``model.particle_grid = None``); no shapes, no contacts."""
    t0 = time.perf_counter()
    wp = _warp()
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        import newton

    x0, pairs, _rest, pinned = cloth_arrays(dim)
    n = len(x0)
    builder = newton.ModelBuilder(up_axis=newton.Axis.Y, gravity=(0.0, -9.81, 0.0))
    for q in range(n):
        builder.add_particle(tuple(float(c) for c in x0[q]), (0.0, 0.0, 0.0), 0.0 if pinned[q] else 0.1,
                             radius=0.01)
    for a, b in pairs:
        builder.add_spring(int(a), int(b), ke=1000.0, kd=10.0, control=0.0)
    model = builder.finalize(device="cpu")
    model.particle_grid = None
    solver = newton.solvers.SolverSemiImplicit(model)
    states = [model.state(), model.state()]
    control = model.control()
    q0 = states[0].particle_q.numpy().copy()
    h = FRAME_DT / SUBSTEPS

    def step():
        for _ in range(SUBSTEPS):
            a, b = states
            a.clear_forces()
            solver.step(a, b, control, None, h)
            states.reverse()

    def reset():
        for st in states:
            st.particle_q.assign(q0)
            st.particle_qd.zero_()
            st.clear_forces()

    step()
    wp.synchronize()
    reset()
    setup = time.perf_counter() - t0
    spf = _timed(step, frames, wp.synchronize, reset)
    y = float(states[0].particle_q.numpy()[:, 1].mean())
    return BenchRow("newton", dim, n, 1e3 * spf, n * SUBSTEPS / spf, setup, y, frames)


#: NumPy references (untimed) are run up to this dim; above, the plain softbody run is the reference
REF_MAX = 256
#: relative tolerance of every physics check (mean y against the reference of the same frame count)
REL_TOL = 1e-3

F4 = I4 = 4  # bytes of an f32 and of an i32


def traffic(variant: str, nodes: int, springs: int):
    """(bytes, flops) per node-step of ``variant``'s kernels on a cloth of ``nodes`` nodes and ``springs``
    springs, counted from the code (docs/benchmark.md, "Bytes and flops"): every array element a pass
    reads or writes counted once per pass (a read-modify-write twice), f32 and i32 4 bytes; sqrt and
    division one flop each.  (NaN, NaN) where not counted."""
    n, s = nodes, springs
    if variant in ("softbody", "softbody + sphere/floor"):
        # spring pass: spring_ij (2 i32), k, c, rest, spring_f written (4 f32) per spring; x, v per node
        # node pass: adj_offset, adj_split, x, v, inv_m, m, node_dissipated (r + w), x', v' per node;
        #            adj_spring and spring_f (4 f32) per CSR entry, two entries per spring
        b = s * (2 * I4 + 3 * F4 + 4 * F4) + n * 6 * F4 + n * (2 * I4 + 6 * F4 + 2 * F4 + 2 * F4 + 6 * F4) \
            + 2 * s * (I4 + 4 * F4)
        fl = 29 * s + 2 * s * 5 + 21 * n
        if variant != "softbody":  # node_pen_max read and written; the two distance tests
            b += n * 2 * F4
            fl += 20 * n
        return b / n, fl / n
    if variant == "softbody stencil":
        # one node pass: x, v read, the stencil mask, inv_m, m, node_dissipated (r + w), x', v' per node;
        # each spring evaluated at both ends (34 flops an end), 21 a node as the CSR node pass
        return (6 * F4 + I4 + 2 * F4 + 2 * F4 + 6 * F4), (2 * s * 34 + 21 * n) / n
    if variant in ("taichi scatter", "warp"):
        # spring pass: the spring's ends (2 i32) and rest length; x, v read and F added to (r + w) per node
        # integrate: pinned flag, F read and zeroed, v and x read and written per node
        b = s * (2 * I4 + F4) + n * (6 * F4 + 6 * F4) + n * (F4 + 6 * F4 + 6 * F4 + 6 * F4)
        return b / n, (33 * s + (19 if variant == "warp" else 18) * n) / n
    if variant == "newton":
        # eval_spring: spring_indices (2 int), rest length, ke, kd per spring; q, qd read, f added to per node
        # integrate_particles: q, qd, f, inv_mass, flags, world read, q', qd' written; clear_forces writes f
        b = s * (2 * I4 + 3 * F4) + n * (6 * F4 + 6 * F4) + n * (9 * F4 + 3 * I4 + 6 * F4) + n * 3 * F4
        return b / n, (33 * s + 28 * n) / n
    return float("nan"), float("nan")


def machine_limits(arch: str = "cpu", elements: int = 1 << 24, log=print):
    """(stream GB/s, matmul GFLOP/s) of this machine now: the best of 5 copies of an ``elements``-long
    f32 Taichi field into another (64 MiB each, far above any cache; 8 bytes an element, read and
    written) on the runtime's threads (SOFTBODY_THREADS), and the best of 3 NumPy f32 1024 x 1024 matrix products."""
    import taichi as ti

    a, b = ti.field(ti.f32, shape=elements), ti.field(ti.f32, shape=elements)

    @ti.kernel
    def fill():
        for q in a:
            a[q] = q * 1e-7

    @ti.kernel
    def copy():
        for q in a:
            b[q] = a[q]

    fill()
    copy()
    ti.sync()
    best = float("inf")
    for _ in range(5):
        t = time.perf_counter()
        copy()
        ti.sync()
        best = min(best, time.perf_counter() - t)
    stream = 8 * elements / best / 1e9
    m = np.random.default_rng(0).random((1024, 1024), dtype=np.float32)
    m @ m
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        m @ m
        best = min(best, time.perf_counter() - t)
    matmul = 2 * 1024 ** 3 / best / 1e9
    log(f"machine limits measured in this run: stream copy {stream:.1f} GB/s (Taichi, the runtime's threads, 2 x 64 MiB), "
        f"matrix product {matmul:.1f} GFLOP/s (NumPy f32, 1024 x 1024)")
    return stream, matmul


def softbody_reference(dim: int, frames: int, arch: str = "cpu") -> float:
    """Mean y of the plain cloth through softbody after ``frames`` frames (untimed): the reference above REF_MAX."""
    from .simulation import Simulation, StabilityWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StabilityWarning)
        sim = Simulation(load_bench_scene(scene_overrides(dim)), arch=arch)
    integ, h = sim.integrator, sim.timing.dt
    for fr in range(frames):
        integ.advance(SUBSTEPS, fr * SUBSTEPS, h)
    return float(sim.fields.node_x.to_numpy()[integ.src, :sim.model.n_nodes, 1].mean())


def _reference_kind(variant: str) -> str:
    return "colliders" if variant == "softbody + sphere/floor" else "plain"


def attach_references(here: List[BenchRow], dim: int, arch: str = "cpu", log=print) -> None:
    """Give every row of one size its reference mean y for its own frame count: NumPy (the plain cloth,
    or the cloth with the sphere and floor) up to REF_MAX, run untimed; above it, softbody's plain run
    (60 frames: the softbody row itself; fewer: an untimed softbody run) and no reference for the
    colliders.  The self-collision variant is checked against the plain cloth: on this scene its
    contacts do not change the mean height beyond the tolerance."""
    want = {}
    for r in here:
        want.setdefault(_reference_kind(r.variant), set()).add(r.frames)
    refs = {}
    if dim <= REF_MAX:
        for kind, counts in want.items():
            got = numpy_reference(dim, counts, colliders=kind == "colliders")
            refs.update({(kind, fr): (y, "numpy" if kind == "plain" else "numpy + colliders") for fr, y in got.items()})
    else:
        base = next(r for r in here if r.variant == "softbody")
        for fr in want.get("plain", ()):
            y = base.mean_y if fr == base.frames else softbody_reference(dim, fr, arch)
            refs[("plain", fr)] = (y, "softbody")
    for r in here:
        key = (_reference_kind(r.variant), r.frames)
        if key not in refs:
            r.ref, r.check = "", "unchecked"
            continue
        r.ref_mean_y, r.ref = refs[key]
        if r.ref == "softbody" and r.variant == "softbody":
            r.check = "reference"
        else:
            rel = abs(r.mean_y - r.ref_mean_y) / abs(r.ref_mean_y)
            r.check = "ok" if rel <= REL_TOL else "failed"


def run_bench(sizes=(32, 64, 128, 256), arch: str = "cpu", numpy_max: int = 128, peers: bool = False,
              log=print) -> List[BenchRow]:
    """Time every variant at every size; NumPy only up to ``numpy_max`` (it is slow); warp and Newton
    too with ``peers`` (each where installed).  Every row is checked against a reference of its own
    frame count (:func:`attach_references`)."""
    from . import runtime

    runtime.ensure("f32", arch)
    use = []
    if peers:
        for name in PEERS:
            if have_peer(name):
                use.append(name)
                log(f"peer {name} {peer_version(name)}: the same cloth on its CPU device, timed in this run")
            else:
                log(f"peer {name} is not installed (pip install '.[peers]'): its rows are skipped")
    stream, matmul = machine_limits(arch, log=log)
    rows: List[BenchRow] = []
    log(f"{'variant':<26}{'dim':>5}{'nodes':>9}{'frames':>7}{'ms/frame':>10}{'Mnode-steps/s':>15}{'setup s':>9}"
        f"{'mean y':>10}{'ref y':>10}{'check':>10}{'B/node':>8}{'B/n-step':>9}{'GB/s':>7}{'GFLOP/s':>8}")
    for dim in sizes:
        short = FRAMES if dim <= 64 else 20  # the slow variants get fewer timed frames at large sizes
        here = [bench_softbody(dim, arch=arch), bench_softbody(dim, arch=arch, stencils=True),
                bench_softbody(dim, colliders=True, arch=arch),
                bench_softbody(dim, self_collision=True, arch=arch, frames=short), bench_scatter(dim, frames=short)]
        if dim <= numpy_max:
            here.append(bench_numpy(dim))
        if "warp" in use:
            here.append(bench_warp(dim, frames=short))
        if "newton" in use:
            here.append(bench_newton(dim, frames=short))
        attach_references(here, dim, arch, log)
        springs = len(cloth_arrays(dim)[1])
        for r in here:
            r.bytes_per_node_step, r.flops_per_node_step = traffic(r.variant, r.nodes, springs)
            r.gb_per_s = r.bytes_per_node_step * r.node_steps_per_s / 1e9
            r.gflop_per_s = r.flops_per_node_step * r.node_steps_per_s / 1e9
            r.stream_gb_per_s, r.matmul_gflop_per_s = stream, matmul
            log(f"{r.variant:<26}{r.dim:>5}{r.nodes:>9}{r.frames:>7}{r.ms_per_frame:>10.2f}"
                f"{r.node_steps_per_s / 1e6:>15.2f}{r.setup_s:>9.2f}{r.mean_y:>10.4f}{r.ref_mean_y:>10.4f}"
                f"{r.check:>10}{r.bytes_per_node:>8.0f}{r.bytes_per_node_step:>9.0f}{r.gb_per_s:>7.2f}"
                f"{r.gflop_per_s:>8.2f}")
        base = here[0]
        for r in here[1:]:
            log(f"{'':<5}{r.variant} / softbody: {r.ms_per_frame / base.ms_per_frame:.2f}x time")
        for r in here:
            if r.variant in PEERS:
                log(f"{'':<5}softbody / {r.variant}: {base.ms_per_frame / r.ms_per_frame:.3f}x time "
                    f"({base.ms_per_frame:.3g} vs {r.ms_per_frame:.3g} ms/frame)")
        rows += here
    log(f"GB/s and GFLOP/s: the bytes and flops counted per node-step (docs/benchmark.md) times node-steps/s; "
        f"this machine's stream copy {stream:.1f} GB/s, matrix product {matmul:.1f} GFLOP/s")
    limits = [r.dt_limit for r in rows if np.isfinite(r.dt_limit)]
    if limits:
        log(f"dt = 1/{round(SUBSTEPS / FRAME_DT)} s ({SUBSTEPS} substeps a frame), fixed by the benchmark: above softbody's "
            f"stability estimate for these scenes ({1e3 * min(limits):.3g} to {1e3 * max(limits):.3g} ms, a conservative "
            f"bound),\nso its dt warning is not shown; the physics checks (every row against a reference run of its "
            f"frame count) test the result")
    return rows


def check_physics(rows: List[BenchRow]) -> List[str]:
    """One line for every row whose mean y differs from its reference's (same frames) by more than REL_TOL
    relative, and one for every row left without a reference."""
    problems = []
    for r in rows:
        if r.check == "failed":
            rel = abs(r.mean_y - r.ref_mean_y) / abs(r.ref_mean_y)
            problems.append(f"{r.variant} at dim {r.dim}: mean y {r.mean_y:.5f} after {r.frames} frames vs "
                            f"{r.ref} {r.ref_mean_y:.5f} ({rel:.1e} relative, allowed {REL_TOL:g})")
    return problems


def unchecked(rows: List[BenchRow]) -> List[str]:
    return [f"{r.variant} at dim {r.dim}: no reference above dim {REF_MAX} (not checked)"
            for r in rows if r.check == "unchecked"]


def plot(rows: List[BenchRow], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for variant in dict.fromkeys(r.variant for r in rows):
        pts = [(r.nodes, r.ms_per_frame) for r in rows if r.variant == variant]
        peer = variant in PEERS
        ax.loglog(*zip(*pts), "s--" if peer else "o-", label=f"{variant} (peer)" if peer else variant)
    ax.set_xlabel("nodes")
    ax.set_ylabel("ms per frame (16 substeps)")
    ax.set_title("Shared cloth benchmark, every variant timed in one run (lower is better)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(sizes, json_path: Optional[str], plot_path: Optional[str], arch: str = "cpu", peers: bool = False) -> int:
    """Exit code 0 when every checked row agrees with its reference, 1 when one does not."""
    rows = run_bench(sizes, arch=arch, peers=peers)
    problems = check_physics(rows)
    for p in unchecked(rows):
        print(f"note: {p}")
    for p in problems:
        print(f"physics check failed: {p}")
    if json_path:
        Path(json_path).write_text(json.dumps([asdict(r) for r in rows], indent=1))
    if plot_path:
        plot(rows, Path(plot_path))
    return 1 if problems else 0


# ---------------------------------------------------------------------------------------------
# softbody bench --contended: the plain cloth, team kernel against serial kernel, while another
# process keeps one core busy
# ---------------------------------------------------------------------------------------------

#: the competing process: a Python loop that never waits
BUSY = "while True: pass"


def run_contended(sizes=(64, 128, 256), arch: str = "cpu", busy: int = 1, log=print) -> List[BenchRow]:
    """Time the plain cloth with ``execution = "parallel"`` (team kernel, paced) and ``"serial"`` at
    each size while ``busy`` other processes each keep a core busy; both rows of a size must end with
    the same mean y, bit for bit (``check`` "ok", else "failed")."""
    import os
    import subprocess

    from . import runtime

    runtime.ensure("f32", arch)
    load0 = os.getloadavg()[0]
    procs = [subprocess.Popen([sys.executable, "-c", BUSY]) for _ in range(busy)]
    rows: List[BenchRow] = []
    try:
        time.sleep(1.0)  # let the competitors take their cores
        log(f"{busy} busy process(es) beside this one; load average before they started {load0:.2f}")
        log(f"{'variant':<26}{'dim':>5}{'ms/frame':>10}{'Mnode-steps/s':>15}{'mean y':>10}{'check':>8}")
        for dim in sizes:
            team = bench_softbody(dim, arch=arch, execution="parallel")
            serial = bench_softbody(dim, arch=arch, execution="serial")
            for r in (team, serial):
                r.ref, r.ref_mean_y = "softbody serial", serial.mean_y
                r.check = "ok" if r.mean_y == serial.mean_y else "failed"
                log(f"{r.variant:<26}{r.dim:>5}{r.ms_per_frame:>10.2f}{r.node_steps_per_s / 1e6:>15.2f}"
                    f"{r.mean_y:>10.4f}{r.check:>8}")
            log(f"{'':<5}parallel / serial: {team.ms_per_frame / serial.ms_per_frame:.2f}x time")
            rows += [team, serial]
    finally:
        for p in procs:
            p.kill()
            p.wait()
    log(f"load average at the end {os.getloadavg()[0]:.2f} (1 min, the competitors included)")
    return rows


def main_contended(sizes, json_path: Optional[str], arch: str = "cpu") -> int:
    """Exit code 0 when team and serial end with the same bits at every size, 1 when they do not."""
    rows = run_contended(sizes, arch=arch)
    bad = [r for r in rows if r.check == "failed"]
    for r in bad:
        print(f"check failed: {r.variant} at dim {r.dim}: mean y {r.mean_y!r}, serial {r.ref_mean_y!r}")
    if json_path:
        Path(json_path).write_text(json.dumps([asdict(r) for r in rows], indent=1))
    return 1 if bad else 0


def parse_sizes(text: str) -> List[int]:
    """``"32,64"`` -> [32, 64]; anything else is a ValueError with a one-line message."""
    try:
        sizes = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        sizes = []
    if not sizes or min(sizes) < 3 or max(sizes) > 2048:
        raise ValueError(f"--sizes: give cloth dims between 3 and 2048, comma separated (e.g. 32,64,128); got {text!r}")
    return sizes


# ---------------------------------------------------------------------------------------------
# softbody bench --rigid: the impulse path (softbody/rigid/) on box pyramids and the snooker break,
# and the same pyramids in pybullet when it is installed (pip install '.[peers]')
# ---------------------------------------------------------------------------------------------

#: the pyramid of examples/pyramid.toml (Box2D's pyramid sample, in metres): box edge, mass, friction,
#: restitution, the gap between neighbours in a row (Box2D's 0.125 of an edge) and dt
PYRAMID_EDGE, PYRAMID_MASS, PYRAMID_FRICTION, PYRAMID_RESTITUTION = 0.5, 1.0, 0.6, 0.0
PYRAMID_GAP, PYRAMID_DT = 0.125 * PYRAMID_EDGE, 1.0 / 240
def _snooker_scene() -> Path:
    """The snooker scene: ``examples/snooker_break.toml`` below the working folder, else beside the
    package in a checkout (examples/ is not package data); a path that may not exist."""
    here = Path("examples") / "snooker_break.toml"
    return here if here.is_file() else Path(__file__).resolve().parent.parent / "examples" / "snooker_break.toml"


SNOOKER_SCENE = _snooker_scene()


@dataclass
class RigidBenchRow:
    engine: str  # "softbody" or "pybullet"
    scene: str  # "pyramid 10", "snooker break"
    bodies: int
    steps: int
    dt: float
    #: contact points per step, mean over the run (softbody: summary.json's rigid_contacts_mean,
    #: speculative contacts within impulse.margin included; pybullet: len(getContactPoints()))
    contacts_mean: float
    ms_per_step: float
    #: ms_per_step / contacts_mean, in microseconds
    us_per_contact: float
    #: m, max over the boxes that should rest of |x(t_end) - x(0)| (NaN for a scene where bodies move)
    drift_max: float
    setup_s: float
    #: ms per step in the rigid step kernel, contact generation and solve (softbody only; the rest of
    #: ms_per_step is Python: launching, samples, the state download a frame)
    kernel_ms: float = float("nan")
    #: velocity sweeps per step, mean over the run (softbody only: summary.json's rigid_sweeps_mean; at most
    #: impulse.iterations, fewer where impulse.tolerance ended them)
    sweeps: float = float("nan")


def pyramid_positions(rows: int) -> np.ndarray:
    """(rows (rows + 1) / 2, 3) box centres of Box2D's pyramid, bottom row first, resting on y = 0
    and on each other (y up, the rows in the x-y plane, centred on x = 0)."""
    dx, out = PYRAMID_EDGE + PYRAMID_GAP, []
    for r in range(rows):
        n = rows - r
        out += [((j - (n - 1) / 2) * dx, PYRAMID_EDGE / 2 + r * PYRAMID_EDGE, 0.0) for j in range(n)]
    return np.array(out, dtype=np.float64)


def pyramid_scene(rows: int, duration: float, frame_rate: float = 30.0, impulse=None):
    """The pyramid of ``rows`` rows as a scene (examples/pyramid.toml is rows = 10, duration = 4 s); ``impulse``:
    ``[impulse]`` settings (a dict) other than the defaults."""
    from .scene import make_scene

    h = PYRAMID_EDGE / 2
    boxes = [{"name": f"box{k:03d}", "shape": "box", "half_extents": [h, h, h], "mass": PYRAMID_MASS,
              "position": [float(c) for c in p], "friction": PYRAMID_FRICTION, "restitution": PYRAMID_RESTITUTION}
             for k, p in enumerate(pyramid_positions(rows))]
    return make_scene(f"pyramid{rows}", simulation={"duration": duration, "dt": PYRAMID_DT, "frame_rate": frame_rate,
                                                    "gravity": [0, -9.81, 0]},
                      collider=[{"name": "floor", "shape": "plane", "friction": PYRAMID_FRICTION}], rigid=boxes,
                      **({"impulse": impulse} if impulse else {}))


#: the box of tumbling spheres: sphere radius (m), mass (kg), restitution, friction; the box's inner half
#: width (m); the largest initial speed (m/s)
SPHERES_RADIUS, SPHERES_MASS, SPHERES_RESTITUTION, SPHERES_FRICTION = 0.05, 0.1, 0.5, 0.3
SPHERES_HALF, SPHERES_SPEED = 0.6, 2.0


def spheres_scene(n: int, duration: float, seed: int = 0):
    """``n`` spheres on a lattice (spacing 2.4 r, jittered) above the floor of an open box (a plane and
    four box walls), each thrown at a random velocity up to SPHERES_SPEED (seeded): they tumble, bounce
    (e = 0.5, so the collision phase works) and pile up."""
    from .scene import make_scene

    rng = np.random.default_rng(seed)
    r, a = SPHERES_RADIUS, SPHERES_HALF
    side = int(np.floor(2 * (a - r) / (2.4 * r))) + 1
    layer = side * side
    lattice = [((i % side) * 2.4 * r - (a - r), 2 * r + (i // layer) * 2.4 * r, ((i // side) % side) * 2.4 * r - (a - r))
               for i in range(n)]
    x = np.array(lattice) + rng.uniform(-0.1 * r, 0.1 * r, (n, 3))
    v = rng.uniform(-1, 1, (n, 3)) * SPHERES_SPEED / np.sqrt(3)
    balls = [{"name": f"s{k:03d}", "shape": "sphere", "radius": r, "mass": SPHERES_MASS,
              "position": [float(c) for c in x[k]], "velocity": [float(c) for c in v[k]],
              "restitution": SPHERES_RESTITUTION, "friction": SPHERES_FRICTION} for k in range(n)]
    t, hgt = 0.05, 1.0 + float(x[:, 1].max())
    walls = [{"name": f"wall{k}", "shape": "box", "center": c, "half_extents": h}
             for k, (c, h) in enumerate([([-a - t, hgt, 0], [t, hgt, a + 2 * t]), ([a + t, hgt, 0], [t, hgt, a + 2 * t]),
                                         ([0, hgt, -a - t], [a, hgt, t]), ([0, hgt, a + t], [a, hgt, t])])]
    return make_scene(f"spheres{n}", simulation={"duration": duration, "dt": PYRAMID_DT, "frame_rate": 30.0,
                                                 "gravity": [0, -9.81, 0]},
                      collider=[{"name": "floor", "shape": "plane"}] + walls, rigid=balls)


def _drift(rigids, names) -> float:
    """max over ``names`` of |x(last sample) - x(first sample)| from RunResult.rigids (t, x, y, z, ...)."""
    out = [float(np.linalg.norm(rigids[n][-1, 1:4] - rigids[n][0, 1:4])) for n in names if len(rigids[n]) >= 2]
    return max(out) if out else float("nan")


def bench_rigid_softbody(scene, label: str, resting: bool, arch: str = "cpu") -> RigidBenchRow:
    """Run ``scene`` through softbody once (after one warm-up step that compiles, then a restart)
    and read its figures from the run's summary; ``resting``: every body should stay put."""
    from .simulation import Simulation

    t0 = time.perf_counter()
    sim = Simulation(scene, arch=arch)
    sim.step(1)  # compiles (or loads) the kernels, outside the timing
    sim.restart()
    setup = time.perf_counter() - t0
    result = sim.run()
    if result.status != "ok":
        raise RuntimeError(f"{label}: the run {result.status}: {result.message}")
    s = result.summary
    steps, nc = s["steps"], s["rigid_contacts_mean"]
    ms = 1e3 * s["sim_wall_s"] / steps
    names = [b.name for b in sim.rigid.bodies]
    return RigidBenchRow("softbody", label, s["rigid_bodies"], steps, s["dt"], nc, ms,
                         1e3 * ms / nc if nc > 0 else float("nan"),
                         _drift(result.rigids, names) if resting else float("nan"), setup,
                         1e3 * s.get("rigid_step_s", math.nan) / steps, s.get("rigid_sweeps_mean", math.nan))


def have_pybullet() -> bool:
    try:
        import pybullet  # noqa: F401
    except ImportError:
        return False
    return True


def bench_rigid_pybullet(rows: int, duration: float, contact_every: int = 1) -> RigidBenchRow:
    """The pyramid of ``rows`` rows in pybullet: DIRECT mode, a static ground plane, the same boxes,
    masses and dt, default solver settings.  Bullet combines friction as the product of the two
    bodies' (softbody: sqrt of the product between bodies, the body's own against a collider), so
    every body and the plane get sqrt(0.6): 0.6 between boxes and between a box and the floor.
    Only ``stepSimulation`` is timed; the contact points are counted (``getContactPoints``) every
    ``contact_every`` steps, outside the timing.  pybullet is z up: softbody's (x, y, z) is (x, z, y)."""
    import pybullet as pb

    cid = pb.connect(pb.DIRECT)
    try:
        t0 = time.perf_counter()
        pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        pb.setTimeStep(PYRAMID_DT, physicsClientId=cid)
        mu = float(np.sqrt(PYRAMID_FRICTION))
        plane = pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid), physicsClientId=cid)
        pb.changeDynamics(plane, -1, lateralFriction=mu, restitution=PYRAMID_RESTITUTION, physicsClientId=cid)
        h = PYRAMID_EDGE / 2
        shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[h, h, h], physicsClientId=cid)
        ids, start = [], pyramid_positions(rows)[:, [0, 2, 1]]
        for p in start:
            b = pb.createMultiBody(PYRAMID_MASS, shape, basePosition=[float(c) for c in p], physicsClientId=cid)
            pb.changeDynamics(b, -1, lateralFriction=mu, restitution=PYRAMID_RESTITUTION, physicsClientId=cid)
            ids.append(b)
        setup = time.perf_counter() - t0
        steps = int(round(duration / PYRAMID_DT))
        wall, counted, samples = 0.0, 0, 0
        for s in range(steps):
            t = time.perf_counter()
            pb.stepSimulation(physicsClientId=cid)
            wall += time.perf_counter() - t
            if s % contact_every == 0:
                counted += len(pb.getContactPoints(physicsClientId=cid))
                samples += 1
        end = np.array([pb.getBasePositionAndOrientation(b, physicsClientId=cid)[0] for b in ids])
    finally:
        pb.disconnect(cid)
    nc, ms = counted / max(samples, 1), 1e3 * wall / steps
    return RigidBenchRow("pybullet", f"pyramid {rows}", len(ids), steps, PYRAMID_DT, nc, ms,
                         1e3 * ms / nc if nc > 0 else float("nan"),
                         float(np.linalg.norm(end - start, axis=1).max()), setup)


def _rigid_line(r: RigidBenchRow) -> str:
    def g(v, fmt):
        return format(v, fmt) if np.isfinite(v) else "-"

    return (f"{r.engine:<10}{r.scene:<15}{r.bodies:>7}{r.steps:>7}{g(r.contacts_mean, '.1f'):>10}"
            f"{g(r.ms_per_step, '.3f'):>10}{g(r.us_per_contact, '.2f'):>10}{g(r.drift_max, '.4f'):>10}"
            f"{g(r.kernel_ms, '.3f'):>11}{g(r.sweeps, '.1f'):>8}{r.setup_s:>9.2f}")


#: pyramids of more rows than this run at most LARGE_DURATION s of simulated time (pybullet takes about 20 s
#: a step on a 100-row pyramid here)
LARGE_ROWS, LARGE_DURATION = 40, 0.25
#: the pyramids of at most LARGE_ROWS rows run a second time in softbody with ``[impulse] sleep = true`` when
#: the run is longer than the default sleep_time (SLEEP_AFTER, s)
SLEEP = {"sleep": True}
SLEEP_AFTER = 0.5


def run_rigid_bench(rows=(10, 20), duration: float = 1.0, arch: str = "cpu", peers: bool = True,
                    snooker: Optional[Path] = SNOOKER_SCENE, log=print, spheres: int = 0) -> List[RigidBenchRow]:
    """softbody on pyramids of each of ``rows`` rows, a box of ``spheres`` tumbling spheres (0: none) and
    the snooker break (``duration`` s of simulated time each; LARGE_DURATION at most for pyramids of
    more than LARGE_ROWS rows), pybullet on the same pyramids when installed and ``peers``."""
    from .scene import load_scene

    out: List[RigidBenchRow] = []
    pybullet = peers and have_pybullet()
    log(f"rigid bench: {duration:g} s of simulated time per scene, one process; ms/step is wall time per step "
        "after set-up and compilation")
    if peers and not pybullet:
        log("pybullet is not installed (pip install '.[peers]'): its rows are skipped")
    log(f"{'engine':<10}{'scene':<15}{'bodies':>7}{'steps':>7}{'contacts':>10}{'ms/step':>10}{'us/cont.':>10}"
        f"{'drift m':>10}{'kernel ms':>11}{'sweeps':>8}{'setup s':>9}")
    for n in rows:
        d = min(duration, LARGE_DURATION) if n > LARGE_ROWS else duration
        if d != duration:
            log(f"{'':<10}pyramid {n}: {d:g} s of simulated time (more than {LARGE_ROWS} rows)")
        here = [bench_rigid_softbody(pyramid_scene(n, d), f"pyramid {n}", resting=True, arch=arch)]
        if n <= LARGE_ROWS and d > SLEEP_AFTER:  # a shorter run ends before the pyramid could sleep
            here.append(bench_rigid_softbody(pyramid_scene(n, d, impulse=SLEEP), f"pyramid {n} sleep", resting=True,
                                             arch=arch))
        peer = bench_rigid_pybullet(n, d) if pybullet else None
        for r in here + ([peer] if peer else []):
            log(_rigid_line(r))
        for a in here if peer else []:
            log(f"{'':<10}pybullet / softbody{' (sleep)' if 'sleep' in a.scene else ''} at {n} rows: "
                f"{peer.ms_per_step / a.ms_per_step:.1f}x time per step, "
                f"{peer.us_per_contact / a.us_per_contact:.1f}x time per contact point")
        out += here + ([peer] if peer else [])
    if spheres:
        r = bench_rigid_softbody(spheres_scene(spheres, duration), f"{spheres} spheres", resting=False, arch=arch)
        log(_rigid_line(r))
        out.append(r)
    if snooker is not None and Path(snooker).is_file():
        scene = load_scene(snooker, [f"simulation.duration={duration}"])
        r = bench_rigid_softbody(scene, "snooker break", resting=False, arch=arch)
        log(_rigid_line(r))
        out.append(r)
    else:
        log(f"snooker break skipped: {snooker} is not here (it is read from a checkout's examples/)")
    log("drift: max over the boxes of |x(end) - x(0)| (every box of a pyramid should rest); contacts: contact "
        "points per step (softbody's include speculative ones within impulse.margin)")
    return out


def _series(r: RigidBenchRow) -> str:
    return r.engine + (" (sleep)" if r.scene.endswith("sleep") else "")


def plot_rigid(rows: List[RigidBenchRow], path: Path) -> None:
    """ms per step (left) and microseconds per contact point per step (right) against the bodies."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, key, label in ((axes[0], "ms_per_step", "ms per step"), (axes[1], "us_per_contact",
                                                                      "microseconds per contact point per step")):
        pyramids = [r for r in rows if r.scene.startswith("pyramid")]
        for series in dict.fromkeys(_series(r) for r in pyramids):
            pts = sorted((r.bodies, getattr(r, key)) for r in pyramids if _series(r) == series)
            if pts:
                ax.loglog(*zip(*pts), "o-", label=f"{series}, pyramids")
        for r in rows:
            if not r.scene.startswith("pyramid"):
                ax.loglog([r.bodies], [getattr(r, key)], "s", label=f"{r.engine}, {r.scene}")
        ax.set_xlabel("rigid bodies")
        ax.set_ylabel(label)
        for axis in (ax.xaxis, ax.yaxis):  # plain labels at 1, 2, 5 of each decade (log minor labels overlap)
            axis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Rigid bodies (impulse path), every engine timed in one run (lower is better)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main_rigid(rows, duration: float, json_path: Optional[str], plot_path: Optional[str], arch: str = "cpu",
               peers: bool = True, spheres: int = 0) -> int:
    try:
        found = run_rigid_bench(rows, duration, arch=arch, peers=peers, spheres=spheres)
    except RuntimeError as e:
        print(f"error: {e}")
        return 1
    if json_path:
        plain = [{k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in asdict(r).items()}
                 for r in found]  # a figure that does not apply (NaN) is null
        Path(json_path).write_text(json.dumps(plain, indent=1))
    if plot_path:
        plot_rigid(found, Path(plot_path))
    return 0


def parse_rows(text: str) -> List[int]:
    """``"10,20"`` -> [10, 20]; anything else is a ValueError with a one-line message."""
    try:
        rows = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        rows = []
    if not rows or min(rows) < 1 or max(rows) > 100:
        raise ValueError(f"--rows: give pyramid rows between 1 and 100, comma separated (e.g. 10,20); got {text!r}")
    return rows
