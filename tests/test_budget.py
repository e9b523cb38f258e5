"""Resource budgets (softbody/budget.py): refuse what the machine cannot hold, before it starts;
stop cleanly and resumably when the disk or a file-size limit runs out mid-run."""
import math
import os
import shutil
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from softbody import budget
from softbody.cli import main
from softbody.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SOFTBODY = [sys.executable, "-m", "softbody"]


#: runs a command and prints its exit code, peak RSS (bytes) and CPU seconds; a small process of its own,
#: because a child's peak RSS counts the pages of the process it was forked from (pytest's) until its exec
MEASURE = """
import json, os, resource, subprocess, sys
args, fsize = json.loads(sys.argv[1])
def limit():
    resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
p = subprocess.Popen(args, stdout=subprocess.DEVNULL, preexec_fn=limit if fsize else None)
_, status, ru = os.wait4(p.pid, 0)
print(json.dumps([os.waitstatus_to_exitcode(status), ru.ru_maxrss * 1024, ru.ru_utime + ru.ru_stime]))
"""


def child(args, env=None, fsize=None):
    """(exit code, stderr, peak RSS in bytes, CPU seconds, wall seconds) of a ``softbody`` child process;
    ``fsize``: its file-size limit (RLIMIT_FSIZE, bytes)."""
    import json

    start = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", MEASURE, json.dumps([SOFTBODY + [str(a) for a in args], fsize])],
                       capture_output=True, text=True, env={**os.environ, **(env or {})})
    wall = time.perf_counter() - start
    rc, rss, cpu = json.loads(p.stdout)
    return rc, p.stderr, rss, cpu, wall


def test_huge_cloth_is_refused_at_once_with_nothing_allocated(tmp_path):
    rc, err, rss, cpu, wall = child(["run", EXAMPLES / "cloth_on_sphere.toml", "--set",
                                     "body.sheet.resolution=[20000,20000]", "--out", tmp_path / "out"])
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, err
    line = lines[0]
    assert line.startswith(f"error: {EXAMPLES / 'cloth_on_sphere.toml'}: body.sheet.resolution = [20000, 20000] "
                           "needs about "), line
    need, have = line.split("needs about ")[1].split(", ")[:2]
    assert need.endswith(" GB") and float(need.split()[0]) > 500  # 4e8 nodes, some 1.9 kB each
    assert have.endswith("available; a smaller resolution would fit (or raise the limit with --memory-limit)")
    # nothing beyond the spec: no node array (3.2 GB each), no Taichi runtime (its import alone is ~100 MB)
    assert rss < 120e6, rss
    assert not (tmp_path / "out").exists()
    # the 2 s of the issue, in CPU time: on a loaded shared machine the wall clock mostly waits for a core
    assert cpu < 2.0 and wall < 10.0, (cpu, wall)


def test_memory_limit_overrides_the_machine(tmp_path, capsys):
    rc = main(["run", str(EXAMPLES / "hanging_rope.toml"), "--out", str(tmp_path / "o"), "--quiet",
               "--memory-limit", "100MB"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "body.rope.nodes = 31 needs about 1" in err[0] and "100 MB allowed by --memory-limit" in err[0], err
    rc = main(["run", str(EXAMPLES / "hanging_rope.toml"), "--out", str(tmp_path / "o"), "--quiet",
               "--memory-limit", "lots"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err == ["error: --memory-limit: expected a size such as 8GB, 500MB or 2GiB, got 'lots'"]


def test_parse_and_print_sizes():
    assert budget.parse_size("8GB", "x") == 8e9 and budget.parse_size("2GiB", "x") == 2 ** 31
    assert budget.parse_size("500 mb", "x") == 5e8 and budget.parse_size("1e9", "x") == 1e9
    for bad in ("", "-1GB", "0", "5 parsecs", "GB"):
        with pytest.raises(budget.SceneError):
            budget.parse_size(bad, "--max-output")
    assert [budget.size_text(n) for n in (150e9, 23.4e9, 1.5e9, 3.2e8, 999)] == ["150 GB", "23 GB", "1.5 GB",
                                                                               "320 MB", "999 B"]


#: example scenes of different kinds, a few steps each (what the estimate covers does not depend on duration)
KINDS = [("cloth", "cloth_on_sphere.toml", []), ("block", "jelly_block.toml", []), ("mesh", "mesh_pile.toml", []),
         ("rigid", "newtons_cradle.toml", []), ("rigid boxes", "box_stack.toml", []),
         ("soft and rigid", "ball_into_cloth.toml", []), ("self-collision", "cloth_pile.toml", []),
         ("cloth 300 x 300", "cloth_on_sphere.toml", ["body.sheet.resolution=[300,300]"]),
         ("tearing 300 x 300", "tear_sheet.toml", ["body.sheet.resolution=[300,300]"])]


@pytest.mark.parametrize("kind,scene,sets", KINDS, ids=[k[0] for k in KINDS])
def test_memory_estimate_within_25_percent_of_the_peak(kind, scene, sets, tmp_path):
    """The estimate is within 25 % of the peak of a run that compiles its kernels (a fresh kernel cache: the first
    run of a scene's structure) and of the peak of the next run, whose kernels come from the cache."""
    sets = sets + ["simulation.duration=2e-3"]
    est = budget.memory_estimate(load_scene(EXAMPLES / scene, sets)).total
    args = ["run", EXAMPLES / scene, "--out", tmp_path / "o", "--quiet"] + [a for s in sets for a in ("--set", s)]
    cache = {"TI_OFFLINE_CACHE_FILE_PATH": str(tmp_path / "ticache")}
    rc, err, compiled, _, _ = child(args, env=cache)
    assert rc == 0, err
    assert abs(est / compiled - 1) < 0.25, (kind, est, compiled)
    rc, err, cached, _, _ = child(args, env=cache)
    assert rc == 0, err
    assert abs(est / cached - 1) < 0.25, (kind, est, cached)


def test_a_filled_mesh_and_a_mesh_collider_are_estimated_from_their_files():
    spec = load_scene(EXAMPLES / "cloth_on_mesh.toml", ["collider.0.resolution=100"])
    est = budget.memory_estimate(spec)
    grid = est.parts["collider.blob.resolution"]
    assert 0.6 * est.total < grid  # the distance grid dominates
    assert est.key == "collider.blob.resolution" and est.value == "100"
    bunny = budget.memory_estimate(load_scene(EXAMPLES / "jelly_bunny.toml", ["body.bunny.resolution=40"]))
    assert bunny.key == "body.bunny.resolution" and bunny.parts["body.bunny.resolution"] > 100e6


def test_output_that_does_not_fit_is_refused_with_what_would(tmp_path, capsys):
    out = tmp_path / "o"
    rc = main(["run", str(EXAMPLES / "cloth_on_sphere.toml"), "--out", str(out), "--quiet", "--max-output", "2MB"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert err[0] == (f"error: {out}: the run would write about 18 MB (61 frames of 300 kB), 2 MB allowed by "
                      "--max-output; simulation.frame_rate = 2.5 or simulation.duration = 0.16 would fit (or allow "
                      "it with --max-output SIZE)"), err  # a frame is 299 688 bytes
    assert not (out / "frames").exists()
    rc = main(["run", str(EXAMPLES / "cloth_on_sphere.toml"), "--out", str(out), "--quiet", "--max-output", "2MB",
               "--set", "simulation.frame_rate=2.5"])
    assert rc == 0, capsys.readouterr().err


def test_output_estimate_matches_what_a_run_writes(tmp_path):
    """Frames x bytes a frame of the bodies, a moving collider and rigid bodies within 3 %; the tables,
    whose rows are shorter where values are zero, at most as estimated."""
    import softbody
    from softbody.simulation import Simulation

    for scene in ("ball_into_cloth.toml", "mesh_pile.toml", "newtons_cradle.toml"):
        spec = load_scene(EXAMPLES / scene, ["simulation.duration=0.5"])
        sim = Simulation(spec)
        est = budget.output_estimate(sim.model, sim.timing)
        del sim
        out = tmp_path / scene
        softbody.run(spec, out=out)
        static = {f"{c.name}.vtu" for c in spec.collider if not c.moving}
        series = sum(f.stat().st_size for f in (out / "frames").iterdir() if f.name not in static)
        series += (out / f"{out.stem}.pvd").stat().st_size
        tables = sum((out / n).stat().st_size for n in ("energy.csv", "probes.csv", "rigids.csv") if (out / n).exists())
        frames = est.frames * (est.frame_bytes - est.per_frame["tables"])
        assert abs(frames / series - 1) < 0.03, (scene, est, series)
        assert tables <= est.frames * est.per_frame["tables"], (scene, est, tables)


def test_a_run_writing_over_1_gb_says_so_first(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(budget, "LOUD_OUTPUT", 1e6)  # 0.35 MB a frame: call 1 MB "over 1 GB"
    rc = main(["run", str(EXAMPLES / "hanging_rope.toml"), "--out", str(tmp_path / "o"), "--quiet",
               "--set", "body.rope.nodes=3000", "--set", "simulation.duration=0.2"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 0 and err == [f"warning: this run will write about 2.7 MB (7 frames of 353 kB) to {tmp_path / 'o'}"]


def _listed(pvd: Path):
    """The files the .pvd lists; each opens as a mesh with points."""
    import pyvista as pv

    files = [d.get("file") for d in ET.parse(pvd).getroot().iter("DataSet")]
    for f in files:
        assert pv.read(pvd.parent / f).n_points > 0
    return files


def test_file_size_limit_mid_run_stops_cleanly_and_resumes_to_the_same_bytes(tmp_path):
    scene = EXAMPLES / "hanging_rope.toml"
    sets = ["--set", "simulation.duration=4"]
    whole, part = tmp_path / "whole", tmp_path / "part"
    rc, err, *_ = child(["run", scene, "--out", whole, "--quiet"] + sets)  # also puts the kernels in the cache
    assert rc == 0, err
    # 8 kB a file: every frame (4.4 kB) and the checkpoint fit; probes.csv reaches it after ~77 of 121 frames
    rc, err, *_ = child(["run", scene, "--out", part, "--quiet"] + sets, fsize=8192)
    lines = [line for line in err.splitlines() if not line.startswith("[W ")]  # Taichi's cache-lock notes
    assert rc == 4 and "Traceback" not in err, err
    assert lines[0].startswith(f"error: {part}: a file reached the file-size limit (File too large) at t = "), err
    assert "hanging_rope.pvd lists the " in lines[0] and lines[0].endswith(
        "frames completed before; checkpoint at t = " + lines[0].split("checkpoint at t = ")[1]), err
    assert "free some space, then continue with --resume" in lines[0]
    listed = _listed(part / "hanging_rope.pvd")
    frames = int(lines[0].split(" lists the ")[1].split()[0])
    assert 30 < frames < 121 and len(listed) == frames
    assert sorted(f.name for f in (part / "frames").iterdir()) == sorted(Path(f).name for f in listed)
    assert not [p for p in part.rglob(".*")], "no temporary or reserve file left"
    rc, err, *_ = child(["run", scene, "--out", part, "--quiet", "--resume"] + sets)
    assert rc == 0, err
    for f in whole.rglob("*"):
        if f.is_file() and f.name != "summary.json":
            assert f.read_bytes() == (part / f.relative_to(whole)).read_bytes(), f


def test_disk_full_once_mid_run_checkpoints_in_the_room_kept_and_resumes(tmp_path, capsys, monkeypatch):
    """A full disk (ENOSPC on a frame's rename): the room kept for a checkpoint is given back, so one is written;
    the frame that failed is written first on resume, and the folder ends as an uninterrupted run's."""
    import errno

    import softbody.io.atomic as atomic

    scene, whole, part = EXAMPLES / "hanging_rope.toml", tmp_path / "whole", tmp_path / "part"
    assert main(["run", str(scene), "--out", str(whole), "--quiet"]) == 0
    replace, calls = os.replace, []

    def full_once(src, dst):
        calls.append(dst)
        if len(calls) == 41 and str(dst).endswith(".vtu"):  # a frame file, some 20 frames in
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        replace(src, dst)

    monkeypatch.setattr(atomic.os, "replace", full_once)
    capsys.readouterr()
    assert main(["run", str(scene), "--out", str(part), "--quiet"]) == 4
    err = capsys.readouterr().err.strip().splitlines()
    monkeypatch.undo()
    assert len(err) == 2 and err[0].startswith(f"error: {part}: the disk is full (No space left on device) at t = "), err
    assert "hanging_rope.pvd lists the 20 frames completed before; checkpoint at t = " in err[0], err
    assert err[1].startswith("hanging_rope: disk_full, 20 frames"), err
    assert len(_listed(part / "hanging_rope.pvd")) == 20 and len(list((part / "frames").iterdir())) == 20
    assert not [p for p in part.rglob(".*")], "no temporary or reserve file left"
    assert main(["run", str(scene), "--out", str(part), "--quiet", "--resume"]) == 0
    for f in whole.rglob("*"):
        if f.is_file() and f.name != "summary.json":
            assert f.read_bytes() == (part / f.relative_to(whole)).read_bytes(), f


def test_sweep_with_an_oversized_variant_refuses_that_row_only(tmp_path):
    import softbody

    shutil.copy(EXAMPLES / "cloth_on_sphere.toml", tmp_path / "cloth.toml")
    (tmp_path / "sweep.toml").write_text('scene = "cloth.toml"\n[set]\n"simulation.duration" = 0.05\n'
                                         '[grid]\n"body.sheet.resolution" = [[8, 8], [20000, 20000], [12, 12]]\n'
                                         '[metrics]\nnodes = "summary.nodes"\n')
    df = softbody.sweep(tmp_path / "sweep.toml", out=tmp_path / "out", workers=2)
    status = dict(zip(df["body.sheet.resolution"], df["status"]))
    assert status == {"[8, 8]": "ok", "[20000, 20000]": "refused", "[12, 12]": "ok"}, df[["status", "message"]]
    refused = df[df["status"] == "refused"]["message"].iloc[0]
    assert "body.sheet.resolution = [20000, 20000] needs about" in refused and "available" in refused
    assert sorted(df[df["status"] == "ok"]["nodes"]) == [64, 144]


def test_memory_gate_never_runs_tasks_that_together_exceed_it(monkeypatch):
    from softbody.sweeps import memory

    needs = {"a": 6.0, "b": 6.0, "c": 3.0, "d": 3.0, "huge": 50.0}
    monkeypatch.setattr(memory, "task_memory", lambda task: needs[task["run"]])
    monkeypatch.setattr(memory, "refused_row", lambda task, need, cap: {"run": task["run"], "status": "refused"})
    gate = memory.MemoryGate(capacity=10.0)
    peak, lock = [0.0], threading.Lock()

    def execute(task):
        with lock:
            peak[0] = max(peak[0], gate.used)
        time.sleep(0.05)
        return {"run": task["run"], "status": "ok"}

    rows = []
    threads = [threading.Thread(target=lambda k=k: rows.append(gate.run(execute, {"run": k}))) for k in needs]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert peak[0] <= 10.0 and gate.used == 0.0
    assert sorted((r["run"], r["status"]) for r in rows) == [("a", "ok"), ("b", "ok"), ("c", "ok"), ("d", "ok"),
                                                             ("huge", "refused")]


def test_info_prints_the_estimates(capsys):
    rc = main(["info", str(EXAMPLES / "cloth_on_sphere.toml")])
    out = capsys.readouterr().out.splitlines()
    assert rc == 0 and "needs about 210 MB" in out[0] and "available" in out[0], out  # the cloth on lanes
    assert any(line.split() == ["body.sheet.resolution:", "4.4", "MB"] for line in out), out
    assert any(line.startswith("output: about 18 MB (61 frames of") for line in out), out
    rc = main(["info", str(EXAMPLES / "cloth_on_sphere.toml"), "--set", "body.sheet.resolution=[20000,20000]"])
    out = capsys.readouterr().out.splitlines()
    assert rc == 0 and out[-1] == "output: not estimated (the scene does not fit in memory)", out
    assert math.isfinite(float(out[0].split("needs about ")[1].split()[0]))


def test_the_fields_softbody_bench_counts_are_part_of_the_estimate():
    """bench's bytes per node (the Taichi fields, ``Fields.nbytes``) are a share of the estimate's bytes a node:
    the float64 arrays of build and model and the frame writer's temporaries are the rest."""
    from softbody.simulation import Simulation

    for scene, sets in (("cloth_on_sphere.toml", ["body.sheet.resolution=[100,100]"]),
                        ("jelly_block.toml", ["body.0.resolution=[16,16,16]"])):
        spec = load_scene(EXAMPLES / scene, sets)
        est = budget.memory_estimate(spec)
        body = est.parts[est.key]
        fields = Simulation(spec).fields.nbytes()
        assert 0.1 * body < fields < 0.5 * body, (scene, fields, body)
