"""Batched runs (issue 18): copies of a scene side by side in one simulation give the bits of their runs alone.

Each copy keeps its own dt (auto with its own stiffness) and substeps a frame; a copy that
diverges stops and the others go on; a sweep batches by default and ``--no-batch`` runs every run
in its own process, with the same table apart from wall time; ``--resume`` reruns only what is missing.
"""
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import softbody
from conftest import oscillator_toml
from softbody.batch import BATCH_KEYS, BatchSimulation, batch_key, split_evenly
from softbody.cli import main
from softbody.model import Model
from softbody.scene import scene_data
from softbody.simulation import SETUP_KEYS
from softbody.sweeps.execute import plan_units


class Record:
    """Every frame (index, t, x, v, energy) and probe row a run hands out."""

    def __init__(self):
        self.frames, self.probes = [], []

    def frame(self, index, t, x, v, energy):
        self.frames.append((index, t, x.copy(), v.copy(), energy.copy()))

    def probe_rows(self, rows):
        self.probes += [(t, name, np.array(s)) for t, name, s in rows]


def jelly(stiffness=400.0, damping=0.5, velocity=(0.3, 0.0, 0.0), mass=1.0, duration=0.15, floor=None, **sim):
    """A 3 x 3 x 3 jelly dropped onto a floor with friction (``floor``: its keys changed), probed at its top corner."""
    return softbody.make_scene(
        "jelly", simulation={"duration": duration, "frame_rate": 20, "probe_rate": "step", "precision": "f64", **sim},
        body=[{"type": "block", "name": "jelly", "origin": [-0.1, 0.12, -0.1], "size": [0.2, 0.2, 0.2],
               "resolution": [3, 3, 3], "mass": mass, "stiffness": stiffness, "damping": damping, "radius": 0.005,
               "velocity": list(velocity)}],
        collider=[{"shape": "plane", "name": "floor", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0],
                   "stiffness": 3000.0, "damping": 1.0, "friction": 0.5, **(floor or {})}],
        probe=[{"name": "top", "body": "jelly", "node": 26}])


def drape(stiffness=400.0, damping=0.05, ball=None, **sim):
    """A small cloth falling onto a ball that moves up through it (the collider's pose depends on t; ``ball``: its
    keys changed)."""
    return softbody.make_scene(
        "drape", simulation={"duration": 0.15, "probe_rate": "step", "precision": "f64", **sim},
        body=[{"type": "cloth", "name": "sheet", "origin": [-0.5, 0.3, -0.5], "size": [1.0, 1.0],
               "resolution": [6, 6], "stiffness": stiffness, "damping": damping, "radius": 0.01}],
        collider=[{"shape": "sphere", "name": "ball", "center": [0.0, 0.0, 0.0], "radius": 0.3,
                   "velocity": [0.0, 0.8, 0.0], "angular_velocity": [0.0, 2.0, 0.0], "friction": 0.3, **(ball or {})}],
        probe=[{"body": "sheet", "node": 18}])


def alone(scene):
    rec = Record()
    return softbody.Simulation(scene, fresh_runtime=True).run(rec), rec  # fresh: kernels from the offline cache


def assert_same(a: Record, b: Record, what: str):
    assert len(a.frames) == len(b.frames), what
    for fa, fb in zip(a.frames, b.frames):
        assert fa[:2] == fb[:2], what
        for qa, qb in zip(fa[2:], fb[2:]):
            assert np.array_equal(qa, qb), f"{what}: frame {fa[0]}"
    assert len(a.probes) == len(b.probes) and all(
        pa[:2] == pb[:2] and np.array_equal(pa[2], pb[2]) for pa, pb in zip(a.probes, b.probes)), what


def run_batch(scenes):
    """(the copies' timings, results, records) of the scenes as one batch, which is dropped again."""
    sim = softbody.Simulation(scenes, fresh_runtime=True)  # a list of scenes makes a BatchSimulation
    assert isinstance(sim, BatchSimulation)
    recs = [Record() for _ in scenes]
    return [c.timing for c in sim.copies], sim.run(recs), recs


@pytest.mark.parametrize("make, variants", [
    (jelly, [dict(stiffness=200.0, damping=0.2), dict(stiffness=1600.0, damping=2.0, velocity=(0.0, -1.0, 0.5)),
             dict(stiffness=600.0, mass=3.0)]),
    (drape, [dict(stiffness=200.0), dict(stiffness=900.0, damping=0.3), dict(stiffness=400.0, dt=2e-4)]),
    (drape, [dict(ball=dict(velocity=[0.2, 1.2, 0.0], center=[0.1, -0.05, 0.0], radius=0.25, friction=0.8)),
             dict(stiffness=900.0, ball=dict(angular_velocity=[1.0, -3.0, 0.0], stiffness=4000.0)),
             dict(stiffness=400.0, dt=2e-4, gravity=[0.0, -5.0, 0.0])]),
], ids=["soft", "moving_collider", "own_collider_motion"])
def test_batch_equals_runs_alone_bit_for_bit(make, variants):
    scenes = [make(**v) for v in variants]
    timings, results, recs = run_batch(scenes)
    assert len({t.dt for t in timings}) == len(scenes)  # each copy its own step (and substeps a frame)
    assert len({t.steps_per_frame for t in timings}) > 1
    for j, scene in enumerate(scenes):
        res, rec = alone(scene)
        assert results[j].status == res.status == "ok"
        assert_same(rec, recs[j], f"copy {j}")
        for k in ("steps", "frames", "dt", "max_penetration", "execution", "stability"):
            assert results[j].summary[k] == res.summary[k], k
        for name, rows in res.probes.items():
            assert np.array_equal(rows, results[j].probes[name])


def test_verlet_batch_and_topology_key():
    scenes = [jelly(stiffness=k, integrator="verlet") for k in (300.0, 1200.0)]
    _, results, recs = run_batch(scenes)
    for j, scene in enumerate(scenes):
        assert_same(alone(scene)[1], recs[j], f"verlet copy {j}")
    key = lambda s: batch_key(Model.from_scene(s))  # noqa: E731
    assert key(jelly(stiffness=300.0)) == key(jelly(stiffness=900.0, damping=2.0, mass=2.0, dt=1e-4))
    assert key(jelly()) != key(jelly(integrator="verlet"))  # another integrator: another batch
    # gravity and collider data are per copy where copies differ (PerCopy); what is compiled in is in the key
    assert key(jelly()) == key(jelly(gravity=[0.0, -1.0, 0.0], floor=dict(friction=0.9, point=[0.0, 0.1, 0.0])))
    assert key(jelly()) != key(jelly(floor=dict(friction=0.0)))  # friction code or none
    assert key(jelly()) != key(jelly(floor=dict(response="impulse")))
    assert key(jelly(integrator="implicit_euler")) is None  # its CG solve spans all nodes
    with pytest.raises(ValueError, match="differs from scene 0 in topology"):
        BatchSimulation([jelly(), jelly(integrator="verlet")])


@pytest.mark.filterwarnings("ignore::softbody.simulation.StabilityWarning")
def test_a_diverging_copy_stops_alone_and_the_others_go_on():
    scenes = [jelly(stiffness=400.0, dt=0.02, duration=0.5), jelly(stiffness=800.0, duration=0.3)]  # omega h >> 2
    _, results, recs = run_batch(scenes)
    assert [r.status for r in results] == ["diverged", "ok"]
    for j, scene in enumerate(scenes):
        res, rec = alone(scene)
        assert res.status == results[j].status and res.message == results[j].message
        assert res.summary["frames"] == results[j].summary["frames"]
        assert res.summary["steps"] == results[j].summary["steps"]
        assert_same(rec, recs[j], f"copy {j}")
    assert results[0].summary["steps"] * 0.02 < 0.3  # it stopped before the other copy's end


def test_plan_units_balances_work_and_keeps_the_unbatchable_alone():
    assert split_evenly([5.0, 1.0, 1.0, 1.0, 1.0, 1.0], 2) == [[0], [1, 2, 3, 4, 5]]
    assert sorted(map(len, split_evenly([1.0] * 9, 2))) == [4, 5]
    tasks = [{"run": f"{k:04d}", "scene_data": scene_data(jelly(stiffness=100.0 * (k + 1)))}
             for k in range(5)]
    tasks.append({"run": "0005", "scene_data": {"invalid": "bad"}})
    units = plan_units(tasks, 2)
    assert sorted(len(u) for u in units) == [1, 2, 3]
    assert plan_units(tasks, 2, batch=False) == [[t] for t in tasks]



def test_the_limit_table_follows_the_exact_stability_limit():
    """The table that weighs a sweep's runs (Method.omega_h_limit_table) against the exact limit, between
    and off its points: 0.2 % for symplectic Euler and Verlet (asserted 0.5 %), 20 % at the kinks of RK4 and
    explicit Euler at zeta = 1 (asserted 25 %)."""
    from softbody.methods import get

    zeta = np.geomspace(1e-3, 10.0, 41)
    for name, tol in (("symplectic_euler", 0.005), ("verlet", 0.005), ("rk4", 0.25), ("explicit_euler", 0.25)):
        cls = get(name)
        table, exact = cls.omega_h_limit_table(zeta), cls.omega_h_limit(zeta)
        assert np.all(np.abs(table / exact - 1) < tol), name
    assert np.all(np.isinf(get("implicit_euler").omega_h_limit_table(zeta)))


def test_the_work_of_a_copy_counts_the_steps_its_damping_asks_for():
    """A group's work is its copies' planned node steps, with dt = "auto" as each run plans it: damping
    shortens the stable step, so the most damped jellies take several times the steps of the least."""
    from softbody.batch import step_cost

    specs = [jelly(damping=c, duration=0.4) for c in (0.2, 1.0, 3.0, 5.0)]
    costs = [step_cost(Model.from_scene(s)) for s in specs]
    sims = [softbody.Simulation(s) for s in (specs[0], specs[-1])]
    for cost, sim in zip((costs[0], costs[-1]), sims):  # the limit from a table: within 0.2 % (base.py)
        assert cost == pytest.approx(sim.timing.total_steps * 27, rel=0.01)
    assert costs[-1] > 2 * costs[0]
    units = plan_units([{"run": f"{k:04d}", "scene_data": scene_data(s)} for k, s in enumerate(specs)], 2)
    assert sorted([int(t["run"]) for t in u] for u in units) == [[0, 1, 2], [3]]  # the most damped against the rest
SCENE = oscillator_toml(damping=0.1, precision='"f64"')

SWEEP = """
scene = "osc.toml"

[grid]
"body.osc.stiffness" = [100.0, 1.0e4]
"simulation.dt" = [1.0e-3, 0.025]

[metrics]
x_max = "probe.tip.x.max"
drift = "energy_drift"
"""



def batched_and_alone(tmp_path):
    """Run ``tmp_path/s.toml`` batched (one worker) and ``--no-batch`` (two); assert the two tables are equal
    apart from wall time and return the two folders and the two tables without wall_s."""
    a, b = tmp_path / "batched", tmp_path / "alone"
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(a), "--workers", "1"]) == 0
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(b), "--workers", "2", "--no-batch"]) == 0
    ta, tb = (pd.read_csv(o / "results.csv").drop(columns=["wall_s"]) for o in (a, b))
    pd.testing.assert_frame_equal(ta, tb)
    return a, b, ta, tb


def test_sweep_batched_equals_no_batch_and_resume_reruns_only_the_missing(tmp_path, capsys):
    (tmp_path / "osc.toml").write_text(SCENE)
    (tmp_path / "s.toml").write_text(SWEEP)
    a, b, ta, tb = batched_and_alone(tmp_path)
    assert list(ta["status"]) == ["ok"] * 3 + ["diverged"]  # k = 1e4, dt = 0.025: omega h = 2.5
    assert (a / "runs/0000/group.json").exists() and not list(b.glob("runs/*/group.json"))
    for run in ta["run"]:
        for name in ("probes.csv", "energy.csv"):
            assert (a / f"runs/{run:04d}" / name).read_bytes() == (b / f"runs/{run:04d}" / name).read_bytes()
    # lose two runs: --resume runs just those, together, in a new group
    for run in ("0001", "0003"):
        (a / "runs" / run / "row.json").unlink()
    before = {p.parent.name: p.stat().st_mtime_ns for p in a.glob("runs/*/row.json")}
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(a), "--workers", "1", "--resume"]) == 0
    assert "2 kept from before" in capsys.readouterr().err
    after = {p.parent.name: p.stat().st_mtime_ns for p in a.glob("runs/*/row.json")}
    assert all(after[k] == before[k] for k in before) and len(after) == 4
    group = json.loads((a / "runs/0001/group.json").read_text())
    assert [Path(p).parent.name for p in group["tasks"]] == ["0001", "0003"]
    pd.testing.assert_frame_equal(pd.read_csv(a / "results.csv").drop(columns=["wall_s"]), tb)


JELLY = """
[simulation]
duration = 0.3
frame_rate = 20
probe_rate = "step"
precision = "f64"

[[body]]
name = "jelly"
type = "block"
origin = [-0.1, 0.12, -0.1]
size = [0.2, 0.2, 0.2]
resolution = [3, 3, 3]
stiffness = 400.0
damping = 0.5
radius = 0.005
velocity = [0.4, 0.0, 0.0]

[[collider]]
name = "floor"
shape = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
stiffness = 3000.0
damping = 1.0
friction = 0.5

[[collider]]
name = "wall"
shape = "plane"
point = [0.13, 0.0, 0.0]
normal = [-1.0, 0.0, 0.0]
response = "impulse"
restitution = 0.5
friction = 0.2

[[probe]]
name = "top"
body = "jelly"
node = 26
"""

PER_COPY_SWEEP = """
scene = "jelly.toml"

[zip]
"simulation.gravity" = [[0.0, -9.81, 0.0], [0.0, -4.0, 0.5], [1.0, -14.0, 0.0]]
"collider.floor.friction" = [0.5, 0.1, 0.9]
"collider.floor.point" = [[0.0, 0.0, 0.0], [0.0, 0.03, 0.0], [0.0, -0.01, 0.0]]
"collider.wall.restitution" = [0.5, 0.0, 0.9]
"collider.wall.point" = [[0.13, 0.0, 0.0], [0.12, 0.0, 0.0], [0.14, 0.0, 0.0]]

[metrics]
x_max = "probe.top.x.max"
y_min = "probe.top.y.min"
penetration = "max_penetration"
"""


@pytest.mark.parametrize("precision", ["f32", "f64"])
def test_sweep_over_gravity_friction_restitution_and_collider_pose_batches_bit_for_bit(tmp_path, precision):
    """Copies that differ in gravity and collider data read them per copy (batch.PerCopy): one group, and every
    file of every run (frames, probes, energy, summary) and the table what --no-batch writes."""
    (tmp_path / "jelly.toml").write_text(JELLY.replace('precision = "f64"', f'precision = "{precision}"'))
    (tmp_path / "s.toml").write_text(PER_COPY_SWEEP)
    a, b, ta, tb = batched_and_alone(tmp_path)
    assert list(ta["status"]) == ["ok"] * 3
    assert ta["x_max"].nunique() == 3 and ta["y_min"].nunique() == 3 and (ta["penetration"] > 0).all()
    assert (ta["x_max"] > np.array([0.13, 0.12, 0.14]) - 0.0055).all()  # every copy reaches its wall (radius 0.005)
    group = json.loads((a / "runs/0000/group.json").read_text())
    assert [Path(p).parent.name for p in group["tasks"]] == ["0000", "0001", "0002"]  # one group of three
    timing = SETUP_KEYS + BATCH_KEYS + ("sim_wall_s", "write_s", "node_steps_per_s", "out_dir", "pvd")
    for run in ("0000", "0001", "0002"):
        files = sorted(p.relative_to(b / "runs" / run) for p in (b / "runs" / run).rglob("*")
                       if p.is_file() and p.name not in ("summary.json", "row.json", "result.json", "task.json", "log.txt"))
        assert any(p.suffix == ".vtu" for p in files) and Path("probes.csv") in files and Path("energy.csv") in files
        for name in files:
            assert (a / "runs" / run / name).read_bytes() == (b / "runs" / run / name).read_bytes(), f"{run}/{name}"
        sa, sb = (json.loads((o / "runs" / run / "summary.json").read_text()) for o in (a, b))
        assert {k: v for k, v in sa.items() if k not in timing} == {k: v for k, v in sb.items() if k not in timing}


def test_copies_slide_as_coulomb_friction_under_their_own_gravity_and_friction():
    """A jelly resting on the floor (its bottom nodes' radius touching it) and sliding at v0 = 1 m/s: its top corner
    is at x0 + v0 T - mu g T^2 / 2 at T = 1 s (mu g T < v0: still sliding), each copy with its own floor friction
    and gravity; within 0.2 % of the slide (0.04 % seen)."""
    cases = [(0.1, 1.62), (0.4, 1.62), (0.2, 3.71)]  # (mu, g): Moon, Moon, Mars
    scenes = [softbody.load_scene(Path(__file__).parents[1] / "examples/jelly_block.toml", [
        "simulation.duration=1.0", "simulation.frame_rate=5", "body.jelly.resolution=[4, 4, 4]",
        "body.jelly.origin=[-0.2, 0.005, -0.2]", "body.jelly.velocity=[1.0, 0.0, 0.0]", "probe.top.node=63",
        f"collider.floor.friction={mu}", f"simulation.gravity=[0.0, {-g}, 0.0]"]) for mu, g in cases]
    sim = softbody.Simulation(scenes)
    assert sim.model.per_copy.gravity is not None and sim.model.per_copy.colliders is not None
    for (mu, g), res in zip(cases, sim.run()):
        top = res.probes["top"]
        x0, expected = top[0, 1], top[0, 1] + 1.0 - 0.5 * mu * g
        assert abs(top[-1, 1] - expected) < 0.002 * (expected - x0), (mu, g, top[-1, 1], expected)


def test_stable_limits_of_many_zetas_at_once_are_those_of_one_at_a_time():
    """The dt = "auto" limit scan, vectorised (methods._limits), gives the scalar scan's numbers exactly."""
    import math

    from softbody import integrators, methods

    def scalar(cls, zeta):  # the scan one point at a time
        grid = np.linspace(1e-4, 12.0, 1200)
        stable = [cls.spectral_radius(a, zeta) <= 1 + 1e-9 for a in grid]
        if not stable[0] or all(stable):
            return 0.0 if not stable[0] else math.inf
        lo, hi = grid[stable.index(False) - 1], grid[stable.index(False)]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if cls.spectral_radius(mid, zeta) <= 1 + 1e-9 else (lo, mid)
        return lo

    class Island(methods.Method):  # unstable only past omega h = 7: the scan's last piece finds it
        name = "island"

        @staticmethod
        def oscillator_step(state, a, zeta):
            return np.array([(0.99 + 0.5 * np.exp(-10 * (a - 7 - zeta) ** 2)) * state[0], 0.5 * state[1]])

    cases = (("explicit_euler", [0.0, 0.37]), ("rk4", [0.05, 1.7]), ("symplectic_euler", [0.02, 0.9, 2.4]),
             ("verlet", [0.1, 1.0]), (Island, [0.0, 3.0, 6.0]))  # 6.0: stable up to 12, inf
    for cls, zetas in cases:
        cls = integrators.get(cls) if isinstance(cls, str) else cls
        methods._LIMITS.clear()
        assert methods._limits(cls, zetas) == [scalar(cls, z) for z in zetas], cls.name


def test_closed_form_stability_test_is_lapacks_bit_for_bit():
    """methods._stable (the 2 x 2 eigenvalues' closed form away from the bound, LAPACK near it) gives the
    booleans of spectral_radii <= 1 + tol, also at points a hair from each zeta's limit."""
    from softbody import integrators, methods

    rng = np.random.default_rng(5)
    for name in ("symplectic_euler", "explicit_euler", "rk4", "verlet"):
        cls = integrators.get(name)
        z = np.concatenate([np.exp(rng.uniform(np.log(1e-6), np.log(50), 200)), [0.0, 0.5, 1.0, 2.0]])
        limit = np.array(methods._limits(cls, [float(v) for v in z]))
        near = limit[:, None] * (1 + np.array([-1e-6, -1e-9, -1e-12, 0.0, 1e-12, 1e-9, 1e-6]))
        a = np.concatenate([rng.uniform(0, 12, 20000), near[np.isfinite(near)]])
        zz = np.concatenate([rng.choice(z, 20000), np.broadcast_to(z[:, None], near.shape)[np.isfinite(near)]])
        assert np.array_equal(methods._stable(cls, a, zz), cls.spectral_radii(a, zz) <= 1 + methods.SCAN_TOL), name


def ball_on_cloth(stiffness=800.0, duration=0.05, ball=None, **sim):
    """A rigid ball dropped onto a small pinned cloth (two-way soft-rigid coupling; ``ball``: its keys changed)."""
    return softbody.make_scene(
        "ball", simulation={"duration": duration, "precision": "f64", "frame_rate": 50, **sim},
        body=[{"type": "cloth", "name": "sheet", "origin": [-0.3, 0.0, -0.3], "size": [0.6, 0.6],
               "resolution": [5, 5], "stiffness": stiffness, "damping": 0.2, "radius": 0.04, "pin": ["corners"]}],
        rigid=[{"name": "ball", "shape": "sphere", "radius": 0.1, "mass": 0.3, "position": [0.0, 0.15, 0.0],
                "stiffness": 3000.0, "damping": 0.5, **(ball or {})}])


def test_coupled_soft_rigid_copies_have_worlds_of_their_own_bit_for_bit():
    """Soft-rigid scenes batch with a rigid world a copy (batch.CopyWorlds, each its own dt, gravity and bodies):
    every frame, probe, rigid row and summary figure is that of the run alone; the ball lands on each cloth."""
    scenes = [ball_on_cloth(400.0, duration=0.1, ball={"velocity": [0.0, -1.5, 0.0]}),
              ball_on_cloth(1600.0, duration=0.1, gravity=[0.0, -14.0, 0.0],
                            ball={"mass": 0.6, "position": [0.05, 0.16, 0.0], "velocity": [0.0, -2.0, 0.0], "friction": 0.4})]
    timings, results, recs = run_batch(scenes)
    assert timings[0].dt != timings[1].dt
    timing = SETUP_KEYS + BATCH_KEYS + ("sim_wall_s", "node_steps_per_s", "rigid_step_s")
    for j, scene in enumerate(scenes):
        res, rec = alone(scene)
        assert results[j].status == res.status == "ok" and res.summary["max_penetration"] > 0.0
        assert_same(rec, recs[j], f"copy {j}")
        assert res.rigids["ball"].shape[0] > 2 and np.array_equal(res.rigids["ball"], results[j].rigids["ball"])
        assert {k: v for k, v in res.summary.items() if k not in timing} == \
            {k: v for k, v in results[j].summary.items() if k not in timing}
    assert results[0].rigids["ball"][-1, 2] != results[1].rigids["ball"][-1, 2]
    key = lambda s: batch_key(Model.from_scene(s))  # noqa: E731
    assert key(scenes[0]) == key(scenes[1]) and key(scenes[0]).startswith("rigid:")
    tasks = [{"run": f"{k:04d}", "scene_data": scene_data(ball_on_cloth(100.0 * (k + 1)))} for k in range(10)]
    assert sorted(len(u) for u in plan_units(tasks, 1)) == [5, 5]  # at most MAX_RIGID_COPIES = 8 a batch
    rigid_only = softbody.make_scene("box", simulation={"duration": 0.1},
                                     rigid=[{"name": "b", "shape": "box", "half_extents": [0.1, 0.1, 0.1], "position": [0, 1, 0]}])
    assert batch_key(Model.from_scene(rigid_only)) is None


def test_deferred_sync_flushes_once_on_leaving(tmp_path, monkeypatch):
    """A sweep process's files: no fsync a file inside deferred_sync, one os.sync on leaving the outermost."""
    import softbody.io.atomic as atomic

    calls = []
    monkeypatch.setattr(atomic.os, "fsync", lambda fd: calls.append("fsync"))
    monkeypatch.setattr(atomic.os, "sync", lambda: calls.append("sync"))
    atomic.write_atomic(tmp_path / "a.txt", "alone")
    assert calls == ["fsync"]
    with atomic.deferred_sync():
        with atomic.deferred_sync():
            atomic.write_atomic(tmp_path / "b.txt", "in a batch")
        assert calls == ["fsync"]
    assert calls == ["fsync", "sync"] and (tmp_path / "b.txt").read_text() == "in a batch"
    assert not list(tmp_path.glob(".*.tmp"))


def test_scene_files_read_once_give_fresh_copies(tmp_path):
    """read_toml keeps the parse of a file's text (a sweep reads its scene once a run): each call a fresh copy, new text parsed."""
    from softbody.scene import read_toml

    path = tmp_path / "osc.toml"
    path.write_text(SCENE)
    first = read_toml(path)
    first["body"][0]["stiffness"] = -1.0
    assert read_toml(path)["body"][0]["stiffness"] == 100.0
    path.write_text(SCENE.replace("stiffness = 100.0", "stiffness = 250.0"))  # same size, maybe the same mtime
    assert read_toml(path)["body"][0]["stiffness"] == 250.0


def rope(stiffness=2000.0, damping=0.05, mass=0.3, ball=None, **sim):
    """A rope pinned at one end swinging down onto a still ball with friction (``ball``: its keys changed)."""
    return softbody.make_scene(
        "rope", simulation={"duration": 0.2, "frame_rate": 20, "probe_rate": "step", **sim},
        body=[{"type": "rope", "name": "rope", "start": [0.0, 0.5, 0.0], "end": [0.6, 0.5, 0.0], "nodes": 13,
               "stiffness": stiffness, "damping": damping, "mass": mass, "radius": 0.01, "pin": ["start"]}],
        collider=[{"shape": "sphere", "name": "ball", "center": [0.45, 0.25, 0.0], "radius": 0.15, "stiffness": 5000.0,
                   "damping": 2.0, "friction": 0.4, **(ball or {})}],
        probe=[{"name": "tip", "body": "rope", "node": 12}])


@pytest.mark.parametrize("make, variants", [
    # 10 copies in f32: a group of 8 lanes and one of 2 (its other lanes masked), each copy its own dt
    (jelly, [dict(stiffness=200.0 * (1 + j), damping=0.1 + 0.3 * j, mass=1.0 + 0.2 * j, velocity=(0.1 * j, -0.5, 0.0),
                  precision="f32", floor=dict(friction=0.1 + 0.1 * j, point=[0.0, 0.002 * j, 0.0])) for j in range(10)]),
    (rope, [dict(stiffness=1000.0), dict(stiffness=3000.0, damping=0.2, mass=0.6, ball=dict(radius=0.12, friction=0.9))]),
    (rope, [dict(integrator="explicit_euler", dt=1e-4, damping=0.3),
            dict(integrator="explicit_euler", dt=5e-5, stiffness=3000.0, damping=0.5, gravity=[0.0, -5.0, 1.0])]),
], ids=["jelly_f32_two_groups", "pinned_rope_on_ball", "explicit_euler"])
def test_lanes_equal_runs_alone_bit_for_bit(make, variants):
    """Copies as vector lanes (kernels/lanes.py): every frame, energy and probe sample of every lane is its run
    alone's, bit for bit, and so is the copies layout's."""
    scenes = [make(**v) for v in variants]
    sim = softbody.Simulation(scenes, fresh_runtime=True)
    assert sim.layout == "lanes" and sim.not_lanes == ""
    recs = [Record() for _ in scenes]
    results = sim.run(recs)
    assert {r.summary["batch_layout"] for r in results} == {"lanes"}
    assert results[0].summary["batch_lanes"] == (8 if scenes[0].simulation.precision == "f32" else 4)
    del sim
    for j, scene in enumerate(scenes):
        res, rec = alone(scene)
        assert results[j].status == res.status == "ok"
        assert_same(rec, recs[j], f"lane copy {j}")
        for k in ("steps", "frames", "dt", "max_penetration"):
            assert results[j].summary[k] == res.summary[k], k
    copies = softbody.Simulation(scenes, fresh_runtime=True, lanes=False)
    assert copies.layout == "copies" and copies.not_lanes == "lanes off"
    crecs = [Record() for _ in scenes]
    copies.run(crecs)
    for j in range(len(scenes)):
        assert_same(crecs[j], recs[j], f"copies layout, copy {j}")


def test_batches_lanes_cannot_take_run_side_by_side_and_say_why():
    cases = [([jelly(integrator="verlet"), jelly(integrator="verlet", stiffness=900.0)], "verlet method"),
             ([rope(ball=dict(velocity=[0.0, 0.1, 0.0])), rope(stiffness=900.0, ball=dict(velocity=[0.0, 0.2, 0.0]))],
              "collider 'ball'"),
             ([jelly(floor=dict(response="impulse")), jelly(stiffness=900.0, floor=dict(response="impulse"))],
              "collider 'floor'")]
    for scenes, why in cases:
        sim = softbody.Simulation(scenes, fresh_runtime=True)
        assert sim.layout == "copies" and why in sim.not_lanes, sim.not_lanes
        del sim
