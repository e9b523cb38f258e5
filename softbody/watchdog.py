"""The divergence watchdog of a run: it stops a run whose state is NaN or Inf or whose nodes move faster
than the scene can explain, and names the time, body, node and likely cause (:class:`Diverged`)."""
from __future__ import annotations

import math
from typing import Callable, Optional

import numpy as np

from .model import Model
from .stability import StabilityEstimate


class Diverged(Exception):
    """The state went NaN/Inf or beyond the watchdog's bounds; the message names time, body, node and cause."""


class Watchdog:
    """Stops a run whose state is NaN/Inf or whose nodes move faster than the scene can explain.

    The speed bound is 100 times the fastest speed the scene can plausibly reach: initial and
    collider speeds, free fall across the scene's extent (or for the whole duration), and the
    release of all initial elastic energy into the lightest node.  The kinetic energy bound is 100^2 times the energy
    the scene can plausibly release: initial kinetic and elastic energy, the fall of all free mass
    across the extent and its motion at the fastest collider speed (at least 1 m/s).
    ``penetration()`` (optional) returns each node's deepest collider penetration so far (m);
    with it a divergence at a stable dt that follows contact names the penalty stiffness needed.
    """

    def __init__(self, model: Model, stability: StabilityEstimate, timing,  # a simulation.Timing
                 penetration: Optional[Callable[[], np.ndarray]] = None):
        self.model, self.stability, self.timing = model, stability, timing
        self.penetration = penetration
        pts = [model.node_x] + [c.c0[None] for c in model.colliders]
        extent = float(np.ptp(np.concatenate(pts), axis=0).max()) if model.n_nodes else 1.0
        g = float(np.linalg.norm(model.gravity))
        fall = g * model.settings.duration  # free fall for the whole run
        speeds = [float(np.abs(model.node_v).max(initial=0.0)), max(math.sqrt(2 * g * max(extent, 1.0)), fall)]
        for c in model.colliders:
            speeds.append(float(np.linalg.norm(c.v) + np.linalg.norm(c.w) * max(extent, 1.0)))
        l = np.linalg.norm(model.node_x[model.spring_ij[:, 0]] - model.node_x[model.spring_ij[:, 1]], axis=1)
        elastic = max(0.0, float(np.sum(0.5 * model.spring_k * (l - model.spring_rest) ** 2)))  # bending: k < 0 terms
        free = ~model.node_pinned
        if free.any():
            speeds.append(math.sqrt(2 * elastic / model.node_m[free].min()))
        #: the physical speed scale: the fastest speed the scene can plausibly reach (m/s)
        self.speed_scale = max(max(speeds), 1.0)
        self.speed_bound = 100.0 * self.speed_scale
        self.node_m = np.where(free, model.node_m, 0.0)
        mass = float(self.node_m.sum())
        col_speed = max(speeds[2:2 + len(model.colliders)], default=0.0)
        energy = (self.kinetic(model.node_v) + elastic + mass * g * max(extent, 1.0, 0.5 * fall * fall / max(g, 1e-12))
                  + 0.5 * mass * max(col_speed, 1.0) ** 2)
        self.energy_bound = 1e4 * energy

    def kinetic(self, v: np.ndarray) -> float:
        """Kinetic energy of the free nodes (J)."""
        return float(0.5 * np.dot(self.node_m, np.einsum("ij,ij->i", v, v)))

    def check(self, x: np.ndarray, v: np.ndarray, t: float, step: int) -> None:
        bad = ~(np.isfinite(x).all(1) & np.isfinite(v).all(1))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            self._fail(t, step, i, "position or velocity is NaN/Inf")
        speed = np.linalg.norm(v, axis=1)
        i = int(np.argmax(speed)) if len(speed) else 0
        if len(speed) and speed[i] > self.speed_bound:
            self._fail(t, step, i, f"speed {speed[i]:.3g} m/s exceeds the bound {self.speed_bound:.3g} m/s")
        kinetic = self.kinetic(v)
        if kinetic > self.energy_bound:
            i = int(np.argmax(self.node_m * speed ** 2))
            self._fail(t, step, i, f"kinetic energy {kinetic:.3g} J exceeds the bound {self.energy_bound:.3g} J "
                                   "(the node carries the most)")

    def _fail(self, t: float, step: int, node: int, what: str):
        body, local = self.model.locate(node)
        s = self.stability
        dt = self.timing.dt
        pen = float(self.penetration()[node]) if self.penetration is not None and self.model.colliders else 0.0
        if dt > s.dt_limit:
            cause = (f"dt = {dt:.4g} s is above the stability limit {s.dt_limit:.4g} s "
                     f"(omega_max = {s.omega_max:.4g} rad/s); use dt <= {s.dt_limit:.3g} s or dt = \"auto\"")
        elif pen > 0:
            cause = self._contact_cause(node, pen)
        else:
            cause = (f"dt = {dt:.4g} s is within the small-motion limit {s.dt_limit:.4g} s, so large stretches or "
                     "impacts drove it unstable: halve dt, lower dt_safety, or soften/damp the stiffest springs "
                     "and colliders")
        raise Diverged(f"diverged at t = {t:.6g} s (step {step}): body {body!r} node {local}: {what}; "
                       f"likely cause: {cause}")

    def _contact_cause(self, node: int, pen: float) -> str:
        """The penalty remedy: k > m v^2 / r^2 keeps a node arriving at speed v within its radius r."""
        m, r, v = float(self.model.node_m[node]), float(self.model.node_radius[node]), self.speed_scale
        stiffest = max(c.k for c in self.model.colliders)
        if r <= 0:
            return (f"contact: the node went {pen:.3g} m into a collider and has radius 0, so nothing bounds its "
                    f"penetration; give the body a radius r (m), colliders a stiffness > m v^2 / r^2 "
                    f"(m = {m:.3g} kg, fastest approach v = {v:.3g} m/s), and keep dt = \"auto\"")
        need = m * v * v / (r * r)
        return (f"contact: the node went {pen:.3g} m into a collider (radius {r:.3g} m); to keep penetration below "
                f"the radius at the fastest approach speed {v:.3g} m/s use collider stiffness > m v^2 / r^2 = "
                f"{need:.3g} N/m (stiffest now {stiffest:.3g} N/m), with dt = \"auto\" to follow the new limit")
