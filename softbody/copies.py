"""Which scenes can run as copies of one batch, and how: the batch key (one topology, one integrator, one
precision), the copies' own gravity and collider rows (:class:`PerCopy`), the joined model, and the split of
a sweep's copies into batches of about equal work.  No Taichi: a sweep plans its batches with it
(:mod:`softbody.sweeps.execute`) before any runs; :mod:`softbody.batch` runs them.
"""
from __future__ import annotations

import dataclasses
import hashlib
from typing import List, Optional, Sequence

import numpy as np

from .colliders import MESH
from .builders.rigid import NODE_END
from .model import Model


#: integrators whose steps are node and spring passes only (implicit Euler's CG reduces over all nodes)
BATCHED_INTEGRATORS = ("explicit_euler", "symplectic_euler", "verlet", "rk4")


class Unbatchable(ValueError):
    """The scenes cannot run as one batch (the message says why)."""


def batch_key(model: Model) -> Optional[str]:
    """A digest that is equal for models that can be copies of one batch, or None when the model cannot be batched."""
    s = model.settings
    node_joints = any(kind == NODE_END for j in model.joints for kind in j.kinds)
    if (not model.n_nodes or node_joints or (model.contact_group >= 0).any()
            or model.stencils.groups or s.integrator not in BATCHED_INTEGRATORS
            or model.surface_loads is not None or model.tears or model.yields):
        return None
    h = hashlib.sha256(repr((s.integrator, s.precision, model.spring_damped, model.body_contact,
                             [b.n_nodes for b in model.bodies], len(model.rigid_bodies), len(model.joints))).encode())
    for a in (model.body_offset, model.spring_ij, model.node_pinned, model.tri_nodes, model.probe_node):
        h.update(repr(a.shape).encode() + np.ascontiguousarray(a).tobytes())
    for c in model.colliders:  # what the kernels compile in (the rest is a row of the collider fields per copy)
        _digest(h, (c.name, c.kind, c.response, c.moving, c.mu > 0, c.c > 0, c.sdf, c.mesh,
                    c.p if c.kind == MESH else None))
    return ("rigid:" if model.rigid_bodies else "") + h.hexdigest()  # execute.plan_units caps rigid batches


#: the collider data each copy may have its own of (a row of kernels/fields.py's col_* fields)
PER_COPY_COLLIDER = ("c0", "R0", "p", "v", "w", "k", "c", "mu", "e", "beta", "slop")


@dataclasses.dataclass
class PerCopy:
    """What the copies of a batch hold of their own beyond nodes and springs (on the joined model's ``per_copy``).

    ``node_copy`` (n,) int32: each node's copy; ``gravity`` (copies, 3) float64 each copy's gravity,
    None when all are equal (then compiled in); ``colliders``: every copy's colliders, copy j's
    collider ci at ci + len(colliders of one copy) * j, None when all copies have the same.
    """

    node_copy: np.ndarray
    gravity: Optional[np.ndarray]
    colliders: Optional[list]

    @classmethod
    def of(cls, models: Sequence[Model]) -> Optional["PerCopy"]:
        """The PerCopy of ``models`` as one batch, None where every copy has the first one's gravity and colliders."""
        g = np.array([m.gravity for m in models], dtype=np.float64)
        gravity = g if (g != g[0]).any() else None
        digest = lambda m: _collider_digest(m.colliders)  # noqa: E731
        first = digest(models[0])
        colliders = [c for m in models for c in m.colliders] if any(digest(m) != first for m in models) else None
        if gravity is None and colliders is None and not models[0].rigid_bodies:
            return None  # (a copy's rigid world needs node_copy: the node force pass picks its bodies by it)
        node_copy = np.repeat(np.arange(len(models), dtype=np.int32), [m.n_nodes for m in models])
        return cls(node_copy, gravity, colliders)


def _collider_digest(colliders) -> str:
    h = hashlib.sha256()
    for c in colliders:
        _digest(h, [getattr(c, a) for a in PER_COPY_COLLIDER])
    return h.hexdigest()


def _digest(h, value) -> None:
    if isinstance(value, np.ndarray):
        h.update(repr(value.shape).encode() + np.ascontiguousarray(value).tobytes())
    elif isinstance(value, (tuple, list)):
        for v in value:
            _digest(h, v)
    elif dataclasses.is_dataclass(value):
        for fld in dataclasses.fields(value):
            _digest(h, getattr(value, fld.name))
    else:
        h.update(repr(value).encode())


def concat_models(models: Sequence[Model]) -> Model:
    """One model of ``models`` side by side (node, spring and probe indices shifted), the colliders of the first
    and, where the copies differ in gravity or colliders, their :class:`PerCopy`."""
    m0 = models[0]
    nodes = np.cumsum([0] + [m.n_nodes for m in models])
    cat = lambda attr: np.concatenate([getattr(m, attr) for m in models])  # noqa: E731
    shifted = lambda attr: np.concatenate([getattr(m, attr) + o for m, o in zip(models, nodes)])  # noqa: E731
    body_offset = np.concatenate([m.body_offset[:-1] + o for m, o in zip(models, nodes)] + [nodes[-1:]])
    stencils = dataclasses.replace(m0.stencils, node_mask=np.concatenate([m.stencils.node_mask for m in models]),
                                   structured=np.concatenate([m.stencils.structured for m in models]), rest=cat("spring_rest"))
    return dataclasses.replace(
        m0, bodies=[b for m in models for b in m.bodies], body_offset=body_offset, node_x=cat("node_x"),
        node_v=cat("node_v"), node_m=cat("node_m"), node_pinned=cat("node_pinned"), node_radius=cat("node_radius"),
        spring_ij=shifted("spring_ij"), spring_k=cat("spring_k"), spring_c=cat("spring_c"),
        spring_rest=cat("spring_rest"), stencils=stencils, tri_nodes=shifted("tri_nodes"),
        probe_node=shifted("probe_node"), probe_names=[n for m in models for n in m.probe_names],
        contact_group=cat("contact_group"), self_collision=cat("self_collision"),
        spring_damage=None if m0.spring_damage is None else cat("spring_damage"), per_copy=PerCopy.of(models),
        rigid_bodies=[], joints=[])  # each copy's rigid world is its own (CopyWorlds)


def split_evenly(costs: Sequence[float], parts: int) -> List[List[int]]:
    """Indices of ``costs`` in ``parts`` groups of about equal total cost (the largest first to the least loaded)."""
    parts = max(1, min(parts, len(costs)))
    groups, load = [[] for _ in range(parts)], [0.0] * parts
    for i in sorted(range(len(costs)), key=lambda i: -costs[i]):
        g = min(range(parts), key=lambda q: load[q])
        groups[g].append(i)
        load[g] += costs[i]
    return [sorted(g) for g in groups if g]


def step_cost(model: Model) -> float:
    """Node steps of a run, as it plans them (dt = "auto" from its integrator's limit, damping included), the
    limit read off a table: thousands of runs are weighed in a second."""
    from .simulation import planned_timing

    return float(planned_timing(model, table=True).total_steps * max(model.n_nodes, 1))
