"""The peers of the cloth bench (``softbody bench --peers``): the same cloth in warp and in Newton."""
from __future__ import annotations

import time

import numpy as np

from .core import FRAME_DT, FRAMES, SUBSTEPS, BenchRow, Case, cloth_arrays, timed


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
    case = warp_case(dim)
    return case.row(timed(case.step, frames, case.sync, case.reset), frames)


def warp_case(dim: int) -> Case:
    """The :class:`Case` of :func:`bench_warp`: arrays made, kernels compiled, at the initial state."""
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

    def row(spf: float, frames: int) -> BenchRow:
        return BenchRow("warp", dim, n, 1e3 * spf, n * SUBSTEPS / spf, setup, float(x.numpy()[:, 1].mean()), frames)

    return Case(step, wp.synchronize, reset, row)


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
    spf = timed(step, frames, wp.synchronize, reset)
    y = float(states[0].particle_q.numpy()[:, 1].mean())
    return BenchRow("newton", dim, n, 1e3 * spf, n * SUBSTEPS / spf, setup, y, frames)
