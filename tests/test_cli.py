"""The command line: examples run and open in pyvista; bad input is one line and exit 2."""
import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT


def softbody(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "softbody", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd or ROOT, timeout=300)


@pytest.mark.parametrize("name", ["cloth_on_sphere", "hanging_rope", "jelly_block"])
def test_example_runs_and_opens_in_pyvista(name, tmp_path):
    import pyvista as pv

    from softbody.scene import load_scene

    scene = load_scene(ROOT / "examples" / f"{name}.toml")
    r = softbody("run", ROOT / "examples" / f"{name}.toml", "--out", tmp_path, "--quiet")
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "ok"
    expected = round(scene.simulation.duration * scene.simulation.frame_rate) + 1
    assert summary["frames"] == expected
    reader = pv.get_reader(str(tmp_path / f"{name}.pvd"))
    assert len(reader.time_values) == expected
    assert reader.time_values[-1] == pytest.approx(scene.simulation.duration, rel=1e-6)
    reader.set_active_time_point(expected - 1)
    blocks = reader.read()
    assert blocks.n_blocks == len(scene.body) + len(scene.collider)
    body = blocks[0]
    assert body.n_points == summary["nodes"] and "velocity" in body.point_data
    assert np.isfinite(body.points).all()
    energy = np.genfromtxt(tmp_path / "energy.csv", delimiter=",", names=True)
    assert energy.dtype.names == ("t", "kinetic", "gravity", "elastic", "contact", "dissipated")
    assert len(energy) == expected
    probes = (tmp_path / "probes.csv").read_text().splitlines()
    assert probes[0] == "t,probe,x,y,z,vx,vy,vz" and len(probes) == expected + 1


def test_set_overrides_a_body_key_by_name(tmp_path):
    r = softbody("run", ROOT / "examples" / "hanging_rope.toml", "--out", tmp_path, "--quiet",
                 "--set", "simulation.duration=0.2", "--set", "body.rope.nodes=5", "--set", "probe.tip.node=4", "--set", "simulation.dt=1e-3")
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["nodes"] == 5 and summary["steps"] == 200 and summary["dt"] == 1e-3


GOOD = """
[simulation]
duration = 0.1
[[body]]
name = "b"
type = "points"
positions = [[0, 0, 0], [1, 0, 0]]
springs = [[0, 1]]
"""

BAD = {
    "missing file": (None, "file not found"),
    "unknown key": (GOOD.replace("duration = 0.1", "duration = 0.1\nstifness = 3"),
                    "simulation.stifness: unknown key"),
    "wrong type": (GOOD.replace("duration = 0.1", 'duration = "long"'), "simulation.duration: must be a valid number"),
    "negative mass": (GOOD + "mass = -1.0\n", "body[0].mass: must be greater than 0"),
    "zero-length spring": (GOOD.replace("[1, 0, 0]]", "[0, 0, 0]]"), "body[0].springs[0]: zero-length spring"),
    "pin out of range": (GOOD + "pin = [7]\n", "body[0].pin[0]: node index 7 out of range 0..1"),
    "malformed TOML": (GOOD.replace("duration = 0.1", "duration = = 0.1"), "malformed TOML"),
    "unknown body type": (GOOD.replace('"points"', '"jelly"'), "body[0].type: must be one of"),
    "bad --set path": (GOOD, "no item 'x' in body"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_one_line_and_exit_2(case, tmp_path):
    text, message = BAD[case]
    scene = tmp_path / "scene.toml"
    if text is not None:
        scene.write_text(text)
    extra = ["--set", "body.x.mass=1"] if case == "bad --set path" else []
    r = softbody("run", scene, "--out", tmp_path / "out", "--quiet", *extra)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert str(scene) in lines[0] or case == "bad --set path"
    assert message in lines[0]
    assert "Traceback" not in r.stderr


def test_divergence_exits_3_and_keeps_frames(tmp_path):
    scene = tmp_path / "stiff.toml"
    scene.write_text(GOOD.replace("duration = 0.1", "duration = 1.0\ndt = 0.05\ngravity = [0, 0, 0]")
                     + "stiffness = 1e4\nvelocity = [0, 1, 0]\npin = [0]\n")
    r = softbody("run", scene, "--out", tmp_path / "out", "--quiet")
    assert r.returncode == 3, r.stderr
    assert "above the stability limit" in r.stderr  # the warning, then the diagnosis
    err = [l for l in r.stderr.splitlines() if l.startswith("error:")]
    assert len(err) == 1 and "body 'b' node 1" in err[0] and "use dt <=" in err[0]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "diverged"
    import pyvista as pv
    reader = pv.get_reader(str(tmp_path / "out" / "stiff.pvd"))
    assert len(reader.time_values) == summary["frames"] >= 1


def test_bench_agrees_with_numpy(tmp_path):
    """`softbody bench` at dim 24 (576 nodes: the team kernel) exits 0 only if softbody's mean y
    after 60 frames is NumPy's within 1e-3; the JSON has every variant."""
    r = softbody("bench", "--sizes", "24", "--json", tmp_path / "b.json")
    assert r.returncode == 0, r.stdout + r.stderr
    rows = {row["variant"]: row for row in json.loads((tmp_path / "b.json").read_text())}
    assert set(rows) == {"softbody", "softbody + sphere/floor", "softbody + self-collision", "taichi scatter", "numpy"}
    assert abs(rows["softbody"]["mean_y"] / rows["numpy"]["mean_y"] - 1) < 1e-3
    assert rows["softbody"]["mean_y"] < -0.5  # it fell
