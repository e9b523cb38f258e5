"""Write-then-rename, so a reader (or a crash) never sees a half-written file."""
import contextlib
import os
import threading
from pathlib import Path
from typing import Callable, Union

_local = threading.local()


def write_atomic(path: Union[str, Path], data: Union[str, bytes, Callable[[Path], None]]) -> None:
    """Write ``data`` (text, bytes, or a function that writes a given path) to ``path`` atomically.

    Text and bytes are flushed to the disk (fsync) before the rename, unless this thread is inside
    :func:`deferred_sync`, which makes everything written durable once, on leaving.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        if callable(data):
            data(tmp)
        else:
            with open(tmp, "wb") as fh:
                fh.write(data.encode() if isinstance(data, str) else data)
                fh.flush()
                if not getattr(_local, "deferred", 0):
                    os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:  # disk full, interrupted: leave the old file and no half-written temporary
        tmp.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def deferred_sync():
    """Within it, this thread's :func:`write_atomic` calls skip their fsync; on leaving, one ``os.sync()``
    flushes them all.  For many small files that only count once all are written (a batch of sweep runs,
    each complete when its ``row.json`` is there): the renames still never show a half-written file to a
    reader, and a crash before the sync loses whole runs, which a resumed sweep runs again."""
    _local.deferred = getattr(_local, "deferred", 0) + 1
    try:
        yield
    finally:
        _local.deferred -= 1
        if not _local.deferred:
            os.sync()
