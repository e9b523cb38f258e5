"""``softbody validate``: the oracle cases of docs/validation.md for every integrator, with charts.

Writes ``validation.csv`` / ``validation.json`` (case, method, dt, error, tolerance, pass, note)
and the PNG charts ``work_precision.png``, ``stability.png``, ``energy.png``, ``contact.png``.
"""
from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import asdict
from pathlib import Path

from . import cases


def validate(out="out/validate", quick: bool = False, log=print) -> list:
    """Run every case; returns the table rows (see :class:`cases.Row`)."""
    from . import charts

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    rows = []

    def step(name, fn):
        t0 = time.perf_counter()
        result = fn(quick)
        log(f"  {name}: {time.perf_counter() - t0:.1f} s")
        return result

    log("softbody validate" + (" --quick" if quick else ""))
    r, osc = step("oscillator", cases.oscillator)
    rows += r
    r, chain = step("hanging chain", cases.chain)
    rows += r
    r, cloth, _ = step("stiff cloth drape", cases.cloth)
    rows += r
    r, points = step("stability", cases.stability)
    rows += r
    energy, h = step("cloth energy", cases.cloth_energy)
    r, rest, pens = step("penalty contact", cases.contact)
    rows += r
    charts.work_precision({"damped oscillator (zeta 0.1)": osc, "hanging chain, mode 1 (undamped)": chain,
                           "stiff cloth drape (vs RK4 at dt/20)": cloth}, out / "work_precision.png")
    charts.stability_map(points, out / "stability.png")
    charts.energy(energy, h, out / "energy.png")
    charts.contact(rest, pens, out / "contact.png")

    table = [asdict(r) for r in rows]
    with open(out / "validation.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(table[0]))
        w.writeheader()
        w.writerows(table)
    curves = {name: {m: asdict(c) for m, c in cv.items()} for name, cv in
              (("oscillator", osc), ("chain", chain), ("cloth", cloth))}
    (out / "validation.json").write_text(json.dumps({"rows": table, "work_precision": curves},
                                                    indent=1, default=_json_default))
    log(format_table(rows))
    log(f"{sum(r.passed for r in rows)}/{len(rows)} passed in {time.perf_counter() - start:.0f} s; "
        f"charts and tables in {out}")
    return rows


def _json_default(v):
    return None if isinstance(v, float) and not math.isfinite(v) else str(v)


def format_table(rows) -> str:
    head = f"{'case':<48} {'method':<17} {'dt':>9} {'error':>10} {'tol':>8}  pass  note"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r.case:<48} {r.method:<17} {r.dt:9.3g} {r.error:10.3g} {r.tolerance:8.3g}  "
                     f"{'yes ' if r.passed else 'NO  '}  {r.note}")
    return "\n".join(lines)
