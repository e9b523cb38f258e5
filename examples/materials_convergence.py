"""Materials in physical units against the continuum, at increasing resolution (docs/materials.md).

    python examples/materials_convergence.py [--out out/materials] [--update-docs]

Runs the cases of softbody/validate/materials.py (the cantilever strip against Euler-Bernoulli
and against the elastica, the same strip with its coarsest run's per-spring bending stiffness
kept at every resolution, the hanging rope's lowest frequency) at 4 to 64 cells, prints each
run's relative error and the fitted order, and draws |error| against the cell size with the
slopes: out/materials/materials_convergence.png, or docs/img/ with --update-docs.  Took 76 s (63 CPU s)
with an empty kernel cache on the 2-core VM at load 1.5 to 2 (2026-12-22).
"""
import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from softbody.validate import materials, oracles  # noqa: E402

L = 0.2


def studies():
    cells = [4, 8, 16, 32, 64]
    spacing = lambda n: L / (n + 0.5)  # noqa: E731  (validate/materials.cantilever)
    yield materials.study("cantilever vs Euler-Bernoulli (qL^3/B = 0.04)", lambda n: materials.cantilever(n, 0.04),
                          cells, spacing, 0.04 * L / 8)
    yield materials.study("cantilever vs elastica (qL^3/B = 5)", lambda n: materials.cantilever(n, 5.0), cells,
                          spacing, oracles.cantilever_tip(5.0, L)[0])
    # the same strip with the 4-cell run's bending springs kept at every resolution (B_eff ~ h^2)
    yield materials.study("cantilever at equal per-spring bending k", lambda n: materials.cantilever(
        n, 0.04 * ((n + 0.5) / 4.5) ** 2), cells, spacing, 0.04 * L / 8)
    yield materials.study("hanging rope, lowest frequency", materials.rope_swing, [5, 9, 17, 33],
                          lambda n: 1.0 / (n - 1), oracles.hanging_chain_omega(materials.G, 1.0))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("out/materials"))
    p.add_argument("--update-docs", action="store_true", help="write the chart to docs/img/")
    args = p.parse_args(argv)
    out = Path(__file__).resolve().parent.parent / "docs" / "img" if args.update_docs else args.out
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for s, color in zip(studies(), ("#0072B2", "#D55E00", "#CC79A7", "#009E73")):
        print(f"{s.name}: reference {s.reference:.6g}, order {s.order:.2f}")
        for h, v, e, c in zip(s.h, s.value, s.error, s.cost):
            print(f"  h = {h:.4g}: {v:.6g} ({100 * e:+.3f} %, {c:.1f} s)")
        h_rel = [h / s.h[0] for h in s.h]  # the coarsest of each study at 1
        style = "s--" if "equal" in s.name else "o-"
        ax.loglog(h_rel, [abs(e) for e in s.error], style, color=color, label=f"{s.name}: order {s.order:.2f}")
    ax.loglog([1, 1 / 16], [0.02, 0.02 / 256], ":", color="0.5", label="slope 2")
    ax.set_xlabel("cell size relative to the coarsest run (4 cells; 4 segments of the rope)")
    ax.set_ylabel("|relative error| against the continuum")
    ax.set_title("Materials in physical units: error against resolution", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "materials_convergence.png"
    fig.savefig(path, dpi=110)
    print(f"chart -> {path}")


if __name__ == "__main__":
    main()
