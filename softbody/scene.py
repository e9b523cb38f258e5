"""Scene files (TOML) -> a frozen, validated :class:`SceneSpec`.

The schema is strict: an unknown key, a wrong type or a value out of range is a
:class:`SceneError` whose one-line message names the file, the key path
(``body[2].stiffness``), what is allowed and what was given.  Nothing here imports
Taichi.  The format is documented in ``docs/scene-format.md``.
"""
from __future__ import annotations

import functools
import sys
import typing
from pathlib import Path
from typing import Any, List, Union

from pydantic import BaseModel, PrivateAttr, ValidationError, model_validator
from typing_extensions import Annotated

from .errors import SceneError, located  # noqa: F401  (SceneError is re-exported: softbody.scene.SceneError)
from .specs import (INTEGRATORS, AirSpec, BodySpec, BoxSpec, ColliderSpec, ImpulseSpec, JointSpec,  # noqa: F401
                    ProbeSpec, RigidSpec, SimulationSpec, _LocatedError, _Strict)  # (INTEGRATORS, BoxSpec: re-exported)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.9/3.10 only
    import tomli as tomllib


class SceneSpec(_Strict):
    """A whole scene: simulation settings, bodies, colliders and probes."""

    description: str = ""
    simulation: SimulationSpec
    body: List[BodySpec] = []
    collider: List[ColliderSpec] = []
    probe: List[ProbeSpec] = []
    rigid: List[RigidSpec] = []
    joint: List[JointSpec] = []
    impulse: ImpulseSpec = ImpulseSpec()
    air: AirSpec = AirSpec()

    @model_validator(mode="before")
    @classmethod
    def _default_names(cls, data):
        if isinstance(data, dict):
            for key, kind in (("body", "type"), ("collider", "shape"), ("probe", "body"), ("rigid", "shape"),
                              ("joint", "type")):
                items = data.get(key)
                if isinstance(items, list):
                    for n, item in enumerate(items):
                        if isinstance(item, dict) and "name" not in item:
                            item["name"] = f"{item.get(kind, key)}{n}"
        return data

    @model_validator(mode="after")
    def _cross_refs(self):
        if not self.body and not self.rigid:
            raise _LocatedError("body", "a scene needs at least one [[body]] or [[rigid]]")
        for key in ("body", "collider", "probe", "rigid", "joint"):
            seen = set()
            for n, item in enumerate(getattr(self, key)):
                if item.name in seen:
                    raise _LocatedError(f"{key}[{n}].name", f"duplicate name {item.name!r}; names must be unique")
                seen.add(item.name)
        names = [b.name for b in self.body]
        for n, p in enumerate(self.probe):
            if p.body not in names:
                raise _LocatedError(f"probe[{n}].body", f"no body named {p.body!r}; bodies: {', '.join(names)}")
        rigids = [r.name for r in self.rigid]
        for n, j in enumerate(self.joint):
            for end in ("a", "b"):
                e = getattr(j, end)
                if e.rigid is not None and e.rigid not in rigids:
                    raise _LocatedError(f"joint[{n}].{end}.rigid", f"no rigid body named {e.rigid!r}; rigid bodies: "
                                        f"{', '.join(rigids) or 'none'}")
                if e.body is not None and e.body not in names:
                    raise _LocatedError(f"joint[{n}].{end}.body", f"no body named {e.body!r}; bodies: "
                                        f"{', '.join(names) or 'none'}")
        return self

    def colors(self) -> dict:
        """Name -> colour of the bodies, colliders and rigid bodies that give a ``color`` (for pictures)."""
        return {item.name: item.color for key in ("body", "collider", "rigid") for item in getattr(self, key)
                if item.color is not None}

    _name: str = PrivateAttr("scene")
    _base_dir: Path = PrivateAttr(Path("."))
    _source: str = PrivateAttr("<scene>")

    @property
    def name(self) -> str:
        """The scene's name (the file's stem), used for output names."""
        return self._name

    @property
    def base_dir(self) -> Path:
        """Folder that relative paths in the scene are resolved against."""
        return self._base_dir

    @property
    def source(self) -> str:
        """Where the scene came from (file path), for error messages."""
        return self._source

    def error(self, path: str, message: str) -> SceneError:
        """A :class:`SceneError` located at ``path`` in this scene's file."""
        return located(self._source, path, message)


# ----------------------------------------------------------------------------- loading

#: a file's text -> its parsed TOML, kept: a sweep reads its scene file once a run
_TOML: dict = {}


def read_toml(path: Union[str, Path]) -> dict:
    """Parse a TOML file into a dict (a fresh copy each call); a missing or malformed file is a :class:`SceneError`."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise SceneError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise SceneError(f"{path}: is a directory, expected a .toml scene file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(f"{path}: cannot read scene file ({e})") from None
    if text not in _TOML:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise SceneError(f"{path}: malformed TOML: {e}") from None
        if len(_TOML) > 64:
            _TOML.clear()
        _TOML[text] = data
    return _copy_toml(_TOML[text])


def _copy_toml(value):
    """A fresh copy of parsed TOML (tables and arrays copied, the rest immutable: text, numbers, dates)."""
    if isinstance(value, dict):
        return {k: _copy_toml(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy_toml(v) for v in value]
    return value


def apply_overrides(data: dict, overrides: typing.Iterable[str], source: str = "--set") -> dict:
    """Apply ``key.path=value`` overrides to raw scene data (before validation).

    ``simulation.dt=2e-4`` sets a table key; ``body.sheet.stiffness=500`` addresses the body
    named ``sheet`` (``body.0.stiffness`` addresses it by index).  The value is read as a TOML
    value, falling back to a plain string (``simulation.dt=auto``).  A mapping
    ``{"simulation.dt": 2e-4}`` works too (values as Python numbers, strings, booleans, lists).
    """
    if isinstance(overrides, typing.Mapping):
        import json

        overrides = [f"{k}={json.dumps(v)}" for k, v in overrides.items()]
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise SceneError(f"{source} {item!r}: expected key.path=value")
        value = _override_value(raw)
        parts = key.split(".")
        node: Any = data
        for n, part in enumerate(parts[:-1]):
            if isinstance(node, list):
                node = _find_item(node, part, ".".join(parts[: n + 1]), source, item)
            else:
                node = node.setdefault(part, {})
                if not isinstance(node, (dict, list)):
                    raise SceneError(f"{source} {item!r}: {'.'.join(parts[: n + 1])} is not a table")
        if isinstance(node, list):
            raise SceneError(f"{source} {item!r}: name which item of {'.'.join(parts[:-1])} to set")
        node[parts[-1]] = value
    return data


def _override_value(raw: str):
    """An override's value: ``raw`` read as a TOML value, or the plain string (a fresh copy each call)."""
    return _copy_toml(_override_value_cached(raw))


@functools.lru_cache(maxsize=4096)
def _override_value_cached(raw: str):
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


def _find_item(items: list, part: str, where: str, source: str, item: str) -> dict:
    for entry in items:
        if isinstance(entry, dict) and entry.get("name") == part:
            return entry
    if part.isdigit() and int(part) < len(items):
        return items[int(part)]
    names = [e.get("name") for e in items if isinstance(e, dict) and "name" in e]
    raise SceneError(f"{source} {item!r}: no item {part!r} in {where.rsplit('.', 1)[0]}"
                     f" (names: {', '.join(map(str, names)) or 'none'}; or give an index)")


def parse_scene(data: dict, source: str = "<scene>") -> SceneSpec:
    """Validate raw scene data; errors are :class:`SceneError` naming ``source`` and the key path."""
    try:
        spec = SceneSpec.model_validate(data)
    except ValidationError as e:
        errors = sorted(e.errors(), key=lambda err: err["type"] != "extra_forbidden")
        raise SceneError(f"{source}: {_format_error(errors[0], data)}") from None
    except _LocatedError as e:  # pragma: no cover - pydantic wraps these, kept for safety
        raise SceneError(f"{source}: {e.path}: {e.message}") from None
    spec._source = source
    return spec


def load_scene(path: Union[str, Path], overrides: typing.Iterable[str] = ()) -> SceneSpec:
    """Read, override and validate a scene file.

    Examples
    --------
    >>> from softbody.scene import load_scene
    >>> spec = load_scene("examples/hanging_rope.toml", ["simulation.duration=0.5"])
    >>> spec.simulation.duration
    0.5
    """
    path = Path(path)
    data = apply_overrides(read_toml(path), overrides)
    spec = parse_scene(data, str(path))
    spec._name = path.stem
    spec._base_dir = path.parent
    return spec


def make_scene(name: str = "scene", base_dir: Union[str, Path] = ".", **tables: Any) -> SceneSpec:
    """Build a scene in Python: the tables and keys of a scene file, with the same validation.

    Each keyword is a top-level table of the scene format (``simulation``, ``body``,
    ``collider``, ``probe``, ``rigid``, ``joint``, ``impulse``, ``air``, ``description``) given as a dict,
    or a list of dicts for the ``[[...]]`` arrays.  Items may also be spec objects
    (``ClothSpec(...)``); tuples and NumPy arrays are taken as lists.  Unnamed items get the
    default names a file gives them (``cloth0``, ``plane0``), and a bad key or value is a
    :class:`SceneError` naming ``<python scene NAME>`` and the key path.  ``name`` names the
    output files; relative mesh paths are read from ``base_dir``.

    Examples
    --------
    >>> from softbody.scene import make_scene
    >>> scene = make_scene("drop", simulation={"duration": 0.5},
    ...                    body=[{"type": "cloth", "origin": [0, 1, 0], "size": [1, 1], "resolution": [8, 8]}],
    ...                    collider=[{"shape": "plane"}])
    >>> scene.body[0].name, scene.collider[0].name
    ('cloth0', 'plane0')
    """
    spec = parse_scene({k: _plain(v) for k, v in tables.items()}, f"<python scene {name!r}>")
    spec._name = str(name)
    spec._base_dir = Path(base_dir)
    return spec


def _plain(value: Any) -> Any:
    """``value`` as TOML would give it: dicts, lists and plain numbers (spec objects dumped, arrays listed)."""
    if isinstance(value, BaseModel):
        return value.model_dump(mode="python", exclude_unset=True)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):  # NumPy arrays and scalars
        return value.tolist()
    return value


def scene_data(scene: SceneSpec) -> dict:
    """A scene as JSON-ready data that :func:`scene_from_data` turns back into the same scene."""
    return {"name": scene.name, "base_dir": str(scene.base_dir), "source": scene.source,
            "scene": scene.model_dump(mode="json", exclude_unset=True)}


def scene_from_data(data: dict) -> SceneSpec:
    """The inverse of :func:`scene_data`."""
    spec = parse_scene(data["scene"], data["source"])
    spec._name, spec._base_dir = data["name"], Path(data["base_dir"])
    return spec


# ----------------------------------------------------------------------------- error text

def _format_error(err: dict, data: dict) -> str:
    loc = list(err["loc"])
    ctx = err.get("ctx") or {}
    inner = ctx.get("error")
    if isinstance(inner, _LocatedError):
        return f"{inner.path}: {inner.message}"
    field, owner, path = _walk(loc, data)
    where = path or "scene"
    unit = ((field.json_schema_extra or {}).get("unit") if field is not None else None)
    unit_txt = f" ({unit})" if unit else ""
    kind = err["type"]
    if kind == "extra_forbidden":
        allowed = ", ".join(owner.model_fields) if owner is not None else "see docs/scene-format.md"
        return f"{where}: unknown key; allowed here: {allowed}"
    if kind == "missing":
        return f"{where}: missing required key{unit_txt}"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        exp = ctx.get("expected_tags", "")
        tag = ctx.get("discriminator", "type").strip("'")
        return f"{where}.{tag}: must be one of {exp}" + (f", got {err['input'].get(tag)!r}"
                                                         if isinstance(err.get("input"), dict) and tag in err["input"] else "")
    if kind in ("too_short", "too_long"):
        lo, hi = _length_bounds(field)
        allowed = f"exactly {lo}" if lo == hi else f"{lo} to {hi}" if hi else f"at least {lo}"
        return f"{where}: must have {allowed} items{unit_txt}, got {err.get('input')!r}"
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
        return f"{where}: {msg}"
    msg = msg.replace("Input should be", "must be")
    got = err.get("input")
    return f"{where}: {msg}{unit_txt}, got {got!r}"


def _walk(loc: list, data: Any):
    """Follow a pydantic error location through the schema; returns (field, owner, path)."""
    cls: Any = SceneSpec
    field = None
    owner = None
    path = ""
    raw = data
    i = 0
    while i < len(loc):
        part = loc[i]
        if isinstance(part, int):
            path += f"[{part}]"
            raw = raw[part] if isinstance(raw, list) and part < len(raw) else None
            cls = _item_type(cls)
            if _is_union(cls) and isinstance(raw, dict):  # discriminated: next loc part is the tag
                if i + 1 < len(loc) and isinstance(loc[i + 1], str):
                    cls = _member(cls, loc[i + 1]) or cls
                    i += 1
        else:
            if isinstance(cls, type) and issubclass(cls, BaseModel):
                owner = cls
                field = cls.model_fields.get(part)
                cls = _strip(field.annotation) if field is not None else None
            else:
                cls = None
            path += ("." if path else "") + str(part)
            raw = raw.get(part) if isinstance(raw, dict) else None
        i += 1
    if loc and isinstance(loc[-1], str) and field is not None and loc[-1] not in (owner.model_fields if owner else {}):
        field = None
    return field, owner, path


def _length_bounds(field):
    lo = hi = None
    for meta in (field.metadata if field is not None else []):
        lo = getattr(meta, "min_length", lo)
        hi = getattr(meta, "max_length", hi)
    return lo, hi


def _strip(tp):
    while True:
        origin = typing.get_origin(tp)
        if origin is Annotated:
            tp = typing.get_args(tp)[0]
        elif origin is Union and type(None) in typing.get_args(tp):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            tp = args[0] if len(args) == 1 else Union[tuple(args)]
        else:
            return tp


def _item_type(tp):
    tp = _strip(tp)
    if typing.get_origin(tp) in (list, List):
        return _strip(typing.get_args(tp)[0])
    return tp


def _is_union(tp) -> bool:
    return typing.get_origin(tp) is Union


def _member(tp, tag: str):
    for m in typing.get_args(tp):
        m = _strip(m)
        if isinstance(m, type) and issubclass(m, BaseModel):
            for key in ("type", "shape"):
                f = m.model_fields.get(key)
                if f is not None and tag in typing.get_args(f.annotation):
                    return m
    return None
