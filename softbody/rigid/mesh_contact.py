"""Rigid bodies against ``mesh`` colliders, through the collider's signed distance grid.

The grid is the one the soft path uses (:mod:`softbody.mesh_sdf`, sampled by the same trilinear
ti.func, ``kernels.contact.make_grid_distance``: distance and normalised gradient).  A body is
tested at sample points with a radius: a sphere at its centre (radius r), a capsule at its two cap
centres (r), a box at its eight corners (0).  A sample at distance phi gives a contact of depth
r - phi, normal the grid's gradient there (from the mesh to the body), at the point midway between
the surfaces, kept down to depth -margin; a box keeps its four deepest corners (the lower corner
first on a tie), as against a plane.  Feature ids: the corner (0-7) or the end (0, 1); 0 for a
sphere.

What this does not see: a mesh edge or spike that pokes into a box face or a capsule's side between
its sample points (the grid is sampled only there), and detail finer than the grid's cell.
"""
import taichi as ti

from ..colliders import BOX, CAPSULE, SPHERE
from ..kernels.contact import make_grid_distance
from .layout import MAX_POINTS


def make_mesh_collide(f, grids, mesh_ids, narrow):
    """ti.func ``mesh_collide(ci, cc, Rc, pc, kb, pb, cb, Rb, margin) -> (count, P, N, D, F)``.

    ``grids`` are the distance-grid fields of the mesh colliders whose indices are ``mesh_ids``
    (compile-time); ``pc`` the collider's parameters (cell size, grid origin); ``cc``, ``Rc`` its pose;
    ``narrow`` the namespace of :func:`.narrow.make_narrow` (its row helpers and the deepest-corner pick).
    """
    grid_distance = make_grid_distance()
    set_row, deepest_corners = narrow.set_row, narrow.deepest_corners

    @ti.func
    def sample(ci, cc, Rc, pc, s):
        """(phi, world normal) of the mesh collider ci at world point s."""
        phi = ti.cast(0.0, f)
        n = ti.Vector([0.0, 1.0, 0.0], dt=f)
        q = Rc.transpose() @ (s - cc)
        for m in ti.static(range(len(mesh_ids))):
            if ci == mesh_ids[m]:
                phi, nl = grid_distance(grids[m], pc, q)
                n = Rc @ nl
        return phi, n

    @ti.func
    def mesh_collide(ci, cc, Rc, pc, kb, pb, cb, Rb, margin):
        cnt = 0
        P = ti.Matrix.zero(f, MAX_POINTS, 3)
        N = ti.Matrix.zero(f, MAX_POINTS, 3)
        D = ti.Vector.zero(f, MAX_POINTS)
        F = ti.Vector.zero(ti.i32, MAX_POINTS)
        if kb == SPHERE or kb == CAPSULE:
            ends = 1 if kb == SPHERE else 2
            for k in range(ends):
                s = cb
                if kb == CAPSULE:
                    s = cb + (pb[1] if k == 1 else -pb[1]) * ti.Vector([Rb[0, 1], Rb[1, 1], Rb[2, 1]], dt=f)
                phi, n = sample(ci, cc, Rc, pc, s)
                depth = pb[0] - phi
                if depth > -margin:
                    P = set_row(P, cnt, s - n * (pb[0] - 0.5 * depth))
                    N = set_row(N, cnt, n)
                    D[cnt] = depth
                    F[cnt] = k
                    cnt += 1
        elif kb == BOX:
            dc = ti.Vector.zero(f, 8)
            nc = ti.Matrix.zero(f, 8, 3)
            xc = ti.Matrix.zero(f, 8, 3)
            for k in ti.static(range(8)):
                local = ti.Vector([pb[0] if k & 1 else -pb[0], pb[1] if k & 2 else -pb[1],
                                   pb[2] if k & 4 else -pb[2]], dt=f)
                s = Rb @ local + cb
                phi, n = sample(ci, cc, Rc, pc, s)
                dc[k] = -phi
                xc = set_row(xc, k, s)
                nc = set_row(nc, k, n)
            cnt, P, N, D, F = deepest_corners(xc, nc, dc, margin)
        return cnt, P, N, D, F

    return mesh_collide
