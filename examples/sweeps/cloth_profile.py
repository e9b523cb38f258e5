"""Metrics for the cloth drape (cloth_drape.toml): the settled sheet's height along its two centre lines.

``row_N(out_dir)`` is the height (m) of the centre row (z = 0, from the held edge at x = -0.5 over
the ball to x = 0.5) at x = XS[N]; ``col_N`` that of the centre column (x = 0, out to the free
edges) at z = XS[N]. Both are interpolated between nodes, so runs at different resolutions are
compared at the same points.
"""
import glob
from pathlib import Path

import meshio
import numpy as np

XS = np.linspace(-0.45, 0.45, 7)


def profile(out_dir: Path, line: str = "row") -> np.ndarray:
    last = sorted(glob.glob(str(Path(out_dir) / "frames" / "sheet_*.vtu")))[-1]
    pts = meshio.read(last).points
    n = int(round(len(pts) ** 0.5))
    grid = pts.reshape(n, n, 3)  # node (i, j) at index j * n + i: grid[j, i]
    nodes, axis = (grid[n // 2], 0) if line == "row" else (grid[:, n // 2], 2)
    order = np.argsort(nodes[:, axis])
    return np.interp(XS, nodes[order, axis], nodes[order, 1])


def _metric(line, k):
    return lambda out_dir: float(profile(out_dir, line)[k])


row_0, row_1, row_2, row_3, row_4, row_5, row_6 = (_metric("row", k) for k in range(7))
col_0, col_1, col_2, col_3, col_4, col_5, col_6 = (_metric("col", k) for k in range(7))
METRICS = {f"{line}_{k}": f"cloth_profile:{line}_{k}" for line in ("row", "col") for k in range(7)}
