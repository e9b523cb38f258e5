"""The integration methods on the linear test oscillator: their step, amplification matrix and stability
limit, in NumPy alone (no Taichi), so a sweep can weigh its runs and ``softbody info`` plan a run
without loading the kernels.

Each method of :mod:`softbody.integrators` takes its theory from the class of the same name here
(``integrators.symplectic_euler.SymplecticEuler`` is a ``methods.SymplecticEuler``): the step of the
method on x' = y, y' = -x - 2 zeta y (time in units of 1/omega, y = v / omega, ``a`` = omega h), and
from it the largest omega h whose amplification matrix has spectral radius <= 1 (the dt = "auto"
limit, :mod:`softbody.stability`).
"""
import functools
import math
from typing import Dict, Type

import numpy as np


class Method:
    """A method's theory; subclasses give ``name`` and ``oscillator_step``."""

    name = "base"
    #: True when no omega h is unstable (then the dt limit is infinite)
    unconditionally_stable = False

    @staticmethod
    def oscillator_step(state: np.ndarray, a: float, zeta: float) -> np.ndarray:
        """One step of the method on x' = y, y' = -x - 2 zeta y (time in units of 1/omega).

        ``state`` holds (x, y, extra...) with y = v / omega; ``a`` = omega h.
        """
        raise NotImplementedError

    state_size = 2

    @classmethod
    def amplification(cls, a: float, zeta: float) -> np.ndarray:
        """Matrix of one step on the test oscillator (columns: the step applied to unit states)."""
        eye = np.eye(cls.state_size)
        return np.stack([cls.oscillator_step(eye[:, k], a, zeta) for k in range(cls.state_size)], axis=1)

    @classmethod
    def spectral_radius(cls, a: float, zeta: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(cls.amplification(a, zeta)))))

    @classmethod
    def omega_h_limit(cls, zeta) -> np.ndarray:
        """Largest stable omega h for each damping ratio in ``zeta`` (0 if none, inf if all)."""
        zeta = np.asarray(zeta, dtype=np.float64)
        if cls.unconditionally_stable:
            return np.full(zeta.shape, np.inf)
        keys = np.round(zeta, 6)
        uniq, inverse = np.unique(keys, return_inverse=True)
        return np.array(_limits(cls, [float(z) for z in uniq]))[inverse].reshape(zeta.shape)

    @classmethod
    def omega_h_limit_table(cls, zeta) -> np.ndarray:
        """:meth:`omega_h_limit` read off a table of LIMIT_TABLE_POINTS damping ratios (log-spaced, made once a
        process): within 0.2 % for symplectic Euler and Verlet, 20 % at the kink of RK4 and explicit Euler at
        zeta = 1; for estimates of work (a sweep's batches), never for a run's dt."""
        zeta = np.asarray(zeta, dtype=np.float64)
        if cls.unconditionally_stable:
            return np.full(zeta.shape, np.inf)
        log_zeta, limit = _table(cls)
        if not len(limit):  # no finite limit anywhere
            return np.full(zeta.shape, _limits(cls, [float(LIMIT_TABLE_ZETA[0])])[0])
        z = np.log(np.clip(zeta, LIMIT_TABLE_ZETA[0], LIMIT_TABLE_ZETA[-1]))
        return np.interp(z, log_zeta, limit)

    @classmethod
    def spectral_radii(cls, a: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        """:meth:`spectral_radius` of each pair (a[i], zeta[i]), the same numbers, in one eigenvalue call."""
        return np.max(np.abs(np.linalg.eigvals(cls.amplifications(a, zeta))), axis=-1)

    @classmethod
    def amplifications(cls, a: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        """(n, state, state): :meth:`amplification` of each pair (a[i], zeta[i]), column k the step of unit state k."""
        n, eye = len(a), np.eye(cls.state_size)
        cols = [cls.oscillator_step(np.repeat(eye[:, k:k + 1], n, axis=1), a, zeta) for k in range(cls.state_size)]
        return np.stack(cols, axis=1).transpose(2, 0, 1)


#: (method name, zeta) -> its largest stable omega h, computed once a process
_LIMITS: dict = {}
#: the damping ratios of Method.omega_h_limit_table
LIMIT_TABLE_POINTS = 96
LIMIT_TABLE_ZETA = np.geomspace(1e-4, 20.0, LIMIT_TABLE_POINTS)


@functools.lru_cache(maxsize=None)
def _table(cls):
    """(log zeta, limit) at the finite points of Method.omega_h_limit_table's table, made once a method."""
    limit = np.array(_limits(cls, [float(z) for z in LIMIT_TABLE_ZETA]))
    ok = np.isfinite(limit)
    return np.log(LIMIT_TABLE_ZETA[ok]), limit[ok]


def _limits(cls, zetas) -> list:
    """Largest a with spectral radius <= 1 for each zeta: scan up, then bisect the first crossing.

    Every zeta not seen before is done at once (:func:`_scan`): elementwise NumPy arithmetic and one
    LAPACK call a matrix, so the numbers are those of one zeta and one point at a time; a batch of runs
    gets the dt each gets alone.
    """
    todo = [z for z in dict.fromkeys(zetas) if (cls.name, z) not in _LIMITS]
    if todo:
        for z, limit in zip(todo, _scan(cls, np.array(todo))):
            _LIMITS[(cls.name, float(z))] = limit
    return [_LIMITS[(cls.name, z)] for z in zetas]


#: the omega h of the scan, and the pieces it is looked at in (most limits are below 3: the first pieces)
SCAN_GRID = np.linspace(1e-4, 12.0, 1200)
SCAN_PIECES = (0, 150, 300, 600, 1200)
#: matrices one eigenvalue call of the scan takes at most
SCAN_CALL = 80_000
SCAN_TOL = 1e-9


def _scan(cls, zetas: np.ndarray) -> list:
    """The limit of each zeta: 0.0 when the first grid point is unstable, inf when every one is stable, else
    the bisection of the first unstable grid point and the one before it."""
    k = _first_unstable(cls, zetas)
    none = k < 0
    k = np.where(none, 0, k)
    lo = _bisect(cls, SCAN_GRID[np.maximum(k - 1, 0)], SCAN_GRID[k], zetas)
    return [math.inf if n else 0.0 if i == 0 else float(x) for n, i, x in zip(none, k, lo)]


def _first_unstable(cls, zetas: np.ndarray) -> np.ndarray:
    """Index of each zeta's first unstable point of SCAN_GRID (-1: none).  The grid is looked at piece by
    piece, each piece only for the zetas with no unstable point yet: the same matrices as the whole grid at
    once, so the same first point."""
    first = np.full(len(zetas), -1)
    for start, stop in zip(SCAN_PIECES[:-1], SCAN_PIECES[1:]):
        todo = np.flatnonzero(first < 0)
        rows = max(1, SCAN_CALL // (stop - start))
        for r in range(0, len(todo), rows):
            idx = todo[r:r + rows]
            a = np.broadcast_to(SCAN_GRID[start:stop], (len(idx), stop - start))
            z = np.broadcast_to(zetas[idx, None], a.shape)
            stable = _stable(cls, a.ravel(), z.ravel()).reshape(a.shape)
            found = ~stable.all(axis=1)
            first[idx[found]] = start + np.argmin(stable[found], axis=1)
    return first


#: a closed-form spectral radius this far from 1 + SCAN_TOL (times the matrix's size, sum |m_ij|, at least 1)
#: decides alone: LAPACK's eigenvalues and the formula's differ by some sqrt(eps) * size at most (a double
#: root), 1.5e-8 * size; nearer points are LAPACK's
CLOSED_FORM_MARGIN = 1e-5


def _stable(cls, a: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """spectral_radii(a, zeta) <= 1 + SCAN_TOL, the same booleans: for 2 x 2 amplification matrices the
    eigenvalues' closed form decides every point not within CLOSED_FORM_MARGIN of the bound, LAPACK the
    rest (one call a matrix, so its answer there is the one spectral_radii gives)."""
    mats = cls.amplifications(a, zeta)
    if cls.state_size != 2:
        return np.max(np.abs(np.linalg.eigvals(mats)), axis=-1) <= 1 + SCAN_TOL
    m00, m01, m10, m11 = mats[:, 0, 0], mats[:, 0, 1], mats[:, 1, 0], mats[:, 1, 1]
    half, det = 0.5 * (m00 + m11), m00 * m11 - m01 * m10
    disc = half * half - det
    with np.errstate(invalid="ignore", over="ignore"):
        root = np.sqrt(np.abs(disc))
        radius = np.where(disc >= 0, np.maximum(np.abs(half + root), np.abs(half - root)), np.sqrt(np.abs(det)))
        size = np.maximum(np.abs(m00) + np.abs(m01) + np.abs(m10) + np.abs(m11), 1.0)
        sure = np.abs(radius - (1 + SCAN_TOL)) > CLOSED_FORM_MARGIN * size  # False where anything is NaN
    stable = radius <= 1 + SCAN_TOL
    if not sure.all():
        near = ~sure
        stable[near] = np.max(np.abs(np.linalg.eigvals(mats[near])), axis=-1) <= 1 + SCAN_TOL
    return stable


def _bisect(cls, lo: np.ndarray, hi: np.ndarray, zetas: np.ndarray) -> np.ndarray:
    """60 halvings of [lo, hi] (lo stable, hi not) for each zeta.  A zeta whose midpoint is lo or hi (the
    two are neighbouring floats) stops: every further halving would leave lo and hi as they are."""
    lo, hi = lo.copy(), hi.copy()
    active = np.arange(len(zetas))
    for _ in range(60):
        mid = 0.5 * (lo[active] + hi[active])
        moving = (mid != lo[active]) & (mid != hi[active])
        active, mid = active[moving], mid[moving]
        if not len(active):
            break
        ok = _stable(cls, mid, zetas[active])
        lo[active] = np.where(ok, mid, lo[active])
        hi[active] = np.where(ok, hi[active], mid)
    return lo


class SymplecticEuler(Method):
    name = "symplectic_euler"

    @staticmethod
    def oscillator_step(state, a, zeta):
        x, y = state
        y = y + a * (-x - 2 * zeta * y)
        return np.array([x + a * y, y])


class ExplicitEuler(Method):
    name = "explicit_euler"

    @staticmethod
    def oscillator_step(state, a, zeta):
        x, y = state
        return np.array([x + a * y, y + a * (-x - 2 * zeta * y)])


class VelocityVerlet(Method):
    name = "verlet"
    state_size = 3  # x, y and the stored acceleration

    @staticmethod
    def oscillator_step(state, a, zeta):
        x, y, acc = state
        x1 = x + a * y + 0.5 * a * a * acc
        acc1 = -x1 - 2 * zeta * (y + a * acc)
        return np.array([x1, y + 0.5 * a * (acc + acc1), acc1])


class RK4(Method):
    name = "rk4"

    @staticmethod
    def oscillator_step(state, a, zeta):
        def slope(s):
            return np.array([s[1], -s[0] - 2 * zeta * s[1]])

        k1 = slope(state)
        k2 = slope(state + 0.5 * a * k1)
        k3 = slope(state + 0.5 * a * k2)
        k4 = slope(state + a * k3)
        return state + a / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


class ImplicitEuler(Method):
    name = "implicit_euler"
    unconditionally_stable = True

    @staticmethod
    def oscillator_step(state, a, zeta):
        x, y = state
        # y1 = y + a (-x1 - 2 zeta y1),  x1 = x + a y1
        y1 = (y - a * x) / (1 + 2 * zeta * a + a * a)
        return np.array([x + a * y1, y1])


#: name (``simulation.integrator``) -> its theory
METHODS: Dict[str, Type[Method]] = {m.name: m for m in (SymplecticEuler, ExplicitEuler, VelocityVerlet, RK4,
                                                        ImplicitEuler)}


def get(name: str) -> Type[Method]:
    return METHODS[name]
