"""``softbody converge``: how coarse a model may be for a given accuracy.

Runs one scene at a series of settings of one key (a resolution, a node count, dt; or several keys
varied together, such as a resolution and dt), each in its own process as a sweep does, and compares every run's metrics with the last (the finest) run's:
the error of a run is the RMS over the metrics of (value - finest value).  It reports each run's
error and cost (stepping wall time), the coarsest run within the tolerance, the order of
convergence fitted to the runs before the finest, and draws error against cost.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from ..scene import tomllib
from .spec import SweepError, toml_value

COST = "sim_wall_s"


@dataclass
class Convergence:
    """What a convergence study found.

    table : pandas.DataFrame, one row a setting: the value, status, cost (s), error, within tolerance
    best : the row of the coarsest run within tolerance (the first in the order given; None when none is)
    order : fitted order of convergence (error ~ h^order), NaN when it cannot be fitted
    chart : path of the error-against-cost chart
    """

    table: object
    best: Optional[dict]
    order: float
    chart: Path


def parse_vary(text: str):
    """``KEY=V1,V2,...`` -> (key, [values]); values are TOML (``[9, 9]``, ``1e-3``)."""
    key, sep, raw = text.partition("=")
    if not sep or not key or not raw:
        raise SweepError(f"--vary {text!r}: expected KEY=V1,V2,... (e.g. body.sheet.resolution=[9,9],[17,17],[33,33])")
    try:
        values = tomllib.loads(f"v = [{raw}]")["v"]
    except tomllib.TOMLDecodeError as e:
        raise SweepError(f"--vary {text!r}: the values must be TOML values separated by commas ({e})") from None
    if len(values) < 2:
        raise SweepError(f"--vary {text!r}: give at least two values, coarsest first and the reference last")
    return key, values


def parse_varies(text: str) -> Dict[str, list]:
    """``KEY=V1,V2,...[;KEY2=W1,W2,...]`` -> {key: values}: keys after ``;`` vary together with the first
    (the i-th run takes every key's i-th value, e.g. a resolution and dt), so all need as many values."""
    varies = dict(parse_vary(part) for part in re.split(r";\s*(?=[A-Za-z_][\w.-]*=)", text.strip()))
    counts = {k: len(v) for k, v in varies.items()}
    if len(set(counts.values())) > 1:
        raise SweepError(f"--vary {text!r}: keys varied together need as many values each, got "
                         + ", ".join(f"{k}: {n}" for k, n in counts.items()))
    return varies


def spacing(key: str, value) -> float:
    """The discretisation's step for ``value`` of ``key``: dt itself, or 1 / (n - 1) for node counts and resolutions."""
    if key.split(".")[-1] == "dt" and isinstance(value, (int, float)):
        return float(value)
    counts = value if isinstance(value, list) else [value]
    if all(isinstance(n, int) and not isinstance(n, bool) and n > 1 for n in counts):
        return 1.0 / (max(counts) - 1)
    return math.nan


def converge(scene, vary: str, metrics: Dict[str, str], tolerance: float, out=None, overrides: Sequence[str] = (),
             workers: Optional[int] = None, progress: bool = False) -> Convergence:
    """Run ``scene`` at each value of ``vary`` and measure each against the last (see the module docstring).

    ``vary`` is ``KEY=V1,V2,...``, or several such joined by ``;`` to vary keys together (:func:`parse_varies`);
    the first key names the runs and gives the spacing h of the fitted order.
    """
    from . import sweep

    varies = parse_varies(vary)
    key = next(iter(varies))
    scene = Path(scene).resolve()
    if not metrics:
        raise SweepError("--metric: give at least one metric, NAME=TEXT (e.g. tip=probe.tip.y.final)")
    if not tolerance > 0:
        raise SweepError(f"--tolerance: must be a positive number, got {tolerance}")
    out = Path(out) if out is not None else Path("out") / f"{scene.stem}_converge"
    out.mkdir(parents=True, exist_ok=True)
    table = {"scene": str(scene), "set": _set_table(overrides), "zip": varies,
             "metrics": {COST: f"summary.{COST}", **metrics}}
    path = out / "converge.toml"
    path.write_text(_toml(table))
    df = sweep(path, out=out, workers=workers, progress=progress)
    return _assess(df, key, list(metrics), tolerance, out)


def _assess(df, key: str, names: List[str], tolerance: float, out: Path) -> Convergence:
    ok = df[df.status == "ok"]
    if len(ok) < 2 or df.status.iloc[-1] != "ok":
        bad = df[df.status != "ok"]
        why = "; ".join(f"{r[key]}: {r.status} ({r.message})" for _, r in bad.iterrows()) or "too few runs"
        raise SweepError(f"converge: the runs needed did not complete ({why})")
    ref = ok.iloc[-1][names].to_numpy(float)
    df = df.copy()
    df["error"] = [float(np.sqrt(np.mean((r[names].to_numpy(float) - ref) ** 2))) if r.status == "ok" else math.nan
                   for _, r in df.iterrows()]
    df["within"] = df["error"] <= tolerance
    df["h"] = [spacing(key, _value(v)) for v in df[key]]
    coarse = df.iloc[:-1]
    good = coarse[coarse.within & (coarse.status == "ok")]
    best = good.iloc[0].to_dict() if len(good) else None  # the coarsest: fewest nodes, or the largest dt
    order = _order(coarse)
    chart = _chart(df, key, tolerance, best, order, out / "convergence.png")
    df.to_csv(out / "convergence.csv", index=False)
    return Convergence(table=df, best=best, order=order, chart=chart)


def _order(coarse) -> float:
    """Least-squares slope of log error against log h over the runs before the reference."""
    rows = coarse[(coarse.error > 0) & np.isfinite(coarse.h) & (coarse.h > 0)]
    if len(rows) < 2:
        return math.nan
    return float(np.polyfit(np.log(rows.h.to_numpy(float)), np.log(rows.error.to_numpy(float)), 1)[0])


def _chart(df, key: str, tolerance: float, best, order: float, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    coarse = df.iloc[:-1][df.iloc[:-1].status == "ok"]
    shown = coarse[coarse.error > 0]  # a log axis cannot show an exact match
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.plot(shown[COST], shown.error, "o-", color="#0072B2")
    for _, r in shown.iterrows():
        ax.annotate(str(r[key]), (r[COST], r.error), xytext=(4, 4), textcoords="offset points", fontsize=8)
    exact = coarse[coarse.error == 0]
    if len(exact):
        names = ", ".join(str(v) for v in exact[key])
        ax.text(0.02, 0.04, f"equal to the reference to the last digit: {names}", transform=ax.transAxes, fontsize=8)
        ax.set_xlim(0.5 * coarse[COST].min(), 2 * coarse[COST].max())
    ax.axhline(tolerance, color="#D55E00", ls="--", lw=1, label=f"tolerance {tolerance:g}")
    if best is not None and best["error"] > 0:
        ax.plot(best[COST], best["error"], "o", ms=12, mfc="none", mec="#D55E00", mew=2,
                label=f"coarsest within tolerance: {best[key]} ({best[COST]:.3g} s against "
                      f"{df.iloc[-1][COST]:.3g} s for {df.iloc[-1][key]})")
    ax.set_xlabel(f"stepping wall time (s), {COST}")
    ax.set_ylabel(f"RMS error against {df.iloc[-1][key]}")
    title = f"convergence in {key}" + (f": order {order:.2f}" if math.isfinite(order) else "")
    if best is not None:
        title += f"; coarsest within tolerance: {best[key]}"
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def report(result: Convergence, key: str) -> str:
    """The study as text: one line a run, then the verdict."""
    df = result.table
    lines = [f"{'setting':>18}  {'status':>8}  {'cost (s)':>9}  {'error':>10}  within"]
    for _, r in df.iterrows():
        mark = "reference" if r.name == df.index[-1] else ("yes" if r.within else "no")
        lines.append(f"{str(r[key]):>18}  {r.status:>8}  {r[COST]:9.3g}  {r.error:10.3g}  {mark}")
    ref = df.iloc[-1]
    if result.best is not None:
        b = result.best
        lines.append(f"coarsest within tolerance: {key} = {b[key]} at {b[COST]:.3g} s, "
                     f"{_percent(b[COST] / ref[COST])} of the reference's {ref[COST]:.3g} s")
    else:
        lines.append("no run before the reference is within tolerance: refine further, or loosen the tolerance")
    if math.isfinite(result.order):
        lines.append(f"estimated order of convergence: {result.order:.2f} (error ~ h^p)")
    lines.append(f"chart -> {result.chart}")
    return "\n".join(lines)


def _percent(share: float) -> str:
    """0.0016 -> '0.16 %', 0.42 -> '42 %', 1.5 -> '150 %'."""
    pct = 100 * share
    return f"{pct:.2g} %" if pct < 10 else f"{pct:.0f} %"


def _value(v):
    """A table cell back to its value (lists are written as their TOML text)."""
    if isinstance(v, str):
        try:
            return tomllib.loads(f"v = {v}")["v"]
        except tomllib.TOMLDecodeError:
            return v
    return v


def _set_table(overrides: Sequence[str]) -> dict:
    table = {}
    for item in overrides:
        k, sep, raw = item.partition("=")
        if not sep:
            raise SweepError(f"--set {item!r}: expected key.path=value")
        try:
            table[k] = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            table[k] = raw
    return table


def _toml(table: dict) -> str:
    lines = [f"scene = {toml_value(table['scene'])}", "", "[set]"]
    lines += [f"{toml_value(k)} = {toml_value(v)}" for k, v in table["set"].items()]
    lines += ["", "[zip]"] + [f"{toml_value(k)} = {toml_value(v)}" for k, v in table["zip"].items()]
    lines += ["", "[metrics]"] + [f"{toml_value(k)} = {toml_value(v)}" for k, v in table["metrics"].items()]
    return "\n".join(lines) + "\n"
