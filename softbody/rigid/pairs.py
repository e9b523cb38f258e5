"""The candidate pairs of a rigid world, planned once when it is made (NumPy, no list of body pairs).

Collider-body pairs are listed (by collider, then dynamic body); body pairs i < j with at least
one dynamic body are found every step by the broad phase's grid (:mod:`.broad`), so they are
only counted here: by kinds, for the kinds of narrow-phase test to compile, the contact capacity
and whether some pair has restitution.  A contact's pair key is its collider pair's index, or
``n_col_pairs + i nb + j`` for bodies i < j: increasing in the sweep order (collider pairs, then
body pairs by i, then j), which the warm start's search of last step's contacts relies on.
"""
from types import SimpleNamespace

import numpy as np
import taichi as ti

from ..colliders import KINDS
from .contacts import max_contacts

#: the most bodies a world may hold: body pair keys n_col_pairs + i nb + j stay below 2^31
MAX_BODIES = 46000


def make_first_of_pair(o_key):
    """ti.func ``first_of_pair(k, n_o)``: the first of last step's ``n_o`` contacts (keys ``o_key``, sorted by
    pair as generated) of pair k, or where it would be."""

    @ti.func
    def first_of_pair(k, n_o):
        lo, hi = 0, n_o
        while lo < hi:
            mid = (lo + hi) // 2
            if o_key[mid][0] < k:
                lo = mid + 1
            else:
                hi = mid
        return lo

    return first_of_pair


def plan_pairs(b_kinds, dynamic, restitution, c_kinds) -> SimpleNamespace:
    """The pair plan of bodies of kinds ``b_kinds`` (dynamic where ``dynamic``, restitution coefficients
    ``restitution``) and colliders of kinds ``c_kinds``.

    Returns col_a, col_b (collider pair arrays: -1 - collider, body), n_body_pairs, kind_pairs (the
    sorted kind pairs that meet), restitution (some pair has e > 0) and most (contacts all the pairs
    could give at once).
    """
    nb, n_kinds = len(b_kinds), len(KINDS)
    dyn = np.flatnonzero(dynamic)
    col_a = np.concatenate([np.full(len(dyn), -1 - ci) for ci in range(len(c_kinds))] + [[]]).astype(np.int32)
    col_b = np.concatenate([dyn for _ in c_kinds] + [[]]).astype(np.int32)
    table = np.array([[max_contacts(a, b) for b in range(n_kinds)] for a in range(n_kinds)])
    kinds = {tuple(sorted((int(c), int(k)))) for c in c_kinds for k in np.unique(b_kinds[dyn])}
    most = int(sum(table[c_kinds[-1 - a], b_kinds[b]] for a, b in zip(col_a, col_b)))
    e = np.asarray(restitution, dtype=np.float64)
    bounce = bool(len(c_kinds) and (e[dyn] > 0).any())
    all_k = np.bincount(b_kinds, minlength=n_kinds)
    fix_k = np.bincount(b_kinds[~np.asarray(dynamic, bool)], minlength=n_kinds)
    n_body_pairs = 0
    for a in range(n_kinds):
        for b in range(a, n_kinds):
            if a == b:
                count = all_k[a] * (all_k[a] - 1) // 2 - fix_k[a] * (fix_k[a] - 1) // 2
            else:
                count = all_k[a] * all_k[b] - fix_k[a] * fix_k[b]
            if count > 0:
                kinds.add((a, b))
                n_body_pairs += int(count)
                most += int(count) * int(table[a, b])
    # a body pair has a dynamic body, so any bouncy body (dynamic, or fixed beside a dynamic one) is in one
    bounce = bounce or bool(n_body_pairs and (e > 0).any())
    return SimpleNamespace(col_a=col_a, col_b=col_b, n_body_pairs=n_body_pairs, kind_pairs=kinds, restitution=bounce,
                           most=most)
