"""Checkpoints: everything a run needs to go on as if it had never stopped.

``OUT/checkpoint.npz`` holds the simulation's arrays (:meth:`Simulation.snapshot`: node x and v
of every state slot in the run's precision, the integrator's carried fields, node_pen_max,
node_dissipated, the springs' damage state where they tear or yield (``damage/spring_k``, ``_c``,
``_rest``, ``_broken``, ``_lost``), the rigid bodies' x, q, v, w and contact counters, step and
frame counters)
and, under ``meta``, a JSON text with the writer's state (the ``.pvd`` entries so far, the byte
lengths of ``probes.csv``, ``energy.csv`` and ``rigids.csv``), the time step and a fingerprint
of the scene.  ``OUT/checkpoint.json`` is a readable copy of that text.  The ``.npz`` is written
to a temporary name and renamed, so a crash leaves the previous checkpoint whole; resuming reads
only the ``.npz``.
"""
from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path
from typing import Dict, Tuple

import numpy as np

from ..errors import SceneError
from .atomic import write_atomic
from .tables import write_json

NPZ, JSON = "checkpoint.npz", "checkpoint.json"
#: bumped whenever the contents change meaning; an older checkpoint is refused
FORMAT = 1


class CheckpointError(SceneError):
    """A checkpoint that is missing, damaged or from another scene: one line, exit 2."""


def save(out_dir: Path, arrays: Dict[str, np.ndarray], meta: dict) -> int:
    """Write ``arrays`` and ``meta`` to ``out_dir/checkpoint.npz`` atomically; returns its size in bytes."""
    out_dir = Path(out_dir)
    meta = {"format": FORMAT, **meta}
    text = json.dumps(meta, sort_keys=True)

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:  # a file object: np.savez would append ".npz" to a name
            np.savez(fh, meta=np.frombuffer(text.encode(), dtype=np.uint8), **arrays)

    write_atomic(out_dir / NPZ, write)
    try:
        write_json(out_dir / JSON, meta)
    except OSError:  # a full disk: the .npz is what a resume reads; no stale readable copy beside it
        (out_dir / JSON).unlink(missing_ok=True)
    return (out_dir / NPZ).stat().st_size


def load(out_dir: Path, fingerprint: str) -> Tuple[Dict[str, np.ndarray], dict]:
    """(arrays, meta) of the checkpoint in ``out_dir``, checked against the scene's ``fingerprint`` (Settings).

    Raises
    ------
    CheckpointError
        No checkpoint, an unreadable one, another format version, or one written for another scene.
    """
    path = Path(out_dir) / NPZ
    if not path.is_file():
        raise CheckpointError(f"{path}: no checkpoint to resume from (write one with --checkpoint-every SECONDS, "
                              "or stop a run with Ctrl-C or SIGTERM)")
    if not zipfile.is_zipfile(path):
        raise CheckpointError(f"{path}: damaged checkpoint (not an .npz archive); run without --resume to start over")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(arrays.pop("meta").tobytes().decode())
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, UnicodeDecodeError) as e:
        raise CheckpointError(f"{path}: damaged checkpoint ({' '.join(str(e).split()) or type(e).__name__})") from None
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"{path}: checkpoint format {meta.get('format')!r}, this softbody reads {FORMAT}")
    if meta.get("scene") != fingerprint:
        raise CheckpointError(f"{path}: written for another version of the scene (only simulation.duration may "
                              "change between a run and its resume); run without --resume to start over")
    out = Path(out_dir)
    for name in ("probes", "energy", "rigids"):
        if f"{name}_bytes" not in meta["writer"]:  # rigids.csv: only with rigid bodies
            continue
        table = out / f"{name}.csv"
        if not table.is_file() or table.stat().st_size < meta["writer"][f"{name}_bytes"]:
            raise CheckpointError(f"{table}: missing or shorter than the checkpoint records; cannot resume")
    missing = [e[2] for e in meta["writer"]["pvd"] if not (out / e[2]).is_file()]
    if missing:
        raise CheckpointError(f"{out / missing[0]}: listed frame missing ({len(missing)} in all); cannot resume")
    return arrays, meta


class Checkpointer:
    """Called after every frame: writes a checkpoint once simulated time reaches the next multiple of ``every``.

    Parameters
    ----------
    sim : Simulation
        The running simulation (its :meth:`~softbody.simulation.Simulation.snapshot`).
    writer : RunWriter
        The run's output folder (its :meth:`~softbody.io.writer.RunWriter.state`).
    every : float or None
        Simulated seconds between checkpoints; None writes only when :meth:`write` is called.
    """

    def __init__(self, sim, writer, every=None):
        self.sim, self.writer, self.every = sim, writer, every
        self.next = (math.floor(self.t / every + 1e-9) + 1) * every if every else math.inf
        #: checkpoints written, the size of the latest (bytes) and its simulated time (s)
        self.written = self.bytes = 0
        self.last_t = 0.0

    @property
    def t(self) -> float:
        return self.sim.steps_done * self.sim.timing.dt

    def __call__(self) -> None:
        if self.t >= self.next * (1 - 1e-9):
            self.write()
            self.next = (math.floor(self.t / self.every + 1e-9) + 1) * self.every

    def write(self, pending=None) -> None:
        """Write a checkpoint of the state after the last complete frame.

        ``pending`` (what :meth:`~softbody.io.writer.RunWriter.abort` returned): the state is that of
        the frame a full disk stopped; a resumed run writes that frame (and the rows before it) first.
        """
        sim = self.sim
        meta = {"scene": sim.model.settings.fingerprint, "dt": sim.timing.dt, "step": sim.steps_done, "frame": sim.frame,
                "t": self.t, "writer": self.writer.state()}
        if pending is not None:
            meta["pending"] = pending
        self.bytes = save(self.writer.out, sim.snapshot(), meta)
        self.written += 1
        self.last_t = self.t
