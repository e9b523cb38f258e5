"""Collider specs -> :class:`~softbody.colliders.ColliderArrays` (a mesh collider's file and distance grid included)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..colliders import KINDS, ColliderArrays, frame_from_y, euler_xyz
from ..errors import SceneError
from ..mesh_sdf import build_grid
from .mesh import transform
from .meshfile import MeshError, load_mesh


def collider_arrays(spec, scene=None, where: str = "collider") -> ColliderArrays:
    """Convert a collider spec from the scene into :class:`ColliderArrays`.

    A mesh collider reads its file relative to ``scene.base_dir`` and sizes its default margin by
    the scene's largest body radius; its problems are :class:`SceneError` at ``where``.
    """
    p = np.zeros(4)
    sdf = mesh = None
    if spec.shape == "plane":
        c0, R0 = np.asarray(spec.point, float), frame_from_y(spec.normal)
    elif spec.shape == "sphere":
        c0, R0 = np.asarray(spec.center, float), np.eye(3)
        p[0] = spec.radius
    elif spec.shape == "box":
        c0, R0 = np.asarray(spec.center, float), euler_xyz(spec.rotation)
        p[:3] = spec.half_extents
    elif spec.shape == "mesh":
        R0 = np.eye(3)
        c0, sdf, mesh = _mesh_collider(spec, scene, where)
        p[0], p[1:] = sdf.h, sdf.origin
    else:
        a, b = np.asarray(spec.a, float), np.asarray(spec.b, float)
        c0, R0 = 0.5 * (a + b), frame_from_y(b - a)
        p[0], p[1] = spec.radius, 0.5 * np.linalg.norm(b - a)
    return ColliderArrays(name=spec.name, kind=KINDS[spec.shape], c0=c0, R0=R0, p=p,
                          v=np.asarray(spec.velocity, float), w=np.asarray(spec.angular_velocity, float),
                          k=spec.stiffness, c=spec.damping, mu=spec.friction, sdf=sdf, mesh=mesh,
                          response=spec.response, e=spec.restitution,
                          beta=scene.impulse.beta if scene is not None else 0.0,
                          slop=scene.impulse.slop if scene is not None else 0.0)


def _mesh_collider(spec, scene, where: str):
    """(centre, distance grid, local (points, triangles)) of a mesh collider spec."""
    base = scene.base_dir if scene is not None else Path(".")
    path = Path(spec.file) if Path(spec.file).is_absolute() else base / spec.file
    try:
        m = load_mesh(path)
        if m.kind != "shell":
            raise MeshError(f"{path}: holds a volume mesh (tetrahedra or hexahedra); a mesh collider needs "
                            "a surface of triangles or quads")
    except MeshError as e:
        raise _error(scene, f"{where}.file", str(e)) from None
    x = transform(m.points, spec.scale, spec.rotate, spec.translate)
    c0 = 0.5 * (x.min(axis=0) + x.max(axis=0))
    tris = m.triangles()
    h = float(np.ptp(x, axis=0).max()) / spec.resolution
    radius = max((b.radius for b in scene.body), default=0.0) if scene is not None else 0.0
    margin = spec.margin if spec.margin is not None else 3 * h + radius
    closed = not (m.report.boundary_edges or m.report.non_manifold_edges)
    try:
        sdf = build_grid(x - c0, tris, spec.resolution, margin, signed=closed)
    except ValueError as e:
        raise _error(scene, f"{where}.resolution", str(e)) from None
    return c0, sdf, (x - c0, tris)


def _error(scene, path: str, message: str):
    return scene.error(path, message) if scene is not None else SceneError(f"{path}: {message}")
