"""Command line: ``softbody run SCENE [--out DIR] [--set key.path=value ...] [--quiet] [--render]``,
``softbody render OUT/scene.pvd [--png DIR] [--movie FILE] ...``, ``softbody info MESH|SCENE``,
``softbody validate [--out DIR] [--quick]`` and ``softbody sweep SWEEP [--out DIR] [--workers N]
[--scheduler ADDRESS] [--resume] [--no-batch] [--no-lanes] [--plot x=...,y=...,hue=...]``.

Exit codes: 0 ok, 2 bad input (one line naming file, key path and what is allowed; also a scene
the memory or the disk cannot hold, refused before it starts), 3 diverged (names time, body, node
and the likely cause), 4 the disk, a quota or the file-size limit ran out mid-run (resumable),
130 interrupted.
"""
from __future__ import annotations

import argparse
import sys
import warnings

from . import __version__


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="softbody", description="Soft-body and cloth simulation on Taichi kernels.")
    p.add_argument("--version", action="version", version=f"softbody {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scene file and write its VTK animation")
    r.add_argument("scene", help="scene file (.toml), see docs/scene-format.md")
    r.add_argument("--out", help="output folder (default out/<scene>)")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
                   help="override a scene key, e.g. simulation.dt=2e-4 or body.sheet.stiffness=500 (repeatable)")
    r.add_argument("--quiet", action="store_true", help="no progress bar or report")
    r.add_argument("--arch", choices=("cpu", "cuda", "vulkan"), default="cpu", help="Taichi back end (default cpu)")
    r.add_argument("--render", action="store_true", help="render the run afterwards: OUT/png/*.png and OUT/<scene>.mp4")
    r.add_argument("--checkpoint-every", type=float, metavar="SECONDS",
                   help="write OUT/checkpoint.npz every SECONDS of simulated time (an interrupt always writes one)")
    r.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.npz, as if never stopped")
    _budget_options(r)
    _render_options(r)

    v = sub.add_parser("render", help="render a written run (.pvd) to PNG frames and/or a movie")
    v.add_argument("pvd", help="the <scene>.pvd a run wrote")
    v.add_argument("--png", metavar="DIR", help="folder for PNG frames (default: png/ next to the .pvd, "
                                                 "unless only --movie is given)")
    v.add_argument("--movie", metavar="FILE", help="movie file, .mp4 or .gif")
    _render_options(v)

    i = sub.add_parser("info", help="what a mesh file holds and what softbody would build from it; for a scene "
                                    "(.toml), the memory and output it needs")
    i.add_argument("mesh", help="mesh file (OBJ, STL, PLY, OFF, VTK, VTU, MSH, ...) or scene file (.toml)")
    i.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
                   help="with a scene: override a scene key (repeatable)")
    i.add_argument("--stiffness", type=float, default=1000.0, help="spring stiffness k for the dt estimate (N/m, default 1000)")
    i.add_argument("--mass", type=float, default=1.0, help="total mass for the dt estimate (kg, default 1)")
    i.add_argument("--bend-stiffness", type=float, help="add bend springs with this stiffness (N/m), as a shell would")
    i.add_argument("--fill-resolution", type=int, metavar="N",
                   help='build as fill = "lattice" with N lattice nodes along the longest side')
    b = sub.add_parser("bench", help="time the shared cloth benchmark (docs/benchmark.md) against NumPy and naive Taichi; "
                                             "--rigid: rigid bodies against pybullet")
    b.add_argument("--sizes", default="32,64,128,256", help="cloth dims, comma separated (default 32,64,128,256)")
    b.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    b.add_argument("--plot", metavar="FILE", help="draw ms/frame against node count (PNG; --rigid: ms/step against bodies)")
    b.add_argument("--arch", choices=("cpu", "cuda", "vulkan"), default="cpu", help="Taichi back end (default cpu)")
    b.add_argument("--rigid", action="store_true",
                   help="time the rigid-body impulse path instead: box pyramids (--rows) and the snooker break, "
                        "beside pybullet when installed (docs/benchmark.md)")
    b.add_argument("--rows", default="10,20", help="with --rigid: pyramid rows, comma separated (default 10,20)")
    b.add_argument("--duration", type=float, default=1.0, metavar="SECONDS",
                   help="with --rigid: simulated seconds per scene (default 1)")
    b.add_argument("--no-peers", action="store_true", help="with --rigid: leave out pybullet even when installed")
    b.add_argument("--spheres", type=int, default=500, metavar="N",
                   help="with --rigid: a box of N tumbling spheres as well (default 500; 0 leaves it out)")
    b.add_argument("--tower", type=float, default=30.0, metavar="SECONDS",
                   help="with --rigid: a tower of 10 boxes for SECONDS of simulated time, its sideways drift at 20 "
                        "and 30 s beside pybullet's (default 30; 0 leaves it out)")
    b.add_argument("--contended", action="store_true", help="cloth: time the default execution against serial and "
                   "parallel (and warp where installed) beside busy processes, at each of --sizes (docs/benchmark.md, Threads)")
    b.add_argument("--busy", type=int, metavar="N", help="with --contended: competing busy processes (default: one a core)")
    b.add_argument("--peers", action="store_true",
                   help="cloth: also time warp's CPU cloth and Newton's SolverSemiImplicit in this run, where "
                        "installed (pip install 'softbody[peers]'), and print the ratios")

    c = sub.add_parser("converge", help="run a scene at settings of a key, or of keys changed together (resolution, nodes, dt), and find the "
                                         "coarsest within a tolerance of the finest (docs/materials.md)")
    c.add_argument("scene", help="scene file (.toml)")
    c.add_argument("--vary", required=True, metavar="KEY=V1,V2,...",
                   help="the key and its values, coarsest first, the reference last, e.g. body.rope.nodes=5,9,17,33; "
                        "keys joined by ';' change together, e.g. 'body.rope.nodes=5,9,17;simulation.dt=4e-4,2e-4,1e-4'")
    c.add_argument("--metric", action="append", default=[], metavar="NAME=TEXT",
                   help="a sweep metric to compare (repeatable), e.g. tip=probe.tip.y.final (docs/sweeps.md)")
    c.add_argument("--tolerance", type=float, required=True, help="largest acceptable RMS error, in the metrics' units")
    c.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
                   help="override a scene key in every run (repeatable)")
    c.add_argument("--out", help="output folder (default out/<scene>_converge)")
    c.add_argument("--workers", type=int, help="run processes at a time (default: the number of cores)")

    va = sub.add_parser("validate", help="run the oracle cases of docs/validation.md for every integrator, with charts")
    va.add_argument("--out", default="out/validate", help="folder for validation.csv/.json and the PNG charts")
    va.add_argument("--quick", action="store_true", help="fewer dt values (what the tests run)")

    _sweep_parser(sub)
    return p


def _sweep_parser(sub) -> None:
    sw = sub.add_parser("sweep", help="run a parameter sweep (docs/sweeps.md): results.csv/.parquet, charts")
    sw.add_argument("sweep", help="sweep file (.toml)")
    sw.add_argument("--out", help="output folder (default out/<sweep>)")
    sw.add_argument("--workers", type=int, help="local run processes at a time (default: the number of cores)")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask cluster, e.g. tcp://host:8786")
    sw.add_argument("--resume", action="store_true", help="keep the runs already complete in --out")
    sw.add_argument("--no-batch", dest="batch", action="store_false", help="one process a run (no batching)")
    sw.add_argument("--no-lanes", dest="lanes", action="store_false",
                    help="batches with their copies side by side, not as vector lanes (to compare the two)")
    sw.add_argument("--plot", action="append", default=[], metavar="x=COL,y=COL[,hue=COL]",
                    help="draw a chart afterwards (repeatable; also log=auto|x|y|xy|none, file=PNG, title=TEXT)")


def _budget_options(p) -> None:
    p.add_argument("--memory-limit", metavar="SIZE", help="memory the run may use, e.g. 8GB (default: what the "
                                                          "system has available when it starts)")
    p.add_argument("--max-output", metavar="SIZE", help="bytes the run may write, e.g. 50GB (default: the free "
                                                        "space of the output folder)")


def _budget_args(args):
    """(memory_limit, max_output) in bytes (None: the machine's); a bad size is a SceneError."""
    from .budget import parse_size

    return (parse_size(args.memory_limit, "--memory-limit") if args.memory_limit else None,
            parse_size(args.max_output, "--max-output") if args.max_output else None)


def _render_options(p) -> None:
    from .render import CAMERAS, MODES

    p.add_argument("--camera", default="iso", help=f"{', '.join(CAMERAS)} or a direction x,y,z towards the camera "
                                                   "(default iso; named cameras are placed relative to the up)")
    p.add_argument("--color", default="speed", metavar="ARRAY|" + "|".join(MODES),
                   help="colour soft bodies by a point array of the frames: speed (default), stretch, velocity, ...; "
                        "body: each body its own colour, with a legend; none: one colour")
    p.add_argument("--up", metavar="x|y|z|X,Y,Z", help="the direction shown upwards (default: against the run's "
                                                       "gravity, +y without gravity)")
    p.add_argument("--size", default="1280x720", help="picture size WxH in pixels (default 1280x720)")


def _render_args(args):
    """RenderOptions from the command line; a bad value is a RenderError."""
    from .render import RenderOptions, parse_camera, parse_size, parse_up

    return RenderOptions(camera=parse_camera(args.camera), color=args.color, size=parse_size(args.size),
                         up=parse_up(args.up) if args.up is not None else None)


def main(argv=None) -> int:
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse already printed its one-line usage error
        return int(e.code or 0)
    return {"run": _run, "render": _render, "info": _info, "validate": _validate, "bench": _bench, "sweep": _sweep,
            "converge": _converge}[args.command](args)


def _sweep(args) -> int:
    """Exit 0 when the sweep finished (its rows hold each run's status), 2 on a bad sweep file, 130 if stopped."""
    from .sweeps import SweepError, sweep

    try:
        df = sweep(args.sweep, out=args.out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                   plots=args.plot, progress=True, batch=args.batch,
                   lanes=args.lanes)
    except SweepError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("stopped: the table holds the runs that finished; --resume runs the rest", file=sys.stderr)
        return 130
    counts = ", ".join(f"{n} {status}" for status, n in df["status"].value_counts().items())
    print(f"{len(df)} runs ({counts}; {df.attrs['skipped']} kept from before) in {df.attrs['wall_s']:.1f} s "
          f"-> {df.attrs['out']}/results.csv", file=sys.stderr)
    return 0


def _bench(args) -> int:
    """Exit 0 when softbody's physics agrees with the NumPy reference, 1 otherwise."""
    from .bench import main as bench_main, parse_sizes

    if args.rigid:
        return _bench_rigid(args)
    try:
        sizes = parse_sizes(args.sizes)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.contended:
        from .bench import main_contended

        if args.busy is not None and args.busy < 0:
            print(f"error: --busy: give a number of processes, 0 or more; got {args.busy}", file=sys.stderr)
            return 2
        return main_contended(sizes, args.json, arch=args.arch, busy=args.busy)
    return bench_main(sizes, args.json, args.plot, arch=args.arch, peers=args.peers)


def _bench_rigid(args) -> int:
    """Exit 0 when every rigid scene ran, 1 when one did not finish (diverged), 2 for bad options."""
    from .bench import main_rigid, parse_rows

    try:
        rows = parse_rows(args.rows)
        if not args.duration > 0:
            raise ValueError(f"--duration: give a simulated time in seconds above 0; got {args.duration:g}")
        if args.spheres < 0:
            raise ValueError(f"--spheres: give a number of spheres, 0 or more; got {args.spheres}")
        if not args.tower >= 0:
            raise ValueError(f"--tower: give a simulated time in seconds, 0 or more; got {args.tower:g}")
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return main_rigid(rows, args.duration, args.json, args.plot, arch=args.arch, peers=not args.no_peers,
                      spheres=args.spheres, tower=args.tower)


def _validate(args) -> int:
    """Exit 0 when every row passes, 1 otherwise."""
    from .validate import validate

    rows = validate(args.out, quick=args.quick)
    return 0 if all(r.passed for r in rows) else 1


def _render(args) -> int:
    from pathlib import Path

    from .render import RenderError, render

    try:
        options = _render_args(args)
        png = args.png if args.png is not None or args.movie is not None else Path(args.pvd).parent / "png"
        result = render(args.pvd, png_dir=png, movie=args.movie, options=options, progress=True)
    except RenderError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    written = [str(Path(png) / "*.png")] if png is not None else []
    written += [str(result.movie)] if result.movie is not None else []
    print(f"rendered {result.frames} frames in {result.seconds:.1f} s -> {', '.join(written)}", file=sys.stderr)
    return 0


def _info(args) -> int:
    from pathlib import Path

    from .info import mesh_info, scene_info
    from .scene import SceneError

    try:
        if Path(args.mesh).suffix.lower() == ".toml":
            text = scene_info(Path(args.mesh), args.overrides)
        else:
            text = mesh_info(Path(args.mesh), stiffness=args.stiffness, mass=args.mass,
                             bend_stiffness=args.bend_stiffness, fill_resolution=args.fill_resolution)
    except SceneError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(text)
    return 0


def _run(args) -> int:
    from .scene import SceneError

    def show_warning(message, category, filename, lineno, file=None, line=None):
        print(f"warning: {message}", file=sys.stderr)

    from .render import RenderError

    try:
        options = _render_args(args) if args.render else None
        memory_limit, max_output = _budget_args(args)
        from .runner import run
        with warnings.catch_warnings():  # restores warnings.showwarning afterwards
            warnings.showwarning = show_warning
            result = run(args.scene, out=args.out, overrides=args.overrides, quiet=args.quiet, arch=args.arch,
                         render=options, checkpoint_every=args.checkpoint_every, resume=args.resume,
                         memory_limit=memory_limit, max_output=max_output)
    except (SceneError, RenderError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except MemoryError as e:
        print(f"error: {args.scene}: not enough memory for this scene ({e or 'MemoryError'}); fewer nodes "
              "(resolution, nodes) would fit", file=sys.stderr)
        return 2
    s = result.summary
    if result.status != "ok":
        print(f"{'stopped' if result.status == 'interrupted' else 'error'}: {result.message}", file=sys.stderr)
    if not args.quiet or result.status != "ok":
        print(run_report(s), file=sys.stderr)
    if args.render and not args.quiet:
        rendered = render_report(s)
        if rendered:
            print(rendered, file=sys.stderr)
    from .runner import EXIT
    return EXIT[result.status]


def run_report(s: dict) -> str:
    """The one-line report of a run's ``summary``: soft-body figures (nodes, springs, node-steps/s,
    penetration) when it has soft nodes, rigid ones (bodies, joints, contacts per step) when it has
    rigid bodies, both for a mixed scene."""
    soft, rigid = s.get("nodes", 0) > 0, s.get("rigid_bodies", 0) > 0
    parts = []
    if soft or not rigid:
        parts.append(f"{s['nodes']} nodes, {s['springs']} springs")
    if rigid:
        n, j = s["rigid_bodies"], s.get("rigid_joints", 0)
        joints = f", {j} joint{'s' * (j != 1)}" if j else ""
        # the impulse path's contact points (rigid bodies with each other and with colliders); a soft body's
        # penalty contacts with a rigid one are not among them (its nodes' penetration is in the soft figures)
        parts.append(f"{n} rigid bod{'ies' if n != 1 else 'y'}{joints} ({s['rigid_contacts_mean']:.3g} rigid contacts "
                     f"per step, at most {s['rigid_contacts_max']})")
    text = (f"{s['scene']}: {s['status']}, {s['frames']} frames, {s['steps']} steps of dt = {s['dt']:.4g} s, "
            f"{', '.join(parts)}; setup {s['setup_s']:.2f} s{_setup_detail(s)}, run {s['sim_wall_s']:.2f} s")
    if "write_s" in s:
        text += f", writing {s['write_s']:.2f} s"
    if soft or not rigid:
        text += f" ({s['node_steps_per_s']:.3g} node-steps/s); max penetration {s['max_penetration']:.3g} m"
    return f"{text} -> {s['pvd']}"


def _setup_detail(s: dict) -> str:
    """What the set-up's kernels did, for the report line: " (compiled 12 kernels in 8.1 s)", or the cache load."""
    if s.get("kernels_compiled"):
        return f" (compiled {s['kernels_compiled']} kernels in {s['compile_s']:.2f} s)"
    if s.get("kernels_loaded"):
        return f" (kernels from the cache {s['cache_load_s']:.2f} s)"
    return ""


def render_report(s: dict) -> str:
    """Where ``softbody run --render`` put the pictures (``OUT/png/<scene>_*.png``, ``OUT/<scene>.mp4``),
    or "" when nothing was rendered."""
    from pathlib import Path

    stem = Path(s["pvd"]).stem
    png_dir, movie = Path(s["out_dir"]) / "png", Path(s["out_dir"]) / f"{stem}.mp4"
    if not png_dir.is_dir():
        return ""
    return f"rendered: pictures {png_dir / (stem + '_*.png')}, movie {movie}"


def _converge(args) -> int:
    from .sweeps.converge import converge, report
    from .sweeps.spec import SweepError

    try:
        metrics = {}
        for item in args.metric:
            name, sep, text = item.partition("=")
            if not sep or not name or not text:
                raise SweepError(f"--metric {item!r}: expected NAME=TEXT, e.g. tip=probe.tip.y.final")
            metrics[name] = text
        result = converge(args.scene, args.vary, metrics, args.tolerance, out=args.out, overrides=args.overrides,
                          workers=args.workers, progress=True)
    except SweepError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(report(result, args.vary.partition("=")[0]))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
