"""`block` bodies: an nx x ny x nz lattice, node (i, j, l) at index (l * ny + j) * nx + i.

Structural springs along the three axes, plus the face diagonals and body diagonals of every
lattice cell so the block resists shear; all share the body's stiffness and damping.
"""
import functools
import itertools

import numpy as np

from . import Built, Springs, kelvin_voigt, lumped_masses, register


def lattice_pairs(res, d) -> np.ndarray:
    """Pairs (p, p + d) of a lattice with resolution ``res`` that stay inside it (read-only: one array a
    resolution and offset, kept, since a sweep builds the same lattice many times)."""
    return _lattice_pairs(tuple(int(n) for n in res), tuple(int(c) for c in d))


@functools.lru_cache(maxsize=256)
def _lattice_pairs(res, d) -> np.ndarray:
    nx, ny, nz = res
    i, j, l = (a.ravel() for a in np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"))
    ok = np.ones(len(i), bool)
    for c, n, dc in zip((i, j, l), res, d):
        ok &= (c + dc >= 0) & (c + dc < n)
    a = (l[ok] * ny + j[ok]) * nx + i[ok]
    b = ((l[ok] + d[2]) * ny + j[ok] + d[1]) * nx + i[ok] + d[0]
    pairs = np.stack([a, b], axis=1)
    pairs.setflags(write=False)
    return pairs


#: one offset per undirected lattice edge: 3 axes, 6 face diagonals, 4 body diagonals
_STRUCTURAL = [(1, 0, 0), (0, 1, 0), (0, 0, 1)]
_DIAGONAL = [d for d in itertools.product((-1, 0, 1), repeat=3)
             if sum(map(abs, d)) >= 2 and next(c for c in d if c) > 0]


#: Young's modulus of the lattice along an axis, in units of k / h (cubic cells of side h, every
#: spring k): the elastic constants are C11 = (k_a + 2 k_f + 4 k_b / 3) / h = 13 k / (3 h) and
#: C12 = C44 = (k_f + 4 k_b / 3) / h = 7 k / (3 h) (axis, face- and body-diagonal springs), so
#: E = (C11 - C12)(C11 + 2 C12) / (C11 + C12) = 2.7 k / h and Poisson's ratio
#: C12 / (C11 + C12) = 0.35; the lattice is cubic, not isotropic (C11 - C12 != 2 C44)
LATTICE_E_PER_K = 2.7


def lattice_points(origin, size, res) -> np.ndarray:
    """(nx ny nz, 3) node positions of a lattice spanning ``size`` from ``origin``."""
    grids = [np.linspace(o, o + s, n) for o, s, n in zip(origin, size, res)]
    # index (l * ny + j) * nx + i runs fastest along x: meshgrid in z, y, x order, then flip columns
    gz, gy, gx = np.meshgrid(grids[2], grids[1], grids[0], indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)


def lattice_springs(res):
    """(structural, diagonal) node pairs of a lattice: axis neighbours, and face and body diagonals (read-only)."""
    return _lattice_springs(tuple(int(n) for n in res))


@functools.lru_cache(maxsize=64)
def _lattice_springs(res):
    out = (np.concatenate([lattice_pairs(res, d) for d in _STRUCTURAL]),
           np.concatenate([lattice_pairs(res, d) for d in _DIAGONAL]))
    for a in out:
        a.setflags(write=False)
    return out


def _cell_share(pairs: np.ndarray, res) -> np.ndarray:
    """Per spring, the fraction of the lattice cells that share it in the interior which exist here.

    An axis edge borders 4 cells inside the block (2 on a face, 1 on an edge), a face diagonal 2
    (1 on a face), a body diagonal 1: the elastic constants count each spring once per cell.
    """
    nx, ny, nz = res
    idx = np.stack([pairs % nx, (pairs // nx) % ny, pairs // (nx * ny)], axis=2)  # (s, 2, 3) lattice coordinates
    lo, hi = idx.min(axis=1), idx.max(axis=1)
    share = np.ones(len(pairs))
    for axis, n in enumerate(res):
        flat = lo[:, axis] == hi[:, axis]  # the spring lies in a plane normal to this axis: cells on both sides
        inside = 0.5 * ((lo[:, axis] > 0).astype(float) + (lo[:, axis] < n - 1))
        share = np.where(flat, share * inside, share)
    return share


@register("block")
def build_block(spec, scene, where):
    res = spec.resolution
    x = lattice_points(spec.origin, spec.size, res)
    structural, diagonal = lattice_springs(res)
    springs = Springs()
    k, c, masses = spec.stiffness, spec.damping, None
    if spec.material is not None:
        h = [s / (n - 1) for s, n in zip(spec.size, res)]
        k = spec.material.young_modulus * float(np.prod(h)) ** (1 / 3) / LATTICE_E_PER_K
        c = kelvin_voigt(k, spec.material)
        masses = lumped_masses(spec.material.density, h, res)
    if spec.material is not None:  # a spring stands for the cells around it: fewer on the faces
        share = [_cell_share(pairs, res) for pairs in (structural, diagonal)]
        springs.add(structural, k * share[0], c * share[0], "structural")
        springs.add(diagonal, k * share[1], c * share[1], "shear")
    else:
        springs.add(structural, k, c, "structural")
        springs.add(diagonal, k, c, "shear")

    c = lattice_pairs(res, (1, 1, 1))[:, 0]  # lowest corner of every cell
    nx, ny = res[0], res[1]
    hexes = np.stack([c, c + 1, c + 1 + nx, c + nx,
                      c + nx * ny, c + 1 + nx * ny, c + 1 + nx + nx * ny, c + nx + nx * ny], axis=1)
    return Built(x=x, springs=springs, cells={"hexahedron": hexes}, masses=masses, grid=tuple(res))
