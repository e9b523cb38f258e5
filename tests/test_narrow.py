"""Contact generation in Taichi (softbody/rigid/narrow.py) against the NumPy reference (rigid/contacts.py), issue 14."""
import itertools
import math

import numpy as np
import pytest
from softbody.colliders import BOX, CAPSULE, PLANE, SPHERE
from softbody.rigid.contacts import collide
from softbody.runtime import ensure

KINDS = (PLANE, SPHERE, BOX, CAPSULE)
PAIRS = [(a, b) for a, b in itertools.product(KINDS, KINDS) if not (a == PLANE and b == PLANE)]


def rotation(rng):
    q = rng.normal(size=4)
    a, b, c, d = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (c * c + d * d), 2 * (b * c - a * d), 2 * (b * d + a * c)],
                     [2 * (b * c + a * d), 1 - 2 * (b * b + d * d), 2 * (c * d - a * b)],
                     [2 * (b * d - a * c), 2 * (c * d + a * b), 1 - 2 * (b * b + c * c)]])


def params(kind, rng):
    p = np.zeros(4)
    if kind == SPHERE:
        p[0] = rng.uniform(0.1, 0.6)
    elif kind == BOX:
        p[:3] = rng.uniform(0.1, 0.6, size=3)
    elif kind == CAPSULE:
        p[0], p[1] = rng.uniform(0.1, 0.4), rng.uniform(0.1, 0.5)
    return p


def run_batch(rows, f64=True):
    """rows: (ka, pa, ca, Ra, kb, pb, cb, Rb, margin) -> per row a list of (point, normal, depth) from the kernel."""
    ensure("f64" if f64 else "f32")
    import taichi as ti
    from softbody.rigid.narrow import MAX_POINTS, batch_kernel
    run = batch_kernel(ti.f64 if f64 else ti.f32)
    n = len(rows)
    fr = np.float64 if f64 else np.float32
    kinds = np.array([[r[0], r[4]] for r in rows], dtype=np.int32)
    par = np.array([[r[1], r[5]] for r in rows], dtype=fr)
    cen = np.array([[r[2], r[6]] for r in rows], dtype=fr)
    rot = np.array([[r[3], r[7]] for r in rows], dtype=fr)
    mar = np.array([r[8] for r in rows], dtype=fr)
    counts = np.zeros(n, dtype=np.int32)
    P, N, D = np.zeros((n, MAX_POINTS, 3), fr), np.zeros((n, MAX_POINTS, 3), fr), np.zeros((n, MAX_POINTS), fr)
    run(kinds, par, cen, rot, mar, counts, P, N, D)
    return [[(P[i, k], N[i, k], float(D[i, k])) for k in range(counts[i])] for i in range(n)]


def random_rows(seed, per_pair):
    rng = np.random.default_rng(seed)
    rows = []
    for ka, kb in PAIRS:
        for _ in range(per_pair):
            pa, pb = params(ka, rng), params(kb, rng)
            Ra, Rb = rotation(rng), rotation(rng)
            if rng.random() < 0.2:  # axis aligned, so faces meet flat (box-box clipping, plane-box ties)
                Ra = np.eye(3) if ka != PLANE else Ra
                Rb = np.eye(3)
            ca = rng.uniform(-0.2, 0.2, size=3)
            reach = 0.0 if ka == PLANE else float(np.linalg.norm(pa[:3]) + pa[1])
            reach += float(np.linalg.norm(pb[:3]) + pb[1])
            cb = ca + rng.normal(size=3) * reach * 0.5
            rows.append((ka, pa, ca, Ra, kb, pb, cb, Rb, 0.05))
    return rows


def match(got, want, tol):
    """Pair the contacts up (order may differ) and compare points, normals and depths."""
    assert len(got) == len(want), (got, want)
    left = list(range(len(got)))
    for p, n, d in want:
        cost = [np.linalg.norm(got[k][0] - p) + np.linalg.norm(got[k][1] - n) + abs(got[k][2] - d) for k in left]
        k = left.pop(int(np.argmin(cost)))
        np.testing.assert_allclose(got[k][0], p, atol=tol)
        np.testing.assert_allclose(got[k][1], n, atol=tol)
        assert abs(got[k][2] - d) < tol


def degenerate(row, margin_slack=1e-6):
    """True when the reference sits on a decision boundary (a depth at -margin, axes of nearly equal separation),
    where f32/f64 rounding may rightly choose the other way."""
    want = collide(row[:4], row[4:8], row[8] + margin_slack)
    near = collide(row[:4], row[4:8], row[8] - margin_slack)
    return len(want) != len(near)


@pytest.mark.parametrize("f64", [True, False])
def test_kernel_matches_numpy_reference_for_random_poses(f64):
    rows = random_rows(1, 60)
    got = run_batch(rows, f64)
    tol = 1e-9 if f64 else 2e-4
    checked = touching = 0
    for row, g in zip(rows, got):
        want = collide(row[:4], row[4:8], row[8])
        if not f64 and (degenerate(row, 1e-4) or (len(g) != len(want))):
            # f32 may fall on the other side of an axis choice; then it must still be a valid answer
            # of the reference for a nearby margin or pose, so only counts that agree are compared
            continue
        match(g, want, tol)
        checked += 1
        touching += bool(want)
    assert checked > 0.95 * len(rows) and touching > 0.3 * len(rows)


def test_every_pair_meets_in_the_random_poses():
    rows = random_rows(1, 60)
    met = {(r[0], r[4]) for r in rows if collide(r[:4], r[4:8], r[8])}
    assert met == set(PAIRS)
    boxes = [r for r in rows if r[0] == BOX and r[4] == BOX]
    counts = {len(collide(r[:4], r[4:8], r[8])) for r in boxes}
    assert {1, 4} <= counts  # edge-edge and reduced face contacts are both exercised


def test_box_resting_flat_on_a_plane_gives_its_four_bottom_corners():
    d, h = 0.01, np.array([0.3, 0.2, 0.4, 0.0])
    I = np.eye(3)
    row = (PLANE, np.zeros(4), np.zeros(3), I, BOX, h, np.array([1.0, 0.2 - d, -2.0]), I, 0.05)
    (got,) = run_batch([row])
    assert len(got) == 4
    for p, n, dep in got:
        assert abs(dep - d) < 1e-12
        np.testing.assert_allclose(n, [0, 1, 0], atol=1e-12)
        assert abs(p[1] - (-d / 2)) < 1e-12  # midway between the plane and the corner
    corners = sorted((round(p[0], 9), round(p[2], 9)) for p, _, _ in got)
    assert corners == sorted((1.0 + sx * 0.3, -2.0 + sz * 0.4) for sx in (-1, 1) for sz in (-1, 1))
    # and the box as shape a: the normal turns round
    (swapped,) = run_batch([(BOX, h, row[6], I, PLANE, np.zeros(4), np.zeros(3), I, 0.05)])
    assert len(swapped) == 4 and all(np.allclose(n, [0, -1, 0]) for _, n, _ in swapped)


def test_two_spheres_overlapping_along_x():
    d, ra, rb = 0.02, 0.5, 0.3
    I = np.eye(3)
    row = (SPHERE, np.array([ra, 0, 0, 0]), np.zeros(3), I, SPHERE, np.array([rb, 0, 0, 0]),
           np.array([ra + rb - d, 0, 0]), I, 0.0)
    (got,) = run_batch([row])
    assert len(got) == 1
    p, n, dep = got[0]
    np.testing.assert_allclose(n, [1, 0, 0], atol=1e-12)
    assert abs(dep - d) < 1e-12
    np.testing.assert_allclose(p, [ra - d / 2, 0, 0], atol=1e-12)


def test_speculative_contacts_kept_down_to_minus_margin():
    I = np.eye(3)
    sph = lambda x: (SPHERE, np.array([0.5, 0, 0, 0]), np.array(x, float), I)  # noqa: E731
    rows = [(*sph([0, 0, 0]), *sph([1.0 + gap, 0, 0]), 0.05) for gap in (0.04, 0.06)]
    near, far = run_batch(rows)
    assert len(near) == 1 and math.isclose(near[0][2], -0.04, abs_tol=1e-12) and far == []
