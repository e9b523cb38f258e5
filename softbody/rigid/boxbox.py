"""The box-box pair of the narrow phase (:mod:`.narrow`) as ti.funcs: the separating axes (face axes
preferred over edge axes by ``EDGE_REL``, ``EDGE_ABS``), the incident face clipped against the reference
face's side planes, and the reduction to at most MAX_POINTS points, as :func:`.contacts.collide` does it
in NumPy."""
from types import SimpleNamespace

import taichi as ti

from .contacts import EDGE_ABS, EDGE_REL
from .layout import MAX_POINTS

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


def box_funcs(f, H, S) -> SimpleNamespace:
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
