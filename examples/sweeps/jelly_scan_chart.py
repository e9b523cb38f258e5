"""The chart of examples/sweeps/jelly_scan.toml: each run's bounce and penetration against its stiffness.

    softbody sweep examples/sweeps/jelly_scan.toml --out out/jelly_scan
    python examples/sweeps/jelly_scan_chart.py out/jelly_scan [chart.png]
"""
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import pandas as pd  # noqa: E402


def main(out: Path, png: Path) -> None:
    df = pd.read_csv(out / "results.csv")
    ok = df[df["status"] == "ok"]
    drop = -ok["body.jelly.velocity"].map(lambda s: float(s.strip("[]").split(",")[1]))
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    sc = a.scatter(ok["body.jelly.stiffness"], ok["restitution"], c=ok["body.jelly.damping"], s=9, cmap="viridis")
    fig.colorbar(sc, ax=a, label="damping (N s/m)")
    a.set(xscale="log", xlabel="stiffness (N/m)", ylabel="restitution of the top corner",
          title=f"{len(ok)} jellies: bounce")
    sc = b.scatter(ok["body.jelly.stiffness"], 1e3 * ok["max_penetration"], c=drop, s=9, cmap="plasma")
    fig.colorbar(sc, ax=b, label="drop speed at release (m/s)")
    b.set(xscale="log", xlabel="stiffness (N/m)", ylabel="max penetration into the floor (mm)",
          title="penetration")
    for ax in (a, b):
        ax.set_xticks([200, 300, 500, 1000, 2000], ["200", "300", "500", "1000", "2000"])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.grid(alpha=0.3, which="both")
    fig.savefig(png, dpi=110)


if __name__ == "__main__":
    out = Path(sys.argv[1])
    main(out, Path(sys.argv[2]) if len(sys.argv) > 2 else out / "jelly_scan.png")
