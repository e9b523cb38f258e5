"""Sweep files (TOML) -> a :class:`SweepSpec`: the scene, the metrics and the expanded list of runs.

A sweep file names a scene and the key paths to vary (``[grid]``, ``[zip]``, ``[random]``); the
blocks combine as a cartesian product (grid combinations x zip rows x random samples x
``repeat``).  Every error is a :class:`SweepError` with one line naming the sweep file, the key
and what is allowed.  The format is documented in ``docs/sweeps.md``.  Nothing here imports Taichi.
"""
from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

from ..scene import SceneError, SceneSpec, apply_overrides, make_scene, parse_scene, read_toml, scene_data
from .metrics import parse_metric

TOP_KEYS = ("description", "scene", "repeat", "set", "grid", "zip", "random", "metrics")
RANDOM_KEYS = ("n", "seed")


class SweepError(SceneError):
    """Bad sweep file or option: the message is one line naming file, key and what is allowed."""


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its id (also its folder name under ``OUT/runs``) and its parameters.

    Attributes
    ----------
    id : str
        Zero-padded index in the expansion order, e.g. ``"0007"``.
    params : dict
        Key path -> value of every varied key, in the sweep file's order; ``repeat`` (an int)
        is included when the sweep repeats runs.
    """

    id: str
    params: Dict[str, Any]

    def overrides(self) -> List[str]:
        """The ``key.path=value`` overrides that make this run (``repeat`` excluded)."""
        return [f"{k}={toml_value(v)}" for k, v in self.params.items() if k != "repeat"]


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file.

    Attributes
    ----------
    path : Path
        The sweep file.
    scene : Path
        The scene file (absolute; given relative to the sweep file).
    fixed : list of str
        ``key.path=value`` overrides from ``[set]``, applied to every run before its own.
    metrics : dict
        Column name -> metric text (see :mod:`softbody.sweeps.metrics`).
    runs : list of Run
        Every run, in expansion order.
    parameters : list of str
        The varied key paths (the table's parameter columns), plus ``repeat`` when repeating.
    scenes : dict, optional
        Run id -> the run's scene as :func:`~softbody.scene.scene_data`, or ``{"invalid": message}``
        when the scene function refused its parameters; set for a sweep of a Python function
        (:func:`sweep_function`), whose ``scene`` and ``fixed`` are then unused.
    """

    path: Path
    scene: Path
    fixed: List[str]
    metrics: Dict[str, str]
    runs: List[Run] = field(default_factory=list)
    parameters: List[str] = field(default_factory=list)
    scenes: Optional[Dict[str, dict]] = None

    @property
    def name(self) -> str:
        return self.path.stem


def toml_value(v: Any) -> str:
    """``v`` written as a TOML value, the form ``--set`` and :func:`apply_overrides` read."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return ("nan" if math.isnan(v) else "inf" if v > 0 else "-inf") if not math.isfinite(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} as a TOML value")


def load_sweep(path) -> SweepSpec:
    """Read a sweep file, check its key paths and metrics against the scene, expand its runs.

    Examples
    --------
    >>> from softbody.sweeps import load_sweep
    >>> spec = load_sweep("examples/sweeps/jelly_stiffness_damping.toml")
    >>> len(spec.runs), spec.parameters
    (16, ['body.jelly.stiffness', 'body.jelly.damping'])
    """
    path = Path(path)
    try:
        data = read_toml(path)
    except SceneError as e:
        raise SweepError(str(e)) from None
    src = str(path)
    _known(data, TOP_KEYS, src, "")
    if "scene" not in data or not isinstance(data["scene"], str):
        raise SweepError(f"{src}: scene: missing required key (the scene file, relative to the sweep file)")
    scene = (path.parent / data["scene"]).resolve()
    fixed = [f"{k}={toml_value(v)}" for k, v in _table(data, "set", src).items()]
    repeat = data.get("repeat", 1)
    if not isinstance(repeat, int) or isinstance(repeat, bool) or repeat < 1:
        raise SweepError(f"{src}: repeat: must be an integer >= 1, got {repeat!r}")

    grid = _lists(_table(data, "grid", src), src, "grid")
    zipped = _lists(_table(data, "zip", src), src, "zip")
    lengths = {len(v) for v in zipped.values()}
    if len(lengths) > 1:
        sizes = ", ".join(f"{k}: {len(v)}" for k, v in zipped.items())
        raise SweepError(f"{src}: zip: every list must have the same length, got {sizes}")
    random = _random(_table(data, "random", src), src)
    keys = list(grid) + list(zipped) + list(random)
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise SweepError(f"{src}: {dup[0]}: varied in more than one of [grid], [zip], [random]")

    metrics = {}
    for name, text in _table(data, "metrics", src).items():
        if not isinstance(text, str):
            raise SweepError(f"{src}: metrics.{name}: must be a string such as \"summary.sim_wall_s\", got {text!r}")
        try:
            metrics[name] = parse_metric(text).text
        except ValueError as e:
            raise SweepError(f"{src}: metrics.{name}: {e}") from None

    base = _check_scene(scene, src, fixed, keys, grid, zipped, random)
    probes = {p.name for p in base.probe}
    for name, text in metrics.items():
        probe = parse_metric(text).probe
        if probe is not None and probe not in probes:
            raise SweepError(f"{src}: metrics.{name}: no probe {probe!r} in {scene.name} "
                             f"(probes: {', '.join(sorted(probes)) or 'none'})")

    combos = _expand(grid, zipped, random, repeat)
    width = max(4, len(str(len(combos) - 1)))
    runs = [Run(f"{n:0{width}d}", params) for n, params in enumerate(combos)]
    parameters = keys + (["repeat"] if repeat > 1 else [])
    return SweepSpec(path=path, scene=scene, fixed=fixed, metrics=metrics, runs=runs, parameters=parameters)


def sweep_function(make: Callable[..., Any], grid: Optional[dict] = None, zip: Optional[dict] = None,
                   metrics: Optional[dict] = None, repeat: int = 1, name: Optional[str] = None) -> SweepSpec:
    """A sweep whose run scenes come from ``make(**params)``: a SceneSpec, or a dict of scene tables.

    ``grid`` and ``zip`` map ``make``'s argument names to lists of values and combine as in a
    sweep file; ``metrics`` maps column names to metric texts.  ``make`` is called here, once a
    run, and each run's scene travels to its process as data.  A :class:`SceneError` from
    ``make`` (or from the scene it returns) makes that run a row with status ``invalid``.
    """
    name = name or getattr(make, "__name__", "sweep").strip("<>") or "sweep"
    src = f"<sweep {name!r}>"
    grid, zipped = _lists(dict(grid or {}), src, "grid"), _lists(dict(zip or {}), src, "zip")
    if len({len(v) for v in zipped.values()}) > 1:
        raise SweepError(f"{src}: zip: every list must have the same length")
    if not isinstance(repeat, int) or isinstance(repeat, bool) or repeat < 1:
        raise SweepError(f"{src}: repeat: must be an integer >= 1, got {repeat!r}")
    parsed = {}
    for key, text in (metrics or {}).items():
        try:
            parsed[key] = parse_metric(text).text
        except ValueError as e:
            raise SweepError(f"{src}: metrics.{key}: {e}") from None
    combos = _expand(grid, zipped, {}, repeat)
    width = max(4, len(str(len(combos) - 1)))
    runs = [Run(f"{n:0{width}d}", params) for n, params in enumerate(combos)]
    scenes = {}
    for run in runs:
        try:
            made = make(**{k: v for k, v in run.params.items() if k != "repeat"})
            made = made if isinstance(made, SceneSpec) else make_scene(f"{name}_{run.id}", **made)
            scenes[run.id] = scene_data(made)
        except SceneError as e:
            scenes[run.id] = {"invalid": str(e)}
    parameters = list(grid) + list(zipped) + (["repeat"] if repeat > 1 else [])
    return SweepSpec(path=Path(f"{name}.py").resolve(), scene=Path(), fixed=[], metrics=parsed, runs=runs,
                     parameters=parameters, scenes=scenes)


def _known(data: dict, allowed, src: str, where: str) -> None:
    for key in data:
        if key not in allowed:
            raise SweepError(f"{src}: {where}{key}: unknown key; allowed here: {', '.join(allowed)}")


def _table(data: dict, key: str, src: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise SweepError(f"{src}: {key}: must be a table ([{key}]) of key paths, got {value!r}")
    return value


def _lists(table: dict, src: str, where: str) -> Dict[str, list]:
    for key, values in table.items():
        if not isinstance(values, list) or not values:
            raise SweepError(f"{src}: {where}.{key}: must be a non-empty list of values, got {values!r}")
    return dict(table)


def _random(table: dict, src: str) -> Dict[str, Any]:
    """``[random]``: ``n`` samples, ``seed``, and key path -> ``[lo, hi]`` or an inline table."""
    if not table:
        return {}
    n, seed = table.get("n"), table.get("seed", 0)
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise SweepError(f"{src}: random.n: missing or not an integer >= 1 (number of samples), got {n!r}")
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise SweepError(f"{src}: random.seed: must be an integer, got {seed!r}")
    ranges = {k: v for k, v in table.items() if k not in RANDOM_KEYS}
    if not ranges:
        raise SweepError(f"{src}: random: give at least one key path to sample besides n and seed")
    rng = np.random.default_rng(seed)
    samples = {}
    for key, r in ranges.items():
        samples[key] = _sample(rng, r, n, f"{src}: random.{key}")
    return samples


def _sample(rng, r, n: int, where: str) -> list:
    """``n`` values for one key: ``[lo, hi]`` uniform, or ``{min, max, log, int}``, or ``{choices}``."""
    if isinstance(r, list):
        r = {"min": r[0], "max": r[1]} if len(r) == 2 else r
    if not isinstance(r, dict):
        raise SweepError(f"{where}: must be [min, max], {{ min = , max = , log = true, int = true }} or "
                         f"{{ choices = [...] }}, got {r!r}")
    if "choices" in r:
        _known(r, ("choices",), where, "")
        choices = r["choices"]
        if not isinstance(choices, list) or not choices:
            raise SweepError(f"{where}.choices: must be a non-empty list, got {choices!r}")
        return [choices[i] for i in rng.integers(0, len(choices), n)]
    _known(r, ("min", "max", "log", "int"), where + ".", "")
    lo, hi, log, as_int = r.get("min"), r.get("max"), r.get("log", False), r.get("int", False)
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (lo, hi)) or not lo <= hi:
        raise SweepError(f"{where}: min and max must be numbers with min <= max, got {lo!r}, {hi!r}")
    if log and lo <= 0:
        raise SweepError(f"{where}: log = true needs min > 0, got {lo!r}")
    if log:
        values = np.exp(rng.uniform(math.log(lo), math.log(hi), n))
    else:
        values = rng.uniform(lo, hi, n)
    return [int(round(v)) for v in values] if as_int else [float(v) for v in values]


def _expand(grid: dict, zipped: dict, random: dict, repeat: int) -> List[Dict[str, Any]]:
    blocks: List[List[Tuple[Tuple[str, Any], ...]]] = []
    if grid:
        blocks.append([tuple(zip(grid, values)) for values in itertools.product(*grid.values())])
    for table in (zipped, random):
        if table:
            blocks.append([tuple(zip(table, values)) for values in zip(*table.values())])
    combos = []
    for parts in itertools.product(*blocks):
        params = dict(kv for part in parts for kv in part)
        for r in range(repeat):
            combos.append({**params, "repeat": r} if repeat > 1 else dict(params))
    return combos


def _check_scene(scene: Path, src: str, fixed: List[str], keys: List[str], grid: dict, zipped: dict,
                 random: dict):
    """Load the scene with ``[set]``; each varied key path must name a key the scene format has.

    A bad *path* (no such body, unknown key) is an error here; a bad *value* is left to its run,
    which records it as a row with status ``invalid``.
    """
    if not scene.is_file():
        raise SweepError(f"{src}: scene: {scene}: file not found")
    try:
        raw = read_toml(scene)
        base = parse_scene(apply_overrides(raw, fixed, source=f"{src}: set"), str(scene))
    except SceneError as e:
        raise SweepError(f"{src}: set: {e}") from None
    first = {**{k: v[0] for k, v in grid.items()}, **{k: v[0] for k, v in zipped.items()},
             **{k: v[0] for k, v in random.items()}}
    for key in keys:
        try:
            data = apply_overrides(read_toml(scene), fixed + [f"{key}={toml_value(first[key])}"],
                                   source=f"{src}:")
            parse_scene(data, str(scene))
        except SceneError as e:
            text = str(e)
            if f"{src}:" in text or ": unknown key;" in text:
                raise SweepError(f"{src}: {key}: not a key of {scene.name} ({text.split(': ', 2)[-1]})") from None
    return base
