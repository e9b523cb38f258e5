"""Startup cost of softbody's example scenes: what a user waits for before the first step.

For each scene (every ``examples/*.toml`` of the checkout this file sits in, or the stems given with
``--examples``) it runs ``softbody run examples/X.toml --out TMP/X --quiet`` twice in fresh
subprocesses, both with ``TI_OFFLINE_CACHE_FILE_PATH`` pointing at a folder made for that scene:

* *cold*: the folder is empty, so Taichi compiles every kernel (and writes one ``*.tic`` file per
  kernel into the folder when the process exits);
* *warm*: the same command again with the same folder, so the kernels come from Taichi's offline
  cache (``--repeat-warm N`` runs it N times and keeps the fastest wall time).

Per run it records the wall time (``time.perf_counter`` around the subprocess), the child's CPU
seconds (user + sys) and peak RSS (``os.wait4``; ``ru_maxrss`` is KiB on Linux), the exit code, the
number of ``*.tic`` files in the cache folder afterwards, and from ``TMP/X/summary.json`` the keys
``setup_s`` and ``sim_wall_s`` and, where softbody writes them, ``compile_s``, ``cache_load_s``,
``build_s``, ``write_s``, ``kernels_compiled`` and ``kernels_loaded`` ("-" where absent).

Extras (on by default; ``--no-extras`` leaves both out, ``--no-pyramid12`` / ``--no-bench`` one):

* *pyramid 12 rows after 10*: with one fresh cache folder, examples/pyramid.toml (10 rows) cold, then
  warm, then a 12-row variant of it: how many new cache entries the 12-row run adds and its setup
  time against the warm 10-row one (does a bigger scene of the same kind reuse the cache?);
* *bench --rigid --rows 10, cold*: ``softbody bench --rigid --rows 10 --no-peers --spheres 0`` with
  an empty cache folder: wall, CPU, peak RSS.

Run it from anywhere (it uses only the standard library; ``softbody`` is the one next to the python
that runs this file, or ``--softbody PATH``)::

    python benchmarks/startup.py [--examples pyramid,cloth_on_sphere] [--markdown docs/startup-table.md]
        [--json startup.json] [--repeat-warm 3] [--no-extras] [--keep DIR]

The whole set takes minutes; a progress line per run goes to stderr, the Markdown table to stdout.
Environment variables are passed on to the children (``TI_CFG_OPTIMIZATION=0`` makes Taichi compile
fast, for trying the script out; the header lists every ``TI_*`` variable that was set). A run that
fails is reported in the table with its exit code and the last line of its stderr; the rest go on.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
try:
    import tomllib
except ImportError:  # Python < 3.11
    import tomli as tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
EXAMPLES = REPO / "examples"
#: keys copied from a run's summary.json (absent ones, as from an older softbody, print "-")
SUMMARY_KEYS = ("setup_s", "sim_wall_s", "compile_s", "cache_load_s", "build_s", "write_s",
                "kernels_compiled", "kernels_loaded")
PYRAMID_ROWS = 12


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def count_tic(cache: Path) -> int:
    """``*.tic`` files directly in ``cache`` (Taichi writes one per compiled kernel at process exit)."""
    return sum(1 for _ in cache.glob("*.tic")) if cache.is_dir() else 0


def fresh_dir(path: Path) -> Path:
    """``path`` as an empty folder (a folder of this script's own layout under TMP or ``--keep``)."""
    if path.exists():
        shutil.rmtree(path)
    path.mkdir(parents=True)
    return path


def last_line(path: Path) -> str:
    lines = [ln.strip() for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def run_child(cmd: list, cache: Path, out: Path | None, label: str, log_dir: Path) -> dict:
    """Run ``cmd`` in a fresh subprocess (cwd: the checkout) with Taichi's offline cache in ``cache``;
    its wall time, CPU user + sys, peak RSS, exit code, ``*.tic`` count afterwards and, when ``out``
    is given, the SUMMARY_KEYS of ``out/summary.json`` (``out`` is emptied first, so a failed run never
    reports the previous run's summary)."""
    if out is not None:
        fresh_dir(out)
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(cache))
    err_path = log_dir / f"{re.sub(r'[^A-Za-z0-9_.-]+', '_', label)}.stderr"
    with open(err_path, "wb") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdin=subprocess.DEVNULL, stdout=err, stderr=err)
        _, status, ru = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
    proc.returncode = rc = os.waitstatus_to_exitcode(status)  # reaped by wait4: tell Popen
    rec = {"label": label, "cmd": [str(c) for c in cmd], "rc": rc, "wall_s": wall,
           "cpu_s": ru.ru_utime + ru.ru_stime, "user_s": ru.ru_utime, "sys_s": ru.ru_stime,
           "peak_mb": ru.ru_maxrss * 1024 / 1e6,  # MB of 10^6 bytes, as softbody/budget.py counts
           "tic": count_tic(cache),
           "stderr_last": last_line(err_path) if rc != 0 else "", "stderr_file": str(err_path)}
    summary = out / "summary.json" if out is not None else None
    if summary is not None and summary.is_file():
        data = json.loads(summary.read_text())
        rec["summary"] = {k: data[k] for k in SUMMARY_KEYS if k in data}
    else:
        rec["summary"] = {}
    status_txt = "ok" if rc == 0 else f"exit {rc}: {rec['stderr_last']}"
    log(f"  {label}: {wall:.1f} s wall, {rec['cpu_s']:.1f} s CPU, {rec['peak_mb']:.0f} MB, "
        f"{rec['tic']} tic, {status_txt}")
    return rec


def run_scene(softbody: Path, scene: Path, tmp: Path, repeat_warm: int, name: str | None = None) -> dict:
    """The cold run and ``repeat_warm`` warm runs of ``scene`` with one fresh cache folder; ``warm``
    is the warm run of the fastest wall time (a failed one only when all failed)."""
    name = name or scene.stem
    cache, out = fresh_dir(tmp / "cache" / name), tmp / "out" / name
    cmd = [softbody, "run", scene, "--out", out, "--quiet"]
    log(f"{name}: cold")
    cold = run_child(cmd, cache, out, f"{name} cold", tmp / "logs")
    warms = []
    for i in range(repeat_warm):
        log(f"{name}: warm {i + 1}/{repeat_warm}")
        warms.append(run_child(cmd, cache, out, f"{name} warm {i + 1}", tmp / "logs"))
    ok = [w for w in warms if w["rc"] == 0] or warms
    return {"scene": name, "file": str(scene), "cache": str(cache), "cold": cold,
            "warm": min(ok, key=lambda w: w["wall_s"]), "warm_runs": warms}


# ------------------------------------------------------------------ the 12-row pyramid
# examples/pyramid.toml writes its 55 boxes out one [[rigid]] table each (no key gives the row count,
# so --set cannot make 12 rows). The variant is made from the file itself: its tables other than
# [[rigid]] are copied as they are, the box pitch along x, the row height, the bottom row's y and z
# are read off the file's positions (rows bottom first, each centred on x = 0), the 10-row positions
# regenerated from them are checked against the file's, and the first [[rigid]] table is the template
# of every box, with only its name and position lines rewritten. The description's "10 rows" and
# "55 boxes" become "12 rows" and "78 boxes".

def pyramid_layout(rigid: list) -> tuple:
    """(rows, pitch, row height, y0, z) of the pyramid of ``rigid`` tables; raises ValueError if the
    boxes are not a centred pyramid, bottom row first, all alike but for name and position."""
    n = len(rigid)
    rows = int(round(((8 * n + 1) ** 0.5 - 1) / 2))
    if rows < 2 or rows * (rows + 1) // 2 != n:
        raise ValueError(f"{n} rigid bodies are not a triangular number of boxes")
    pos = [b["position"] for b in rigid]
    pitch, height = pos[1][0] - pos[0][0], pos[rows][1] - pos[0][1]
    y0, z = pos[0][1], pos[0][2]
    want = pyramid_positions(rows, pitch, height, y0, z)
    if any(abs(a - b) > 1e-5 for p, q in zip(pos, want) for a, b in zip(p, q)):
        raise ValueError("the boxes' positions are not the pyramid pattern this script regenerates")
    strip = lambda b: {k: v for k, v in b.items() if k not in ("name", "position")}
    if any(strip(b) != strip(rigid[0]) for b in rigid):
        raise ValueError("the boxes differ in more than name and position")
    return rows, pitch, height, y0, z


def pyramid_positions(rows: int, pitch: float, height: float, y0: float, z: float) -> list:
    """Box centres bottom row first, each row centred on x = 0 (softbody/bench.py pyramid_positions)."""
    out = []
    for r in range(rows):
        k = rows - r
        out += [[(j - (k - 1) / 2) * pitch, y0 + r * height, z] for j in range(k)]
    return out


def split_tables(text: str) -> list:
    """``text`` cut before every table header line (``[x]`` / ``[[x]]``); the first chunk is the preamble."""
    chunks, cur = [], []
    for line in text.splitlines(keepends=True):
        if re.match(r"\s*\[", line) and cur:
            chunks.append("".join(cur))
            cur = []
        cur.append(line)
    chunks.append("".join(cur))
    return chunks


def write_pyramid_variant(src: Path, rows: int, dest: Path) -> Path:
    """Write the ``rows``-row version of the pyramid scene ``src`` to ``dest`` (see the comment above)."""
    text = src.read_text()
    rigid = tomllib.loads(text)["rigid"]
    rows0, pitch, height, y0, z = pyramid_layout(rigid)
    chunks = split_tables(text)
    is_rigid = [re.match(r"\s*\[\[\s*rigid\s*\]\]", c) is not None for c in chunks]
    template = chunks[is_rigid.index(True)].rstrip("\n") + "\n"
    n, width = rows * (rows + 1) // 2, len(rigid[0]["name"]) - len(rigid[0]["name"].rstrip("0123456789"))
    stem = rigid[0]["name"].rstrip("0123456789")
    boxes = []
    for k, p in enumerate(pyramid_positions(rows, pitch, height, y0, z)):
        t = re.sub(r'(?m)^(\s*name\s*=\s*)".*"', lambda m: f'{m.group(1)}"{stem}{k:0{max(width, len(str(n - 1)))}d}"',
                   template)
        t = re.sub(r"(?m)^(\s*position\s*=\s*)\[.*\]", lambda m: f"{m.group(1)}[{p[0]:.6f}, {p[1]:.6f}, {p[2]:.1f}]", t)
        boxes.append(t)
    first = is_rigid.index(True)
    head = [c for c, r in zip(chunks[:first], is_rigid) if not r]
    tail = [c for c, r in zip(chunks[first:], is_rigid[first:]) if not r]
    head[0] = re.sub(r"(?m)^(description\s*=.*)$", lambda m: m.group(1).replace(f"{rows0} rows", f"{rows} rows")
                     .replace(f"{rows0 * (rows0 + 1) // 2} boxes", f"{n} boxes"), head[0])
    body = "".join(head) + "\n".join(boxes) + ("\n" + "".join(tail) if tail else "")
    if len(tomllib.loads(body)["rigid"]) != n:
        raise ValueError("the generated pyramid has the wrong number of boxes")
    dest.write_text(body)
    return dest


def extra_pyramid12(softbody: Path, tmp: Path, repeat_warm: int, done: dict | None) -> dict:
    """examples/pyramid.toml cold and warm with one fresh cache folder (``done``: the scene's own runs,
    reused when the scene list has it), then its PYRAMID_ROWS-row variant with the same folder."""
    src = EXAMPLES / "pyramid.toml"
    base = done or run_scene(softbody, src, tmp, repeat_warm, name="pyramid10-extra")
    res = {"base_scene": base["scene"], "reused_scene_runs": done is not None}
    try:
        variant = write_pyramid_variant(src, PYRAMID_ROWS, tmp / f"pyramid{PYRAMID_ROWS}.toml")
    except (ValueError, KeyError, OSError) as e:
        log(f"pyramid {PYRAMID_ROWS}: cannot make the variant: {e}")
        return dict(res, error=str(e))
    cache = Path(base["cache"])
    log(f"pyramid{PYRAMID_ROWS}: after pyramid 10, same cache")
    cmd = [softbody, "run", variant, "--out", tmp / "out" / variant.stem, "--quiet"]
    big = run_child(cmd, cache, tmp / "out" / variant.stem, f"pyramid{PYRAMID_ROWS} after 10", tmp / "logs")
    warm_tic, warm_setup = base["warm"]["tic"], base["warm"]["summary"].get("setup_s")
    setup = big["summary"].get("setup_s")
    return dict(res, variant=str(variant), cold10=base["cold"], warm10=base["warm"], run12=big,
                new_cache_entries=big["tic"] - warm_tic,
                setup_ratio=setup / warm_setup if setup is not None and warm_setup else None)


def extra_bench(softbody: Path, tmp: Path) -> dict:
    """``softbody bench --rigid --rows 10 --no-peers --spheres 0`` with an empty cache folder."""
    cache = fresh_dir(tmp / "cache" / "bench-rigid")
    log("bench --rigid --rows 10: cold")
    cmd = [softbody, "bench", "--rigid", "--rows", "10", "--no-peers", "--spheres", "0"]
    return run_child(cmd, cache, None, "bench rigid 10 cold", tmp / "logs")


# ------------------------------------------------------------------ the report
def fmt(v, spec: str = ".2f") -> str:
    if v is None:
        return "-"
    return format(v, spec) if isinstance(v, float) else str(v)


def cell_escape(text: str, limit: int = 120) -> str:
    text = text if len(text) <= limit else text[:limit - 1] + "…"
    return text.replace("|", "\\|")


def failed(rec: dict) -> str:
    return cell_escape(f"exit {rec['rc']}: {rec['stderr_last']}")


def setup_cell(rec: dict, breakdown: bool) -> str:
    s = rec["summary"]
    if not s:
        return "-"
    text = fmt(s.get("setup_s"))
    if breakdown:
        text += f" ({fmt(s.get('compile_s'))} / {fmt(s.get('cache_load_s'))} / {fmt(s.get('build_s'))})"
    return text


def scene_row(r: dict) -> str:
    c, w = r["cold"], r["warm"]
    cells = [r["scene"]]
    for rec, breakdown in ((c, True), (w, False)):
        wall = fmt(rec["wall_s"]) if rec["rc"] == 0 else f"{failed(rec)} ({rec['wall_s']:.2f})"
        cells += [wall, fmt(rec["cpu_s"]), fmt(rec["peak_mb"], ".0f"), setup_cell(rec, breakdown)]
    cells.append(fmt(c["cpu_s"] - w["cpu_s"]) if c["rc"] == 0 and w["rc"] == 0 else "-")
    added = w["tic"] - c["tic"]
    cells.append(f"{c['tic']}" + (f" (+{added} warm)" if added else ""))
    return "| " + " | ".join(cells) + " |"


HEAD = ("scene", "cold wall s", "cold CPU s", "cold peak MB", "cold setup s (compile / cache load / build)",
        "warm wall s", "warm CPU s", "warm peak MB", "warm setup s", "cold − warm CPU s", "cache entries")


def extras_lines(extras: dict) -> list:
    lines = []
    p = extras.get("pyramid12")
    if p and "error" in p:
        lines.append(f"- pyramid {PYRAMID_ROWS} rows after 10: not run ({p['error']})")
    elif p:
        b, s10 = p["run12"], p["warm10"]["summary"].get("setup_s")
        s12 = b["summary"].get("setup_s")
        status = "" if b["rc"] == 0 else f", {failed(b)}"
        if p["warm10"]["rc"] != 0:
            status += f"; the 10-row warm run failed: {failed(p['warm10'])}"
        reuse = " (the pyramid row's own runs)" if p["reused_scene_runs"] else ""
        lines.append(f"- pyramid {PYRAMID_ROWS} rows after 10{reuse}: {p['new_cache_entries']} new cache entries "
                     f"({p['warm10']['tic']} → {b['tic']}); setup {fmt(s12)} s against {fmt(s10)} s warm 10-row "
                     f"(×{fmt(p['setup_ratio'])}); compiled/loaded {fmt(b['summary'].get('kernels_compiled'))}/"
                     f"{fmt(b['summary'].get('kernels_loaded'))}; wall {b['wall_s']:.2f} s, CPU {b['cpu_s']:.2f} s, "
                     f"peak {b['peak_mb']:.0f} MB{status}")
    b = extras.get("bench")
    if b:
        status = "" if b["rc"] == 0 else f", {failed(b)}"
        lines.append(f"- bench --rigid --rows 10 --no-peers --spheres 0, cold: wall {b['wall_s']:.2f} s, "
                     f"CPU {b['cpu_s']:.2f} s, peak {b['peak_mb']:.0f} MB, {b['tic']} cache entries{status}")
    return lines


def markdown(header: dict, rows: list, extras: dict) -> str:
    ti_env = ", ".join(f"{k}={v}" for k, v in header["ti_env"].items()) or "none"
    lines = [f"Startup, {header['date']} on {header['host']}: nproc {header['nproc']}, load average "
             f"{header['load_before']} before, {header['load_after']} after; taichi {header['taichi']}; "
             f"TI_* set: {ti_env}; warm: fastest of {header['repeat_warm']}", "",
             "| " + " | ".join(HEAD) + " |", "|" + "---|" * len(HEAD)]
    lines += [scene_row(r) for r in rows]
    ex = extras_lines(extras)
    if ex:
        lines += [""] + ex
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ main
def child_python(softbody: Path) -> str:
    """The python next to ``softbody``, else the one its ``#!`` line names, else this one."""
    for cand in (softbody.parent / "python", softbody.parent / "python3"):
        if cand.exists():
            return str(cand)
    try:
        first = softbody.read_text(errors="replace").splitlines()[0]
        interp = first[2:].split()[0] if first.startswith("#!") and first[2:].split() else ""
        if "python" in Path(interp).name and Path(interp).exists():
            return interp
    except (OSError, IndexError):
        pass
    return sys.executable


def taichi_version(python: str) -> str:
    code = "import importlib.metadata as m; print(m.version('taichi'))"
    try:
        r = subprocess.run([python, "-c", code], capture_output=True, text=True, timeout=60)
        return r.stdout.strip() or f"? ({last_line_of(r.stderr)})"
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"? ({e})"


def last_line_of(text: str) -> str:
    lines = [ln for ln in text.splitlines() if ln.strip()]
    return lines[-1].strip() if lines else ""


def pick_scenes(spec: str | None) -> list:
    all_scenes = sorted(EXAMPLES.glob("*.toml"))
    if not spec:
        return all_scenes
    by_stem = {p.stem: p for p in all_scenes}
    stems = [s.strip().removesuffix(".toml") for s in spec.split(",") if s.strip()]
    missing = [s for s in stems if s not in by_stem]
    if missing:
        sys.exit(f"--examples: no examples/{missing[0]}.toml (have: {', '.join(by_stem)})")
    return [by_stem[s] for s in stems]


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--examples", help="scene stems, comma separated (default: every examples/*.toml)")
    ap.add_argument("--softbody", type=Path, default=Path(sys.executable).parent / "softbody",
                    help="the softbody command (default: the one next to this python)")
    ap.add_argument("--repeat-warm", type=int, default=1, metavar="N", help="warm runs per scene; keeps the fastest")
    ap.add_argument("--json", type=Path, metavar="FILE", help="write all raw numbers as JSON")
    ap.add_argument("--markdown", type=Path, metavar="FILE", help="write the table to FILE as well")
    ap.add_argument("--keep", type=Path, metavar="DIR",
                    help="keep caches, outputs and child stderr in DIR (its cache/, out/, logs/ subfolders are "
                         "emptied as the runs need) instead of a temporary folder")
    ap.add_argument("--no-extras", action="store_true", help="leave out both extra rows")
    ap.add_argument("--no-pyramid12", action="store_true", help="leave out the 12-row pyramid extra")
    ap.add_argument("--no-bench", action="store_true", help="leave out the bench --rigid extra")
    args = ap.parse_args(argv)
    if args.repeat_warm < 1:
        ap.error("--repeat-warm: give 1 or more")
    if not args.softbody.exists():
        ap.error(f"--softbody: {args.softbody} does not exist")
    return args


def measure(args: argparse.Namespace, tmp: Path) -> tuple:
    (tmp / "logs").mkdir(parents=True, exist_ok=True)
    softbody = args.softbody.resolve() if args.softbody.parent != Path() else args.softbody
    rows = [run_scene(softbody, s, tmp, args.repeat_warm) for s in pick_scenes(args.examples)]
    extras = {}
    if not (args.no_extras or args.no_pyramid12):
        done = next((r for r in rows if r["scene"] == "pyramid"), None)
        extras["pyramid12"] = extra_pyramid12(softbody, tmp, args.repeat_warm, done)
    if not (args.no_extras or args.no_bench):
        extras["bench"] = extra_bench(softbody, tmp)
    return rows, extras


def main(argv=None) -> int:
    args = parse_args(argv)
    header = {"date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
              "host": platform.node(), "nproc": len(os.sched_getaffinity(0)),
              "load_before": [round(x, 2) for x in os.getloadavg()],
              "taichi": taichi_version(child_python(args.softbody)), "softbody": str(args.softbody),
              "repeat_warm": args.repeat_warm,
              "ti_env": {k: v for k, v in sorted(os.environ.items()) if k.startswith("TI_")}}
    if os.environ.get("TI_OFFLINE_CACHE", "").strip().lower() in ("0", "false", "off"):
        log("warning: TI_OFFLINE_CACHE is off in this environment: warm runs will not use the cache")
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=True)
        rows, extras = measure(args, args.keep.resolve())
    else:
        with tempfile.TemporaryDirectory(prefix="softbody-startup-") as tmp:
            rows, extras = measure(args, Path(tmp))
    header["load_after"] = [round(x, 2) for x in os.getloadavg()]
    table = markdown(header, rows, extras)
    sys.stdout.write(table)
    if args.markdown:
        args.markdown.write_text(table)
    if args.json:
        args.json.write_text(json.dumps({"header": header, "scenes": rows, "extras": extras}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
