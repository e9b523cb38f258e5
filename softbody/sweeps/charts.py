"""Charts of sweep results (matplotlib, Agg back end, PNG): ``--plot x=...,y=...,hue=...``.

Axis labels carry the column's unit where it is known (:func:`unit`: the scene schema's unit for a
key path such as ``body.jelly.stiffness``, :data:`UNITS` for the built-in columns and metrics).
Log axes label decades when they span two or more, else 1-2-5 steps or a few plain values,
minor ticks unlabelled, so tick labels never run into each other.

matplotlib and pandas load when a chart is drawn, not when ``--plot`` is parsed: a sweep starts its
runs without waiting for them.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Dict, Iterable, Optional

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

PLOT_KEYS = ("x", "y", "hue", "log", "file", "title")
LOG_CHOICES = ("auto", "x", "y", "xy", "none")
#: column (or metric text) -> unit, for what the scene schema does not say; "" for a pure number
UNITS = {"wall_s": "s", "max_penetration": "m", "energy_drift": "", "simulation.dt": "s", "dt": "s",
         "sim_wall_s": "s", "setup_s": "s", "node_steps_per_s": "node-steps/s", "stability.dt_limit": "s",
         "rigid_step_s": "s"}
#: probe metric quantity -> unit
PROBE_UNITS = {"x": "m", "y": "m", "z": "m", "vx": "m/s", "vy": "m/s", "vz": "m/s", "speed": "m/s"}
#: the scene schema's units that label an axis (others, "Coulomb mu", "fraction of ...", do not)
SI_UNITS = ("s", "m", "m/s", "m/s^2", "kg", "kg/m^3", "N/m", "N s/m", "rad/s", "1/s", "degrees")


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


def unit(column: str, metrics: Optional[Dict[str, str]] = None) -> Optional[str]:
    """The unit of a results column: ``"m"``, ``"N/m"``, ``""`` (a pure number) or None (unknown).

    ``metrics`` (column -> metric text, a sweep's ``[metrics]``) lets a metric column named
    freely (``pen = "max_penetration"``) take its metric's unit.
    """
    text = (metrics or {}).get(column, column)
    for name in (text, column):
        if name in UNITS:
            return UNITS[name]
    parts = text.split(".")
    if parts[0] == "summary" and len(parts) > 1:
        rest = ".".join(parts[1:])
        return UNITS.get(rest, "s" if rest.endswith("_s") else None)
    if parts[0] == "probe" and len(parts) == 4:
        return PROBE_UNITS.get(parts[2])
    if parts[0] == "restitution":
        return ""
    found = _scene_unit(parts)
    if found is not None:
        return found
    return "s" if column.endswith("_s") else None


def axis_label(column: str, metrics: Optional[Dict[str, str]] = None) -> str:
    """``column (unit)`` where the unit is known and not a pure number, else ``column``."""
    u = unit(column, metrics)
    return f"{column} ({u})" if u else column


def _scene_unit(parts) -> Optional[str]:
    """The schema unit of a scene key path (``body.NAME.key``, ``simulation.key``, ...), or None."""
    import typing

    from pydantic import BaseModel

    from ..scene import SceneSpec

    field = SceneSpec.model_fields.get(parts[0])
    if field is None or len(parts) < 2:
        return None
    models, todo = [], [field.annotation]
    while todo:  # the models inside List[Annotated[Union[...], ...]]
        tp = todo.pop()
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            models.append(tp)
        else:
            todo.extend(typing.get_args(tp))
    for model in models:
        f = model.model_fields.get(parts[-1])
        extra = f.json_schema_extra if f is not None else None
        if isinstance(extra, dict) and "unit" in extra:
            u = str(extra["unit"]).split(" (")[0].split(",")[0].strip()
            return u if u in SI_UNITS else None
    return None


def figure(df: pd.DataFrame, spec: PlotSpec, metrics: Optional[Dict[str, str]] = None):
    """The matplotlib figure of ``spec`` drawn from the ``ok`` rows of ``df`` (the caller closes it)."""
    ok = df[df["status"] == "ok"]
    fig, ax = _pyplot().subplots(figsize=(6.4, 4.4))
    groups = [(None, ok)] if spec.hue is None else list(ok.groupby(spec.hue, sort=True))
    for value, group in groups:
        group = group.sort_values(spec.x)
        label = None if spec.hue is None else f"{spec.hue} = {_fmt(value)}"
        ax.plot(group[spec.x], group[spec.y], "o-", ms=4, label=label)
    for axis, column in (("x", spec.x), ("y", spec.y)):
        if _log(spec.log, axis, ok[column]):
            (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
            ax.autoscale_view()
            _log_ticks(ax.xaxis if axis == "x" else ax.yaxis)
    ax.set_xlabel(axis_label(spec.x, metrics))
    ax.set_ylabel(axis_label(spec.y, metrics))
    skipped = len(df) - len(ok)
    title = spec.title or f"{spec.y} against {spec.x}"
    ax.set_title(title + (f" ({skipped} runs not ok, left out)" if skipped else ""), fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    if spec.hue is not None:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot(df: pd.DataFrame, spec: PlotSpec, path: Path, metrics: Optional[Dict[str, str]] = None) -> Path:
    """Draw ``spec`` from the ``ok`` rows of ``df`` into ``path``; other rows are counted in the title.
    ``metrics`` (a sweep's column -> metric text) gives freely named metric columns their units."""
    fig = figure(df, spec, metrics)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
    finally:
        _pyplot().close(fig)
    return path


def _pyplot():
    """matplotlib.pyplot on the Agg back end (PNG files, no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _log_ticks(axis) -> None:
    """Tick labels of a log axis that cannot collide: decades (at most about seven) over two decades
    or more; below that 1-2-5 (or 1-2-3-5) steps where they give three labels, else a few evenly
    spaced plain values; minor ticks unlabelled."""
    from matplotlib.ticker import (FixedLocator, FuncFormatter, LogFormatterSciNotation, LogLocator, MaxNLocator,
                                   NullFormatter)

    lo, hi = sorted(axis.get_view_interval())
    if not (0 < lo < hi and math.isfinite(hi)):  # nothing to place ticks on: matplotlib's defaults
        return
    decades = math.log10(hi / lo)
    if decades >= 2:
        axis.set_major_locator(LogLocator(base=10, numticks=8))
        axis.set_major_formatter(LogFormatterSciNotation())
    else:
        decade = range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1)
        for subs in ((1, 2, 5), (1, 2, 3, 5)):
            ticks = [m * 10.0 ** k for k in decade for m in subs if lo <= m * 10.0 ** k <= hi]
            if len(ticks) >= 3:
                locator = FixedLocator(ticks)
                break
        else:
            locator = MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10], min_n_ticks=3)
        axis.set_major_locator(locator)
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_locator(LogLocator(base=10, subs=tuple(range(2, 10)), numticks=12))
    axis.set_minor_formatter(NullFormatter())


def _log(choice: str, axis: str, values: pd.Series) -> bool:
    if choice != "auto":
        return axis in choice
    import pandas as pd

    v = pd.to_numeric(values, errors="coerce").to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    return v.size > 1 and v.min() > 0 and math.log10(v.max() / v.min()) > 2


def _fmt(value) -> str:
    return f"{value:g}" if isinstance(value, (float, np.floating)) else str(value)
