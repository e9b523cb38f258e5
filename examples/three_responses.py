"""Run examples/three_responses.toml under the penalty, impulse and projection responses and chart them.

Usage: ``python examples/three_responses.py [--dt DT] [--beta BETA] [--png FILE | --update-docs]``;
writes the chart to ``out/three_responses/three_responses.png`` (``--png FILE`` elsewhere;
``--update-docs`` overwrites the tracked ``docs/img/three_responses.png`` the README shows) and
prints, per method, the lowest point of the cube's bottom corner (its deepest penetration), the
peak of its first rebound and its final height.  The runs go to ``out/three_responses_<method>/``.
"""
import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import softbody  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
METHODS = ("penalty", "impulse", "projection")
DEFAULT_PNG = ROOT / "out/three_responses/three_responses.png"
DOCS_PNG = ROOT / "docs/img/three_responses.png"  # tracked: only with --update-docs


def trajectories(dt=None, beta=None):
    """Method -> (t, y of the bottom corner, y of the top corner) arrays."""
    out = {}
    for method in METHODS:
        overrides = {"collider.floor.response": method}
        if dt is not None:
            overrides["simulation.dt"] = dt
        if beta is not None:
            overrides["impulse.beta"] = beta
        res = softbody.run(ROOT / "examples/three_responses.toml", out=ROOT / f"out/three_responses_{method}",
                           overrides=overrides)
        bottom, top = res.probes["bottom"], res.probes["top"]
        out[method] = (bottom[:, 0], bottom[:, 2], top[:, 2], res.status)
    return out


def parse_args(argv=None):
    """The command line; ``args.png`` is the chart's path (a :class:`~pathlib.Path`)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dt", type=float, default=None, help="time step override (s)")
    ap.add_argument("--beta", type=float, default=None, help="impulse.beta override (1/s)")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--png", type=Path, help=f"chart file (default {DEFAULT_PNG.relative_to(ROOT)})")
    where.add_argument("--update-docs", action="store_true",
                       help=f"overwrite the tracked {DOCS_PNG.relative_to(ROOT)} (the README's chart)")
    args = ap.parse_args(argv)
    args.png = args.png if args.png is not None else DOCS_PNG if args.update_docs else DEFAULT_PNG
    return args


def main(argv=None):
    args = parse_args(argv)
    runs = trajectories(args.dt, args.beta)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=True)
    for ax, method in zip(axes, METHODS):
        t, y_bottom, y_top, status = runs[method]
        ax.plot(t, y_bottom, label="bottom corner")
        ax.plot(t, y_top, label="top corner")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_title(f"{method} ({status})")
        ax.set_xlabel("t (s)")
        first = t > 0.4  # after the first impact
        print(f"{method:10s} lowest {y_bottom.min() * 1e3:8.2f} mm   rebound peak "
              f"{y_bottom[first].max() * 1e3:8.1f} mm   final {y_bottom[-1] * 1e3:8.2f} mm   {status}")
    axes[0].set_ylabel("height (m)")
    axes[0].legend(loc="upper right")
    fig.suptitle("A jelly cube dropped on the floor under each collision response")
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=110)
    print(f"chart -> {args.png}")


if __name__ == "__main__":
    main()
