"""Loads on surface triangles, air (:mod:`.air`) and gas pressure (:mod:`.pressure`), in the force pass.

Two passes before the node pass, in the style of the spring passes: with pressure, a "once" pass
sums each closed body's volume; then a "faces" pass evaluates each loaded face once and stores its
total force.  ``node_force(i, v)`` gathers a third of the force of every face around node i, in
face order (a CSR row built in NumPy), so no float atomics and the same bits serial or parallel.
Bodies without ``air`` or ``pressure`` have no loaded faces; a scene without any compiles none
of this (``enabled`` False, no passes, nothing added to the node force).
"""
import numpy as np
import taichi as ti

from ..runtime import bucket, np_real, real
from .air import make_aero, make_wind
from .pressure import Gas
from .springs import slot
from .upload import fill_padded


class FaceLoads:
    """Fields and passes of the face loads of ``model`` (``model.surface_loads``).

    ``n_faces`` is the size of the "faces" pass kind (0: disabled); ``passes(xs, vs)`` the passes
    at the positions of slot ``xs`` and velocities of slot ``vs``; ``node_force(i, v) -> (force, power)``
    node i's share and the rate of work the air takes out of it (-F . v); ``face_f`` (t,) Vector(3)
    each face's total force from the latest pass (N); ``gas.state`` each closed body's volume and pressure.
    """

    def __init__(self, fields, model):
        loads = self.loads = model.surface_loads
        self.enabled = loads is not None
        self.n_faces = len(loads.tri) if self.enabled else 0
        if not self.enabled:
            return
        # rows: the buckets of the faces and of the node-face entries, the node fields' (kernels/fields.py)
        f, t, n = real(), bucket(len(loads.tri)), fields.rows
        self.has_air, self.has_gas = loads.has_air, bool(loads.gases)
        self.tri = ti.Vector.field(3, ti.i32, shape=t)
        self.coef = ti.Vector.field(3, f, shape=t)
        self.gas_of = ti.field(ti.i32, shape=t)
        self.face_f = ti.Vector.field(3, f, shape=t)
        #: the air's part of face_f, kept apart only when some face also has pressure (for the power)
        self.split = self.has_air and self.has_gas
        self.face_air = ti.Vector.field(3, f, shape=t if self.split else 1)
        self.offset = ti.field(ti.i32, shape=n + 1)
        self.face = ti.field(ti.i32, shape=bucket(len(loads.node_face)))
        fill_padded([(self.tri, loads.tri.astype(np.int32)), (self.coef, loads.coef.astype(np_real())),
                     (self.gas_of, loads.gas), (self.offset, loads.node_offset.astype(np.int32)),
                     (self.face, loads.node_face.astype(np.int32))])
        self.X, self.V = fields.node_x, fields.node_v
        self.gas = Gas(loads, self.X, self.tri) if self.has_gas else None
        self.node_force = self._make_gather()

    def passes(self, xs="src", vs="src"):
        if not self.enabled:
            return []
        out = [(self.gas.volume_pass(xs), "once")] if self.has_gas else []
        return out + [(self._make_face_pass(xs, vs), "faces")]

    def _make_face_pass(self, xs, vs):
        X, V, tri, coef, gas_of, out = self.X, self.V, self.tri, self.coef, self.gas_of, self.face_f
        has_air, has_gas, loads, split, out_air = self.has_air, self.has_gas, self.loads, self.split, self.face_air
        wind = make_wind(loads) if has_air else None
        aero = make_aero(bool(np.any(loads.coef[:, 1] > 0)), bool(np.any(loads.coef[:, 2] > 0))) if has_air else None
        pressure = self.gas.make_pressure() if has_gas else None
        third = 1.0 / 3.0

        @ti.func
        def pass_(e, src, dst, t, h):
            sx, sv = slot(xs, src, dst), slot(vs, src, dst)
            abc = tri[e]
            xa = X[sx, abc[0]]
            nrm = (X[sx, abc[1]] - xa).cross(X[sx, abc[2]] - xa)
            force = nrm * 0.0
            if ti.static(has_air):
                centre = (xa + X[sx, abc[1]] + X[sx, abc[2]]) * third
                v = (V[sv, abc[0]] + V[sv, abc[1]] + V[sv, abc[2]]) * third - wind(centre, t)
                force = aero(coef[e], nrm, v)
                if ti.static(split):
                    out_air[e] = force
            if ti.static(has_gas):
                g = gas_of[e]
                if g >= 0:
                    force += (0.5 * pressure(g)) * nrm
            out[e] = force

        return pass_

    def _make_gather(self):
        off, face, out, out_air, f = self.offset, self.face, self.face_f, self.face_air, real()
        has_air, split, third = self.has_air, self.split, 1.0 / 3.0

        @ti.func
        def node_force(i, v):
            acc, acc_air = ti.Vector.zero(f, 3), ti.Vector.zero(f, 3)
            for q in range(off[i], off[i + 1]):
                acc += out[face[q]]
                if ti.static(split):
                    acc_air += out_air[face[q]]
            acc *= third
            power = ti.cast(0.0, f)
            if ti.static(split):  # the air's work (pressure is conservative: not dissipation)
                power = -third * acc_air.dot(v)
            elif ti.static(has_air):
                power = -acc.dot(v)
            return acc, power

        return node_force

    def stats(self) -> dict:
        """Figures for summary.json (none without loaded faces): ``loaded_faces``, and for each body
        with ``pressure`` its gas ``volume`` (m^3), ``rest_volume`` (m^3) and net ``pressure`` (Pa)
        at the start of the last step."""
        if not self.enabled:
            return {}
        out = {"loaded_faces": self.n_faces}
        if self.has_gas:
            state = self.gas.state.to_numpy()
            out["gas"] = {g.name: {"volume": float(state[k, 0]), "rest_volume": g.rest_volume,
                                   "pressure": float(state[k, 1])} for k, g in enumerate(self.loads.gases)}
        return out
