"""Solver: the integrator, the forces and the rigid world of one model, which advance its state.

A :class:`Solver` owns the Taichi fields of a :class:`~softbody.model.Model` (static data and the
double-buffered state), the integrator's kernels (the soft force passes are compiled into them)
and the rigid world, and advances them together by a number of steps.  How steps are grouped
into kernel launches (a frame's steps fused into one serialized or team launch) stays inside:
the caller only says which step a call starts at and how far into its launch that is.
"""
from __future__ import annotations

from typing import Dict

import numpy as np

from .model import Model

#: up to this many nodes a frame runs as one serialized kernel; above, as team kernels on every
#: CPU thread (see integrators.base.team_kernel).  Measured here on the benchmark cloth, serial vs
#: team ms/frame: 256 nodes 0.27 vs 0.25-0.30, 400 0.40 vs 0.38-0.42, 576 0.57 vs 0.43-0.55,
#: 1024 1.00 vs 0.65-0.77, 4096 3.95 vs 2.25.
SERIAL_MAX_NODES = 500


class Solver:
    """Integrator, forces and rigid world for ``model``, stepping with ``timing`` (a simulation.Timing).

    Attributes
    ----------
    fields : kernels.fields.Fields (a stand-in without soft nodes)
    integrator : integrators.base.Integrator (a stand-in without soft nodes)
    rigid : rigid.world.RigidWorld or None
    energy : callable (src, t) -> (5,) energies (J)
    serial : bool, a frame runs as one serialized kernel launch
    launch_steps : int, steps one launch takes at most (a frame, or 1 when soft and rigid hand over every step)
    """

    def __init__(self, model: Model, integrator_cls, timing):
        from .kernels.energy import make_energy_kernel
        from .kernels.fields import Fields

        settings, n = model.settings, model.n_nodes
        self.model = model
        self.launch_steps = timing.steps_per_frame
        mode = settings.execution
        serial = mode == "serial" or (mode == "auto" and n <= SERIAL_MAX_NODES)
        self.rigid = None
        if not n:
            self.fields = self.integrator = _NoNodes()
            self.energy = self.fields.energy
        else:
            self.fields = Fields(model, self.launch_steps, integrator_cls.slots, integrator_cls.scratch,
                                 integrator_cls.stencils)
        if model.rigid_bodies or model.joints:
            from .rigid.world import RigidWorld

            self.rigid = RigidWorld(model, self.fields if n else None, timing.dt)
            if self.rigid.substeps:  # the two hand over after every step
                self.launch_steps = 1
                if n:
                    self.fields.make_probe_buf(1)
        if n:
            self.fields.rigid = self.rigid  # read by the node force pass (kernels/rigid_contact.py)
            from .integrators.gridlanes import make_integrator

            self.integrator = make_integrator(integrator_cls, self.fields, model, serial, settings)
            self.energy = make_energy_kernel(self.fields, model, self.integrator.forces)
        self.serial = self.integrator.serial
        #: tearing and plasticity of the springs (kernels.damage.Damage), None when no spring tears or yields
        self.damage = getattr(self.fields, "damage", None)
        self.integrator.warmup()
        self.energy(0, 0.0)
        if self.rigid is not None:
            self._warm_rigid(timing.dt)

    def _warm_rigid(self, dt: float) -> None:
        """Compile (or load) the rigid world's kernels before the first step, so set-up time holds the
        compilation and a run's time only the stepping (:meth:`~softbody.rigid.world.RigidWorld.warm`)."""
        self.rigid.warm(dt, self.integrator.src)

    def collider_moved(self, ci: int) -> None:
        """Collider ``ci`` of the model was replaced (a scripted move): copy its centre and velocity to the kernels."""
        if not self.model.n_nodes:
            return  # the rigid world reads the model's colliders itself
        import taichi as ti

        col, f = self.model.colliders[ci], self.fields
        f.col_c0[ci] = ti.Vector([float(q) for q in col.c0], dt=f.col_c0.dtype)
        f.col_v[ci] = ti.Vector([float(q) for q in col.v], dt=f.col_v.dtype)

    def advance(self, steps: int, step0: int, dt: float, lo: int, probe_every: int) -> None:
        """Advance ``steps`` steps from step number ``step0``, ``lo`` steps into the current launch.

        Soft bodies first, then the rigid world (which reads and corrects the soft nodes it is
        joined to); probe samples land in ``fields.probe_buf``, rigid ones in ``rigid.samples``.
        """
        self.integrator.advance(steps, step0, dt, lo)
        if self.rigid is not None:
            self.rigid.advance(steps, step0, dt, probe_every, self.integrator.src)

    def reset(self) -> None:
        """Back to the model's initial state, with nothing carried between steps."""
        f = self.fields
        f.set_state(self.model.node_x, self.model.node_v, 0)
        f.node_pen_max.fill(0)
        f.node_dissipated.fill(0)
        self.integrator.reset()
        if self.damage is not None:
            self.damage.reset()
        if self.rigid is not None:
            self.rigid.reset()

    def stats(self) -> dict:
        """The springs' damage figures for summary.json (broken springs, plastic flow; none without damage)."""
        return self.damage.stats() if self.damage is not None else {}

    def carried_arrays(self) -> Dict[str, np.ndarray]:
        """What carries from step to step, as arrays in the run's precision (what checkpoints save).

        Node x and v of every state slot, node_pen_max, node_dissipated, the integrator's carried
        fields (``carried/<name>``), the springs' damage state when they tear or yield
        (``damage/<name>``: k, c, rest, broken, lost) and the rigid world's (``rigid/<name>``).
        """
        arrays = {name: fld.to_numpy()[(slice(None),) * axis + (slice(0, rows),)]
                  for name, (fld, axis, rows) in self._carried_fields().items()}
        if self.rigid is not None:
            arrays.update(self.rigid.carried_arrays())
        return arrays

    def load_carried(self, arrays: Dict[str, np.ndarray]) -> None:
        """Restore :meth:`carried_arrays`."""
        from .kernels.upload import fill, pad

        fill((fld, pad(arrays[name], fld.shape[axis], axis)) for name, (fld, axis, _) in self._carried_fields().items())
        if self.rigid is not None:
            self.rigid.load_carried(arrays)

    def _carried_fields(self) -> dict:
        """Name -> (field, axis, true rows): the fields hold a bucket's rows along ``axis`` (kernels/fields.py,
        "Bucketed fields"), and the arrays saved hold the true rows only, so a checkpoint is the same whatever
        the bucket.  An integrator's carried field with the node fields' rows holds one a node; others are whole."""
        if not self.model.n_nodes:
            return {}
        f = self.fields
        n, s = f.n_nodes, f.n_csr
        fields = {"node_x": (f.node_x, 1, n), "node_v": (f.node_v, 1, n), "node_pen_max": (f.node_pen_max, 0, n),
                  "node_dissipated": (f.node_dissipated, 0, n)}
        for name, fld in self.integrator.carried_fields().items():
            rows = n if fld.shape[:1] == (f.rows,) else fld.shape[0]
            fields[f"carried/{name}"] = (fld, 0, rows)
        if f.damage is not None:
            fields.update({f"damage/{name}": (fld, 0, s) for name, fld in f.damage.carried_fields().items()})
        return fields


class _NoNodes:
    """Fields, integrator and energy kernel of a scene without soft nodes (rigid bodies only)."""

    serial = True
    src = 0
    primed = False

    class _Empty:
        @staticmethod
        def to_numpy():
            return np.zeros(0)

        def fill(self, value):
            pass

    node_pen_max = node_dissipated = _Empty()
    probe_slot_of = np.zeros(0, dtype=np.int64)

    def state(self, buf: int):
        return np.zeros((0, 3)), np.zeros((0, 3))

    def pen_max(self) -> np.ndarray:
        return np.zeros(0)

    def set_state(self, x, v, buf: int) -> None:
        pass

    def energy(self, src: int, t: float) -> np.ndarray:
        return np.zeros(5)

    def advance(self, steps: int, step0: int, h: float, lo: int = 0) -> None:
        pass

    def reset(self) -> None:
        pass

    def warmup(self) -> None:
        pass

    def stats(self) -> dict:
        return {}
