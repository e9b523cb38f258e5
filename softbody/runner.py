"""Run a scene end to end: load, simulate, write the output folder, report.

Used by ``softbody run`` and by scripts (``softbody.run``).  SIGINT/SIGTERM stop the run after
the current frame, leaving every written frame listed in a valid ``.pvd`` (exit 130).
"""
from __future__ import annotations

import math
import signal
import time
from pathlib import Path
from typing import Iterable, Optional, Union

from .progress import CompileNotice, Progress
from .scene import SceneError, SceneSpec, load_scene
from .taichi_front import LEDGER

#: exit codes of ``softbody run`` by status; ``disk_full``: the disk, a quota or the file-size limit ran out mid-run
EXIT = {"ok": 0, "diverged": 3, "disk_full": 4, "interrupted": 130}


class _StopFlag:
    """Turns SIGINT/SIGTERM into a flag polled between frames."""

    def __init__(self):
        self.signal: Optional[int] = None
        self._old = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: signals stay as they are
                pass
        return self

    def _handle(self, signum, frame):
        self.signal = signum

    def __call__(self) -> bool:
        return self.signal is not None

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)


def default_out_dir(scene: SceneSpec) -> Path:
    return Path("out") / scene.name


def _open_writer(sim, out_dir: Path, meta):
    """The run's :class:`~softbody.io.writer.RunWriter` (continuing the folder of ``meta``'s checkpoint)."""
    from .io.writer import RunWriter

    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        return RunWriter(out_dir, sim.settings.name, sim.model, meta["writer"] if meta else None, rigid=sim.rigid,
                         damage=sim.solver.damage)
    except OSError as e:
        raise SceneError(f"{out_dir}: cannot write the output folder ({e.strerror or e})") from None


def _simulate(sim, writer, saver, room, progress, meta):
    """Run to the end (or a stop) writing every frame; the frame a full disk stopped comes first on resume."""
    from .io.writer import picture_keys

    if meta is not None and meta.get("pending"):
        writer.pending(meta["pending"])
        sim.write_frame(writer, meta["pending"]["frame"])
        sim.frame = meta["pending"]["frame"]
    start = time.perf_counter()
    with _StopFlag() as stop:  # a signal during the final checkpoint waits for it too
        result = sim.run(observer=writer, progress=progress, should_stop=stop, checkpoint=saver)
        if result.status == "interrupted":
            room.release()
            saver.write()
            result.message += f"; checkpoint at t = {saver.t:.6g} s: continue with --resume"
    if progress is not None:
        progress.close()
    result.summary.update(out_dir=str(writer.out), pvd=str(writer.pvd.path), checkpoints=saver.written,
                          checkpoint_bytes=saver.bytes, resumed_from_step=meta["step"] if meta else 0,
                          **picture_keys(sim.scene, sim.model))
    # the frames, tables and checkpoints: the run's time outside its steps
    result.summary["write_s"] = max(time.perf_counter() - start - result.summary["sim_wall_s"], 0.0)
    writer.close(result.summary)
    return result


def _check_output(sim, out_dir: Path, meta, checkpoint_every, max_output) -> None:
    """Refuse a run whose output will not fit (:func:`softbody.budget.check_output`); warn of one over 1 GB."""
    import warnings

    from . import budget

    est = budget.output_estimate(sim.model, sim.timing, frames_done=meta["frame"] + 1 if meta else 0,
                                 checkpoint=checkpoint_every is not None)
    note = budget.check_output(out_dir, est, sim.settings, max_output)
    if note:
        warnings.warn(note, budget.OutputWarning, stacklevel=3)


def _disk_full(sim, writer, saver, error: OSError, meta, wall: float):
    """The result of a run whose disk, quota or file-size limit ran out: the folder taken back to its last
    complete frame, and a checkpoint (with the frame that failed, written first on resume) where it fits."""
    from .io.writer import picture_keys
    from .simulation import RunResult

    failed = writer.abort()
    frames = len({entry[0] for entry in writer.pvd.entries})
    import errno

    what = {errno.ENOSPC: "the disk is full", errno.EFBIG: "a file reached the file-size limit"}.get(
        error.errno, "the disk quota is used up")
    where = f"{what} ({error.strerror or error})"
    try:
        saver.write(pending=failed if failed is not None and sim.steps_done > 0 else None)
        resume = f"checkpoint at t = {saver.t:.6g} s: free some space, then continue with --resume"
    except OSError:
        (writer.out / ".checkpoint.npz.tmp").unlink(missing_ok=True)
        resume = (f"no room for a checkpoint either; --resume continues from the one at t = {saver.last_t:.6g} s"
                  if saver.written else "no room for a checkpoint either: free some space and run again")
    message = (f"{writer.out}: {where} at t = "
               f"{sim.steps_done * sim.timing.dt:.6g} s; {writer.pvd.path.name} lists the {frames} frames completed "
               f"before; {resume}")
    summary = sim.summary_base()
    summary.update(sim.integrator.stats())
    summary.update(sim.solver.stats())
    if sim.rigid is not None:
        summary.update(sim.rigid.stats())
    steps = sim.steps_done - (meta["step"] if meta else 0)
    summary.update(sim_wall_s=wall, node_steps_per_s=steps * sim.model.n_nodes / wall if wall > 0 else 0.0)
    summary.update(steps=sim.steps_done, frames=frames, status="disk_full", message=message, out_dir=str(writer.out),
                   pvd=str(writer.pvd.path), checkpoints=saver.written, checkpoint_bytes=saver.bytes,
                   resumed_from_step=meta["step"] if meta else 0, **picture_keys(sim.scene, sim.model))
    return RunResult(status="disk_full", message=message, summary=summary, probes=sim.probes, rigids=sim.rigids)


def run(scene: Union[str, Path, SceneSpec], out: Optional[Union[str, Path]] = None, overrides: Iterable[str] = (),
        quiet: bool = True, arch: str = "cpu", render=None, checkpoint_every: Optional[float] = None,
        resume: bool = False, memory_limit: Optional[float] = None, max_output: Optional[float] = None):
    """Run a scene and write its output folder; returns the :class:`~softbody.simulation.RunResult`.

    ``scene`` is a path to a TOML file or a loaded :class:`SceneSpec`; ``overrides`` a list of
    ``"key.path=value"`` strings or a mapping ``{"key.path": value}``; ``out`` defaults to
    ``out/<scene>``.  ``result.summary["out_dir"]`` and ``["pvd"]`` give the paths written.
    ``render`` (a :class:`~softbody.render.RenderOptions`) renders the frames written afterwards,
    whatever the run's status: ``OUT/png/<scene>_<frame>.png`` and ``OUT/<scene>.mp4``.
    ``checkpoint_every`` (simulated seconds) writes ``OUT/checkpoint.npz`` that often, as an
    interrupt always does (:mod:`softbody.io.checkpoint`); ``resume`` continues from it, giving the
    frames and tables of an uninterrupted run.  A folder that cannot be written, at any point, is
    a :class:`SceneError`; the ``.pvd`` then still lists only the frames completed before.
    Before anything is built the scene's memory estimate is checked against the memory available
    (or ``memory_limit``, bytes), and once the timing is known its output against the free space
    of ``out`` (or ``max_output``): either refused is a :class:`~softbody.budget.BudgetError`
    (:mod:`softbody.budget`).  A disk, quota or file-size limit that runs out mid-run stops it
    with status ``disk_full``: the frames before stay listed, a checkpoint is written where it
    fits, and ``resume`` continues once there is room.
    Unless another :class:`~softbody.simulation.Simulation` is alive, the run starts from a fresh
    Taichi runtime, as ``softbody run`` in a process of its own does: Taichi fields made before
    in this process are freed, and kernels compiled before for a scene of the same structure are
    loaded from Taichi's offline cache instead of compiled again.

    Examples
    --------
    >>> import softbody
    >>> result = softbody.run("examples/hanging_rope.toml", out="out/rope")
    >>> result.summary["status"]
    'ok'
    """
    from . import budget
    from .io import checkpoint
    from .simulation import Simulation

    spec = scene if isinstance(scene, SceneSpec) else load_scene(scene, overrides)
    out_dir = Path(out) if out is not None else default_out_dir(spec)
    if checkpoint_every is not None and not (checkpoint_every > 0 and math.isfinite(checkpoint_every)):
        raise SceneError(f"--checkpoint-every: must be a positive number of simulated seconds, got {checkpoint_every}")
    budget.ignore_file_size_signal()  # a write past `ulimit -f` raises EFBIG instead of killing the process
    budget.check_memory(spec, memory_limit)
    LEDGER.on_compile = None if quiet else CompileNotice()
    try:
        sim = Simulation(spec, arch=arch, fresh_runtime=True)
    finally:
        LEDGER.on_compile = None
    meta = arrays = None
    if resume:
        arrays, meta = checkpoint.load(out_dir, sim.model.settings.fingerprint)
        if meta["dt"] != sim.timing.dt:
            raise checkpoint.CheckpointError(f"{out_dir / checkpoint.NPZ}: written with dt = {meta['dt']:.6g} s, "
                                             f"this run has dt = {sim.timing.dt:.6g} s; run without --resume")
    _check_output(sim, out_dir, meta, checkpoint_every, max_output)
    if arrays is not None:
        sim.load_snapshot(arrays)
    writer = _open_writer(sim, out_dir, meta)
    saver = checkpoint.Checkpointer(sim, writer, checkpoint_every)
    room = budget.Reserve(out_dir / ".checkpoint.reserve", sum(a.nbytes for a in sim.snapshot().values()) + 65536)
    progress = None if quiet else Progress()
    start = time.perf_counter()
    try:
        result = _simulate(sim, writer, saver, room, progress, meta)
    except OSError as e:
        if progress is not None:
            progress.close()
        if not budget.is_full(e):
            frames = len({entry[0] for entry in writer.pvd.entries})
            raise SceneError(f"{out_dir}: cannot write the output ({e.strerror or e}); {writer.pvd.path.name} lists "
                             f"the {frames} frames completed before") from None
        room.release()
        result = _disk_full(sim, writer, saver, e, meta, time.perf_counter() - start)
    finally:
        room.release()
    if render is not None and writer.pvd.entries:
        from .render import render as render_frames
        render_frames(writer.pvd.path, png_dir=out_dir / "png", movie=out_dir / f"{spec.name}.mp4", options=render,
                      progress=not quiet)
    return result
