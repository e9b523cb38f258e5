"""`cloth` bodies: an nx x ny grid of nodes in a plane, node (i, j) at index j * nx + i.

Structural springs join grid neighbours, shear springs the diagonals of each quad and bend
springs every second node along each axis; shear and bend exist only when the scene asks.
"""
import numpy as np

from . import Built, Springs, register

_AXIS = {"x": 0, "y": 1, "z": 2}


def grid_pairs(nx: int, ny: int, di: int, dj: int) -> np.ndarray:
    """Index pairs ((i, j), (i + di, j + dj)) of an nx x ny grid that stay inside it."""
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    i, j = i.ravel(), j.ravel()
    ok = (i + di >= 0) & (i + di < nx) & (j + dj >= 0) & (j + dj < ny)
    return np.stack([j[ok] * nx + i[ok], (j[ok] + dj) * nx + i[ok] + di], axis=1)


@register("cloth")
def build_cloth(spec, scene, where):
    nx, ny = spec.resolution
    a, b = spec.size
    u, w = np.meshgrid(np.linspace(0, a, nx), np.linspace(0, b, ny), indexing="xy")
    x = np.tile(np.asarray(spec.origin, dtype=np.float64), (nx * ny, 1))
    x[:, _AXIS[spec.plane[0]]] += u.ravel()
    x[:, _AXIS[spec.plane[1]]] += w.ravel()

    springs = Springs()
    springs.add(np.concatenate([grid_pairs(nx, ny, 1, 0), grid_pairs(nx, ny, 0, 1)]),
                spec.stiffness, spec.damping, "structural")
    if spec.shear is not None:
        springs.add(np.concatenate([grid_pairs(nx, ny, 1, 1), grid_pairs(nx, ny, -1, 1)]),
                    spec.shear.stiffness, spec.shear.damping, "shear")
    if spec.bend is not None:
        springs.add(np.concatenate([grid_pairs(nx, ny, 2, 0), grid_pairs(nx, ny, 0, 2)]),
                    spec.bend.stiffness, spec.bend.damping, "bend")

    q = grid_pairs(nx, ny, 1, 1)[:, 0]  # lower-left corner of each quad
    # the two triangles of each quad one after the other (node-triangle contact handles them as a pair)
    tris = np.stack([np.stack([q, q + 1, q + nx + 1], 1), np.stack([q, q + nx + 1, q + nx], 1)], 1).reshape(-1, 3)
    idx = np.arange(nx * ny).reshape(ny, nx)
    pins = {
        "corners": idx[[0, 0, -1, -1], [0, -1, 0, -1]],
        "corner_bottom_left": idx[[0], [0]], "corner_bottom_right": idx[[0], [-1]],
        "corner_top_left": idx[[-1], [0]], "corner_top_right": idx[[-1], [-1]],
        "edge_bottom": idx[0, :], "edge_top": idx[-1, :], "edge_left": idx[:, 0], "edge_right": idx[:, -1],
    }
    return Built(x=x, springs=springs, cells={"triangle": tris}, pins=pins)
