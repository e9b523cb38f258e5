"""The bytes meshio's VTU writer makes (binary, uncompressed) of a :class:`meshio.Mesh`, as a list of pieces.

meshio (``meshio.vtu._vtu.write``) builds an element tree and writes it to the file a few bytes at a
time; a batch of sweep runs writes thousands of small frames, where that costs more than the numbers.
:func:`vtu_pieces` makes the same bytes (meshio's own type tables and its data preparation, step for
step: cell node order, connectivity, offsets, types, the UInt32 header before each array's base64) for
the meshes this package writes, and None for anything else (compression, polyhedra, cell data, field
data, point or cell sets, 2-D points, a non-ASCII name, a big-endian machine, a meshio other than
KNOWN_MESHIO), which then goes to meshio itself.  tests/test_io_vtu.py holds the two to the same bytes.
"""
from __future__ import annotations

import base64
import sys
from typing import List, Optional

import numpy as np
from meshio import __version__ as MESHIO_VERSION

try:  # meshio's own tables (private modules: another meshio may move them; then meshio writes every file)
    from meshio._common import num_nodes_per_cell
    from meshio._vtk_common import meshio_to_vtk_order, meshio_to_vtk_type
    from meshio.vtu._vtu import numpy_to_vtu_type
except ImportError:  # pragma: no cover
    num_nodes_per_cell = meshio_to_vtk_order = meshio_to_vtk_type = numpy_to_vtu_type = None

#: the meshio versions whose VTU writer this copies (checked byte for byte by tests/test_io_vtu.py)
KNOWN_MESHIO = ("5.3.",)
ENABLED = numpy_to_vtu_type is not None and MESHIO_VERSION.startswith(KNOWN_MESHIO)

_HEAD = ('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">\n'
         f"<!--This file was created by meshio v{MESHIO_VERSION}-->\n<UnstructuredGrid>\n")
_TAIL = "</Piece>\n</UnstructuredGrid>\n</VTKFile>\n"


def _plain(mesh) -> bool:
    """True for the meshes :func:`vtu_pieces` writes as meshio would."""
    if not ENABLED or sys.byteorder != "little" or mesh.point_sets or mesh.cell_sets or mesh.cell_data or mesh.field_data:
        return False
    if mesh.points.ndim != 2 or mesh.points.shape[1] != 3:
        return False
    for block in mesh.cells:
        if block.type.startswith("polyhedron") or block.type not in meshio_to_vtk_type:
            return False
        expected = num_nodes_per_cell.get(block.type)
        if block.data.ndim != 2 or (expected is not None and block.data.shape[1] != expected):
            return False  # meshio's own error
    return True


def _array(name: str, data: np.ndarray) -> Optional[List[bytes]]:
    """meshio's numpy_to_xml_array with its uncompressed text writer, as ASCII bytes."""
    data = data.astype(data.dtype.newbyteorder("="), copy=False)
    vtu_type = numpy_to_vtu_type.get(data.dtype)
    raw = data.tobytes()
    if vtu_type is None or len(raw) >= 2 ** 32 or not name.isascii():
        return None
    comps = f' NumberOfComponents="{data.shape[1]}"' if len(data.shape) == 2 else ""
    head = f'<DataArray type="{vtu_type}" Name="{name}"{comps} format="binary">\n'.encode("ascii")
    return [head, base64.b64encode(np.array(len(raw), dtype=np.uint32).tobytes() + raw), b"\n</DataArray>\n"]


def _cells(mesh) -> list:
    """The ``<Cells>`` arrays (connectivity, offsets, types), as meshio makes them."""
    connectivity = []
    for v in mesh.cells:
        d = v.data
        new_order = meshio_to_vtk_order(v.type)
        if new_order is not None:
            d = d[:, new_order]
        connectivity.append(d.flatten())
    connectivity = np.concatenate(connectivity)
    offsets = [v.data.shape[1] * np.arange(1, v.data.shape[0] + 1, dtype=connectivity.dtype) for v in mesh.cells]
    for k in range(1, len(offsets)):
        offsets[k] += offsets[k - 1][-1]
    types = np.concatenate([np.full(len(block), meshio_to_vtk_type[block.type]) for block in mesh.cells])
    return [("connectivity", connectivity), ("offsets", np.concatenate(offsets)), ("types", types)]


def vtu_pieces(mesh) -> Optional[List[bytes]]:
    """The file meshio.write(path, mesh, file_format="vtu", binary=True, compression=None) writes, as pieces
    to write one after another (never joined: a 300^2 cloth's frame held three copies of itself at once,
    36 MB), or None where this does not know it to be the same (then write with meshio)."""
    if not _plain(mesh):
        return None
    parts = [(_HEAD + f'<Piece NumberOfPoints="{len(mesh.points)}" '
                      f'NumberOfCells="{sum(len(c.data) for c in mesh.cells)}">\n').encode("ascii")]
    sections = [("Points", [("Points", mesh.points)])]
    if len(mesh.cells):
        sections.append(("Cells", _cells(mesh)))
    if mesh.point_data:
        sections.append(("PointData", list(mesh.point_data.items())))
    for section, arrays in sections:
        parts.append(f"<{section}>\n".encode("ascii"))
        for name, data in arrays:
            array = _array(name, np.asarray(data))
            if array is None:
                return None
            parts += array
        parts.append(f"</{section}>\n".encode("ascii"))
    parts.append(_TAIL.encode("ascii"))
    return parts
