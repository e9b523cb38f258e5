"""Metrics for cloth_resolution.toml: the drape's height profile along its centre line.

``profile_N(out_dir)`` is the height (m) of the settled cloth's centre row at x = XS[N],
interpolated between nodes, so runs at different resolutions can be compared point by point.
"""
import glob
from pathlib import Path

import meshio
import numpy as np

XS = np.linspace(-0.45, 0.45, 7)


def profile(out_dir: Path) -> np.ndarray:
    last = sorted(glob.glob(str(Path(out_dir) / "frames" / "sheet_*.vtu")))[-1]
    pts = meshio.read(last).points
    n = int(round(len(pts) ** 0.5))
    row = pts.reshape(n, n, 3)[n // 2]  # node (i, j) at index j * n + i: the middle j
    order = np.argsort(row[:, 0])
    return np.interp(XS, row[order, 0], row[order, 1])


def _metric(k):
    return lambda out_dir: float(profile(out_dir)[k])


profile_0, profile_1, profile_2, profile_3, profile_4, profile_5, profile_6 = (_metric(k) for k in range(7))
