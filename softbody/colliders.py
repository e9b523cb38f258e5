"""Rigid colliders as plain arrays: pose over time and surface geometry for output.

A collider is stored in its own local frame: centre ``c0``, rotation ``R0`` and shape
parameters.  Its pose at time t is ``c(t) = c0 + v t`` and ``R(t) = Rot(w t) R0`` (a constant
angular velocity ``w`` about its centre).  Local frames:

- plane: the plane y = 0 through the centre (the scene's ``point``), normal +y
- sphere: radius ``p[0]``
- box: half extents ``p[0:3]``
- capsule: the segment y in [-p[1], p[1]] swept by radius ``p[0]``
- mesh: the file's triangles (``mesh``, scaled, rotated and translated, less the centre of their
  bounding box, which is ``c0``) with a distance grid ``sdf`` (see :mod:`softbody.mesh_sdf`) of
  cell size ``p[0]`` whose grid point (0, 0, 0) is at ``p[1:4]``

NumPy code reads these through the named properties of :class:`ShapeParameters` (``radius``,
``half_extents``, ``half_length``, ``cell_size``, ``grid_origin``); the kernels read the packed ``p``.

Signed distances are evaluated in the Taichi kernels (``kernels/contact.py``); this module
prepares the arrays and the surface meshes that are written next to the bodies, and gives a
NumPy reference of the distances (:meth:`ColliderArrays.signed_distance`).
Nothing here imports Taichi or the scene; :mod:`softbody.builders.colliders` turns collider specs into these arrays.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from .mesh_sdf import SdfGrid, sample

PLANE, SPHERE, BOX, CAPSULE, MESH = 0, 1, 2, 3, 4
KINDS = {"plane": PLANE, "sphere": SPHERE, "box": BOX, "capsule": CAPSULE, "mesh": MESH}


class ShapeParameters:
    """Named, read-only views of a shape's packed parameters ``p`` (conventions: module docstring).

    Mixed into :class:`ColliderArrays` and :class:`softbody.builders.rigid.RigidArrays` (which need
    ``name``, ``kind`` and ``p``); each refuses a shape without that parameter (AttributeError).
    NumPy code reads these; the kernels read the packed ``p``.
    """

    @property
    def radius(self) -> float:
        """Sphere or capsule radius (m): ``p[0]``."""
        return self._shape_param("radius", (SPHERE, CAPSULE))[0]

    @property
    def half_extents(self) -> np.ndarray:
        """Box half extents along the local axes (m), a read-only (3,) view: ``p[0:3]``."""
        return self._shape_param("half_extents", (BOX,))[0:3]

    @property
    def half_length(self) -> float:
        """Capsule half length (m): its segment is y in [-half_length, half_length], ``p[1]``."""
        return self._shape_param("half_length", (CAPSULE,))[1]

    @property
    def cell_size(self) -> float:
        """Mesh distance grid cell size (m): ``p[0]``."""
        return self._shape_param("cell_size", (MESH,))[0]

    @property
    def grid_origin(self) -> np.ndarray:
        """Mesh distance grid point (0, 0, 0) in the local frame (m), a read-only (3,) view: ``p[1:4]``."""
        return self._shape_param("grid_origin", (MESH,))[1:4]

    def _shape_param(self, what: str, kinds) -> np.ndarray:
        """A read-only view of ``p``, after checking that this shape (one of ``kinds``) has ``what``."""
        if self.kind not in kinds:
            shape = next((name for name, k in KINDS.items() if k == self.kind), str(self.kind))
            raise AttributeError(f"{shape} {self.name!r} has no {what}")
        view = self.p.view()
        view.flags.writeable = False
        return view


@dataclass
class ColliderArrays(ShapeParameters):
    """One collider: kind, local frame, motion and contact parameters (float64)."""

    name: str
    kind: int
    c0: np.ndarray  # (3,) centre at t = 0 (m)
    R0: np.ndarray  # (3, 3) local-to-world rotation at t = 0
    p: np.ndarray  # (4,) shape parameters (m), see module docstring
    v: np.ndarray  # (3,) linear velocity (m/s)
    w: np.ndarray  # (3,) angular velocity about the centre (rad/s)
    k: float  # penalty stiffness (N/m)
    c: float  # penalty damping (N s/m)
    mu: float  # Coulomb friction coefficient
    sdf: Optional[SdfGrid] = None  # mesh: distance grid in the local frame
    mesh: Optional[Tuple[np.ndarray, np.ndarray]] = None  # mesh: local points (n, 3), triangles (t, 3)
    response: str = "penalty"  # soft nodes: "penalty" (a force), "impulse" (velocity) or "projection" (position)
    e: float = 0.0  # impulse response: restitution
    beta: float = 0.0  # impulse response: Baumgarte rate (1/s) and slop (m), from the scene's [impulse]
    slop: float = 0.0

    @property
    def moving(self) -> bool:
        return bool(np.any(self.v) or np.any(self.w))

    def pose(self, t: float):
        """World centre and rotation at time ``t``."""
        return self.c0 + self.v * t, rotation_vector(self.w * t) @ self.R0

    def signed_distance(self, x: np.ndarray, t: float = 0.0) -> np.ndarray:
        """Signed distance (m) of world points ``x`` (n, 3) at time ``t`` (NumPy reference)."""
        c, R = self.pose(t)
        q = (np.atleast_2d(x) - c) @ R  # world -> local: R^T (x - c)
        if self.kind == PLANE:
            return q[:, 1]
        if self.kind == SPHERE:
            return np.linalg.norm(q, axis=1) - self.radius
        if self.kind == MESH:
            return sample(self.sdf, q)
        if self.kind == BOX:
            d = np.abs(q) - self.half_extents
            return np.linalg.norm(np.maximum(d, 0), axis=1) + np.minimum(d.max(axis=1), 0)
        seg = np.zeros_like(q)
        seg[:, 1] = np.clip(q[:, 1], -self.half_length, self.half_length)
        return np.linalg.norm(q - seg, axis=1) - self.radius


def rotation_vector(r: np.ndarray) -> np.ndarray:
    """Rotation matrix of rotation vector ``r`` (axis * angle, rad), by Rodrigues' formula."""
    angle = float(np.linalg.norm(r))
    if angle < 1e-15:
        return np.eye(3)
    k = np.asarray(r) / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def euler_xyz(degrees) -> np.ndarray:
    """Rotation about x, then y, then z (angles in degrees)."""
    rx, ry, rz = (rotation_vector(np.eye(3)[a] * np.radians(d)) for a, d in enumerate(degrees))
    return rz @ ry @ rx


def frame_from_y(axis) -> np.ndarray:
    """A rotation taking local +y onto ``axis``."""
    y = np.asarray(axis, dtype=np.float64)
    y = y / np.linalg.norm(y)
    helper = np.array([1.0, 0, 0]) if abs(y[0]) < 0.9 else np.array([0, 0, 1.0])
    x = cross3(y, helper)
    x /= np.linalg.norm(x)
    z = cross3(x, y)
    return np.stack([x, y, z], axis=1)


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.cross of two 3-vectors, the same products and differences in the same order (so the same bits),
    without its general machinery (a tenth of the time: a sweep builds thousands of colliders)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


@functools.lru_cache(maxsize=64)
def _uv_sphere(n_lat: int = 12, n_lon: int = 24, stretch: float = 0.0):
    """Unit sphere triangles; with ``stretch`` > 0 the halves move apart along y (a capsule).

    Made once per shape (a frame draws every rigid ball), so the arrays are read-only.
    """
    lat = np.linspace(0, np.pi, n_lat + 1)
    lon = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    if stretch:  # duplicate the equator ring so the two halves can separate
        lat = np.concatenate([lat[: n_lat // 2 + 1], lat[n_lat // 2:]])
    rows = []
    for r, th in enumerate(lat):
        ring = np.stack([np.sin(th) * np.cos(lon), np.cos(th) * np.ones_like(lon), np.sin(th) * np.sin(lon)], 1)
        if stretch:
            ring[:, 1] += stretch if r <= n_lat // 2 else -stretch
        rows.append(ring)
    pts = np.concatenate(rows)
    m = len(lon)
    tris = []
    for r in range(len(lat) - 1):
        a = r * m + np.arange(m)
        b = r * m + (np.arange(m) + 1) % m
        tris += [np.stack([a, a + m, b], 1), np.stack([b, a + m, b + m], 1)]
    tris = np.concatenate(tris)
    pts.flags.writeable = tris.flags.writeable = False
    return pts, tris


def surface(col: ColliderArrays, extent: float):
    """Local-frame surface of a collider (or a rigid body, same shapes): (points (n, 3), triangles (t, 3)).

    ``extent`` is the half size of the square drawn for an (infinite) plane.
    """
    if col.kind == PLANE:
        e = extent
        pts = np.array([[-e, 0, -e], [e, 0, -e], [e, 0, e], [-e, 0, e]], float)
        return pts, np.array([[0, 2, 1], [0, 3, 2]])
    if col.kind == SPHERE:
        pts, tris = _uv_sphere()
        return pts * col.radius, tris
    if col.kind == MESH:
        return col.mesh
    if col.kind == BOX:
        corners = np.array([[x, y, z] for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)], float)
        quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
        tris = np.array([[q[0], q[1], q[2]] for q in quads] + [[q[0], q[2], q[3]] for q in quads])
        return corners * col.half_extents, tris
    pts, tris = _uv_sphere(stretch=col.half_length / col.radius)
    return pts * col.radius, tris


def world_surface(col: ColliderArrays, extent: float, t: float):
    """Surface of ``col`` posed at time ``t`` in world coordinates."""
    pts, tris = surface(col, extent)
    c, R = col.pose(t)
    return pts @ R.T + c, tris


def bounding_radius(c) -> float:
    """The radius about its centre that holds collider c (0 for a plane, tested as a half space)."""
    if c.kind == SPHERE:
        return c.radius
    if c.kind == CAPSULE:
        return c.radius + c.half_length
    if c.kind == BOX:
        return float(np.linalg.norm(c.half_extents))
    if c.kind == MESH:
        return float(np.linalg.norm(c.mesh[0], axis=1).max())
    return 0.0
