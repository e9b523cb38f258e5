"""CSV tables appended row by row (flushed each frame) and JSON written atomically."""
import csv
import io
import json
import os
from pathlib import Path
from typing import Iterable, Optional, Sequence

from .atomic import write_atomic


class CsvTable:
    """A CSV file with a header; rows are kept as text until :meth:`flush` writes them.

    With ``keep_bytes`` the file is cut back to that length and appended to (a resumed run).
    :meth:`buffered` is the text not yet written; :meth:`abandon` drops it and cuts the file back
    (after a failed write: a full disk).
    """

    def __init__(self, path: Path, header: Sequence[str], keep_bytes: Optional[int] = None):
        self.path = Path(path)
        if keep_bytes is None:
            self._fh = open(self.path, "w", newline="")
            csv.writer(self._fh).writerow(header)
        else:
            os.truncate(self.path, keep_bytes)
            self._fh = open(self.path, "a", newline="")
        self._buf = io.StringIO(newline="")
        self._w = csv.writer(self._buf)

    def rows(self, rows: Iterable[Sequence]) -> None:
        self._w.writerows(rows)

    def text(self, text: str) -> None:
        """Rows already formatted (the :meth:`buffered` text of an earlier run)."""
        self._buf.write(text)

    def buffered(self) -> str:
        return self._buf.getvalue()

    def flush(self) -> None:
        text = self._buf.getvalue()
        if text:
            self._fh.write(text)
            self._buf.seek(0)
            self._buf.truncate()
        self._fh.flush()

    def abandon(self, keep_bytes: int) -> None:
        """Drop the rows not written, close the file and cut it back to ``keep_bytes``."""
        self._buf = io.StringIO(newline="")
        try:
            self._fh.close()  # flushes what the failed write left in its buffer: may fail again
        except OSError:
            pass
        os.truncate(self.path, keep_bytes)

    def size(self) -> int:
        """Bytes written to the file so far (rows not yet flushed are not counted)."""
        self._fh.flush()
        return os.fstat(self._fh.fileno()).st_size

    def close(self) -> None:
        self.flush()
        self._fh.close()


def write_json(path: Path, data: dict) -> None:
    write_atomic(path, json.dumps(data, indent=2, sort_keys=False) + "\n")
