"""Filling many Taichi fields from NumPy arrays with one kernel.

``field.from_numpy`` instantiates Taichi's copy kernel once for every field it fills, and each
instance costs its Python front end and an LLVM compile (~40 ms here with a cold offline cache):
a small model's two dozen fields took about a second of set-up.  :class:`Filler` builds one
kernel for a list of fields; the arrays travel packed into one flat buffer per dtype, so any
number of fields costs one compile and one launch.  The values are those ``from_numpy`` writes,
bit for bit: each array is converted to its field's dtype by NumPy, then copied.
"""
from typing import List, Sequence, Tuple

import numpy as np
import taichi as ti
from taichi.lang.util import to_numpy_type

#: distinct field dtypes one filler takes (f32, f64, i32 in practice)
MAX_DTYPES = 4


class Filler:
    """One kernel that copies arrays into ``fields`` (scalar, vector or matrix fields), in order.

    Build it once for fields filled more than once (a reset); :func:`fill` does a one-off.

    Parameters
    ----------
    fields : sequence of ti.Field / ti.MatrixField
        The destinations; the arrays given to :meth:`__call__` have shape ``field.shape`` plus
        the element shape (``(n,)`` for a vector, ``(n, m)`` for a matrix field), as for
        ``from_numpy``.

    Examples
    --------
    >>> from softbody import runtime
    >>> runtime.ensure("f32")
    >>> a, b = ti.field(ti.f32, shape=3), ti.Vector.field(2, ti.i32, shape=2)
    >>> Filler([a, b])([np.arange(3.0), np.array([[1, 2], [3, 4]])])
    >>> b.to_numpy().tolist()
    [[1, 2], [3, 4]]
    """

    def __init__(self, fields: Sequence):
        self.fields = list(fields)
        self.dtypes = [np.dtype(to_numpy_type(f.dtype)) for f in self.fields]
        self.shapes = [tuple(f.shape) + _element_shape(f) for f in self.fields]
        #: the dtype of each flat buffer (one per distinct field dtype, in first-seen order)
        self.buffers: List[np.dtype] = list(dict.fromkeys(self.dtypes))
        if len(self.buffers) > MAX_DTYPES:
            raise ValueError(f"at most {MAX_DTYPES} field dtypes a filler, got {len(self.buffers)}")
        #: per field: (buffer, offset of its first value); per buffer: its length
        self.offsets: List[Tuple[int, int]] = []
        self.sizes = [0] * MAX_DTYPES
        for dtype, shape in zip(self.dtypes, self.shapes):
            b = self.buffers.index(dtype)
            self.offsets.append((b, self.sizes[b]))
            self.sizes[b] += int(np.prod(shape))
        self._kernel = _make_kernel(_groups(self.fields, self.offsets))

    def __call__(self, arrays: Sequence[np.ndarray]) -> None:
        """Copy ``arrays[k]`` into ``fields[k]`` for every k (one kernel launch)."""
        if len(arrays) != len(self.fields):
            raise ValueError(f"{len(self.fields)} arrays needed, got {len(arrays)}")
        bufs = [np.zeros(max(n, 1), dtype=self.buffers[b] if b < len(self.buffers) else np.int32)
                for b, n in enumerate(self.sizes)]
        for arr, dtype, shape, (b, off) in zip(arrays, self.dtypes, self.shapes, self.offsets):
            arr = np.asarray(arr)
            if arr.shape != shape:
                raise ValueError(f"array of shape {arr.shape} for a field of shape {shape}")
            bufs[b][off:off + arr.size] = arr.astype(dtype, copy=False).ravel()
        self._kernel(*bufs)


def fill(pairs) -> None:
    """Copy each (field, array) of ``pairs`` into its field with one kernel (``field.from_numpy`` for many)."""
    pairs = list(pairs)
    if pairs:
        Filler([f for f, _ in pairs])([a for _, a in pairs])


def _element_shape(fld) -> tuple:
    if isinstance(fld, ti.MatrixField):
        return (fld.n,) if fld.ndim == 1 else (fld.n, fld.m)
    return ()


# The copies: fields of one shape share one loop, each element copied by :func:`_copy_row`.  A loop
# costs the kernel's first launch about 7 ms of machine code even when the kernel comes from
# Taichi's cache (a loop a field made a rigid world's filler 0.36 s), the statements in a loop
# body far less.  Values are read row-major from ``buf[off:]``, as NumPy lays out field.shape +
# element shape.
@ti.func
def _copy_row(fld: ti.template(), buf: ti.template(), off: ti.template(), element: ti.template(), I, lin):
    if ti.static(len(element) == 0):
        fld[I] = buf[off + lin]
    elif ti.static(len(element) == 1):
        for p in ti.static(range(element[0])):
            fld[I][p] = buf[off + lin * element[0] + p]
    else:
        for p, q in ti.static(ti.ndrange(element[0], element[1])):
            fld[I][p, q] = buf[off + (lin * element[0] + p) * element[1] + q]


@ti.func
def _copy_group(shape: ti.template(), members: ti.template(), bufs: ti.template()):
    """Every member (field, buffer index, offset, element shape) of one field shape, in one loop."""
    if ti.static(len(shape) == 0):
        for k in ti.static(range(len(members))):
            members[k][0][None] = bufs[members[k][1]][members[k][2]]
    elif ti.static(len(shape) == 1):
        for i in range(shape[0]):
            for k in ti.static(range(len(members))):
                _copy_row(members[k][0], bufs[members[k][1]], members[k][2], members[k][3], i, i)
    else:
        for I in ti.grouped(ti.ndrange(*shape)):
            lin = 0
            for d in ti.static(range(len(shape))):
                lin = lin * shape[d] + I[d]
            for k in ti.static(range(len(members))):
                _copy_row(members[k][0], bufs[members[k][1]], members[k][2], members[k][3], I, lin)


def _groups(fields, offsets) -> tuple:
    """((shape, members), ...): the fields by shape, in first-seen order; a member is (field, buffer, offset,
    element shape)."""
    groups: dict = {}
    for fld, (b, off) in zip(fields, offsets):
        groups.setdefault(tuple(fld.shape), []).append((fld, b, off, _element_shape(fld)))
    return tuple((shape, tuple(members)) for shape, members in groups.items())


def _make_kernel(groups):
    """The kernel ``copy_all(b0, b1, b2, b3)``: every group of :func:`_groups` from its buffers.

    One serialized task: a parallel loop per shape would cost an LLVM function each, and a copy
    needs no order.
    """

    @ti.kernel
    def copy_all(b0: ti.types.ndarray(), b1: ti.types.ndarray(), b2: ti.types.ndarray(), b3: ti.types.ndarray()):
        ti.loop_config(serialize=True)
        for _ in range(1):
            for g in ti.static(range(len(groups))):
                _copy_group(groups[g][0], groups[g][1], (b0, b1, b2, b3))

    return copy_all
