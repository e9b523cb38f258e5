"""Model: every body, collider, rigid body, joint and probe of a scene, and its settings, as NumPy arrays.

Static data only (masses, springs, adjacency, colliders, run settings); the dynamic state
(:class:`~softbody.state.State`) lives in Taichi fields owned by the solver.  The model is the
last stage that sees the scene: :meth:`Model.from_scene` reads it, and nothing downstream does.  Springs are stored as a list (for energies
and output); for the force passes, those of grid bodies that share their family's parameters as
stencils (:mod:`softbody.builders.stencil`) and the others as per-node CSR adjacency (:meth:`Model.csr`);
both are gathered (node i reads its neighbours, writes only itself), so no float atomics and
bit-for-bit determinism.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, List, Optional, Union

import numpy as np

from .builders import BodyArrays, build_body
from .builders.colliders import collider_arrays
from .builders.stencil import Stencils, find_stencils
from .builders.surface import SurfaceLoads, surface_loads
from .colliders import ColliderArrays
from .errors import SceneError, located
from .builders.rigid import JointArrays, RigidArrays, build_joints, build_rigids

if TYPE_CHECKING:  # the schema is read duck-typed: only from_scene sees it
    from .scene import SceneSpec


@dataclass(frozen=True)
class Settings:
    """How a scene is run: the ``[simulation]`` table, minus what the model arrays already hold.

    name : the scene's name (output file names); source : where it came from (error messages)
    fingerprint : SHA-256 of the scene without ``simulation.duration`` (checkpoints match on it)
    The rest are the ``[simulation]`` keys of the same names (docs/scene-format.md).
    """

    name: str
    source: str
    fingerprint: str
    duration: float
    dt: Union[str, float]
    dt_safety: float
    integrator: str
    frame_rate: float
    precision: str
    probe_rate: Union[None, str, float]
    execution: str
    cg_tolerance: float
    cg_max_iterations: int

    def error(self, path: str, message: str) -> SceneError:
        """A :class:`~softbody.errors.SceneError` at key ``path`` of this scene."""
        return located(self.source, path, message)


@dataclass(frozen=True)
class Impulse:
    """The ``[impulse]`` settings of the rigid-body solver (docs/scene-format.md), copied field by field from
    the scene's :class:`~softbody.scene.ImpulseSpec`, which holds their defaults."""

    iterations: int
    beta: float
    slop: float
    correction: str
    restitution_threshold: float
    margin: float
    collision_iterations: int
    warm_start: float
    warm_friction: float
    sleep: Optional[bool]  # None: wherever bodies may sleep (rigid/world.py)
    sleep_time: float
    sleep_speed: float
    tolerance: float
    reuse_distance: float
    schedule: str
    substeps: int
    substep_iterations: int
    contact_hertz: float
    damping_ratio: float
    push_speed: float


def settings_of(scene: "SceneSpec") -> Settings:
    sim = scene.simulation
    data = scene.model_dump(mode="json")
    data["simulation"].pop("duration", None)
    if "air" not in scene.model_fields_set:  # scenes without air keys keep the fingerprint they had
        data.pop("air", None)
    for key in ("tolerance", "reuse_distance"):  # nor those without these
        if "impulse" in data and key not in scene.impulse.model_fields_set:
            data["impulse"].pop(key, None)
    for body in data.get("body", []):
        for key in ("air", "pressure"):
            if body.get(key, 0) is None:
                body.pop(key)
    digest = hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()
    keys = ("duration", "dt", "dt_safety", "integrator", "frame_rate", "precision", "probe_rate", "execution",
            "cg_tolerance", "cg_max_iterations")
    return Settings(name=scene.name, source=scene.source, fingerprint=digest, **{k: getattr(sim, k) for k in keys})


@dataclass
class Model:
    """All bodies of a scene concatenated; node and spring indices are global.

    Attributes
    ----------
    bodies : list of BodyArrays, in scene order
    body_offset : (b + 1,) int64, nodes of body b are body_offset[b]:body_offset[b + 1]
    node_x, node_v : (n, 3) float64 initial positions and velocities
    node_m : (n,) float64 masses; node_pinned : (n,) bool; node_radius : (n,) float64
    spring_ij : (s, 2) int64, each spring from its lower to its higher node index;
        spring_k, spring_c, spring_rest : (s,) float64
    spring_damage : (s, 3) float64 tear strain, yield strain (inf: none) and plastic rate (1/s) of
        each spring (:func:`softbody.builders.damage_table`); :attr:`tears` and :attr:`yields` say whether any
    stencils : :class:`~softbody.builders.stencil.Stencils`, the springs of grid bodies that run as
        stencils (per-node direction masks, the groups' offsets and parameters, which springs);
        :meth:`csr` gives the adjacency of the others (or of all, for an integrator without stencils)
    tri_nodes : (t, 3) int64 global nodes of every body's surface triangles (cloth triangles, mesh
        shell faces; :attr:`BodyArrays.triangles`), for node-triangle contact
    colliders : list of ColliderArrays
    rigid_bodies : list of RigidArrays; joints : list of JointArrays; impulse : Impulse
    settings : Settings
    probe_node : (p,) int64 global node of each probe; probe_names : list of str
    gravity : (3,) float64
    contact_group : (n,) int32 body index of nodes taking part in node-node and node-triangle
        contact, else -1
    self_collision : (b,) bool per body; body_contact : bool (contact between different bodies)
    node_contact_k, node_contact_c : node-node and node-triangle penalty stiffness (N/m) and damping
        (N s/m)
    surface_loads : :class:`~softbody.builders.surface.SurfaceLoads` the air and pressure loads on the
        faces of bodies with ``air`` or ``pressure``, None without any
    rigid_contact_k, rigid_contact_c : stiffest and most damped ``[[rigid]]`` penalty contact with
        soft nodes (N/m, N s/m; 0 without rigid bodies)
    per_copy : :class:`softbody.copies.PerCopy`, set only on a batch's joined model whose copies differ
        in gravity or collider parameters (the kernels then read them per copy); None otherwise
    """

    bodies: List[BodyArrays]
    body_offset: np.ndarray
    node_x: np.ndarray
    node_v: np.ndarray
    node_m: np.ndarray
    node_pinned: np.ndarray
    node_radius: np.ndarray
    spring_ij: np.ndarray
    spring_k: np.ndarray
    spring_c: np.ndarray
    spring_rest: np.ndarray
    stencils: Stencils
    tri_nodes: np.ndarray
    colliders: List[ColliderArrays]
    probe_node: np.ndarray
    probe_names: List[str]
    gravity: np.ndarray
    contact_group: np.ndarray
    self_collision: np.ndarray
    body_contact: bool
    node_contact_k: float
    node_contact_c: float
    settings: Settings
    impulse: Impulse
    rigid_bodies: List[RigidArrays]
    joints: List[JointArrays]
    rigid_contact_k: float = 0.0
    rigid_contact_c: float = 0.0
    surface_loads: Optional[SurfaceLoads] = None
    spring_damage: np.ndarray = None
    per_copy: Optional[object] = None

    @property
    def tears(self) -> bool:
        """Some spring breaks above a tear strain (kernels/damage.py)."""
        return self.spring_damage is not None and bool(np.isfinite(self.spring_damage[:, 0]).any())

    @property
    def yields(self) -> bool:
        """Some spring's rest length creeps above a yield strain (kernels/damage.py)."""
        return self.spring_damage is not None and bool(np.isfinite(self.spring_damage[:, 1]).any())

    @property
    def n_nodes(self) -> int:
        return len(self.node_x)

    @property
    def n_springs(self) -> int:
        return len(self.spring_ij)

    @property
    def spring_damped(self) -> bool:
        return bool(np.any(self.spring_c > 0))

    def csr(self, stencils: bool) -> "Csr":
        """The springs of the general path and their per-node adjacency: those the stencils do not
        carry when ``stencils``, else every spring."""
        key = "_csr_stencils" if stencils else "_csr_all"
        if key not in self.__dict__:
            self.__dict__[key] = Csr.of(self, self.stencils.structured if stencils else None)
        return self.__dict__[key]

    @cached_property
    def node_sim_of_user(self) -> np.ndarray:
        """(n,) int64: the simulation index of each node in the user's numbering (bodies in scene order)."""
        parts = [o + (np.arange(b.n_nodes) if b.order is None else b.rank) for b, o in zip(self.bodies, self.body_offset)]
        return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, dtype=np.int64)

    def to_user(self, a: np.ndarray) -> np.ndarray:
        """Per-node array ``a`` (simulation order) in the user's numbering."""
        return a[self.node_sim_of_user]

    def from_user(self, a: np.ndarray) -> np.ndarray:
        """Per-node array ``a`` in the user's numbering, in simulation order."""
        out = np.empty_like(a)
        out[self.node_sim_of_user] = a
        return out

    @property
    def body_rows(self):
        """Soft body name -> ``slice`` of its nodes (global indices)."""
        return {b.name: slice(int(o), int(o) + b.n_nodes) for b, o in zip(self.bodies, self.body_offset)}

    def locate(self, node: int):
        """(body name, node index in the user's numbering) of global node ``node``."""
        b = int(np.searchsorted(self.body_offset, node, side="right") - 1)
        body, local = self.bodies[b], int(node - self.body_offset[b])
        return body.name, local if body.order is None else int(body.order[local])

    @classmethod
    def from_scene(cls, scene: "SceneSpec") -> "Model":
        bodies = [build_body(scene, i) for i in range(len(scene.body))]
        offset = np.cumsum([0] + [b.n_nodes for b in bodies])
        parts = bodies or [_no_nodes()]  # a scene of rigid bodies only
        cat = lambda attr: np.concatenate([getattr(b, attr) for b in parts])  # noqa: E731
        # lower index first (a spring is symmetric): a node's row then holds the springs it ends, then those it starts
        ij = np.sort(np.concatenate([b.spring_ij + o for b, o in zip(parts, offset)]).reshape(-1, 2), axis=1)
        stencils = find_stencils(parts, offset, ij, cat("spring_k"), cat("spring_c"), cat("spring_rest"))
        names = [b.name for b in bodies]
        for k, p in enumerate(scene.probe):
            size = bodies[names.index(p.body)].n_nodes
            if not -size <= p.node < size:
                raise scene.error(f"probe[{k}].node", f"node {p.node} out of range 0..{size - 1} (or -{size}..-1 from "
                                  f"the end) of body {p.body!r}")
        probe_node = np.array([offset[names.index(p.body)] + bodies[names.index(p.body)].node(p.node % len(
            bodies[names.index(p.body)].node_x))
                               for p in scene.probe], dtype=np.int64)
        node_x = cat("node_x")
        rigid_bodies = build_rigids(scene)
        imp = scene.impulse
        return cls(bodies=bodies, body_offset=offset, node_x=node_x, node_v=cat("node_v"),
                   node_m=cat("node_m"), node_pinned=cat("node_pinned"),
                   node_radius=np.concatenate([np.full(b.n_nodes, b.radius) for b in parts]),
                   spring_ij=ij, spring_k=cat("spring_k"), spring_c=cat("spring_c"),
                   spring_rest=stencils.rest, stencils=stencils,
                   tri_nodes=np.concatenate([b.triangles + o for b, o in zip(parts, offset)]),
                   colliders=[collider_arrays(c, scene, f"collider[{k}]") for k, c in enumerate(scene.collider)],
                   probe_node=probe_node, probe_names=[p.name for p in scene.probe],
                   gravity=np.asarray(scene.simulation.gravity, dtype=np.float64),
                   settings=settings_of(scene), rigid_bodies=rigid_bodies,
                   joints=build_joints(scene, bodies, offset, node_x, rigid_bodies),
                   impulse=Impulse(**{k: getattr(imp, k) for k in Impulse.__dataclass_fields__}),
                   rigid_contact_k=max((r.stiffness for r in scene.rigid), default=0.0),
                   rigid_contact_c=max((r.damping for r in scene.rigid), default=0.0),
                   surface_loads=surface_loads(scene, bodies, offset), spring_damage=_damage(parts),
                   **node_contact(scene, bodies, offset))


def node_contact(scene: "SceneSpec", bodies, offset) -> dict:
    """Which nodes take part in node-node contact (``self_collision``, ``body_contact``) and how stiff."""
    sim = scene.simulation
    flags = np.array([b.self_collision for b in scene.body], dtype=bool)
    group = np.full(int(offset[-1]), -1, dtype=np.int32)
    for k, body in enumerate(bodies):
        if flags[k] or sim.body_contact:
            if body.radius <= 0:
                raise scene.error(f"body[{k}].radius", "self_collision and body_contact need a contact thickness "
                                  "radius > 0 m on every colliding body")
            group[offset[k]:offset[k + 1]] = k
    return {"contact_group": group, "self_collision": flags, "body_contact": bool(sim.body_contact),
            "node_contact_k": float(sim.node_contact_stiffness), "node_contact_c": float(sim.node_contact_damping)}


def _damage(parts) -> np.ndarray:
    """The model's (s, 3) spring damage table: each body's, or rows of no damage."""
    from .builders import NO_DAMAGE

    return np.concatenate([b.spring_damage if b.spring_damage is not None else
                           np.tile(np.array(NO_DAMAGE), (b.n_springs, 1)) for b in parts]).reshape(-1, 3)


def _no_nodes() -> BodyArrays:
    """An empty body, so a scene without soft bodies concatenates to zero-length arrays."""
    z = np.zeros(0)
    return BodyArrays(name="", node_x=np.zeros((0, 3)), node_v=np.zeros((0, 3)), node_m=z, node_pinned=z.astype(bool),
                      spring_ij=np.zeros((0, 2), dtype=np.int64), spring_k=z, spring_c=z, spring_rest=z,
                      spring_kind=z.astype(np.int8))


@dataclass
class Csr:
    """Springs of the general (CSR) path: a subset of the model's, with their adjacency.

    spring : (s',) int64 index into the model's springs; ij (s', 2), k, c, rest (s',); damage (s', 3)
    adj_offset : (n + 1,) int64 CSR row starts; adj_node, adj_spring : (2 s',) int64 (neighbour,
        index into this subset), rows sorted by neighbour; adj_split : (n,) int64 the first entry
        of each row whose neighbour is above the node
    """

    spring: np.ndarray
    ij: np.ndarray
    k: np.ndarray
    c: np.ndarray
    rest: np.ndarray
    damage: np.ndarray
    adj_offset: np.ndarray
    adj_node: np.ndarray
    adj_spring: np.ndarray
    adj_split: np.ndarray

    @classmethod
    def of(cls, model: "Model", exclude=None) -> "Csr":
        keep = np.arange(model.n_springs) if exclude is None else np.flatnonzero(~exclude)
        ij, n = model.spring_ij[keep], model.n_nodes
        off, nb, sp = csr_adjacency(ij, n)
        return cls(spring=keep, ij=ij, k=model.spring_k[keep], c=model.spring_c[keep], rest=model.spring_rest[keep],
                   damage=_damage([model])[keep] if model.spring_damage is None else model.spring_damage[keep], adj_offset=off, adj_node=nb, adj_spring=sp, adj_split=off[:-1] + np.bincount(ij[:, 1], minlength=n))


def csr_adjacency(ij: np.ndarray, n: int):
    """Per-node adjacency of undirected springs ``ij``: (offset (n+1,), neighbour, spring index).

    Each spring appears once in the row of each of its two nodes; rows are sorted by
    neighbour so the summation order (and so the result) is fixed.
    """
    s = len(ij)
    rows = np.concatenate([ij[:, 0], ij[:, 1]])
    cols = np.concatenate([ij[:, 1], ij[:, 0]])
    spring = np.concatenate([np.arange(s), np.arange(s)])
    order = np.lexsort((cols, rows))
    offset = np.zeros(n + 1, dtype=np.int64)
    np.add.at(offset, rows + 1, 1)
    return np.cumsum(offset), cols[order].astype(np.int64), spring[order].astype(np.int64)
