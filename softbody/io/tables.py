"""CSV tables appended row by row (flushed each frame) and JSON written atomically."""
import csv
import json
import os
from pathlib import Path
from typing import Iterable, Optional, Sequence

from .atomic import write_atomic


class CsvTable:
    """A CSV file with a header; rows are flushed at every :meth:`flush`.

    With ``keep_bytes`` the file is cut back to that length and appended to (a resumed run).
    """

    def __init__(self, path: Path, header: Sequence[str], keep_bytes: Optional[int] = None):
        self.path = Path(path)
        if keep_bytes is None:
            self._fh = open(self.path, "w", newline="")
            csv.writer(self._fh).writerow(header)
        else:
            os.truncate(self.path, keep_bytes)
            self._fh = open(self.path, "a", newline="")
        self._w = csv.writer(self._fh)

    def rows(self, rows: Iterable[Sequence]) -> None:
        self._w.writerows(rows)

    def flush(self) -> None:
        self._fh.flush()

    def size(self) -> int:
        """Bytes written so far, the unflushed ones included."""
        self._fh.flush()
        return os.fstat(self._fh.fileno()).st_size

    def close(self) -> None:
        self._fh.close()


def write_json(path: Path, data: dict) -> None:
    write_atomic(path, json.dumps(data, indent=2, sort_keys=False) + "\n")
