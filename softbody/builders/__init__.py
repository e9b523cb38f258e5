"""Body specs -> plain NumPy arrays (:class:`BodyArrays`); one module per body type.

Builders are registered by the scene ``type`` they handle, so adding a body type touches
nothing else.  Nothing here imports Taichi.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, Dict, Optional, Tuple

import numpy as np

from ..scene import SceneSpec
from .meshfile import surface_triangles

#: spring kinds, recorded per spring for reports
SPRING_KINDS = ("structural", "shear", "bend", "user", "attach")


@dataclass
class BodyArrays:
    """One body's nodes, springs and output cells (float64, converted once in the model).

    Attributes
    ----------
    name : str
    node_x, node_v : (n, 3) float64 positions (m) and velocities (m/s)
    node_m : (n,) float64 masses (kg)
    node_pinned : (n,) bool, pinned nodes never move
    spring_ij : (s, 2) int64 node indices (local to the body)
    spring_k, spring_c, spring_rest : (s,) float64 stiffness (N/m), damping (N s/m), rest length (m)
    spring_kind : (s,) int8 index into :data:`SPRING_KINDS`
    cells : dict meshio cell type -> (c, nv) int64 connectivity, for output, in the user's numbering
    radius : float contact thickness (m)
    order : (n,) int64 or None; the user's numbering (file vertices, pins, probes, joints) differs
        from the simulation's when set: simulation node k is user node ``order[k]`` (see
        :func:`spatial_order`).  Arrays above are in simulation order, ``cells`` in user order.
    grid : (nx, ny, nz) or None; the nodes form a lattice, node (i, j, l) at index (l ny + j) nx + i
        (cloth, block and rope bodies), so springs along a fixed lattice offset can run as a
        stencil (:mod:`softbody.builders.stencil`)
    spring_damage : (s, 3) float64 or None; per spring its tear strain, yield strain (inf: none)
        and plastic rate (1/s), when the body tears or yields (:func:`damage_table`), else None
    """

    name: str
    node_x: np.ndarray
    node_v: np.ndarray
    node_m: np.ndarray
    node_pinned: np.ndarray
    spring_ij: np.ndarray
    spring_k: np.ndarray
    spring_c: np.ndarray
    spring_rest: np.ndarray
    spring_kind: np.ndarray
    cells: Dict[str, np.ndarray] = field(default_factory=dict)
    radius: float = 0.0
    order: Optional[np.ndarray] = None
    grid: Optional[Tuple[int, int, int]] = None
    spring_damage: Optional[np.ndarray] = None

    def node(self, user: int) -> int:
        """Simulation index (local to the body) of the user's node ``user``."""
        return int(user if self.order is None else self.rank[user])

    @cached_property
    def rank(self) -> np.ndarray:
        """Inverse of ``order``: ``rank[u]`` is the simulation index of user node u."""
        return inverse_permutation(self.order)

    def user_order(self, a: np.ndarray) -> np.ndarray:
        """Per-node array ``a`` (simulation order) in the user's node order."""
        return a if self.order is None else a[self.rank]

    @property
    def n_nodes(self) -> int:
        return len(self.node_x)

    @property
    def n_springs(self) -> int:
        return len(self.spring_ij)

    @property
    def triangles(self) -> np.ndarray:
        """(t, 3) int64 surface triangles (local simulation indices) of the output cells, quads split
        in two (:func:`~softbody.builders.meshfile.surface_triangles`); empty for bodies without faces."""
        tris = surface_triangles(self.cells)
        return tris if self.order is None else self.rank[tris]


@dataclass
class Springs:
    """Springs under construction: pairs plus per-spring k, c and kind."""

    ij: list = field(default_factory=list)
    k: list = field(default_factory=list)
    c: list = field(default_factory=list)
    kind: list = field(default_factory=list)
    rest: list = field(default_factory=list)  # None entries: rest = initial length

    def add(self, pairs: np.ndarray, k, c, kind: str, rest=np.nan) -> None:
        """Springs joining ``pairs``; ``k``, ``c`` and ``rest`` are one value for all, or one a pair
        (rest NaN: the initial length)."""
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        self.ij.append(pairs)
        self.k.append(np.broadcast_to(np.asarray(k, dtype=np.float64), (len(pairs),)).copy())
        self.c.append(np.broadcast_to(np.asarray(c, dtype=np.float64), (len(pairs),)).copy())
        self.kind.append(np.full(len(pairs), SPRING_KINDS.index(kind), dtype=np.int8))
        self.rest.append(np.broadcast_to(np.asarray(rest, dtype=np.float64), (len(pairs),)).copy())

    def arrays(self):
        if not self.ij:
            e = np.zeros(0)
            return np.zeros((0, 2), np.int64), e, e, e, np.zeros(0, np.int8)
        return (np.concatenate(self.ij), np.concatenate(self.k), np.concatenate(self.c),
                np.concatenate(self.rest), np.concatenate(self.kind))


#: named pins a builder understands: name -> node indices
PinNames = Dict[str, np.ndarray]


@dataclass
class Built:
    """What a builder makes of a body spec, before :func:`build_body` checks and completes it.

    x : (n, 3) node positions (m), in the user's numbering; springs : :class:`Springs`
    cells : meshio cell type -> connectivity, for output; pins : pin name -> node indices
    masses, velocities : per-node values when the spec lists them, else None (the spec's total
    mass or node_mass, and its velocity, apply); reorder : store the nodes in a spatial order
    (mesh bodies: neighbours close in memory), keeping the user's numbering outside; grid : the
    lattice shape (nx, ny, nz) of a grid-built body (:attr:`BodyArrays.grid`), else None
    """

    x: np.ndarray
    springs: Springs
    cells: Dict[str, np.ndarray]
    pins: PinNames = field(default_factory=dict)
    masses: Optional[list] = None
    velocities: Optional[list] = None
    reorder: bool = False
    grid: Optional[Tuple[int, int, int]] = None


def lumped_masses(density: float, spacing, counts) -> np.ndarray:
    """Node masses of a regular grid of ``counts`` nodes a side, ``spacing`` apart, of a material of ``density``.

    Each node carries the mass of the cells around it (trapezoidal weights: half a cell at a face,
    a quarter at an edge of a sheet), so the total is density times the body's length, area or
    volume, and a chain's weight sits where a continuous one's does at any resolution.
    Nodes are numbered with the first axis fastest, as the grid builders number them.
    """
    w = np.ones(1)
    for n, h in zip(counts, spacing):
        axis = np.full(n, float(h))
        axis[[0, -1]] *= 0.5
        w = np.multiply.outer(axis, w).ravel()  # the later axis varies slowest
    return density * w


def bending_springs(springs: Springs, lines: np.ndarray, kb) -> None:
    """Springs giving each line of nodes (the rows of ``lines``, straight and evenly spaced at rest)
    the bending energy 1/2 kb |x_(i-1) - 2 x_i + x_(i+1)|^2 at every inner node (kb one value, or one a line).

    That energy is linear in the positions, so it is a sum of zero-rest-length springs
    (1/2 k |x_a - x_b|^2): with a = x_(i-1) - x_i, b = x_i - x_(i+1),
    |a - b|^2 = 2 |a|^2 + 2 |b|^2 - |a + b|^2, so 2 kb on each of the two segments and -kb
    across both.  Summed over the inner nodes a segment gets 2 kb from each inner end it has.
    Undamped (a negative damper could feed energy in).  docs/materials.md derives kb from B.
    """
    lines = np.asarray(lines, dtype=np.int64)
    m, n = lines.shape
    if n < 3:
        return
    kb = np.broadcast_to(np.asarray(kb, dtype=np.float64), (m,))[:, None]
    inner = np.zeros(n)
    inner[1:-1] = 1.0  # node i is the middle of a bending triple
    seg = 2.0 * kb * (inner[:-1] + inner[1:])  # segment (i, i + 1)
    springs.add(np.stack([lines[:, :-1], lines[:, 1:]], axis=-1), seg.ravel(), 0.0, "bend", rest=0.0)
    springs.add(np.stack([lines[:, :-2], lines[:, 2:]], axis=-1), np.repeat(-kb, n - 2, axis=1).ravel(), 0.0,
                "bend", rest=0.0)


def kelvin_voigt(k, material) -> float:
    """Spring damping c (N s/m) of a spring of stiffness ``k`` in ``material``: k x damping_time."""
    return k * material.damping_time


#: body type -> builder(spec, scene, where) -> Built
BUILDERS: Dict[str, Callable[..., Built]] = {}


def register(kind: str):
    def deco(fn):
        BUILDERS[kind] = fn
        return fn
    return deco


def build_body(scene: SceneSpec, index: int) -> BodyArrays:
    """Build body ``index`` of ``scene`` into arrays, checking pins, masses and springs."""
    spec = scene.body[index]
    where = f"body[{index}]"
    out = BUILDERS[spec.type](spec, scene, where)
    x = np.asarray(out.x, dtype=np.float64).reshape(-1, 3)
    n = len(x)
    if not np.isfinite(x).all():
        raise scene.error(where, "node positions must be finite numbers")

    ij, k, c, rest, kind = out.springs.arrays()
    if len(ij):
        bad = np.flatnonzero((ij < 0).any(1) | (ij >= n).any(1))
        if len(bad):
            raise scene.error(f"{where}.springs[{bad[0]}]", f"node index out of range 0..{n - 1}: {ij[bad[0]].tolist()}")
        same = np.flatnonzero(ij[:, 0] == ij[:, 1])
        if len(same):
            raise scene.error(f"{where}.springs[{same[0]}]", f"joins node {ij[same[0], 0]} to itself")
        length = np.linalg.norm(x[ij[:, 0]] - x[ij[:, 1]], axis=1)
        zero = np.flatnonzero(np.isnan(rest) & (length <= 1e-12))  # bending's zero-rest springs are meant
        rest = np.where(np.isnan(rest), length, rest)
        if len(zero):
            i, j = ij[zero[0]]
            raise scene.error(f"{where}.springs[{zero[0]}]", f"zero-length spring: nodes {i} and {j} coincide; "
                              "move them apart or give a rest length > 0 m")

    masses = out.masses
    if masses is not None:
        if len(masses) != n:
            raise scene.error(f"{where}.masses", f"needs one mass per node ({n}), got {len(masses)}")
        m = np.asarray(masses, dtype=np.float64)
    elif spec.node_mass is not None:
        m = np.full(n, spec.node_mass)
    else:
        m = np.full(n, (spec.mass if spec.mass is not None else 1.0) / n)

    v = np.tile(np.asarray(spec.velocity, dtype=np.float64), (n, 1))
    velocities = out.velocities
    if velocities is not None:
        if len(velocities) != n:
            raise scene.error(f"{where}.velocities", f"needs one velocity per node ({n}), got {len(velocities)}")
        v = np.asarray(velocities, dtype=np.float64).reshape(n, 3)

    pinned = np.zeros(n, dtype=bool)
    names: PinNames = out.pins
    for p, entry in enumerate(spec.pin):
        if isinstance(entry, str):
            if entry not in names:
                allowed = ", ".join(names) if names else "none for this body type (give node indices)"
                raise scene.error(f"{where}.pin[{p}]", f"unknown pin name {entry!r}; allowed: {allowed}")
            pinned[names[entry]] = True
        elif entry >= n:
            raise scene.error(f"{where}.pin[{p}]", f"node index {entry} out of range 0..{n - 1}")
        else:
            pinned[entry] = True
    v[pinned] = 0.0

    order = spatial_order(x) if out.reorder else None
    if order is not None:  # neighbours close in memory; everything user-facing keeps the user's numbering
        x, v, m, pinned, ij = x[order], v[order], m[order], pinned[order], inverse_permutation(order)[ij]
        by_node = np.lexsort((ij.max(axis=1), ij.min(axis=1)))  # the spring pass then walks the nodes in order
        ij, k, c, rest, kind = ij[by_node], k[by_node], c[by_node], rest[by_node], kind[by_node]
    return BodyArrays(name=spec.name, node_x=x, node_v=v, node_m=m, node_pinned=pinned, spring_ij=ij,
                      spring_k=k, spring_c=c, spring_rest=rest, spring_kind=kind,
                      cells={t: np.asarray(cv, dtype=np.int64) for t, cv in out.cells.items() if len(cv)},
                      radius=float(spec.radius), order=order, grid=None if order is not None else out.grid,
                      spring_damage=damage_table(spec, kind, rest))


#: no tearing and no yield: the :attr:`BodyArrays.spring_damage` row of a spring that never changes
NO_DAMAGE = (np.inf, np.inf, 0.0)


def damage_table(spec, kind: np.ndarray, rest: np.ndarray) -> Optional[np.ndarray]:
    """Per spring (tear_strain, yield_strain, plastic_rate) of a body spec, or None when none is set.

    The body's keys hold for all its springs; a cloth's ``shear`` and ``bend`` tables may set
    their own for their family.  Springs of rest length 0 (the bending springs of a material's
    bending rigidity) have no strain, so they neither tear nor yield.
    """
    fams = {SPRING_KINDS.index(name): getattr(spec, name, None) for name in ("shear", "bend")}
    sets = [spec] + [f for f in fams.values() if f is not None]
    if all(s.tear_strain is None and s.yield_strain is None for s in sets):
        return None
    table = np.tile(np.array(NO_DAMAGE), (len(kind), 1))
    for code in np.unique(kind):
        own = fams.get(int(code))
        keys = spec if own is None else own
        row = [getattr(keys, a) if getattr(keys, a) is not None else getattr(spec, a) for a in
               ("tear_strain", "yield_strain", "plastic_rate")]
        table[kind == code] = [np.inf if row[0] is None else row[0], np.inf if row[1] is None else row[1],
                               0.0 if row[2] is None else row[2]]
    table[rest <= 0] = NO_DAMAGE
    return table


def inverse_permutation(order: np.ndarray) -> np.ndarray:
    """``rank`` with ``rank[order[k]] = k``."""
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank


def spatial_order(x: np.ndarray, bits: int = 10) -> np.ndarray:
    """Node order along a Z-order (Morton) curve through the bounding box of ``x``.

    Nodes close in space end up close in memory, so a node's springs gather from a few cache
    lines.  Grid-built bodies (cloth, block, rope) are in row order already and keep it.
    """
    if len(x) < 2:
        return np.arange(len(x))
    lo, span = x.min(axis=0), float(np.ptp(x, axis=0).max()) or 1.0
    q = np.clip(((x - lo) / span * ((1 << bits) - 1)).round(), 0, (1 << bits) - 1).astype(np.uint64)
    code = np.zeros(len(x), dtype=np.uint64)
    for b in range(bits):
        for a in range(3):
            code |= ((q[:, a] >> np.uint64(b)) & np.uint64(1)) << np.uint64(3 * b + a)
    return np.argsort(code, kind="stable")


from . import block, cloth, mesh, points, rope  # noqa: E402,F401  (register the builders)
