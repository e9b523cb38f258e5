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
        self._kernel = _make_kernel([[_plan(f, off) for f, (bb, off) in zip(self.fields, self.offsets) if bb == b]
                                     for b in range(MAX_DTYPES)])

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


def pad(a, rows: int, axis: int = 0) -> np.ndarray:
    """Array ``a`` with zero rows appended along ``axis`` up to ``rows`` (a bucketed field's shape,
    :func:`softbody.runtime.bucket`)."""
    a = np.asarray(a)
    short = rows - a.shape[axis]
    if short <= 0:
        return a
    shape = list(a.shape)
    shape[axis] = short
    return np.concatenate([a, np.zeros(shape, dtype=a.dtype)], axis=axis)


def fill_padded(pairs) -> None:
    """:func:`fill` of (field, array) pairs, each array padded with zero rows to its field's rows (a bucketed
    field; exact fields and 0-D ones take theirs as they are)."""
    fill([(fld, pad(a, fld.shape[0]) if fld.shape else a) for fld, a in pairs])


def _element_shape(fld) -> tuple:
    if isinstance(fld, ti.MatrixField):
        return (fld.n,) if fld.ndim == 1 else (fld.n, fld.m)
    return ()


# The copies, one ti.func per kind of field picked in Python (:func:`_plan`), so that a field costs
# the kernel one call and one loop: the front end's time grows with every statement it unrolls.
# Values are read row-major from ``buf[off:]``, as NumPy lays out field.shape + element shape.
@ti.func
def _copy_scalars(fld: ti.template(), buf: ti.template(), off: ti.template(), element: ti.template()):
    for i in range(fld.shape[0]):
        fld[i] = buf[off + i]


@ti.func
def _copy_vectors(fld: ti.template(), buf: ti.template(), off: ti.template(), element: ti.template()):
    for i in range(fld.shape[0]):
        for p in ti.static(range(element[0])):
            fld[i][p] = buf[off + i * element[0] + p]


@ti.func
def _copy_any(fld: ti.template(), buf: ti.template(), off: ti.template(), element: ti.template()):
    for I in ti.grouped(ti.ndrange(*fld.shape)):
        lin = 0
        for d in ti.static(range(len(fld.shape))):
            lin = lin * fld.shape[d] + I[d]
        if ti.static(len(element) == 0):
            fld[I] = buf[off + lin]
        elif ti.static(len(element) == 1):
            for p in ti.static(range(element[0])):
                fld[I][p] = buf[off + lin * element[0] + p]
        else:
            for p, q in ti.static(ti.ndrange(element[0], element[1])):
                fld[I][p, q] = buf[off + (lin * element[0] + p) * element[1] + q]


@ti.func
def _copy_0d(fld: ti.template(), buf: ti.template(), off: ti.template(), element: ti.template()):
    fld[None] = buf[off]


def _plan(fld, off: int):
    """(copy, field, offset, element shape) of one field: 0-D and 1-D scalar and 1-D vector fields take short cuts."""
    element = _element_shape(fld)
    copy = _copy_any
    if not fld.shape and not element:
        copy = _copy_0d
    elif len(fld.shape) == 1 and len(element) <= 1:
        copy = _copy_vectors if element else _copy_scalars
    return copy, fld, off, element


def _make_kernel(plans):
    """The kernel ``copy_all(b0, b1, b2, b3)``: each :func:`_plan` of ``plans[b]`` from buffer ``b``.

    One serialized task: a parallel loop per field would cost an LLVM function each, and a copy
    needs no order.
    """
    p0, p1, p2, p3 = plans

    @ti.kernel
    def copy_all(b0: ti.types.ndarray(), b1: ti.types.ndarray(), b2: ti.types.ndarray(), b3: ti.types.ndarray()):
        ti.loop_config(serialize=True)
        for _ in range(1):
            for k in ti.static(range(len(p0))):
                p0[k][0](p0[k][1], b0, p0[k][2], p0[k][3])
            for k in ti.static(range(len(p1))):
                p1[k][0](p1[k][1], b1, p1[k][2], p1[k][3])
            for k in ti.static(range(len(p2))):
                p2[k][0](p2[k][1], b2, p2[k][2], p2[k][3])
            for k in ti.static(range(len(p3))):
                p3[k][0](p3[k][1], b3, p3[k][2], p3[k][3])

    return copy_all
