"""`cloth` bodies: an nx x ny grid of nodes in a plane, node (i, j) at index j * nx + i.

Structural springs join grid neighbours, shear springs the diagonals of each quad and bend
springs every second node along each axis; shear and bend exist only when the scene asks.
"""
import numpy as np

from . import Built, Springs, bending_springs, kelvin_voigt, lumped_masses, register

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
    masses = None
    if spec.material is not None:
        masses = _material_springs(springs, spec.material, nx, ny, a / (nx - 1), b / (ny - 1))
    else:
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
    return Built(x=x, springs=springs, cells={"triangle": tris}, pins=pins, masses=masses, grid=(nx, ny, 1))


def _cells_beside(row: np.ndarray, n: int) -> np.ndarray:
    """The share (1 inside, 1/2 on the border) of the two cells beside an edge in row ``row`` of ``n`` rows."""
    return 0.5 * ((row > 0).astype(float) + (row < n - 1))


def _material_springs(springs: Springs, mat, nx: int, ny: int, hx: float, hy: float) -> np.ndarray:
    """Structural and shear springs of a sheet of stretch modulus Y and shear modulus G; returns the node masses.

    A square lattice with edge springs k_a and both diagonals k_d stores the strain energy
    1/2 k_a (e_xx^2 + e_yy^2) + 1/2 k_d (e_xx + e_yy)^2 + 2 k_d e_xy^2 per unit area: C11 = k_a + k_d,
    C12 = C66 = k_d.  So the shear modulus is G = k_d and Young's modulus along an axis is
    Y = C11 - C12^2 / C11; for given Y and G, C11 = (Y + sqrt(Y^2 + 4 G^2)) / 2 and k_a = C11 - G,
    with Poisson ratio G / C11.  Without G the sheet is isotropic (k_a = 2 k_d): G = 3 Y / 8,
    k_a = 3 Y / 4, Poisson ratio 1/3.  On cells of aspect ratio hx / hy the edge springs scale by the
    width they stand for and G stays exact, but the diagonals then add G (hx / hy)^2 to C11 and
    G (hy / hx)^2 to C22 instead of G to both: the moduli hold on square cells only (on cells 1.5
    times as tall as wide, an isotropic sheet's Young's modulus is 17 % low across and 44 % high along).  An edge spring on the border
    of the sheet stands for one cell instead of two, so it gets half the stiffness.
    """
    Y = mat.stretch_modulus
    if mat.shear_modulus is None:
        G, ka = 0.375 * Y, 0.75 * Y
    else:
        G = mat.shear_modulus
        ka = 0.5 * (Y + np.sqrt(Y * Y + 4 * G * G)) - G
    kd = G * (hx * hx + hy * hy) / (2 * hx * hy)
    along_x, along_y = grid_pairs(nx, ny, 1, 0), grid_pairs(nx, ny, 0, 1)
    # an edge spring stands for the cells on both its sides: on the sheet's border only one
    kx = ka * hy / hx * _cells_beside(along_x[:, 0] // nx, ny)
    ky = ka * hx / hy * _cells_beside(along_y[:, 0] % nx, nx)
    for pairs, k, kind in ((along_x, kx, "structural"), (along_y, ky, "structural"),
                           (np.concatenate([grid_pairs(nx, ny, 1, 1), grid_pairs(nx, ny, -1, 1)]), kd, "shear")):
        springs.add(pairs, k, kelvin_voigt(k, mat), kind)
    if mat.bending_rigidity is not None:
        _bending(springs, mat.bending_rigidity, nx, ny, hx, hy)
    return lumped_masses(mat.areal_density, [hx, hy], [nx, ny])


def _bending(springs: Springs, B: float, nx: int, ny: int, hx: float, hy: float) -> None:
    """Bending rigidity B (N m) along both grid axes: each row and column is a beam of the width it stands for.

    A row of spacing hx standing for width w stores 1/2 B w kappa^2 per length; with the discrete
    curvature |x_(i-1) - 2 x_i + x_(i+1)| / hx^2 at each inner node, standing for a length hx, that is
    1/2 kb |x_(i-1) - 2 x_i + x_(i+1)|^2 with kb = B w / hx^3.  A border row stands for half a cell.
    """
    idx = np.arange(nx * ny).reshape(ny, nx)
    bending_springs(springs, idx, B * hy * _cells_beside(np.arange(ny), ny) / hx ** 3)
    bending_springs(springs, idx.T, B * hx * _cells_beside(np.arange(nx), nx) / hy ** 3)
