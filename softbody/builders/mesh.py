"""`mesh` bodies: a mesh file (see :mod:`.meshfile`) as a shell, a solid or a filled surface.

- A *shell* (triangles, quads): structural springs along every face edge, shear springs across
  both diagonals of each quad, and with ``bend_stiffness`` a bend spring across every interior
  edge (one shared by exactly two faces, quads split along their 0-2 diagonal) joining the two
  vertices opposite it.
- A *solid* (tetrahedra, hexahedra): structural springs along every cell edge, shear springs
  across both diagonals of every hexahedron face.
- ``fill = "lattice"``: a closed shell gets a block lattice inside it (``resolution`` nodes along
  the longest side of its bounding box; the nodes whose generalized winding number is above 1/2),
  with the block's axis, face-diagonal and body-diagonal springs, and each surface node tied by
  ``attach`` springs to its four nearest lattice nodes.

The file is scaled, then rotated (degrees about x, then y, then z), then translated.  Node i
< (vertices kept) is vertex i of the cleaned file; lattice nodes follow (this numbering is the
one of pins, probes, joints and the output; inside, nodes are simulated in Z-order, see
:func:`softbody.builders.spatial_order`).  Output cells are the
file's kept cells.  Every spring uses the body's stiffness and damping (bend springs their own).
"""
from __future__ import annotations

import itertools
import warnings
from pathlib import Path

import numpy as np

from ..colliders import euler_xyz
from . import Built, Springs, kelvin_voigt, register
from .block import lattice_points, lattice_springs
from .meshfile import Mesh, MeshError, face_edges, load_mesh

#: surface nodes tied to this many nearest lattice nodes when a shell is filled
ATTACH_NEIGHBOURS = 4
_HEX_EDGES = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7)]
_HEX_FACES = [(0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]


@register("mesh")
def build_mesh(spec, scene, where):
    path = Path(spec.file) if Path(spec.file).is_absolute() else scene.base_dir / spec.file
    try:
        mesh = load_mesh(path)
        for line in mesh.report.warnings():
            warnings.warn(line)
        x = transform(mesh.points, spec.scale, spec.rotate, spec.translate)
        springs = Springs()
        if spec.material is not None:
            masses = tet_material(springs, mesh, x, spec.material)
            return Built(x=x, springs=springs, cells=mesh.cells, reorder=True, masses=masses)
        for kind, pairs in mesh_springs(mesh, bend=spec.bend_stiffness is not None).items():
            k, c = (spec.bend_stiffness, spec.bend_damping) if kind == "bend" else (spec.stiffness, spec.damping)
            springs.add(pairs, k, c, kind)
        if spec.fill == "lattice":
            lattice_x, pairs = fill_lattice(mesh, x, spec.resolution)
            for kind, p in pairs.items():
                springs.add(p, spec.stiffness, spec.damping, kind)
            x = np.concatenate([x, lattice_x])
    except MeshError as e:
        raise scene.error(f"{where}.file", str(e)) from None
    return Built(x=x, springs=springs, cells=mesh.cells, reorder=True)


def transform(points: np.ndarray, scale, rotate, translate) -> np.ndarray:
    """Scale (one factor or per axis), rotate (degrees about x, then y, then z), then translate."""
    return (points * np.asarray(scale, dtype=np.float64)) @ euler_xyz(rotate).T + np.asarray(translate, dtype=np.float64)


def mesh_springs(mesh: Mesh, bend: bool = False) -> dict:
    """Spring node pairs by kind (structural, shear, bend) for a clean shell or solid, no pair twice."""
    if mesh.kind == "solid":
        edges, diagonals = [], []
        if "tetra" in mesh.cells:
            edges += [mesh.cells["tetra"][:, list(e)] for e in itertools.combinations(range(4), 2)]
        if "hexahedron" in mesh.cells:
            h = mesh.cells["hexahedron"]
            edges += [h[:, list(e)] for e in _HEX_EDGES]
            diagonals += [h[:, [f[a], f[a + 2]]] for f in _HEX_FACES for a in (0, 1)]
        out = {"structural": _unique(edges)}
        out["shear"] = _unique(diagonals, out["structural"])
        return out
    out = {"structural": face_edges(mesh.cells)[0]}
    q = mesh.cells.get("quad")
    out["shear"] = _unique([q[:, [0, 2]], q[:, [1, 3]]] if q is not None else [], out["structural"])
    if bend:
        out["bend"] = _unique([bend_pairs(mesh.triangles())], np.concatenate([out["structural"], out["shear"]]))
    return out


def tet_material(springs: Springs, mesh: Mesh, x: np.ndarray, mat) -> np.ndarray:
    """Edge springs and node masses of a tetrahedral solid of density rho and Young's modulus E.

    Each tetrahedron of volume V gives a quarter of its mass rho V to each corner, and each of its
    six edges (length l) the stiffness E V / l^2; an edge gets the sum over the tetrahedra that
    share it.  Edges pointing every way alike make the network isotropic with Young's modulus E and
    Poisson ratio 1/4 (docs/materials.md); a real mesh is near that as far as its edges are.
    """
    if mesh.kind != "solid" or set(mesh.cells) != {"tetra"}:
        raise MeshError(f"{mesh.report.file}: material needs a tetrahedral mesh (this one holds "
                        f"{', '.join(sorted(mesh.cells))}); give raw stiffness and mass instead")
    tets = mesh.cells["tetra"]
    p = x[tets]
    volume = np.abs(np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0])) / 6
    pairs = np.sort(np.concatenate([tets[:, list(e)] for e in itertools.combinations(range(4), 2)]), axis=1)
    length2 = np.sum((x[pairs[:, 0]] - x[pairs[:, 1]]) ** 2, axis=1)
    edges, inverse = np.unique(pairs, axis=0, return_inverse=True)
    k = np.bincount(inverse.ravel(), weights=mat.young_modulus * np.tile(volume, 6) / length2, minlength=len(edges))
    springs.add(edges, k, kelvin_voigt(k, mat), "structural")
    return np.bincount(tets.ravel(), weights=np.repeat(mat.density * volume / 4, 4), minlength=len(x))


def bend_pairs(tris: np.ndarray) -> np.ndarray:
    """For every edge shared by exactly two triangles, the two vertices opposite it."""
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    opposite = np.concatenate([tris[:, 2], tris[:, 0], tris[:, 1]])
    _, inverse, counts = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    order = np.argsort(inverse, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])[counts == 2]
    return np.stack([opposite[order[starts]], opposite[order[starts + 1]]], axis=1)


def _unique(pair_lists, exclude=None) -> np.ndarray:
    """Distinct undirected pairs of ``pair_lists``, less self pairs and those in ``exclude``."""
    if not len(pair_lists):
        return np.zeros((0, 2), np.int64)
    pairs = np.unique(np.sort(np.concatenate(pair_lists).reshape(-1, 2), axis=1), axis=0)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    if exclude is not None and len(exclude):
        n = int(max(pairs.max(initial=0), exclude.max())) + 1
        ex = np.sort(exclude, axis=1)
        pairs = pairs[~np.isin(pairs[:, 0] * n + pairs[:, 1], ex[:, 0] * n + ex[:, 1])]
    return pairs


def fill_lattice(mesh: Mesh, x: np.ndarray, resolution: int):
    """Lattice nodes inside the closed shell ``mesh`` (at positions ``x``) and their springs.

    Returns (positions (l, 3), pairs by kind) with node indices following the shell's.
    """
    report = mesh.report
    if mesh.kind != "shell":
        raise MeshError(f"{report.file}: fill = \"lattice\" needs a closed surface of triangles or quads, "
                        "this file is a volume mesh (drop fill to simulate it as a solid)")
    if report.boundary_edges or report.non_manifold_edges:
        raise MeshError(f"{report.file}: fill = \"lattice\" needs a closed surface; this one has "
                        f"{report.boundary_edges} boundary and {report.non_manifold_edges} non-manifold edges")
    lo, hi = x.min(axis=0), x.max(axis=0)
    h = float((hi - lo).max()) / (resolution - 1)
    res = [int(np.floor(e / h + 1e-9)) + 1 for e in hi - lo]
    size = [(n - 1) * h for n in res]
    grid = lattice_points(0.5 * (lo + hi) - 0.5 * np.asarray(size), size, res)
    inside = np.abs(winding_number(grid, x, mesh.triangles())) > 0.5
    if not inside.any():
        raise MeshError(f"{report.file}: resolution {resolution} is too coarse: no lattice node lies inside the surface")
    index = np.full(len(grid), -1, np.int64)
    index[inside] = len(x) + np.arange(int(inside.sum()))
    pairs = {}
    for kind, p in zip(("structural", "shear"), lattice_springs(res)):
        p = index[p]
        pairs[kind] = p[(p >= 0).all(axis=1)]
    nodes = grid[inside]
    k = min(ATTACH_NEIGHBOURS, len(nodes))
    d2 = ((x[:, None, :] - nodes[None, :, :]) ** 2).sum(axis=2)
    near = np.argpartition(d2, k - 1, axis=1)[:, :k]
    surface = np.repeat(np.arange(len(x)), k)
    far = d2[surface, near.ravel()] > (1e-9 * h) ** 2  # a coincident pair would be a zero-length spring
    pairs["attach"] = np.stack([surface[far], len(x) + near.ravel()[far]], axis=1)
    return nodes, pairs


def winding_number(points: np.ndarray, vertices: np.ndarray, tris: np.ndarray, chunk: int = 2_000_000) -> np.ndarray:
    """Generalized winding number of a triangle surface at ``points`` (about ±1 inside, 0 outside)."""
    corners = vertices[tris]  # (t, 3, 3)
    out = np.empty(len(points))
    step = max(1, chunk // max(len(tris), 1))
    for s in range(0, len(points), step):
        r = corners[None, :, :, :] - points[s:s + step, None, None, :]  # (p, t, 3, 3)
        a, b, c = r[..., 0, :], r[..., 1, :], r[..., 2, :]
        la, lb, lc = (np.linalg.norm(v, axis=-1) for v in (a, b, c))
        num = np.einsum("ptk,ptk->pt", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ptk,ptk->pt", a, b) * lc + np.einsum("ptk,ptk->pt", a, c) * lb
               + np.einsum("ptk,ptk->pt", b, c) * la)
        out[s:s + step] = np.arctan2(num, den).sum(axis=1) / (2 * np.pi)
    return out
