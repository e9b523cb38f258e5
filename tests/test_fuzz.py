"""Property-based and fuzz tests: bad or random input never crashes softbody.

Random scenes within (and just outside) the schema either build or fail with one SceneError
line; random byte corruptions of scene and mesh files never raise anything else; random
runnable scenes go through ``softbody.cli.main`` in-process and exit 0, 2 or 3 with one
error line, and what they write reopens with pyvista.  Every target is derandomized.

Every target runs 200 examples but the in-process run target, which runs 40 (``SOFTBODY_FUZZ_RUNS``
sets another count: run more locally, for instance 1000 before a release).  That target costs
~0.6 s an example here, most of it Taichi compiling the example's kernels: each run starts from a
fresh Taichi runtime (as ``softbody run`` in a process of its own), so a scene structure seen before loads its kernels from the offline cache.
"""
import math
import os
import warnings

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from softbody.builders.meshfile import MeshError, load_mesh
from softbody.model import Model
from softbody.scene import SceneError, load_scene
from softbody.simulation import StabilityWarning, plan_timing
from softbody.stability import estimate

FAST = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
RUNS = settings(FAST, max_examples=int(os.environ.get("SOFTBODY_FUZZ_RUNS", "40")))


# ----------------------------------------------------------------------------- TOML writing
def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"


def to_toml(scene: dict) -> str:
    """A scene dict as TOML: plain tables, then arrays of tables."""
    lines = []
    for key, value in scene.items():
        items = value if isinstance(value, list) else [value]
        for item in items:
            lines.append(f"[[{key}]]" if isinstance(value, list) else f"[{key}]")
            lines += [f"{k} = {toml_value(x)}" for k, x in item.items()]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- strategies
def sometimes(good, bad):
    """Mostly ``good`` values, now and then ``bad`` ones (out of range or of the wrong type)."""
    return st.one_of(good, good, good, bad)


num = st.floats(allow_nan=True, allow_infinity=True, width=32)
vec3 = st.lists(st.floats(-2, 2), min_size=3, max_size=3)
positive = lambda lo, hi: sometimes(st.floats(lo, hi), st.one_of(num, st.just(0.0), st.just("1")))  # noqa: E731


@st.composite
def scenes(draw, runnable=False):
    """Random scenes; ``runnable`` keeps to few kernel shapes (rope, maybe one sphere) and tiny sizes."""
    if runnable:
        sim = {"duration": draw(st.floats(0.005, 0.03)), "frame_rate": 200.0,
               "dt": draw(st.one_of(st.just("auto"), st.floats(1e-4, 5e-3)))}
        body = {"type": "rope", "name": "r", "start": draw(vec3), "end": draw(vec3),
                "nodes": draw(st.integers(2, 6)), "stiffness": draw(st.floats(1.0, 1e4)),
                "damping": draw(st.floats(0.0, 10.0)), "mass": draw(st.floats(0.01, 10.0)),
                "radius": draw(st.floats(0.0, 0.1)), "velocity": draw(vec3), "pin": draw(st.sampled_from([[], ["start"]]))}
        scene = {"simulation": sim, "body": [body]}
        if draw(st.booleans()):
            scene["collider"] = [{"shape": "sphere", "center": draw(vec3), "radius": draw(st.floats(0.05, 1.0)),
                                  "stiffness": draw(st.floats(10.0, 1e5)), "friction": draw(st.floats(0, 1))}]
        return scene
    sim = {"duration": draw(positive(1e-3, 0.05)),
           "dt": draw(sometimes(st.one_of(st.just("auto"), st.floats(1e-5, 1e-2)), st.one_of(num, st.just("x")))),
           "integrator": draw(sometimes(st.sampled_from(["symplectic_euler", "verlet", "rk4", "implicit_euler",
                                                         "explicit_euler"]), st.just("leapfrog")))}
    kind = draw(st.sampled_from(["points", "rope", "cloth", "block"]))
    body = {"type": kind, "stiffness": draw(positive(1.0, 1e5)), "damping": draw(sometimes(st.floats(0, 10), num))}
    if kind == "points":
        n = draw(st.integers(1, 4))
        body["positions"] = draw(st.lists(sometimes(vec3, st.lists(num, max_size=4)), min_size=n, max_size=n))
        body["springs"] = draw(st.lists(st.lists(st.integers(-1, 4), min_size=2, max_size=2), max_size=3))
    elif kind == "rope":
        body.update(start=draw(vec3), end=draw(vec3), nodes=draw(sometimes(st.integers(2, 8), st.integers(-2, 1))))
    else:
        dims = 2 if kind == "cloth" else 3
        body["size"] = draw(st.lists(positive(0.1, 2.0), min_size=dims, max_size=dims))
        body["resolution"] = draw(st.lists(sometimes(st.integers(2, 5), st.integers(-1, 1)), min_size=dims,
                                           max_size=dims))
    if draw(st.booleans()):
        body["mass"] = draw(positive(0.01, 10.0))
    if draw(st.booleans()):
        body[draw(st.sampled_from(["stifness", "colour", "pins"]))] = 1  # a typo
    scene = {"simulation": sim, "body": [body]}
    if draw(st.booleans()):
        scene["collider"] = [draw(st.one_of(
            st.fixed_dictionaries({"shape": st.just("plane"), "normal": sometimes(vec3, st.just([0, 0, 0]))}),
            st.fixed_dictionaries({"shape": st.just("sphere"), "center": vec3, "radius": positive(0.05, 1.0)}),
            st.fixed_dictionaries({"shape": st.just("box"), "center": vec3,
                                   "half_extents": st.lists(positive(0.05, 1.0), min_size=3, max_size=3)})))]
    return scene


def build(path):
    """Everything before Taichi: load, build the model, estimate stability, plan the steps."""
    from softbody import integrators

    spec = load_scene(path)
    model = Model.from_scene(spec)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plan_timing(model.settings, estimate(model, integrators.get(spec.simulation.integrator).omega_h_limit))


def assert_one_line(e: Exception, path) -> None:
    text = str(e)
    assert "\n" not in text and text.strip(), repr(text)
    assert "Traceback" not in text


# ----------------------------------------------------------------------------- targets
@FAST
@given(scene=scenes())
def test_random_scenes_build_or_fail_in_one_line(scene, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(to_toml(scene))
    try:
        build(path)
    except SceneError as e:
        assert_one_line(e, path)


GOOD_SCENE = """[simulation]
duration = 0.02
dt = 1e-3
integrator = "verlet"
[[body]]
name = "sheet"
type = "cloth"
size = [1.0, 0.5]
resolution = [4, 3]
pin = ["corners"]
stiffness = 500.0
[[collider]]
shape = "sphere"
center = [0.5, -0.5, 0.2]
radius = 0.3
[[probe]]
body = "sheet"
node = 3
"""


@st.composite
def corruptions(draw, data: bytes):
    """``data`` with a few random byte edits: overwrite, insert, delete, or a truncation."""
    data = bytearray(data)
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["set", "insert", "delete", "truncate"]))
        i = draw(st.integers(0, max(len(data) - 1, 0)))
        if op == "set" and data:
            data[i] = draw(st.integers(0, 255))
        elif op == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=8))
        elif op == "delete" and data:
            del data[i:i + draw(st.integers(1, 8))]
        elif op == "truncate":
            del data[i:]
    return bytes(data)


@FAST
@given(data=corruptions(GOOD_SCENE.encode()))
def test_corrupted_scene_files_never_crash(data, tmp_path):
    path = tmp_path / "s.toml"
    path.write_bytes(data)
    try:
        build(path)
    except SceneError as e:
        assert_one_line(e, path)


def _mesh_files():
    """Small valid meshes in several formats (meshio writes them), as (suffix, bytes)."""
    import tempfile
    from pathlib import Path

    import meshio

    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    tris = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])
    files = []
    with tempfile.TemporaryDirectory() as d:
        for suffix, kw in ((".obj", {}), (".stl", {"binary": False}), (".off", {}), (".ply", {"binary": True}),
                           (".vtu", {})):
            p = Path(d) / f"m{suffix}"
            meshio.write(p, meshio.Mesh(pts, [("triangle", tris)]), **kw)
            files.append((suffix, p.read_bytes()))
        p = Path(d) / "t.vtu"
        meshio.write(p, meshio.Mesh(pts, [("tetra", np.array([[0, 1, 2, 3]]))]))
        files.append((".vtu", p.read_bytes()))
    return files


MESHES = _mesh_files()


@FAST
@given(which=st.integers(0, len(MESHES) - 1), seed=st.randoms(use_true_random=False), data=st.data())
def test_corrupted_mesh_files_never_crash(which, seed, data, tmp_path):
    suffix, good = MESHES[which]
    path = tmp_path / f"m{suffix}"
    path.write_bytes(data.draw(corruptions(good)))
    try:
        mesh = load_mesh(path)
    except MeshError as e:
        assert_one_line(e, path)
    else:
        assert np.isfinite(mesh.points).all() and mesh.cells
        for c in mesh.cells.values():
            assert c.min() >= 0 and c.max() < len(mesh.points)


@RUNS
@given(scene=scenes(runnable=True))
def test_random_runs_exit_cleanly_and_reopen(scene, tmp_path, capsys):
    import pyvista as pv

    from softbody.cli import main

    path, out = tmp_path / "s.toml", tmp_path / "out"
    path.write_text(to_toml(scene))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StabilityWarning)
        rc = main(["run", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc in (0, 2, 3), err
    assert "Traceback" not in err
    assert len([line for line in err.splitlines() if line.startswith("error:")]) == (rc != 0), err
    if rc == 2:
        return
    reader = pv.get_reader(str(out / "s.pvd"))
    assert len(reader.time_values) >= 1
    for k in range(len(reader.time_values)):
        reader.set_active_time_point(k)
        blocks = reader.read()
        assert blocks[0].n_points == scene["body"][0]["nodes"]
        if rc == 0:
            assert np.isfinite(blocks[0].points).all()
