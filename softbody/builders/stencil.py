"""Springs of grid bodies as stencils: families along a fixed lattice offset that share k, c and rest length.

A cloth, block or rope body is a lattice (:attr:`~softbody.builders.BodyArrays.grid`): node (i, j, l)
at index (l ny + j) nx + i, so a spring along lattice offset d joins node p to node p + o, with
o = d_x + d_y nx + d_z nx ny the same for the whole family.  When a family's springs share one
stiffness k, damping c and rest length (the structural, shear and bend springs of a uniform grid),
their forces need no spring arrays: each node gathers them by index arithmetic
(:mod:`softbody.kernels.stencil`), one bit of a per-node mask saying whether the spring in each
direction exists.  Springs that differ from their family (another k, a border spring weighted by
the cells it stands for, a duplicate) stay on the general CSR path, as do all the springs of a body
that tears or yields (its springs change one by one, kernels/damage.py) and of mesh
and points bodies: one body, and one scene, mixes both.

The stencil path is off by default (:data:`ENABLED`): it is tested equal to the CSR path, but it
measured slower here (docs/benchmark.md).

Rest lengths come from the node positions, so a family's lengths differ in the last digits (the
grid is made with ``linspace``); within REST_TOL of the family's median they are set to that median
for every path, so the structured and the CSR path see the same springs.

The mask of node p holds bit q when the spring in direction q of its group exists on the stencil,
and the group number (1-based) in the bits from GROUP_SHIFT up; 0 is a node without stencil springs.
A group's directions are ``(o, k, c, rest)``, both signs of every family, sorted by o: a node sums
its neighbours in index order, as the CSR path does.  Bodies whose directions are equal (same
offsets and parameters) share a group, so they share compiled code.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Tuple

import numpy as np

#: True runs the springs of grid bodies as stencils; off by default: on this 2-core CPU the stencil
#: path (each spring evaluated at both ends, scalar code) took 1.4 to 2.4 times the CSR path's time
#: on the benchmark cloth, measured side by side (docs/benchmark.md, "What did not help")
ENABLED = False
#: relative spread of rest lengths within which a family counts as one rest length
REST_TOL = 1e-9
#: the mask's direction bits are 0 .. GROUP_SHIFT - 1 (a 3-D lattice has 26 directions)
GROUP_SHIFT = 26
#: groups one mask can name (5 bits above the directions, leaving the sign bit free)
MAX_GROUPS = 31

#: one stencil direction: (index offset, k, c, rest)
Direction = Tuple[int, float, float, float]


@dataclass
class Stencils:
    """The stencil part of a model's springs.

    node_mask : (n,) int32 per-node direction bits and group (module docstring)
    groups : list of tuple of :data:`Direction`, group g + 1 of the mask is ``groups[g]``
    structured : (s,) bool, the springs the stencils carry (the others are the CSR path's)
    rest : (s,) float64, the model's rest lengths with each family's set to its median
    """

    node_mask: np.ndarray
    groups: List[Tuple[Direction, ...]] = field(default_factory=list)
    structured: np.ndarray = None
    rest: np.ndarray = None


def find_stencils(bodies, offsets, ij: np.ndarray, k: np.ndarray, c: np.ndarray, rest: np.ndarray) -> Stencils:
    """Split the model's springs (``ij`` lower index first, bodies' springs in body order) into
    stencils and the rest (the CSR path's)."""
    out = Stencils(node_mask=np.zeros(int(offsets[-1]), np.int32), structured=np.zeros(len(ij), bool),
                   rest=rest.copy())
    start = 0
    for body, o in zip(bodies, offsets):
        sl = slice(start, start + body.n_springs)
        start = sl.stop
        if body.grid is None or not body.n_springs or not ENABLED or body.spring_damage is not None:
            # a body that tears or yields changes its springs one by one: they stay on the CSR path
            continue
        local = ij[sl] - o
        families = families_of(body.grid, local, k[sl], c[sl], out.rest[sl])
        dirs = sorted([((fo, fk, fc, fr), local[m, 0]) for fo, fk, fc, fr, m in families] +
                      [((-fo, fk, fc, fr), local[m, 1]) for fo, fk, fc, fr, m in families], key=lambda e: e[0][0])
        key = tuple(dr for dr, _ in dirs)
        if not dirs or len(dirs) > GROUP_SHIFT or (key not in out.groups and len(out.groups) == MAX_GROUPS):
            continue
        for fo, fk, fc, fr, m in families:
            out.structured[sl][m] = True
            out.rest[sl][m] = fr
        if key not in out.groups:
            out.groups.append(key)
        mask = out.node_mask[o:o + body.n_nodes]
        for q, (_, nodes) in enumerate(dirs):
            mask[nodes] |= np.int32(1 << q)
        mask[mask != 0] |= np.int32((out.groups.index(key) + 1) << GROUP_SHIFT)
    return out


def families_of(grid, ij: np.ndarray, k, c, rest):
    """Stencil families of one grid body's springs: [(index offset, k, c, rest, spring indices)].

    A family is the springs along one lattice offset with its most common (k, c), rest lengths
    within REST_TOL of their median, one spring a node (a duplicate stays on the CSR path).
    """
    nx, ny, _ = (int(g) for g in grid)
    coord = np.stack([ij % nx, (ij // nx) % ny, ij // (nx * ny)], axis=2)  # (s, 2, 3)
    lattice, fam = np.unique(coord[:, 1] - coord[:, 0], axis=0, return_inverse=True)
    fam = fam.ravel()
    out = []
    for f_, d in enumerate(lattice):
        members = np.flatnonzero(fam == f_)
        uniq, which, counts = np.unique(np.stack([k[members], c[members]], axis=1), axis=0,
                                        return_inverse=True, return_counts=True)
        top = int(np.argmax(counts))
        same = members[which.ravel() == top]
        r0 = float(np.median(rest[same]))
        same = same[np.abs(rest[same] - r0) <= REST_TOL * r0]
        _, first = np.unique(ij[same, 0], return_index=True)
        same = same[np.sort(first)]
        if len(same):
            o = int(d[0] + d[1] * nx + d[2] * nx * ny)
            out.append((o, float(uniq[top, 0]), float(uniq[top, 1]), r0, same))
    return out
