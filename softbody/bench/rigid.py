"""``softbody bench --rigid``: the impulse path on box pyramids, a box of spheres and the snooker break, beside pybullet."""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np


# ---------------------------------------------------------------------------------------------
# softbody bench --rigid: the impulse path (softbody/rigid/) on box pyramids and the snooker break,
# and the same pyramids in pybullet when it is installed (pip install '.[peers]')
# ---------------------------------------------------------------------------------------------

#: the pyramid of examples/pyramid.toml (Box2D's pyramid sample, in metres): box edge, mass, friction,
#: restitution, the gap between neighbours in a row (Box2D's 0.125 of an edge) and dt
PYRAMID_EDGE, PYRAMID_MASS, PYRAMID_FRICTION, PYRAMID_RESTITUTION = 0.5, 1.0, 0.6, 0.0
PYRAMID_GAP, PYRAMID_DT = 0.125 * PYRAMID_EDGE, 1.0 / 240
def _snooker_scene() -> Path:
    """The snooker scene: ``examples/snooker_break.toml`` below the working folder, else beside the
    package in a checkout (examples/ is not package data); a path that may not exist."""
    here = Path("examples") / "snooker_break.toml"
    return here if here.is_file() else Path(__file__).resolve().parents[2] / "examples" / "snooker_break.toml"


SNOOKER_SCENE = _snooker_scene()


@dataclass
class RigidBenchRow:
    engine: str  # "softbody" or "pybullet"
    scene: str  # "pyramid 10", "snooker break"
    bodies: int
    steps: int
    dt: float
    #: contact points per step, mean over the run (softbody: summary.json's rigid_contacts_mean,
    #: speculative contacts within impulse.margin included; pybullet: len(getContactPoints()))
    contacts_mean: float
    ms_per_step: float
    #: ms_per_step / contacts_mean, in microseconds
    us_per_contact: float
    #: m, max over the boxes that should rest of |x(t_end) - x(0)| (NaN for a scene where bodies move)
    drift_max: float
    setup_s: float
    #: ms per step in the rigid step kernel, contact generation and solve (softbody only; the rest of
    #: ms_per_step is Python: launching, samples, the state download a frame)
    kernel_ms: float = float("nan")
    #: velocity sweeps per step, mean over the run (softbody only: summary.json's rigid_sweeps_mean; at most
    #: impulse.iterations, fewer where impulse.tolerance ended them)
    sweeps: float = float("nan")
    #: the tower's rows: m, the largest sideways (horizontal) distance a box moved by each time (s, as text)
    sideways: Dict[str, float] = field(default_factory=dict)


def pyramid_positions(rows: int) -> np.ndarray:
    """(rows (rows + 1) / 2, 3) box centres of Box2D's pyramid, bottom row first, resting on y = 0
    and on each other (y up, the rows in the x-y plane, centred on x = 0)."""
    dx, out = PYRAMID_EDGE + PYRAMID_GAP, []
    for r in range(rows):
        n = rows - r
        out += [((j - (n - 1) / 2) * dx, PYRAMID_EDGE / 2 + r * PYRAMID_EDGE, 0.0) for j in range(n)]
    return np.array(out, dtype=np.float64)


def pyramid_scene(rows: int, duration: float, frame_rate: float = 30.0, impulse=None):
    """The pyramid of ``rows`` rows as a scene (examples/pyramid.toml is rows = 10, duration = 4 s); ``impulse``:
    ``[impulse]`` settings (a dict) other than the defaults."""
    from ..scene import make_scene

    h = PYRAMID_EDGE / 2
    boxes = [{"name": f"box{k:03d}", "shape": "box", "half_extents": [h, h, h], "mass": PYRAMID_MASS,
              "position": [float(c) for c in p], "friction": PYRAMID_FRICTION, "restitution": PYRAMID_RESTITUTION}
             for k, p in enumerate(pyramid_positions(rows))]
    return make_scene(f"pyramid{rows}", simulation={"duration": duration, "dt": PYRAMID_DT, "frame_rate": frame_rate,
                                                    "gravity": [0, -9.81, 0]},
                      collider=[{"name": "floor", "shape": "plane", "friction": PYRAMID_FRICTION}], rigid=boxes,
                      **({"impulse": impulse} if impulse else {}))


#: the box of tumbling spheres: sphere radius (m), mass (kg), restitution, friction; the box's inner half
#: width (m); the largest initial speed (m/s)
SPHERES_RADIUS, SPHERES_MASS, SPHERES_RESTITUTION, SPHERES_FRICTION = 0.05, 0.1, 0.5, 0.3
SPHERES_HALF, SPHERES_SPEED = 0.6, 2.0


def spheres_scene(n: int, duration: float, seed: int = 0):
    """``n`` spheres on a lattice (spacing 2.4 r, jittered) above the floor of an open box (a plane and
    four box walls), each thrown at a random velocity up to SPHERES_SPEED (seeded): they tumble, bounce
    (e = 0.5, so the collision phase works) and pile up."""
    from ..scene import make_scene

    rng = np.random.default_rng(seed)
    r, a = SPHERES_RADIUS, SPHERES_HALF
    side = int(np.floor(2 * (a - r) / (2.4 * r))) + 1
    layer = side * side
    lattice = [((i % side) * 2.4 * r - (a - r), 2 * r + (i // layer) * 2.4 * r, ((i // side) % side) * 2.4 * r - (a - r))
               for i in range(n)]
    x = np.array(lattice) + rng.uniform(-0.1 * r, 0.1 * r, (n, 3))
    v = rng.uniform(-1, 1, (n, 3)) * SPHERES_SPEED / np.sqrt(3)
    balls = [{"name": f"s{k:03d}", "shape": "sphere", "radius": r, "mass": SPHERES_MASS,
              "position": [float(c) for c in x[k]], "velocity": [float(c) for c in v[k]],
              "restitution": SPHERES_RESTITUTION, "friction": SPHERES_FRICTION} for k in range(n)]
    t, hgt = 0.05, 1.0 + float(x[:, 1].max())
    walls = [{"name": f"wall{k}", "shape": "box", "center": c, "half_extents": h}
             for k, (c, h) in enumerate([([-a - t, hgt, 0], [t, hgt, a + 2 * t]), ([a + t, hgt, 0], [t, hgt, a + 2 * t]),
                                         ([0, hgt, -a - t], [a, hgt, t]), ([0, hgt, a + t], [a, hgt, t])])]
    return make_scene(f"spheres{n}", simulation={"duration": duration, "dt": PYRAMID_DT, "frame_rate": 30.0,
                                                 "gravity": [0, -9.81, 0]},
                      collider=[{"name": "floor", "shape": "plane"}] + walls, rigid=balls)


#: the tower of boxes stacked one on another: boxes, edge (m), mass (kg), friction (box on box and on the floor)
#: and the times (s) at which its sideways drift is read
TOWER_BOXES, TOWER_EDGE, TOWER_MASS, TOWER_FRICTION = 10, 0.2, 1.0, 0.5
TOWER_TIMES = (20.0, 30.0)


def tower_scene(duration: float, impulse=None):
    """TOWER_BOXES cubes of TOWER_EDGE stacked on the floor, each resting on the one below (dt PYRAMID_DT):
    nothing pushes them sideways, so any sideways motion is the solver's drift."""
    from ..scene import make_scene

    h = TOWER_EDGE / 2
    boxes = [{"name": f"box{k:02d}", "shape": "box", "half_extents": [h, h, h], "mass": TOWER_MASS,
              "position": [0.0, h + k * TOWER_EDGE, 0.0], "friction": TOWER_FRICTION, "restitution": 0.0}
             for k in range(TOWER_BOXES)]
    return make_scene("tower", simulation={"duration": duration, "dt": PYRAMID_DT, "frame_rate": 10.0,
                                           "gravity": [0, -9.81, 0]},
                      collider=[{"name": "floor", "shape": "plane", "friction": TOWER_FRICTION}], rigid=boxes,
                      **({"impulse": impulse} if impulse else {}))


def _tower_times(duration: float) -> List[float]:
    return [t for t in TOWER_TIMES if t <= duration + 1e-9] or [duration]


def _sideways(rigids, names, times) -> Dict[str, float]:
    """{time: the largest horizontal |x(t) - x(0)| over ``names``} from RunResult.rigids (t, x, y, z, ...)."""
    out = {}
    for t in times:
        moved = []
        for n in names:
            a = rigids[n]
            k = int(np.argmin(np.abs(a[:, 0] - t)))
            moved.append(float(np.hypot(a[k, 1] - a[0, 1], a[k, 3] - a[0, 3])))
        out[f"{t:g}"] = max(moved)
    return out


def bench_tower_pybullet(duration: float, sleep: bool = False) -> RigidBenchRow:
    """The tower of :func:`tower_scene` in pybullet (DIRECT, default solver settings, :func:`_pybullet_boxes`); its
    sideways drift at TOWER_TIMES.  ``sleep``: each box with Bullet's sleeping (ACTIVATION_STATE_ENABLE_SLEEPING)."""
    import pybullet as pb

    cid = pb.connect(pb.DIRECT)
    try:
        t0 = time.perf_counter()
        h = TOWER_EDGE / 2
        centres = [(0.0, 0.0, h + k * TOWER_EDGE) for k in range(TOWER_BOXES)]
        ids = _pybullet_boxes(pb, cid, centres, h, TOWER_MASS, TOWER_FRICTION, sleep=sleep)
        setup = time.perf_counter() - t0

        def where():
            return np.array([pb.getBasePositionAndOrientation(b, physicsClientId=cid)[0] for b in ids])

        x0, steps, wall, counted = where(), int(round(duration / PYRAMID_DT)), 0.0, 0
        reads = {int(round(t / PYRAMID_DT)): t for t in _tower_times(duration)}
        sideways = {}
        for s in range(1, steps + 1):
            t = time.perf_counter()
            pb.stepSimulation(physicsClientId=cid)
            wall += time.perf_counter() - t
            counted += len(pb.getContactPoints(physicsClientId=cid))
            if s in reads:
                d = where() - x0
                sideways[f"{reads[s]:g}"] = float(np.hypot(d[:, 0], d[:, 1]).max())  # z up: x and y are sideways
        end = where()
    finally:
        pb.disconnect(cid)
    nc, ms = counted / max(steps, 1), 1e3 * wall / max(steps, 1)
    return RigidBenchRow("pybullet", "tower sleep" if sleep else "tower awake", len(ids), steps, PYRAMID_DT, nc, ms,
                         1e3 * ms / nc if nc > 0 else math.nan,
                         float(np.linalg.norm(end - x0, axis=1).max()), setup, sideways=sideways)


def _drift(rigids, names) -> float:
    """max over ``names`` of |x(last sample) - x(first sample)| from RunResult.rigids (t, x, y, z, ...)."""
    out = [float(np.linalg.norm(rigids[n][-1, 1:4] - rigids[n][0, 1:4])) for n in names if len(rigids[n]) >= 2]
    return max(out) if out else float("nan")


def bench_rigid_softbody(scene, label: str, resting: bool, arch: str = "cpu", times=()) -> RigidBenchRow:
    """Run ``scene`` through softbody once (after one warm-up step that compiles, then a restart)
    and read its figures from the run's summary; ``resting``: every body should stay put; ``times``: when to
    read the sideways drift (RigidBenchRow.sideways)."""
    from ..simulation import Simulation

    t0 = time.perf_counter()
    sim = Simulation(scene, arch=arch)
    sim.step(1)  # compiles (or loads) the kernels, outside the timing
    sim.restart()
    setup = time.perf_counter() - t0
    result = sim.run()
    if result.status != "ok":
        raise RuntimeError(f"{label}: the run {result.status}: {result.message}")
    s = result.summary
    steps, nc = s["steps"], s["rigid_contacts_mean"]
    ms = 1e3 * s["sim_wall_s"] / steps
    names = [b.name for b in sim.rigid.bodies]
    return RigidBenchRow("softbody", label, s["rigid_bodies"], steps, s["dt"], nc, ms,
                         1e3 * ms / nc if nc > 0 else float("nan"),
                         _drift(result.rigids, names) if resting else float("nan"), setup,
                         1e3 * s.get("rigid_step_s", math.nan) / steps, s.get("rigid_sweeps_mean", math.nan),
                         sideways=_sideways(result.rigids, names, times) if times else {})


def have_pybullet() -> bool:
    try:
        import pybullet  # noqa: F401
    except ImportError:
        return False
    return True


def _pybullet_boxes(pb, cid, centres, half: float, mass: float, friction: float, restitution: float = 0.0,
                    sleep: bool = False) -> list:
    """Client ``cid`` set up as the bench's scenes are (gravity 9.81 m/s² down z, dt PYRAMID_DT, a static ground
    plane) with cubes of half edge ``half`` at ``centres`` (z up); the bodies' ids.  Bullet combines friction as
    the product of the two bodies' (softbody: sqrt of the product between bodies, the body's own against a
    collider), so every body and the plane get sqrt(friction), which gives ``friction`` between two boxes and
    between a box and the floor.  ``sleep``: Bullet's sleeping on every box (pybullet's default is awake)."""
    pb.setGravity(0, 0, -9.81, physicsClientId=cid)
    pb.setTimeStep(PYRAMID_DT, physicsClientId=cid)
    mu = float(np.sqrt(friction))
    plane = pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid), physicsClientId=cid)
    pb.changeDynamics(plane, -1, lateralFriction=mu, restitution=restitution, physicsClientId=cid)
    shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[half] * 3, physicsClientId=cid)
    ids = []
    for p in centres:
        b = pb.createMultiBody(mass, shape, basePosition=[float(c) for c in p], physicsClientId=cid)
        pb.changeDynamics(b, -1, lateralFriction=mu, restitution=restitution, physicsClientId=cid)
        if sleep:
            pb.changeDynamics(b, -1, activationState=pb.ACTIVATION_STATE_ENABLE_SLEEPING, physicsClientId=cid)
        ids.append(b)
    return ids


def bench_rigid_pybullet(rows: int, duration: float, contact_every: int = 1) -> RigidBenchRow:
    """The pyramid of ``rows`` rows in pybullet: DIRECT mode, a static ground plane, the same boxes,
    masses and dt, default solver settings, friction as :func:`_pybullet_boxes` combines it.  Only
    ``stepSimulation`` is timed; the contact points are counted (``getContactPoints``) every
    ``contact_every`` steps, outside the timing.  pybullet is z up: softbody's (x, y, z) is (x, z, y)."""
    import pybullet as pb

    cid = pb.connect(pb.DIRECT)
    try:
        t0 = time.perf_counter()
        start = pyramid_positions(rows)[:, [0, 2, 1]]
        ids = _pybullet_boxes(pb, cid, start, PYRAMID_EDGE / 2, PYRAMID_MASS, PYRAMID_FRICTION, PYRAMID_RESTITUTION)
        setup = time.perf_counter() - t0
        steps = int(round(duration / PYRAMID_DT))
        wall, counted, samples = 0.0, 0, 0
        for s in range(steps):
            t = time.perf_counter()
            pb.stepSimulation(physicsClientId=cid)
            wall += time.perf_counter() - t
            if s % contact_every == 0:
                counted += len(pb.getContactPoints(physicsClientId=cid))
                samples += 1
        end = np.array([pb.getBasePositionAndOrientation(b, physicsClientId=cid)[0] for b in ids])
    finally:
        pb.disconnect(cid)
    nc, ms = counted / max(samples, 1), 1e3 * wall / steps
    return RigidBenchRow("pybullet", f"pyramid {rows}", len(ids), steps, PYRAMID_DT, nc, ms,
                         1e3 * ms / nc if nc > 0 else float("nan"),
                         float(np.linalg.norm(end - start, axis=1).max()), setup)


def _rigid_line(r: RigidBenchRow) -> str:
    def g(v, fmt):
        return format(v, fmt) if np.isfinite(v) else "-"

    return (f"{r.engine:<10}{r.scene:<15}{r.bodies:>7}{r.steps:>7}{g(r.contacts_mean, '.1f'):>10}"
            f"{g(r.ms_per_step, '.3f'):>10}{g(r.us_per_contact, '.2f'):>10}{g(r.drift_max, '.4f'):>10}"
            f"{g(r.kernel_ms, '.3f'):>11}{g(r.sweeps, '.1f'):>8}{r.setup_s:>9.2f}")


#: pyramids of more rows than this run at most LARGE_DURATION s of simulated time (pybullet takes about 20 s
#: a step on a 100-row pyramid here)
LARGE_ROWS, LARGE_DURATION = 40, 0.25
#: the pyramids run awake (``[impulse] sleep = false``); those of at most LARGE_ROWS rows a second time as a scene
#: has it by default, islands of still bodies asleep, when the run is longer than the default sleep_time
#: (SLEEP_AFTER, s)
AWAKE, SLEEP = {"sleep": False}, {"sleep": True}
#: the pyramids and the tower run awake once more on the soft step (impulse.schedule = "soft_step", rigid/soft.py)
SOFT = {"sleep": False, "schedule": "soft_step"}
SLEEP_AFTER = 0.5


def run_rigid_bench(rows=(10, 20), duration: float = 1.0, arch: str = "cpu", peers: bool = True,
                    snooker: Optional[Path] = SNOOKER_SCENE, log=print, spheres: int = 0,
                    tower: float = 0.0) -> List[RigidBenchRow]:
    """softbody on pyramids of each of ``rows`` rows, a box of ``spheres`` tumbling spheres (0: none) and
    the snooker break (``duration`` s of simulated time each; LARGE_DURATION at most for pyramids of
    more than LARGE_ROWS rows), and the tower of boxes for ``tower`` s (0: none); pybullet on the same
    pyramids and tower when installed and ``peers``."""
    from ..scene import load_scene

    out: List[RigidBenchRow] = []
    pybullet = peers and have_pybullet()
    log(f"rigid bench: {duration:g} s of simulated time per scene, one process; ms/step is wall time per step "
        "after set-up and compilation")
    if peers and not pybullet:
        log("pybullet is not installed (pip install '.[peers]'): its rows are skipped")
    log(f"{'engine':<10}{'scene':<15}{'bodies':>7}{'steps':>7}{'contacts':>10}{'ms/step':>10}{'us/cont.':>10}"
        f"{'drift m':>10}{'kernel ms':>11}{'sweeps':>8}{'setup s':>9}")
    for n in rows:
        d = min(duration, LARGE_DURATION) if n > LARGE_ROWS else duration
        if d != duration:
            log(f"{'':<10}pyramid {n}: {d:g} s of simulated time (more than {LARGE_ROWS} rows)")
        here = [bench_rigid_softbody(pyramid_scene(n, d, impulse=AWAKE), f"pyramid {n}", resting=True, arch=arch),
                bench_rigid_softbody(pyramid_scene(n, d, impulse=SOFT), f"pyramid {n} soft", resting=True, arch=arch)]
        if n <= LARGE_ROWS and d > SLEEP_AFTER:  # a shorter run ends before the pyramid could sleep
            here.append(bench_rigid_softbody(pyramid_scene(n, d, impulse=SLEEP), f"pyramid {n} sleep", resting=True,
                                             arch=arch))
        peer = bench_rigid_pybullet(n, d) if pybullet else None
        for r in here + ([peer] if peer else []):
            log(_rigid_line(r))
        for a in here if peer else []:
            log(f"{'':<10}pybullet / softbody{_label(a)} at {n} rows: "
                f"{peer.ms_per_step / a.ms_per_step:.1f}x time per step, "
                f"{peer.us_per_contact / a.us_per_contact:.1f}x time per contact point")
        out += here + ([peer] if peer else [])
    if spheres:
        r = bench_rigid_softbody(spheres_scene(spheres, duration), f"{spheres} spheres", resting=False, arch=arch)
        log(_rigid_line(r))
        out.append(r)
    if tower > 0:
        out += _tower_rows(tower, arch, pybullet, log)
    if snooker is not None and Path(snooker).is_file():
        scene = load_scene(snooker, [f"simulation.duration={duration}"])
        r = bench_rigid_softbody(scene, "snooker break", resting=False, arch=arch)
        log(_rigid_line(r))
        out.append(r)
    else:
        log(f"snooker break skipped: {snooker} is not here (it is read from a checkout's examples/)")
    log("drift: max over the boxes of |x(end) - x(0)| (every box of a pyramid should rest); contacts: contact "
        "points per step (softbody's include speculative ones within impulse.margin)")
    return out


def _tower_rows(duration: float, arch: str, pybullet: bool, log) -> List[RigidBenchRow]:
    """The tower awake, awake on the soft step, and as a scene has it by default (islands of still bodies asleep),
    and in pybullet awake (its default) and with Bullet's sleeping; a line of their sideways drift at TOWER_TIMES."""
    times = _tower_times(duration)
    rows = [bench_rigid_softbody(tower_scene(duration, impulse=AWAKE), "tower awake", resting=True, arch=arch,
                                 times=times),
            bench_rigid_softbody(tower_scene(duration, impulse=SOFT), "tower soft", resting=True, arch=arch,
                                 times=times),
            bench_rigid_softbody(tower_scene(duration), "tower sleep", resting=True, arch=arch, times=times)]
    if pybullet:
        rows[2:2] = [bench_tower_pybullet(duration)]
        rows.append(bench_tower_pybullet(duration, sleep=True))
    for r in rows:
        log(_rigid_line(r))
    at = " / ".join(f"{t:g}" for t in times)
    parts = [f"{r.engine} {r.scene.split()[-1]} " + " / ".join(f"{1e3 * r.sideways[f'{t:g}']:.1f}" for t in times)
             for r in rows]
    log(f"{'':<10}tower of {TOWER_BOXES} boxes, sideways drift (mm) at {at} s: " + ", ".join(parts))
    return rows


def _label(r: RigidBenchRow) -> str:
    """" (sleep)", " (soft step)" or "" for a row of a pyramid asleep, on the soft step, or awake on the default."""
    return {"sleep": " (sleep)", "soft": " (soft step)"}.get(r.scene.split()[-1], "")


def _series(r: RigidBenchRow) -> str:
    return r.engine + _label(r)


def plot_rigid(rows: List[RigidBenchRow], path: Path) -> None:
    """ms per step (left) and microseconds per contact point per step (right) against the bodies."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, key, label in ((axes[0], "ms_per_step", "ms per step"), (axes[1], "us_per_contact",
                                                                      "microseconds per contact point per step")):
        pyramids = [r for r in rows if r.scene.startswith("pyramid")]
        for series in dict.fromkeys(_series(r) for r in pyramids):
            pts = sorted((r.bodies, getattr(r, key)) for r in pyramids if _series(r) == series)
            if pts:
                ax.loglog(*zip(*pts), "o-", label=f"{series}, pyramids")
        for r in rows:
            if not r.scene.startswith(("pyramid", "tower")):  # the tower is there for its drift
                ax.loglog([r.bodies], [getattr(r, key)], "s", label=f"{r.engine}, {r.scene}")
        ax.set_xlabel("rigid bodies")
        ax.set_ylabel(label)
        for axis in (ax.xaxis, ax.yaxis):  # plain labels at 1, 2, 5 of each decade (log minor labels overlap)
            axis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Rigid bodies (impulse path), every engine timed in one run (lower is better)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main_rigid(rows, duration: float, json_path: Optional[str], plot_path: Optional[str], arch: str = "cpu",
               peers: bool = True, spheres: int = 0, tower: float = 0.0) -> int:
    try:
        found = run_rigid_bench(rows, duration, arch=arch, peers=peers, spheres=spheres, tower=tower)
    except RuntimeError as e:
        print(f"error: {e}")
        return 1
    if json_path:
        plain = [{k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in asdict(r).items()}
                 for r in found]  # a figure that does not apply (NaN) is null
        Path(json_path).write_text(json.dumps(plain, indent=1))
    if plot_path:
        plot_rigid(found, Path(plot_path))
    return 0


def parse_rows(text: str) -> List[int]:
    """``"10,20"`` -> [10, 20]; anything else is a ValueError with a one-line message."""
    try:
        rows = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        rows = []
    if not rows or min(rows) < 1 or max(rows) > 100:
        raise ValueError(f"--rows: give pyramid rows between 1 and 100, comma separated (e.g. 10,20); got {text!r}")
    return rows
