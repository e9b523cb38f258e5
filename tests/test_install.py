"""The installed package is what gets tested: what pip installs runs from any folder (issue 13)."""
import json
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest
from conftest import ROOT, editable_checkouts

import softbody


def softbody_command():
    """The installed ``softbody`` console script next to this interpreter (``python -m softbody`` without one)."""
    script = Path(sys.executable).parent / ("softbody.exe" if sys.platform == "win32" else "softbody")
    return [str(script)] if script.exists() else [sys.executable, "-m", "softbody"]


def test_version_is_the_distributions():
    r = subprocess.run(softbody_command() + ["--version"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"softbody {softbody.__version__}" == f"softbody {metadata.version('softbody')}"


def test_bench_scene_is_package_data():
    from softbody.bench import BENCH_SCENE, load_bench_scene

    assert Path(str(BENCH_SCENE)).is_file()
    assert Path(softbody.__file__).parent in Path(str(BENCH_SCENE)).parents
    assert load_bench_scene(["body.cloth.resolution=[8, 8]"]).body[0].resolution == [8, 8]


def test_bench_runs_from_another_folder(tmp_path):
    """``softbody bench --sizes 32`` from a folder without the checkout: the scene ships, no warnings."""
    r = subprocess.run(softbody_command() + ["bench", "--sizes", "32", "--json", "b.json"], capture_output=True,
                       text=True, cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    assert "Warning" not in r.stderr, r.stderr  # the benchmark's fixed dt is stated, not warned about
    assert "dt = 1/960 s (16 substeps a frame), fixed by the benchmark" in r.stdout
    rows = json.loads((tmp_path / "b.json").read_text())
    assert {row["variant"] for row in rows} == {"softbody", "softbody + sphere/floor", "softbody + self-collision",
                                                "taichi scatter", "numpy"}
    assert all(row["dim"] == 32 and row["frames"] == 60 for row in rows)
    y = {row["variant"]: row["mean_y"] for row in rows}
    assert y["softbody"] == pytest.approx(y["numpy"], rel=1e-3)


def test_child_processes_import_the_same_softbody():
    """The tests' ``python -m softbody`` children (cwd = the checkout) use the package under test."""
    here = Path(softbody.__file__).resolve()
    if sys.version_info < (3, 11) and ROOT not in editable_checkouts():
        pytest.skip("before Python 3.11 (no PYTHONSAFEPATH) a child started in the checkout imports the checkout")
    r = subprocess.run([sys.executable, "-c", "import softbody; print(softbody.__file__)"], capture_output=True,
                       text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 0, r.stderr
    assert Path(r.stdout.strip()).resolve() == here
