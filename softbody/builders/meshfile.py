"""Mesh files -> clean NumPy meshes for ``mesh`` bodies and ``softbody info``.

Files are read through meshio (OBJ, STL, PLY, OFF, VTK, VTU, Gmsh MSH and the rest of its
formats); a legacy ``.vtk`` that meshio cannot parse (meshio 5.3 fails on ``vtktypeint64``
arrays, for one) is read through pyvista instead.  Cleaning then

- welds vertices with identical coordinates (exactly: no tolerance, so nothing else moves),
- keeps tetrahedra and hexahedra (a *solid*) or, where there are none, triangles and quads
  (a *shell*); vertex and line cells, and a solid's surface cells, are ignored and counted,
- drops degenerate cells (a repeated vertex, or area / volume below 1e-10 of the mesh's size)
  and vertices no kept cell uses, and counts edges shared by more than two faces
  (non-manifold) and by one (the boundary of an open surface).

A file that cannot give a simulatable mesh is a :class:`MeshError` naming the file and the
problem.  Nothing here imports Taichi.
"""
from __future__ import annotations

import contextlib
import io
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict

import numpy as np

from ..errors import SceneError

SURFACE = ("triangle", "quad")
VOLUME = ("tetra", "hexahedron")
IGNORED = ("vertex", "line")
#: relative size below which a cell counts as degenerate (area / L^2, volume / L^3; L the bbox diagonal)
DEGENERATE = 1e-10
#: largest vertex coordinate accepted (file units): beyond it spring lengths lose all precision in f32
MAX_COORDINATE = 1e6


class MeshError(SceneError):
    """A mesh file that cannot be simulated: ``file: problem`` on one line."""


@dataclass
class MeshReport:
    """What a file held and what cleaning did to it (counts)."""

    file: Path
    reader: str
    points_read: int
    cells_read: Dict[str, int]
    welded: int = 0
    unused: int = 0
    degenerate: Dict[str, int] = field(default_factory=dict)
    ignored: Dict[str, int] = field(default_factory=dict)
    non_manifold_edges: int = 0
    boundary_edges: int = 0

    def warnings(self):
        """One line per problem worth telling a user about (degenerate cells, non-manifold edges)."""
        lines = [f"{self.file}: dropped {n} degenerate {t} cells (zero {'area' if t in SURFACE else 'volume'})"
                 for t, n in self.degenerate.items() if n]
        if self.non_manifold_edges:
            lines.append(f"{self.file}: {self.non_manifold_edges} non-manifold edges (shared by more than two faces)")
        return lines


@dataclass
class Mesh:
    """A clean mesh: ``points`` (n, 3) float64, ``cells`` type -> (c, nv) int64, ``kind`` shell/solid."""

    points: np.ndarray
    cells: Dict[str, np.ndarray]
    kind: str
    report: MeshReport

    def triangles(self) -> np.ndarray:
        """The shell's faces as triangles (see :func:`surface_triangles`)."""
        return surface_triangles(self.cells)


def surface_triangles(cells: Dict[str, np.ndarray]) -> np.ndarray:
    """(t, 3) int64: the ``triangle`` cells, then each ``quad`` split along its 0-2 diagonal (its two
    halves one after the other); empty when there are no faces."""
    tris = [np.asarray(cells.get("triangle", np.zeros((0, 3), np.int64)), dtype=np.int64).reshape(-1, 3)]
    q = cells.get("quad")
    if q is not None:
        tris.append(np.stack([q[:, [0, 1, 2]], q[:, [0, 2, 3]]], axis=1).reshape(-1, 3))
    return np.concatenate(tris)


def load_mesh(path) -> Mesh:
    """Read and clean a mesh file; see the module docstring for what cleaning does."""
    path = Path(path)
    points, cells, reader = read_cells(path)
    report = MeshReport(file=path, reader=reader, points_read=len(points),
                        cells_read={t: len(c) for t, c in cells.items()})
    if not len(points):
        raise MeshError(f"{path}: holds no points")
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise MeshError(f"{path}: {int(bad.sum())} vertices have non-finite coordinates (NaN or Inf), "
                        f"the first is vertex {int(np.flatnonzero(bad)[0])}")
    huge = np.abs(points).max(axis=1) > MAX_COORDINATE
    if huge.any():
        i = int(np.flatnonzero(huge)[0])
        raise MeshError(f"{path}: {int(huge.sum())} vertices lie beyond |x| = {MAX_COORDINATE:g} (file units), the "
                        f"first is vertex {i} at {points[i].tolist()}; scale the file down")
    for t, c in cells.items():
        out = (c < 0) | (c >= len(points))
        if out.any():
            row = int(np.flatnonzero(out.any(axis=1))[0])
            raise MeshError(f"{path}: {t} cell {row} uses vertex index {int(c[out][0])} (0-based), out of range "
                            f"0..{len(points) - 1}")
    unsupported = [t for t in cells if t not in SURFACE + VOLUME + IGNORED]
    if unsupported:
        counts = ", ".join(f"{t} ({len(cells[t])})" for t in unsupported)
        raise MeshError(f"{path}: unsupported cell type {counts}; softbody builds from "
                        f"{', '.join(SURFACE + VOLUME)} cells")
    kind = "solid" if any(t in cells for t in VOLUME) else "shell" if any(t in cells for t in SURFACE) else None
    if kind is None:
        held = ", ".join(f"{t} ({len(c)})" for t, c in cells.items())
        raise MeshError(f"{path}: holds no {', '.join(SURFACE + VOLUME)} cells" + (f", only {held}" if held else ""))
    keep = VOLUME if kind == "solid" else SURFACE
    report.ignored = {t: len(c) for t, c in cells.items() if t not in keep}
    cells = {t: c for t, c in cells.items() if t in keep}

    points, cells, report.welded = weld(points, cells)
    size = float(np.linalg.norm(np.ptp(points, axis=0)))
    for t in list(cells):
        bad = degenerate(points, t, cells[t], size)
        report.degenerate[t] = int(bad.sum())
        cells[t] = cells[t][~bad]
    cells = {t: c for t, c in cells.items() if len(c)}
    if not cells:
        total = sum(report.degenerate.values())
        raise MeshError(f"{path}: all {total} cells are degenerate (zero {'volume' if kind == 'solid' else 'area'})")
    used = np.unique(np.concatenate([c.ravel() for c in cells.values()]))
    report.unused = len(points) - len(used)
    remap = np.full(len(points), -1, np.int64)
    remap[used] = np.arange(len(used))
    points, cells = points[used], {t: remap[c] for t, c in cells.items()}
    mesh = Mesh(points=points, cells=cells, kind=kind, report=report)
    if kind == "shell":
        _, counts = face_edges(mesh.cells)
        report.non_manifold_edges = int((counts > 2).sum())
        report.boundary_edges = int((counts == 1).sum())
    return mesh


def read_cells(path: Path):
    """(points, cells by meshio type name, reader name) of a file, through meshio or pyvista."""
    import meshio

    if not path.exists():
        raise MeshError(f"{path}: file not found")
    if not path.is_file():
        raise MeshError(f"{path}: is not a file")
    if path.stat().st_size == 0:
        raise MeshError(f"{path}: empty file")
    _check_header(path)
    try:
        chatter = io.StringIO()  # meshio prints notes and errors itself; the one-line error is ours
        with warnings.catch_warnings(), contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
            warnings.simplefilter("ignore")
            m = meshio.read(path)
        cells: Dict[str, list] = {}
        for block in m.cells:
            cells.setdefault(block.type, []).append(np.asarray(block.data, dtype=np.int64))
        points = np.asarray(m.points, dtype=np.float64).reshape(len(m.points), -1)
        if points.shape[1] == 2:  # a planar mesh: z = 0
            points = np.pad(points, ((0, 0), (0, 1)))
        return points, {t: np.concatenate(c) for t, c in cells.items()}, "meshio"
    except (Exception, SystemExit) as e:  # meshio raises many kinds on damaged files, and exits on some
        if path.suffix.lower() == ".vtk":
            return _read_pyvista(path)
        raise MeshError(f"{path}: cannot read mesh ({_one_line(e)})") from None


def _check_header(path: Path) -> None:
    """Refuse OFF and PLY files whose header ends early: meshio 5.3 reads them forever (found by fuzzing)."""
    suffix = path.suffix.lower()
    if suffix == ".off":
        rest = path.read_bytes().split(b"\n")[1:]
        if not any(line.strip() and not line.strip().startswith(b"#") for line in rest):
            raise MeshError(f"{path}: truncated OFF file: no line with the vertex, face and edge counts")
    elif suffix == ".ply":
        head = path.read_bytes().split(b"\n")
        if not head[0].strip() == b"ply" or not any(line.strip() == b"end_header" for line in head):
            raise MeshError(f"{path}: truncated or damaged PLY header (no 'ply' line first or no 'end_header')")


def _read_pyvista(path: Path):
    import pyvista as pv
    from vtkmodules.vtkCommonCore import vtkObject

    vtkObject.GlobalWarningDisplayOff()  # VTK's own messages would add lines to the one-line error
    try:
        grid = pv.read(path).cast_to_unstructured_grid()
    except Exception as e:
        raise MeshError(f"{path}: cannot read mesh ({_one_line(e)})") from None
    finally:
        vtkObject.GlobalWarningDisplayOn()
    names = {pv.CellType.VERTEX: "vertex", pv.CellType.LINE: "line", pv.CellType.TRIANGLE: "triangle",
             pv.CellType.QUAD: "quad", pv.CellType.TETRA: "tetra", pv.CellType.HEXAHEDRON: "hexahedron"}
    cells = {names.get(k, pv.CellType(k).name.lower()): np.asarray(c, dtype=np.int64)
             for k, c in grid.cells_dict.items()}
    return np.asarray(grid.points, dtype=np.float64), cells, "pyvista"


def _one_line(e: Exception) -> str:
    text = " ".join(str(e).split())
    return text or type(e).__name__


def weld(points: np.ndarray, cells: Dict[str, np.ndarray]):
    """Merge vertices with identical coordinates, keeping first-occurrence order; returns the count merged."""
    _, first, inverse = np.unique(points, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    new = rank[inverse.ravel()]
    return points[first[order]], {t: new[c] for t, c in cells.items()}, len(points) - len(first)


def degenerate(points: np.ndarray, kind: str, cells: np.ndarray, size: float) -> np.ndarray:
    """Boolean mask of cells with a repeated vertex or (near) zero area / volume."""
    s = np.sort(cells, axis=1)
    repeated = (s[:, 1:] == s[:, :-1]).any(axis=1)
    p = points[cells]
    if kind == "triangle":
        measure = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1) / size ** 2
    elif kind == "quad":
        measure = 0.5 * np.linalg.norm(np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1]), axis=1) / size ** 2
    else:
        tets = [(0, 1, 2, 3)] if kind == "tetra" else [(0, 1, 3, 4), (1, 2, 3, 6), (1, 4, 5, 6), (3, 4, 6, 7), (1, 3, 4, 6)]
        measure = sum(np.abs(np.einsum("ij,ij->i", p[:, b] - p[:, a], np.cross(p[:, c] - p[:, a], p[:, d] - p[:, a])))
                      for a, b, c, d in tets) / 6 / size ** 3
    return repeated | (measure < DEGENERATE)


def face_edges(cells: Dict[str, np.ndarray]):
    """Unique undirected edges of a shell's faces (e, 2) and how many faces share each."""
    edges = [np.stack([c, np.roll(c, -1, axis=1)], axis=2).reshape(-1, 2) for t, c in cells.items() if t in SURFACE]
    edges = np.sort(np.concatenate(edges), axis=1)
    return np.unique(edges, axis=0, return_counts=True)
