"""The results table: one row per run, written as ``results.csv`` and ``results.parquet``."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Dict, List

from ..io.atomic import write_atomic
from .spec import SweepSpec, toml_value

if TYPE_CHECKING:  # pandas loads when the table is made, after the runs have started
    import pandas as pd

TIMING_COLUMNS = ("wall_s",)


def columns(spec: SweepSpec) -> List[str]:
    """Column order: run, the varied key paths, status, message, wall_s, then the metrics."""
    return ["run", *spec.parameters, "status", "message", "wall_s", *spec.metrics]


def frame(spec: SweepSpec, rows: Dict[str, dict]) -> pd.DataFrame:
    """The rows (run id -> row) as a DataFrame in run order.

    Lists and tables (``[8, 8]``) become their TOML text, and a column that mixes text with
    numbers (``dt = "auto"`` next to ``1e-3``) becomes text, so CSV and parquet hold the same.
    """
    import pandas as pd

    cols = columns(spec)
    records = [{c: rows[k].get(c) for c in cols} for k in sorted(rows)]
    df = pd.DataFrame.from_records(records, columns=cols)
    for c in cols:
        values = [v for v in df[c] if v is not None]
        if any(isinstance(v, (list, tuple, dict)) for v in values):
            df[c] = [toml_value(v) if isinstance(v, (list, tuple, dict)) else v for v in df[c]]
            values = list(df[c])
        if any(isinstance(v, str) for v in values) and not all(isinstance(v, str) for v in values):
            df[c] = [v if isinstance(v, str) or v is None else toml_value(v) for v in df[c]]
    return df


def write(df: pd.DataFrame, out: Path) -> None:
    """``OUT/results.csv`` and ``OUT/results.parquet``, each written atomically."""
    write_atomic(out / "results.csv", df.to_csv(index=False))
    write_atomic(out / "results.parquet", lambda tmp: df.to_parquet(tmp, index=False))
