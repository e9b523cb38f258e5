"""Run a sweep's runs, each in its own process, on local processes or a Dask cluster.

Every run writes ``OUT/runs/<id>/``: the scene's output, ``task.json``, ``log.txt`` (the run's
stdout and stderr), ``result.json`` (written by the run) and ``row.json`` (its table row, written
last: a run is complete once ``row.json`` exists).  The executors differ only in where
:func:`execute` is called: a thread pool whose threads each wait on one child process, or Dask
tasks on the cluster's workers (which must see the same ``OUT`` folder and have softbody installed).

Local runs share the machine's memory: a run starts only while the memory estimates
(:mod:`softbody.budget`) of the runs going on and its own fit in the memory that was available
when the sweep started, and a run that alone does not fit is a ``refused`` row, never started.
They share its cores too: each child gets ``SOFTBODY_THREADS`` = max(1, cores // workers)
in its environment (unless the sweep's own environment sets it), so its Taichi runtime starts that
many threads instead of one a core (:func:`softbody.runtime.cpu_threads`).
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Callable, Dict, Iterator, List

from ..io.tables import write_json
from .spec import Run, SweepError, SweepSpec

STATUSES = ("ok", "diverged", "interrupted", "disk_full", "refused", "invalid", "failed")
#: statuses a resumed sweep runs again: the run may go through this time
RETRY = ("interrupted", "disk_full", "refused")

_running: Dict[int, subprocess.Popen] = {}
_running_lock = threading.Lock()


def task_for(spec: SweepSpec, run: Run, out: Path) -> dict:
    """The JSON-ready description of one run that :func:`execute` and the child process read."""
    task = {"run": run.id, "params": run.params, "scene": str(spec.scene), "overrides": spec.fixed + run.overrides(),
            "out": str((out / "runs" / run.id).resolve()), "metrics": spec.metrics,
            "sys_path": [str(spec.path.parent.resolve())] + ([str(spec.scene.parent)] if spec.scenes is None else [])}
    if spec.scenes is not None:  # a sweep of a Python function: the scene itself, no file or overrides
        task.update(scene=None, overrides=[], scene_data=spec.scenes[run.id])
    return task


def child_threads(workers: int) -> int:
    """Taichi threads for each of ``workers`` runs side by side on this machine: max(1, cores // workers)."""
    return max(1, (os.cpu_count() or 1) // max(1, workers))


def execute(task: dict, threads=None) -> dict:
    """Run one task in a fresh Python process and return its table row (also written as row.json).

    ``threads``: the child's ``SOFTBODY_THREADS`` (Taichi CPU threads), unless this process's
    environment already sets it; None leaves the child's default (one a core).  A child that dies
    without a result (killed, out of memory) gives a ``failed`` row with its exit code and the last
    line it printed.
    """
    return execute_group([task], threads)[0]


def execute_group(tasks: List[dict], threads=None) -> List[dict]:
    """Run tasks in one fresh Python process, as one batch when there are several
    (:func:`softbody.sweeps.child.run_group`), and return their rows (each also written as its row.json).

    The process's output goes to the first task's ``log.txt``, copied to the others'; each row's
    ``wall_s`` is the process's wall time shared equally by its tasks.
    """
    from ..io.atomic import deferred_sync

    with deferred_sync():  # the rows are on the disk once this returns; the runs' own files before the child ends
        return _execute_group(tasks, threads)


def _execute_group(tasks: List[dict], threads) -> List[dict]:
    old = []
    for task in tasks:
        out = Path(task["out"])
        if out.exists():
            old.append(_set_aside(out))
        out.mkdir(parents=True)
        write_json(out / "task.json", task)
    first = Path(tasks[0]["out"])
    arg = first / "task.json"
    if len(tasks) > 1:
        arg = first / "group.json"
        write_json(arg, {"tasks": [str(Path(t["out"]) / "task.json") for t in tasks]})
    remover = threading.Thread(target=_remove, args=(old,), name="softbody-sweep-rm", daemon=True)
    remover.start()  # an earlier sweep's folders go while the child runs (deleting 500 took 3.4 s here, waiting on the disk)
    code, wall = _child(arg, first / "log.txt", threads)
    remover.join()  # interrupted, it is left: a later sweep removes what is left of a ".<run>.old"
    log = (first / "log.txt").read_text(errors="replace")
    rows = []
    for task in tasks:
        out = Path(task["out"])
        if out != first:
            (out / "log.txt").write_text(log)
        row = _row(task, code, log, wall / len(tasks))
        write_json(out / "row.json", row)
        rows.append(row)
    return rows


def _set_aside(out: Path) -> Path:
    """Rename an earlier run's folder to a hidden name beside it (at once), for :func:`_remove`; an older
    such folder of the same run (a sweep that was killed) goes first."""
    aside = out.with_name(f".{out.name}.old")
    if aside.exists():
        shutil.rmtree(aside)
    out.rename(aside)
    return aside


def _remove(folders: List[Path]) -> None:
    for folder in folders:
        shutil.rmtree(folder, ignore_errors=True)


def _child(arg: Path, log_path: Path, threads):
    """(exit code, wall time) of ``python -m softbody.sweeps.child ARG`` with its output in ``log_path``."""
    env = None
    if threads is not None and "SOFTBODY_THREADS" not in os.environ:
        env = {**os.environ, "SOFTBODY_THREADS": str(int(threads))}
    start = time.perf_counter()
    with open(log_path, "w") as log:
        child = subprocess.Popen([sys.executable, "-m", "softbody.sweeps.child", str(arg)],
                                 stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)
        with _running_lock:
            _running[child.pid] = child
        try:
            code = child.wait()
        finally:
            with _running_lock:
                _running.pop(child.pid, None)
    return code, time.perf_counter() - start


def _row(task: dict, code: int, log: str, wall: float) -> dict:
    """The task's table row from its result.json, or a ``failed``/``interrupted`` row when the child left none."""
    out = Path(task["out"])
    try:
        result = json.loads((out / "result.json").read_text())
    except (OSError, ValueError):
        lines = log.strip().splitlines()
        why = f"killed by signal {-code}" if code < 0 else f"exit code {code}"
        result = {"status": "interrupted" if code in (-signal.SIGINT, -signal.SIGTERM) else "failed",
                  "message": f"run process ended without a result ({why})" + (f": {lines[-1]}" if lines else ""),
                  "metrics": {name: float("nan") for name in task["metrics"]}}
    return {"run": task["run"], **task["params"], "status": result["status"], "message": result["message"],
            "wall_s": wall, **result["metrics"]}


def completed_row(task: dict):
    """The row of a complete earlier run of the same task (same parameters), or None."""
    try:
        row = json.loads((Path(task["out"]) / "row.json").read_text())
    except (OSError, ValueError):
        return None
    same = all(row.get(k) == v for k, v in task["params"].items()) and all(m in row for m in task["metrics"])
    return row if same and row.get("status") not in RETRY else None


def stop_children() -> None:
    """Ask every running child process of this process to stop after its current frame."""
    with _running_lock:
        for child in _running.values():
            if child.poll() is None:
                child.send_signal(signal.SIGTERM)


def run_local(units: List[List[dict]], workers: int) -> Iterator[dict]:
    """Rows as the runs finish, ``workers`` child processes at a time, one a unit (a task, or a batch of them)."""
    from .memory import MemoryGate

    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="softbody-sweep")
    gate = MemoryGate()
    try:
        threads = child_threads(workers)
        futures = [pool.submit(gate.run_group, execute_group, unit, threads) for unit in units]
        for fut in as_completed(futures):
            yield from fut.result()
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
        stop_children()
        pool.shutdown(wait=True)


def run_dask(units: List[List[dict]], address: str) -> Iterator[dict]:
    """Rows as the runs finish on the Dask cluster at ``address``; each unit is one task starting one child process."""
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError:
        raise SweepError("--scheduler needs dask.distributed: pip install 'softbody[cluster]'") from None
    try:
        client = Client(address, timeout=10, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        raise SweepError(f"--scheduler {address}: cannot connect ({' '.join(str(e).split()) or type(e).__name__})") from None
    futures = {}
    try:
        futures = {client.submit(execute_group, unit, pure=False): unit for unit in units}
        for fut in dask_completed(list(futures), loop=client.loop):
            if fut.status == "finished":
                yield from fut.result()
            else:  # the worker died or the task raised: still a row for each run
                why = f": {fut.exception()!r}" if fut.status == "error" else ""
                for t in futures[fut]:
                    yield {"run": t["run"], **t["params"], "status": "failed",
                           "message": f"dask task {fut.status}{why}", "wall_s": float("nan"),
                           **{name: float("nan") for name in t["metrics"]}}
    finally:
        client.cancel(list(futures))
        client.close()


def plan_units(tasks: List[dict], parts: int, batch: bool = True) -> List[List[dict]]:
    """The tasks cut into units of one process each: with ``batch``, the tasks of one topology
    (:func:`softbody.copies.batch_key`) in at least ``parts`` groups of about equal work (so every
    worker has some) and at most MAX_COPIES copies; each other task is a unit of its own."""
    if not batch:
        return [[t] for t in tasks]
    from .memory import forget_specs

    forget_specs()
    units, keyed = [], {}
    for t in tasks:
        key, cost = _batch_key(t)
        if key is None:
            units.append([t])
        else:
            keyed.setdefault(key, []).append((t, cost))
    from ..copies import split_evenly

    for key, members in keyed.items():
        most = MAX_RIGID_COPIES if key.startswith("rigid:") else MAX_COPIES
        n = max(parts, -(-len(members) // most))
        units += [[members[i][0] for i in g] for g in split_evenly([c for _, c in members], n)]
    return sorted(units, key=lambda u: u[0]["run"])


#: copies one batch holds at most
MAX_COPIES = 1024
#: copies one batch of soft-rigid scenes holds at most: each copy's world is its own kernels, and the node
#: force pass holds every copy's body contact code (kernels/rigid_contact.py), so compilation grows with them
MAX_RIGID_COPIES = 8


#: a scene whose memory estimate exceeds this is never batched: its model is not built in the sweep's own
#: process to find its batch key (a 20000^2 cloth's model alone is 24 GB); it runs alone, where the memory
#: gate refuses it if it does not fit.  Batching is for small scenes, whose start-up outweighs their steps.
BATCH_MEMORY_MAX = 1e9


def _batch_key(task: dict):
    """(batch key or None, node steps) of the task's scene, in this process (no Taichi); None where it does not
    load or is too big to batch (BATCH_MEMORY_MAX)."""
    from ..copies import batch_key, step_cost
    from ..model import Model
    from .memory import task_memory, task_spec

    try:
        spec = task_spec(task)
        if spec is None or task_memory(task) > BATCH_MEMORY_MAX:
            return None, 0.0
        model = Model.from_scene(spec)
        return batch_key(model), step_cost(model)
    except Exception:  # noqa: BLE001  the run alone reports it
        return None, 0.0


def executor(workers: int, scheduler, batch: bool = True) -> Callable[[List[dict]], Iterator[dict]]:
    """The executor the options ask for: local processes, or the Dask scheduler at ``scheduler``; with
    ``batch`` the tasks of one topology run as batches (:func:`plan_units`)."""
    if scheduler:
        return lambda tasks: run_dask(plan_units(tasks, _dask_workers(scheduler), batch), scheduler)
    return lambda tasks: run_local(plan_units(tasks, workers, batch), workers)


def _dask_workers(address: str) -> int:
    """The cluster's worker threads (batches are cut so each has work); 1 when it cannot be asked."""
    try:
        from distributed import Client

        with Client(address, timeout=10, set_as_default=False) as client:
            return max(1, sum(client.nthreads().values()))
    except Exception:  # noqa: BLE001  run_dask says what is wrong with the address
        return 1
