"""``[[rigid]]`` specs -> :class:`RigidArrays`: shape, mass, principal inertia and initial state.

Shapes use the collider conventions of :mod:`softbody.colliders` (``kind`` and ``p``), so contact
generation treats bodies and colliders alike and output reuses :func:`softbody.colliders.surface`:

- sphere: radius ``p[0]``
- box: half extents ``p[0:3]``
- capsule: radius ``p[0]``, the segment y in [-p[1], p[1]] of the local frame

The local frame is the principal frame, so the body inertia tensor is diagonal (``inertia``).
Nothing here imports Taichi.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, NamedTuple, Tuple

import numpy as np

from ..colliders import BOX, CAPSULE, SPHERE, ShapeParameters

DEFAULT_MASS = 1.0  #: kg, when neither mass nor density is given


@dataclass
class RigidArrays(ShapeParameters):
    """One rigid body (float64).

    Attributes
    ----------
    name : str
    kind : int, SPHERE, BOX or CAPSULE (collider constants)
    p : (4,) shape parameters (m)
    mass : float (kg); inertia : (3,) principal moments in the local frame (kg m^2)
    x0, v0, w0 : (3,) initial position (m), velocity (m/s), angular velocity (rad/s)
    q0 : (4,) initial orientation, unit quaternion w, x, y, z (local to world)
    restitution, friction : float
    stiffness, damping : float, penalty k (N/m) and c (N s/m) of contact with soft nodes
    fixed : bool, a fixed body has infinite mass and never moves
    """

    name: str
    kind: int
    p: np.ndarray
    mass: float
    inertia: np.ndarray
    x0: np.ndarray
    q0: np.ndarray
    v0: np.ndarray
    w0: np.ndarray
    restitution: float
    friction: float
    fixed: bool
    stiffness: float
    damping: float

    @property
    def inv_mass(self) -> float:
        return 0.0 if self.fixed else 1.0 / self.mass

    @property
    def inv_inertia(self) -> np.ndarray:
        return np.zeros(3) if self.fixed else 1.0 / self.inertia

    @property
    def bounding_radius(self) -> float:
        """Radius of a sphere about the centre that holds the whole shape (m)."""
        if self.kind == BOX:
            return float(np.linalg.norm(self.half_extents))
        return float(self.radius + (self.half_length if self.kind == CAPSULE else 0.0))


def volume(kind: int, p: np.ndarray) -> float:
    """Volume of a shape (m^3)."""
    if kind == SPHERE:
        return 4.0 / 3.0 * math.pi * p[0] ** 3
    if kind == BOX:
        return 8.0 * p[0] * p[1] * p[2]
    r, h = p[0], 2.0 * p[1]
    return math.pi * r * r * h + 4.0 / 3.0 * math.pi * r ** 3


def principal_inertia(kind: int, p: np.ndarray, mass: float) -> np.ndarray:
    """Principal moments of inertia (kg m^2) of a uniform solid shape of ``mass`` about its centre.

    A capsule is a cylinder of height H = 2 p[1] plus two hemispheres, mass shared by volume;
    each hemisphere (mass m_h) adds m_h (2 r^2 / 5 + H^2 / 4 + 3 H r / 8) about a transverse axis.
    """
    if kind == SPHERE:
        return np.full(3, 0.4 * mass * p[0] ** 2)
    if kind == BOX:
        a, b, c = (p[:3] ** 2)
        return mass / 3.0 * np.array([b + c, a + c, a + b])
    r, H = p[0], 2.0 * p[1]
    v_cyl, v_caps = math.pi * r * r * H, 4.0 / 3.0 * math.pi * r ** 3
    m_cyl = mass * v_cyl / (v_cyl + v_caps)
    m_hemi = 0.5 * (mass - m_cyl)
    axial = 0.5 * m_cyl * r * r + 2 * m_hemi * 0.4 * r * r
    transverse = m_cyl * (H * H / 12 + r * r / 4) + 2 * m_hemi * (0.4 * r * r + H * H / 4 + 3 * H * r / 8)
    return np.array([transverse, axial, transverse])


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def rigid_arrays(spec) -> RigidArrays:
    """Convert one ``[[rigid]]`` spec into :class:`RigidArrays`."""
    kind = {"sphere": SPHERE, "box": BOX, "capsule": CAPSULE}[spec.shape]
    p = np.zeros(4)
    if kind == BOX:
        p[:3] = spec.half_extents
    else:
        p[0] = spec.radius
        if kind == CAPSULE:
            p[1] = 0.5 * spec.length
    mass = spec.mass if spec.mass is not None else (
        spec.density * volume(kind, p) if spec.density is not None else DEFAULT_MASS)
    q = np.asarray(spec.orientation, float)
    return RigidArrays(name=spec.name, kind=kind, p=p, mass=float(mass), inertia=principal_inertia(kind, p, mass),
                       x0=np.asarray(spec.position, float), q0=q / np.linalg.norm(q),
                       v0=np.asarray(spec.velocity, float), w0=np.asarray(spec.angular_velocity, float),
                       restitution=spec.restitution, friction=spec.friction, fixed=spec.fixed,
                       stiffness=spec.stiffness, damping=spec.damping)


def build_rigids(scene) -> List[RigidArrays]:
    """All rigid bodies of a scene, in scene order."""
    return [rigid_arrays(s) for s in scene.rigid]


#: the two kinds of joint end: a point fixed in a rigid body, or a soft node
RIGID_END, NODE_END = 0, 1


class JointArrays(NamedTuple):
    """One ``[[joint]]`` distance constraint between two ends.

    kinds : (kind_a, kind_b), each RIGID_END or NODE_END
    ids : (index_a, index_b), a rigid body's index or a soft node's global simulation index
    local_a, local_b : (3,) the point in the body's local frame (m; zeros for a node)
    rest : float, the distance held (m)
    """

    kinds: Tuple[int, int]
    ids: Tuple[int, int]
    local_a: np.ndarray
    local_b: np.ndarray
    rest: float


def build_joints(scene, soft_bodies, body_offset, node_x, bodies) -> List[JointArrays]:
    """The scene's joints; ends name rigid bodies of ``bodies`` or nodes of ``soft_bodies`` (user numbering)."""
    names = [b.name for b in bodies]
    soft = [b.name for b in soft_bodies]
    out = []
    for k, j in enumerate(scene.joint):
        kinds, ids, locals_, world = [], [], [], []
        for end in ("a", "b"):
            e = getattr(j, end)
            if e.rigid is not None:
                r = names.index(e.rigid)
                kinds.append(RIGID_END)
                ids.append(r)
                locals_.append(np.asarray(e.point, float))
                world.append(bodies[r].x0 + quat_matrix(bodies[r].q0) @ np.asarray(e.point, float))
            else:
                s = soft.index(e.body)
                size = soft_bodies[s].n_nodes
                if e.node >= size:
                    raise scene.error(f"joint[{k}].{end}.node", f"node {e.node} out of range 0..{size - 1} of body "
                                      f"{e.body!r}")
                i = int(body_offset[s] + soft_bodies[s].node(e.node))
                kinds.append(NODE_END)
                ids.append(i)
                locals_.append(np.zeros(3))
                world.append(node_x[i])
        rest = j.length if j.length is not None else float(np.linalg.norm(world[1] - world[0]))
        out.append(JointArrays(tuple(kinds), tuple(ids), locals_[0], locals_[1], rest))
    return out
