"""The command line: examples run and open in pyvista; bad input is one line and exit 2."""
import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT


def softbody(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "softbody", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd or ROOT, timeout=900)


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
    "unknown colour": (GOOD + 'color = "grassgreen"\n', 'body[0].color: must be "#rrggbb" or a CSS colour name'),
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


def test_bench_contended_gives_auto_serial_and_parallel_the_same_bits(tmp_path):
    """`softbody bench --contended --busy 1` at dim 24: the default execution, serial and parallel (and warp
    where installed), timed beside a busy process, end with the same mean y, softbody's bit for bit (exit 0)."""
    from softbody.bench import have_peer

    r = softbody("bench", "--contended", "--busy", "1", "--sizes", "24", "--json", tmp_path / "c.json")
    assert r.returncode == 0, r.stdout + r.stderr
    rows = json.loads((tmp_path / "c.json").read_text())
    peers = ["warp"] if have_peer("warp") else []
    assert [row["variant"] for row in rows] == ["softbody auto", "softbody serial", "softbody parallel"] + peers
    assert rows[0]["mean_y"] == rows[1]["mean_y"] == rows[2]["mean_y"] < -0.5
    assert {row["check"] for row in rows} == {"ok"} and all(row["ns_per_node_step"] > 0 for row in rows)
    assert "softbody auto / softbody serial:" in r.stdout and "1 busy process(es)" in r.stdout
    if not peers:
        assert "peer warp is not installed" in r.stdout


def test_bench_contended_busy_must_not_be_negative():
    r = softbody("bench", "--contended", "--busy", "-1", "--sizes", "8")
    assert r.returncode == 2 and r.stderr.strip() == "error: --busy: give a number of processes, 0 or more; got -1"


def test_render_and_runner_import_without_a_circle():
    """The progress bar lives in softbody.progress: the renderer loads without the runner, and all share one."""
    code = ("import sys, softbody.render as r; assert 'softbody.runner' not in sys.modules, 'render imports runner'; "
            "import softbody.progress as p, softbody.runner as run; assert r.Progress is p.Progress is run.Progress")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr


CLOTH = """
[simulation]
duration = 0.1
[[body]]
name = "sheet"
type = "cloth"
origin = [0, 0, 0]
size = [1, 1]
resolution = [4, 4]
"""
ROPE = """
[simulation]
duration = 0.1
[[body]]
name = "rope"
type = "rope"
start = [0, 0, 0]
end = [1, 0, 0]
nodes = 5
"""


@pytest.mark.parametrize("text, one, many", [
    (CLOTH, 'pin = "corners"', 'pin = ["corners"]'),
    (CLOTH, 'pin = "edge_top"', 'pin = ["edge_top"]'),
    (ROPE, 'pin = "start"', 'pin = ["start"]'),
    (ROPE, "pin = 2", "pin = [2]"),
])
def test_a_single_pin_is_a_list_of_one(tmp_path, text, one, many):
    from softbody.builders import build_body
    from softbody.scene import load_scene

    pinned = []
    for k, pin in enumerate((one, many)):
        path = tmp_path / f"s{k}.toml"
        path.write_text(text + pin + "\n")
        scene = load_scene(path)
        assert scene.body[0].pin == load_scene(tmp_path / "s0.toml").body[0].pin
        pinned.append(build_body(scene, 0).node_pinned)
    assert pinned[0].any() and (pinned[0] == pinned[1]).all()


def test_a_single_pin_name_from_the_command_line(tmp_path):
    scene = tmp_path / "cloth.toml"
    scene.write_text(CLOTH)
    r = softbody("run", scene, "--out", tmp_path / "out", "--quiet", "--set", "body.sheet.pin=corners")
    assert r.returncode == 0, r.stderr
    r = softbody("run", scene, "--out", tmp_path / "out", "--quiet", "--set", "body.sheet.pin=corner")
    assert r.returncode == 2 and "body[0].pin[0]: unknown pin name 'corner'; allowed: corners" in r.stderr, r.stderr


SUMMARY = {"scene": "s", "status": "ok", "frames": 31, "steps": 250, "dt": 4e-3, "nodes": 0, "springs": 0,
           "setup_s": 0.4, "sim_wall_s": 1.25, "node_steps_per_s": 0.0, "max_penetration": 0.0, "pvd": "out/s/s.pvd"}
RIGID = {"rigid_bodies": 6, "rigid_joints": 0, "rigid_iterations": 30, "rigid_contacts_mean": 12.5,
         "rigid_contacts_max": 20, "rigid_step_s": 0.3}


def test_report_of_rigid_soft_and_mixed_runs():
    from softbody.cli import run_report

    rigid = run_report({**SUMMARY, **RIGID})
    assert "6 rigid bodies (12.5 rigid contacts per step, at most 20)" in rigid and "250 steps" in rigid
    assert "run 1.25 s" in rigid and "nodes" not in rigid and "node-steps" not in rigid and "penetration" not in rigid
    soft = run_report({**SUMMARY, "nodes": 64, "springs": 112, "node_steps_per_s": 1.6e4, "max_penetration": 2e-3})
    assert "64 nodes, 112 springs" in soft and "1.6e+04 node-steps/s" in soft and "max penetration 0.002 m" in soft
    assert "rigid" not in soft
    mixed = run_report({**SUMMARY, **RIGID, "rigid_bodies": 1, "rigid_joints": 2, "nodes": 64, "springs": 112})
    assert "64 nodes, 112 springs, 1 rigid body, 2 joints (12.5 rigid contacts per step" in mixed and "penetration" in mixed


def test_rigid_only_run_reports_rigid_figures(tmp_path):
    r = softbody("run", ROOT / "examples" / "box_stack.toml", "--out", tmp_path, "--set", "simulation.duration=0.1")
    assert r.returncode == 0, r.stderr
    line = [l for l in r.stderr.splitlines() if l.startswith("box_stack: ok")]
    assert len(line) == 1, r.stderr
    assert "6 rigid bodies (" in line[0] and "rigid contacts per step" in line[0] and "25 steps" in line[0]
    assert "nodes" not in line[0] and "node-steps" not in r.stderr and "penetration" not in line[0]


def _script(path):
    import importlib.util

    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # meshio sizing up an ASCII STL
def test_make_meshes_writes_out_unless_told_to_overwrite_the_tracked_files(tmp_path):
    import meshio

    make = _script(ROOT / "meshes" / "make_meshes.py")
    assert make.parse_args([]).out == ROOT / "out" / "meshes"
    assert str(make.parse_args(["--out", "meshes"]).out) == "meshes"
    names = ("icosphere.stl", "torus.obj", "cube_tets.msh", "blob.ply")
    tracked = {f: (ROOT / "meshes" / f).read_bytes() for f in names}
    r = subprocess.run([sys.executable, ROOT / "meshes" / "make_meshes.py", "--out", tmp_path], capture_output=True,
                       text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr
    for name, data in tracked.items():
        assert (ROOT / "meshes" / name).read_bytes() == data  # untouched
        new, old = meshio.read(tmp_path / name), meshio.read(ROOT / "meshes" / name)
        np.testing.assert_allclose(new.points, old.points, atol=1e-6)  # the same meshes, freshly written


def test_three_responses_charts_into_out_unless_told_to_update_the_docs():
    responses = _script(ROOT / "examples" / "three_responses.py")
    assert responses.parse_args([]).png == ROOT / "out" / "three_responses" / "three_responses.png"
    assert responses.parse_args(["--update-docs"]).png == ROOT / "docs" / "img" / "three_responses.png"
    assert responses.parse_args(["--png", "x.png"]).png.name == "x.png"
    with pytest.raises(SystemExit):
        responses.parse_args(["--png", "x.png", "--update-docs"])


def test_a_first_run_says_its_kernels_compile_and_the_summary_splits_the_setup(tmp_path):
    """With an empty kernel cache the run says, before its first step, that kernels are compiling, and
    summary.json counts them as compiled; the second run with the same cache compiles none, loads them all,
    and says nothing of compiling.  compile_s + cache_load_s + build_s is setup_s, and the report line counts
    the frames' writing (write_s)."""
    import os

    env = {**os.environ, "TI_OFFLINE_CACHE_FILE_PATH": str(tmp_path / "ticache")}
    args = [sys.executable, "-m", "softbody", "run", str(ROOT / "examples" / "hanging_rope.toml"),
            "--out", str(tmp_path / "o"), "--set", "simulation.duration=0.05"]
    runs = []
    for _ in range(2):
        r = subprocess.run(args, capture_output=True, text=True, env=env, timeout=900)
        assert r.returncode == 0, r.stderr
        runs.append((r.stderr, json.loads((tmp_path / "o" / "summary.json").read_text())))
    (err1, s1), (err2, s2) = runs
    assert "compiling kernels" in err1 and "compiling kernels" not in err2
    assert s1["kernels_compiled"] > 0 and s2["kernels_compiled"] == 0
    assert s2["kernels_loaded"] == s1["kernels_compiled"] + s1["kernels_loaded"]  # every kernel, from the cache
    for s in (s1, s2):
        assert s["compile_s"] + s["cache_load_s"] + s["build_s"] == pytest.approx(s["setup_s"], abs=1e-9)
        assert s["write_s"] > 0
    assert f"compiled {s1['kernels_compiled']} kernels in " in err1 and "kernels from the cache" in err2
    assert "writing " in err2
