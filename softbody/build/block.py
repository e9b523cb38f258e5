"""`block` bodies: an nx x ny x nz lattice, node (i, j, l) at index (l * ny + j) * nx + i.

Structural springs along the three axes, plus the face diagonals and body diagonals of every
lattice cell so the block resists shear; all share the body's stiffness and damping.
"""
import itertools

import numpy as np

from . import Built, Springs, register


def lattice_pairs(res, d) -> np.ndarray:
    """Pairs (p, p + d) of a lattice with resolution ``res`` that stay inside it."""
    nx, ny, nz = res
    i, j, l = (a.ravel() for a in np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"))
    ok = np.ones(len(i), bool)
    for c, n, dc in zip((i, j, l), res, d):
        ok &= (c + dc >= 0) & (c + dc < n)
    a = (l[ok] * ny + j[ok]) * nx + i[ok]
    b = ((l[ok] + d[2]) * ny + j[ok] + d[1]) * nx + i[ok] + d[0]
    return np.stack([a, b], axis=1)


#: one offset per undirected lattice edge: 3 axes, 6 face diagonals, 4 body diagonals
_STRUCTURAL = [(1, 0, 0), (0, 1, 0), (0, 0, 1)]
_DIAGONAL = [d for d in itertools.product((-1, 0, 1), repeat=3)
             if sum(map(abs, d)) >= 2 and next(c for c in d if c) > 0]


def lattice_points(origin, size, res) -> np.ndarray:
    """(nx ny nz, 3) node positions of a lattice spanning ``size`` from ``origin``."""
    grids = [np.linspace(o, o + s, n) for o, s, n in zip(origin, size, res)]
    # index (l * ny + j) * nx + i runs fastest along x: meshgrid in z, y, x order, then flip columns
    gz, gy, gx = np.meshgrid(grids[2], grids[1], grids[0], indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)


def lattice_springs(res):
    """(structural, diagonal) node pairs of a lattice: axis neighbours, and face and body diagonals."""
    return (np.concatenate([lattice_pairs(res, d) for d in _STRUCTURAL]),
            np.concatenate([lattice_pairs(res, d) for d in _DIAGONAL]))


@register("block")
def build_block(spec, scene, where):
    res = spec.resolution
    x = lattice_points(spec.origin, spec.size, res)
    structural, diagonal = lattice_springs(res)
    springs = Springs()
    springs.add(structural, spec.stiffness, spec.damping, "structural")
    springs.add(diagonal, spec.stiffness, spec.damping, "shear")

    c = lattice_pairs(res, (1, 1, 1))[:, 0]  # lowest corner of every cell
    nx, ny = res[0], res[1]
    hexes = np.stack([c, c + 1, c + 1 + nx, c + nx,
                      c + nx * ny, c + 1 + nx * ny, c + 1 + nx + nx * ny, c + nx + nx * ny], axis=1)
    return Built(x=x, springs=springs, cells={"hexahedron": hexes})
