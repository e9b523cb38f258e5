"""Tearing and plasticity of the CSR springs: a pass over the springs at the start of every step.

Each spring e of rest length L > 0 and length l has the strain eps = (l - L) / L at the step's
start state (slot ``src``).  With a tear strain (``tear_strain``):

- eps > tear_strain breaks it for good: its stiffness and damping become 0 (``spring_k``,
  ``spring_c``), so every force pass and the implicit solver's Jacobian see nothing there, and
  ``spring_broken[e]`` is set.  Only stretching breaks a spring.

With a yield strain y and plastic rate r (``yield_strain``, ``plastic_rate``), while |eps| > y the rest
length creeps toward the current length, by the excess over the yield:

    dL/dt = r (l - (1 + y) L)   for eps > y,      dL/dt = r (l - (1 - y) L)   for eps < -y,

and stays put for |eps| <= y (the elastic range: rest lengths never change there).  With y -> 0
this is dL/dt = r (l - L).  Over a step of length h the pass applies the exact solution for l held
fixed, L' = L* + (L - L*) exp(-r (1 +- y) h) with L* = l / (1 +- y): stable at any h, and L'
never crosses L*, so a spring leaves the plastic range only by unloading.  A held stretch l from
L0 gives L(t) = L* + (L0 - L*) exp(-r (1 + y) t) (docs/validation.md).

The elastic energy a spring gives up (1/2 k (l - L)^2 when it breaks, 1/2 k ((l - L)^2 - (l - L')^2)
when it flows) goes into ``spring_lost[e]``, which the energy kernel adds to the dissipated column,
so the energy balance still closes.  Each spring writes only its own entries, so the pass is the
same bit for bit serial or on a team of threads; the fields it changes are carried from step to
step (:meth:`Damage.carried_fields`, saved in checkpoints).  Bodies without these keys compile none
of it (``model.tears``, ``model.yields``).
"""
import numpy as np
import taichi as ti

from ..runtime import np_real, real
from .upload import Filler, pad


class Damage:
    """The damage state of the CSR springs of ``fields`` (a :class:`~softbody.kernels.fields.Fields`).

    Attributes (s CSR springs)
    ----------
    tears, yields : bool, what is compiled
    spring_par : Vector(3) (s,) tear strain, yield strain, plastic rate (1/s) (a large number for none)
    spring_broken : (s,) i32, 1 once broken; spring_lost : (s,) elastic energy given up (J)
    spring_pass : ti.func ``(e, src, dst, t, h)``, the pass of kind "springs" run before each step
    """

    #: the stand-in for "none" in ``spring_par`` (finite, so f32 holds it)
    NEVER = 1e30

    def __init__(self, fields, model):
        f = real()
        csr, s = fields.csr, fields.spring_k.shape[0]  # the spring fields' rows (bucketed, kernels/fields.py)
        self.fields, self.csr = fields, csr
        self.tears, self.yields = model.tears, model.yields
        self.spring_par = ti.Vector.field(3, dtype=f, shape=s)
        self.spring_broken = ti.field(ti.i32, shape=s)
        self.spring_lost = ti.field(f, shape=s)
        par = np.minimum(csr.damage, self.NEVER) if fields.n_csr else np.zeros((1, 3))
        Filler([self.spring_par])([pad(par.astype(np_real()), s)])
        state = [self.spring_broken, self.spring_lost, fields.spring_k, fields.spring_c, fields.spring_rest]
        self._reset = Filler(state)
        initial = [pad(a.astype(np_real()), s) for a in (csr.k, csr.c, csr.rest)]  # padded to the fields' rows
        self._initial = [np.zeros(s, np.int32), np.zeros(s)] + initial
        self._model_rest = model.spring_rest.astype(np.float64)
        self.spring_pass = self._make_pass()

    def _make_pass(self):
        f = real()
        fl = self.fields
        X, ij, k, c, rest = fl.node_x, fl.spring_ij, fl.spring_k, fl.spring_c, fl.spring_rest
        par, broken, lost = self.spring_par, self.spring_broken, self.spring_lost
        tears, yields = self.tears, self.yields

        @ti.func
        def spring_pass(e, src, dst, t, h):
            L = rest[e]
            intact = True
            if ti.static(tears):
                intact = broken[e] == 0
            if intact and L > 0:
                length = (X[src, ij[e][0]] - X[src, ij[e][1]]).norm()
                strain = (length - L) / L
                flow = True
                if ti.static(tears):
                    if strain > par[e][0]:
                        lost[e] += 0.5 * k[e] * (length - L) * (length - L)
                        broken[e] = 1
                        k[e] = ti.cast(0.0, f)
                        c[e] = ti.cast(0.0, f)
                        flow = False
                if ti.static(yields):
                    y = par[e][1]
                    if flow and ti.abs(strain) > y:
                        side = 1.0 + y if strain > 0 else 1.0 - y
                        target = length / side
                        new = target + (L - target) * ti.exp(-par[e][2] * side * h)
                        lost[e] += 0.5 * k[e] * ((length - L) * (length - L) - (length - new) * (length - new))
                        rest[e] = new

        return spring_pass

    def reset(self) -> None:
        """Every spring whole again, at its initial rest length."""
        self._reset(self._initial)

    def carried_fields(self) -> dict:
        """The fields the pass changes, by name (carried from step to step, saved by checkpoints)."""
        fl = self.fields
        return {"spring_k": fl.spring_k, "spring_c": fl.spring_c, "spring_rest": fl.spring_rest,
                "spring_broken": self.spring_broken, "spring_lost": self.spring_lost}

    def broken(self) -> np.ndarray:
        """(s,) bool over the model's springs: broken ones (springs off the CSR path never break)."""
        out = np.zeros(self._n_model(), dtype=bool)
        out[self.csr.spring] = self.spring_broken.to_numpy()[:len(self.csr.spring)] > 0
        return out

    def rest(self) -> np.ndarray:
        """(s,) float64 the model's springs' rest lengths now."""
        out = self._model_rest.copy()
        out[self.csr.spring] = self.fields.spring_rest.to_numpy()[:len(self.csr.spring)]
        return out

    def lost(self) -> float:
        """Elastic energy given up by breaking and flowing springs so far (J)."""
        return float(np.sum(self.spring_lost.to_numpy()[:len(self.csr.spring)], dtype=np.float64))

    def stats(self) -> dict:
        """Figures for summary.json: broken springs, and how far the rest lengths moved."""
        out = {}
        if self.tears:
            out["broken_springs"] = int(self.broken().sum())
        if self.yields:
            moved = np.abs(self.rest() - self._model_rest)
            out["plastic_springs"] = int(np.count_nonzero(moved))
            out["plastic_max_rest_change"] = float(moved.max(initial=0.0))
        return out

    def _n_model(self) -> int:
        return len(self._model_rest)
