"""Local sweep runs share the machine's memory: :class:`MemoryGate` starts a run only while it fits.

Each task's peak memory is estimated from its scene (:func:`softbody.budget.memory_estimate`), in
this process and before its child starts.  The gate holds the memory that was available when the
sweep started (``MemAvailable``) and lets a run start only while the estimates of the runs going on
and its own fit in it; a run whose estimate alone exceeds it is a ``refused`` row with the one
line :func:`softbody.budget.check_memory` gives, and no child is started for it.
"""
from __future__ import annotations

import math
import threading
from pathlib import Path
from typing import Callable, Optional

from ..io.tables import write_json


def task_memory(task: dict) -> float:
    """The memory estimate (bytes) of one task's scene; 0 for a scene that does not load (its run says why)."""
    parts = _parts(task)
    return sum(parts.values()) if parts else 0.0


def group_memory(tasks: list) -> float:
    """The memory estimate (bytes) of tasks run as one batch: one process and its compiled kernels
    (the largest of theirs), and every copy's bodies."""
    per = [p for p in map(_parts, tasks) if p]
    shared = ("process", "compile")
    return (max((sum(p.get(k, 0.0) for k in shared) for p in per), default=0.0)
            + sum(v for p in per for k, v in p.items() if k not in shared))


def _parts(task: dict):
    """The task's memory estimate by part (:func:`softbody.budget.memory_estimate`), None where it does not load."""
    from .. import budget
    from ..scene import SceneError

    held = _PARTS.get(id(task))
    if held is not None and held[0] is task:
        return held[1]
    try:
        spec = task_spec(task)
        parts = budget.memory_estimate(spec).parts if spec is not None else None
    except (SceneError, OSError, ValueError):
        parts = None
    _PARTS[id(task)] = (task, parts)
    return parts


#: id(task) -> (task, its scene), loaded once a sweep (planning the batches and the memory gate both read it)
_SPECS: dict = {}
#: id(task) -> (task, its memory estimate by part), likewise
_PARTS: dict = {}


def task_spec(task: dict):
    """The task's SceneSpec (None for a scene its sweep found invalid); raises the scene's errors."""
    from ..scene import load_scene, scene_from_data

    held = _SPECS.get(id(task))
    if held is not None and held[0] is task:
        return held[1]
    data = task.get("scene_data")
    if data is not None and "invalid" in data:
        return None
    spec = scene_from_data(data) if data is not None else load_scene(task["scene"], task["overrides"])
    _SPECS[id(task)] = (task, spec)
    return spec


def forget_specs() -> None:
    """Drop the scenes :func:`task_spec` holds and their estimates (a new sweep is planned)."""
    _SPECS.clear()
    _PARTS.clear()


class MemoryGate:
    """Starts runs only while their memory estimates together fit in ``capacity`` bytes (default: available now)."""

    def __init__(self, capacity: Optional[float] = None):
        from .. import budget

        self.capacity = capacity if capacity is not None else budget.available_memory()
        self.used = 0.0
        self.running = 0
        self._cond = threading.Condition()

    def run_group(self, execute_group: Callable[..., list], tasks: list, *args) -> list:
        """``execute_group(tasks, *args)`` (a batch in one process) once the sum of the tasks' estimates fits;
        a batch that never fits runs its tasks one at a time instead (each refused where it alone does not fit)."""
        if len(tasks) == 1:
            return [self.run(lambda t, *a: execute_group([t], *a)[0], tasks[0], *args)]
        need = group_memory(tasks)
        if self.capacity is not None and need > self.capacity:
            return [self.run(lambda t, *a: execute_group([t], *a)[0], t, *args) for t in tasks]
        return self._hold(need, execute_group, tasks, *args)

    def run(self, execute: Callable[..., dict], task: dict, *args) -> dict:
        """``execute(task, *args)`` once the task's estimate fits beside the runs going on; a refused row
        (also written as ``row.json``) when it never can."""
        need = task_memory(task)
        if self.capacity is not None and need > self.capacity:
            return refused_row(task, need, self.capacity)
        return self._hold(need, execute, task, *args)

    def _hold(self, need: float, execute: Callable, task, *args):
        """``execute(task, *args)`` once ``need`` bytes fit beside the runs going on."""
        with self._cond:
            self._cond.wait_for(lambda: self.capacity is None or self.running == 0
                                or self.used + need <= self.capacity)
            self.used += need
            self.running += 1
        try:
            return execute(task, *args)
        finally:
            with self._cond:
                self.used -= need
                self.running -= 1
                self._cond.notify_all()


def refused_row(task: dict, need: float, capacity: float) -> dict:
    """The row of a run whose memory estimate exceeds ``capacity``, written to its folder as ``row.json``."""
    from .. import budget
    from ..scene import load_scene, scene_from_data

    data = task.get("scene_data")
    spec = scene_from_data(data) if data is not None else load_scene(task["scene"], task["overrides"])
    try:
        budget.check_memory(spec, capacity)
        message = f"needs about {budget.size_text(need)}, {budget.size_text(capacity)} available"
    except budget.BudgetError as e:
        message = str(e).replace("allowed by --memory-limit", "available").replace(
            " (or raise the limit with --memory-limit)", "")
    row = {"run": task["run"], **task["params"], "status": "refused", "message": message, "wall_s": 0.0,
           **{name: math.nan for name in task["metrics"]}}
    out = Path(task["out"])
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "row.json", row)
    return row
