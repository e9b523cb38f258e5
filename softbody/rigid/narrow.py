"""Contact generation in Taichi: the pair tests of :mod:`.contacts` as ti.funcs.

:func:`make_narrow` returns ``collide(ka, pa, ca, Ra, kb, pb, cb, Rb, margin) -> (count, P, N, D, F)``:
the contacts of shape a (kind ``ka``, parameters ``pa`` (4), centre ``ca``, rotation ``Ra``) and
shape b, at most :data:`MAX_POINTS`, as rows of ``P`` (points, 4 x 3), ``N`` (normals, 4 x 3)
and entries of ``D`` (depths, 4) and ``F`` (feature ids, 4 i32: which corner, end or clipped
point of the pair it is, the same from step to step while the pair touches alike; see
:data:`FEATURE_EDGE`).  The conventions and choices are those of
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
from .contacts import EDGE_ABS, EDGE_REL

#: the most contacts one pair gives
MAX_POINTS = 4
#: every pair of kinds (sorted) that has a test
ALL_PAIRS = frozenset({(PLANE, SPHERE), (PLANE, BOX), (PLANE, CAPSULE), (SPHERE, SPHERE), (SPHERE, BOX),
                       (SPHERE, CAPSULE), (BOX, BOX), (BOX, CAPSULE), (CAPSULE, CAPSULE)})
#: clipped polygon buffer: 4 corners, one more vertex at most per side plane
_POLY = 8
#: feature ids (what names a contact point within its pair from step to step, for warm starting):
#: 0 for the single point of sphere, capsule-capsule and sphere-capsule pairs; the corner (0-7) for
#: plane-box; the end (0, 1) for plane-capsule; the end or axis point (0, 1, 2) for box-capsule.
#: Box-box face clipping: bits 0-7 the lines the point lies on (0-3 the incident face's edges, 4-7
#: the reference face's side planes; an unclipped incident corner is two edges), then the incident
#: face (FEATURE_INC, 2 axis + (1 if it faces +axis)), the reference face (FEATURE_REF, 2 axis +
#: (1 if the normal is -axis)) and FEATURE_B when the reference face is b's; an edge-edge point is
#: FEATURE_EDGE | (3 i + j) for edge axis i of a and j of b.
FEATURE_SIDE, FEATURE_INC, FEATURE_REF, FEATURE_B, FEATURE_EDGE = 1 << 4, 8, 11, 1 << 14, 1 << 15


def make_narrow(f, pairs=ALL_PAIRS) -> SimpleNamespace:
    """ti.funcs of contact generation in real type ``f``, compiled for the sorted kind pairs in ``pairs``."""
    pairs = frozenset(tuple(sorted(p)) for p in pairs) & ALL_PAIRS
    H = _helpers(f)
    S = _round_funcs(f, H)
    B = _box_funcs(f, H, S)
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


def _clip_funcs(f, H) -> SimpleNamespace:
    """ti.funcs of box-box face clipping: the incident face, Sutherland-Hodgman against the reference
    face's side planes, and the reduction to MAX_POINTS points."""
    sgn, column, row, set_row = H.sgn, H.column, H.row, H.set_row

    @ti.func
    def incident_face(hi, ci, Ri, n):
        """The face of box (hi, ci, Ri) most against n: its corners (rows 0-3 of a _POLY x 3 polygon), their
        line tags (vertex i ends edges i - 1 and i) and the face's id (2 axis + (1 if it faces +axis))."""
        dots = Ri.transpose() @ n
        j = 0
        for k in ti.static(range(1, 3)):
            if ti.abs(dots[k]) > ti.abs(dots[j]):
                j = k
        inc_face = 2 * j
        if dots[j] > 0:
            inc_face += 1
        centre = ci - sgn(dots[j]) * hi[j] * column(Ri, j)
        k = 0 if j != 0 else 1
        l = 2 if j != 2 else 1
        u, w = hi[k] * column(Ri, k), hi[l] * column(Ri, l)
        poly = ti.Matrix.zero(f, _POLY, 3)
        poly = set_row(poly, 0, centre + u + w)
        poly = set_row(poly, 1, centre - u + w)
        poly = set_row(poly, 2, centre - u - w)
        poly = set_row(poly, 3, centre + u - w)
        tags = ti.Vector([0b1001, 0b0011, 0b0110, 0b1100], dt=ti.i32)
        ptags = ti.Vector.zero(ti.i32, _POLY)
        for i in ti.static(range(4)):
            ptags[i] = tags[i]
        return poly, ptags, inc_face

    @ti.func
    def clip(poly, tags, cnt, normal, offset, side):
        """Sutherland-Hodgman: the part of polygon (poly, cnt) with normal . x <= offset.

        ``tags`` name the lines each vertex lies on (bits 0-3: the incident face's edges, bits
        4-7: the side planes): a vertex made on side plane ``side`` lies on the lines its edge's
        two ends share and on that plane (:data:`FEATURE_SIDE`)."""
        out = ti.Matrix.zero(f, _POLY, 3)
        otags = ti.Vector.zero(ti.i32, _POLY)
        m = 0
        for i in range(cnt):
            s = row(poly, i)
            e = row(poly, (i + 1) % cnt)
            ts, te = tags[i], tags[(i + 1) % cnt]
            ds, de = normal.dot(s) - offset, normal.dot(e) - offset
            if ds <= 0 and m < _POLY:
                out = set_row(out, m, s)
                otags[m] = ts
                m += 1
            if ((ds < 0 and 0 < de) or (de < 0 and 0 < ds)) and m < _POLY:
                out = set_row(out, m, s + (e - s) * (ds / (ds - de)))
                otags[m] = (ts & te) | (FEATURE_SIDE << side)
                m += 1
        return out, otags, m

    @ti.func
    def clip_sides(poly, ptags, hr, cr, Rr, axis):
        """The incident polygon clipped by the 4 side planes of reference face ``axis`` (the other two
        axes in turn, + then -, as the reference)."""
        cnt = 4
        m0 = 0 if axis != 0 else 1
        m1 = 2 if axis != 2 else 1
        for side in range(4):
            if cnt > 0:
                m = m0 if side < 2 else m1
                normal = column(Rr, m)
                if side % 2 == 1:
                    normal = -normal
                poly, ptags, cnt = clip(poly, ptags, cnt, normal, normal.dot(cr) + hr[m], side)
        return poly, ptags, cnt

    return SimpleNamespace(incident_face=incident_face, clip_sides=clip_sides, reduce=_reduce_func(f, H))


def _reduce_func(f, H):
    """ti.func ``reduce(Q, dq, nq, n)`` of box-box clipping (below)."""
    row = H.row

    @ti.func
    def reduce(Q, dq, nq, n):
        """Which of the nq clipped points to keep (1s): all when MAX_POINTS or fewer, else the deepest, the
        farthest from it, then the two spanning the largest triangles on either side."""
        keep = ti.Vector.zero(ti.i32, _POLY)
        if nq <= MAX_POINTS:
            for i in range(nq):
                keep[i] = 1
        else:
            i0 = 0
            for i in range(1, nq):
                if dq[i] > dq[i0]:
                    i0 = i
            p0 = row(Q, i0)
            i1 = 0
            best = (row(Q, 0) - p0).norm()
            for i in range(1, nq):
                dist = (row(Q, i) - p0).norm()
                if dist > best:
                    best = dist
                    i1 = i
            e1 = row(Q, i1) - p0
            i2, i3 = 0, 0
            amax = e1.cross(row(Q, 0) - p0).dot(n)
            amin = amax
            for i in range(1, nq):
                area = e1.cross(row(Q, i) - p0).dot(n)
                if area > amax:
                    amax = area
                    i2 = i
                if area < amin:
                    amin = area
                    i3 = i
            keep[i0] = 1
            keep[i1] = 1
            keep[i2] = 1
            keep[i3] = 1
        return keep

    return reduce


def _face_func(f, H):
    """ti.func ``face_contacts(hr, cr, Rr, hi, ci, Ri, axis, margin)`` of box-box: clipping (below)."""
    column, row, set_row, empty = H.column, H.row, H.set_row, H.empty
    C = _clip_funcs(f, H)

    @ti.func
    def face_contacts(hr, cr, Rr, hi, ci, Ri, axis, margin):
        """Contacts of box (hi, ci, Ri) against face ``axis`` of box (hr, cr, Rr), normals from ref to inc."""
        na = column(Rr, axis)
        n = na
        ref_face = 2 * axis
        if na.dot(ci - cr) < 0:
            n = -na
            ref_face += 1
        poly, ptags, inc_face = C.incident_face(hi, ci, Ri, n)
        poly, ptags, cnt = C.clip_sides(poly, ptags, hr, cr, Rr, axis)
        face = n.dot(cr) + hr[axis]
        # the clipped points within the margin (at most 8), then the reduction to 4
        Q = ti.Matrix.zero(f, _POLY, 3)
        dq = ti.Vector.zero(f, _POLY)
        tq = ti.Vector.zero(ti.i32, _POLY)
        nq = 0
        for i in range(cnt):
            p = row(poly, i)
            dep = face - n.dot(p)
            if dep > -margin:
                Q = set_row(Q, nq, p)
                dq[nq] = dep
                tq[nq] = ptags[i]
                nq += 1
        keep = C.reduce(Q, dq, nq, n)
        out, P, N, D, F = empty()
        faces = (inc_face << FEATURE_INC) | (ref_face << FEATURE_REF)
        for i in range(nq):
            if keep[i] and out < MAX_POINTS:
                P = set_row(P, out, row(Q, i) + 0.5 * dq[i] * n)
                N = set_row(N, out, n)
                D[out] = dq[i]
                F[out] = tq[i] | faces
                out += 1
        return out, P, N, D, F

    return face_contacts


def _axis_funcs(f, H) -> SimpleNamespace:
    """ti.funcs of box-box's separating axes: a separation, the best face axes, the edge axes."""
    column = H.column

    @ti.func
    def separation(d, L, Ra, ha, Rb, hb):
        return (ti.abs(d.dot(L)) - ha.dot(ti.abs(Ra.transpose() @ L))
                - hb.dot(ti.abs(Rb.transpose() @ L)))

    @ti.func
    def face_axes(d, Ra, ha, Rb, hb):
        """(separation, axis) of the best face axis of a and of b."""
        ia, ib = 0, 0
        sa = separation(d, column(Ra, 0), Ra, ha, Rb, hb)
        sb = separation(d, column(Rb, 0), Ra, ha, Rb, hb)
        for k in ti.static(range(1, 3)):
            s = separation(d, column(Ra, k), Ra, ha, Rb, hb)
            if s > sa:
                sa = s
                ia = k
            s2 = separation(d, column(Rb, k), Ra, ha, Rb, hb)
            if s2 > sb:
                sb = s2
                ib = k
        return sa, ia, sb, ib

    @ti.func
    def edge_axes(d, Ra, ha, Rb, hb, face_best, margin):
        """The 9 edge axes: (apart, has_edge, separation, i, j, axis): apart when one separates by more than
        the margin; the best edge axis when it beats the best face axis by EDGE_REL, EDGE_ABS."""
        apart = False
        has_edge = False
        e_sep = ti.cast(0.0, f)
        e_i, e_j = 0, 0
        e_L = ti.Vector.zero(f, 3)
        for ij in range(9):
            i, j = ij // 3, ij % 3
            if not apart:
                L = column(Ra, i).cross(column(Rb, j))
                norm = L.norm()
                if norm >= 1e-6:
                    Ln = L / norm
                    s = separation(d, Ln, Ra, ha, Rb, hb)
                    if s > margin:
                        apart = True
                    elif (s > face_best + EDGE_REL * ti.abs(face_best) + EDGE_ABS
                          and (not has_edge or s > e_sep)):
                        has_edge = True
                        e_sep, e_i, e_j, e_L = s, i, j, Ln
        return apart, has_edge, e_sep, e_i, e_j, e_L

    return SimpleNamespace(face_axes=face_axes, edge_axes=edge_axes)


def _box_funcs(f, H, S) -> SimpleNamespace:
    """ti.funcs of box-box: separating axes, face contacts by clipping, the edge-edge contact."""
    sgn, column, set_row, empty = H.sgn, H.column, H.set_row, H.empty
    segments_closest = S.segments_closest
    face_contacts, A = _face_func(f, H), _axis_funcs(f, H)
    face_axes, edge_axes = A.face_axes, A.edge_axes

    @ti.func
    def edge_contact(ca, Ra, ha, cb, Rb, hb, sep, i, j, L0):
        L = L0
        if L.dot(cb - ca) < 0:
            L = -L0
        ea, eb = ca, cb
        for k in ti.static(range(3)):
            if k != i:
                ea += ha[k] * sgn(column(Ra, k).dot(L)) * column(Ra, k)
            if k != j:
                eb -= hb[k] * sgn(column(Rb, k).dot(L)) * column(Rb, k)
        ai, bj = ha[i] * column(Ra, i), hb[j] * column(Rb, j)
        xa, xb = segments_closest(ea - ai, ea + ai, eb - bj, eb + bj)
        return 0.5 * (xa + xb), L, -sep

    @ti.func
    def box_box(pa, ca, Ra, pb, cb, Rb, margin):
        ha = ti.Vector([pa[0], pa[1], pa[2]], dt=f)
        hb = ti.Vector([pb[0], pb[1], pb[2]], dt=f)
        d = cb - ca
        sa, ia, sb, ib = face_axes(d, Ra, ha, Rb, hb)
        face_best = ti.max(sa, sb)
        cnt, P, N, D, F = empty()
        if face_best <= margin:
            apart, has_edge, e_sep, e_i, e_j, e_L = edge_axes(d, Ra, ha, Rb, hb, face_best, margin)
            if not apart:
                if has_edge:
                    p, n, dep = edge_contact(ca, Ra, ha, cb, Rb, hb, e_sep, e_i, e_j, e_L)
                    P = set_row(P, 0, p)
                    N = set_row(N, 0, n)
                    D[0] = dep
                    F[0] = FEATURE_EDGE | (3 * e_i + e_j)
                    cnt = 1
                else:  # a face of b when it separates more, else a face of a (one inlined copy of the clipping)
                    use_b = sb > sa + EDGE_ABS
                    hr, cr, Rr, hi, ci, Ri, axis = ha, ca, Ra, hb, cb, Rb, ia
                    if use_b:
                        hr, cr, Rr, hi, ci, Ri, axis = hb, cb, Rb, ha, ca, Ra, ib
                    cnt, P, N, D, F = face_contacts(hr, cr, Rr, hi, ci, Ri, axis, margin)
                    if use_b:
                        N = -N
                        for k in ti.static(range(MAX_POINTS)):
                            F[k] = F[k] | FEATURE_B
        return cnt, P, N, D, F

    return SimpleNamespace(box_box=box_box)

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
