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
    """``softbody bench --sizes 32`` (1024 nodes: the team kernel) from a folder without the checkout: the scene
    ships, no warnings, every variant, softbody's mean y after 60 frames NumPy's within 1e-3 (the cloth fell)."""
    r = subprocess.run(softbody_command() + ["bench", "--sizes", "32", "--json", "b.json"], capture_output=True,
                       text=True, cwd=tmp_path, timeout=900)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    assert "Warning" not in r.stderr, r.stderr  # the benchmark's fixed dt is stated, not warned about
    assert "dt = 1/960 s (16 substeps a frame), fixed by the benchmark" in r.stdout
    rows = json.loads((tmp_path / "b.json").read_text())
    assert {row["variant"] for row in rows} == {"softbody", "softbody csr", "softbody stencil", "softbody + sphere/floor",
                                                "softbody + self-collision", "taichi scatter", "numpy"}
    assert all(row["dim"] == 32 and row["frames"] == 60 for row in rows)
    y = {row["variant"]: row["mean_y"] for row in rows}
    assert y["softbody"] == pytest.approx(y["numpy"], rel=1e-3) and y["softbody"] < -0.5
    # every variant checked against a reference run of its own frame count (issue 15, item 5)
    assert {row["variant"]: row["check"] for row in rows} == {row["variant"]: "ok" for row in rows}
    assert next(r for r in rows if r["variant"] == "softbody + sphere/floor")["ref"] == "numpy + colliders"
    # bytes and flops counted per node-step, beside the machine's limits measured in the same run (item 3)
    layout = {row["variant"]: row["layout"] for row in rows}
    assert layout["softbody"] == "lanes" and layout["softbody csr"] == "csr" and layout["softbody stencil"] == "stencil"
    lanes, csr = (next(r for r in rows if r["variant"] == v) for v in ("softbody", "softbody csr"))
    assert lanes["bytes_per_node_step"] == 64 and lanes["gb_per_s"] > 0 and lanes["stream_gb_per_s"] > 0
    assert 400 < csr["bytes_per_node_step"] < 700 and csr["mean_y"] == pytest.approx(lanes["mean_y"], rel=1e-6)


def test_bench_rows_carry_the_roofline(tmp_path):
    """``softbody bench --sizes 8 --json``: every counted row has ns per node-step, the GB/s and GFLOP/s it
    achieves, the machine's stream copy and f32 vector peak measured in the run, and its share of each
    (finite and positive; no speed is asserted); the table prints them."""
    import math

    r = subprocess.run(softbody_command() + ["bench", "--sizes", "8", "--json", "b.json"], capture_output=True,
                       text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    rows = {row["variant"]: row for row in json.loads((tmp_path / "b.json").read_text())}
    keys = ("ns_per_node_step", "gb_per_s", "gflop_per_s", "stream_gb_per_s", "vector_peak_gflop_per_s",
            "pct_stream", "pct_vector_peak")
    for name in ("softbody", "softbody stencil", "softbody + sphere/floor", "taichi scatter"):
        assert all(math.isfinite(rows[name][k]) and rows[name][k] > 0 for k in keys), (name, rows[name])
        assert rows[name]["pct_stream"] == pytest.approx(100 * rows[name]["gb_per_s"] / rows[name]["stream_gb_per_s"])
    assert rows["numpy"]["ns_per_node_step"] > 0 and math.isnan(rows["numpy"]["pct_vector_peak"])  # not counted
    assert len({row["vector_peak_gflop_per_s"] for row in rows.values()}) == 1  # measured once, in this run
    assert "ns/n-step" in r.stdout and "%vpeak" in r.stdout and "vector peak" in r.stdout


def test_bench_mismatch_is_one_line_naming_the_variant():
    """A row whose mean y leaves its reference's by more than 1e-3 is one line naming it (exit 1 in main)."""
    from softbody.bench import BenchRow, check_physics

    good = BenchRow("softbody", 32, 1024, 1.0, 1.0, 0.0, -2.2630, 60, ref="numpy", ref_mean_y=-2.2630, check="ok")
    bad = BenchRow("warp", 32, 1024, 1.0, 1.0, 0.0, -2.30, 20, ref="numpy", ref_mean_y=-2.2630, check="failed")
    (line,) = check_physics([good, bad])
    assert line.startswith("warp at dim 32: mean y -2.30000 after 20 frames vs numpy -2.26300")


def test_bench_peers_where_installed(tmp_path):
    """``softbody bench --peers``: warp and Newton on the same cloth, checked like the others;
    a peer that is not installed is said and skipped, never given a figure."""
    from softbody.bench import have_peer

    r = subprocess.run([sys.executable, "-m", "softbody", "bench", "--sizes", "8", "--peers", "--json", "b.json"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    rows = {row["variant"]: row for row in json.loads((tmp_path / "b.json").read_text())}
    for name in ("warp", "newton"):
        if have_peer(name):
            assert rows[name]["check"] == "ok" and rows[name]["ms_per_frame"] > 0
            assert f"softbody / {name}: " in r.stdout
        else:
            assert name not in rows and f"peer {name} is not installed" in r.stdout


def test_child_processes_import_the_same_softbody():
    """The tests' ``python -m softbody`` children (cwd = the checkout) use the package under test."""
    here = Path(softbody.__file__).resolve()
    if sys.version_info < (3, 11) and ROOT not in editable_checkouts():
        pytest.skip("before Python 3.11 (no PYTHONSAFEPATH) a child started in the checkout imports the checkout")
    r = subprocess.run([sys.executable, "-c", "import softbody; print(softbody.__file__)"], capture_output=True,
                       text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 0, r.stderr
    assert Path(r.stdout.strip()).resolve() == here


def test_startup_script_measures_a_cold_and_a_warm_run(tmp_path):
    """benchmarks/startup.py (the README's first-run table) on the smallest example: the cold run compiles
    and writes cache entries, the warm run loads them all and compiles nothing."""
    script = ROOT / "benchmarks" / "startup.py"
    out = tmp_path / "startup.json"
    r = subprocess.run([sys.executable, str(script), "--examples", "three_responses", "--no-extras",
                        "--softbody", softbody_command()[0], "--json", str(out)],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "three_responses" in r.stdout
    (row,) = json.loads(out.read_text())["scenes"]
    cold, warm = row["cold"], row["warm"]
    assert cold["rc"] == warm["rc"] == 0
    assert cold["summary"]["kernels_compiled"] > 0 and cold["tic"] > 0
    assert warm["summary"]["kernels_compiled"] == 0 and warm["tic"] == cold["tic"]
    assert warm["summary"]["kernels_loaded"] == cold["summary"]["kernels_compiled"]
