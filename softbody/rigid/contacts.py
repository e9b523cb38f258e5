"""Contact generation (NumPy): point, normal and depth for every touching pair of shapes.

A shape is ``(kind, p, c, R)``: a collider kind and parameters (see :mod:`softbody.colliders`),
its world centre and rotation.  :func:`collide` returns the contacts of two shapes as a list of
``(point, normal, depth)`` with the normal pointing from the first shape to the second and
depth > 0 for overlap; contacts separated by less than ``margin`` are kept too (depth < 0), so the
solver can stop an approach before it becomes a penetration (speculative contacts).

Pairs: plane with sphere, box and capsule; sphere-sphere, sphere-box, sphere-capsule, box-box,
capsule-capsule, and box-capsule (approximate: spheres at the capsule's end points and at its
axis point nearest the box centre).  Box-box is the separating axis test over the 15 axes (3 + 3
face normals, 9 edge cross products) with a small preference for face axes; a face axis clips the
incident face of the other box against the side planes of the reference face (Sutherland-Hodgman)
and keeps at most 4 points (the deepest, the farthest from it, then the two spanning the largest
triangles on either side); an edge axis gives one point, midway between the closest points of the
two edges.  Contact points lie midway between the two surfaces.

The steps generate their contacts in Taichi (:mod:`.narrow`, :mod:`.broad`), with the same
conventions and choices; this module stays as their float64 reference, for tests and
:meth:`.world.RigidWorld.reference_contacts`, and :func:`max_contacts` sizes the contact capacity.
"""
from __future__ import annotations

from typing import List, Tuple

import numpy as np

from ..colliders import BOX, CAPSULE, MESH, PLANE, SPHERE

Contact = Tuple[np.ndarray, np.ndarray, float]

#: an edge axis must beat the best face axis by this fraction of its separation (plus EDGE_ABS)
EDGE_REL, EDGE_ABS = 0.05, 1e-5


def collide(a, b, margin: float) -> List[Contact]:
    """Contacts between shapes ``a`` and ``b`` (normals from a to b), empty when farther than margin."""
    if a[0] > b[0]:
        return [(p, -n, d) for p, n, d in collide(b, a, margin)]
    fn = _PAIRS.get((a[0], b[0]))
    if fn is None:
        return []
    return [c for c in fn(a, b, margin) if c[2] > -margin]


def _sphere_sphere(ca, ra, cb, rb) -> Contact:
    d = cb - ca
    dist = float(np.linalg.norm(d))
    n = d / dist if dist > 1e-12 else np.array([0.0, 1.0, 0.0])
    depth = ra + rb - dist
    return ca + n * (ra - 0.5 * depth), n, depth


def _segment(shape):
    """End points of a capsule's axis."""
    _, p, c, R = shape
    return c - R[:, 1] * p[1], c + R[:, 1] * p[1]


def _closest_on_segment(x, s0, s1):
    d = s1 - s0
    t = np.clip(np.dot(x - s0, d) / np.dot(d, d), 0.0, 1.0)
    return s0 + t * d


def _plane_sphere(a, b, margin):
    _, _, ca, Ra = a
    n = Ra[:, 1]
    r, cb = b[1][0], b[2]
    depth = r - float(np.dot(cb - ca, n))
    return [(cb - n * (r - 0.5 * depth), n, depth)]


def _plane_points(a, pts):
    """(point, normal, depth) of world points against plane a, deepest first."""
    n = a[3][:, 1]
    depth = -(pts - a[2]) @ n
    order = np.argsort(-depth, kind="stable")
    return [(pts[i] + 0.5 * depth[i] * n, n, float(depth[i])) for i in order]


def _plane_box(a, b, margin):
    _, h, c, R = b
    corners = np.array([[x, y, z] for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)], float) * h[:3]
    contacts = [ct for ct in _plane_points(a, corners @ R.T + c) if ct[2] > -margin]
    return contacts[:4]


def _plane_capsule(a, b, margin):
    r = b[1][0]
    n = a[3][:, 1]
    out = []
    for s in _segment(b):
        depth = r - float(np.dot(s - a[2], n))
        out.append((s - n * (r - 0.5 * depth), n, depth))
    return out


def _sphere_sphere_pair(a, b, margin):
    return [_sphere_sphere(a[2], a[1][0], b[2], b[1][0])]


def _sphere_capsule(a, b, margin):
    s = _closest_on_segment(a[2], *_segment(b))
    return [_sphere_sphere(a[2], a[1][0], s, b[1][0])]


def _sphere_box(a, b, margin):
    r, ca = a[1][0], a[2]
    _, p, cb, R = b
    h = p[:3]
    q = R.T @ (ca - cb)
    inside = np.all(np.abs(q) <= h)
    if inside:  # centre inside the box: leave through the nearest face
        ax = int(np.argmin(h - np.abs(q)))
        out_local = np.zeros(3)
        out_local[ax] = 1.0 if q[ax] >= 0 else -1.0
        closest = q.copy()
        closest[ax] = out_local[ax] * h[ax]
        depth = r + (h[ax] - abs(q[ax]))
    else:
        closest = np.clip(q, -h, h)
        diff = q - closest
        dist = float(np.linalg.norm(diff))
        out_local = diff / dist
        depth = r - dist
    n = -(R @ out_local)  # from the sphere into the box
    on_box = cb + R @ closest
    return [(on_box - 0.5 * depth * n, n, depth)]


def _box_capsule(a, b, margin):
    s0, s1 = _segment(b)
    samples = []
    for s in (s0, s1, _closest_on_segment(a[2], s0, s1)):
        if all(np.linalg.norm(s - o) > 1e-9 for o in samples):
            samples.append(s)
    out = []
    for s in samples:
        p, n, d = _sphere_box((SPHERE, b[1], s, None), a, margin)[0]
        out.append((p, -n, d))
    return out


def _segments_closest(p1, q1, p2, q2):
    """Closest points of segments p1q1 and p2q2 (Ericson, Real-Time Collision Detection 5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = np.dot(d1, d1), np.dot(d2, d2), np.dot(d2, r)
    c, b = np.dot(d1, r), np.dot(d1, d2)
    denom = a * e - b * b
    s = np.clip((b * f - c * e) / denom, 0.0, 1.0) if denom > 1e-12 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, np.clip(-c / a, 0.0, 1.0)
    elif t > 1.0:
        t, s = 1.0, np.clip((b - c) / a, 0.0, 1.0)
    return p1 + d1 * s, p2 + d2 * t


def _capsule_capsule(a, b, margin):
    pa, pb = _segments_closest(*_segment(a), *_segment(b))
    return [_sphere_sphere(pa, a[1][0], pb, b[1][0])]


def _box_box(a, b, margin):
    _, pa, ca, Ra = a
    _, pb, cb, Rb = b
    ha, hb = pa[:3], pb[:3]
    d = cb - ca

    def separation(L):
        return abs(float(d @ L)) - float(ha @ np.abs(Ra.T @ L)) - float(hb @ np.abs(Rb.T @ L))

    sep_a = [separation(Ra[:, i]) for i in range(3)]
    sep_b = [separation(Rb[:, i]) for i in range(3)]
    ia, ib = int(np.argmax(sep_a)), int(np.argmax(sep_b))
    face_best = max(sep_a[ia], sep_b[ib])
    if face_best > margin:
        return []
    edge = None
    for i in range(3):
        for j in range(3):
            L = np.cross(Ra[:, i], Rb[:, j])
            norm = np.linalg.norm(L)
            if norm < 1e-6:
                continue
            s = separation(L / norm)
            if s > margin:
                return []
            if s > face_best + EDGE_REL * abs(face_best) + EDGE_ABS and (edge is None or s > edge[0]):
                edge = (s, i, j, L / norm)
    if edge is not None:
        return [_edge_contact(a, b, *edge)]
    if sep_b[ib] > sep_a[ia] + EDGE_ABS:
        return [(p, -n, dep) for p, n, dep in _face_contacts(b, a, ib, margin)]
    return _face_contacts(a, b, ia, margin)


def _edge_contact(a, b, sep, i, j, L):
    _, pa, ca, Ra = a
    _, pb, cb, Rb = b
    if np.dot(L, cb - ca) < 0:
        L = -L
    ea, eb = ca.copy(), cb.copy()
    for k in range(3):
        if k != i:
            ea += pa[k] * np.sign(Ra[:, k] @ L) * Ra[:, k]
        if k != j:
            eb -= pb[k] * np.sign(Rb[:, k] @ L) * Rb[:, k]
    xa, xb = _segments_closest(ea - pa[i] * Ra[:, i], ea + pa[i] * Ra[:, i],
                               eb - pb[j] * Rb[:, j], eb + pb[j] * Rb[:, j])
    return 0.5 * (xa + xb), L, -sep


def _face_contacts(ref, inc, axis, margin):
    """Contacts of box ``inc`` against face ``axis`` of box ``ref`` (normals from ref to inc)."""
    _, pr, cr, Rr = ref
    _, pi, ci, Ri = inc
    hr, hi = pr[:3], pi[:3]
    n = Rr[:, axis] * (1.0 if np.dot(Rr[:, axis], ci - cr) >= 0 else -1.0)
    dots = Ri.T @ n
    j = int(np.argmax(np.abs(dots)))
    centre = ci - np.sign(dots[j]) * hi[j] * Ri[:, j]
    k, l = [m for m in range(3) if m != j]
    u, w = hi[k] * Ri[:, k], hi[l] * Ri[:, l]
    poly = [centre + u + w, centre - u + w, centre - u - w, centre + u - w]
    for m in range(3):
        if m == axis:
            continue
        for sign in (1.0, -1.0):
            poly = _clip(poly, sign * Rr[:, m], float(sign * Rr[:, m] @ cr + hr[m]))
            if not poly:
                return []
    face = float(n @ cr + hr[axis])
    pts = [(p, face - float(n @ p)) for p in poly]
    pts = [(p, dep) for p, dep in pts if dep > -margin]
    return [(p + 0.5 * dep * n, n, dep) for p, dep in _reduce(pts, n)]


def _clip(poly, normal, offset):
    """Sutherland-Hodgman: the part of polygon ``poly`` with normal . x <= offset."""
    out = []
    for s, e in zip(poly, poly[1:] + poly[:1]):
        ds, de = float(normal @ s) - offset, float(normal @ e) - offset
        if ds <= 0:
            out.append(s)
        if (ds < 0 < de) or (de < 0 < ds):
            out.append(s + (e - s) * (ds / (ds - de)))
    return out


def _reduce(pts, n):
    """At most 4 of the clipped points (point, depth): deepest, farthest from it, widest triangles."""
    if len(pts) <= 4:
        return pts
    P = np.array([p for p, _ in pts])
    i0 = int(np.argmax([dep for _, dep in pts]))
    i1 = int(np.argmax(np.linalg.norm(P - P[i0], axis=1)))
    area = np.cross(P[i1] - P[i0], P - P[i0]) @ n
    i2, i3 = int(np.argmax(area)), int(np.argmin(area))
    keep = sorted({i0, i1, i2, i3})
    return [pts[i] for i in keep]


_PAIRS = {
    (PLANE, SPHERE): _plane_sphere, (PLANE, BOX): _plane_box, (PLANE, CAPSULE): _plane_capsule,
    (SPHERE, SPHERE): _sphere_sphere_pair, (SPHERE, BOX): _sphere_box, (SPHERE, CAPSULE): _sphere_capsule,
    (BOX, BOX): _box_box, (BOX, CAPSULE): _box_capsule, (CAPSULE, CAPSULE): _capsule_capsule,
}


def max_contacts(kind_a: int, kind_b: int) -> int:
    """The most contacts :func:`collide` returns for a pair of kinds."""
    pair = tuple(sorted((kind_a, kind_b)))
    return {(PLANE, BOX): 4, (BOX, BOX): 4, (PLANE, CAPSULE): 2, (BOX, CAPSULE): 3, (BOX, MESH): 4,
            (CAPSULE, MESH): 2}.get(pair, 1)
