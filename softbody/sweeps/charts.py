"""Charts of sweep results (matplotlib, Agg back end, PNG): ``--plot x=...,y=...,hue=...``."""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Optional

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

PLOT_KEYS = ("x", "y", "hue", "log", "file", "title")
LOG_CHOICES = ("auto", "x", "y", "xy", "none")


@dataclass(frozen=True)
class PlotSpec:
    """One chart: ``y`` against ``x``, one line per value of ``hue``.

    ``log`` is ``auto`` (log axes where the values are positive and span more than two
    decades), ``x``, ``y``, ``xy`` or ``none``; ``file`` defaults to ``OUT/<y>_vs_<x>.png``.
    """

    x: str
    y: str
    hue: Optional[str] = None
    log: str = "auto"
    file: Optional[str] = None
    title: Optional[str] = None

    def path(self, out: Path) -> Path:
        if self.file:
            return Path(self.file)
        name = f"{self.y}_vs_{self.x}" + (f"_by_{self.hue}" if self.hue else "")
        return out / (re.sub(r"[^A-Za-z0-9._-]", "_", name) + ".png")


def parse_plot(text: str, allowed_columns: Iterable[str]) -> PlotSpec:
    """Parse ``x=COL,y=COL[,hue=COL][,log=..][,file=..][,title=..]``; a ``ValueError`` says what is allowed."""
    allowed_columns = list(allowed_columns)
    fields = {}
    for part in text.split(","):
        key, sep, value = part.partition("=")
        if not sep or key.strip() not in PLOT_KEYS or not value.strip():
            raise ValueError(f"--plot {text!r}: expected key=value pairs with keys {', '.join(PLOT_KEYS)}, got {part!r}")
        fields[key.strip()] = value.strip()
    for key in ("x", "y"):
        if key not in fields:
            raise ValueError(f"--plot {text!r}: {key}= is required")
    for key in ("x", "y", "hue"):
        if key in fields and fields[key] not in allowed_columns:
            raise ValueError(f"--plot {text!r}: {key}={fields[key]}: no such column; columns: {', '.join(allowed_columns)}")
    if fields.get("log", "auto") not in LOG_CHOICES:
        raise ValueError(f"--plot {text!r}: log must be one of {', '.join(LOG_CHOICES)}")
    return PlotSpec(**fields)


def plot(df: pd.DataFrame, spec: PlotSpec, path: Path) -> Path:
    """Draw ``spec`` from the ``ok`` rows of ``df`` into ``path``; other rows are counted in the title."""
    ok = df[df["status"] == "ok"]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    groups = [(None, ok)] if spec.hue is None else list(ok.groupby(spec.hue, sort=True))
    for value, group in groups:
        group = group.sort_values(spec.x)
        label = None if spec.hue is None else f"{spec.hue} = {_fmt(value)}"
        ax.plot(group[spec.x], group[spec.y], "o-", ms=4, label=label)
    for axis, column in (("x", spec.x), ("y", spec.y)):
        if _log(spec.log, axis, ok[column]):
            (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
    ax.set_xlabel(spec.x)
    ax.set_ylabel(spec.y)
    skipped = len(df) - len(ok)
    title = spec.title or f"{spec.y} against {spec.x}"
    ax.set_title(title + (f" ({skipped} runs not ok, left out)" if skipped else ""), fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    if spec.hue is not None:
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _log(choice: str, axis: str, values: pd.Series) -> bool:
    if choice != "auto":
        return axis in choice
    v = pd.to_numeric(values, errors="coerce").to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    return v.size > 1 and v.min() > 0 and math.log10(v.max() / v.min()) > 2


def _fmt(value) -> str:
    return f"{value:g}" if isinstance(value, (float, np.floating)) else str(value)
