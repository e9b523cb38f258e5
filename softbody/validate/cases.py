"""The oracle cases of docs/validation.md, run for every integrator over a range of dt.

Each case returns table rows (case, method, dt, error, tolerance, pass) and the data its chart
needs.  One :class:`~softbody.simulation.Simulation` is built per case and method and restarted
for every dt, so kernels compile once.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import List

import numpy as np

from ..scene import parse_scene
from . import oracles

METHODS = ("explicit_euler", "symplectic_euler", "verlet", "rk4", "implicit_euler")
ORDER = {"explicit_euler": 1, "symplectic_euler": 1, "verlet": 2, "rk4": 4, "implicit_euler": 1}


@dataclass
class Row:
    case: str
    method: str
    dt: float
    error: float
    tolerance: float
    passed: bool
    note: str = ""


@dataclass
class Curve:
    """One method's points of a work-precision diagram: error and wall s per simulated s."""

    dt: List[float] = field(default_factory=list)
    error: List[float] = field(default_factory=list)
    work: List[float] = field(default_factory=list)
    blowup_dt: List[float] = field(default_factory=list)


class Frames:
    """Observer keeping every frame's positions (and energies)."""

    def __init__(self):
        self.t, self.x, self.energy = [], [], []

    def frame(self, index, t, x, v, energy):
        self.t.append(t)
        self.x.append(x.copy())
        self.energy.append(energy.copy())

    def probe_rows(self, rows):
        pass


def make_sim(data: dict, integrator: str):
    from ..simulation import Simulation, StabilityWarning

    # any dt will do here: every run restarts with its own (kernels do not depend on it)
    data = {**data, "simulation": {"dt": 1e-3, **data["simulation"], "integrator": integrator}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StabilityWarning)
        return Simulation(parse_scene(data, f"validate:{integrator}"), fresh_runtime=True)


def run_at(sim, dt, watchdog=True):
    """Restart ``sim`` at step ``dt`` and run it; returns (result, frames, wall s per simulated s)."""
    sim.restart(dt)
    frames = Frames()
    with np.errstate(all="ignore"):  # blown-up runs are part of the measurement
        result = sim.run(observer=frames, watchdog=watchdog)
    return result, frames, result.summary["sim_wall_s"] / max(result.summary["steps"] * sim.timing.dt, 1e-300)


def replicate(data: dict, copies: int, spacing: float = 10.0) -> dict:
    """``copies`` side-by-side copies of a scene's single points body (spaced along z).

    Identical copies move identically; they only make the stepping, not the per-frame output,
    dominate the wall time, so work-precision diagrams measure the integrators.
    """
    body = data["body"][0]
    n = len(body["positions"])
    out = dict(body)
    out["positions"] = [[x, y, z + spacing * c] for c in range(copies) for x, y, z in body["positions"]]
    out["springs"] = [[s[0] + c * n, s[1] + c * n, *s[2:]] for c in range(copies) for s in body["springs"]]
    out["pin"] = [p + c * n for c in range(copies) for p in body.get("pin", [])]
    if "masses" in body:
        out["masses"] = body["masses"] * copies
    return {**data, "body": [out]}


# ----------------------------------------------------------------------------- oscillator

def oscillator_scene(k, m, zeta, x0, duration, frame_rate=30.0, probes=True):
    c = 2 * zeta * math.sqrt(k * m)
    return {"simulation": {"duration": duration, "gravity": [0, 0, 0], "precision": "f64", "probe_rate": "step",
                           "frame_rate": frame_rate, "cg_tolerance": 1e-12},
            "body": [{"type": "points", "name": "osc", "positions": [[0, 0, 0], [1 + x0, 0, 0]],
                      "masses": [1.0, m], "springs": [[0, 1, k, c, 1.0]], "pin": [0]}],
            "probe": [{"name": "p", "body": "osc", "node": 1}] if probes else []}


def oscillator(quick: bool):
    """Convergence orders and the work-precision diagram on the damped oscillator (zeta 0.1).

    The error is the largest deviation from the exact solution over the saved frames (20 a second);
    1000 copies of the oscillator run side by side so the wall time measures the stepping.
    """
    k, m, zeta, x0 = 100.0, 1.0, 0.1, 0.1
    w = math.sqrt(k / m)
    fit = [0.02, 0.01, 0.005]  # small enough to be in the asymptotic range of the first-order methods
    sweep = [1.6, 0.8, 0.4, 0.2, 0.08, 0.04] + fit + ([] if quick else [0.0025])
    rows, curves = [], {}
    for method in METHODS:
        scene = oscillator_scene(k, m, zeta, x0, 2 * 2 * math.pi / w, frame_rate=20.0, probes=False)
        sim = make_sim(replicate(scene, 1000), method)
        curve = curves[method] = Curve()
        errors = {}
        for a in sweep:
            result, frames, work = run_at(sim, a / w)
            t = np.array(frames.t)
            x = np.array([f[1, 0] - 1 for f in frames.x])
            err = float(np.max(np.abs(x - oracles.damped_oscillator(t, x0, 0, w, zeta))) / x0)
            if result.status != "ok" or not math.isfinite(err) or err > 1:
                curve.blowup_dt.append(a / w)
                continue
            errors[a] = err
            curve.dt.append(a / w)
            curve.error.append(err)
            curve.work.append(work)
        order = float(np.polyfit(np.log(fit), np.log([errors[a] for a in fit]), 1)[0])
        rows.append(Row("oscillator convergence order", method, fit[-1] / w, order - ORDER[method], 0.15,
                        abs(order - ORDER[method]) <= 0.15, f"order {order:.3f}, expected {ORDER[method]}"))
    return rows, curves


# ----------------------------------------------------------------------------- stability

THEORY = {("symplectic_euler", 0.0): 2.0, ("verlet", 0.0): 2.0, ("rk4", 0.0): 2 * math.sqrt(2),
          ("symplectic_euler", 0.1): 1.81}


def stability(quick: bool):
    """Largest stable omega h per method, measured on a row of oscillators with one dt."""
    from ..integrators import REGISTRY

    # springs 1e6 m long stay linear however far an unstable oscillator swings
    h, x0, rest = 0.01, 0.01, 1.0e6
    rows, points = [], []
    for method in METHODS:
        cls = REGISTRY[method]
        groups = []  # (zeta, theory, omega h values), all oscillators in one scene
        for zeta in (0.0, 0.1):
            theory = THEORY.get((method, zeta), float(cls.omega_h_limit(zeta)))
            if method == "implicit_euler":
                a_values = np.array([1.0, 10.0, 100.0])
            elif theory == 0:
                a_values = np.array([0.05, 0.1, 0.2])
            else:
                a_values = theory * np.linspace(0.85, 1.15, 31 if quick else 61)
            groups.append((zeta, theory, a_values))
        pos, springs = [], []
        for zeta, _, a_values in groups:
            for a in a_values:
                k = (a / h) ** 2
                n = len(pos)
                pos += [[0, float(n), 0], [rest + x0, float(n), 0]]
                springs.append([n, n + 1, k, 2 * zeta * math.sqrt(k), rest])
        steps = 600
        data = {"simulation": {"duration": steps * h, "dt": h, "frame_rate": 1 / (10 * h), "gravity": [0, 0, 0],
                               "precision": "f64", "cg_tolerance": 1e-12},
                "body": [{"type": "points", "name": "row", "positions": pos, "springs": springs,
                          "masses": [1.0] * len(pos), "pin": list(range(0, len(pos), 2))}]}
        _, frames, _ = run_at(make_sim(data, method), h, watchdog=False)
        x = np.array([f[1::2, 0] - rest for f in frames.x])  # (frames, oscillators)
        with np.errstate(invalid="ignore", over="ignore"):
            early = np.nanmax(np.abs(x[: len(x) // 5]), axis=0)
            late = np.abs(x[-len(x) // 5:]).max(axis=0)
            grew_all = ~np.isfinite(late) | (late > 1.5 * early)
        first = 0
        for zeta, theory, a_values in groups:
            grew = grew_all[first:first + len(a_values)]
            first += len(a_values)
            if method == "implicit_euler":
                ok = not grew.any()
                measured = float(a_values[-1]) if ok else float(a_values[np.argmax(grew)])
                rows.append(Row(f"stability limit, zeta {zeta}", method, h, measured, 100.0, ok,
                                "stable at every omega h tried (1, 10, 100)" if ok else "grew"))
            elif theory == 0:
                ok = bool(grew.all())
                measured = 0.0
                rows.append(Row(f"stability limit, zeta {zeta}", method, h, measured, 0.0, ok,
                                "unstable at every omega h tried" if ok else "some stayed bounded"))
            else:
                first_bad = int(np.argmax(grew)) if grew.any() else len(a_values)
                measured = float(a_values[first_bad - 1]) if first_bad > 0 else 0.0
                rel = measured / theory - 1
                rows.append(Row(f"stability limit, zeta {zeta}", method, h, rel, 0.05, abs(rel) <= 0.05,
                                f"measured omega h {measured:.3f}, theory {theory:.3f}"))
            points.append((method, zeta, theory, measured))
    rows += explicit_energy_growth() + implicit_damping()
    return rows, points


def explicit_energy_growth():
    """Explicit Euler, undamped: energy multiplied by exactly (1 + omega^2 h^2) each step."""
    k, m, x0 = 100.0, 1.0, 0.1
    w = math.sqrt(k / m)
    rows = []
    sim = make_sim(oscillator_scene(k, m, 0.0, x0, 1.0), "explicit_euler")
    for a in (0.01, 0.1):
        result, _, _ = run_at(sim, a / w, watchdog=False)
        p = result.probes["p"]
        e = 0.5 * (p[:, 4] ** 2 + w * w * (p[:, 1] - 1) ** 2)
        growth = float(np.exp(np.mean(np.diff(np.log(e)))))
        rel = growth / (1 + a * a) - 1
        rows.append(Row("energy growth per step (undamped)", "explicit_euler", a / w, rel, 1e-9, abs(rel) <= 1e-9,
                        f"x{growth:.8f} per step, theory 1 + (omega h)^2 = {1 + a * a:.8f}"))
    return rows


def implicit_damping():
    """Implicit Euler, undamped: amplitude scaled by 1/sqrt(1 + omega^2 h^2) each step."""
    k, m, x0 = 100.0, 1.0, 0.1
    w = math.sqrt(k / m)
    rows = []
    sim = make_sim(oscillator_scene(k, m, 0.0, x0, 1.0), "implicit_euler")
    for a in (0.5, 1.0, 2.0):
        result, _, _ = run_at(sim, a / w)
        p = result.probes["p"][:12]
        amp = np.sqrt((p[:, 1] - 1) ** 2 + (p[:, 4] / w) ** 2)  # |(x, v / omega)|: the exact amplitude
        factor = float(np.exp(np.mean(np.diff(np.log(amp)))))
        rel = factor * math.sqrt(1 + a * a) - 1
        rows.append(Row("numerical damping per step (undamped)", "implicit_euler", a / w, rel, 0.02, abs(rel) <= 0.02,
                        f"x{factor:.5f} per step, theory 1/sqrt(1 + (omega h)^2) = {1 / math.sqrt(1 + a * a):.5f}"))
    return rows


# ----------------------------------------------------------------------------- chain

FIT_CHAIN = [0.4, 0.2, 0.1]  # omega_max h of the points the convergence order is fitted on

def chain(quick: bool):
    """Work-precision on a hanging chain swinging in its first mode (undamped, exact solution known)."""
    N, m, k, g, L0, A = 10, 0.01, 10.0, 9.81, 0.1, 0.01
    f, phi = oracles.chain_mode(N)
    w1 = f * math.sqrt(k / m)
    ext = oracles.chain_equilibrium_extensions(N, m, g, k)
    y_eq = -np.cumsum(L0 + ext)
    y0 = y_eq + A * phi
    pos = [[0, 0, 0]] + [[0, y, 0] for y in y0]
    data = {"simulation": {"duration": 2 * 2 * math.pi / w1, "gravity": [0, -g, 0], "precision": "f64",
                           "frame_rate": 20.0, "cg_tolerance": 1e-12},
            "body": [{"type": "points", "name": "chain", "positions": pos, "node_mass": m, "pin": [0],
                      "springs": [[i, i + 1, k, 0.0, L0] for i in range(N)]}]}
    data = replicate(data, 100)
    wmax = 2 * math.sqrt(k / m)
    sweep = [1.6, 0.8] + FIT_CHAIN + ([] if quick else [0.025])
    curves = {}
    rows = []
    for method in METHODS:
        sim = make_sim(data, method)
        curve = curves[method] = Curve()
        for a in sweep:
            result, frames, work = run_at(sim, a / wmax)
            t = np.array(frames.t)
            y = np.array([x[1:N + 1, 1] for x in frames.x])  # the first of the identical copies
            exact = y_eq[None] + A * phi[None] * np.cos(w1 * t)[:, None]
            err = float(np.max(np.abs(y - exact)) / A) if result.status == "ok" else math.inf
            if not math.isfinite(err) or err > 1:
                curve.blowup_dt.append(a / wmax)
                continue
            curve.dt.append(a / wmax)
            curve.error.append(err)
            curve.work.append(work)
        if method != "explicit_euler":  # unstable undamped at any dt: charted, not claimed
            fit = [(a / wmax, e) for a in FIT_CHAIN for d, e in zip(curve.dt, curve.error) if d == a / wmax]
            order = float(np.polyfit(*np.log(np.array(fit)).T, 1)[0]) if len(fit) == len(FIT_CHAIN) else math.nan
            rows.append(Row("hanging chain convergence order", method, fit[-1][0] if fit else math.nan,
                            order - ORDER[method], 0.15, abs(order - ORDER[method]) <= 0.15,
                            f"order {order:.3f}, expected {ORDER[method]}; error = max |y - y_exact| / amplitude"))
    return rows, curves


# ----------------------------------------------------------------------------- cloth

def cloth_scene(k, damping, duration, gravity=-9.81):
    return {"simulation": {"duration": duration, "precision": "f64", "frame_rate": 10.0, "gravity": [0, gravity, 0],
                           "cg_tolerance": 1e-8, "cg_max_iterations": 500},
            "body": [{"type": "cloth", "name": "cloth", "origin": [0, 0, 0], "size": [0.5, 0.5], "resolution": [10, 10],
                      "plane": "xz", "mass": 0.05, "stiffness": k, "damping": damping,
                      "shear": {"stiffness": k, "damping": damping}, "bend": {"stiffness": 0.1 * k, "damping": damping},
                      "pin": ["corner_top_left", "corner_top_right"]}]}


def cloth(quick: bool):
    """Stiff cloth drape: work-precision against an RK4 reference, and implicit Euler at 100x the limit."""
    k, c = 2.0e4, 0.02
    data = cloth_scene(k, c, 0.5)
    ref_sim = make_sim(data, "rk4")
    h_lim = ref_sim.stability.dt_limit  # RK4's; symplectic's below
    sym = make_sim(data, "symplectic_euler")
    h_s = sym.stability.dt_limit
    _, ref, _ = run_at(ref_sim, h_lim / 20)
    x_ref = ref.x[-1]
    size = 0.5
    factors = [400, 100, 20, 4, 1.0, 0.5, 0.25] + ([] if quick else [0.125])
    dts = sorted({f * h_s for f in factors if f * h_s <= 0.05} | {1e-2}, reverse=True)
    curves, rows = {}, []
    for method in METHODS:
        sim = sym if method == "symplectic_euler" else make_sim(data, method)
        curve = curves[method] = Curve()
        for dt in dts:
            result, frames, work = run_at(sim, dt)
            err = (float(np.sqrt(np.mean(np.sum((frames.x[-1] - x_ref) ** 2, axis=1)))) / size
                   if result.status == "ok" else math.inf)
            if not math.isfinite(err):  # blew up (the watchdog stopped it)
                curve.blowup_dt.append(dt)
                continue
            curve.dt.append(dt)
            curve.error.append(err)
            curve.work.append(work)
            if method == "implicit_euler" and dt >= 1e-2:
                rows.append(Row("stiff cloth, implicit at >= 100x the explicit limit", method, dt, err, math.inf,
                                dt / h_s >= 100 and result.status == "ok",
                                f"explicit limit {h_s:.3g} s, dt / limit = {dt / h_s:.0f}, "
                                f"{result.summary['cg_iterations_per_step']:.1f} CG iterations a step; "
                                "pass = completes without blow-up; error = final RMS position error / cloth size "
                                "(the price of the large step)"))
    return rows, curves, h_s


def cloth_energy(quick: bool):
    """Undamped cloth, every method at the same dt (half the symplectic limit): E(t) / E(0) - 1."""
    data = cloth_scene(2000.0, 0.0, 1.0 if quick else 2.0)
    data["simulation"]["frame_rate"] = 100.0
    curves = {}
    h = None
    for method in METHODS:
        sim = make_sim(data, method)
        if h is None:
            h = 0.5 * make_sim(data, "symplectic_euler").stability.dt_limit
        result, frames, _ = run_at(sim, h, watchdog=False)
        e = np.array([q[0] + q[1] + q[2] for q in frames.energy])
        scale = 0.05 * 9.81 * 0.5  # m g L of the cloth: the energy its fall releases
        curves[method] = (np.array(frames.t), (e - e[0]) / scale)
    return curves, h


# ----------------------------------------------------------------------------- contact

def contact(quick: bool):
    """Penalty contact: restitution against zeta and peak penetration against stiffness."""
    m, v0 = 1.0, 1.0
    rows = []
    zetas = [0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9] if not quick else [0.1, 0.2, 0.5, 0.9]
    rest = []
    for zeta in zetas:
        k = 1e4
        e_ref, tc = oracles.force_ends_restitution(zeta)
        tc /= math.sqrt(k / m)
        e, _ = _bounce(m, k, zeta, v0, tc / 100)
        rest.append((zeta, e))
        rows.append(Row("penalty restitution", "symplectic_euler", tc / 100, e / e_ref - 1, 0.01,
                        abs(e / e_ref - 1) <= 0.01, f"zeta {zeta}: e = {e:.4f}, force-ends formula {e_ref:.4f}"))
    pens = []
    for k in ([1e2, 1e3, 1e4, 1e5] if not quick else [1e2, 1e4]):
        zeta = 0.1
        w = math.sqrt(k / m)
        _, tc = oracles.force_ends_restitution(zeta)
        _, peak = _bounce(m, k, zeta, v0, tc / w / 100)
        ref = oracles.peak_penetration(v0, w, zeta)
        pens.append((k, peak))
        rows.append(Row("penalty peak penetration", "symplectic_euler", tc / w / 100, peak / ref - 1, 0.01,
                        abs(peak / ref - 1) <= 0.01, f"k {k:g} N/m: {peak:.4g} m, formula {ref:.4g} m"))
    return rows, rest, pens


def _bounce(m, k, zeta, v0, dt):
    c = 2 * zeta * math.sqrt(k * m)
    start = 2 * v0 * dt
    data = {"simulation": {"duration": 2 * start / v0 + 6 * math.sqrt(m / k), "dt": dt, "gravity": [0, 0, 0],
                           "precision": "f64", "probe_rate": "step"},
            "body": [{"type": "points", "name": "n", "positions": [[0, start, 0]], "masses": [m],
                      "velocities": [[0, -v0, 0]]}],
            "collider": [{"shape": "plane", "stiffness": k, "damping": c}],
            "probe": [{"name": "p", "body": "n", "node": 0}]}
    sim = make_sim(data, "symplectic_euler")
    result = sim.run()
    p = result.probes["p"]
    return float(p[-1, 5] / v0), float(-p[:, 2].min())
