"""``softbody info MESH``: what a mesh file holds and what a ``mesh`` body built from it would be.

The body is built through the same scene path as a run (a one-body scene, no colliders), so
the node and spring counts and the dt estimate are those a run would use.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from .builders import SPRING_KINDS
from .builders.meshfile import load_mesh
from .scene import SimulationSpec, parse_scene


def mesh_info(path: Path, stiffness: float = 1000.0, mass: float = 1.0, bend_stiffness: Optional[float] = None,
              fill_resolution: Optional[int] = None) -> str:
    """A report on mesh file ``path`` (several lines); a bad file or option is a SceneError.

    Examples
    --------
    >>> from softbody.info import mesh_info
    >>> print(mesh_info(Path("meshes/icosphere.stl")).splitlines()[0])
    meshes/icosphere.stl (read by meshio)
    """
    from .integrators import get
    from .model import Model
    from .stability import estimate

    mesh = load_mesh(path)
    r = mesh.report
    body = {"type": "mesh", "name": path.stem, "file": str(path.resolve()), "stiffness": stiffness, "mass": mass}
    if bend_stiffness is not None:
        body["bend_stiffness"] = bend_stiffness
    if fill_resolution is not None:
        body.update(fill="lattice", resolution=fill_resolution)
    scene = parse_scene({"simulation": {"duration": 1.0}, "body": [body]}, source="softbody info")
    model = Model.from_scene(scene)
    arrays = model.bodies[0]
    lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
    kinds = np.bincount(arrays.spring_kind, minlength=len(SPRING_KINDS))
    springs = ", ".join(f"{SPRING_KINDS[k]} {n}" for k, n in enumerate(kinds) if n)
    limit = estimate(model, get(model.settings.integrator).omega_h_limit)
    safety = SimulationSpec.model_fields["dt_safety"].default
    counts = lambda d: ", ".join(f"{t} {n}" for t, n in d.items() if n) or "none"  # noqa: E731
    closed = "closed" if mesh.kind == "shell" and not r.boundary_edges and not r.non_manifold_edges else "open"
    lines = [
        f"{path} (read by {r.reader})",
        f"  file:       {r.points_read} points; cells: {counts(r.cells_read)}",
        f"  cleaning:   {r.welded} duplicate vertices welded, {r.unused} unused dropped, "
        f"degenerate cells: {counts(r.degenerate)}, ignored cells: {counts(r.ignored)}",
    ]
    if mesh.kind == "shell":
        lines.append(f"  surface:    {r.boundary_edges} boundary edges, {r.non_manifold_edges} non-manifold edges ({closed})")
    lines += [
        f"  bounds:     [{lo[0]:.4g}, {lo[1]:.4g}, {lo[2]:.4g}] .. [{hi[0]:.4g}, {hi[1]:.4g}, {hi[2]:.4g}] m "
        f"(size {' x '.join(f'{e:.4g}' for e in hi - lo)})",
        f"builds a {mesh.kind}" + (f" filled with a lattice ({fill_resolution} nodes along the longest side)"
                                   if fill_resolution else "") + ":",
        f"  nodes:      {arrays.n_nodes}" + (f" ({len(mesh.points)} surface + {arrays.n_nodes - len(mesh.points)} lattice)"
                                             if fill_resolution else ""),
        f"  springs:    {arrays.n_springs} ({springs})",
        f"  dt:         {safety * limit.dt_limit:.3g} s suggested ({safety:g} x the stability limit "
        f"{limit.dt_limit:.3g} s at k = {stiffness:g} N/m, mass {mass:g} kg, no colliders)",
    ]
    return "\n".join(lines)


def scene_info(path: Path, overrides=()) -> str:
    """``softbody info SCENE``: the memory the scene needs (by part, against what is available now) and,
    where it fits, the bytes its run writes (several lines); a bad scene is a SceneError."""
    from . import budget
    from .scene import load_scene

    spec = load_scene(path, overrides)
    est = budget.memory_estimate(spec)
    have = budget.available_memory()
    lines = [f"{path}: needs about {budget.size_text(est.total)} of memory"
             + (f", {budget.size_text(have)} available" if have is not None else "")
             + f" (estimate, within 25 % of the peak; docs/bad-input.md)"]
    lines += [f"  {name + ':':<28}{budget.size_text(size)}" for name, size in est.parts.items() if size > 0]
    if have is not None and est.total > have:
        lines.append("output: not estimated (the scene does not fit in memory)")
        return "\n".join(lines)
    out = _output(spec)
    lines.append(f"output: about {budget.size_text(out.total)} ({out.frames} frames of "
                 f"{budget.size_text(out.frame_bytes)})")
    series = {k: v for k, v in out.per_frame.items() if not k.startswith("rigid ")}
    rigid = [v for k, v in out.per_frame.items() if k.startswith("rigid ")]
    if rigid:
        series[f"rigid bodies ({len(rigid)})"] = sum(rigid)
    lines += [f"  {name + ':':<28}{budget.size_text(size)} a frame" for name, size in series.items()]
    return "\n".join(lines)


def _output(spec):
    """The output estimate of a scene's run: its model and timing, as the run plans them (no Taichi fields)."""
    from . import budget
    from .model import Model
    from .simulation import planned_timing

    model = Model.from_scene(spec)
    return budget.output_estimate(model, planned_timing(model))
