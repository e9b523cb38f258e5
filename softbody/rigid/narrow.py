"""Contact generation in Taichi: the pair tests of :mod:`.contacts` as ti.funcs.

:func:`make_narrow` returns ``collide(ka, pa, ca, Ra, kb, pb, cb, Rb, margin) -> (count, P, N, D, F)``:
the contacts of shape a (kind ``ka``, parameters ``pa`` (4), centre ``ca``, rotation ``Ra``) and
shape b, at most :data:`MAX_POINTS`, as rows of ``P`` (points, 4 x 3), ``N`` (normals, 4 x 3)
and entries of ``D`` (depths, 4) and ``F`` (feature ids, 4 i32: which corner, end or clipped
point of the pair it is, the same from step to step while the pair touches alike; see
:data:`.boxbox.FEATURE_EDGE`).  The conventions and choices are those of
:func:`.contacts.collide`, which stays the NumPy reference: normals from a to b, depth > 0 for
overlap, points midway between the surfaces, contacts kept down to depth -margin, the same
preference of face over edge axes (``EDGE_REL``, ``EDGE_ABS``) in box-box, the same clipping and
4-point reduction, and the points in the same order.

Only the pairs of kinds a scene can meet are compiled (``pairs``), so a scene of boxes on a
plane does not pay for the capsule tests.  :func:`batch_kernel` runs ``collide`` over arrays of
poses, for tests.
"""

from types import SimpleNamespace

import taichi as ti

from ..colliders import BOX, CAPSULE, PLANE, SPHERE
from .boxbox import box_funcs
from .layout import MAX_POINTS

#: every pair of kinds (sorted) that has a test
ALL_PAIRS = frozenset({(PLANE, SPHERE), (PLANE, BOX), (PLANE, CAPSULE), (SPHERE, SPHERE), (SPHERE, BOX),
                       (SPHERE, CAPSULE), (BOX, BOX), (BOX, CAPSULE), (CAPSULE, CAPSULE)})


def make_narrow(f, pairs=ALL_PAIRS) -> SimpleNamespace:
    """ti.funcs of contact generation in real type ``f``, compiled for the sorted kind pairs in ``pairs``."""
    pairs = frozenset(tuple(sorted(p)) for p in pairs) & ALL_PAIRS
    H = _helpers(f)
    S = _round_funcs(f, H)
    B = box_funcs(f, H, S)
    tests = _pair_funcs(f, H, S, B)
    collide = _collide_func(f, pairs, H, tests)
    return SimpleNamespace(collide=collide, column=H.column, row=H.row, set_row=H.set_row, V3=ti.types.vector(3, f),
                           deepest_corners=H.deepest_corners)


def _helpers(f) -> SimpleNamespace:
    """Small ti.funcs: sign, matrix columns and rows, an empty contact list, the deepest box corners."""

    @ti.func
    def sgn(x):
        out = ti.cast(0.0, f)
        if x > 0:
            out = 1.0
        elif x < 0:
            out = -1.0
        return out

    @ti.func
    def column(R, i):
        return ti.Vector([R[0, i], R[1, i], R[2, i]], dt=f)

    @ti.func
    def row(M, k):
        return ti.Vector([M[k, 0], M[k, 1], M[k, 2]], dt=f)

    @ti.func
    def set_row(M, k, v):
        for m in ti.static(range(3)):
            M[k, m] = v[m]
        return M

    @ti.func
    def empty():
        """(count, P, N, D, F) of no contact: points, normals, depths and feature ids (0 unless set)."""
        return (0, ti.Matrix.zero(f, MAX_POINTS, 3), ti.Matrix.zero(f, MAX_POINTS, 3), ti.Vector.zero(f, MAX_POINTS),
                ti.Vector.zero(ti.i32, MAX_POINTS))

    @ti.func
    def one(p, n, depth):
        """(count, P, N, D, F) of one contact: point p, normal n, depth."""
        cnt, P, N, D, F = empty()
        P = set_row(P, 0, p)
        N = set_row(N, 0, n)
        D[0] = depth
        return 1, P, N, D, F

    @ti.func
    def deepest_corners(xc, nc, dc, margin):
        """The contacts of a box's 8 corners (points ``xc``, normals ``nc`` (8 x 3), depths ``dc``): the
        MAX_POINTS deepest (the lower corner first on a tie) of those deeper than -margin, each at the
        point midway between the surfaces, its feature id the corner."""
        cnt, P, N, D, F = empty()
        used = ti.Vector.zero(ti.i32, 8)
        for _m in range(MAX_POINTS):
            best = -1
            for k in range(8):
                if not used[k] and (best < 0 or dc[k] > dc[best]):
                    best = k
            used[best] = 1
            if dc[best] > -margin:
                n = row(nc, best)
                P = set_row(P, cnt, row(xc, best) + 0.5 * dc[best] * n)
                N = set_row(N, cnt, n)
                D[cnt] = dc[best]
                F[cnt] = best
                cnt += 1
        return cnt, P, N, D, F

    return SimpleNamespace(sgn=sgn, column=column, row=row, set_row=set_row, empty=empty, one=one,
                           deepest_corners=deepest_corners)


def _round_funcs(f, H) -> SimpleNamespace:
    """ti.funcs of spheres and capsule axes: sphere-sphere, segment ends, closest points, sphere-box."""
    column = H.column

    @ti.func
    def sphere_sphere(ca, ra, cb, rb):
        d = cb - ca
        dist = d.norm()
        n = ti.Vector([0.0, 1.0, 0.0], dt=f)
        if dist > 1e-12:
            n = d / dist
        depth = ra + rb - dist
        return ca + n * (ra - 0.5 * depth), n, depth

    @ti.func
    def segment(p, c, R):
        y = column(R, 1)
        return c - y * p[1], c + y * p[1]

    @ti.func
    def closest_on_segment(x, s0, s1):
        d = s1 - s0
        t = ti.min(ti.max((x - s0).dot(d) / d.dot(d), 0.0), 1.0)
        return s0 + t * d

    @ti.func
    def segments_closest(p1, q1, p2, q2):
        """Closest points of segments p1q1 and p2q2 (Ericson 5.1.9), as :func:`.contacts._segments_closest`."""
        d1, d2, r = q1 - p1, q2 - p2, p1 - p2
        a, e, ff = d1.dot(d1), d2.dot(d2), d2.dot(r)
        c, b = d1.dot(r), d1.dot(d2)
        denom = a * e - b * b
        s = ti.cast(0.0, f)
        if denom > 1e-12 * a * e:
            s = ti.min(ti.max((b * ff - c * e) / denom, 0.0), 1.0)
        t = (b * s + ff) / e
        if t < 0.0:
            t = 0.0
            s = ti.min(ti.max(-c / a, 0.0), 1.0)
        elif t > 1.0:
            t = 1.0
            s = ti.min(ti.max((b - c) / a, 0.0), 1.0)
        return p1 + d1 * s, p2 + d2 * t

    @ti.func
    def sphere_box(ca, r, cb, R, h):
        """(point, normal from the sphere into the box, depth) of a sphere (centre ca, radius r) and a box."""
        q = R.transpose() @ (ca - cb)
        inside = ti.abs(q[0]) <= h[0] and ti.abs(q[1]) <= h[1] and ti.abs(q[2]) <= h[2]
        out_local = ti.Vector.zero(f, 3)
        closest = q
        depth = ti.cast(0.0, f)
        if inside:  # centre inside the box: leave through the nearest face
            ax = 0
            gap = h[0] - ti.abs(q[0])
            for k in ti.static(range(1, 3)):
                g = h[k] - ti.abs(q[k])
                if g < gap:
                    gap = g
                    ax = k
            s = 1.0 if q[ax] >= 0 else -1.0
            out_local[ax] = s
            closest[ax] = s * h[ax]
            depth = r + gap
        else:
            closest = ti.min(ti.max(q, -h), h)
            diff = q - closest
            dist = diff.norm()
            out_local = diff / dist
            depth = r - dist
        n = -(R @ out_local)
        on_box = cb + R @ closest
        return on_box - 0.5 * depth * n, n, depth

    return SimpleNamespace(sphere_sphere=sphere_sphere, segment=segment, closest_on_segment=closest_on_segment,
                           segments_closest=segments_closest, sphere_box=sphere_box)


def _plane_funcs(f, H, S) -> dict:
    """The pair tests of a plane (the lower kind) with a sphere, a box and a capsule, as :func:`_pair_funcs`."""
    column, set_row, empty, one, deepest_corners = H.column, H.set_row, H.empty, H.one, H.deepest_corners
    segment = S.segment

    @ti.func
    def plane_sphere(p0, c0, R0, p1, c1, R1, margin):
        n = column(R0, 1)
        r = p1[0]
        depth = r - (c1 - c0).dot(n)
        return one(c1 - n * (r - 0.5 * depth), n, depth)

    @ti.func
    def plane_box(p0, c0, R0, p1, c1, R1, margin):
        n = column(R0, 1)
        h = ti.Vector([p1[0], p1[1], p1[2]], dt=f)
        corners = ti.Matrix.zero(f, 8, 3)
        normals = ti.Matrix.zero(f, 8, 3)
        dc = ti.Vector.zero(f, 8)
        for k in ti.static(range(8)):
            local = ti.Vector([h[0] if k & 1 else -h[0], h[1] if k & 2 else -h[1],
                               h[2] if k & 4 else -h[2]], dt=f)
            x = R1 @ local + c1
            corners = set_row(corners, k, x)
            normals = set_row(normals, k, n)
            dc[k] = -(x - c0).dot(n)
        return deepest_corners(corners, normals, dc, margin)

    @ti.func
    def plane_capsule(p0, c0, R0, p1, c1, R1, margin):
        cnt, P, N, D, F = empty()
        n = column(R0, 1)
        r = p1[0]
        s0, s1 = segment(p1, c1, R1)
        for k in ti.static(range(2)):
            s = s0 if k == 0 else s1
            depth = r - (s - c0).dot(n)
            P = set_row(P, k, s - n * (r - 0.5 * depth))
            N = set_row(N, k, n)
            D[k] = depth
            F[k] = k  # the end
        return 2, P, N, D, F

    return {(PLANE, SPHERE): plane_sphere, (PLANE, BOX): plane_box, (PLANE, CAPSULE): plane_capsule}


def _pair_funcs(f, H, S, B) -> dict:
    """One ti.func a pair of kinds (the lower kind first): ``(p0, c0, R0, p1, c1, R1, margin) -> (count, P, N, D, F)``,
    before the margin filter (:func:`_collide_func`)."""
    set_row, empty, one = H.set_row, H.empty, H.one
    sphere_sphere, segment, closest_on_segment, segments_closest, sphere_box = (
        S.sphere_sphere, S.segment, S.closest_on_segment, S.segments_closest, S.sphere_box)
    planes = _plane_funcs(f, H, S)

    @ti.func
    def sphere_pair(p0, c0, R0, p1, c1, R1, margin):
        p, n, depth = sphere_sphere(c0, p0[0], c1, p1[0])
        return one(p, n, depth)

    @ti.func
    def sphere_box_pair(p0, c0, R0, p1, c1, R1, margin):
        p, n, depth = sphere_box(c0, p0[0], c1, R1, ti.Vector([p1[0], p1[1], p1[2]], dt=f))
        return one(p, n, depth)

    @ti.func
    def sphere_capsule(p0, c0, R0, p1, c1, R1, margin):
        s0, s1 = segment(p1, c1, R1)
        p, n, depth = sphere_sphere(c0, p0[0], closest_on_segment(c0, s0, s1), p1[0])
        return one(p, n, depth)

    @ti.func
    def box_capsule(p0, c0, R0, p1, c1, R1, margin):
        cnt, P, N, D, F = empty()
        s0, s1 = segment(p1, c1, R1)
        sc = closest_on_segment(c0, s0, s1)
        h = ti.Vector([p0[0], p0[1], p0[2]], dt=f)
        for k in range(3):  # the end points, then the axis point nearest the box centre, each once
            s = s0
            fresh = 1
            if k == 1:
                s = s1
                if (s - s0).norm() <= 1e-9:
                    fresh = 0
            elif k == 2:
                s = sc
                if (s - s0).norm() <= 1e-9 or (s - s1).norm() <= 1e-9:
                    fresh = 0
            if fresh:
                p, n, depth = sphere_box(s, p1[0], c0, R0, h)
                P = set_row(P, cnt, p)
                N = set_row(N, cnt, -n)
                D[cnt] = depth
                F[cnt] = k  # end 0, end 1, the axis point
                cnt += 1
        return cnt, P, N, D, F

    @ti.func
    def capsule_capsule(p0, c0, R0, p1, c1, R1, margin):
        a0, a1 = segment(p0, c0, R0)
        b0, b1 = segment(p1, c1, R1)
        xa, xb = segments_closest(a0, a1, b0, b1)
        p, n, depth = sphere_sphere(xa, p0[0], xb, p1[0])
        return one(p, n, depth)

    return {**planes,
            (SPHERE, SPHERE): sphere_pair, (SPHERE, BOX): sphere_box_pair, (SPHERE, CAPSULE): sphere_capsule,
            (BOX, BOX): B.box_box, (BOX, CAPSULE): box_capsule, (CAPSULE, CAPSULE): capsule_capsule}


def _collide_func(f, pairs, H, tests):
    """ti.func ``collide(ka, pa, ca, Ra, kb, pb, cb, Rb, margin)`` over the pair tests ``tests`` of the kind pairs
    ``pairs`` (only those compiled)."""
    row, set_row, empty = H.row, H.set_row, H.empty
    order = sorted(pairs)

    @ti.func
    def collide(ka, pa, ca, Ra, kb, pb, cb, Rb, margin):
        """Contacts of shapes a and b (normals from a to b): (count, P, N, D, F), as :func:`.contacts.collide`."""
        # the tests take the lower kind first; the normals turn round when a and b swap
        k0, p0, c0, R0, k1, p1, c1, R1 = ka, pa, ca, Ra, kb, pb, cb, Rb
        flip = ka > kb
        if flip:
            k0, p0, c0, R0, k1, p1, c1, R1 = kb, pb, cb, Rb, ka, pa, ca, Ra
        cnt, P, N, D, F = empty()
        for t in ti.static(range(len(order))):
            if k0 == order[t][0] and k1 == order[t][1]:
                cnt, P, N, D, F = tests[order[t]](p0, c0, R0, p1, c1, R1, margin)
        # keep those within the margin, in order; normals from a to b
        out, Po, No, Do, Fo = empty()
        for k in range(cnt):
            if D[k] > -margin:
                Po = set_row(Po, out, row(P, k))
                nk = row(N, k)
                if flip:
                    nk = -nk
                No = set_row(No, out, nk)
                Do[out] = D[k]
                Fo[out] = F[k]
                out += 1
        return out, Po, No, Do, Fo

    return collide


def batch_kernel(f, pairs=ALL_PAIRS):
    """Kernel ``run(kinds (n, 2) i32, params (n, 2, 4), centres (n, 2, 3), rotations (n, 2, 3, 3), margins (n),
    counts (n) i32, points (n, 4, 3), normals (n, 4, 3), depths (n, 4))``: :func:`make_narrow`'s collide per row."""
    narrow = make_narrow(f, pairs)
    collide = narrow.collide

    @ti.kernel
    def run(kinds: ti.types.ndarray(), params: ti.types.ndarray(), centres: ti.types.ndarray(),
            rotations: ti.types.ndarray(), margins: ti.types.ndarray(), counts: ti.types.ndarray(),
            points: ti.types.ndarray(), normals: ti.types.ndarray(), depths: ti.types.ndarray()):
        for r in range(kinds.shape[0]):
            p = [ti.Vector([params[r, s, 0], params[r, s, 1], params[r, s, 2], params[r, s, 3]], dt=f)
                 for s in ti.static(range(2))]
            c = [ti.Vector([centres[r, s, 0], centres[r, s, 1], centres[r, s, 2]], dt=f) for s in ti.static(range(2))]
            R = [ti.Matrix([[rotations[r, s, i, j] for j in ti.static(range(3))] for i in ti.static(range(3))], dt=f)
                 for s in ti.static(range(2))]
            cnt, P, N, D, _F = collide(kinds[r, 0], p[0], c[0], R[0], kinds[r, 1], p[1], c[1], R[1], margins[r])
            counts[r] = cnt
            for k in ti.static(range(MAX_POINTS)):
                depths[r, k] = D[k]
                for m in ti.static(range(3)):
                    points[r, k, m] = P[k, m]
                    normals[r, k, m] = N[k, m]

    return run
