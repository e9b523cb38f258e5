"""Engine properties: pins, determinism, field filling, the fresh runtime, collider geometry, the stability estimate."""
import math
import subprocess
import sys

import numpy as np
import pytest

from softbody.scene import parse_scene
from conftest import Frames


def cloth_scene(execution="auto", precision="f32"):
    return {"simulation": {"duration": 0.3, "dt": "auto", "precision": precision, "execution": execution},
            "body": [{"type": "cloth", "name": "c", "origin": [-0.5, 0.5, -0.5], "size": [1, 1],
                      "resolution": [12, 12], "mass": 0.2, "stiffness": 300.0, "damping": 0.01,
                      "radius": 0.01, "shear": {"stiffness": 50.0}, "bend": {"stiffness": 2.0},
                      "pin": ["corner_top_left", 5]}],
            "collider": [{"shape": "sphere", "center": [0, 0.2, 0], "radius": 0.25, "stiffness": 500.0,
                          "damping": 0.05, "friction": 0.3, "velocity": [0.2, 0, 0], "angular_velocity": [0, 1, 0]}]}


def run_frames(data):
    from softbody.simulation import Simulation

    frames = Frames()
    sim = Simulation(parse_scene(data))
    result = sim.run(observer=frames)
    assert result.status == "ok", result.message
    return sim, frames


def test_pins_hold_exactly():
    sim, frames = run_frames(cloth_scene())
    pinned = np.flatnonzero(sim.model.node_pinned)
    assert len(pinned) == 2
    for x in frames.x:
        assert np.array_equal(x[pinned], frames.x[0][pinned])
    assert np.abs(frames.x[-1][~sim.model.node_pinned] - frames.x[0][~sim.model.node_pinned]).max() > 0.05


def test_serial_and_parallel_are_bit_identical():
    _, serial = run_frames(cloth_scene("serial"))
    _, parallel = run_frames(cloth_scene("parallel"))
    _, again = run_frames(cloth_scene("serial"))
    for a, b, c in zip(serial.x, parallel.x, again.x):
        assert np.array_equal(a, b) and np.array_equal(a, c)


@pytest.mark.parametrize("threads", [1, 5])
def test_team_kernel_needs_no_thread_to_show_up(monkeypatch, threads):
    """More team tasks than threads: tasks that start after the others have finished find their
    chunks taken, nobody waits for them, and the bits are still the serial kernel's.  A one-thread
    runtime runs the serial kernel instead."""
    from softbody.integrators import base

    _, serial = run_frames(cloth_scene("serial"))
    monkeypatch.setattr(base, "team_size", lambda: threads)  # the runtime has 2 threads here
    sim, team = run_frames(cloth_scene("parallel"))
    assert (sim.integrator.team, sim.serial) == ((5, False) if threads == 5 else (0, True))
    for a, b in zip(serial.x, team.x):
        assert np.array_equal(a, b)


def test_fill_writes_what_from_numpy_writes():
    """kernels/upload.py: one kernel for many fields, the values of per-field from_numpy bit for bit."""
    import taichi as ti

    from softbody import runtime
    from softbody.kernels.upload import Filler, fill

    runtime.ensure(runtime.RUNTIME.config[0] if runtime.RUNTIME.config else "f32")
    rng = np.random.default_rng(3)
    kinds = [lambda: ti.field(ti.f32, shape=5), lambda: ti.field(ti.f64, shape=4), lambda: ti.field(ti.i32, shape=6),
             lambda: ti.Vector.field(3, ti.f32, shape=4), lambda: ti.Vector.field(2, ti.i32, shape=3),
             lambda: ti.Matrix.field(3, 3, ti.f64, shape=2), lambda: ti.Vector.field(3, ti.f32, shape=(2, 5)),
             lambda: ti.field(ti.f32, shape=(3, 4, 2)), lambda: ti.field(ti.i32, shape=())]
    ours, theirs = [k() for k in kinds], [k() for k in kinds]
    arrays = []
    for f in ours:
        shape = f.shape + ((f.n,) if isinstance(f, ti.MatrixField) and f.ndim == 1 else
                           (f.n, f.m) if isinstance(f, ti.MatrixField) else ())
        a = rng.normal(size=shape) * 1e3  # float64: the f32 fields round it
        arrays.append(a.astype(np.int32) if f.dtype == ti.i32 else a)
    fill(zip(ours, arrays))
    for f, a in zip(theirs, arrays):
        if f.shape:
            f.from_numpy(a.astype(f.to_numpy().dtype))
        else:  # from_numpy takes no 0-D array
            f[None] = a
    for a, b in zip(ours, theirs):
        x, y = a.to_numpy(), b.to_numpy()
        assert x.dtype == y.dtype and np.array_equal(x, y)
    again = Filler(ours[:2])  # reused: one kernel, any number of calls
    for k in range(2):
        again([np.full(5, k), np.full(4, -k)])
        assert (ours[0].to_numpy() == k).all() and (ours[1].to_numpy() == -k).all()
    with pytest.raises(ValueError):
        again([np.zeros(4), np.zeros(4)])


def test_a_fresh_runtime_waits_for_the_live_simulations():
    """Simulation(fresh_runtime=True) re-initialises Taichi only when no other Simulation is alive."""
    import gc

    from taichi.lang import impl

    from softbody.simulation import Simulation

    scene = parse_scene({"simulation": {"duration": 0.05},
                         "body": [{"type": "rope", "name": "r", "start": [0, 1, 0], "end": [1, 1, 0], "nodes": 5,
                                   "pin": ["start"]}], "probe": [{"body": "r", "node": 4}]})
    first = Simulation(scene)
    expected = first.run().probes
    runtime = impl.get_runtime()
    second = Simulation(scene, fresh_runtime=True)
    assert impl.get_runtime() is runtime  # first is alive: its fields stay
    first.restart()
    again = first.run().probes
    assert all(np.array_equal(again[k], expected[k]) for k in expected)
    del first, second
    gc.collect()
    third = Simulation(scene, fresh_runtime=True)
    assert impl.get_runtime() is not runtime  # nothing alive: a fresh runtime, the same results
    result = third.run().probes
    assert all(np.array_equal(result[k], expected[k]) for k in expected)


def test_collider_geometry_matches_numpy_reference():
    """Contact energy 1/2 k d^2 from the kernels against NumPy signed distances, every shape."""
    from softbody.model import Model

    rng = np.random.default_rng(1)
    pts = rng.uniform(-1.5, 1.5, size=(400, 3))
    data = {"simulation": {"duration": 0.01, "precision": "f64", "gravity": [0, 0, 0]},
            "body": [{"type": "points", "name": "cloud", "positions": pts.tolist(), "radius": 0.1}],
            "collider": [
                {"shape": "plane", "point": [0, -0.3, 0], "normal": [0.3, 1, -0.2], "stiffness": 1.0},
                {"shape": "sphere", "center": [0.5, 0.2, 0], "radius": 0.6, "stiffness": 2.0},
                {"shape": "box", "center": [-0.4, 0.3, 0.2], "half_extents": [0.5, 0.3, 0.7],
                 "rotation": [20, 35, -10], "stiffness": 3.0},
                {"shape": "capsule", "a": [-1, 0.5, -0.5], "b": [0.8, 1.0, 0.6], "radius": 0.3, "stiffness": 4.0}]}
    _, frames = run_frames(data)
    model = Model.from_scene(parse_scene(data))
    pen = [np.maximum(0.0, 0.1 - c.signed_distance(pts)) for c in model.colliders]
    assert all(p.max() > 0 and (p == 0).sum() > 10 for p in pen)  # every shape is touched and missed
    expected = sum(0.5 * c.k * np.sum(p ** 2) for c, p in zip(model.colliders, pen))
    assert frames.energy[0][3] == pytest.approx(expected, rel=1e-9)


def test_box_signed_distance_reference():
    from softbody.builders.colliders import collider_arrays
    from softbody.scene import BoxSpec

    box = collider_arrays(BoxSpec(shape="box", center=[1, 0, 0], half_extents=[1, 2, 3], name="b"))
    pts = np.array([[1, 0, 0], [2.5, 0, 0], [1, -2.5, 0], [3, 3, 0], [1.2, 0, 2.9]])
    np.testing.assert_allclose(box.signed_distance(pts), [-1, 0.5, 0.5, math.sqrt(2), -0.1], atol=1e-12)


def test_stability_estimate_for_a_uniform_chain():
    from softbody.model import Model
    from softbody.simulation import plan_timing
    from softbody.stability import estimate

    k, m = 400.0, 0.01
    data = {"simulation": {"duration": 1.0, "dt": "auto", "frame_rate": 10},
            "body": [{"type": "rope", "name": "r", "start": [0, 0, 0], "end": [1, 0, 0], "nodes": 20,
                      "node_mass": m, "stiffness": k}]}
    scene = parse_scene(data)
    model = Model.from_scene(scene)
    est = estimate(model, lambda zeta: 2.0 + 0 * zeta)
    assert est.omega_max == pytest.approx(2 * math.sqrt(k / m))  # interior nodes: 4 k / m
    assert est.dt_limit == pytest.approx(math.sqrt(m / k))  # explicit dt < sqrt(m / k)
    timing = plan_timing(model.settings, est)
    assert timing.dt <= 0.5 * est.dt_limit and timing.steps_per_frame * timing.dt == pytest.approx(0.1)


def test_runtime_never_frees_a_live_simulation_and_recycles_dropped_ones(monkeypatch):
    """One runtime object: another precision is refused while a Simulation lives; dropped ones are recycled.

    The tree limit is lowered to 8 trees above the runtime's reserve for one more Simulation, so the
    recycling comes within 8 builds of a rope (a few trees each) instead of after ~170 at the real 512.
    """
    import gc

    from softbody import runtime
    from softbody.runtime import RUNTIME, TREES_PER_SIMULATION, RuntimeBusy
    from softbody.simulation import Simulation

    def rope(precision):
        return parse_scene({"simulation": {"duration": 0.02, "precision": precision},
                            "body": [{"type": "rope", "name": "r", "start": [0, 1, 0], "end": [1, 1, 0], "nodes": 4,
                                      "pin": ["start"]}], "probe": [{"body": "r", "node": 3}]})

    gc.collect()
    live = Simulation(rope("f32"))
    expected = live.run().probes["r0"]
    with pytest.raises(RuntimeBusy, match="cannot build a f64 Simulation on cpu while 1 f32"):
        Simulation(rope("f64"))
    live.restart()  # the refusal left the live Simulation usable
    assert np.array_equal(live.run().probes["r0"], expected)
    del live
    gc.collect()
    inits = RUNTIME.inits
    monkeypatch.setattr(runtime, "MAX_TREES", RUNTIME.trees() + TREES_PER_SIMULATION + 8)
    # more Simulations than the (lowered) limit holds, each dropped before the next
    for _ in range(8):
        sim = Simulation(rope("f32"))
        assert sim.run().status == "ok"
        del sim
    assert RUNTIME.trees() < runtime.MAX_TREES and RUNTIME.inits > inits
    f64 = Simulation(rope("f64"))  # nothing alive: another precision is fine
    assert RUNTIME.config == ("f64", "cpu") and f64.run().status == "ok"


def test_pace_runs_the_faster_kernel_and_keeps_trying_the_other():
    """integrators.base.Pace: team first, the serial kernel tried for PACE_TRIAL launches after PACE_EVERY,
    whichever was faster runs next; a trial that loses doubles the wait before the next.
    The fake kernels advance a clock of the test's own, so the load of the machine cannot change the outcome."""
    from softbody.integrators import base

    calls, now = [], [0.0]

    def kernel(name, seconds):
        def run(steps, src, s0, lo, t0, h):
            calls.append(name)
            now[0] += seconds
        return run

    def clock():
        return now[0]

    every, trial = base.PACE_EVERY, base.PACE_TRIAL
    pace = base.Pace(kernel("team", 0.004), kernel("serial", 0.001), clock)
    for _ in range(every + 3):
        pace.launch(4, 0, 0, 0, 0.0, 1.0)
    assert calls[:every] == ["team"] * (every - 1) + ["serial"]
    assert calls[every:] == ["serial"] * 3  # faster: it took over
    slow = base.Pace(kernel("team", 0.001), kernel("serial", 0.004), clock)
    calls.clear()
    for _ in range(3 * every + trial):
        slow.launch(4, 0, 0, 0, 0.0, 1.0)
    trials = [k for k, c in enumerate(calls) if c == "serial"]
    first = list(range(every - 1, every - 1 + trial))
    assert trials == first + [k + 2 * every + trial - 1 for k in first]  # then 2 x PACE_EVERY later


def test_pace_goes_back_to_the_team_after_one_slow_launch():
    """One team launch slowed by something else (here the 12th: 10 ms instead of 1) hands the run to the
    serial kernel (3 ms); the team's next trial starts on a cold core (6 ms for its first launch after a
    serial one, as an idle core of this VM takes milliseconds to wake), and it must still win back the run:
    a trial's fastest launch counts."""
    from softbody.integrators import base

    calls, now = [], [0.0]

    def team(steps, src, s0, lo, t0, h):
        cold = bool(calls) and calls[-1] == "serial"
        calls.append("team")
        now[0] += 0.010 if len(calls) == 12 else 0.006 if cold else 0.001

    def serial(steps, src, s0, lo, t0, h):
        calls.append("serial")
        now[0] += 0.003

    pace = base.Pace(team, serial, lambda: now[0])
    for _ in range(300):
        pace.launch(4, 0, 0, 0, 0.0, 1.0)
    assert pace.used["team"] >= 0.8 * 300, pace.used


def test_switching_between_team_and_serial_launches_keeps_the_bits(monkeypatch):
    """A team run whose Pace switches kernels every other launch gives the serial kernel's bits."""
    from softbody.integrators import base

    def probed(execution):  # probes every step: the serial launches record into the team's rows
        data = cloth_scene(execution)
        data["simulation"]["probe_rate"] = "step"
        data["probe"] = [{"name": "p", "body": "c", "node": 40}]
        return data

    class Probed(Frames):
        def probe_rows(self, rows):
            self.rows = getattr(self, "rows", []) + [np.concatenate([[t], xv]) for t, _, xv in rows]

    from softbody.simulation import Simulation

    def run(data):
        sim, frames = Simulation(parse_scene(data)), Probed()
        assert sim.run(observer=frames).status == "ok"
        return sim, frames

    _, serial = run(probed("serial"))
    monkeypatch.setattr(base, "PACE_EVERY", 2)  # a trial of the other kernel every second launch
    monkeypatch.setattr(base, "PACE_MAX", 2)
    sim, mixed = run(probed("parallel"))
    assert sim.integrator.team and min(sim.integrator.pace.used.values()) >= 2
    for a, b in zip(serial.x, mixed.x):
        assert np.array_equal(a, b)
    assert len(serial.rows) == len(mixed.rows) > 10
    assert all(np.array_equal(a, b) for a, b in zip(serial.rows, mixed.rows))


def test_threads_that_leave_a_launch_keep_the_bits(monkeypatch):
    """integrators.base.team_kernel with SPIN_LIMIT 0: a thread leaves the launch at the first barrier
    it has to wait at, and the threads left behind take its chunks; five tasks on this runtime's
    threads leave often, and the frames are still the serial kernel's bit for bit."""
    from softbody.integrators import base
    from softbody.simulation import Simulation

    def scene(execution):
        data = cloth_scene(execution)
        data["body"][0]["resolution"] = [30, 30]
        data["simulation"]["duration"] = 0.2
        return data

    _, serial = run_frames(scene("serial"))
    monkeypatch.setattr(base, "SPIN_LIMIT", 0)
    monkeypatch.setattr(base, "team_size", lambda: 5)
    monkeypatch.setattr(base, "PACE_EVERY", 10 ** 6)  # every launch on the team kernel
    sim, frames = Simulation(parse_scene(scene("parallel"))), Frames()
    assert sim.run(observer=frames).status == "ok"
    assert sim.integrator.pace.used["serial"] == 0
    print("threads that left:", sim.integrator.team_leaves[None], "launches:", sim.integrator.pace.used["team"])
    assert sim.integrator.team_leaves[None] > 0
    for a, b in zip(serial.x, frames.x):
        assert np.array_equal(a, b)


def test_front_end_messages_are_taichis_own_and_made_once():
    """softbody/taichi_front.py keeps each source-position message Taichi's front end builds: the messages
    (and so a compile error's text) are those Taichi makes, and a helper inlined twice makes its messages once."""
    import taichi as ti

    from softbody import runtime
    from taichi.lang.ast import ast_transformer_utils as utils

    runtime.ensure("f32")
    memo = utils.ASTTransformerContext.get_pos_info
    assert memo.softbody_memo
    seen = []

    def recording(self, node):
        out = memo(self, node)
        assert out == memo.made(self, node)  # what Taichi itself makes for that node
        seen.append(out)
        return out

    utils.ASTTransformerContext.get_pos_info = recording
    try:
        @ti.func
        def helper(a):
            return a * 2.0 + 1.0

        @ti.kernel
        def uses_it_twice() -> ti.f32:
            return helper(1.0) + helper(2.0)

        assert uses_it_twice() == 8.0

        @ti.kernel
        def broken() -> ti.f32:
            return not_defined_anywhere + 1.0  # noqa: F821

        with pytest.raises(Exception) as err:
            broken()
    finally:
        utils.ASTTransformerContext.get_pos_info = memo
    assert len(seen) > len(set(seen))  # the helper's nodes again at its second call
    text = str(err.value)
    assert "test_engine.py" in text and "not_defined_anywhere" in text and "^" in text


def test_the_runtime_lets_taichis_kernel_cache_hold_a_gigabyte():
    """runtime.KERNEL_CACHE_BYTES reaches ti.init: at Taichi's own 100 MB the cache deleted kernels softbody still used."""
    from softbody import runtime
    from taichi.lang import impl

    runtime.ensure(runtime.RUNTIME.config[0] if runtime.RUNTIME.config else "f32")
    assert runtime.KERNEL_CACHE_BYTES == 1024 ** 3
    assert impl.current_cfg().offline_cache_max_size_of_files == runtime.KERNEL_CACHE_BYTES
    assert impl.current_cfg().offline_cache


def test_front_end_source_lookups_are_inspects_own():
    """softbody/taichi_front.py keeps the source file and lines of each kernel's and ti.func's code and the
    answer to "is this decorator in a class body": what Taichi's own lookups give, a fresh list each time."""
    import inspect

    from softbody import runtime  # noqa: F401  (installs the memos)
    from taichi.lang import kernel_impl
    from taichi.lang.ast import checkers

    def helper(a):
        return a + 1

    for module in (kernel_impl, checkers):
        assert module.getsourcelines.softbody_memo and module.getsourcefile.softbody_memo
        lines, start = module.getsourcelines(helper)
        assert (lines, start) == inspect.getsourcelines(helper)
        lines.append("changed")
        assert module.getsourcelines(helper)[0] == inspect.getsourcelines(helper)[0]
        assert module.getsourcefile(helper) == inspect.getsourcefile(helper)
    inside = kernel_impl._inside_class
    assert inside.softbody_memo

    def here():
        return inside(1), inside.made(1)

    assert here() == here() == (False, False)

    class Body: asked = (inside(1), inside.made(1))  # noqa: E701  (a class statement's own line: True)

    assert Body.asked == (True, True)


def test_compile_options_reach_taichi_unless_the_environment_sets_them():
    """runtime.COMPILE_OPTIONS (cfg_optimization off, opt_level 0) are what ti.init got; TI_CFG_OPTIMIZATION=1
    and TI_OPT_LEVEL=1 in the environment give Taichi's defaults back (a child process: Taichi reads them at
    init)."""
    import os

    from softbody import runtime
    from taichi.lang import impl

    runtime.ensure(runtime.RUNTIME.config[0] if runtime.RUNTIME.config else "f32")
    assert runtime.COMPILE_OPTIONS == {"cfg_optimization": False, "opt_level": 0}
    if "TI_CFG_OPTIMIZATION" not in os.environ:
        assert impl.current_cfg().cfg_optimization is False
    if "TI_OPT_LEVEL" not in os.environ:
        assert impl.current_cfg().opt_level == 0
    code = ("from softbody import runtime; runtime.ensure('f32'); from taichi.lang import impl; "
            "print(impl.current_cfg().cfg_optimization, impl.current_cfg().opt_level)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "TI_CFG_OPTIMIZATION": "1", "TI_OPT_LEVEL": "1"})
    assert out.stdout.strip().splitlines()[-1] == "True 1", out.stderr


def test_the_ledger_counts_each_kernels_first_launch_once_a_runtime():
    """taichi_front.LEDGER counts a kernel at its first launch only, and again after a fresh runtime (Taichi
    compiles or loads it again there): a kernel new to this process and cache compiles, the same code on a
    fresh runtime comes from Taichi's cache."""
    import taichi as ti

    from softbody import runtime
    from softbody.taichi_front import LEDGER

    runtime.ensure("f32", fresh=True)
    x = ti.field(ti.f32, shape=4)
    marker = float(np.random.default_rng().integers(1 << 20))  # new code, so compiled whatever the cache holds

    @ti.kernel
    def fill_marker():
        for i in x:
            x[i] = marker

    before = LEDGER.counts()
    fill_marker()
    fill_marker()
    first = LEDGER.since(before)
    assert (first["kernels_compiled"], first["kernels_loaded"]) == (1, 0) and first["compile_s"] > 0
    runtime.ensure("f32", fresh=True)
    x = ti.field(ti.f32, shape=4)
    before = LEDGER.counts()
    fill_marker()
    again = LEDGER.since(before)
    assert (again["kernels_compiled"], again["kernels_loaded"]) == (0, 1) and again["cache_load_s"] > 0
