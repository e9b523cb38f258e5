"""Model no more than the scene needs: the cloth drape in material units against the same drape at equal per-spring k.

    python examples/sweeps/cloth_resolution_chart.py [--out out/cloth_resolution] [--tolerance 0.01] [--reuse]

runs ``softbody converge`` on cloth_drape.toml (the same material at 9 x 9, 17 x 17, 33 x 33 and
65 x 65 nodes, each against the finest) and the sweep cloth_resolution.toml (the 9 x 9 model's
springs kept at every resolution), then charts both studies' centre-line profile error against
the material's finest run in one chart (OUT/cloth_resolution.png; ``--update-docs`` writes
docs/img/sweeps/cloth_resolution.png). The same material study from the command line:

    softbody converge examples/sweeps/cloth_drape.toml \\
        --vary "body.sheet.resolution=[9,9],[17,17],[33,33],[65,65]" \\
        --metric row_0=cloth_profile:row_0 ... --metric col_6=cloth_profile:col_6 --tolerance 0.01

(``python examples/sweeps/cloth_resolution_chart.py --print-metrics`` prints the 14 ``--metric``
options). ``--reuse`` charts the runs already in OUT instead of running them again.
"""
import argparse
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from cloth_profile import METRICS  # noqa: E402

KEY = "body.sheet.resolution"
SIZES = [9, 17, 33, 65]


def vary(sizes=SIZES) -> str:
    return f"{KEY}=" + ",".join(f"[{n},{n}]" for n in sizes)


def run(out: Path, tolerance: float, workers):
    import softbody
    from softbody.sweeps.converge import converge, report

    result = converge(HERE / "cloth_drape.toml", vary(), METRICS, tolerance, out=out / "material", workers=workers,
                      progress=True)
    print(report(result, KEY))
    softbody.sweep(HERE / "cloth_resolution.toml", out=out / "equal_k", workers=workers, progress=True)


def errors(df: pd.DataFrame, ref: np.ndarray) -> np.ndarray:
    names = list(METRICS)
    return np.sqrt(np.mean((df[names].to_numpy(float) - ref) ** 2, axis=1))


def chart(out: Path, tolerance: float, path: Path) -> None:
    material = pd.read_csv(out / "material" / "convergence.csv")
    equal = pd.read_csv(out / "equal_k" / "results.csv")
    if not (material.status == "ok").all() or not (equal.status == "ok").all():
        raise SystemExit(f"some runs did not end ok: see {out}/material/results.csv and {out}/equal_k/results.csv")
    ref = material.iloc[-1][list(METRICS)].to_numpy(float)
    n = [int(str(v).strip("[]").split(",")[0]) for v in material[KEY]]
    h = 1.0 / (np.array(n) - 1)
    e_mat, e_eq = errors(material, ref), errors(equal, ref)
    fine = material.iloc[-1]
    within = [i for i in range(len(n) - 1) if e_mat[i] <= tolerance]
    order = np.polyfit(np.log(h[:-1]), np.log(e_mat[:-1]), 1)[0]
    fig, ax = plt.subplots(figsize=(7.5, 5.6))
    ax.loglog(h[:-1], 1000 * e_mat[:-1], "o-", color="#0072B2",
              label=f"material units (B = 0.05 N m at every h): order {order:.2f}")
    ax.loglog(h, 1000 * np.maximum(e_eq, 1e-12), "s--", color="#D55E00",
              label="equal per-spring k (the 9 x 9 springs at every h: B = 0.05 (8 h)$^2$ N m)")
    for i, k in enumerate(n[:-1]):
        ax.annotate(f"{k}x{k}, {material.sim_wall_s[i]:.3g} s", (h[i], 1000 * e_mat[i]), xytext=(5, -12),
                    textcoords="offset points", fontsize=8, color="#0072B2")
    for i, k in enumerate(n[1:], 1):
        ax.annotate(f"{k}x{k}, {equal.sim_wall_s[i]:.3g} s", (h[i], 1000 * e_eq[i]), xytext=(-20, 7),
                    textcoords="offset points", fontsize=8, color="#D55E00")
    ax.axvline(h[-1], color="#0072B2", ls=":", lw=1)
    ax.text(h[-1] * 1.05, 1000 * tolerance * 0.5, f"reference: material {n[-1]}x{n[-1]}, {fine.sim_wall_s:.3g} s",
            rotation=90, va="top", fontsize=8, color="#0072B2")
    ax.axhline(1000 * tolerance, color="0.4", ls=":", lw=1, label=f"tolerance {1000 * tolerance:g} mm")
    if within:
        b = within[0]
        ax.plot(h[b], 1000 * e_mat[b], "o", ms=12, mfc="none", mec="#009E73", mew=2,
                label=f"coarsest within tolerance: {n[b]}x{n[b]}, {material.sim_wall_s[b]:.3g} s = "
                      f"{100 * material.sim_wall_s[b] / fine.sim_wall_s:.2g} % of the {n[-1]}x{n[-1]} run's "
                      f"{fine.sim_wall_s:.3g} s")
    ax.set_xlabel("cell size h (m); each point: resolution and stepping wall time")
    ax.set_ylabel(f"RMS profile error against the material {n[-1]}x{n[-1]} run (mm)")
    ax.set_title("Cloth held at two edges over a ball: the same material refines, equal per-spring k does not",
                 fontsize=9)
    ax.set_ylim(500 * e_mat[:-1].min(), 2000 * max(e_eq.max(), tolerance))
    ax.set_xlim(h[-1] / 1.35, h[0] * 1.35)  # room for the labels of the end points
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"{'nodes':>7}  {'cost (s)':>9}  {'material (mm)':>13}  {'equal k (mm)':>12}")
    for i, k in enumerate(n):
        print(f"{k:>4}^2  {material.sim_wall_s[i]:9.3g}  {1000 * e_mat[i]:13.3g}  {1000 * e_eq[i]:12.3g}")
    print(f"material order {order:.2f}; chart -> {path}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("out/cloth_resolution"))
    p.add_argument("--tolerance", type=float, default=0.01, help="acceptable RMS profile error (m, default 1 cm)")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--reuse", action="store_true", help="chart the runs already in --out")
    p.add_argument("--update-docs", action="store_true", help="write the chart to docs/img/sweeps/cloth_resolution.png")
    p.add_argument("--print-metrics", action="store_true", help="print the --metric options for softbody converge")
    args = p.parse_args(argv)
    if args.print_metrics:
        print(" ".join(f"--metric {k}={v}" for k, v in METRICS.items()))
        return
    if not args.reuse:
        run(args.out, args.tolerance, args.workers)
    path = HERE.parent.parent / "docs" / "img" / "sweeps" / "cloth_resolution.png" if args.update_docs else \
        args.out / "cloth_resolution.png"
    chart(args.out, args.tolerance, path)


if __name__ == "__main__":
    main()
