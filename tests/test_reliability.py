"""Reliability (issue 8): resume identity, interrupts, kill -9, the watchdog, bad input and bad output folders.

Runs go through ``softbody.cli.main`` in-process (one Taichi start-up for all of them); the
kill -9 case needs a process of its own.
"""
import errno
import filecmp
import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from conftest import ROOT

from softbody.cli import main

CLOTH = """[simulation]
duration = 0.5
integrator = "{integrator}"
frame_rate = 30
[[body]]
name = "c"
type = "cloth"
size = [1, 1]
resolution = [6, 6]
origin = [0, 1, 0]
pin = ["corners"]
damping = 0.1
[[collider]]
shape = "sphere"
center = [0.5, 0.5, 0.5]
radius = 0.3
friction = 0.3
[[probe]]
body = "c"
node = 7
"""


def cli(capsys, *args):
    """(exit code, stderr lines) of an in-process ``softbody`` call."""
    rc = main([str(a) for a in args])
    return rc, capsys.readouterr().err.strip().splitlines()


def stop_at_frame(monkeypatch, frame: int, sig=signal.SIGTERM):
    """Send ``sig`` to this process right after frame ``frame`` is written (a real signal, handled by the runner)."""
    from softbody.io.writer import RunWriter

    write = RunWriter.frame

    def frame_then_signal(self, index, *args):
        write(self, index, *args)
        if index == frame:
            os.kill(os.getpid(), sig)

    monkeypatch.setattr(RunWriter, "frame", frame_then_signal)


def listed_frames_read(pvd):
    """Every file the .pvd lists exists and reads; returns the number of time steps."""
    import pyvista as pv

    files = [d.get("file") for d in ET.parse(pvd).getroot().iter("DataSet")]
    for f in files:
        assert pv.read(pvd.parent / f).n_points > 0
    return len(pv.get_reader(str(pvd)).time_values)


@pytest.mark.parametrize("integrator", ["symplectic_euler", "verlet", "implicit_euler"])
def test_resume_after_sigterm_is_bit_identical(integrator, tmp_path, capsys, monkeypatch):
    scene = tmp_path / "s.toml"
    scene.write_text(CLOTH.format(integrator=integrator))
    full, part = tmp_path / "full", tmp_path / "part"
    assert cli(capsys, "run", scene, "--out", full, "--quiet")[0] == 0
    with monkeypatch.context() as m:
        stop_at_frame(m, 7)
        rc, err = cli(capsys, "run", scene, "--out", part, "--quiet")
    assert rc == 130 and "continue with --resume" in err[0], err
    assert json.loads((part / "checkpoint.json").read_text())["frame"] == 7
    assert listed_frames_read(part / "s.pvd") == 8  # valid at the stop
    assert cli(capsys, "run", scene, "--out", part, "--quiet", "--resume")[0] == 0
    files = sorted(p.relative_to(full) for p in full.rglob("*") if p.is_file())
    assert len(files) == 16 + 5  # 16 frames, the sphere, the .pvd, probes.csv, energy.csv, summary.json
    for f in files:
        if f.name != "summary.json":
            assert filecmp.cmp(full / f, part / f, shallow=False), f
    a, b = (json.loads((d / "summary.json").read_text()) for d in (full, part))
    assert a["steps"] == b["steps"] and a["frames"] == b["frames"] and b["resumed_from_step"] > 0
    assert a["max_penetration"] == b["max_penetration"]
    if integrator == "implicit_euler":
        assert a["cg_iterations"] == b["cg_iterations"] > 0


COUPLED = """[simulation]
duration = 0.2
frame_rate = 30
probe_rate = 100
[impulse]
iterations = 10
[[body]]
name = "c"
type = "cloth"
size = [1, 1]
resolution = [6, 6]
origin = [-0.5, 0.5, -0.5]
pin = ["corners"]
damping = 0.1
radius = 0.05
[[collider]]
name = "floor"
shape = "plane"
[[rigid]]
name = "ball"
shape = "sphere"
radius = 0.1
mass = 0.2
position = [0.05, 0.72, 0.02]
velocity = [0, -1, 0]
stiffness = 2000
damping = 1
friction = 0.3
[[rigid]]
name = "box"
shape = "box"
half_extents = [0.1, 0.1, 0.1]
position = [0, 0.1, 0.8]
velocity = [1.5, 0, 0]
angular_velocity = [0, 4, 0]
friction = 0.4
[[rigid]]
name = "bob"
shape = "capsule"
radius = 0.04
length = 0.1
position = [-0.5, 0.2, -0.5]
velocity = [0.6, 0, 0.3]
[[joint]]
type = "distance"
a = { rigid = "bob", point = [0, 0.09, 0] }
b = { body = "c", node = 0 }
[[probe]]
body = "c"
node = 14
"""


def test_resume_with_rigid_bodies_is_bit_identical(tmp_path, capsys, monkeypatch):
    """Rigid pose, velocities and contact counters are checkpointed: a cloth, a ball falling into it, a box
    spinning and sliding on the floor, and a capsule hanging from a cloth corner by a joint."""
    scene = tmp_path / "s.toml"
    scene.write_text(COUPLED)
    full, part = tmp_path / "full", tmp_path / "part"
    assert cli(capsys, "run", scene, "--out", full, "--quiet")[0] == 0
    with monkeypatch.context() as m:
        stop_at_frame(m, 3)
        rc, err = cli(capsys, "run", scene, "--out", part, "--quiet")
    assert rc == 130 and "continue with --resume" in err[0], err
    with np.load(part / "checkpoint.npz") as z:
        assert {"rigid/x", "rigid/q", "rigid/v", "rigid/w", "rigid/counters", "node_x"} <= set(z.files)
    assert cli(capsys, "run", scene, "--out", part, "--quiet", "--resume")[0] == 0
    files = sorted(p.relative_to(full) for p in full.rglob("*") if p.is_file())
    assert len(files) == 7 * 4 + 6  # 7 frames of cloth, ball, box, bob; the floor, .pvd, 3 tables, summary
    assert (full / "rigids.csv").is_file() and (full / "s.pvd").is_file()
    for f in files:
        if f.name != "summary.json":
            assert filecmp.cmp(full / f, part / f, shallow=False), f
    a, b = (json.loads((d / "summary.json").read_text()) for d in (full, part))
    assert a["steps"] == b["steps"] and a["frames"] == b["frames"] == 7 and b["resumed_from_step"] > 0
    assert a["rigid_contacts_max"] > 0
    for key in ("max_penetration", "rigid_contacts_mean", "rigid_contacts_max"):
        assert a[key] == b[key], key


def test_rigid_only_snapshot_continues_bit_for_bit():
    """Without soft nodes (the box stack, hit by its ball after the snapshot) the snapshot is the rigid state."""
    from softbody.scene import load_scene
    from softbody.simulation import Simulation

    sim = Simulation(load_scene(ROOT / "examples" / "box_stack.toml", ["simulation.duration=0.4",
                                                                         "impulse.iterations=10"]))
    assert sim.run(should_stop=lambda: sim.frame >= 6).status == "interrupted"
    snap = sim.snapshot()
    assert not any(k.startswith("node_") for k in snap)
    rest = sim.run()  # from frame 6 to the end
    end = sim.snapshot()
    sim.load_snapshot(snap)
    again = sim.run()
    assert rest.status == again.status == "ok" and rest.summary["frames"] == again.summary["frames"]
    for name, rows in rest.rigids.items():
        assert len(rows) >= 6 and np.array_equal(rows, again.rigids[name]), name
    assert all(np.array_equal(v, sim.snapshot()[k]) for k, v in end.items())
    assert rest.summary["rigid_contacts_max"] == again.summary["rigid_contacts_max"] > 0


def test_checkpoint_every_and_resume_from_it(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text(CLOTH.format(integrator="verlet"))
    out = tmp_path / "out"
    assert cli(capsys, "run", scene, "--out", out, "--quiet", "--checkpoint-every", "0.1")[0] == 0
    summary = json.loads((out / "summary.json").read_text())
    meta = json.loads((out / "checkpoint.json").read_text())
    assert summary["checkpoints"] == 5 and meta["t"] == pytest.approx(0.5, rel=1e-6)
    assert 3000 < summary["checkpoint_bytes"] < 20000
    with np.load(out / "checkpoint.npz") as z:
        assert {"node_x", "node_v", "carried/acc", "counters"} <= set(z.files)
    # a longer duration may go on from the last checkpoint; frames before stay as they are
    before = (out / "frames" / "c_00010.vtu").read_bytes()
    rc, err = cli(capsys, "run", scene, "--out", out, "--quiet", "--resume", "--set", "simulation.duration=0.6")
    assert rc == 0, err
    assert (out / "frames" / "c_00010.vtu").read_bytes() == before
    assert listed_frames_read(out / "s.pvd") == 19


@pytest.mark.parametrize("case", ["missing", "other scene", "damaged"])
def test_bad_resume_is_one_line_exit_2(case, tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text(CLOTH.format(integrator="symplectic_euler").replace("duration = 0.5", "duration = 0.1"))
    out = tmp_path / "out"
    extra = []
    if case != "missing":
        assert cli(capsys, "run", scene, "--out", out, "--quiet", "--checkpoint-every", "0.05")[0] == 0
    if case == "other scene":
        extra = ["--set", "body.c.stiffness=900"]
    if case == "damaged":
        (out / "checkpoint.npz").write_bytes(b"PK\x03\x04 not a zip")
    rc, err = cli(capsys, "run", scene, "--out", out, "--quiet", "--resume", *extra)
    assert rc == 2 and len(err) == 1, err
    assert {"missing": "no checkpoint to resume from", "other scene": "another version of the scene",
            "damaged": "damaged checkpoint"}[case] in err[0]


def test_kill_9_leaves_a_valid_pvd(tmp_path):
    scene = tmp_path / "long.toml"
    scene.write_text(CLOTH.format(integrator="symplectic_euler").replace("duration = 0.5", "duration = 1000")
                     .replace("resolution = [6, 6]", "resolution = [30, 30]").replace("frame_rate = 30", "frame_rate = 100"))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "softbody", "run", str(scene), "--out", str(out), "--quiet"],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    pvd = out / "long.pvd"
    deadline = time.time() + 120
    while time.time() < deadline and (not pvd.exists() or pvd.read_text().count("<DataSet") < 10):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    assert proc.returncode == -signal.SIGKILL
    n = listed_frames_read(pvd)
    assert n >= 5  # the sphere is listed with every frame: 10 data sets = 5 frames
    assert len(list((out / "frames").glob("c_*.vtu"))) >= n


def test_dt_at_1_5x_the_limit_is_caught_within_0_1_s(tmp_path, capsys):
    from softbody.scene import load_scene
    from softbody.simulation import Simulation

    scene = tmp_path / "rope.toml"
    scene.write_text('[simulation]\nduration = 1.0\nframe_rate = 100\n[[body]]\nname = "r"\ntype = "rope"\n'
                     'start = [0, 1, 0]\nend = [1, 1, 0]\nnodes = 30\npin = ["start"]\nstiffness = 2e4\n')
    limit = Simulation(load_scene(scene)).stability.dt_limit
    out = tmp_path / "out"
    rc, err = cli(capsys, "run", scene, "--out", out, "--quiet", "--set", f"simulation.dt={1.5 * limit!r}")
    assert rc == 3
    line = next(e for e in err if e.startswith("error:"))
    t = float(line.split("diverged at t = ")[1].split(" s")[0])
    assert t <= 0.1, line
    assert "body 'r' node" in line and f"use dt <= {limit:.3g} s" in line
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "diverged"
    assert listed_frames_read(out / "rope.pvd") == summary["frames"] >= 1


def test_watchdog_contact_remedy_names_the_stiffness():
    from softbody.scene import parse_scene
    from softbody.simulation import Diverged, Simulation, Watchdog

    sim = Simulation(parse_scene({"simulation": {"duration": 0.1}, "body": [
        {"type": "points", "name": "p", "positions": [[0, 0.05, 0]], "masses": [2.0], "radius": 0.1,
         "velocities": [[0, -3, 0]]}], "collider": [{"shape": "plane"}]}))
    guard = Watchdog(sim.model, sim.stability, sim.timing, penetration=lambda: np.array([0.08]))
    with pytest.raises(Diverged) as e:
        guard.check(np.zeros((1, 3)), np.array([[0.0, -1e6, 0.0]]), 0.05, 10)
    v = guard.speed_scale
    assert f"m v^2 / r^2 = {2.0 * v * v / 0.01:.3g} N/m" in str(e.value)
    assert guard.energy_bound > 0.5 * 2.0 * v * v


MESH_SCENE = '[simulation]\nduration = 0.02\n[[body]]\nname = "m"\ntype = "mesh"\nfile = "{file}"\n'
TRIANGLE = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
BAD_MESHES = {
    "empty.obj": (b"", "empty file"),
    "garbage.stl": (bytes(range(256)) * 2, "cannot read mesh"),
    "nan.obj": (TRIANGLE.replace(b"v 1 0 0", b"v nan 0 0"), "non-finite coordinates"),
    "huge.obj": (TRIANGLE.replace(b"v 1 0 0", b"v 1e300 0 0"), "beyond |x| = 1e+06"),
    "range.obj": (TRIANGLE.replace(b"f 1 2 3", b"f 1 2 9"), "vertex index 8 (0-based), out of range 0..2"),
    "flat.obj": (TRIANGLE.replace(b"v 0 1 0", b"v 2 0 0"), "all 1 cells are degenerate"),
    "cut.off": (b"OFF\n", "truncated OFF file"),
    "cut.ply": (b"ply\nformat ascii 1.0\nelement vertex 3\n", "truncated or damaged PLY header"),
}


@pytest.mark.parametrize("name", list(BAD_MESHES))
def test_bad_mesh_file_is_one_line_exit_2(name, tmp_path, capsys):
    data, message = BAD_MESHES[name]
    (tmp_path / name).write_bytes(data)
    (tmp_path / "s.toml").write_text(MESH_SCENE.format(file=name))
    rc, err = cli(capsys, "run", tmp_path / "s.toml", "--out", tmp_path / "out", "--quiet")
    assert rc == 2 and len(err) == 1, err
    assert "body[0].file" in err[0] and message in err[0]


def test_scene_paths_are_relative_to_the_scene_and_never_executed(tmp_path, capsys, monkeypatch):
    name = "$(touch PWNED); `touch PWNED2`.obj"
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / name).write_bytes(TRIANGLE)
    (tmp_path / "s.toml").write_text(MESH_SCENE.format(file=f"meshes/{name}"))
    monkeypatch.chdir(ROOT)  # elsewhere: the path is found next to the scene
    rc, err = cli(capsys, "run", tmp_path / "s.toml", "--out", tmp_path / "out", "--quiet")
    assert rc == 0, err
    assert not list(tmp_path.rglob("PWNED*")) and not list(ROOT.glob("PWNED*"))


@pytest.mark.parametrize("text, message", [
    ("stiffness = inf", "body[0].stiffness: must be a finite number (N/m), got inf"),
    ("damping = nan", "body[0].damping: must be a finite number (N s/m), got nan"),
    ("velocity = [0, 1e999, 0]", "body[0].velocity[1]: must be a finite number (m/s), got inf"),
])
def test_non_finite_scene_numbers_are_one_line_exit_2(text, message, tmp_path, capsys):
    (tmp_path / "s.toml").write_text(MESH_SCENE.replace('type = "mesh"\nfile = "{file}"', 'type = "rope"\n'
                                     'start = [0, 0, 0]\nend = [1, 0, 0]\nnodes = 3\n' + text))
    rc, err = cli(capsys, "run", tmp_path / "s.toml", "--out", tmp_path / "out", "--quiet")
    assert rc == 2 and len(err) == 1 and message in err[0], err


def test_output_folder_under_a_file_is_one_line_exit_2(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(CLOTH.format(integrator="symplectic_euler"))
    (tmp_path / "file").write_text("")
    rc, err = cli(capsys, "run", tmp_path / "s.toml", "--out", tmp_path / "file" / "out", "--quiet")
    assert rc == 2 and len(err) == 1 and "cannot write the output folder (Not a directory)" in err[0], err


def test_disk_full_mid_run_exits_4_and_keeps_the_pvd_valid(tmp_path, capsys, monkeypatch):
    import softbody.io.atomic as atomic

    (tmp_path / "s.toml").write_text(CLOTH.format(integrator="symplectic_euler"))
    replace, calls = os.replace, []

    def full_disk(src, dst):
        calls.append(dst)
        if len(calls) > 12:  # a dozen files in: mid-run, frames 0-4 listed
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        replace(src, dst)

    monkeypatch.setattr(atomic.os, "replace", full_disk)
    out = tmp_path / "out"
    rc, err = cli(capsys, "run", tmp_path / "s.toml", "--out", out, "--quiet")
    assert rc == 4 and len(err) == 2 and "Traceback" not in "".join(err), err  # the error line and the report
    assert "the disk is full (No space left on device)" in err[0] and "s.pvd lists the 5 frames completed" in err[0]
    assert "no room for a checkpoint either" in err[0]  # every os.replace fails from here on
    monkeypatch.undo()
    assert listed_frames_read(out / "s.pvd") == 5
    assert not (out / "summary.json").exists()
