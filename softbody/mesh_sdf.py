"""Signed distance grids of triangle meshes, for ``mesh`` colliders (NumPy, no Taichi).

A mesh collider is a cubic-cell grid of distance values over the mesh's bounding box padded by
a margin.  Each grid value is the exact distance to the nearest triangle; its sign comes from
the angle-weighted pseudo-normal of the nearest feature (face, edge or vertex) when the surface
is closed (every edge shared by exactly two faces), negative inside.  An open surface (boundary
edges) or a non-manifold one keeps the *unsigned* distance, so a thin sheet is touched from both
sides by nodes closer to it than their radius.

Between grid points the distance is trilinear (:func:`sample`, mirrored by the Taichi kernel in
``kernels/contact.py``); beyond the grid it is the value at the nearest grid point plus the
distance to the grid box, which is larger than the margin, so no node touches there.

Exact distances are found by an octree descent over the grid: a box of grid points keeps only
the triangles that can be nearest to one of its points (from their exact distance to the box's
centre), and is split in eight while it has more than ``LEAF_PAIRS`` point-triangle pairs; the
leaves are evaluated in chunks that bound memory.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: a box of the grid is split in eight while it has more (point, candidate triangle) pairs than this
LEAF_PAIRS = 1 << 15
#: largest number of (point, triangle) pairs evaluated at once (about 60 MB of temporaries)
PAIRS = 1 << 18
#: largest number of grid points a mesh collider may have (64 MB as float32)
MAX_POINTS = 1 << 24


@dataclass
class SdfGrid:
    """A distance grid: ``values[i, j, l]`` at ``origin + h (i, j, l)`` (m), in the mesh's frame."""

    values: np.ndarray  # (nx, ny, nz) float64, signed distance (m)
    origin: np.ndarray  # (3,) position of grid point (0, 0, 0) (m)
    h: float  # cell size (m)
    signed: bool  # False for an open (or non-manifold) surface: unsigned distance

    @property
    def nbytes(self) -> int:
        return int(self.values.nbytes)


def build_grid(points: np.ndarray, tris: np.ndarray, resolution: int, margin: float, signed: bool) -> SdfGrid:
    """Distance grid of a triangle mesh.

    Parameters
    ----------
    points : (n, 3) float64 vertices; tris : (t, 3) int vertex indices
    resolution : int
        cells along the longest side of the mesh's bounding box (the cell size h is that side / resolution)
    margin : float
        padding around the bounding box (m), rounded up to whole cells (at least one)
    signed : bool
        sign the distance (a closed, consistently oriented surface) or keep it unsigned

    Returns
    -------
    SdfGrid

    Raises
    ------
    ValueError
        when the grid would exceed :data:`MAX_POINTS` points.
    """
    lo, hi = points.min(axis=0), points.max(axis=0)
    h = float((hi - lo).max()) / resolution
    pad = max(1, math.ceil(margin / h))
    cells = np.ceil((hi - lo) / h - 1e-9).astype(np.int64) + 2 * pad
    shape = tuple(int(c) + 1 for c in cells)
    if math.prod(shape) > MAX_POINTS:
        raise ValueError(f"the distance grid would have {shape[0]} x {shape[1]} x {shape[2]} points, more than "
                         f"{MAX_POINTS}; lower resolution or margin")
    origin = 0.5 * (lo + hi) - 0.5 * h * cells  # centred, so a flat mesh lies on a grid plane
    axes = [origin[k] + h * np.arange(shape[k]) for k in range(3)]
    dist = np.empty(shape)
    nearest = np.empty(shape, dtype=np.int64)
    tri = _Triangles.of(points[tris[:, 0]], points[tris[:, 1]], points[tris[:, 2]])
    stack = [((0, 0, 0), shape, np.arange(len(tris)))]
    while stack:  # octree descent: each box keeps the triangles that can be nearest to one of its points
        start, size, cand = stack.pop()
        box = [ax[s0:s0 + n] for ax, s0, n in zip(axes, start, size)]
        lo_b, hi_b = np.array([x[0] for x in box]), np.array([x[-1] for x in box])
        centre, reach = 0.5 * (lo_b + hi_b), 0.5 * float(np.linalg.norm(hi_b - lo_b))
        dc = np.sqrt(_sq_dist(centre[None], tri.take(cand)))[0]
        cand = cand[dc <= dc.min() + 2 * reach + 1e-9 * h]
        count = math.prod(size)
        if count * len(cand) > LEAF_PAIRS and max(size) > 1:
            half = [(n + 1) // 2 for n in size]
            for corner in np.ndindex(2, 2, 2):
                s0 = [st + (hf if k else 0) for st, hf, k in zip(start, half, corner)]
                n = [(hf if not k else sz - hf) for hf, sz, k in zip(half, size, corner)]
                if min(n) > 0:
                    stack.append((tuple(s0), tuple(n), cand))
            continue
        p = np.stack(np.meshgrid(*box, indexing="ij"), axis=-1).reshape(-1, 3)
        d, t = _nearest(p, tri.take(cand))
        sl = tuple(slice(s0, s0 + n) for s0, n in zip(start, size))
        dist[sl] = d.reshape(size)
        nearest[sl] = cand[t].reshape(size)
    if signed:
        grid_points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        dist *= _sign(grid_points, points, tris, nearest.ravel()).reshape(shape)
    return SdfGrid(values=dist, origin=origin, h=h, signed=signed)


def _nearest(p: np.ndarray, tri: "_Triangles"):
    """Distance from each point of ``p`` to the nearest triangle of ``tri`` and that triangle's index."""
    best = np.full(len(p), np.inf)
    arg = np.zeros(len(p), dtype=np.int64)
    step = max(1, PAIRS // max(len(p), 1))
    for t0 in range(0, len(tri.a), step):
        d = _sq_dist(p, tri.take(slice(t0, t0 + step)))
        k = d.argmin(axis=1)
        dk = d[np.arange(len(p)), k]
        better = dk < best
        best[better], arg[better] = dk[better], k[better] + t0
    return np.sqrt(best), arg


@dataclass(frozen=True)
class _Triangles:
    """Triangles (a, b, c) with what :func:`_sq_dist` needs of each made once: the unit normal ``n`` and, per
    edge (v0, v1) of (a, b), (b, c), (c, a), ``v0 - a``, ``e = v1 - v0``, ``e x n`` and ``e . e``.  The grid's
    octree asks for the distances to subsets thousands of times; making these per call was most of a
    48-cell grid's 6.9 s."""

    a: np.ndarray
    n: np.ndarray
    edges: tuple  # of (v0 - a, e, e x n, e . e), each indexed like a

    @classmethod
    def of(cls, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> "_Triangles":
        n = np.cross(b - a, c - a)
        n /= np.linalg.norm(n, axis=1)[:, None]
        edges = []
        for v0, v1 in ((a, b), (b, c), (c, a)):
            e = v1 - v0
            edges.append((v0 - a, e, np.cross(e, n), np.einsum("ij,ij->i", e, e)))
        return cls(a, n, tuple(edges))

    def take(self, idx) -> "_Triangles":
        """The triangles ``idx`` (an index array or a slice)."""
        return _Triangles(self.a[idx], self.n[idx], tuple(tuple(x[idx] for x in edge) for edge in self.edges))


def _sq_dist(p: np.ndarray, tri: _Triangles) -> np.ndarray:
    """Squared distances (m, t) from points ``p`` (m, 3) to triangles ``tri`` (t).

    The face's plane distance where p projects inside the triangle, else the nearest of its
    three edges (as segments); components are kept as (m, t) arrays to spare temporaries.
    """
    a, n = tri.a, tri.n
    rel = [p[:, None, k] - a[None, :, k] for k in range(3)]  # p - a, (m, t) per component
    plane = sum(rel[k] * n[:, k] for k in range(3))
    inside = np.ones(plane.shape, dtype=bool)
    edge_sq = np.full(plane.shape, np.inf)
    for d0, e, out, ee in tri.edges:  # out: in the face's plane, pointing away from the triangle
        off = [rel[k] - d0[:, k] for k in range(3)]  # p - v0
        inside &= sum(off[k] * out[:, k] for k in range(3)) <= 0
        t = np.clip(sum(off[k] * e[:, k] for k in range(3)) / ee, 0.0, 1.0)
        edge_sq = np.minimum(edge_sq, sum((off[k] - t * e[:, k]) ** 2 for k in range(3)))
    return np.where(inside, plane * plane, edge_sq)


def closest_point(p, a, b, c):
    """Closest point of triangle (a, b, c) to p, and its barycentric weights (..., 3), broadcasting.

    The Voronoi regions of the triangle's vertices, edges and face are told apart as in
    Ericson, *Real-Time Collision Detection* (2005), section 5.1.5; weights outside the nearest
    feature are exactly 0.
    """
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    bp, cp = p - b, p - c
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        face_v, face_w = vb / denom, vc / denom
        t_ab, t_ac = d1 / (d1 - d3), d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    zero, one = np.zeros_like(va), np.ones_like(va)
    # (u, v, w) per region, first match wins: vertex a, b, c, edge ab, ac, bc, face
    regions = [
        ((d1 <= 0) & (d2 <= 0), (one, zero, zero)),
        ((d3 >= 0) & (d4 <= d3), (zero, one, zero)),
        ((d6 >= 0) & (d5 <= d6), (zero, zero, one)),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), (1 - t_ab, t_ab, zero)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), (1 - t_ac, zero, t_ac)),
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), (zero, 1 - t_bc, t_bc)),
    ]
    conds = [r[0] for r in regions]
    u, v, w = (np.select(conds, [r[1][k] for r in regions], face)
               for k, face in enumerate((1 - face_v - face_w, face_v, face_w)))
    q = a + v[..., None] * ab + w[..., None] * ac
    return q, np.stack([u, v, w], axis=-1)


def _dot(x, y):
    return np.einsum("...k,...k->...", x, y)


def _sign(p: np.ndarray, points: np.ndarray, tris: np.ndarray, nearest: np.ndarray) -> np.ndarray:
    """+1 outside, -1 inside a closed surface: the side of the nearest feature's pseudo-normal."""
    a, b, c = (points[tris[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    volume = np.einsum("ij,ij->", a, n) / 6.0
    n /= np.linalg.norm(n, axis=1)[:, None]
    if volume < 0:  # faces wound inward: flip so the normals point out
        n = -n
    # vertex pseudo-normals: face normals weighted by the face's angle at the vertex
    vertex_n = np.zeros_like(points)
    for k in range(3):
        e1 = points[tris[:, (k + 1) % 3]] - points[tris[:, k]]
        e2 = points[tris[:, (k + 2) % 3]] - points[tris[:, k]]
        cos = _dot(e1, e2) / (np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1))
        np.add.at(vertex_n, tris[:, k], np.arccos(np.clip(cos, -1, 1))[:, None] * n)
    # edge pseudo-normals: the sum of the two faces' normals; edge k of a face is opposite vertex k
    edges = np.concatenate([tris[:, [1, 2]], tris[:, [2, 0]], tris[:, [0, 1]]])
    _, inverse = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True)
    inverse = inverse.ravel()
    edge_sum = np.zeros((inverse.max() + 1, 3))
    np.add.at(edge_sum, inverse, np.concatenate([n, n, n]))
    edge_n = edge_sum[inverse].reshape(3, len(tris), 3)

    t = nearest
    q, bary = closest_point(p, a[t], b[t], c[t])
    zeros = bary == 0
    count = zeros.sum(axis=1)
    vertex = np.argmax(bary, axis=1)  # the vertex with weight 1, when two weights are 0
    edge = np.argmax(zeros, axis=1)  # the vertex opposite the edge, when one weight is 0
    pseudo = np.select([count[:, None] == 2, count[:, None] == 1],
                       [vertex_n[tris[t, vertex]], edge_n[edge, t]], n[t])
    return np.where(_dot(p - q, pseudo) < 0, -1.0, 1.0)


def sample(grid: SdfGrid, q: np.ndarray) -> np.ndarray:
    """Distance at points ``q`` (m, 3) of the grid's frame: trilinear inside, + distance to the box outside."""
    shape = np.array(grid.values.shape)
    u = (np.atleast_2d(q) - grid.origin) / grid.h
    uc = np.clip(u, 0, shape - 1)
    cell = np.minimum(np.floor(uc).astype(np.int64), shape - 2)
    w = uc - cell
    phi = np.zeros(len(u))
    for corner in np.ndindex(2, 2, 2):
        d = np.array(corner)
        weight = np.prod(np.where(d, w, 1 - w), axis=1)
        i, j, l = (cell + d).T
        phi += weight * grid.values[i, j, l]
    return phi + grid.h * np.linalg.norm(u - uc, axis=1)
