"""Air and pressure loads on surface triangles (cloth bodies, mesh shells) as NumPy arrays.

A body's ``air`` table gives its faces drag and lift coefficients (:mod:`softbody.kernels.air`
has the model); ``pressure`` fills a closed shell with gas (:mod:`softbody.kernels.pressure`).
The scene's ``[air]`` table sets the density and the wind: a constant plus ``gust``, a sum of
sinusoidal modes whose directions, periods and phases come from ``seed`` (NumPy's PCG64), so a
seed gives the same gusts, bit for bit, on every run.  Nothing here imports Taichi.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np


@dataclass(frozen=True)
class GasBody:
    """One closed body's gas: its faces ``first:first + count`` of :attr:`SurfaceLoads.tri`.

    ideal : True for an ideal gas (pressure ``value`` V0 / V), False for a constant gauge ``value``;
    value, ambient : Pa; rest_volume : V0 (m^3, > 0); sign : +1 when the faces wind outward, -1 inward
    """

    body: int
    name: str
    first: int
    count: int
    ideal: bool
    value: float
    ambient: float
    rest_volume: float
    sign: float


@dataclass
class SurfaceLoads:
    """The loaded faces of a model and the wind.

    tri : (t, 3) int64 global nodes of each face of a body with ``air`` or ``pressure``
    coef : (t, 3) float64 1/2 rho (C_d, C_l, C_t) of each face (zeros on a body without ``air``)
    gas : (t,) int32 index into ``gases`` of the face's body, -1 without pressure
    gases : one :class:`GasBody` per body with ``pressure``
    wind : (3,) m/s; gust_amp : (K, 3) m/s, gust_omega : (K,) rad/s, gust_k : (K, 3) rad/m,
    gust_phase : (K,) rad: the wind at x, t is wind + sum_k gust_amp[k] sin(omega_k t - k_k . x + phase_k)
    node_offset, node_face : CSR rows of the faces around each node (face order), for the gather
    """

    tri: np.ndarray
    coef: np.ndarray
    gas: np.ndarray
    gases: List[GasBody]
    wind: np.ndarray
    gust_amp: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    gust_omega: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gust_k: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    gust_phase: np.ndarray = field(default_factory=lambda: np.zeros(0))
    node_offset: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int64))
    node_face: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def has_air(self) -> bool:
        return bool(np.any(self.coef > 0))

    def wind_at(self, x: np.ndarray, t: float) -> np.ndarray:
        """Wind velocity (m/s) at points ``x`` (p, 3) and time ``t`` (NumPy, for tests and plots)."""
        x = np.atleast_2d(x)
        arg = self.gust_omega * t - x @ self.gust_k.T + self.gust_phase  # (p, K)
        return self.wind + np.sin(arg) @ self.gust_amp


def surface_loads(scene, bodies, offset) -> Optional[SurfaceLoads]:
    """The air and pressure loads of ``scene`` (built ``bodies`` at global ``offset``), None without any."""
    tris, coefs, gas_of, gases = [], [], [], []
    first = 0
    rho = float(scene.air.density)
    for k, (spec, body) in enumerate(zip(scene.body, bodies)):
        air, pressure = getattr(spec, "air", None), getattr(spec, "pressure", None)
        if air is None and pressure is None:
            continue
        where = f"body[{k}].{'air' if air is not None else 'pressure'}"
        local = body.triangles
        if not len(local):
            raise scene.error(where, "needs surface triangles: a cloth body or a mesh shell (this mesh is a "
                              "volume mesh of tetrahedra or hexahedra)")
        c = [0.0, 0.0, 0.0] if air is None else [air.drag, air.lift, air.tangential_drag]
        coefs.append(np.tile(0.5 * rho * np.asarray(c, dtype=np.float64), (len(local), 1)))
        gas_of.append(np.full(len(local), len(gases) if pressure is not None else -1, dtype=np.int32))
        if pressure is not None:
            gases.append(_gas(scene, f"body[{k}].pressure", spec, body, local, k, first, pressure))
        tris.append(local + offset[k])
        first += len(local)
    if not tris:
        return None
    tri = np.concatenate(tris)
    loads = SurfaceLoads(tri=tri, coef=np.concatenate(coefs), gas=np.concatenate(gas_of), gases=gases,
                         wind=np.asarray(scene.air.wind, dtype=np.float64))
    if scene.air.gust is not None:
        loads.gust_amp, loads.gust_omega, loads.gust_k, loads.gust_phase = gust_modes(scene.air.gust, loads.wind)
    loads.node_offset, loads.node_face = _node_faces(tri, int(offset[-1]))
    return loads


def gust_modes(gust, wind: np.ndarray):
    """(amplitudes (K, 3), omegas, wave vectors (K, 3), phases) of ``gust``, drawn from its seed.

    Each mode has a random direction, a period ``period`` x 2^u (u uniform in [-1, 1]) and a random
    phase; amplitudes are ``amplitude`` sqrt(2 / K), so the gust's RMS speed is ``amplitude``.
    With ``wavelength`` each mode travels along the mean wind (a random direction in still air)
    with a wavelength ``wavelength`` x 2^u' (u' uniform in [-1/2, 1/2]).
    """
    rng = np.random.default_rng(gust.seed)
    n = gust.modes
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    omega = 2 * np.pi / (gust.period * 2.0 ** rng.uniform(-1.0, 1.0, n))
    phase = rng.uniform(0.0, 2 * np.pi, n)
    k = np.zeros((n, 3))
    if gust.wavelength is not None:
        along = wind / np.linalg.norm(wind) if np.linalg.norm(wind) > 0 else d[0]
        k = np.outer(2 * np.pi / (gust.wavelength * 2.0 ** rng.uniform(-0.5, 0.5, n)), along)
    return gust.amplitude * np.sqrt(2.0 / n) * d, omega, k, phase


def _gas(scene, where, spec, body, local, k, first, pressure) -> GasBody:
    """The gas of body k after checking that its faces close a volume."""
    edges = np.concatenate([local[:, [0, 1]], local[:, [1, 2]], local[:, [2, 0]]])
    undirected, counts = np.unique(np.sort(edges, axis=1), axis=0, return_counts=True)
    open_edges, shared = int(np.sum(counts == 1)), int(np.sum(counts > 2))
    if open_edges or shared:
        kind = "a cloth sheet always has an open border" if spec.type == "cloth" else "use a watertight mesh"
        raise scene.error(where, f"needs a closed surface, every edge shared by exactly two faces; this body has "
                          f"{open_edges} open and {shared} non-manifold edges ({kind})")
    if len(np.unique(edges, axis=0)) != len(edges):
        raise scene.error(where, "needs consistently wound faces (each edge run one way by one face and the "
                          "other way by the other); fix the mesh's face orientation")
    volume = signed_volume(body.node_x, local)
    if abs(volume) < 1e-12:
        raise scene.error(where, f"the closed surface encloses no volume ({volume:.3g} m^3)")
    ideal = pressure.model == "ideal_gas"
    return GasBody(body=k, name=spec.name, first=first, count=len(local), ideal=ideal,
                   value=float(pressure.initial if ideal else pressure.gauge),
                   ambient=float(pressure.ambient if ideal else 0.0), rest_volume=abs(volume),
                   sign=1.0 if volume > 0 else -1.0)


def signed_volume(x: np.ndarray, tris: np.ndarray) -> float:
    """Volume (m^3) enclosed by triangles ``tris`` at positions ``x``: positive when they wind outward."""
    a, b, c = (x[tris[:, q]] - x[tris[0, 0]] for q in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _node_faces(tri: np.ndarray, n: int):
    """CSR (offset (n + 1,), faces) of the faces around each node, in face order."""
    nodes = tri.ravel()
    faces = np.repeat(np.arange(len(tri)), 3)
    order = np.lexsort((faces, nodes))
    offset = np.zeros(n + 1, dtype=np.int64)
    np.add.at(offset, nodes + 1, 1)
    return np.cumsum(offset), faces[order].astype(np.int64)
