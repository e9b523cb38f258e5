"""One sweep run in its own process (its own Taichi runtime): ``python -m softbody.sweeps.child TASK.json``.

The task names the scene, the overrides, the output folder and the metrics.  The process runs the
scene with :func:`softbody.run`, computes the metrics of an ``ok`` run and writes ``result.json``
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
    from ..scene import SceneError, load_scene, scene_from_data
    from .metrics import parse_metric

    sys.path[:0] = task["sys_path"]
    metrics = {name: math.nan for name in task["metrics"]}
    warnings.simplefilter("ignore")  # a dt above the limit is the point of some sweeps
    try:
        data = task.get("scene_data")
        if data is not None and "invalid" in data:
            raise SceneError(data["invalid"])
        spec = scene_from_data(data) if data is not None else load_scene(task["scene"], task["overrides"])
        result = run(spec, out=task["out"], quiet=True)
    except BudgetError as e:
        return {"status": "refused", "message": str(e), "metrics": metrics}
    except SceneError as e:
        return {"status": "invalid", "message": str(e), "metrics": metrics}
    except Exception as e:  # a crash of one run is a row, never the end of the sweep
        return {"status": "failed", "message": _one_line(e), "metrics": metrics}
    if result.status != "ok":
        return {"status": result.status, "message": result.message, "metrics": metrics}
    out = Path(task["out"])
    for name, text in task["metrics"].items():
        try:
            metrics[name] = _number(parse_metric(text)(out, spec.simulation.gravity))
        except Exception as e:
            return {"status": "failed", "message": f"metric {name} ({text}): {_one_line(e)}", "metrics": metrics}
    return {"status": "ok", "message": result.message, "metrics": metrics}


def _number(value):
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        value = float(value)  # numpy scalars; anything else is an error worth reporting
    return value


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def main(argv=None) -> int:
    task_path = Path((argv or sys.argv[1:])[0])
    task = json.loads(task_path.read_text())
    write_json(Path(task["out"]) / "result.json", run_task(task))
    return 0


if __name__ == "__main__":
    sys.exit(main())
