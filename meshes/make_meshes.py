"""Write the small meshes the examples use, each in a different file format.

    python meshes/make_meshes.py               # writes out/meshes/ (in the repository)
    python meshes/make_meshes.py --out meshes  # overwrites the tracked files next to this script
    python meshes/make_meshes.py --out DIR     # anywhere else

- ``icosphere.stl``: unit sphere, icosahedron subdivided twice (162 vertices, 320 triangles);
  STL stores every triangle's corners, so loading it exercises the welding.
- ``torus.obj``: major radius 1, minor 0.35, 24 x 12 quads.
- ``cube_tets.msh``: unit cube [0, 1]^3, 4 x 4 x 4 cells each split into 6 tetrahedra around
  its main diagonal (Gmsh 2.2 format).
- ``blob.ply``: a closed bunny-like blob (an icosphere subdivided three times with its radius
  shaped into a body, a head and two ears), about 1 m long.
"""
import argparse
import itertools
from pathlib import Path

import meshio
import numpy as np

HERE = Path(__file__).resolve().parent
DEFAULT_OUT = HERE.parent / "out" / "meshes"  # the tracked meshes (HERE) only with --out meshes


def icosphere(subdivisions: int):
    """Unit icosphere: (vertices, triangles), outward-facing."""
    t = (1 + 5 ** 0.5) / 2
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
         [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
         [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    verts = [np.asarray(p, float) / np.linalg.norm(p) for p in v]
    faces = f
    for _ in range(subdivisions):
        middle = {}

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in middle:
                p = verts[a] + verts[b]
                verts.append(p / np.linalg.norm(p))
                middle[key] = len(verts) - 1
            return middle[key]

        faces = [g for a, b, c in faces
                 for g in ([a, mid(a, b), mid(c, a)], [b, mid(b, c), mid(a, b)], [c, mid(c, a), mid(b, c)],
                           [mid(a, b), mid(b, c), mid(c, a)])]
    return np.array(verts), np.array(faces, dtype=np.int64)


def torus(major=1.0, minor=0.35, n_major=24, n_minor=12):
    u, w = np.meshgrid(np.linspace(0, 2 * np.pi, n_major, endpoint=False),
                       np.linspace(0, 2 * np.pi, n_minor, endpoint=False), indexing="ij")
    r = major + minor * np.cos(w)
    pts = np.stack([r * np.cos(u), minor * np.sin(w), r * np.sin(u)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    at = lambda a, b: (a % n_major) * n_minor + b % n_minor  # noqa: E731
    quads = np.stack([at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)], axis=-1).reshape(-1, 4)
    return pts, quads


def tet_cube(n=4):
    g = np.linspace(0, 1, n + 1)
    z, y, x = np.meshgrid(g, g, g, indexing="ij")
    pts = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    node = lambda i, j, k: (k * (n + 1) + j) * (n + 1) + i  # noqa: E731
    tets = []
    for i, j, k in itertools.product(range(n), repeat=3):
        corner = {(a, b, c): node(i + a, j + b, k + c) for a, b, c in itertools.product((0, 1), repeat=3)}
        for perm in itertools.permutations(range(3)):  # paths 0 -> 7 along the axes in each order
            step = [0, 0, 0]
            path = [corner[tuple(step)]]
            for axis in perm:
                step[axis] = 1
                path.append(corner[tuple(step)])
            tets.append(path)
    return pts, np.array(tets, dtype=np.int64)


def blob():
    v, f = icosphere(3)
    bumps = [((0.8, 0.45, 0.0), 0.35, 0.12),  # head, forward and up
             ((0.3, 0.9, 0.4), 0.7, 0.05), ((0.3, 0.9, -0.4), 0.7, 0.05)]  # ears
    r = np.ones(len(v))
    for centre, height, width in bumps:
        c = np.asarray(centre) / np.linalg.norm(centre)
        r += height * np.exp(-((v - c) ** 2).sum(axis=1) / width)
    pts = v * r[:, None] * np.array([0.45, 0.4, 0.35])  # an egg-shaped body, about 1 m long with the head
    return pts, f


def parse_args(argv=None):
    """The command line; ``args.out`` is the folder to write (a :class:`~pathlib.Path`)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT,
                    help="folder for the meshes (default out/meshes of the repository; "
                         "--out meshes overwrites the tracked files)")
    return ap.parse_args(argv)


def main(argv=None):
    out = parse_args(argv).out
    out.mkdir(parents=True, exist_ok=True)
    for name, (pts, cells), kind, options in [
            ("icosphere.stl", icosphere(2), "triangle", {"binary": False}), ("torus.obj", torus(), "quad", {}),
            ("cube_tets.msh", tet_cube(), "tetra", {"file_format": "gmsh22", "binary": False}),
            ("blob.ply", blob(), "triangle", {"binary": False})]:
        tags = [np.ones(len(cells), np.int32)]  # Gmsh wants physical and geometrical tags per cell
        mesh = meshio.Mesh(pts, [(kind, cells.astype(np.int32))],
                           cell_data={"gmsh:physical": tags, "gmsh:geometrical": tags} if kind == "tetra" else {})
        path = out / name
        meshio.write(path, mesh, **options)
        print(f"{path}: {len(pts)} vertices, {len(cells)} {kind} cells, {path.stat().st_size / 1024:.0f} KiB")


if __name__ == "__main__":
    main()
