"""Run a scene end to end: load, simulate, write the output folder, report.

Used by ``softbody run`` and by scripts (``softbody.run``).  SIGINT/SIGTERM stop the run after
the current frame, leaving every written frame listed in a valid ``.pvd`` (exit 130).
"""
from __future__ import annotations

import math
import signal
from pathlib import Path
from typing import Iterable, Optional, Union

from .progress import Progress
from .scene import SceneError, SceneSpec, load_scene

EXIT = {"ok": 0, "diverged": 3, "interrupted": 130}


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


def run(scene: Union[str, Path, SceneSpec], out: Optional[Union[str, Path]] = None, overrides: Iterable[str] = (),
        quiet: bool = True, arch: str = "cpu", render=None, checkpoint_every: Optional[float] = None,
        resume: bool = False):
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
    from .io import checkpoint
    from .io.writer import RunWriter
    from .simulation import Simulation

    spec = scene if isinstance(scene, SceneSpec) else load_scene(scene, overrides)
    out_dir = Path(out) if out is not None else default_out_dir(spec)
    if checkpoint_every is not None and not (checkpoint_every > 0 and math.isfinite(checkpoint_every)):
        raise SceneError(f"--checkpoint-every: must be a positive number of simulated seconds, got {checkpoint_every}")
    sim = Simulation(spec, arch=arch, fresh_runtime=True)
    meta = None
    if resume:
        arrays, meta = checkpoint.load(out_dir, sim.model.settings.fingerprint)
        if meta["dt"] != sim.timing.dt:
            raise checkpoint.CheckpointError(f"{out_dir / checkpoint.NPZ}: written with dt = {meta['dt']:.6g} s, "
                                             f"this run has dt = {sim.timing.dt:.6g} s; run without --resume")
        sim.load_snapshot(arrays)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        writer = RunWriter(out_dir, spec.name, sim.model, meta["writer"] if meta else None, rigid=sim.rigid)
    except OSError as e:
        raise SceneError(f"{out_dir}: cannot write the output folder ({e.strerror or e})") from None
    saver = checkpoint.Checkpointer(sim, writer, checkpoint_every)
    progress = None if quiet else Progress()
    try:
        with _StopFlag() as stop:  # a signal during the final checkpoint waits for it too
            result = sim.run(observer=writer, progress=progress, should_stop=stop, checkpoint=saver)
            if result.status == "interrupted":
                saver.write()
                result.message += f"; checkpoint at t = {saver.t:.6g} s: continue with --resume"
        if progress is not None:
            progress.close()
        result.summary.update(out_dir=str(out_dir), pvd=str(writer.pvd.path), checkpoints=saver.written,
                              checkpoint_bytes=saver.bytes, resumed_from_step=meta["step"] if meta else 0,
                              gravity=[float(g) for g in sim.model.gravity])  # the renderer's up
        writer.close(result.summary)
    except OSError as e:
        frames = len({entry[0] for entry in writer.pvd.entries})
        raise SceneError(f"{out_dir}: cannot write the output ({e.strerror or e}); {writer.pvd.path.name} lists "
                         f"the {frames} frames completed before") from None
    if render is not None and writer.pvd.entries:
        from .render import render as render_frames
        render_frames(writer.pvd.path, png_dir=out_dir / "png", movie=out_dir / f"{spec.name}.mp4", options=render,
                      progress=not quiet)
    return result
