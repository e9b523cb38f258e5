"""Resource budgets: the memory a scene needs and the bytes a run writes, known before it starts.

:func:`memory_estimate` reads the :class:`~softbody.scene.SceneSpec` alone (a mesh body's file
is read for its counts; no node, spring or field array is built) and counts what the run will
hold: nodes, springs, output cells, the integrator's state slots and CG vectors, the node-contact
grid, a mesh collider's distance grid, rigid bodies and their candidate pairs, plus the process
itself (Python, NumPy, the Taichi runtime) and the memory LLVM takes while it compiles the
scene's kernels.  The bytes per element are those of the arrays the build, the model, the
Taichi fields (what ``softbody bench`` reports as bytes per node) and the frame writer hold at
the peak, calibrated against the peak resident memory of ``softbody run`` (docs/bad-input.md
gives the error).  :func:`check_memory` refuses a scene whose estimate exceeds the memory
available (``MemAvailable`` of ``/proc/meminfo``) or ``--memory-limit``.

:func:`output_estimate` reads the :class:`~softbody.model.Model` and the run's timing: frames x
bytes per frame of every written series (each body's ``.vtu``, moving colliders, rigid bodies,
the CSV rows), against the free space of the output folder or ``--max-output``.
"""
from __future__ import annotations

import math
import os
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Optional, Tuple

import numpy as np

from .errors import SceneError
from .rows import bucket

MB = 1e6

# --------------------------------------------------------------------------- calibrated costs
# Fitted to the peak resident memory of `softbody run` (fresh kernel cache, 2 frames) on cloths of
# 100^2 to 600^2 nodes, blocks of 20^3 to 60^3, a 200 000-node rope, two self-colliding cloths of
# 150^2 and 300^2, a filled mesh and mesh colliders of 100 and 200 cells (docs/bad-input.md).
#: the process before any scene array: Python, NumPy, pydantic, meshio and the Taichi runtime (bytes)
PROCESS_BYTES = 148 * MB
#: what compiling the kernels adds at the peak: soft bodies, and the extra of node contact, RK4, implicit Euler;
#: and of rigid bodies, with the extra of the box and capsule pair tests.  Since Taichi's cfg_optimization is
#: off (runtime.COMPILE_OPTIONS) a first run peaks 20 to 65 MB above the next one, whose kernels come from the
#: cache (every example measured both ways: docs/bad-input.md), so each figure sits between the two: the
#: estimate is within 25 % of both peaks.  (With cfg_optimization on, box_stack peaked at 1341 MB and
#: newtons_cradle at 529 MB.)
COMPILE_SOFT, COMPILE_NODE_CONTACT, COMPILE_RK4, COMPILE_IMPLICIT = 10 * MB, 43 * MB, 20 * MB, 12 * MB
COMPILE_RIGID, COMPILE_RIGID_BOXES = 50 * MB, 27 * MB
#: a cloth on vector lanes (integrators/gridlanes.py): compiling its kernels, and its fields (at least 16,384
#: elements of 480 B; gridlanes.MIN_ROWS).  Measured: cloth_on_sphere at 40^2 peaked 228 MB compiling and 172 MB
#: cached (162 MB estimated without them), at 300^2 463 and 407 MB (353 MB; 507 and 436 while the frame writer
#: held three copies of a frame: io/vtu.py)
COMPILE_LANES, LANE_ELEMENT_BYTES, LANE_MIN_ELEMENTS = 40 * MB, 480.0, 1 << 14
#: bytes per node with the two state slots of the double buffer (build, model, fields, frame writer)
NODE_BYTES = 443.0
#: bytes per further state slot or scratch vector a node (RK4's stages, Verlet's acceleration)
SLOT_BYTES = 28.0
#: implicit Euler's CG vectors (6 vectors and a 3 x 3 matrix a node)
CG_BYTES = 108.0
#: bytes per spring (pairs, stiffness, damping, rest length, CSR adjacency, the sort behind it, fields); 212 in
#: the fit of 28 runs, raised when the compile share fell and a 300^2 cloth (538 000 springs) then peaked 423 MB
#: compiling and 401 MB cached against 327 MB estimated (a 300^2 tearing sheet: 474 and 420 against 375;
#: 462 and 411 against 392 since)
SPRING_BYTES = 260.0
#: bytes per output cell vertex (connectivity as int64 in the model and the writer)
CELL_VERTEX_BYTES = 29.0
#: f64 fields: the share of the bytes above that grows (the float fields and downloads double)
F64_FACTOR = 1.22
#: bytes per node of the node-contact grid (self_collision, body_contact)
CONTACT_NODE_BYTES = 20.0
#: bytes per point of a mesh collider's distance grid of 10^6 points (distance, nearest triangle, signs,
#: field), growing as points^0.12 (measured: 360 B a point at 0.95 M points, 454 at 6.8 M)
SDF_POINT_BYTES, SDF_GROWTH = 362.0, 0.12
#: bytes per face of a body under air or pressure (faces, loads, the node-to-face table; measured: a 424^2
#: flag, 357 858 faces, peaked 59 MB above the same flag without air) and per spring of a scene whose
#: springs can tear or yield (the damage table; measured: a 50^3 box with yield_strain, 1.56 M springs,
#: 150 MB above it without; a 424^2 sheet that tears, 1.07 M springs, 113 MB)
FACE_BYTES, DAMAGE_SPRING_BYTES = 165.0, 100.0
#: bytes of the Taichi fields a padding row of the node and of the spring fields holds (kernels/fields.py, "Bucketed
#: fields"): Fields.nbytes of the benchmark cloth, 376 B a node at its 1024 nodes and 5826 springs and 1004 at
#: 2048 and 16384 rows, gives 66 B a node row and 55 a spring row; the contact grid adds 176 B a node row
PAD_NODE_BYTES, PAD_SPRING_BYTES = 242.0, 55.0
#: bytes per rigid body and per candidate pair of the rigid broad phase
RIGID_BODY_BYTES, RIGID_PAIR_BYTES = 4000.0, 200.0


class BudgetError(SceneError):
    """A run refused before it starts: the memory or the output it needs is not there (exit 2)."""


class OutputWarning(UserWarning):
    """A run that will write more than :data:`LOUD_OUTPUT` bytes, said before it starts."""


@dataclass
class MemoryEstimate:
    """Bytes a scene needs at its peak, by part, and the key that drives the size."""

    parts: Dict[str, float]
    #: the scene key (``body.sheet.resolution``) and its value as text, of the largest part
    key: str
    value: str

    @property
    def total(self) -> float:
        return sum(self.parts.values())


@dataclass
class _Item:
    """One body's (or collider's, or the rigid bodies') counts and the key that sets them."""

    key: str
    value: str
    nodes: int = 0
    springs: int = 0
    cell_vertices: int = 0
    faces: int = 0  # surface triangles under air or pressure
    grid_points: int = 0
    extra: float = 0.0  # bytes that follow no count above (a filled mesh's distance matrix)
    contact: bool = False


def memory_estimate(spec) -> MemoryEstimate:
    """The :class:`MemoryEstimate` of a scene, from its spec (a mesh body's file is read for its counts)."""
    sim = spec.simulation
    items = [_body_item(spec, k, b) for k, b in enumerate(spec.body)]
    items += [_Item(f"collider.{c.name}.resolution", str(c.resolution), grid_points=_sdf_points(spec, c))
              for c in spec.collider if c.shape == "mesh"]
    if spec.rigid:
        n = len(spec.rigid)
        pairs = n * (n - 1) // 2 + n * len(spec.collider)
        items.append(_Item("rigid", f"{n} bodies", extra=RIGID_BODY_BYTES * n + RIGID_PAIR_BYTES * pairs))
    wide = F64_FACTOR if sim.precision == "f64" else 1.0
    damage = any(_damaged(b) for b in spec.body)  # then every spring of the scene carries the damage table
    for item, b in zip(items, spec.body):
        item.contact = bool(b.self_collision or sim.body_contact)
        if damage:
            item.extra += DAMAGE_SPRING_BYTES * wide * item.springs
    vectors = {"verlet": 2, "rk4": 4}.get(sim.integrator, 0)  # state slots beyond 2, and scratch vectors
    per_node = NODE_BYTES + SLOT_BYTES * vectors + (CG_BYTES if sim.integrator == "implicit_euler" else 0.0)
    sizes = []
    for it in items:
        sizes.append(wide * (per_node * it.nodes + (CONTACT_NODE_BYTES * it.nodes if it.contact else 0.0)
                             + SPRING_BYTES * it.springs + CELL_VERTEX_BYTES * it.cell_vertices
                             + FACE_BYTES * it.faces)
                     + SDF_POINT_BYTES * it.grid_points * (it.grid_points / 1e6) ** SDF_GROWTH + it.extra)
    _add_padding(items, sizes, wide)
    parts = {"process": PROCESS_BYTES, "compile": _compile_bytes(spec)}
    lanes = _lane_elements(spec)
    if lanes:
        parts["compile"] += COMPILE_LANES
        parts["lanes"] = wide * LANE_ELEMENT_BYTES * max(lanes, LANE_MIN_ELEMENTS)
    for it, size in zip(items, sizes):
        parts[it.key] = parts.get(it.key, 0.0) + size
    big = max(range(len(items)), key=sizes.__getitem__) if items else None
    key, value = (items[big].key, items[big].value) if big is not None else ("scene", "")
    return MemoryEstimate(parts=parts, key=key, value=value)


def _add_padding(items, sizes: list, wide: float) -> None:
    """Add to ``sizes`` the Taichi fields' rows beyond the scene's nodes and springs (a bucket's,
    :func:`softbody.rows.bucket`), shared out among the items by their nodes and springs."""
    n, s = sum(it.nodes for it in items), sum(it.springs for it in items)
    more_n = (bucket(n) - n) / n if n else 0.0
    more_s = (bucket(s) - s) / s if s else 0.0
    for k, it in enumerate(items):
        sizes[k] += wide * (PAD_NODE_BYTES * it.nodes * more_n + PAD_SPRING_BYTES * it.springs * more_s)


def _damaged(b) -> bool:
    """Whether any spring family of body ``b`` can tear or yield (then every spring carries the damage table)."""
    sets = [b] + [getattr(b, k, None) for k in ("shear", "bend")]
    return any(x is not None and (x.tear_strain is not None or x.yield_strain is not None) for x in sets)


def _loaded(b) -> bool:
    return getattr(b, "air", None) is not None or getattr(b, "pressure", None) is not None


def _lane_elements(spec) -> int:
    """The lane elements of a scene whose cloth runs on vector lanes (integrators/gridlanes.py decides from the
    model; this is its test as far as the scene tells: one cloth, symplectic Euler, at least 16 rows, no material,
    only still penalty planes and spheres, nothing else that takes the CSR path), else 0."""
    sim = spec.simulation
    if (len(spec.body) != 1 or spec.body[0].type != "cloth" or sim.integrator != "symplectic_euler" or spec.rigid
            or spec.joint or sim.body_contact):
        return 0
    b = spec.body[0]
    still = all(c.shape in ("plane", "sphere") and c.response == "penalty" and not c.moving for c in spec.collider)
    nx, ny = (int(r) for r in b.resolution)
    if not still or b.material is not None or b.self_collision or _damaged(b) or _loaded(b) or ny < 16:
        return 0
    hb = -(-ny // (8 if sim.precision == "f32" else 4))
    return (hb + 4) * (nx + 4)


def _compile_bytes(spec) -> float:
    total = COMPILE_SOFT if spec.body else 0.0
    if spec.body:
        total += {"rk4": COMPILE_RK4, "implicit_euler": COMPILE_IMPLICIT}.get(spec.simulation.integrator, 0.0)
    if any(b.self_collision for b in spec.body) or (spec.simulation.body_contact and spec.body):
        total += COMPILE_NODE_CONTACT
    if spec.rigid:
        total += COMPILE_RIGID
        if sum(r.shape != "sphere" for r in spec.rigid) >= 2:  # the box and capsule pair tests
            total += COMPILE_RIGID_BOXES
    return total


def _grid_springs(res) -> Tuple[int, int]:
    """(axis springs, diagonal springs) of a lattice of ``res`` nodes a side (2 or 3 sides)."""
    res = list(res) + [1] * (3 - len(res))
    axis = sum(math.prod(n - (a == k) for k, n in enumerate(res)) for a in range(3))
    diagonal = 0
    for d in ((1, 1, 0), (1, -1, 0), (1, 0, 1), (1, 0, -1), (0, 1, 1), (0, 1, -1),
              (1, 1, 1), (1, 1, -1), (1, -1, 1), (1, -1, -1)):
        diagonal += math.prod(max(n - abs(c), 0) for n, c in zip(res, d))
    return axis, diagonal


def _body_item(spec, k: int, b) -> _Item:
    key = f"body.{b.name}"
    if b.type == "cloth":
        nx, ny = b.resolution
        axis, diagonal = _grid_springs([nx, ny])
        bend = max(nx - 2, 0) * ny + nx * max(ny - 2, 0) if b.bend is not None else 0
        springs = axis + (diagonal if b.shear is not None or b.material is not None else 0) + bend
        faces = 2 * (nx - 1) * (ny - 1)
        return _Item(f"{key}.resolution", f"[{nx}, {ny}]", nx * ny, springs, 3 * faces,
                     faces=faces if _loaded(b) else 0)
    if b.type == "block":
        axis, diagonal = _grid_springs(b.resolution)
        cells = math.prod(n - 1 for n in b.resolution)
        return _Item(f"{key}.resolution", "[" + ", ".join(map(str, b.resolution)) + "]", math.prod(b.resolution),
                     axis + diagonal, 8 * cells)
    if b.type == "rope":
        return _Item(f"{key}.nodes", str(b.nodes), b.nodes, b.nodes - 1, 2 * (b.nodes - 1))
    if b.type == "points":
        return _Item(f"{key}.positions", f"{len(b.positions)} points", len(b.positions), len(b.springs),
                     2 * len(b.springs))
    return _mesh_item(spec, k, b, key)


def _mesh_item(spec, k: int, b, key: str) -> _Item:
    """A mesh body's counts from its file: surface or volume nodes, edges, and a lattice's bound."""
    from .builders.mesh import mesh_springs, transform
    from .builders.meshfile import MeshError, load_mesh

    path = Path(b.file) if Path(b.file).is_absolute() else spec.base_dir / b.file
    try:
        mesh = load_mesh(path)
    except MeshError as e:
        raise spec.error(f"body[{k}].file", str(e)) from None
    surface = len(mesh.points)
    springs = sum(len(p) for p in mesh_springs(mesh, bend=b.bend_stiffness is not None).values())
    vertices = sum(c.size for c in mesh.cells.values())
    if b.fill is None:
        return _Item(f"{key}.file", str(b.file), surface, springs, vertices,
                     faces=len(mesh.triangles()) if _loaded(b) else 0)
    x = transform(mesh.points, b.scale, b.rotate, b.translate)
    extent = x.max(axis=0) - x.min(axis=0)
    h = float(extent.max()) / (b.resolution - 1)
    res = [int(math.floor(e / h + 1e-9)) + 1 for e in extent]
    lattice = math.prod(res)
    tri = x[mesh.triangles()]
    volume = abs(float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum())) / 6.0
    inside = min(lattice, int(volume / h ** 3))  # the lattice nodes within the closed surface
    axis, diagonal = _grid_springs(res)
    share = inside / max(lattice, 1)
    # the springs are first built over the whole box; then the distance from every surface node to every
    # inside node, to tie each surface node to its 4 nearest (NumPy reuses the difference's temporary)
    extra = 28.0 * surface * inside + 48.0 * lattice + 32.0 * (axis + diagonal)
    return _Item(f"{key}.resolution", str(b.resolution), surface + inside,
                 springs + int(share * (axis + diagonal)) + 4 * surface, vertices, extra=extra)


def _sdf_points(spec, c) -> int:
    """Points of a mesh collider's distance grid (as :func:`softbody.mesh_sdf.build_grid` lays it out)."""
    from .builders.mesh import transform
    from .builders.meshfile import MeshError, load_mesh

    path = Path(c.file) if Path(c.file).is_absolute() else spec.base_dir / c.file
    try:
        x = transform(load_mesh(path).points, c.scale, c.rotate, c.translate)
    except MeshError:
        return (c.resolution + 8) ** 3  # the build says what is wrong with the file
    extent = x.max(axis=0) - x.min(axis=0)
    h = float(extent.max()) / c.resolution
    margin = c.margin if c.margin is not None else 3 * h + max((b.radius for b in spec.body), default=0.0)
    pad = max(1, math.ceil(margin / h))
    return math.prod(math.ceil(e / h - 1e-9) + 2 * pad + 1 for e in extent)


# --------------------------------------------------------------------------- memory on this machine
def available_memory() -> Optional[float]:
    """Bytes the system can give a new process now (``MemAvailable``), or None where unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(spec, limit: Optional[float] = None) -> MemoryEstimate:
    """The scene's estimate; a :class:`BudgetError` when it exceeds ``limit`` (bytes; default: available now)."""
    est = memory_estimate(spec)
    have = limit if limit is not None else available_memory()
    if have is not None and est.total > have:
        where = "allowed by --memory-limit" if limit is not None else "available"
        what = (f"{est.key} = {est.value}" if "." in est.key else f"{est.key}: {est.value}") if est.value else est.key
        fewer = {"resolution": "a smaller resolution", "nodes": "fewer nodes", "positions": "fewer points",
                 "file": "a coarser mesh", "rigid": "fewer rigid bodies"}.get(est.key.rsplit(".", 1)[-1])
        hint = f"{fewer} would fit (or raise the limit with --memory-limit)" if fewer else "raise it with --memory-limit"
        raise BudgetError(f"{spec.source}: {what} needs about {size_text(est.total)}, {size_text(have)} {where}; "
                          f"{hint}")
    return est


# --------------------------------------------------------------------------- sizes as text
_UNITS = {"": 1, "b": 1, "k": 1e3, "kb": 1e3, "m": 1e6, "mb": 1e6, "g": 1e9, "gb": 1e9, "t": 1e12, "tb": 1e12,
          "kib": 2 ** 10, "mib": 2 ** 20, "gib": 2 ** 30, "tib": 2 ** 40}


def parse_size(text: str, option: str) -> float:
    """Bytes of ``text`` such as ``"8GB"``, ``"500 MB"``, ``"2GiB"`` or ``"1e9"``; a bad one is a SceneError."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([a-zA-Z]*)\s*", str(text))
    unit = m.group(2).lower() if m else None
    if m is None or unit not in _UNITS or not float(m.group(1)) > 0:
        raise SceneError(f"{option}: expected a size such as 8GB, 500MB or 2GiB, got {text!r}")
    return float(m.group(1)) * _UNITS[unit]


def size_text(n: float) -> str:
    """Bytes as a short decimal text: ``150 GB``, ``23 GB``, ``1.5 GB``, ``320 MB``."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            v = n / scale
            return f"{v:.2g} {unit}" if v < 10 else f"{v:.0f} {unit}"
    return f"{n:.0f} B"


# --------------------------------------------------------------------------- output
#: meshio's binary .vtu is base64 text: 4 bytes for every 3; plus the XML of the file and of each array
BASE64, VTU_FILE, VTU_ARRAY = 4.0 / 3.0, 300.0, 100.0
#: characters of one row of probes.csv, energy.csv and rigids.csv at most (%.17g and %.9g numbers; a zero
#: is one character, so tables of bodies at rest come out shorter)
PROBE_ROW, ENERGY_ROW, RIGID_ROW = 200.0, 110.0, 300.0
#: above this a run says before it starts how much it will write
LOUD_OUTPUT = 1e9


def vtu_bytes(points: int, cells: Dict[str, Tuple[int, int]], point_components=()) -> float:
    """Bytes of one .vtu meshio writes: ``points`` float64 points, ``cells`` kind -> (count, vertices a cell)
    as int64 connectivity, offsets and types, and float64 point data of ``point_components`` each."""
    raw = 8.0 * points * (3 + sum(point_components))
    raw += sum(count * (8.0 * verts + 16.0) for count, verts in cells.values())
    return BASE64 * raw + VTU_FILE + VTU_ARRAY * (1 + 3 * len(cells) + len(point_components))


@dataclass
class OutputEstimate:
    """Bytes a run will write: frames, bytes a frame by series, and the rest (tables, checkpoint)."""

    frames: int
    per_frame: Dict[str, float] = field(default_factory=dict)
    fixed: float = 0.0

    @property
    def frame_bytes(self) -> float:
        return sum(self.per_frame.values())

    @property
    def total(self) -> float:
        return self.frames * self.frame_bytes + self.fixed


def output_estimate(model, timing, frames_done: int = 0, checkpoint: bool = False) -> OutputEstimate:
    """What the run of ``model`` with ``timing`` (:class:`~softbody.simulation.Timing`) will write from
    frame ``frames_done`` on; ``checkpoint``: it writes checkpoints too (one kept, two while replacing)."""
    from .colliders import surface

    per = {}
    for body in model.bodies:
        cells = {kind: (len(c), c.shape[1]) for kind, c in body.cells.items()}
        arrays = (3, 1, 1) if model.colliders else (3, 1)  # velocity, stretch and, beside colliders, penetration
        per[f"body {body.name}"] = vtu_bytes(body.n_nodes, cells, point_components=arrays)
    for c in model.colliders:
        if c.moving:
            pts, tris = surface(c, 1.0)
            per[f"collider {c.name}"] = vtu_bytes(len(pts), {"triangle": (len(tris), 3)})
    for b in model.rigid_bodies:
        pts, tris = surface(b, 0.0)
        per[f"rigid {b.name}"] = vtu_bytes(len(pts), {"triangle": (len(tris), 3)})
    samples = timing.steps_per_frame / timing.probe_every  # probe and rigid rows a frame
    per["tables"] = ENERGY_ROW + samples * (PROBE_ROW * len(model.probe_names) + RIGID_ROW * len(model.rigid_bodies))
    per["pvd"] = 120.0 * (len(per) - 1)  # the .pvd lists every part of every frame
    frames = max(timing.n_frames - frames_done, 0)
    snapshot = 65536.0 + 64.0 * model.n_nodes  # a checkpoint: x and v of every slot, the carried fields
    fixed = snapshot * (3 if checkpoint else 1)  # the room kept for one; with checkpoints, one kept and one replacing it
    return OutputEstimate(frames=frames, per_frame=per, fixed=fixed)


def check_output(out_dir: Path, est: OutputEstimate, settings, limit: Optional[float] = None) -> Optional[str]:
    """Refuse (:class:`BudgetError`) a run whose output exceeds ``limit`` (bytes; default: the free space of
    ``out_dir``, or of its nearest existing parent); returns a note for a run that writes more than 1 GB."""
    have = limit if limit is not None else _free_space(Path(out_dir))
    total = est.total
    if have is not None and total > have:
        fit = max(int((have - est.fixed) // max(est.frame_bytes, 1.0)) - 1, 0)  # frames after frame 0
        duration, rate = settings.duration, settings.frame_rate
        where = "allowed by --max-output" if limit is not None else f"free in {_existing(Path(out_dir))}"
        hint = (f"simulation.frame_rate = {_down(fit / duration)} or simulation.duration = {_down(fit / rate)} "
                f"would fit" if fit > 0 else "not even one frame fits: free some space")
        raise BudgetError(f"{out_dir}: the run would write about {size_text(total)} ({est.frames} frames of "
                          f"{size_text(est.frame_bytes)}), {size_text(have)} {where}; {hint} "
                          "(or allow it with --max-output SIZE)")
    if total > LOUD_OUTPUT:
        return f"this run will write about {size_text(total)} ({est.frames} frames of {size_text(est.frame_bytes)}) to {out_dir}"
    return None


def _down(x: float) -> str:
    """``x`` rounded down to 2 significant digits, as text."""
    if x <= 0:
        return "0"
    scale = 10 ** (math.floor(math.log10(x)) - 1)
    return f"{math.floor(x / scale) * scale:.4g}"


def _existing(path: Path) -> Path:
    path = path.absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def _free_space(path: Path) -> Optional[float]:
    try:
        return float(shutil.disk_usage(_existing(path)).free)
    except OSError:
        return None


# --------------------------------------------------------------------------- running out mid-run
def is_full(e: BaseException) -> bool:
    """True for the errors of a full disk (ENOSPC), a quota (EDQUOT) and a file-size limit (EFBIG)."""
    import errno

    return isinstance(e, OSError) and e.errno in {errno.ENOSPC, errno.EFBIG, getattr(errno, "EDQUOT", -1)}


def ignore_file_size_signal() -> None:
    """Make a write past the file-size limit (``ulimit -f``) fail with EFBIG instead of killing the process."""
    import signal

    if hasattr(signal, "SIGXFSZ"):
        try:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        except ValueError:  # not the main thread
            pass



class Reserve:
    """Room kept on the disk for the checkpoint a full disk needs: a file of ``size`` bytes at ``path``,
    given back (deleted) by :meth:`release` just before that checkpoint is written, and at the end.

    Where even the reserve does not fit (or a file-size limit forbids it), there is none."""

    def __init__(self, path: Path, size: int):
        self.path = Path(path)
        try:
            with open(self.path, "wb") as fh:
                block = bytes(1 << 20)
                for start in range(0, size, len(block)):
                    fh.write(block[: min(len(block), size - start)])
        except OSError:
            self.release()

    def release(self) -> None:
        try:
            self.path.unlink(missing_ok=True)
        except OSError:
            pass
