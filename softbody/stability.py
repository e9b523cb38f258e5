"""Explicit stability estimate from the Gershgorin bound (docs/validation.md section 5).

For node i: K_i = 2 sum_j k_ij + k_contact and C_i = 2 sum_j c_ij + c_contact, so the highest
frequency of the mesh is bounded by omega_max^2 <= max_i K_i / m_i.  k_contact is the stiffest
collider or rigid body (a node is assumed to touch one at a time).  Each integrator maps the damping
ratio zeta_i = C_i / (2 sqrt(K_i m_i)) to its stable omega h; the dt limit is the smallest
omega_h_limit(zeta_i) / omega_i over all free nodes.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Callable, Dict

import numpy as np

from .model import Model


@dataclass
class StabilityEstimate:
    omega_max: float  #: rad/s, largest Gershgorin frequency bound over free nodes
    zeta: float  #: damping ratio at the node that sets the dt limit
    dt_limit: float  #: s, largest stable step of the chosen integrator (inf: unconditionally stable)
    limiting_body: str
    limiting_node: int
    body_omega_max: Dict[str, float]

    def as_dict(self) -> dict:
        d = asdict(self)
        d["dt_limit"] = d["dt_limit"] if math.isfinite(d["dt_limit"]) else None
        return d


def node_bounds(model: Model):
    """Per-node (K_i, C_i): Gershgorin row sums of the stiffness and damping matrices."""
    n = model.n_nodes
    K = np.zeros(n)
    C = np.zeros(n)
    for end in (0, 1):
        np.add.at(K, model.spring_ij[:, end], 2 * np.abs(model.spring_k))  # bending has k < 0 springs
        np.add.at(C, model.spring_ij[:, end], 2 * model.spring_c)
    penalty = [c for c in model.colliders if c.response == "penalty"]  # impulse and projection add no spring
    if penalty or model.rigid_contact_k > 0:
        K += max([c.k for c in penalty] + [model.rigid_contact_k])
        C += max([c.c for c in penalty] + [model.rigid_contact_c])
    touching = model.contact_group >= 0  # node-node contact: counted as one more contact spring
    K[touching] += model.node_contact_k
    C[touching] += model.node_contact_c
    return K, C


def _zeta(model: Model, K: np.ndarray, C: np.ndarray) -> np.ndarray:
    return np.divide(C, 2 * np.sqrt(K * model.node_m), out=np.zeros_like(C), where=K > 0)


def estimate_many(models, omega_h_limit: Callable[[np.ndarray], np.ndarray]) -> list:
    """:func:`estimate` of each model, the same numbers; ``omega_h_limit`` is asked once for every model's
    damping ratios first (an integrator's limits are computed together and remembered: a batch of runs whose
    dampings all differ costs one pass, not one a run)."""
    bounds = [node_bounds(m) for m in models]
    if models:
        omega_h_limit(np.concatenate([_zeta(m, K, C) for m, (K, C) in zip(models, bounds)]))
    return [estimate(m, omega_h_limit, b) for m, b in zip(models, bounds)]


def estimate(model: Model, omega_h_limit: Callable[[np.ndarray], np.ndarray], bounds=None) -> StabilityEstimate:
    """Stability estimate for ``model`` under an integrator whose stable omega h is ``omega_h_limit(zeta)``
    (``bounds``: its :func:`node_bounds`, when already known)."""
    K, C = node_bounds(model) if bounds is None else bounds
    free = ~model.node_pinned & (K > 0)
    omega = np.sqrt(K / model.node_m)
    zeta = _zeta(model, K, C)
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = np.where(free, omega_h_limit(zeta) / omega, np.inf)
    body_omega = {}
    for b, body in enumerate(model.bodies):
        sl = slice(model.body_offset[b], model.body_offset[b + 1])
        body_omega[body.name] = float(np.max(omega[sl][free[sl]], initial=0.0))
    i = int(np.argmin(dt)) if len(dt) else 0
    if len(dt) and not np.isfinite(dt[i]):  # unconditionally stable: report the fastest node
        i = int(np.argmax(np.where(free, omega, -1.0)))
    name, local = model.locate(i)
    return StabilityEstimate(omega_max=float(np.max(omega[free], initial=0.0)), zeta=float(zeta[i]) if len(zeta) else 0.0,
                             dt_limit=float(dt[i]) if len(dt) else math.inf, limiting_body=name,
                             limiting_node=local, body_omega_max=body_omega)
