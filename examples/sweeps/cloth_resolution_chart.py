"""Chart for cloth_resolution.toml: drape shape error against cost, and the coarsest mesh that is good enough.

    softbody sweep examples/sweeps/cloth_resolution.toml --out out/cloth_resolution
    python examples/sweeps/cloth_resolution_chart.py out/cloth_resolution [chart.png] [--tolerance 0.01]

The error of a run is the RMS difference (m) of its centre-line profile (7 points, see
cloth_profile.py) from the finest run's; cost is the stepping wall time (summary.sim_wall_s).
"""
import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sweep_out", type=Path)
    p.add_argument("chart", type=Path, nargs="?", default=None)
    p.add_argument("--tolerance", type=float, default=0.01, help="acceptable profile error (m, default 1 cm: 1 %% of the cloth)")
    args = p.parse_args(argv)
    df = pd.read_csv(args.sweep_out / "results.csv")
    df = df[df.status == "ok"].sort_values("nodes")
    cols = [f"p{k}" for k in range(7)]
    ref = df.iloc[-1][cols].to_numpy(float)
    df["error"] = [float(np.sqrt(np.mean((row[cols].to_numpy(float) - ref) ** 2))) for _, row in df.iterrows()]
    coarse = df.iloc[:-1]
    good = coarse[coarse.error <= args.tolerance]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.loglog(coarse.sim_wall_s, coarse.error, "o-", color="tab:blue")
    for _, r in coarse.iterrows():
        ax.annotate(f"{int(round(r.nodes ** 0.5))}x{int(round(r.nodes ** 0.5))}", (r.sim_wall_s, r.error),
                    xytext=(4, 4), textcoords="offset points", fontsize=8)
    ax.axhline(args.tolerance, color="tab:red", ls="--", lw=1, label=f"tolerance {args.tolerance * 1000:g} mm")
    if len(good):
        best = good.iloc[0]
        ax.plot(best.sim_wall_s, best.error, "o", ms=12, mfc="none", mec="tab:red", mew=2,
                label=f"coarsest within tolerance: {int(round(best.nodes ** 0.5))}^2 nodes, "
                      f"{best.sim_wall_s:.2f} s vs {df.iloc[-1].sim_wall_s:.2f} s for the reference")
    finest = int(round(df.iloc[-1].nodes ** 0.5))
    ax.set_xlabel("stepping wall time (s) for 1.5 s simulated")
    ax.set_ylabel(f"RMS centre-line error vs {finest}x{finest} (m)")
    ax.set_title("Cloth draped over a ball: resolution against cost", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = args.chart or args.sweep_out / "cloth_resolution.png"
    fig.savefig(out, dpi=110)
    print(df[["nodes", "sim_wall_s", "error"]].to_string(index=False))
    print(f"chart -> {out}")


if __name__ == "__main__":
    main()
