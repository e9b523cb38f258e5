"""What a sweep extracts from each run's output folder: one number per metric.

A metric is a short text, parsed by :func:`parse_metric`:

``summary.KEY[.SUB...]``
    any field of ``summary.json`` (``summary.sim_wall_s``, ``summary.stability.dt_limit``).
``max_penetration``
    ``summary.json``'s deepest collider penetration (m).
``energy_drift``
    (E(T) - E(0)) / max_t (kinetic + elastic + contact), with E = kinetic + gravity + elastic +
    contact + dissipated from ``energy.csv``: the energy the integrator made or lost, relative to
    the largest energy in motion.
``probe.NAME.QTY.REDUCE``
    a probe's ``x``, ``y``, ``z``, ``vx``, ``vy``, ``vz`` or ``speed``, reduced by ``final``,
    ``max`` or ``min`` (from ``probes.csv``).
``restitution.NAME``
    a probe's first bounce: the largest upward speed after it turns upward over the largest
    downward speed before (up is against gravity); NaN when it never bounces.
``MODULE:FUNCTION``
    a user function called with the run's output folder (a :class:`~pathlib.Path`), returning a
    number; the sweep file's folder is on ``sys.path``.
"""
from __future__ import annotations

import csv
import importlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

PROBE_QUANTITIES = ("x", "y", "z", "vx", "vy", "vz", "speed")
REDUCTIONS = ("final", "max", "min")
FORMS = ("summary.KEY", "max_penetration", "energy_drift", "probe.NAME.QTY.REDUCE", "restitution.NAME",
         "module:function")


@dataclass(frozen=True)
class Metric:
    """A parsed metric: its ``kind`` and arguments; ``text`` is the form it was given in."""

    text: str
    kind: str
    args: tuple = ()

    @property
    def probe(self) -> Optional[str]:
        """The probe it reads, if any (checked against the scene when the sweep loads)."""
        return self.args[0] if self.kind in ("probe", "restitution") else None

    def __call__(self, out_dir: Path, gravity: Sequence[float], probes: Optional[dict] = None) -> float:
        """The metric's value for the run written to ``out_dir`` (``gravity`` sets "up").

        ``probes``: the run's probe samples as it holds them (name -> (samples, 7) float64 t, x, y, z, vx, vy,
        vz: :attr:`softbody.simulation.RunResult.probes`), read instead of ``probes.csv``; the same numbers,
        since the file has every value to 17 digits."""
        if self.kind == "summary":
            value = json.loads((out_dir / "summary.json").read_text())
            for key in self.args:
                if not isinstance(value, dict) or key not in value:
                    raise KeyError(f"summary.json has no {'.'.join(self.args)}")
                value = value[key]
            return value
        if self.kind == "energy_drift":
            return energy_drift(out_dir / "energy.csv")
        if self.kind == "probe":
            name, qty, reduce = self.args
            values = _probe_column(_probe_source(out_dir, probes), name, qty)
            return float({"final": values[-1], "max": values.max(), "min": values.min()}[reduce])
        if self.kind == "restitution":
            return restitution(_probe_velocity(_probe_source(out_dir, probes), self.args[0]), gravity)
        module, function = self.args
        return getattr(importlib.import_module(module), function)(out_dir)


def parse_metric(text: str) -> Metric:
    """Parse a metric text; a ``ValueError`` names what is allowed.

    Examples
    --------
    >>> parse_metric("probe.top.y.max").args
    ('top', 'y', 'max')
    """
    if ":" in text:
        module, _, function = text.partition(":")
        if not module or not function.isidentifier():
            raise ValueError(f"a user function is \"module:function\", got {text!r}")
        return Metric(text, "function", (module, function))
    parts = text.split(".")
    if parts[0] == "summary" and len(parts) >= 2 and all(parts[1:]):
        return Metric(text, "summary", tuple(parts[1:]))
    if text == "max_penetration":
        return Metric(text, "summary", ("max_penetration",))
    if text == "energy_drift":
        return Metric(text, "energy_drift")
    if parts[0] == "probe":
        if len(parts) != 4 or parts[2] not in PROBE_QUANTITIES or parts[3] not in REDUCTIONS:
            raise ValueError(f"probe metrics are probe.NAME.QTY.REDUCE with QTY one of {', '.join(PROBE_QUANTITIES)} "
                             f"and REDUCE one of {', '.join(REDUCTIONS)}, got {text!r}")
        return Metric(text, "probe", tuple(parts[1:]))
    if parts[0] == "restitution" and len(parts) == 2 and parts[1]:
        return Metric(text, "restitution", (parts[1],))
    raise ValueError(f"unknown metric {text!r}; allowed: {', '.join(FORMS)}")


def energy_drift(path: Path) -> float:
    """(E(T) - E(0)) / max_t (kinetic + elastic + contact) from an ``energy.csv``."""
    e = _read_csv(path)
    total = e["kinetic"] + e["gravity"] + e["elastic"] + e["contact"] + e["dissipated"]
    moving = (e["kinetic"] + e["elastic"] + e["contact"]).max()
    return float((total[-1] - total[0]) / moving) if moving > 0 else math.nan


def restitution(v: np.ndarray, gravity: Sequence[float]) -> float:
    """Restitution of the first bounce in a (samples, 3) velocity history; NaN without a bounce.

    The incoming speed is the fastest downward speed before the velocity first turns upward; the
    outgoing speed is the fastest upward speed from then until it turns downward again.
    """
    g = np.asarray(gravity, dtype=float)
    up = -g / np.linalg.norm(g) if np.linalg.norm(g) > 0 else np.array([0.0, 1.0, 0.0])
    vu = v @ up
    falling = np.flatnonzero(vu < 0)
    if falling.size == 0:
        return math.nan
    rising = np.flatnonzero(vu[falling[0]:] > 0)
    if rising.size == 0:
        return math.nan
    k = falling[0] + rising[0]
    again = np.flatnonzero(vu[k:] < 0)
    end = k + again[0] if again.size else len(vu)
    return float(vu[k:end].max() / -vu[:k].min())


def _read_csv(path: Path) -> dict:
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(fh) if r]  # a blank line is no row, as csv.DictReader has it
    if len(rows) < 2:
        raise ValueError(f"{path.name} has no rows")
    columns = zip(*rows[1:])
    return {k: np.array(col, dtype=None if k == "probe" else float) for k, col in zip(rows[0], columns)}


_PROBE_COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz")


def _probe_source(out_dir: Path, probes: Optional[dict]):
    return out_dir / "probes.csv" if probes is None else probes


def _probe_rows(source, name: str) -> dict:
    """A probe's columns, from a ``probes.csv`` path or a RunResult's probes."""
    if isinstance(source, dict):
        samples = np.asarray(source.get(name, np.zeros((0, 7))), dtype=np.float64)
        if not len(samples):
            raise KeyError(f"probe {name!r} has no samples in probes.csv")
        return dict(zip(_PROBE_COLUMNS, samples.T))
    table = _read_csv(source)
    mask = table["probe"] == name
    if not mask.any():
        raise KeyError(f"probe {name!r} has no samples in {source.name}")
    return {k: v[mask] for k, v in table.items()}


def _probe_velocity(path: Path, name: str) -> np.ndarray:
    rows = _probe_rows(path, name)
    return np.stack([rows["vx"], rows["vy"], rows["vz"]], axis=1)


def _probe_column(path: Path, name: str, qty: str) -> np.ndarray:
    if qty == "speed":
        return np.linalg.norm(_probe_velocity(path, name), axis=1)
    return _probe_rows(path, name)[qty]
