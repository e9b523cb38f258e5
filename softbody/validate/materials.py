"""Resolution studies of bodies in physical units (docs/materials.md): each case at several
resolutions against the continuum's answer, with the measured order of convergence.

- ``cantilever``: a strip clamped at one end sags under its own weight; the tip drop against
  Euler-Bernoulli (small loads) or the elastica (:func:`~.oracles.cantilever_tip`);
- ``rope_swing``: the lowest natural frequency of a rope hanging from its top,
  omega_1 = (j_0,1 / 2) sqrt(g / L) (:func:`~.oracles.hanging_chain_omega`);
- ``block_on_floor``: a block standing on a frictionless floor under its own weight; its height
  shrinks by about rho g H^2 / (2 E) (uniaxial stress; the flat floor holds the foot flat, which a
  uniaxial column's foot is not quite, so this is a check, not a resolution study);
- ``under_load`` (``block_under_load``, ``tets_under_load``): the static, linear response of a
  body's springs to a pressure on its top face: the strain -stress / E and Poisson's ratio.

A case returns the quantity measured; :func:`study` runs one at a list of resolutions.
Used by tests/test_bending.py, tests/test_materials.py and examples/materials_convergence.py.
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field, replace
from typing import Callable, List, Sequence

import numpy as np

G = 9.81
SETTLE = {"integrator": "implicit_euler", "precision": "f64", "cg_tolerance": 1e-10, "cg_max_iterations": 2000}


def simulate(body: dict, simulation: dict, **scene):
    """A :class:`~softbody.Simulation` of one body (stability warnings silenced: implicit Euler)."""
    import softbody
    from softbody.simulation import StabilityWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StabilityWarning)
        return softbody.Simulation(softbody.make_scene("material study", simulation=simulation, body=[body], **scene))


def cantilever(n: int, load: float, L: float = 0.2, rho_a: float = 0.2, across: int = 2, duration: float = 6.0,
               dt: float = 0.02):
    """Tip drop (m) of a cloth strip of length L and bending rigidity B = rho_a g L^3 / load, clamped at x = 0.

    The strip lies in the xz plane with ``n`` cells along x between the clamp and the tip.  A clamp
    is two pinned columns of nodes: the beam's slope is held 0 between them, so the clamp is at
    their midpoint; here they sit at x = -h/2 and h/2 (h = L / (n + 1/2)).  Returns
    (drop, largest speed left at the end).
    """
    h = L / (n + 0.5)
    nx = n + 2
    B = rho_a * G * L ** 3 / load
    body = {"type": "cloth", "name": "strip", "origin": [-h / 2, 0.0, 0.0], "size": [L + h / 2, 0.02],
            "resolution": [nx, across], "plane": "xz", "pin": [j * nx + i for j in range(across) for i in (0, 1)],
            "material": {"areal_density": rho_a, "stretch_modulus": 2e4, "bending_rigidity": B}}
    sim = simulate(body, {**SETTLE, "duration": duration, "dt": dt})
    sim.run()
    state = sim.state()
    tip = state.node_x[np.arange(across) * nx + nx - 1]
    return -float(tip[:, 1].mean()), float(np.abs(state.node_v).max())


def rope_swing(nodes: int, L: float = 1.0, lam: float = 0.1, EA: float = 2000.0, periods: float = 3.0,
               amplitude: float = 0.01):
    """Lowest angular frequency (rad/s) of a rope of ``nodes`` nodes hanging from its top.

    The rope starts at its static stretch (each segment j from the bottom stretched by
    lambda g h^2 (j - 1/2) / EA), displaced sideways in the continuum's first mode shape
    u(z) = J0(j_0,1 sqrt(z / L)) (z up from the free end), at rest; symplectic Euler at half the
    rope's stability limit follows it for ``periods`` periods, and the frequency is read from the
    tip's zero crossings (sampled at 1 kHz, interpolated linearly).  The rope's stretch makes it
    longer by lambda g L^2 / (2 EA) (0.025 % here), which lowers omega by about half that.
    """
    from . import oracles

    omega = oracles.hanging_chain_omega(G, L)
    h = L / (nodes - 1)
    k_over_m = EA / h / (lam * h)
    dt = min(0.5 / math.sqrt(k_over_m), 1e-3)  # omega_max dt = 1: symplectic Euler's limit is 2
    body = {"type": "rope", "name": "rope", "start": [0.0, 0.0, 0.0], "end": [0.0, -L, 0.0], "nodes": nodes,
            "pin": "start", "material": {"linear_density": lam, "axial_stiffness": EA}}
    sim = simulate(body, {"integrator": "symplectic_euler", "precision": "f64", "dt": dt, "probe_rate": 1000.0,
                          "duration": periods * 2 * math.pi / omega}, probe=[{"name": "tip", "body": "rope", "node": -1}])
    x = sim.state().node_x.copy()
    j = np.arange(nodes - 1, 0, -1) - 0.5  # segment i (from the top) is segment j from the bottom
    x[1:, 1] -= np.cumsum(lam * G * h * h * j / EA)
    z = (x[:, 1] - x[-1, 1]) / (x[0, 1] - x[-1, 1])  # up from the tip, 0..1
    x[:, 0] = amplitude * L * oracles.bessel_j0(oracles.J0_FIRST_ZERO * np.sqrt(z))
    x[0, 0] = 0.0
    sim.set_state(replace(sim.state(), node_x=x))
    sim.run()
    t, u = sim.probes["tip"][:, 0], sim.probes["tip"][:, 1]
    cross = np.flatnonzero(np.sign(u[:-1]) != np.sign(u[1:]))
    times = t[cross] - u[cross] * (t[cross + 1] - t[cross]) / (u[cross + 1] - u[cross])
    return math.pi * (len(times) - 1) / (times[-1] - times[0])


def block_on_floor(n: int, size=(0.2, 0.2, 0.2), rho: float = 1000.0, E: float = 2e5, duration: float = 2.0,
                   dt: float = 0.01):
    """A block of ``n`` nodes a side on a frictionless floor, settled under its own weight.

    Returns (how much its height shrank, how much its bottom face widened along x, largest speed
    left) in m: the node layers' mean heights and the bottom layer's mean width, before and after.
    """
    a, H, c = size
    body = {"type": "block", "name": "block", "origin": [-a / 2, 0.0, -c / 2], "size": list(size),
            "resolution": [n, n, n], "material": {"density": rho, "young_modulus": E, "damping_time": 0.02}}
    k_floor = 1e3 * E * a  # stiff: the block's own compliance is H / (E a c)
    floor = {"shape": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "stiffness": k_floor, "friction": 0.0,
             "damping": 2 * math.sqrt(k_floor * rho * a * H * c)}
    sim = simulate(body, {**SETTLE, "duration": duration, "dt": dt}, collider=[floor])
    x0 = sim.state().node_x.copy()
    sim.run()
    state = sim.state()
    x = state.node_x
    top, bottom = np.isclose(x0[:, 1], H), np.isclose(x0[:, 1], 0.0)

    def height(p):
        return p[top, 1].mean() - p[bottom, 1].mean()

    def width(p):
        left, right = bottom & np.isclose(x0[:, 0], -a / 2), bottom & np.isclose(x0[:, 0], a / 2)
        return p[right, 0].mean() - p[left, 0].mean()

    return height(x0) - height(x), width(x) - width(x0), float(np.abs(state.node_v).max())


def block_under_load(n: int, size=(0.2, 0.2, 0.2), E: float = 2e5, stress: float = 100.0):
    """:func:`under_load` of a block of ``n`` nodes a side (cells as cubic as the size allows)."""
    body = {"type": "block", "name": "block", "size": list(size), "resolution": [n, n, n],
            "material": {"density": 1.0, "young_modulus": E}}
    return under_load(body, size, stress)


def tets_under_load(file: str, size=(1.0, 1.0, 1.0), E: float = 2e5, stress: float = 100.0):
    """:func:`under_load` of a tetrahedral mesh of the box [0, size] (e.g. meshes/cube_tets.msh)."""
    body = {"type": "mesh", "name": "solid", "file": str(file), "material": {"density": 1.0, "young_modulus": E}}
    return under_load(body, size, stress)


def under_load(body: dict, size, stress: float):
    """Static linear response of a box-shaped body's springs to a pressure ``stress`` (Pa) on its top face.

    The body fills [0, a] x [0, H] x [0, c]; it stands on rollers (its bottom face held only
    vertically, the corner at the origin and one more bottom corner sideways against rigid motion),
    free to widen; the top face carries the pressure as node loads by the area each node stands
    for (:func:`_top_area`).  The linearised spring
    forces (k u u^T per spring) are solved with NumPy: no time stepping, so this checks the
    material -> spring conversion itself.  Returns (vertical strain, sideways strain along x) from
    the faces' mean displacements; a continuum gives -stress / E and nu stress / E.
    """
    from ..model import Model
    from ..scene import parse_scene

    a, H, c = size
    arrays = Model.from_scene(parse_scene({"simulation": {"duration": 1.0}, "body": [body]}, "load")).bodies[0]
    x, ij, k = arrays.node_x, arrays.spring_ij, arrays.spring_k
    u = (x[ij[:, 1]] - x[ij[:, 0]]) / np.linalg.norm(x[ij[:, 1]] - x[ij[:, 0]], axis=1)[:, None]
    K = np.zeros((len(x), 3, len(x), 3))
    block = k[:, None, None] * u[:, :, None] * u[:, None, :]
    for p, q, sign in ((0, 0, 1), (1, 1, 1), (0, 1, -1), (1, 0, -1)):
        np.add.at(K, (ij[:, p], slice(None), ij[:, q]), sign * block)  # K[i, :, j, :] += sign k u u^T
    K = K.reshape(3 * len(x), 3 * len(x))
    top, bottom = np.isclose(x[:, 1], H), np.isclose(x[:, 1], 0.0)
    f = np.zeros((len(x), 3))
    f[:, 1] = -stress * _top_area(x, top)
    corner = lambda px: int(np.flatnonzero(bottom & np.isclose(x[:, 0], px) & np.isclose(x[:, 2], 0.0))[0])  # noqa: E731
    held = [3 * i + 1 for i in np.flatnonzero(bottom)] + [3 * corner(0.0), 3 * corner(0.0) + 2, 3 * corner(a) + 2]
    free = np.setdiff1d(np.arange(3 * len(x)), held)
    d = np.zeros(3 * len(x))
    d[free] = np.linalg.solve(K[np.ix_(free, free)], f.ravel()[free])
    d = d.reshape(-1, 3)
    right, left = np.isclose(x[:, 0], a), np.isclose(x[:, 0], 0.0)
    return d[top, 1].mean() / H, (d[right, 0].mean() - d[left, 0].mean()) / a


def _top_area(x: np.ndarray, top: np.ndarray) -> np.ndarray:
    """Per node, the area of the top face it stands for: the top nodes form a grid in x and z, and
    each gets the trapezoidal share (half a spacing on either side)."""
    def share(v):
        grid = np.unique(np.round(v, 12))
        half = np.diff(grid) / 2
        w = np.concatenate([half, [0.0]]) + np.concatenate([[0.0], half])
        return w[np.searchsorted(grid, np.round(v, 12))]

    out = np.zeros(len(x))
    out[top] = share(x[top, 0]) * share(x[top, 2])
    return out


@dataclass
class Study:
    """One case at several resolutions: h (m), the measured values, the reference, the relative
    errors, the wall time (s) of each run and the fitted order p of |error| ~ h^p."""

    name: str
    h: List[float] = field(default_factory=list)
    value: List[float] = field(default_factory=list)
    reference: float = float("nan")
    error: List[float] = field(default_factory=list)
    cost: List[float] = field(default_factory=list)
    order: float = float("nan")


def study(name: str, case: Callable[[int], float], resolutions: Sequence[int], spacing: Callable[[int], float],
          reference: float) -> Study:
    """Run ``case(n)`` (a float, or a tuple whose first item is the value) for each n; errors against ``reference``."""
    out = Study(name, reference=reference)
    for n in resolutions:
        start = time.perf_counter()
        value = case(n)
        value = value[0] if isinstance(value, tuple) else value
        out.cost.append(time.perf_counter() - start)
        out.h.append(spacing(n))
        out.value.append(float(value))
        out.error.append(float(value) / reference - 1.0)
    out.order = fitted_order(out.h, out.error)
    return out


def fitted_order(h: Sequence[float], error: Sequence[float]) -> float:
    """Slope of log |error| against log h (least squares)."""
    return float(np.polyfit(np.log(h), np.log(np.abs(error)), 1)[0])
