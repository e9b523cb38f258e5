"""VTK time series: one ``.vtu`` per body (and moving collider) per frame, indexed by a ``.pvd``.

Layout under the output folder::

    <scene>.pvd                    the collection ParaView and ``pyvista.read`` open
    frames/<body>_<frame>.vtu      points, cells (springs as lines, cloth as triangles,
                                   blocks as hexahedra), point data ``velocity``,
                                   ``stretch``, with colliders ``penetration`` and
                                   with yielding springs ``plastic_set``
                                   (:data:`POINT_DATA_UNITS`)
    frames/<collider>[_<frame>].vtu  collider surfaces (static ones written once)

Every file is written to a temporary name and renamed, and the ``.pvd`` is rewritten after
each complete frame, so it only ever lists frames whose files are all on disk (the copies of a
batched sweep write theirs once, at the end: a run that does not finish is run again).
"""
from pathlib import Path
from typing import Dict, List, Tuple
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

from .atomic import write_atomic
from .vtu import vtu_pieces

#: unit of each point array the body frames carry (the renderer titles its scalar bar with it)
POINT_DATA_UNITS = {"velocity": "m/s", "stretch": "l/l0 - 1", "penetration": "m", "plastic_set": "L/L0 - 1"}


def write_vtu(path: Path, points: np.ndarray, cells: Dict[str, np.ndarray], point_data=None) -> None:
    mesh = meshio.Mesh(np.asarray(points, dtype=np.float64), [(t, c) for t, c in cells.items()],
                       point_data=point_data or {})
    pieces = vtu_pieces(mesh)  # meshio's bytes in a few writes, or None: then meshio writes it
    if pieces is None:
        write_atomic(path, lambda tmp: meshio.write(tmp, mesh, file_format="vtu", binary=True, compression=None))
    else:
        write_atomic(path, lambda tmp: _write_pieces(tmp, pieces))  # a function, like meshio's: no fsync of its own


def _write_pieces(path: Path, pieces) -> None:
    with open(path, "wb") as f:
        f.writelines(pieces)


class PvdSeries:
    """A growing ``.pvd`` collection; ``add`` registers one dataset (a part) at a time."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.entries: List[Tuple[float, int, str, str]] = []
        self._lines: Dict[Tuple[float, int, str, str], str] = {}  # each entry's XML line, made once

    def add(self, t: float, part: int, file: str, name: str) -> None:
        self.entries.append((t, part, file, name))

    def write(self) -> None:
        lines = ['<?xml version="1.0"?>',
                 '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
        for entry in self.entries:
            line = self._lines.get(entry)
            if line is None:
                t, part, file, name = entry
                line = self._lines[entry] = (f'    <DataSet timestep="{t:.9g}" group="" part="{part}" '
                                             f"file={quoteattr(file)} name={quoteattr(name)}/>")
            lines.append(line)
        lines += ["  </Collection>", "</VTKFile>", ""]
        write_atomic(self.path, "\n".join(lines))
