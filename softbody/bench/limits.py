"""This machine's limits, measured in the bench's own run: stream bandwidth and f32 vector peak (docs/benchmark.md).

The cloth bench sets every row's achieved GB/s and GFLOP/s beside them (:func:`roofline`): the share of
the stream copy's bandwidth and of the vector peak each row reaches.
"""
from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

#: the vector peak kernel: elements of 8 f32 lanes, independent multiply-add chains per element, links a chain
PEAK_LANES, PEAK_CHAINS, PEAK_LINKS = 8, 12, 1024


class Limits(NamedTuple):
    """GB/s of a stream copy, GFLOP/s of the f32 vector peak kernel and of NumPy's f32 matrix product."""
    stream_gb_per_s: float
    vector_peak_gflop_per_s: float
    matmul_gflop_per_s: float


def _best(run, sync, times: int) -> float:
    """Seconds of the fastest of ``times`` calls of ``run`` (after one untimed call)."""
    run()
    sync()
    best = float("inf")
    for _ in range(times):
        t = time.perf_counter()
        run()
        sync()
        best = min(best, time.perf_counter() - t)
    return best


def stream_copy(elements: int = 1 << 24) -> float:
    """GB/s: the best of 5 copies of an ``elements``-long f32 Taichi field into another (64 MiB each by
    default, far above any cache; 8 bytes an element, read and written) on the runtime's threads."""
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
    return 8 * elements / _best(copy, ti.sync, 5) / 1e9


def vector_peak(elements: int = 8192, links: int = PEAK_LINKS) -> float:
    """GFLOP/s of f32 multiply-adds on 8-lane vectors, on the runtime's threads: each of ``elements``
    ti.Vector(8, f32) elements runs PEAK_CHAINS independent chains of ``links`` steps ``acc = acc * m + b``
    in registers.  Taichi 1.7.4 writes the vector's lanes as scalars and LLVM's SLP vectoriser packs
    them into <8 x float> multiplies and adds (one AVX register each); 12 chains cover the latency of a
    multiply and an add on two pipes each.  2 flops a lane a link; best of 5 (0.8 GFLOP a run)."""
    import taichi as ti

    x = ti.Vector.field(PEAK_LANES, ti.f32, shape=elements)

    @ti.kernel
    def fill():
        for q in x:
            for c in ti.static(range(PEAK_LANES)):
                x[q][c] = 1e-3 * (q % 7 + c)

    @ti.kernel
    def peak():
        for q in x:
            b = x[q]
            m = b * 0.999 + 0.0001
            acc = [b + 0.1 * a for a in ti.static(range(PEAK_CHAINS))]
            for _ in range(links):
                for a in ti.static(range(PEAK_CHAINS)):
                    acc[a] = acc[a] * m + b
            s = acc[0]
            for a in ti.static(range(1, PEAK_CHAINS)):
                s += acc[a]
            x[q] = s * 1e-30  # stored, so nothing is optimised away; tiny, so the chains start small again

    fill()
    flops = 2 * PEAK_LANES * PEAK_CHAINS * links * elements
    return flops / _best(peak, ti.sync, 5) / 1e9


def matmul_rate(size: int = 1024) -> float:
    """GFLOP/s of NumPy's f32 ``size`` x ``size`` matrix product (its BLAS, its threads), best of 3."""
    m = np.random.default_rng(0).random((size, size), dtype=np.float32)
    return 2 * size ** 3 / _best(lambda: m @ m, lambda: None, 3) / 1e9


def machine_limits(arch: str = "cpu", elements: int = 1 << 24, log=print) -> Limits:
    """This machine's :class:`Limits` now, measured with the Taichi runtime already initialised for ``arch``
    (threads: SOFTBODY_THREADS, else one a core); ``elements``: the stream copy's array length."""
    lim = Limits(stream_copy(elements), vector_peak(), matmul_rate())
    log(f"machine limits measured in this run: stream copy {lim.stream_gb_per_s:.1f} GB/s (Taichi, the runtime's "
        f"threads, 2 x {4 * elements / 2 ** 20:.0f} MiB), vector peak {lim.vector_peak_gflop_per_s:.1f} GFLOP/s "
        f"(Taichi, f32 multiply-adds on 8-lane vectors, the runtime's threads), matrix product "
        f"{lim.matmul_gflop_per_s:.1f} GFLOP/s (NumPy f32, 1024 x 1024)")
    return lim


def roofline(row, bytes_per_node_step: float, flops_per_node_step: float, lim: Limits) -> None:
    """Set ``row``'s counted bytes and flops per node-step, the GB/s and GFLOP/s they make at its
    node-steps/s, the machine's limits, and the percentages of the stream copy and the vector peak."""
    row.bytes_per_node_step, row.flops_per_node_step = bytes_per_node_step, flops_per_node_step
    row.gb_per_s = bytes_per_node_step * row.node_steps_per_s / 1e9
    row.gflop_per_s = flops_per_node_step * row.node_steps_per_s / 1e9
    row.stream_gb_per_s, row.vector_peak_gflop_per_s, row.matmul_gflop_per_s = lim
    row.pct_stream = 100 * row.gb_per_s / lim.stream_gb_per_s
    row.pct_vector_peak = 100 * row.gflop_per_s / lim.vector_peak_gflop_per_s
