"""Metric for ``integrator_dt.toml``: the error of one of ``oscillator.toml``'s springs against its exact motion."""
import csv
import math
from pathlib import Path

OMEGA, AMPLITUDE, REST = 10.0, 0.1, 1.0  # oscillator.toml: k = 100 N/m, m = 1 kg, released at x = 1.1 m


def error(out_dir: Path) -> float:
    """Largest |x(t) - (1 + 0.1 cos(10 t))| over the run, relative to the amplitude."""
    with open(Path(out_dir) / "probes.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return max(abs(float(r["x"]) - REST - AMPLITUDE * math.cos(OMEGA * float(r["t"]))) for r in rows) / AMPLITUDE
