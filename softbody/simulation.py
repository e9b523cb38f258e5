"""The driver: timing, stepping from Python, the frame loop, the divergence watchdog and recorders.

A :class:`Simulation` builds the :class:`~softbody.model.Model` of one scene and its
:class:`~softbody.solver.Solver`.  ``step(n)``, ``state()`` and ``set_state()`` drive it from a
script; ``run`` advances frame by frame to the end of the scene, hands every frame to a
:class:`Recorder` (the output writer, a test, a sweep) and stops early on divergence or when
asked to.  Physics never imports ``io``: output is a recorder passed in from outside.
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Callable, Dict, List, Optional, Protocol, Tuple

import numpy as np

from .model import Model, Settings
from .state import State
from .stability import StabilityEstimate, estimate
from .taichi_front import LEDGER
from .watchdog import Diverged, Watchdog  # noqa: F401  (Diverged: softbody.Diverged)

if TYPE_CHECKING:  # the scene is handed to Model.from_scene and kept for the caller, never read here
    from .scene import SceneSpec

#: what ``Simulation([scenes])`` makes: softbody.batch puts BatchSimulation here when it is imported
BATCH: list = []

#: steps one run may take (duration / dt): beyond it a typo in dt or stiffness would run for days
MAX_STEPS = 1e9


class StabilityWarning(UserWarning):
    pass


class OverlapWarning(UserWarning):
    """A body starts inside a collider (:func:`warn_initial_overlap`)."""


#: how deep (m) a node's centre may start inside a collider before :func:`warn_initial_overlap` says so (a node
#: set down at its resting depth, m g / k, is meant)
OVERLAP_TOLERANCE = 1e-3


def warn_initial_overlap(model: Model) -> None:
    """Warn when a soft node starts inside a collider (its centre more than OVERLAP_TOLERANCE below the
    surface): the penalty force pushes it out in the first steps, and ``max_penetration`` counts that start
    (examples/cloth_on_mesh.toml once began 3 cm inside its mesh's top, and reported 0.0396 m where the drape
    itself reached 5 mm)."""
    if not model.n_nodes:
        return
    for c in model.colliders:
        phi = c.signed_distance(model.node_x, 0.0)
        inside = np.flatnonzero(phi < -OVERLAP_TOLERANCE)
        if inside.size:
            node = int(inside[np.argmin(phi[inside])])
            body, local = model.locate(node)
            others = f" (and {inside.size - 1} more nodes)" if inside.size > 1 else ""
            warnings.warn(f"{model.settings.source}: body {body!r} node {local} starts {-phi[node]:.3g} m inside "
                          f"collider {c.name!r}{others}: contact pushes it out in the first steps and max_penetration "
                          "counts it; move the body or the collider", OverlapWarning, stacklevel=3)


@dataclass
class Timing:
    """How the scene is stepped: dt, substeps per frame, total steps, probe interval (steps)."""

    dt: float
    steps_per_frame: int
    total_steps: int
    probe_every: int

    @property
    def n_frames(self) -> int:
        """Frames written, the initial state included."""
        return 1 + math.ceil(self.total_steps / self.steps_per_frame)


def plan_timing(settings: Settings, limit: StabilityEstimate, dt=None) -> Timing:
    """Resolve ``dt`` ("auto" or given; ``dt`` overrides the scene's), steps per frame, probe interval.

    dt = "auto" takes ``dt_safety`` of the stability limit, rounded down so a frame holds a
    whole number of steps.  A given dt is kept; frames fall on the nearest whole step.
    """
    sim = settings
    frame_dt = 1.0 / sim.frame_rate
    if dt is None:
        dt = sim.dt
    if dt == "auto":
        if limit.dt_limit == 0:
            raise settings.error("simulation.dt", f'"auto" has no stable step: {sim.integrator} is unstable at every dt '
                              f"for the lightly damped springs of body {limit.limiting_body!r} (docs/validation.md section 5); "
                              "choose symplectic_euler, verlet, rk4 or implicit_euler, or give dt in s")
        # unconditionally stable methods: the frame interval, but no more than 10 ms
        target = sim.dt_safety * limit.dt_limit if math.isfinite(limit.dt_limit) else min(frame_dt, 0.01)
        spf = max(1, math.ceil(frame_dt / target - 1e-9))
        dt = frame_dt / spf
    else:
        dt = float(dt)
        spf = max(1, round(frame_dt / dt))
        if dt > limit.dt_limit:
            warnings.warn(f"{settings.source}: simulation.dt = {dt:.4g} s is above the stability limit "
                          f"{limit.dt_limit:.4g} s of {sim.integrator} (omega_max = {limit.omega_max:.4g} rad/s, "
                          f"body {limit.limiting_body!r} node {limit.limiting_node}); the run will likely diverge: "
                          f'use dt <= {limit.dt_limit:.3g} or dt = "auto"', StabilityWarning, stacklevel=2)
    total = max(1, round(sim.duration / dt))
    if total > MAX_STEPS:
        raise settings.error("simulation.dt", f"{total:.3g} steps of {dt:.3g} s for duration = {sim.duration:g} s; at most "
                          f"{MAX_STEPS:g} steps a run: give a larger dt (s), a shorter duration, or softer springs")
    rate = sim.probe_rate
    probe_every = 1 if rate == "step" else spf if rate is None else max(1, round(1.0 / (rate * dt)))
    return Timing(dt=dt, steps_per_frame=spf, total_steps=total, probe_every=probe_every)


def planned_timing(model: Model, table: bool = False) -> Timing:
    """The timing a run of ``model`` plans (its integrator's stability limit), without Taichi fields;
    a given dt above the limit is planned as given, without the warning.  ``table``: the limit read
    off a table (Method.omega_h_limit_table), for estimates of work over thousands of runs.  NumPy alone:
    the methods' theory (:mod:`softbody.methods`), not their kernels."""
    from .methods import get

    cls = get(model.settings.integrator)
    limit = (estimate(model, cls.omega_h_limit_table if table else cls.omega_h_limit) if model.n_nodes
             else NO_NODES_STABILITY)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StabilityWarning)
        return plan_timing(model.settings, limit)


@dataclass
class RunResult:
    """What a run produced: status ("ok" | "diverged" | "interrupted"), message, summary, probes."""

    status: str
    message: str
    summary: Dict
    #: probe name -> (samples, 7) array of t, x, y, z, vx, vy, vz
    probes: Dict[str, np.ndarray] = field(default_factory=dict)
    #: rigid body name -> (samples, 14) array of t, x, y, z, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz
    rigids: Dict[str, np.ndarray] = field(default_factory=dict)


class Recorder(Protocol):
    """What :meth:`Simulation.run` and :meth:`Simulation.step` hand their records to (every method optional
    but ``frame``): the output writer (:class:`~softbody.io.writer.RunWriter`), a test, a sweep.

    ``frame(index, t, x, v, energy)``: a frame's node positions and velocities (n, 3) float64 in
    simulation order, and the energies (kinetic, gravity, elastic, contact, dissipated; J).
    ``probe_rows(rows)``: (t, probe name, (6,) x and v) samples.  ``rigid_rows(rows)``: (t,
    rigid body name, (13,) x, q, v, w) samples.
    """

    def frame(self, index: int, t: float, x: np.ndarray, v: np.ndarray, energy: np.ndarray) -> None: ...

    def probe_rows(self, rows) -> None: ...

    def rigid_rows(self, rows) -> None: ...


class Simulation:
    """One scene, ready to run.

    Parameters
    ----------
    scene : SceneSpec or list of SceneSpec
        A validated scene (:func:`softbody.load_scene`).  A list of scenes of one topology
        (the same nodes, springs, pins, probes, collider shapes and responses, integrator and
        precision; :func:`softbody.copies.batch_key`)
        makes a :class:`softbody.batch.BatchSimulation` instead: copies side by side in one
        simulation whose ``run()`` returns one RunResult per scene, bit for bit those of the scenes alone.
    arch : str
        Taichi back end, "cpu" (default and tested), "cuda" or "vulkan".
    fresh_runtime : bool
        Start from a fresh Taichi runtime, as a process of its own would, unless another
        Simulation is still alive (what :func:`softbody.run` does): the fields of dropped
        Simulations are freed, and kernels that compiled before for a scene of the same
        structure (in this process or an earlier one) come from Taichi's offline cache, because
        a fresh runtime numbers the fields the same way again.  Without it the runtime starts
        afresh by itself when its field trees run low and nothing is alive
        (:mod:`softbody.runtime`).  A live Simulation's fields are never freed: building one of
        another precision or back end while it lives raises
        :class:`~softbody.runtime.RuntimeBusy`.

    Examples
    --------
    >>> import softbody
    >>> sim = softbody.Simulation(softbody.load_scene("examples/hanging_rope.toml"))
    >>> result = sim.run()
    >>> result.status
    'ok'
    """

    def __new__(cls, scene, *args, **kwargs):
        """A list or tuple of scenes makes a :class:`softbody.batch.BatchSimulation` (copies side by side)."""
        if isinstance(scene, (list, tuple)):
            if not BATCH:
                raise TypeError("Simulation of a list of scenes: import softbody.batch first (softbody.Simulation does)")
            return BATCH[0](scene, *args, **kwargs)
        return super().__new__(cls)

    def __init__(self, scene: SceneSpec, arch: str = "cpu", fresh_runtime: bool = False):
        t0, kernels0 = time.perf_counter(), LEDGER.counts()
        #: the scene it was built from (kept for the caller; nothing below reads it)
        self.scene = scene
        self.model = Model.from_scene(scene)
        self.settings = sim = self.model.settings
        from . import runtime  # noqa: I001  (first: it imports Taichi quietly)
        from . import integrators  # Taichi is imported only once a simulation is made
        from .solver import Solver

        cls = integrators.get(sim.integrator)
        self.stability = estimate(self.model, cls.omega_h_limit) if self.model.n_nodes else NO_NODES_STABILITY
        self.timing = plan_timing(sim, self.stability)
        warn_initial_overlap(self.model)
        runtime.RUNTIME.acquire(self, sim.precision, arch, fresh=fresh_runtime)
        #: integrator, forces and rigid world: what advances the state (:class:`~softbody.solver.Solver`)
        self.solver = Solver(self.model, cls, self.timing)
        #: steps and frames done; ``run`` starts from here (0 unless :meth:`step` ran or a snapshot was loaded)
        self.steps_done = self.frame = 0
        self._started = False  # frame 0 and the t = 0 samples are recorded
        self._clear_records()
        self._movable = {c.name for c in self.model.colliders if c.moving}
        self.setup_s = time.perf_counter() - t0
        #: where set-up went: compile_s, cache_load_s, build_s and the kernels compiled and loaded (:func:`setup_split`)
        self.setup = setup_split(self.setup_s, kernels0)

    def restart(self, dt=None) -> None:
        """Return to the initial state, optionally with another time step (no recompilation)."""
        import warnings as _w

        with _w.catch_warnings():
            _w.simplefilter("ignore", StabilityWarning)
            self.timing = plan_timing(self.settings, self.stability, dt)
        self.solver.reset()
        self.steps_done = self.frame = 0
        self._started = False
        self._clear_records()

    def snapshot(self) -> Dict[str, np.ndarray]:
        """The whole state after the last complete frame, as arrays in the run's precision.

        Node x and v of every state slot, the integrator's carried fields (``carried/<name>``),
        node_pen_max, node_dissipated, the rigid world's pose, velocities and counters
        (``rigid/<name>``, :meth:`~softbody.rigid.world.RigidWorld.carried_arrays`) and the
        counters (step, frame, the current slot ``src``, primed).  :meth:`load_snapshot` of it
        continues bit for bit.
        """
        it = self.integrator
        arrays = {"counters": np.array([self.steps_done, self.frame, it.src, it.primed], dtype=np.int64)}
        arrays.update(self.solver.carried_arrays())
        return arrays

    def load_snapshot(self, arrays: Dict[str, np.ndarray]) -> None:
        """Restore a :meth:`snapshot`; the next :meth:`run` continues from its step and frame."""
        it = self.integrator
        self.solver.load_carried(arrays)
        self.steps_done, self.frame, it.src, primed = (int(c) for c in arrays["counters"])
        it.primed = bool(primed)
        self._started = self.steps_done > 0
        self._clear_records()

    # the solver's parts, by the names the rest of the package knows them
    fields = property(lambda self: self.solver.fields, doc="the soft bodies' Taichi fields (kernels.fields.Fields)")
    integrator = property(lambda self: self.solver.integrator, doc="the time integrator (integrators.base.Integrator)")
    rigid = property(lambda self: self.solver.rigid, doc="the rigid world (rigid.world.RigidWorld), None without one")
    energy = property(lambda self: self.solver.energy, doc="energy(src, t) -> (5,) J: kinetic, gravity, elastic, "
                                                            "contact, dissipated")
    serial = property(lambda self: self.solver.serial, doc="True when a frame runs as one serialized kernel")
    launch_steps = property(lambda self: self.solver.launch_steps, doc="steps one kernel launch takes at most")

    def summary_base(self) -> dict:
        sim, tm = self.settings, self.timing
        return {"scene": sim.name, "integrator": sim.integrator, "dt": tm.dt, "steps": 0,
                "steps_per_frame": tm.steps_per_frame, "frames": 0, "nodes": self.model.n_nodes,
                "springs": self.model.n_springs, "precision": sim.precision,
                "execution": "serial" if self.serial else "parallel", "setup_s": self.setup_s, **self.setup,
                "sim_wall_s": 0.0, "node_steps_per_s": 0.0, "max_penetration": 0.0,
                "stability": self.stability.as_dict(), "status": "ok", "message": ""}

    # ------------------------------------------------------------------ stepping from Python
    def state(self) -> State:
        """The current :class:`~softbody.state.State` (a copy, float64, in the user's node numbering)."""
        return self._state_of(*self.fields.state(self.integrator.src))

    def _state_of(self, x: np.ndarray, v: np.ndarray) -> State:
        """The State of node arrays ``x``, ``v`` (simulation order) and the rigid world now."""
        model = self.model
        out = State(t=self.steps_done * self.timing.dt, step=self.steps_done, node_x=model.to_user(x), node_v=model.to_user(v),
                    bodies=model.body_rows)
        if self.rigid is not None and self.rigid.nb:
            out.rigid_x, out.rigid_q, out.rigid_v, out.rigid_w = (a.copy() for a in self.rigid.state())
            out.rigids = {b.name: r for r, b in enumerate(self.rigid.bodies)}
        return out

    def set_state(self, state: State) -> None:
        """Replace positions and velocities with ``state``'s (its ``t`` and ``step`` are not used: the clock goes on).

        Pinned nodes take the new positions too (that is how a script moves them).  An integrator
        that carries data between steps (Verlet's acceleration) restarts from the new state.
        """
        model = self.model
        shapes = {"node_x": (model.n_nodes, 3), "node_v": (model.n_nodes, 3)}
        if self.rigid is not None and self.rigid.nb:
            nb = self.rigid.nb
            shapes.update(rigid_x=(nb, 3), rigid_q=(nb, 4), rigid_v=(nb, 3), rigid_w=(nb, 3))
        for name, shape in shapes.items():
            a = np.asarray(getattr(state, name), dtype=np.float64)
            if a.shape != shape:
                raise ValueError(f"set_state: {name} has shape {a.shape}, this simulation needs {shape}")
            if not np.isfinite(a).all():
                raise ValueError(f"set_state: {name} holds NaN or Inf")
        if model.n_nodes:
            self.fields.set_state(model.from_user(np.asarray(state.node_x, dtype=np.float64)),
                                  model.from_user(np.asarray(state.node_v, dtype=np.float64)), self.integrator.src)
            self.integrator.primed = False
        if "rigid_x" in shapes:
            self.rigid.set_state(state.rigid_x, state.rigid_q, state.rigid_v, state.rigid_w)

    def step(self, n: int = 1, recorder: Optional["Recorder"] = None) -> State:
        """Advance ``n`` steps of ``timing.dt`` and return the new :meth:`state`.

        Probes and rigid-body rows are recorded as in :meth:`run` (:attr:`probes`,
        :attr:`rigids`) and handed to ``recorder`` too; ``step(1)`` called n times gives the bits
        of ``run`` over n steps.  The run's duration does not stop it.  A state that went
        NaN/Inf or beyond the watchdog's bounds raises :class:`Diverged`.
        """
        n = int(n)
        if n < 0:
            raise ValueError(f"step: n must be >= 0, got {n}")
        self._advance(n, recorder)
        x, v = self.fields.state(self.integrator.src)  # one download serves the watchdog and the State
        t = self.steps_done * self.timing.dt
        self._guard().check(x, v, t, self.steps_done)
        self._check_rigid(t)
        return self._state_of(x, v)

    def write_frame(self, recorder: "Recorder", index: Optional[int] = None) -> None:
        """Hand the current state to ``recorder.frame`` (e.g. a :class:`~softbody.io.writer.RunWriter`).

        ``index`` defaults to the number of the frame the run would write now (step / steps per frame).
        """
        x, v = self.fields.state(self.integrator.src)
        t = self.steps_done * self.timing.dt
        index = self.steps_done // self.timing.steps_per_frame if index is None else index
        recorder.frame(index, t, x, v, self.energy(self.integrator.src, t))

    def move_collider(self, name: str, center=None, velocity=None) -> None:
        """Script a moving collider: put its centre at ``center`` (m) now and/or give it ``velocity`` (m/s).

        Only colliders that the scene sets moving (a ``velocity`` or ``angular_velocity``) can be
        moved: a still one is compiled without motion.  Its orientation follows its angular velocity.
        """
        model, t = self.model, self.steps_done * self.timing.dt
        names = [c.name for c in model.colliders]
        if name not in names:
            raise KeyError(f"no collider named {name!r}; colliders: {', '.join(names) or 'none'}")
        ci = names.index(name)
        col = model.colliders[ci]
        if name not in self._movable:
            raise ValueError(f"collider {name!r} is still in the scene, so it is compiled without motion; give it a "
                             "velocity in the scene (it may be tiny) to move it from a script")
        now, _ = col.pose(t)
        center = now if center is None else np.asarray(center, dtype=np.float64).reshape(3)
        v = col.v if velocity is None else np.asarray(velocity, dtype=np.float64).reshape(3)
        model.colliders[ci] = replace(col, c0=center - v * t, v=v)
        self.solver.collider_moved(ci)

    @property
    def probes(self) -> Dict[str, np.ndarray]:
        """Probe name -> (samples, 7) array of t, x, y, z, vx, vy, vz recorded since the start (or a reset)."""
        return {n: np.array(rows, dtype=np.float64).reshape(-1, 7) for n, rows in self._probe_rows.items()}

    @property
    def rigids(self) -> Dict[str, np.ndarray]:
        """Rigid body name -> (samples, 14) array of t, x, q, v, w recorded since the start (or a reset)."""
        return self._rigids_from(0)

    def _rigids_from(self, first: int) -> Dict[str, np.ndarray]:
        """:attr:`rigids` from sample ``first`` on."""
        return rigid_arrays(self.rigid.bodies if self.rigid else [], self._rigid_samples[first:])

    def _clear_records(self) -> None:
        self._probe_rows = {n: [] for n in self.model.probe_names}
        self._rigid_samples: List[Tuple[float, np.ndarray]] = []  # (t, (bodies, 13) x, q, v, w)
        self._watchdog = None

    def _guard(self) -> "Watchdog":
        if self._watchdog is None:
            self._watchdog = Watchdog(self.model, self.stability, self.timing, self.fields.pen_max)
        return self._watchdog

    def _check_rigid(self, t: float) -> None:
        if self.rigid is not None:
            check_rigid(self.rigid, t, self.steps_done)

    def _record_initial(self, observer, frame: bool) -> None:
        """The probes and rigid rows at t = 0, and frame 0 with ``frame`` (once, before the first step)."""
        self._started = True
        model, src = self.model, self.integrator.src
        if self.rigid is not None:
            self._emit_rigid([(0.0, self.rigid.state())], observer)
        x, v = self.fields.state(src)
        self._emit_probes([(0.0, n, np.concatenate([x[model.probe_node[p]], v[model.probe_node[p]]]))
                           for p, n in enumerate(model.probe_names)], observer)
        if frame and observer is not None:
            observer.frame(0, 0.0, x, v, self.energy(src, 0.0))

    def _emit_probes(self, rows, observer) -> None:
        for t, name, s in rows:
            self._probe_rows[name].append((t, *s))
        if getattr(observer, "probe_rows", None) is not None and rows:
            observer.probe_rows(rows)

    def _emit_rigid(self, samples, observer) -> None:
        emit_rigid(self.rigid.bodies, samples, self._rigid_samples, observer)

    def _advance(self, n: int, observer=None) -> float:
        """Advance ``n`` steps in the launches a frame loop makes, recording probes; returns the wall time (s).

        A frame's steps run in launches of ``launch_steps`` from the frame's first step; a call
        that starts or ends inside a launch continues it (``lo``), so the bits do not depend on
        how the steps are grouped into calls.
        """
        tm, fields, rigid = self.timing, self.fields, self.rigid
        if self.steps_done == 0 and not self._started:
            self._record_initial(observer, frame=False)  # the caller writes frames (write_frame)
        spf, per, dt = tm.steps_per_frame, self.launch_steps, tm.dt
        names, slot_of, every = self.model.probe_names, fields.probe_slot_of, tm.probe_every
        end, wall = self.steps_done + n, 0.0
        while self.steps_done < end:
            step = self.steps_done
            frame_start = (step // spf) * spf
            launch = frame_start + ((step - frame_start) // per) * per
            count = min(end, launch + per, frame_start + spf) - step
            start = time.perf_counter()
            self.solver.advance(count, step, dt, step - launch, every)
            if rigid is not None:
                self._emit_rigid(rigid.samples, observer)
            if names:
                buf = fields.probe_buf.to_numpy()  # the download waits for the kernels
                self._emit_probes([((step + s + 1) * dt, name, buf[s, slot_of[p]])
                                   for s in range(count) if (step + s + 1) % every == 0
                                   for p, name in enumerate(names)], observer)
            wall += time.perf_counter() - start
            self.steps_done = step + count
        return wall

    def run(self, observer=None, progress: Optional[Callable[[float, float, int], None]] = None,
            should_stop: Optional[Callable[[], bool]] = None, watchdog: bool = True,
            checkpoint: Optional[Callable[[], None]] = None) -> RunResult:
        """Run the scene from :attr:`step` (0, or where :meth:`step` or a loaded snapshot left it) to its end.

        ``observer`` (optional) is a :class:`Recorder`: it gets ``frame(index, t, x, v, energy)``
        for every frame (the initial state is frame 0, not repeated when resuming),
        ``probe_rows(rows)`` and ``rigid_rows(rows)``.  ``progress(t, duration, node_steps)``
        and ``checkpoint()`` (which may call :meth:`snapshot`) are called after each frame;
        ``should_stop()`` is polled between frames (an interrupt).  ``watchdog=False`` lets a run
        blow up (for stability measurements only).  The result holds the probe and rigid-body
        samples of this call (:attr:`probes` holds them all since the start).
        """
        tm, model, fields = self.timing, self.model, self.fields
        step0, frame, spf = self.steps_done, self.frame, tm.steps_per_frame
        first = ({n: len(r) for n, r in self._probe_rows.items()}, len(self._rigid_samples))
        if self.steps_done == 0 and not self._started:
            self._record_initial(observer, frame=True)
        summary = self.summary_base()
        status, message, wall = "ok", "", 0.0
        while self.steps_done < tm.total_steps:
            if should_stop is not None and should_stop():
                status, message = "interrupted", f"interrupted at t = {self.steps_done * tm.dt:.6g} s (step {self.steps_done})"
                break
            wall += self._advance(min((self.steps_done // spf + 1) * spf, tm.total_steps) - self.steps_done, observer)
            start = time.perf_counter()
            x, v = fields.state(self.integrator.src)
            wall += time.perf_counter() - start
            frame += 1
            t = self.steps_done * tm.dt
            try:
                if watchdog:
                    self._guard().check(x, v, t, self.steps_done)
                    self._check_rigid(t)
            except Diverged as e:
                status, message = "diverged", str(e)
                break
            if observer is not None:
                observer.frame(frame, t, x, v, self.energy(self.integrator.src, t))
            self.frame = frame
            if progress is not None:
                progress(t, self.settings.duration, self.steps_done * model.n_nodes)
            if checkpoint is not None:
                checkpoint()
        pen = fields.pen_max()
        summary.update(self.integrator.stats())
        if model.surface_loads is not None:  # air or pressure: the loaded faces and each gas
            summary.update(self.integrator.forces.faces.stats())
        summary.update(self.solver.stats())
        if self.rigid is not None:
            summary.update(self.rigid.stats())
        steps = self.steps_done
        summary.update(steps=steps, frames=frame + 1 if status != "diverged" else frame, sim_wall_s=wall,
                       node_steps_per_s=(steps - step0) * model.n_nodes / wall if wall > 0 else 0.0,
                       max_penetration=float(np.nanmax(pen, initial=0.0)), status=status, message=message)
        probes = {n: a[first[0][n]:] for n, a in self.probes.items()}  # this call's samples
        rigids = self._rigids_from(first[1])
        return RunResult(status=status, message=message, summary=summary, probes=probes, rigids=rigids)


#: the summary's keys of set-up time and kernel counts, which differ between runs of one scene
SETUP_KEYS = ("setup_s", "compile_s", "cache_load_s", "build_s", "kernels_compiled", "kernels_loaded")


def setup_split(setup_s: float, kernels0: tuple, share: float = 1.0) -> dict:
    """``setup_s`` seconds of set-up split by what the kernels' first launches since ``kernels0``
    (``LEDGER.counts()`` at its start) did: compile_s (kernels compiled), cache_load_s (kernels
    loaded from Taichi's offline cache; both with Taichi's front end), build_s (the rest: imports,
    Taichi's start, the model and its fields), and kernels_compiled, kernels_loaded.  ``share``
    scales the seconds (a batch's copy carries its share)."""
    out = LEDGER.since(kernels0)
    out["build_s"] = max(setup_s - out["compile_s"] - out["cache_load_s"], 0.0)
    for key in ("compile_s", "cache_load_s", "build_s"):
        out[key] *= share
    return out


#: the stability estimate of a scene without soft nodes: no explicit limit
NO_NODES_STABILITY = StabilityEstimate(omega_max=0.0, zeta=0.0, dt_limit=math.inf, limiting_body="", limiting_node=0,
                                       body_omega_max={})


def check_rigid(rigid, t: float, step: int) -> None:
    """Raise :class:`Diverged` when a body of rigid world ``rigid`` has a NaN/Inf position or velocity."""
    bad = rigid.non_finite()
    if bad is not None:
        raise Diverged(f"diverged at t = {t:.6g} s (step {step}): rigid body {bad!r}: position or velocity "
                       "is NaN/Inf; likely cause: impulse.beta too close to 1/dt or dt too large for the contact "
                       "speeds")


def emit_rigid(bodies, samples, kept: list, observer) -> None:
    """A rigid world's ``samples`` ((t, (x, q, v, w)) each) added to ``kept`` as (t, (bodies, 13) array) pairs
    and handed to ``observer.rigid_rows`` as (t, body name, row) rows; ``samples`` is emptied."""
    new = [(t, np.concatenate(s, axis=1)) for t, s in samples]
    kept += new
    if getattr(observer, "rigid_rows", None) is not None and new:
        observer.rigid_rows([(t, b.name, a[r]) for t, a in new for r, b in enumerate(bodies)])
    samples.clear()


def rigid_arrays(bodies, kept) -> Dict[str, np.ndarray]:
    """Body name -> (samples, 14) array of t, x, q, v, w from ``kept`` (pairs made by :func:`emit_rigid`):
    the samples are split by body here, once, not at every sample."""
    if not kept:
        return {b.name: np.zeros((0, 14)) for b in bodies}
    t = np.repeat(np.array([t for t, _ in kept], dtype=np.float64)[:, None, None], len(bodies), axis=1)
    a = np.concatenate([t, np.stack([s for _, s in kept])], axis=2)  # (samples, bodies, 14)
    return {b.name: a[:, r] for r, b in enumerate(bodies)}
