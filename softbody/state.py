"""State: what changes as a scene runs (node and rigid-body positions and velocities).

A :class:`State` is a plain copy in NumPy, float64, in the user's numbering: soft bodies
concatenated in scene order, each body's nodes numbered as the user knows them (a mesh body
keeps its file's vertex numbering, although the simulation stores it reordered for speed).
:meth:`softbody.Simulation.state` returns one and :meth:`softbody.Simulation.set_state`
writes one back; editing the arrays in between is how a script steers a run.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Dict

import numpy as np


@dataclass
class State:
    """Positions and velocities of every soft node and rigid body at one instant.

    Attributes
    ----------
    t : float
        Simulated time (s).
    step : int
        Steps taken since t = 0.
    node_x, node_v : (n, 3) float64
        Node positions (m) and velocities (m/s), bodies in scene order, nodes in the user's numbering.
    rigid_x, rigid_v, rigid_w : (b, 3) float64
        Rigid-body centres (m), velocities (m/s) and angular velocities (rad/s, world frame).
    rigid_q : (b, 4) float64
        Rigid-body orientations, unit quaternions w, x, y, z (local to world).
    bodies : dict
        Soft body name -> ``slice`` of its rows in ``node_x`` and ``node_v``.
    rigids : dict
        Rigid body name -> its row in the ``rigid_*`` arrays.

    Examples
    --------
    >>> state = sim.state()                       # doctest: +SKIP
    >>> state.x("sheet")[0]                       # doctest: +SKIP
    >>> state.node_v[:] = 0.0; sim.set_state(state)  # doctest: +SKIP
    """

    t: float
    step: int
    node_x: np.ndarray
    node_v: np.ndarray
    rigid_x: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    rigid_q: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    rigid_v: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    rigid_w: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    bodies: Dict[str, slice] = field(default_factory=dict)
    rigids: Dict[str, int] = field(default_factory=dict)

    def x(self, body: str) -> np.ndarray:
        """Positions (m) of soft body ``body``'s nodes: a view, so writing to it edits the state."""
        return self.node_x[self._rows(body)]

    def v(self, body: str) -> np.ndarray:
        """Velocities (m/s) of soft body ``body``'s nodes (a view)."""
        return self.node_v[self._rows(body)]

    def _rows(self, body: str) -> slice:
        try:
            return self.bodies[body]
        except KeyError:
            raise KeyError(f"no soft body named {body!r}; bodies: {', '.join(self.bodies) or 'none'}") from None

    def copy(self) -> "State":
        """A deep copy (the arrays are copied)."""
        arrays = {k: getattr(self, k).copy() for k in ("node_x", "node_v", "rigid_x", "rigid_q", "rigid_v", "rigid_w")}
        return replace(self, bodies=dict(self.bodies), rigids=dict(self.rigids), **arrays)
