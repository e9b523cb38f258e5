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
from the kernels (:func:`traffic`) with the GB/s and GFLOP/s they make and ns per node-step, beside this
machine's stream copy bandwidth and f32 vector peak measured in the same run (bench/limits.py), and
the percentage of each that the row reaches.

The benchmark fixes dt at 1/960 s (16 substeps of a 1/60 s frame).  That is above softbody's own
stability estimate for this cloth (about 0.8 ms: the Gershgorin bound puts omega_max at 490 rad/s,
while the cloth's real highest frequency at rest is about 317 rad/s), so ``Simulation`` would warn
(StabilityWarning) about a dt the benchmark does not let the user change.  The warning is silenced
for the benchmark's own scene only; the output states the fixed dt and the estimate instead, and
the physics checks show the runs stay stable.
"""
from __future__ import annotations

import json
import sys
import time
import warnings
from dataclasses import asdict
from pathlib import Path
from typing import List, Optional

import numpy as np

from .core import (FRAME_DT, FRAMES, SUBSTEPS, BenchRow, Case, cloth_arrays, load_bench_scene, scene_overrides,
                   timed, timed_together)
from .limits import machine_limits, roofline
from .peers import PEERS, bench_newton, bench_warp, have_peer, peer_version, warp_case


def bench_softbody(dim: int, colliders: bool = False, arch: str = "cpu", frames: int = FRAMES,
                   self_collision: bool = False, stencils: bool = False, execution: str = "auto", lanes: bool = True):
    """One softbody row; ``stencils`` runs the cloth's springs as stencils (build/stencil.py, off by default);
    ``execution`` is the scene's ``simulation.execution`` ("auto": serial up to 500 nodes, else the team);
    ``lanes`` False keeps the plain cloth off the vector lanes (integrators/gridlanes.py): the CSR path."""
    case = softbody_case(dim, colliders, arch, self_collision, stencils, execution, lanes)
    return case.row(timed(case.step, frames, case.sync, case.reset), frames)


def softbody_case(dim: int, colliders: bool = False, arch: str = "cpu", self_collision: bool = False,
                  stencils: bool = False, execution: str = "auto", lanes: bool = True) -> Case:
    """The :class:`Case` of :func:`bench_softbody`: the simulation built and compiled, not yet run."""
    import taichi as ti

    from ..builders import stencil
    from ..integrators import gridlanes
    from ..simulation import Simulation, StabilityWarning

    t0 = time.perf_counter()
    old, stencil.ENABLED = stencil.ENABLED, stencils or stencil.ENABLED
    old_lanes, gridlanes.ENABLED = gridlanes.ENABLED, lanes and gridlanes.ENABLED
    try:
        with warnings.catch_warnings():
            # dt = 1/960 s is the benchmark's, above the (conservative) estimate: stated in the output instead
            warnings.simplefilter("ignore", StabilityWarning)
            over = scene_overrides(dim, colliders, self_collision) + [f'simulation.execution="{execution}"']
            sim = Simulation(load_bench_scene(over), arch=arch)
    finally:
        stencil.ENABLED, gridlanes.ENABLED = old, old_lanes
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

    name = ("softbody + sphere/floor" if colliders else "softbody + self-collision" if self_collision
            else "softbody stencil" if stencils else "softbody" if lanes else "softbody csr")
    layout = "lanes" if isinstance(integ, gridlanes.GridLanes) else "stencil" if stencils else "csr"
    if execution != "auto":
        name += f" {execution}"

    def row(spf: float, frames: int) -> BenchRow:
        y = float(sim.fields.node_x.to_numpy()[integ.src, :sim.model.n_nodes, 1].mean())
        # x and v (2 slots of 3 coordinates), inv_m, m and the dissipated energy: an L-lane element each
        lane_bytes = integ.X.shape[-1] * (2 * 2 * 3 + 3) * integ.lanes * 4 if layout == "lanes" else 0
        return BenchRow(name, dim, dim * dim, 1e3 * spf, dim * dim * SUBSTEPS / spf, setup, y, frames,
                        (sim.fields.nbytes() + lane_bytes) / (dim * dim), sim.stability.dt_limit, layout=layout)

    def note() -> str:
        pace = getattr(integ, "pace", None)
        return ("launches: " + ", ".join(f"{k} {n}" for k, n in pace.used.items()) if pace
                else "serial kernel" if integ.serial else "")

    return Case(step, ti.sync, reset, row, note)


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
    spf = timed(step, frames, lambda: None, reset)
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
    spf = timed(step, frames, ti.sync, reset)
    return BenchRow("taichi scatter", dim, n, 1e3 * spf, n * SUBSTEPS / spf, setup,
                    float(X.to_numpy()[:, 1].mean()), frames)


#: NumPy references (untimed) are run up to this dim; above, the plain softbody run is the reference
REF_MAX = 256
#: relative tolerance of every physics check (mean y against the reference of the same frame count)
REL_TOL = 1e-3

F4 = I4 = 4  # bytes of an f32 and of an i32


def traffic(variant: str, nodes: int, springs: int, layout: str = ""):
    """(bytes, flops) per node-step of ``variant``'s kernels (a softbody row's springs on ``layout``) on a cloth
    of ``nodes`` nodes and ``springs`` springs, counted from the code (docs/benchmark.md, "Bytes and flops"):
    every array element a pass reads or writes counted once per pass (a read-modify-write twice), f32 and
    i32 4 bytes; sqrt and division one flop each.  (NaN, NaN) where not counted."""
    n, s = nodes, springs
    if layout == "lanes":
        # one pass over the lane elements: x, v read, inv_m, m, the dissipated energy (r + w), x', v' per node
        # (the neighbours' x and v come from the caches); each spring evaluated at both ends, as the stencil's
        return (6 * F4 + 2 * F4 + 2 * F4 + 6 * F4), (2 * s * 34 + 21 * n) / n
    if variant in ("softbody", "softbody csr", "softbody + sphere/floor"):
        # spring pass: spring_ij (2 i32), k, c, rest, spring_f written (4 f32) per spring; x, v per node
        # node pass: adj_offset, adj_split, x, v, inv_m, m, node_dissipated (r + w), x', v' per node;
        #            adj_spring and spring_f (4 f32) per CSR entry, two entries per spring
        b = s * (2 * I4 + 3 * F4 + 4 * F4) + n * 6 * F4 + n * (2 * I4 + 6 * F4 + 2 * F4 + 2 * F4 + 6 * F4) \
            + 2 * s * (I4 + 4 * F4)
        fl = 29 * s + 2 * s * 5 + 21 * n
        if variant == "softbody + sphere/floor":  # node_pen_max read and written; the two distance tests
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


def softbody_reference(dim: int, frames: int, arch: str = "cpu") -> float:
    """Mean y of the plain cloth through softbody after ``frames`` frames (untimed): the reference above REF_MAX."""
    from ..simulation import Simulation, StabilityWarning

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
    from .. import runtime

    runtime.ensure("f32", arch)
    use = []
    if peers:
        for name in PEERS:
            if have_peer(name):
                use.append(name)
                log(f"peer {name} {peer_version(name)}: the same cloth on its CPU device, timed in this run")
            else:
                log(f"peer {name} is not installed (pip install '.[peers]'): its rows are skipped")
    lim = machine_limits(arch, log=log)
    rows: List[BenchRow] = []
    log(f"{'variant':<26}{'dim':>5}{'nodes':>9}{'frames':>7}{'ms/frame':>10}{'Mnode-steps/s':>15}{'ns/n-step':>10}"
        f"{'setup s':>9}{'mean y':>10}{'ref y':>10}{'check':>10}{'B/node':>8}{'B/n-step':>9}{'GB/s':>7}"
        f"{'%stream':>8}{'GFLOP/s':>8}{'%vpeak':>7}")
    for dim in sizes:
        short = FRAMES if dim <= 64 else 20  # the slow variants get fewer timed frames at large sizes
        here = [bench_softbody(dim, arch=arch), bench_softbody(dim, arch=arch, lanes=False),
                bench_softbody(dim, arch=arch, stencils=True),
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
            roofline(r, *traffic(r.variant, r.nodes, springs, r.layout), lim)
            log(f"{r.variant:<26}{r.dim:>5}{r.nodes:>9}{r.frames:>7}{r.ms_per_frame:>10.2f}"
                f"{r.node_steps_per_s / 1e6:>15.2f}{r.ns_per_node_step:>10.1f}{r.setup_s:>9.2f}{r.mean_y:>10.4f}"
                f"{r.ref_mean_y:>10.4f}{r.check:>10}{r.bytes_per_node:>8.0f}{r.bytes_per_node_step:>9.0f}"
                f"{r.gb_per_s:>7.2f}{r.pct_stream:>8.1f}{r.gflop_per_s:>8.2f}{r.pct_vector_peak:>7.1f}")
        base = here[0]
        for r in here[1:]:
            log(f"{'':<5}{r.variant} / softbody: {r.ms_per_frame / base.ms_per_frame:.2f}x time")
        for r in here:
            if r.variant in PEERS:
                log(f"{'':<5}softbody / {r.variant}: {base.ms_per_frame / r.ms_per_frame:.3f}x time "
                    f"({base.ms_per_frame:.3g} vs {r.ms_per_frame:.3g} ms/frame)")
        rows += here
    log(f"GB/s and GFLOP/s: the bytes and flops counted per node-step (docs/benchmark.md) times node-steps/s; "
        f"%stream and %vpeak: their share of this machine's stream copy ({lim.stream_gb_per_s:.1f} GB/s) and "
        f"f32 vector peak ({lim.vector_peak_gflop_per_s:.1f} GFLOP/s), measured in this run")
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
# softbody bench --contended: the plain cloth, the default execution against serial and parallel (and
# warp's CPU cloth, where installed), while other processes keep the cores busy
# ---------------------------------------------------------------------------------------------

#: the competing process: a Python loop that never waits
BUSY = "while True: pass"
#: the executions timed at each size, in order: the default (paced team kernel above 500 nodes), then the others
EXECUTIONS = ("auto", "serial", "parallel")


#: timed rounds of every variant at each size (``--contended``), and frames a round (:func:`contended_frames`):
#: many short rounds, so that every variant meets the load as it comes and goes
CONTENDED_ROUNDS = 12


def contended_frames(dim: int) -> int:
    """Frames a round of ``--contended``: 20 up to dim 64, 8 up to 128, else 4 (about 0.1 to 0.5 s a run)."""
    return 20 if dim <= 64 else 8 if dim <= 128 else 4


def _contended_size(dim: int, arch: str, warp: bool, log) -> List[BenchRow]:
    """One size of :func:`run_contended`: every execution (and warp) timed in interleaved rounds
    (:func:`timed_together`), its fastest round counted, checked against the serial row."""
    cases = [softbody_case(dim, arch=arch, execution=e) for e in EXECUTIONS] + ([warp_case(dim)] if warp else [])
    frames = contended_frames(dim)
    runs = timed_together(cases, frames, CONTENDED_ROUNDS)
    rows = []
    for case, spf in zip(cases, runs):
        r = case.row(min(spf), frames)
        r.runs_ms = [1e3 * t for t in spf]
        rows.append(r)
    rows[0].variant = "softbody auto"  # the default execution, named so beside the others
    serial = rows[1]
    for r, case in zip(rows, cases):
        r.ref, r.ref_mean_y = "softbody serial", serial.mean_y
        if r.variant == "warp":  # another implementation: the bench's tolerance, not the bits
            r.check = "ok" if abs(r.mean_y - serial.mean_y) <= REL_TOL * abs(serial.mean_y) else "failed"
        else:
            r.check = "ok" if r.mean_y == serial.mean_y else "failed"
        log(f"{r.variant:<26}{r.dim:>5}{r.ms_per_frame:>10.2f}{float(np.median(r.runs_ms)):>10.2f}"
            f"{r.node_steps_per_s / 1e6:>15.2f}{r.ns_per_node_step:>10.1f}{r.mean_y:>10.4f}{r.check:>8}  {case.note()}")
    for r in rows:
        if r is not serial:
            log(f"{'':<5}{r.variant} / softbody serial: {r.ms_per_frame / serial.ms_per_frame:.2f}x time "
                f"(medians {np.median(r.runs_ms) / np.median(serial.runs_ms):.2f}x)")
    return rows


def run_contended(sizes=(64, 128, 256), arch: str = "cpu", busy: Optional[int] = None, log=print) -> List[BenchRow]:
    """Time the plain cloth with the default ``execution`` ("auto": the paced team kernel above 500
    nodes), ``"serial"`` and ``"parallel"`` at each size, and warp's CPU cloth where installed, all in
    this run while ``busy`` other processes (default: one a core, os.cpu_count()) each keep a core
    busy.  softbody's rows of a size must end with the same mean y, bit for bit, warp's within REL_TOL
    (``check`` "ok", else "failed")."""
    import os
    import subprocess

    from .. import runtime

    busy = (os.cpu_count() or 1) if busy is None else busy
    runtime.ensure("f32", arch)
    warp = have_peer("warp")
    log(f"peer warp {peer_version('warp')}: the same cloth on its CPU device, timed in this run" if warp else
        "peer warp is not installed (pip install '.[peers]'): its rows are skipped")
    load0 = os.getloadavg()[0]
    procs = [subprocess.Popen([sys.executable, "-c", BUSY]) for _ in range(busy)]
    rows: List[BenchRow] = []
    try:
        time.sleep(1.0)  # let the competitors take their cores
        log(f"{busy} busy process(es) beside this one on {os.cpu_count()} cores; load average before they "
            f"started {load0:.2f}")
        log(f"{CONTENDED_ROUNDS} interleaved rounds of every variant a size; ms/frame: the fastest round, median: "
            f"the median round")
        log(f"{'variant':<26}{'dim':>5}{'ms/frame':>10}{'median':>10}{'Mnode-steps/s':>15}{'ns/n-step':>10}"
            f"{'mean y':>10}{'check':>8}")
        for dim in sizes:
            rows += _contended_size(dim, arch, warp, log)
    finally:
        for p in procs:
            p.kill()
            p.wait()
    log(f"load average at the end {os.getloadavg()[0]:.2f} (1 min, the competitors included)")
    return rows


def main_contended(sizes, json_path: Optional[str], arch: str = "cpu", busy: Optional[int] = None) -> int:
    """Exit code 0 when every softbody row ends with the serial row's bits (and warp within REL_TOL) at
    every size, 1 when one does not."""
    rows = run_contended(sizes, arch=arch, busy=busy)
    bad = [r for r in rows if r.check == "failed"]
    for r in bad:
        print(f"check failed: {r.variant} at dim {r.dim}: mean y {r.mean_y!r}, serial {r.ref_mean_y!r}")
    if json_path:
        Path(json_path).write_text(json.dumps([asdict(r) for r in rows], indent=1))
    return 1 if bad else 0
