"""The rows of the fields that grow with a scene (no Taichi here: the memory estimate, softbody.budget, uses it).

Taichi's offline cache keys a kernel on the shapes of the fields it reads and on every Python int baked into
it, so fields that grow with a scene take a bucket's rows and the kernels read the true counts from an i32
field at run time: scenes that differ only in size within a bucket share every compiled kernel
(``softbody/rigid/world.py`` and ``softbody/kernels/fields.py``, "Bucketed fields").  The padding rows are
never read or written by a step; what reads fields back returns the true rows.
"""

#: the least bucket (:func:`bucket`)
MIN_BUCKET = 16
#: the largest bucket: a field of more items takes exactly their number of rows.  There the padding's memory
#: outweighs a compile: a 300 x 300 cloth (90 000 nodes, 538 000 springs) in buckets peaked at 543 MB against
#: 353 MB estimated for its exact fields (tests/test_budget.py), and it compiles in about 2 s of a run of minutes
BUCKET_MAX = 1 << 16


def bucket(n: int) -> int:
    """The rows of a field that grows with the scene and holds ``n`` items: the least power of two, at least
    MIN_BUCKET, that holds 3 n / 2, or ``n`` itself where that is above BUCKET_MAX."""
    need = max(MIN_BUCKET, (3 * n + 1) // 2)
    rows = 1 << (need - 1).bit_length()
    return rows if rows <= BUCKET_MAX else n
