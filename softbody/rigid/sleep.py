"""Sleeping islands (``[impulse] sleep = true``): bodies at rest stop costing a step, and wake on contact.

An island is a set of dynamic bodies joined by this step's contacts (colliders and fixed bodies
join nothing).  A dynamic body is *still* while |v| + |w| r < ``sleep_speed`` (r its bounding
radius); it counts the time it has been still.  At the end of a step an island whose bodies have all
been still for ``sleep_time`` falls asleep: v = w = 0, no gravity, no integration, and the broad
phase skips its pairs with each other, with fixed bodies and with colliders that do not move.

A sleeping island wakes, all of it, when contact generation finds a contact between one of its
bodies and an awake dynamic body or a moving collider; generation then runs again from the start
with the island awake (again while it wakes more), so the step sees every contact of the woken
bodies.  Their contacts start cold (the warm start has no impulses of a sleeping pair).  Everything
runs in the serialized kernels in a fixed order (union-find by the lower index), so runs repeat bit
for bit; the sleep state is carried by checkpoints.  Not with joints or soft bodies (a scene error).
"""
from types import SimpleNamespace

import taichi as ti

from .layout import N_BODIES, SLEEP_SPEED, SLEEP_TIME

#: sleep states of a body
AWAKE, ASLEEP = 0, 1


def make_sleep(wd, f) -> SimpleNamespace:
    """ti.funcs over world ``wd``'s sleep fields: ``skip(a, b)`` (a pair generation leaves out), ``touched(a, b)``
    (wake what a contact of a and b wakes; 1 if it woke an island) and ``settle(nc, h)`` (the end of a step)."""
    counts, inv_m, col_v, col_w, n_col = wd.counts, wd.inv_m, wd.col_v, wd.col_w, wd.n_col
    state, still, island = wd.s_state, wd.s_still, wd.s_island

    @ti.func
    def resting(a):
        """Side a of a pair (a body, or collider -1 - a) neither moves nor wakes anything: asleep, fixed or
        a collider without motion."""
        out = False
        if a >= 0:
            out = state[a] == ASLEEP or inv_m[a] == 0
        else:
            if ti.static(n_col > 0):
                out = col_v[-1 - a].norm() == 0 and col_w[-1 - a].norm() == 0
        return out

    @ti.func
    def skip(a, b):
        """Neither side moves: an asleep island against itself, a fixed body or a still collider."""
        out = False
        if resting(b):
            out = resting(a)
        return out

    @ti.func
    def wake(b):
        tag = island[b]
        for k in range(counts[N_BODIES]):
            if state[k] == ASLEEP and island[k] == tag:
                state[k] = AWAKE
                still[k] = 0.0

    @ti.func
    def touched(a, b):
        woke = 0
        if state[b] == ASLEEP and not resting(a):
            wake(b)
            woke = 1
        if a >= 0:
            if state[a] == ASLEEP and not resting(b):
                wake(a)
                woke = 1
        return woke

    return SimpleNamespace(skip=skip, touched=touched, settle=_settle_func(wd, f), resting=resting)


def _settle_func(wd, f):
    """ti.func ``settle(nc, h)``: the islands of this step's ``nc`` contacts (union-find, the lower index the
    root); each awake dynamic body's time still; the islands still for ``sleep_time`` fall asleep."""
    counts, settings, v, w, inv_m, c_ab, b_radius = wd.counts, wd.settings, wd.v, wd.w, wd.inv_m, wd.c_ab, wd.b_radius
    state, still, island, parent, least = wd.s_state, wd.s_still, wd.s_island, wd.s_parent, wd.s_least

    @ti.func
    def find(i):
        r = i
        while parent[r] != r:
            parent[r] = parent[parent[r]]
            r = parent[r]
        return r

    @ti.func
    def settle(nc, h):
        nb = counts[N_BODIES]
        for b in range(nb):
            parent[b] = b
            least[b] = ti.cast(3.0e38, f)
        for c in range(nc):
            a, b = c_ab[c][0], c_ab[c][1]
            if a >= 0:
                if inv_m[a] > 0 and inv_m[b] > 0:
                    ra, rb = find(a), find(b)
                    if ra != rb:
                        parent[ti.max(ra, rb)] = ti.min(ra, rb)
        for b in range(nb):
            if inv_m[b] > 0 and state[b] == AWAKE:
                if v[b].norm() + w[b].norm() * b_radius[b] < settings[SLEEP_SPEED]:
                    still[b] += h
                else:
                    still[b] = 0.0
                r = find(b)
                least[r] = ti.min(least[r], still[b])
        for b in range(nb):
            if inv_m[b] > 0 and state[b] == AWAKE:
                r = find(b)
                if least[r] >= settings[SLEEP_TIME]:
                    state[b] = ASLEEP
                    island[b] = r
                    v[b] = ti.Vector.zero(f, 3)
                    w[b] = ti.Vector.zero(f, 3)

    return settle
