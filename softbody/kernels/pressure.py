"""Gas pressure inside closed shells: the volume each step and the pressure it gives.

A closed body's volume is V = sum over its faces (a - r) . ((b - r) x (c - r)) / 6 (r: its first
face's first corner, so the terms stay small), summed in face order on one thread in float64
(one "once" pass: the same bits serial or parallel).  Its net pressure is

    p = gauge                          (model = "gauge": a constant difference inside - outside)
    p = initial V0 / V - ambient       (model = "ideal_gas": p_gas V = initial V0 at any temperature-
                                        free squeeze, V0 the volume at rest)

and face (a, b, c) is pushed outward by p/2 (b - a) x (c - a) (the sign of the winding found at
rest), a third to each corner (:mod:`.faces`).
"""
import numpy as np
import taichi as ti

from ..runtime import real
from .springs import slot
from .upload import fill


class Gas:
    """``state`` (g,) Vector(2) f64: each gas's volume (m^3) and net pressure (Pa) from the latest
    ``volume_pass``; ``pressure(g) -> (real)`` reads the pressure times the winding sign."""

    def __init__(self, loads, X, tri):
        self.gases = loads.gases
        self.state = ti.Vector.field(2, ti.f64, shape=max(len(self.gases), 1))
        #: each gas's faces, first and end (read at run time: a mesh of another size compiles nothing new)
        self.span = ti.field(ti.i32, shape=(max(len(self.gases), 1), 2))
        fill([(self.span, np.array([[g.first, g.first + g.count] for g in self.gases] or [[0, 0]], np.int32))])
        self.X, self.tri = X, tri

    def volume_pass(self, xs="src"):
        X, tri, state, gases, span = self.X, self.tri, self.state, self.gases, self.span
        ideal, value, ambient = [g.ideal for g in gases], [g.value for g in gases], [g.ambient for g in gases]
        scale = [g.sign / 6.0 for g in gases]
        pv, floor = [g.value * g.rest_volume for g in gases], [1e-6 * g.rest_volume for g in gases]

        @ti.func
        def pass_(e, src, dst, t, h):
            sx = slot(xs, src, dst)
            for g in ti.static(range(len(gases))):
                r = X[sx, tri[span[g, 0]][0]]
                vol = ti.cast(0.0, ti.f64)
                for q in range(span[g, 0], span[g, 1]):
                    abc = tri[q]
                    a, b, c = X[sx, abc[0]] - r, X[sx, abc[1]] - r, X[sx, abc[2]] - r
                    vol += ti.cast(a.dot(b.cross(c)), ti.f64)
                vol *= scale[g]
                p = ti.cast(value[g], ti.f64)
                if ti.static(ideal[g]):
                    p = pv[g] / ti.max(vol, floor[g]) - ambient[g]
                state[g] = ti.Vector([vol, p])

        return pass_

    def make_pressure(self):
        state, gases, f = self.state, self.gases, real()
        signs = [g.sign for g in gases]

        @ti.func
        def pressure(g):
            p = ti.cast(0.0, f)
            for k in ti.static(range(len(gases))):
                if g == k:
                    p = ti.cast(state[k][1] * signs[k], f)
            return p

        return pressure
