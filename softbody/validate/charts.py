"""Charts of ``softbody validate`` (matplotlib, Agg back end, PNG)."""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import oracles  # noqa: E402

COLORS = {"explicit_euler": "tab:red", "symplectic_euler": "tab:blue", "verlet": "tab:green", "rk4": "tab:purple",
          "implicit_euler": "tab:orange"}


def work_precision(curves_by_case: dict, path: Path) -> None:
    """Error against wall time per simulated second, one panel per case, blow-ups marked."""
    fig, axes = plt.subplots(1, len(curves_by_case), figsize=(5.2 * len(curves_by_case), 4.4))
    for ax, (title, curves) in zip(np.atleast_1d(axes), curves_by_case.items()):
        for method, c in curves.items():
            if c.error:
                ax.loglog(c.error, c.work, "o-", color=COLORS[method], label=method, ms=4)
                for dt, e, w in zip(c.dt, c.error, c.work):
                    if dt == max(c.dt):
                        ax.annotate(f"{dt:.2g}s", (e, w), fontsize=6, color=COLORS[method],
                                    xytext=(3, 3), textcoords="offset points")
            if c.blowup_dt:
                # blow-ups sit on the right edge (error >= 1) at the work of their dt
                ax.plot([1.0] * len(c.blowup_dt), [_work_at(c, dt) for dt in c.blowup_dt], "x",
                        color=COLORS[method], ms=8, mew=2)
        ax.axvline(1.0, color="0.6", lw=0.8, ls=":")
        ax.set_xlabel("error (relative; x at 1 = blew up)")
        ax.set_ylabel("wall time per simulated second (s)")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.suptitle("Work-precision: cheaper is lower, more accurate is further left (labels: largest stable dt)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _work_at(curve, dt):
    """Estimated work of a blown-up dt: work scales as 1/dt from the nearest measured point."""
    if not curve.dt:
        return float("nan")
    i = int(np.argmin(np.abs(np.log(np.array(curve.dt) / dt))))
    return curve.work[i] * curve.dt[i] / dt


def stability_map(points, path: Path) -> None:
    """Measured largest stable omega h per method against the theoretical limit."""
    fig, ax = plt.subplots(figsize=(9, 4.4))
    labels = []
    for n, (method, zeta, theory, measured) in enumerate(points):
        labels.append(f"{method.replace('_euler', '').replace('_', ' ')}\nzeta {zeta}")
        th = min(theory, 12.0)
        ax.bar(n - 0.18, th, 0.36, color="0.8", label="theory" if n == 0 else None)
        ax.bar(n + 0.18, min(measured, 12.0), 0.36, color=COLORS[method], label=None)
        text = ("inf /\n>= 100" if method == "implicit_euler"
                else f"{theory:.2f} /\n{measured:.2f}")
        ax.text(n, max(th, min(measured, 12.0)) + 0.2, text, ha="center", fontsize=7)
    ax.set_xticks(range(len(points)))
    ax.set_xticklabels(labels, fontsize=8)
    ax.set_ylabel("largest stable omega h")
    ax.set_ylim(0, 14)
    ax.set_title("Largest stable omega h: theory (grey) / measured (colour); implicit tried up to 100", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def energy(curves, h, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 4))
    for method, (t, rel) in curves.items():
        ok = np.isfinite(rel) & (np.abs(rel) < 10)
        ax.plot(t[ok], rel[ok], color=COLORS[method], label=method)
    ax.set_yscale("symlog", linthresh=1e-4)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("(E(t) - E(0)) / (m g L)")
    ax.set_title(f"Undamped cloth, every method at dt = {h:.3g} s (half the symplectic limit)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def contact(rest, pens, path: Path) -> None:
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    z = np.linspace(0.01, 0.99, 200)
    a1.plot(z, [oracles.force_ends_restitution(q)[0] for q in z], "k-", label="force ends (never pulls)")
    a1.plot(z, [oracles.overlap_ends_restitution(q) for q in z], "k--", label="overlap ends (may pull)")
    a1.plot([r[0] for r in rest], [r[1] for r in rest], "o", color="tab:blue", label="measured")
    a1.set_xlabel("zeta = c / (2 sqrt(k m))")
    a1.set_ylabel("restitution e")
    a1.legend(fontsize=8)
    a1.grid(True, alpha=0.3)
    k = np.logspace(1.5, 5.5, 100)
    a2.loglog(k, [oracles.peak_penetration(1.0, math.sqrt(q), 0.1) for q in k], "k-",
              label="(v/omega) exp(-zeta acos(zeta)/sqrt(1-zeta^2))")
    a2.loglog([p[0] for p in pens], [p[1] for p in pens], "o", color="tab:blue", label="measured, zeta 0.1")
    a2.set_xlabel("penalty stiffness k (N/m), m = 1 kg, v = 1 m/s")
    a2.set_ylabel("peak penetration (m)")
    a2.legend(fontsize=8)
    a2.grid(True, which="both", alpha=0.3)
    fig.suptitle("Penalty contact as a clipped spring-dashpot")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
