"""CSV tables appended row by row (flushed each frame) and JSON written atomically."""
import csv
import json
from pathlib import Path
from typing import Iterable, Sequence

from .atomic import write_atomic


class CsvTable:
    """A CSV file with a header; rows are flushed at every :meth:`flush`."""

    def __init__(self, path: Path, header: Sequence[str]):
        self.path = Path(path)
        self._fh = open(self.path, "w", newline="")
        self._w = csv.writer(self._fh)
        self._w.writerow(header)

    def rows(self, rows: Iterable[Sequence]) -> None:
        self._w.writerows(rows)

    def flush(self) -> None:
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()


def write_json(path: Path, data: dict) -> None:
    write_atomic(path, json.dumps(data, indent=2, sort_keys=False) + "\n")
