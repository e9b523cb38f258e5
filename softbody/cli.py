"""Command line: ``softbody run SCENE [--out DIR] [--set key.path=value ...] [--quiet]``.

Exit codes: 0 ok, 2 bad input (one line naming file, key path and what is allowed),
3 diverged (names time, body, node and the likely cause), 130 interrupted.
"""
from __future__ import annotations

import argparse
import sys
import warnings


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="softbody", description="Soft-body and cloth simulation on Taichi kernels.")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scene file and write its VTK animation")
    r.add_argument("scene", help="scene file (.toml), see docs/scene-format.md")
    r.add_argument("--out", help="output folder (default out/<scene>)")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
                   help="override a scene key, e.g. simulation.dt=2e-4 or body.sheet.stiffness=500 (repeatable)")
    r.add_argument("--quiet", action="store_true", help="no progress bar or report")
    r.add_argument("--arch", choices=("cpu", "cuda", "vulkan"), default="cpu", help="Taichi back end (default cpu)")
    return p






def main(argv=None) -> int:
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse already printed its one-line usage error
        return int(e.code or 0)
    if args.command == "run":
        return _run(args)
    return 2  # pragma: no cover


def _run(args) -> int:
    from .scene import SceneError

    def show_warning(message, category, filename, lineno, file=None, line=None):
        print(f"warning: {message}", file=sys.stderr)

    warnings.showwarning = show_warning
    try:
        from .runner import run
        result = run(args.scene, out=args.out, overrides=args.overrides, quiet=args.quiet, arch=args.arch)
    except SceneError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    s = result.summary
    if result.status != "ok":
        print(f"{'error' if result.status == 'diverged' else 'stopped'}: {result.message}", file=sys.stderr)
    if not args.quiet or result.status != "ok":
        print(f"{s['scene']}: {s['status']}, {s['frames']} frames, {s['steps']} steps of dt = {s['dt']:.4g} s, "
              f"{s['nodes']} nodes, {s['springs']} springs; setup {s['setup_s']:.2f} s, "
              f"run {s['sim_wall_s']:.2f} s ({s['node_steps_per_s']:.3g} node-steps/s); "
              f"max penetration {s['max_penetration']:.3g} m -> {s['pvd']}", file=sys.stderr)
    from .runner import EXIT
    return EXIT[result.status]


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
