"""Write-then-rename, so a reader (or a crash) never sees a half-written file."""
import os
from pathlib import Path
from typing import Callable, Union


def write_atomic(path: Union[str, Path], data: Union[str, bytes, Callable[[Path], None]]) -> None:
    """Write ``data`` (text, bytes, or a function that writes a given path) to ``path`` atomically."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        if callable(data):
            data(tmp)
        else:
            with open(tmp, "wb") as fh:
                fh.write(data.encode() if isinstance(data, str) else data)
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:  # disk full, interrupted: leave the old file and no half-written temporary
        tmp.unlink(missing_ok=True)
        raise
