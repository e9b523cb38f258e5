"""Everything one run writes into its output folder.

``<scene>.pvd`` + ``frames/*.vtu`` (see :mod:`softbody.io.pvd`; point data ``velocity`` and
``stretch``, the mean strain l / l0 - 1 of the springs at each node), ``probes.csv``
(t, probe, x, y, z, vx, vy, vz), ``energy.csv`` (t, kinetic, gravity, elastic, contact,
dissipated; J), ``summary.json`` and, with rigid bodies, their surfaces in the ``.pvd`` and
``rigids.csv`` (t, name, x, y, z, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz).
"""
from pathlib import Path
from typing import Optional

import numpy as np

from ..colliders import surface, world_surface
from ..model import Model
from .pvd import PvdSeries, write_vtu
from .tables import CsvTable, write_json

ENERGY_COLUMNS = ("kinetic", "gravity", "elastic", "contact", "dissipated")
RIGID_COLUMNS = ("t", "name", "x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "wx", "wy", "wz")


class RunWriter:
    """The output folder of one run; ``resume`` (a :meth:`state`) continues a stopped run's folder."""

    def __init__(self, out_dir: Path, scene_name: str, model: Model, resume: Optional[dict] = None, rigid=None):
        self.out = Path(out_dir)
        self.model = model
        #: the simulation's rigid world (softbody.rigid.world.RigidWorld) or None
        self.rigid = rigid
        self.rigids = None
        if rigid is not None and rigid.bodies:
            self.rigids = CsvTable(self.out / "rigids.csv", RIGID_COLUMNS, resume and resume["rigids_bytes"])
        frames = self.out / "frames"
        frames.mkdir(parents=True, exist_ok=True)
        listed = {Path(e[2]).name for e in resume["pvd"]} if resume else set()
        for old in frames.glob("*.vtu"):  # a previous run's frames would be listed by nobody
            if old.name not in listed:
                old.unlink()
        self.pvd = PvdSeries(self.out / f"{scene_name}.pvd")
        self.pvd.entries = [tuple(e) for e in resume["pvd"]] if resume else []
        self.probes = CsvTable(self.out / "probes.csv", ("t", "probe", "x", "y", "z", "vx", "vy", "vz"),
                               resume and resume["probes_bytes"])
        self.energy = CsvTable(self.out / "energy.csv", ("t",) + ENERGY_COLUMNS, resume and resume["energy_bytes"])
        span = np.ptp(model.node_x, axis=0).max() if model.n_nodes else 1.0
        self.plane_extent = max(2.0 * float(span), 1.0)
        self.stretchy = model.spring_rest > 0  # bending's zero-rest-length springs have no strain
        self.node_springs = np.bincount(model.spring_ij[self.stretchy].ravel(), minlength=model.n_nodes)
        self.static_files = {}
        #: colliders written every frame: those that move (fixed at the start, whatever a script does later)
        self.moving = {c.name for c in model.colliders if c.moving}
        for c in model.colliders:
            if c.name not in self.moving:
                name = f"frames/{c.name}.vtu"
                pts, tris = world_surface(c, self.plane_extent, 0.0)
                write_vtu(self.out / name, pts, {"triangle": tris})
                self.static_files[c.name] = name

    def frame(self, index: int, t: float, x: np.ndarray, v: np.ndarray, energy: np.ndarray) -> None:
        """Write one complete frame, then list it in the .pvd."""
        parts = []
        stretch = self.stretch(x)
        for b, body in enumerate(self.model.bodies):
            sl = slice(self.model.body_offset[b], self.model.body_offset[b + 1])
            name = f"frames/{body.name}_{index:05d}.vtu"
            out = body.user_order  # the user's node numbering (that of body.cells)
            write_vtu(self.out / name, out(x[sl]), body.cells, {"velocity": out(v[sl]), "stretch": out(stretch[sl])})
            parts.append((name, body.name))
        for c in self.model.colliders:
            if c.name in self.moving:
                name = f"frames/{c.name}_{index:05d}.vtu"
                pts, tris = world_surface(c, self.plane_extent, t)
                write_vtu(self.out / name, pts, {"triangle": tris})
            else:
                name = self.static_files[c.name]
            parts.append((name, c.name))
        if self.rigids is not None:
            x = self.rigid.state()[0]
            for b, (body, R) in enumerate(zip(self.rigid.bodies, self.rigid.rotations())):
                name = f"frames/{body.name}_{index:05d}.vtu"
                pts, tris = surface(body, 0.0)
                write_vtu(self.out / name, pts @ R.T + x[b], {"triangle": tris})
                parts.append((name, body.name))
            self.rigids.flush()
        for part, (name, label) in enumerate(parts):
            self.pvd.add(t, part, name, label)
        self.energy.rows([[f"{t:.9g}"] + [f"{e:.9g}" for e in energy]])
        self.energy.flush()
        self.probes.flush()
        self.pvd.write()

    def stretch(self, x: np.ndarray) -> np.ndarray:
        """Per node, the mean strain l / l0 - 1 of its springs (0 for a node without springs)."""
        ij, rest = self.model.spring_ij[self.stretchy], self.model.spring_rest[self.stretchy]
        strain = np.linalg.norm(x[ij[:, 0]] - x[ij[:, 1]], axis=1) / rest - 1.0
        total = np.bincount(ij.ravel(), weights=np.repeat(strain, 2), minlength=self.model.n_nodes)
        return total / np.maximum(self.node_springs, 1)

    def state(self) -> dict:
        """What a resumed run needs to go on writing this folder: the .pvd entries and the CSV lengths."""
        state = {"pvd": [list(e) for e in self.pvd.entries], "probes_bytes": self.probes.size(),
                 "energy_bytes": self.energy.size()}
        if self.rigids is not None:
            state["rigids_bytes"] = self.rigids.size()
        return state

    def probe_rows(self, rows) -> None:
        """Rows (t, probe name, state[6])."""
        self.probes.rows([[f"{t:.17g}", name] + [f"{q:.17g}" for q in s] for t, name, s in rows])

    def rigid_rows(self, rows) -> None:
        """Rows (t, rigid body name, state[13]: x, q, v, w)."""
        self.rigids.rows([[f"{t:.17g}", name] + [f"{q:.17g}" for q in s] for t, name, s in rows])

    def close(self, summary: dict) -> None:
        if self.rigids is not None:
            self.rigids.close()
        self.probes.close()
        self.energy.close()
        write_json(self.out / "summary.json", summary)
