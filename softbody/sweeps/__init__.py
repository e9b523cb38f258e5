"""Parameter sweeps: one TOML file, one command, every result kept in a table.

:func:`sweep` expands a sweep file (see ``docs/sweeps.md``) into runs, runs them in processes of
their own (its own Taichi runtime; the runs of one topology together, as copies of one batched
simulation, :mod:`softbody.batch`) on local processes or a Dask cluster, and writes
``OUT/results.csv`` and ``OUT/results.parquet``: one row per run with its parameters, status,
message, wall time and metrics.  A run that fails, diverges or gets a bad parameter is a row;
it never stops the sweep.
"""
from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Optional, Union

from .spec import Run, SweepError, SweepSpec, load_sweep, sweep_function, toml_value

__all__ = ["Run", "SweepError", "SweepSpec", "load_sweep", "sweep", "sweep_function", "toml_value"]


def sweep(path: Union[str, Path, Callable[..., Any]], out: Optional[Union[str, Path]] = None,
          workers: Optional[int] = None, scheduler: Optional[str] = None, resume: bool = False,
          plots: Iterable[str] = (), progress: bool = False, *, grid: Optional[dict] = None,
          zip: Optional[dict] = None, metrics: Optional[dict] = None, repeat: int = 1, name: Optional[str] = None,
          batch: bool = True):
    """Run every run of a sweep file, or of a Python scene function over a grid, and return the results table.

    Parameters
    ----------
    path : str, Path or callable
        The sweep file (TOML); or a function ``make(**params)`` returning a scene
        (:func:`softbody.make_scene` or a dict of scene tables) for each combination of
        ``grid`` and ``zip`` (argument name -> list of values), with ``metrics`` (column ->
        metric text, as in a sweep file's ``[metrics]``), ``repeat`` and ``name`` (default the
        function's name).  The function runs in this process; each run's scene goes to its own
        process as data.
    out : str or Path, optional
        Output folder (default ``out/<sweep>``): ``results.csv``, ``results.parquet``, the
        charts and ``runs/<id>/`` for each run.
    workers : int, optional
        Local processes at a time (default: the number of cores).  Ignored with ``scheduler``.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:8786``): run on that cluster instead.  Its
        workers must see ``out`` at the same path.
    resume : bool
        Keep the runs already complete in ``out`` (same parameters) and run only the others.
    plots : iterable of str
        Charts to draw afterwards, each ``x=COL,y=COL[,hue=COL][,log=auto|x|y|xy|none][,file=PNG]``.
    progress : bool
        Show a progress bar over runs on stderr.
    batch : bool
        Run the runs of one topology (same nodes, springs, pins, probes, collider shapes and
        responses, integrator, precision) as copies side by side in one simulation, one process a group
        (:mod:`softbody.batch`): the same results bit for bit, far less start-up.  False runs
        every run in its own process (``--no-batch``).

    Returns
    -------
    pandas.DataFrame
        One row per run, in run order; ``df.attrs["skipped"]`` counts the runs ``resume`` kept
        and ``df.attrs["wall_s"]`` is the sweep's wall time.

    Raises
    ------
    SweepError
        A bad sweep file or option (one line naming the file and key).
    KeyboardInterrupt
        On Ctrl-C or SIGTERM, after the running runs stopped and the table of what finished was written.

    Examples
    --------
    >>> import softbody
    >>> df = softbody.sweep("examples/sweeps/integrator_dt.toml", out="out/integrator_dt")
    >>> df.groupby("simulation.integrator")["error"].min()  # doctest: +SKIP

    A sweep over a Python function:

    >>> def drop(k):
    ...     return softbody.make_scene("drop", simulation={"duration": 0.2}, body=[{"type": "rope",
    ...         "start": [0, 1, 0], "end": [1, 1, 0], "nodes": 8, "stiffness": k, "pin": "start"}])
    >>> df = softbody.sweep(drop, grid={"k": [100.0, 400.0]}, out="out/drop")  # doctest: +SKIP
    """
    spec = _resolve_spec(path, grid, zip, metrics, repeat, name)
    out, charts, workers = _prepare_output(spec, out, plots, workers)
    return _run_sweep(spec, out, charts, workers, scheduler, resume, progress, batch)


def _resolve_spec(path, grid, zip, metrics, repeat, name) -> SweepSpec:
    """The sweep of a scene function (with its grid, zip, metrics) or of a sweep file."""
    if callable(path):
        return sweep_function(path, grid=grid, zip=zip, metrics=metrics, repeat=repeat, name=name)
    if grid is not None or zip is not None or metrics is not None:
        raise SweepError("sweep: grid, zip and metrics go with a scene function; a sweep file has its own")
    return load_sweep(path)


def _prepare_output(spec: SweepSpec, out, plots, workers):
    """(out, charts, workers): the output folder (made, with ``runs/``), the parsed charts and the worker count."""
    from . import table
    from .charts import parse_plot

    out = Path(out) if out is not None else Path("out") / spec.name
    try:
        charts = [parse_plot(p, table.columns(spec)) for p in plots]
    except ValueError as e:
        raise SweepError(str(e)) from None
    workers = workers or os.cpu_count() or 1
    if workers < 1:
        raise SweepError(f"--workers: must be at least 1, got {workers}")
    try:
        (out / "runs").mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise SweepError(f"{out}: cannot write the output folder ({e.strerror or e})") from None
    return out, charts, workers


def _run_sweep(spec: SweepSpec, out: Path, charts, workers, scheduler, resume, progress, batch=True):
    """Run the runs not already complete (with ``resume``), then write the table and draw the charts."""
    from .execute import completed_row, task_for

    start = time.perf_counter()
    tasks = {run.id: task_for(spec, run, out) for run in spec.runs}
    rows = {}
    if resume:
        rows = {k: row for k, t in tasks.items() if (row := completed_row(t)) is not None}
    skipped = len(rows)
    todo = [t for k, t in tasks.items() if k not in rows]
    bar = _RunBar(len(tasks), skipped) if progress else None
    interrupted = _run_tasks(todo, tasks, rows, workers, scheduler, bar, batch)
    if bar is not None:
        bar.close()
    return _write_results(spec, rows, out, charts, skipped, start, interrupted)


def _run_tasks(todo, tasks, rows, workers, scheduler, bar, batch=True) -> bool:
    """Run ``todo``, putting each row in ``rows`` as it comes; True when interrupted (Ctrl-C or SIGTERM).

    After an interrupt the rows of runs that finished but were not yet collected are read from their
    ``row.json``.
    """
    from .execute import executor

    with _TermAsInterrupt():
        try:
            for row in executor(workers, scheduler, batch)(todo):
                rows[row["run"]] = row
                if bar is not None:
                    bar.update(row)
        except KeyboardInterrupt:
            for k, t in tasks.items():
                if k not in rows and (Path(t["out"]) / "row.json").exists():
                    rows[k] = json.loads((Path(t["out"]) / "row.json").read_text())
            return True
    return False


def _write_results(spec: SweepSpec, rows, out: Path, charts, skipped, start, interrupted):
    """Write ``results.csv`` / ``results.parquet`` (also when interrupted, then re-raise) and draw the charts."""
    from . import table
    from .charts import plot

    df = table.frame(spec, rows)
    table.write(df, out)
    df.attrs.update(skipped=skipped, wall_s=time.perf_counter() - start, out=str(out))
    if interrupted:
        raise KeyboardInterrupt
    for chart in charts:
        plot(df, chart, chart.path(out), metrics=spec.metrics)
    return df


class _RunBar:
    """The run's progress bar, counting runs (and those not ok) instead of simulated time.

    The ETA is the runs left at the pace of the runs that finished after the first ones (the first
    completions carry every worker's start-up: the imports, Taichi's start and, the first time, the
    compilation; a 23 s sweep's first ETA read 336 s when it scaled them): unknown ("?") until runs have
    finished over at least ETA_AFTER seconds since then."""

    #: seconds of completions after the first before the pace is trusted
    ETA_AFTER = 1.0

    def __init__(self, total: int, skipped: int, clock=time.perf_counter):
        from ..progress import Progress

        self.total, self.done, self.new, self.bad = total, skipped, 0, 0
        self.progress = Progress(after=0.0)
        self.clock = clock
        self.first = None  # (time, runs done) at the first completion

    def eta(self):
        """Seconds left at the pace since the first completion, or None while that pace is not known."""
        now = self.clock()
        if self.first is None:
            self.first = (now, self.done)
            return None
        t0, done0 = self.first
        if now - t0 < self.ETA_AFTER or self.done <= done0:
            return None
        return (self.total - self.done) * (now - t0) / (self.done - done0)

    def update(self, row: dict) -> None:
        self.done += 1
        self.new += 1
        self.bad += row["status"] != "ok"
        what = f"{self.done}/{self.total} runs" + (f", {self.bad} not ok" if self.bad else "")
        self.progress.show(self.done / self.total, what, self.new, "runs", eta=self.eta())

    def close(self) -> None:
        self.progress.close()


class _TermAsInterrupt:
    """SIGTERM raises KeyboardInterrupt in the main thread, so a terminated sweep stops like Ctrl-C."""

    def __enter__(self):
        try:
            self._old = signal.signal(signal.SIGTERM, self._raise)
        except ValueError:  # not the main thread
            self._old = None
        return self

    @staticmethod
    def _raise(signum, frame):
        raise KeyboardInterrupt

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGTERM, self._old)
