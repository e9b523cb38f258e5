"""``softbody bench --rigid``: the rigid-body measuring stick (docs/benchmark.md, "Rigid bodies") runs
end to end on a small pyramid and prints finite figures; pybullet's rows when it is installed."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from softbody.bench import PYRAMID_DT, have_pybullet, parse_rows, pyramid_positions, pyramid_scene
from softbody.scene import load_scene


def test_bench_rigid_small_pyramid(tmp_path):
    out = tmp_path / "rigid.json"
    r = subprocess.run([sys.executable, "-m", "softbody", "bench", "--rigid", "--rows", "3", "--duration", "0.2",
                        "--spheres", "30", "--tower", "1", "--json", out], capture_output=True, text=True, cwd=ROOT,
                       timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    line = next(s for s in r.stdout.splitlines() if s.startswith("softbody") and "pyramid 3" in s)
    assert all(math.isfinite(float(f)) for f in line.split()[3:9])  # bodies, steps, contacts, ms, us, drift
    rows = json.loads(out.read_text())
    pyr = next(x for x in rows if x["engine"] == "softbody" and x["scene"] == "pyramid 3")
    soft = next(x for x in rows if x["engine"] == "softbody" and x["scene"] == "pyramid 3 soft")
    assert soft["steps"] == pyr["steps"] and 0 <= soft["drift_max"] < 0.05 and soft["sweeps"] <= 4 * 3
    assert pyr["bodies"] == 6 and pyr["steps"] == round(0.2 / PYRAMID_DT)
    assert pyr["contacts_mean"] > 0 and 0 < pyr["ms_per_step"] < 1e4 and math.isfinite(pyr["us_per_contact"])
    assert 0 <= pyr["drift_max"] < 0.05  # 0.2 s of a 3-row pyramid at rest
    assert 1 <= pyr["sweeps"] <= 20  # velocity sweeps a step: at most impulse.iterations
    balls = next(x for x in rows if x["scene"] == "30 spheres")
    assert balls["bodies"] == 30 and balls["contacts_mean"] > 0 and balls["drift_max"] is None
    if (ROOT / "examples" / "snooker_break.toml").is_file():
        snooker = next(x for x in rows if x["scene"] == "snooker break")
        assert snooker["bodies"] == 16 and snooker["ms_per_step"] > 0 and snooker["drift_max"] is None
    towers = {x["scene"]: x for x in rows if x["engine"] == "softbody" and x["scene"].startswith("tower")}
    assert set(towers) == {"tower sleep", "tower awake", "tower soft"}
    for t in towers.values():  # 1 s of a tower of 10 boxes that stands: it may settle, it does not slide
        assert t["bodies"] == 10 and list(t["sideways"]) == ["1"] and 0 <= t["sideways"]["1"] < 2e-3, t
    assert "tower of 10 boxes, sideways drift (mm) at 1 s: softbody awake " in r.stdout
    peer = [x for x in rows if x["engine"] == "pybullet"]
    if not have_pybullet():
        assert not peer and "pybullet is not installed" in r.stdout
        pytest.skip("pybullet is not installed (pip install '.[peers]'): its side of the bench was not checked")
    pb, *towers = peer
    assert [t["scene"] for t in towers] == ["tower awake", "tower sleep"]
    assert all(t["bodies"] == 10 and 0 <= t["sideways"]["1"] < 0.05 for t in towers), towers
    assert pb["scene"] == "pyramid 3" and pb["bodies"] == 6 and pb["steps"] == pyr["steps"]
    assert pb["contacts_mean"] > 0 and pb["ms_per_step"] > 0 and 0 <= pb["drift_max"] < 0.05
    ratio = next(s for s in r.stdout.splitlines() if "pybullet / softbody at 3 rows" in s)
    assert f"{pb['ms_per_step'] / pyr['ms_per_step']:.1f}x time per step" in ratio, ratio


def test_bench_rigid_bad_rows_is_one_line():
    r = subprocess.run([sys.executable, "-m", "softbody", "bench", "--rigid", "--rows", "ten"], capture_output=True,
                       text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "--rows" in r.stderr
    with pytest.raises(ValueError):
        parse_rows("0")


def test_pyramid_example_is_the_bench_pyramid():
    """examples/pyramid.toml holds the bench's 10-row pyramid: 55 boxes of 1 kg, the same centres."""
    scene = load_scene(ROOT / "examples" / "pyramid.toml")
    built = pyramid_scene(10, 4.0)
    assert len(scene.rigid) == 55 and scene.simulation.dt == pytest.approx(1 / 240) and scene.simulation.duration == 4.0
    np.testing.assert_allclose([b.position for b in scene.rigid], pyramid_positions(10), atol=1e-6)
    for a, b in zip(scene.rigid, built.rigid):
        assert (a.mass, a.friction, a.restitution, list(a.half_extents)) == (b.mass, b.friction, b.restitution,
                                                                               list(b.half_extents))


def test_newtons_cradle_example_loads():
    scene = load_scene(ROOT / "examples" / "newtons_cradle.toml")
    assert len(scene.rigid) == 5 and all(b.restitution == 1.0 for b in scene.rigid)
    assert list(scene.simulation.gravity) == [0, 0, 0]
