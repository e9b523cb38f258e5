"""Everything one run writes into its output folder.

``<scene>.pvd`` + ``frames/*.vtu`` (see :mod:`softbody.io.pvd`; point data ``velocity``,
``stretch``, the mean strain l / l0 - 1 of the springs at each node, in a scene with
colliders ``penetration``, how deep each node is in them at the frame, and where springs yield
``plastic_set``, the mean permanent strain L / L0 - 1 of their rest lengths at each node),
``probes.csv`` (t, probe, x, y, z, vx, vy, vz), ``energy.csv`` (t, kinetic, gravity, elastic,
contact, dissipated; J; and ``broken``, the count of broken springs, in a scene whose springs tear),
``summary.json`` and, with rigid bodies, their surfaces in the ``.pvd`` and
``rigids.csv`` (t, name, x, y, z, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz).

Springs that tear or yield (:mod:`softbody.kernels.damage`): ``stretch`` is taken against the
current rest lengths over the springs still whole, and a cell that has lost an edge (any spring
between two of its nodes broke) is left out of the frame (:class:`TornCells`), so every frame is
a valid mesh of what still holds together.
"""
import csv
import io
from pathlib import Path
from typing import Optional

import numpy as np

from ..colliders import surface, world_surface
from ..model import Model
from .pvd import PvdSeries, write_vtu
from .tables import CsvTable, write_json

#: a probes.csv row: t, the probe's name (as csv writes it), x, y, z, vx, vy, vz, each to 17 digits
_PROBE_ROW = "%.17g,%s" + ",%.17g" * 6 + "\r\n"
ENERGY_COLUMNS = ("kinetic", "gravity", "elastic", "contact", "dissipated")
RIGID_COLUMNS = ("t", "name", "x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "wx", "wy", "wz")


def picture_keys(scene, model) -> dict:
    """What ``softbody render`` reads from a run's summary.json: the gravity (the picture's up is against it)
    and the colours the scene gives its bodies, colliders and rigid bodies."""
    return {"gravity": [float(g) for g in model.gravity], "colors": scene.colors()}


class RunWriter:
    """The output folder of one run; ``resume`` (a :meth:`state`) continues a stopped run's folder."""

    def __init__(self, out_dir: Path, scene_name: str, model: Model, resume: Optional[dict] = None, rigid=None,
                 damage=None, pvd_every_frame: bool = True):
        self.out = Path(out_dir)
        #: rewrite the .pvd after every frame (so a run stopped any time lists what it wrote); False writes it
        #: once, on :meth:`close`, the same file (a batch of sweep runs, each run again should it not finish)
        self.pvd_every_frame = pvd_every_frame
        self.model = model
        #: the springs' damage state (softbody.kernels.damage.Damage) or None: read at every frame
        self.damage = damage
        self.torn = TornCells(model) if damage is not None and damage.tears else None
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
        columns = ("t",) + ENERGY_COLUMNS + (("broken",) if self.torn is not None else ())
        self.energy = CsvTable(self.out / "energy.csv", columns, resume and resume["energy_bytes"])
        span = np.ptp(model.node_x, axis=0).max() if model.n_nodes else 1.0
        self.plane_extent = max(2.0 * float(span), 1.0)
        self.stretchy = model.spring_rest > 0  # bending's zero-rest-length springs have no strain
        self.node_springs = np.bincount(model.spring_ij[self.stretchy].ravel(), minlength=model.n_nodes)
        self.static_files = {}
        self._probe_names = {}
        #: colliders written every frame: those that move (fixed at the start, whatever a script does later)
        self.moving = {c.name for c in model.colliders if c.moving}
        for c in model.colliders:
            if c.name not in self.moving:
                name = f"frames/{c.name}.vtu"
                pts, tris = world_surface(c, self.plane_extent, 0.0)
                write_vtu(self.out / name, pts, {"triangle": tris})
                self.static_files[c.name] = name
        self._mark_good()

    def frame(self, index: int, t: float, x: np.ndarray, v: np.ndarray, energy: np.ndarray) -> None:
        """Write one complete frame, then list it in the .pvd.

        Should a write fail (a full disk), :meth:`abort` takes the folder back to the last
        complete frame and hands back what that frame was to add.
        """
        self.failed = {"frame": index, "probes": self.probes.buffered(),
                       "rigids": self.rigids.buffered() if self.rigids is not None else ""}
        new = self._new = []  # the files of this frame written so far
        broken = self.damage.broken() if self.torn is not None else None
        stretch = self.stretch(x, broken)
        set_ = self.plastic_set() if self.damage is not None and self.damage.yields else None
        depth = self.penetration(x, t) if self.model.colliders else None
        for b, body in enumerate(self.model.bodies):
            sl = slice(self.model.body_offset[b], self.model.body_offset[b + 1])
            new.append(f"frames/{body.name}_{index:05d}.vtu")
            out = body.user_order  # the user's node numbering (that of body.cells)
            data = {"velocity": out(v[sl]), "stretch": out(stretch[sl])}
            if depth is not None:
                data["penetration"] = out(depth[sl])
            if set_ is not None:
                data["plastic_set"] = out(set_[sl])
            cells = body.cells if broken is None else self.torn.cells(b, broken)
            write_vtu(self.out / new[-1], out(x[sl]), cells, data)
        for c in self.model.colliders:
            if c.name in self.moving:
                new.append(f"frames/{c.name}_{index:05d}.vtu")
                pts, tris = world_surface(c, self.plane_extent, t)
                write_vtu(self.out / new[-1], pts, {"triangle": tris})
        if self.rigids is not None:
            x = self.rigid.state()[0]
            for b, (body, R) in enumerate(zip(self.rigid.bodies, self.rigid.rotations())):
                new.append(f"frames/{body.name}_{index:05d}.vtu")
                pts, tris = surface(body, 0.0)
                write_vtu(self.out / new[-1], pts @ R.T + x[b], {"triangle": tris})
        for part, (name, label) in enumerate(self._parts(index)):
            self.pvd.add(t, part, name, label)
        self.energy.rows([[f"{t:.9g}"] + [f"{e:.9g}" for e in energy] + ([] if broken is None else [int(broken.sum())])])
        for table in self._tables():
            table.flush()
        if self.pvd_every_frame:
            self.pvd.write()
        self._mark_good()

    def _parts(self, index: int):
        """(file, label) of every part of frame ``index``, in .pvd order: bodies, colliders, rigid bodies."""
        parts = [(f"frames/{body.name}_{index:05d}.vtu", body.name) for body in self.model.bodies]
        parts += [(f"frames/{c.name}_{index:05d}.vtu" if c.name in self.moving else self.static_files[c.name], c.name)
                  for c in self.model.colliders]
        if self.rigids is not None:
            parts += [(f"frames/{body.name}_{index:05d}.vtu", body.name) for body in self.rigid.bodies]
        return parts

    def _tables(self):
        return [t for t in (self.rigids, self.energy, self.probes) if t is not None]

    def _mark_good(self) -> None:
        """Remember the folder as it is now, after a complete frame: what :meth:`state` and :meth:`abort` go back to."""
        self.failed, self._new = None, []
        self._good = {"entries": len(self.pvd.entries), "probes_bytes": self.probes.size(),
                      "energy_bytes": self.energy.size()}
        if self.rigids is not None:
            self._good["rigids_bytes"] = self.rigids.size()

    def abort(self) -> Optional[dict]:
        """After a failed write: delete the files of the frame that failed, cut the tables back to the last
        complete frame and close them.  Returns what that frame was to add (``frame``: its index, and the
        probe and rigid rows recorded before it, as text), or None when no frame was being written."""
        failed = self.failed
        if failed is not None:
            for name in self._new:
                (self.out / name).unlink(missing_ok=True)
        del self.pvd.entries[self._good["entries"]:]
        for name, table in (("probes", self.probes), ("energy", self.energy), ("rigids", self.rigids)):
            if table is not None:
                table.abandon(self._good[f"{name}_bytes"])
        self.failed, self._new = None, []
        return failed

    def pending(self, failed: dict) -> None:
        """Add the rows a frame that failed in an earlier run had recorded (a resumed run, before it writes that frame)."""
        self.probes.text(failed["probes"])
        if self.rigids is not None:
            self.rigids.text(failed["rigids"])

    def stretch(self, x: np.ndarray, broken: Optional[np.ndarray] = None) -> np.ndarray:
        """Per node, the mean strain l / l0 - 1 of its springs (0 for a node without springs); with
        damage, against the rest lengths now, over the springs not ``broken``."""
        model, keep, count = self.model, self.stretchy, self.node_springs
        rest = model.spring_rest if self.damage is None else self.damage.rest()
        if broken is not None:
            keep = keep & ~broken
            count = np.bincount(model.spring_ij[keep].ravel(), minlength=model.n_nodes)
        ij, rest = model.spring_ij[keep], rest[keep]
        strain = np.linalg.norm(x[ij[:, 0]] - x[ij[:, 1]], axis=1) / rest - 1.0
        total = np.bincount(ij.ravel(), weights=np.repeat(strain, 2), minlength=model.n_nodes)
        return total / np.maximum(count, 1)

    def plastic_set(self) -> np.ndarray:
        """Per node, the mean permanent strain L / L0 - 1 of its springs' rest lengths (0 where nothing yielded)."""
        model = self.model
        ij, keep = model.spring_ij[self.stretchy], self.stretchy
        strain = self.damage.rest()[keep] / model.spring_rest[keep] - 1.0
        total = np.bincount(ij.ravel(), weights=np.repeat(strain, 2), minlength=model.n_nodes)
        return total / np.maximum(self.node_springs, 1)

    def penetration(self, x: np.ndarray, t: float) -> np.ndarray:
        """Per node, its depth in the colliders at time ``t``: the largest radius - phi, or 0 outside (m)."""
        depth = np.zeros(len(x))
        for c in self.model.colliders:
            depth = np.maximum(depth, self.model.node_radius - c.signed_distance(x, t))
        return depth

    def state(self) -> dict:
        """What a resumed run needs to go on writing this folder: the .pvd entries and the CSV lengths
        after the last complete frame."""
        good = self._good
        return {"pvd": [list(e) for e in self.pvd.entries[:good["entries"]]],
                **{k: v for k, v in good.items() if k != "entries"}}

    def probe_rows(self, rows) -> None:
        """Rows (t, probe name, state[6])."""
        names, flat = self._probe_names, []
        for t, name, s in rows:
            if name not in names:  # the name as the csv module writes the field (quoted where it must be)
                buf = io.StringIO(newline="")
                csv.writer(buf).writerow([name, ""])
                names[name] = buf.getvalue()[:-3]
            if len(s) != 6:
                raise ValueError(f"probe {name!r}: a sample is x, y, z, vx, vy, vz, got {len(s)} numbers")
            flat.append(t)
            flat.append(names[name])
            flat.extend(s.tolist() if isinstance(s, np.ndarray) else s)
        # one %-format of all the rows: the text csv.writer makes of [f"{t:.17g}", name, f"{q:.17g}", ...] a row,
        # twice as fast as csv.writer with one format a row, and a quarter faster again in one
        self.probes.text((_PROBE_ROW * len(rows)) % tuple(flat))

    def rigid_rows(self, rows) -> None:
        """Rows (t, rigid body name, state[13]: x, q, v, w)."""
        self.rigids.rows([[f"{t:.17g}", name] + [f"{q:.17g}" for q in s] for t, name, s in rows])

    def close(self, summary: dict) -> None:
        if self.rigids is not None:
            self.rigids.close()
        self.probes.close()
        self.energy.close()
        if not self.pvd_every_frame:
            self.pvd.write()
        write_json(self.out / "summary.json", summary)


class TornCells:
    """Which output cells of each body a broken spring takes out: those with the spring's two nodes.

    Built once: per body and cell type, the pairs (cell, spring) of every spring joining two nodes
    of a cell (its edges, face and body diagonals); a frame then keeps the cells none of whose
    springs broke.  A cell type left with no cells is dropped from the frame; a body left with no
    cells at all is written as vertices.
    """

    def __init__(self, model: Model):
        self.model = model
        self.pairs = [self._pairs(b) for b in range(len(model.bodies))]

    def _pairs(self, b: int) -> dict:
        model, body = self.model, self.model.bodies[b]
        o, n = int(model.body_offset[b]), body.n_nodes
        lo, hi = model.body_offset[b], model.body_offset[b + 1]
        mine = np.flatnonzero(((model.spring_ij >= lo) & (model.spring_ij < hi)).all(axis=1))
        key = (model.spring_ij[mine, 0] - o) * n + (model.spring_ij[mine, 1] - o)
        order = np.argsort(key, kind="stable")
        key, mine = key[order], mine[order]
        out = {}
        for kind, conn in body.cells.items():
            local = conn if body.order is None else body.rank[conn]  # simulation numbering
            a, c = np.triu_indices(local.shape[1], 1)
            u, w = np.minimum(local[:, a], local[:, c]).ravel(), np.maximum(local[:, a], local[:, c]).ravel()
            q = u * n + w
            at = np.clip(np.searchsorted(key, q), 0, max(len(key) - 1, 0))
            hit = (key[at] == q) if len(key) else np.zeros(len(q), bool)
            cell = np.repeat(np.arange(len(local)), len(a))
            out[kind] = (cell[hit], mine[at[hit]])
        return out

    def cells(self, b: int, broken: np.ndarray) -> dict:
        """Body ``b``'s cells (user numbering) without those that lost a spring (``broken``: (s,) bool)."""
        body, out = self.model.bodies[b], {}
        for kind, conn in body.cells.items():
            cell, spring = self.pairs[b][kind]
            dead = np.zeros(len(conn), bool)
            dead[cell[broken[spring]]] = True
            if not dead.all():
                out[kind] = conn[~dead]
        if body.cells and not out:  # every cell torn: the nodes as vertices (a VTU needs a cell to be read)
            out["vertex"] = np.arange(body.n_nodes)[:, None]
        return out
