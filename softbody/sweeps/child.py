"""One sweep run in its own process (its own Taichi runtime): ``python -m softbody.sweeps.child TASK.json``.

``python -m softbody.sweeps.child GROUP.json`` runs a group of tasks as one batch
(:func:`run_group`, :mod:`softbody.batch`).  The task names the scene, the overrides, the output
folder and the metrics.  The process runs the scene with :func:`softbody.run`, computes the metrics of an ``ok`` run and writes ``result.json``
(status, message, metrics) into the output folder.  Statuses: ``ok``, ``diverged``,
``interrupted``, ``disk_full`` (from the run), ``refused`` (the memory or the disk cannot hold the
run: :mod:`softbody.budget`'s one line), ``invalid`` (a bad parameter: the scene's one-line error)
and ``failed`` (anything else, with the exception's one-line text).
"""
from __future__ import annotations

import json
import math
import sys
import warnings
from pathlib import Path

from ..io.tables import write_json


def run_task(task: dict) -> dict:
    """Run one task and return ``{"status", "message", "metrics"}``."""
    from ..budget import BudgetError
    from ..runner import run

    spec = _prepare(task)
    if isinstance(spec, dict):
        return spec
    try:
        result = run(spec, out=task["out"], quiet=True)
    except BudgetError as e:
        return _result(task, "refused", str(e))
    except Exception as e:  # a crash of one run is a row, never the end of the sweep
        return _result(task, "invalid" if _is_scene_error(e) else "failed", str(e) if _is_scene_error(e) else _one_line(e))
    return _finish(task, spec, result)


def run_group(tasks) -> list:
    """Run tasks of one topology as one batch (:mod:`softbody.batch`) and return each one's result, in order.

    A task whose scene does not load gets its row as alone; should the batch not build
    (:class:`~softbody.batch.Unbatchable`) or crash, its tasks run one after another as alone.
    """
    from ..batch import run_batch
    from ..runner import _StopFlag

    results = {k: _prepare(t) for k, t in enumerate(tasks)}
    ready = [k for k, spec in results.items() if not isinstance(spec, dict)]
    specs = {k: results[k] for k in ready}
    if ready:
        try:
            with _StopFlag() as stop:
                runs = run_batch([specs[k] for k in ready], [tasks[k]["out"] for k in ready], should_stop=stop,
                                 lanes=tasks[0].get("lanes", True))
        except Exception as e:  # noqa: BLE001  the batch could not run: each task alone gives its own row
            print(f"batch of {len(ready)} not run ({_one_line(e)}); running them one by one", file=sys.stderr)
            return [results[k] if k not in specs else run_task(tasks[k]) for k in range(len(tasks))]
        for k, result in zip(ready, runs):
            results[k] = _finish(tasks[k], specs[k], result, result.probes)  # the probes.csv just written, in memory
    return [results[k] for k in range(len(tasks))]


def _prepare(task: dict):
    """The task's scene (a SceneSpec), or its result when the scene does not load (``invalid``, ``failed``)."""
    from ..scene import SceneError, load_scene, scene_from_data

    sys.path[:0] = [p for p in task["sys_path"] if p not in sys.path]
    warnings.simplefilter("ignore")  # a dt above the limit is the point of some sweeps
    try:
        data = task.get("scene_data")
        if data is not None and "invalid" in data:
            raise SceneError(data["invalid"])
        return scene_from_data(data) if data is not None else load_scene(task["scene"], task["overrides"])
    except SceneError as e:
        return _result(task, "invalid", str(e))
    except Exception as e:  # noqa: BLE001
        return _result(task, "failed", _one_line(e))


def _is_scene_error(e: BaseException) -> bool:
    from ..scene import SceneError

    return isinstance(e, SceneError)


def _result(task: dict, status: str, message: str, metrics=None) -> dict:
    return {"status": status, "message": message,
            "metrics": metrics if metrics is not None else {name: math.nan for name in task["metrics"]}}


def _finish(task: dict, spec, result, probes=None) -> dict:
    """The result of a run that went through: its metrics when ``ok`` (``probes``: see
    :class:`~softbody.sweeps.metrics.Metric`)."""
    from .metrics import parse_metric

    if result.status != "ok":
        return _result(task, result.status, result.message)
    out, metrics = Path(task["out"]), {name: math.nan for name in task["metrics"]}
    for name, text in task["metrics"].items():
        try:
            metrics[name] = _number(parse_metric(text)(out, spec.simulation.gravity, probes))
        except Exception as e:
            return _result(task, "failed", f"metric {name} ({text}): {_one_line(e)}", metrics)
    return _result(task, "ok", result.message, metrics)


def _number(value):
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        value = float(value)  # numpy scalars; anything else is an error worth reporting
    return value


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def main(argv=None) -> int:
    """``child TASK.json`` runs one task; ``child GROUP.json`` (``{"tasks": [TASK.json, ...]}``) a batch."""
    from ..io.atomic import deferred_sync

    path = Path((argv or sys.argv[1:])[0])
    data = json.loads(path.read_text())
    with deferred_sync():  # one flush to the disk for all the runs' files, before the sweep writes their rows
        if "tasks" not in data:
            write_json(Path(data["out"]) / "result.json", run_task(data))
            return 0
        tasks = [json.loads(Path(p).read_text()) for p in data["tasks"]]
        for task, result in zip(tasks, run_group(tasks)):
            write_json(Path(task["out"]) / "result.json", result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
