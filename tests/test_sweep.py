"""Parameter sweeps (issue 7): grid/zip/random expansion, rows for failed runs, --resume, a Dask cluster.

The scene is one spring oscillator (0.2 s); each run is its own process (~1.3 s here).
"""
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from conftest import oscillator_toml
from softbody.cli import main
from softbody.sweeps import SweepError, load_sweep, sweep

SCENE = oscillator_toml()

# 4 x 3 = 12 runs: k = -5 is a bad parameter (3 rows "invalid"); k = 1e4 with dt = 0.025 is
# omega h = 2.5 > 2, the one run that diverges.
GRID = """
scene = "osc.toml"

[grid]
"body.osc.stiffness" = [100.0, 400.0, 1.0e4, -5.0]
"simulation.dt" = [1.0e-3, 4.0e-3, 0.025]

[metrics]
x_max = "probe.tip.x.max"
speed_max = "probe.tip.speed.max"
drift = "energy_drift"
steps = "summary.steps"
sim_s = "summary.sim_wall_s"
"""

SMALL = GRID.replace("[100.0, 400.0, 1.0e4, -5.0]", "[100.0, 400.0]").replace(", 0.025]", "]")
TIMINGS = ["wall_s", "sim_s"]


def write(folder: Path, text: str, name: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "osc.toml").write_text(SCENE)
    (folder / name).write_text(text)
    return folder / name


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    """The 12-run grid sweep, run once locally: (sweep file, table)."""
    folder = tmp_path_factory.mktemp("grid")
    path = write(folder, GRID, "grid.toml")
    return path, sweep(path, out=folder / "out", workers=2)


def test_grid_sweep_records_every_run(grid):
    path, df = grid
    assert len(df) == 12 and list(df["run"]) == [f"{n:04d}" for n in range(12)]
    assert list(df.columns) == ["run", "body.osc.stiffness", "simulation.dt", "status", "message", "wall_s",
                                "x_max", "speed_max", "drift", "steps", "sim_s"]
    bad = df[df["body.osc.stiffness"] < 0]
    assert set(bad["status"]) == {"invalid"} and len(bad) == 3
    assert bad["message"].str.contains("body[0].stiffness: must be greater than 0", regex=False).all()
    diverged = df[df["status"] == "diverged"]
    assert len(diverged) == 1 and diverged.iloc[0]["body.osc.stiffness"] == 1e4
    assert diverged.iloc[0]["simulation.dt"] == 0.025 and diverged.iloc[0]["message"]
    ok = df[df["status"] == "ok"]
    assert len(ok) == 8 and ok["message"].eq("").all() and (ok["wall_s"] > 0).all()
    # released at rest length with 1 m/s: amplitude 1 / omega = 1 / sqrt(k), top speed 1 m/s
    k = ok["body.osc.stiffness"]
    assert ((ok["x_max"] - 1 - k ** -0.5).abs() < 0.05 * k ** -0.5).all()
    assert ok["speed_max"].between(0.999, 1.03).all()  # symplectic Euler, omega h up to 0.4
    # symplectic Euler's energy error oscillates with amplitude ~ omega h / 2
    assert (ok["drift"].abs() < k ** 0.5 * ok["simulation.dt"]).all()
    assert df.loc[df["status"] != "ok", "drift"].isna().all()
    out = path.parent / "out"
    assert pd.read_parquet(out / "results.parquet").drop(columns=TIMINGS).equals(df.drop(columns=TIMINGS))
    assert len(pd.read_csv(out / "results.csv")) == 12


def test_resume_after_kill_runs_only_missing(grid, tmp_path):
    path, full = grid
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "softbody", "sweep", str(path), "--out", str(out), "--workers", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 60
    while len(list(out.glob("runs/*/row.json"))) < 3 and time.time() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its run processes, midway
    proc.wait()
    done = {p.parent.name for p in out.glob("runs/*/row.json")}
    assert 3 <= len(done) < 12
    before = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("runs/*/row.json")}
    assert main(["sweep", str(path), "--out", str(out), "--resume"]) == 0
    after = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("runs/*/row.json")}
    assert len(after) == 12 and all(after[k] == before[k] for k in before)  # complete runs were not rerun
    resumed = pd.read_parquet(out / "results.parquet")
    pd.testing.assert_frame_equal(resumed.drop(columns=TIMINGS), full.drop(columns=TIMINGS))
    again = sweep(path, out=out, resume=True)
    assert again.attrs["skipped"] == 12


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_cluster(tmp_path):
    """A real ``dask scheduler`` and one ``dask worker`` (2 threads) on 127.0.0.1; yields the address."""
    pytest.importorskip("distributed")
    from distributed import Client

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask"]
    logs = [open(tmp_path / name, "w") for name in ("scheduler.log", "worker.log")]
    procs = [subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port", str(port),
                                      "--dashboard-address", f"127.0.0.1:{_free_port()}"],
                              stdout=logs[0], stderr=subprocess.STDOUT, cwd=tmp_path)]
    try:
        procs.append(subprocess.Popen(dask + ["worker", address, "--host", "127.0.0.1", "--nworkers", "1",
                                              "--nthreads", "2", "--no-dashboard", "--memory-limit", "0"],
                                      stdout=logs[1], stderr=subprocess.STDOUT, cwd=tmp_path))
        with Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=30)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        for log in logs:
            log.close()


def test_dask_cluster_matches_local(grid, dask_cluster, tmp_path, capsys):
    _, full = grid
    path = write(tmp_path, SMALL, "small.toml")
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--scheduler", dask_cluster]) == 0
    assert "4 runs (4 ok" in capsys.readouterr().err
    df = pd.read_parquet(out / "results.parquet")
    params = ["body.osc.stiffness", "simulation.dt"]
    local = full.merge(df[params], on=params).drop(columns=["run"] + TIMINGS)
    pd.testing.assert_frame_equal(df.drop(columns=["run"] + TIMINGS), local, check_dtype=False)  # NaN rows in full
    # every run was a child process of the worker, not of this one
    tasks = [json.loads(p.read_text()) for p in out.glob("runs/*/task.json")]
    assert len(tasks) == 4 and all(Path(t["out"]).parent == (out / "runs").resolve() for t in tasks)


def test_random_and_zip_expansion_is_seeded(tmp_path):
    text = """
scene = "osc.toml"
repeat = 2
[zip]
"simulation.dt" = [1.0e-3, 2.0e-3]
"simulation.integrator" = ["verlet", "rk4"]
[random]
n = 3
seed = 7
"body.osc.stiffness" = { min = 10.0, max = 1000.0, log = true }
"body.osc.node_mass" = [0.5, 2.0]
"simulation.precision" = { choices = ["f32", "f64"] }
"""
    a, b = (load_sweep(write(tmp_path / d, text, "r.toml")) for d in "ab")
    c = load_sweep(write(tmp_path / "c", text.replace("seed = 7", "seed = 8"), "r.toml"))
    assert len(a.runs) == 2 * 3 * 2 and [r.params for r in a.runs] == [r.params for r in b.runs]
    assert [r.params for r in a.runs] != [r.params for r in c.runs]
    first = a.runs[0].params
    assert list(first) == ["simulation.dt", "simulation.integrator", "body.osc.stiffness", "body.osc.node_mass",
                           "simulation.precision", "repeat"]
    ks = {r.params["body.osc.stiffness"] for r in a.runs}
    assert len(ks) == 3 and all(10 <= k <= 1000 for k in ks)
    assert a.runs[1].overrides() == a.runs[0].overrides() and a.runs[1].params["repeat"] == 1


@pytest.mark.parametrize("text, message", [
    ('scene = "osc.toml"\nbogus = 1\n', "bogus: unknown key; allowed here: description, scene"),
    ('scene = "nope.toml"\n', "scene: "),
    ('[grid]\n"simulation.dt" = [1e-3]\n', "scene: missing required key"),
    ('scene = "osc.toml"\n[grid]\n"body.rope.stiffness" = [1.0]\n', "body.rope.stiffness: not a key of osc.toml"),
    ('scene = "osc.toml"\n[grid]\n"simulation.stifness" = [1.0]\n', "simulation.stifness: not a key of osc.toml"),
    ('scene = "osc.toml"\n[zip]\n"simulation.dt" = [1e-3]\n"body.osc.stiffness" = [1.0, 2.0]\n', "same length"),
    ('scene = "osc.toml"\n[metrics]\ne = "restitution.nope"\n', "metrics.e: no probe 'nope'"),
    ('scene = "osc.toml"\n[metrics]\ne = "probe.tip.q.max"\n', "metrics.e: probe metrics are"),
])
def test_bad_sweep_files_are_one_line_errors(tmp_path, capsys, text, message):
    path = write(tmp_path, text, "bad.toml")
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and message in err, err
    with pytest.raises(SweepError):
        sweep(path, out=tmp_path / "out")


def test_bad_plot_option_is_an_error_before_any_run(tmp_path, capsys):
    path = write(tmp_path, SMALL, "small.toml")
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--plot", "x=simulation.dt,y=nope"]) == 2
    assert "y=nope: no such column" in capsys.readouterr().err
    assert not (tmp_path / "out" / "runs").exists() or not any((tmp_path / "out" / "runs").iterdir())


def test_softbody_sweep_is_the_function_even_after_the_package_is_imported():
    import softbody
    import softbody.sweeps.execute  # noqa: F401  (the package is softbody.sweeps, so no clash)

    assert softbody.sweep is sweep


def _tick_labels(axis):
    """The drawn tick labels of one axis inside its view, as (text, window box)."""
    lo, hi = sorted(axis.get_view_interval())
    return [(t.label1.get_text(), t.label1.get_window_extent()) for t in axis.get_major_ticks() + axis.get_minor_ticks()
            if t.label1.get_visible() and t.label1.get_text() and lo <= t.get_loc() <= hi]


@pytest.mark.parametrize("lo, hi", [(101.0, 109.0), (3.1, 4.4), (0.055, 0.2), (200.0, 1600.0), (2e-3, 3e-2),
                                    (1e-3, 5e-2), (1e-5, 9e-4), (1e-9, 0.2), (1e-30, 1.0)])
def test_log_axis_tick_labels_do_not_overlap(lo, hi):
    """A log axis of any span gets at least two tick labels, none running into the next."""
    import matplotlib.pyplot as plt
    import numpy as np

    from softbody.sweeps.charts import PlotSpec, figure

    x = np.geomspace(lo, hi, 7)
    df = pd.DataFrame({"x": x, "y": x[::-1] * 1e-3, "status": "ok"})
    fig = figure(df, PlotSpec(x="x", y="y", log="xy"))
    try:
        fig.canvas.draw()
        ax = fig.axes[0]
        for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            labels = _tick_labels(axis)
            assert len(labels) >= 2, (name, labels)
            start, end = ("x0", "x1") if name == "x" else ("y0", "y1")
            boxes = sorted((box for _, box in labels), key=lambda b: getattr(b, start))
            for a, b in zip(boxes, boxes[1:]):
                assert getattr(a, end) + 2 <= getattr(b, start), (name, [text for text, _ in labels])
    finally:
        plt.close(fig)


def test_chart_axes_carry_units():
    import matplotlib.pyplot as plt

    from softbody.sweeps.charts import PlotSpec, axis_label, figure

    df = pd.DataFrame({"body.jelly.stiffness": [200.0, 400.0, 800.0], "max_penetration": [0.01, 0.02, 0.03],
                       "status": "ok"})
    fig = figure(df, PlotSpec(x="body.jelly.stiffness", y="max_penetration"))
    try:
        assert fig.axes[0].get_xlabel() == "body.jelly.stiffness (N/m)"
        assert fig.axes[0].get_ylabel() == "max_penetration (m)"
    finally:
        plt.close(fig)
    assert axis_label("pen", {"pen": "max_penetration"}) == "pen (m)"  # a metric named freely
    assert axis_label("simulation.dt") == "simulation.dt (s)" and axis_label("wall_s") == "wall_s (s)"
    assert axis_label("collider.floor.damping") == "collider.floor.damping (N s/m)"
    assert axis_label("tip", {"tip": "probe.tip.speed.max"}) == "tip (m/s)"
    for plain in ("restitution", "error", "simulation.integrator", "body.sheet.resolution", "collider.floor.friction"):
        assert axis_label(plain) == plain  # no unit, or none known


def test_the_sweep_eta_is_the_pace_after_the_first_runs_not_their_start_up():
    """The first run to finish carries the start-up (imports, Taichi, compiling): the ETA is unknown until runs
    have finished over a second after it, then the runs left at the pace since (a 23 s sweep's first ETA
    once read 336 s)."""
    from softbody.sweeps import _RunBar

    now = [20.0]  # the first run finishes 20 s in, most of it start-up
    bar = _RunBar(total=16, skipped=0, clock=lambda: now[0])
    bar.done = 1
    assert bar.eta() is None
    now[0], bar.done = 20.5, 2
    assert bar.eta() is None  # too soon after the first to tell a pace
    now[0], bar.done = 23.0, 4  # 3 more runs in 3 s: 1 s a run, 12 left
    assert bar.eta() == pytest.approx(12.0)


def test_an_earlier_runs_folder_is_set_aside_and_removed_while_the_child_runs(tmp_path, monkeypatch):
    """execute_group renames an earlier run's folder away (at once) and deletes it beside the child: the run's
    folder holds only what this run wrote, and nothing hidden is left once the rows are back."""
    from softbody.sweeps import execute

    runs = tmp_path / "runs"
    tasks = [{"run": r, "params": {}, "out": str(runs / r), "metrics": {}} for r in ("0000", "0001")]
    for t in tasks:
        (Path(t["out"]) / "frames").mkdir(parents=True)
        (Path(t["out"]) / "frames" / "stale.vtu").write_text("old")
    (runs / ".0001.old").mkdir()  # left by a sweep that was killed
    seen = {}

    def child(arg, log_path, threads):  # stands in for the run process
        seen["old"] = sorted(p.name for p in runs.iterdir())
        for t in tasks:
            (Path(t["out"]) / "result.json").write_text(json.dumps({"status": "ok", "message": "", "metrics": {}}))
        log_path.write_text("")
        return 0, 0.5

    monkeypatch.setattr(execute, "_child", child)
    rows = execute.execute_group(tasks)
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert {".0000.old", ".0001.old"} <= set(seen["old"])
    assert sorted(p.name for p in runs.iterdir()) == ["0000", "0001"]
    for t, extra in zip(tasks, (["group.json"], [])):
        files = sorted(p.name for p in Path(t["out"]).iterdir())
        assert files == extra + ["log.txt", "result.json", "row.json", "task.json"]
