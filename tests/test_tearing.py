"""Tearing (issue 17): a spring breaks for good above its tear strain.

Oracle: a rope of n springs (stiffness k, rest length L) pinned at the top holds a mass m at its
lower end.  At rest the top spring carries the whole weight below it, T = (m + n m_r) g (m_r: the
mass of each free rope node), so its strain is T / (k L); it breaks when T > k L tear_strain, i.e.
when m g exceeds k L tear_strain - n m_r g.  The rope starts unstretched and is let down to rest by
an overdamped, implicit (backward Euler) step, so the load grows to its static value without
overshoot: at 0.98 of the threshold mass it holds, at 1.02 the top spring (and only it) breaks.
"""
import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import Frames
from softbody.cli import main
from softbody.scene import parse_scene
from softbody.simulation import Simulation

G, K, L, N, M_ROPE, TEAR = 9.81, 1000.0, 0.1, 4, 0.01, 0.05
#: the tip mass at which the top spring reaches the tear strain at rest (kg)
M_STAR = (K * L * TEAR - N * M_ROPE * G) / G


def rope_holding(m: float, duration: float = 1.5) -> dict:
    """A vertical chain of N springs from a pinned node at y = 0, tip mass ``m`` (kg) on the last node."""
    positions = [[0.0, -L * i, 0.0] for i in range(N + 1)]
    masses = [1.0] + [M_ROPE] * (N - 1) + [M_ROPE + m]
    return {"simulation": {"duration": duration, "dt": 2e-3, "integrator": "implicit_euler", "precision": "f64",
                           "gravity": [0.0, -G, 0.0], "frame_rate": 20, "cg_tolerance": 1e-12,
                           "cg_max_iterations": 100},
            "body": [{"type": "points", "name": "rope", "positions": positions, "masses": masses, "pin": [0],
                      "springs": [[i, i + 1, K, 0.12 * K, L] for i in range(N)], "tear_strain": TEAR}],
            "probe": [{"name": "tip", "body": "rope", "node": N}]}


def test_rope_holds_below_and_breaks_above_the_tear_load():
    held = Simulation(parse_scene(rope_holding(0.98 * M_STAR)))
    result = held.run()
    assert result.summary["broken_springs"] == 0
    # at rest: spring i (from the top) carries the weight below it, stretched by T_i / k
    loads = [(0.98 * M_STAR + (N - i) * M_ROPE) * G for i in range(N)]
    assert result.probes["tip"][-1, 2] == pytest.approx(-(N * L + sum(loads) / K), abs=1e-7)
    assert loads[0] / (K * L) < TEAR < (1.02 * M_STAR + N * M_ROPE) * G / (K * L)

    torn = Simulation(parse_scene(rope_holding(1.02 * M_STAR)))
    result = torn.run()
    broken = torn.solver.damage.broken()
    assert result.summary["broken_springs"] == 1 and broken.tolist() == [True] + [False] * (N - 1)
    assert result.probes["tip"][-1, 2] < -1.0  # the rest of the rope falls away
    k = torn.fields.spring_k.to_numpy()[:torn.fields.n_csr]  # the field holds a bucket's rows (kernels/fields.py)
    assert k[0] == 0.0 and torn.fields.spring_c.to_numpy()[0] == 0.0 and np.all(k[1:] == K)


def test_energy_given_up_by_a_break_is_dissipated():
    """A stretched spring breaking at once: its elastic energy moves to the dissipated column."""
    data = {"simulation": {"duration": 0.05, "dt": 1e-3, "precision": "f64", "gravity": [0.0, 0.0, 0.0]},
            "body": [{"type": "points", "name": "p", "positions": [[0, 0, 0], [0.12, 0, 0]], "pin": [0],
                      "masses": [1.0, 1.0], "springs": [[0, 1, 500.0, 0.0, 0.1]], "tear_strain": 0.1}]}
    rec = Frames()
    Simulation(parse_scene(data)).run(observer=rec)
    e0, e1 = rec.energy[0], rec.energy[-1]
    assert e0[2] == pytest.approx(0.5 * 500.0 * 0.02 ** 2, rel=1e-12) and e1[2] == 0.0
    assert e1[4] == pytest.approx(e0[2], rel=1e-12) and e1[0] == 0.0  # it snapped before it could pull


CLOTH = """[simulation]
duration = {duration}
dt = 2e-4
frame_rate = 50
precision = "f64"
execution = "{execution}"
gravity = [0.0, -9.81, 0.0]

[[body]]
name = "sheet"
type = "cloth"
origin = [-0.5, 0.0, -0.5]
size = [1.0, 1.0]
resolution = [24, 24]
mass = 0.2
stiffness = 400.0
damping = 0.02
radius = 0.02
tear_strain = 0.15
{extra}
shear = {{ stiffness = 100.0, tear_strain = 0.3 }}
pin = ["edge_left", "edge_right"]

[[collider]]
name = "ball"
shape = "sphere"
center = [0.0, 0.4, 0.0]
radius = 0.15
velocity = [0.0, -3.0, 0.0]
stiffness = 2e4
"""


def cli(capsys, *args):
    rc = main([str(a) for a in args])
    return rc, capsys.readouterr().err.strip().splitlines()


#: the body keys the team and resume runs add: the structural springs also flow
YIELD = "yield_strain = 0.08\nplastic_rate = 5.0"


def run_cloth(tmp_path, capsys, name, execution="auto", duration=0.3, *extra, keys=""):
    scene = tmp_path / f"{name}.toml"
    scene.write_text(CLOTH.format(execution=execution, duration=duration, extra=keys))
    out = tmp_path / name
    rc, err = cli(capsys, "run", scene, "--out", out, "--quiet", *extra)
    assert rc == 0, err
    return out


def frames_of(out):
    return sorted((out / "frames").glob("sheet_*.vtu"))


def test_torn_sheet_frames_open_and_the_count_is_written(tmp_path, capsys):
    import meshio
    import pyvista as pv

    out = run_cloth(tmp_path, capsys, "torn")
    summary = json.loads((out / "summary.json").read_text())
    table = np.genfromtxt(out / "energy.csv", delimiter=",", names=True)
    assert summary["broken_springs"] > 20 and table["broken"][-1] == summary["broken_springs"]
    assert table["broken"][0] == 0 and np.all(np.diff(table["broken"]) >= 0)  # breaks are for good
    files = [d.get("file") for d in ET.parse(out / "torn.pvd").getroot().iter("DataSet") if d.get("name") == "sheet"]
    assert len(files) == len(table) == len(frames_of(out))
    first, last = meshio.read(frames_of(out)[0]), meshio.read(frames_of(out)[-1])
    n_tri = len(first.cells_dict["triangle"])
    assert n_tri == 2 * 23 * 23 and len(last.cells_dict["triangle"]) < n_tri
    for f in frames_of(out):  # every frame is a mesh ParaView's reader opens
        grid = pv.read(f)
        assert grid.n_points == 24 * 24 and grid.n_cells > 0
    # the cells left hold no broken spring: each triangle edge is still within the tear strain ...
    tris, x = last.cells_dict["triangle"], last.points
    h = 1.0 / 23
    for a, b in ((0, 1), (1, 2), (0, 2)):
        edge = np.linalg.norm(x[tris[:, a]] - x[tris[:, b]], axis=1)
        rest = np.where(np.isclose(np.linalg.norm(first.points[tris[:, a]] - first.points[tris[:, b]], axis=1), h),
                        h, h * np.sqrt(2))
        limit = np.where(rest == h, 1.15, 1.3)
        assert np.all(edge / rest <= limit * 1.05)  # (a step after the last check: a little slack)


def test_team_and_serial_runs_tear_the_same_bits(tmp_path, capsys):
    serial = run_cloth(tmp_path, capsys, "serial", "serial", 0.16, keys=YIELD)
    team = run_cloth(tmp_path, capsys, "team", "parallel", 0.16, keys=YIELD)
    s_sum, t_sum = (json.loads((o / "summary.json").read_text()) for o in (serial, team))
    assert s_sum["execution"] == "serial" and t_sum["execution"] == "parallel"
    assert s_sum["broken_springs"] == t_sum["broken_springs"] > 0
    assert s_sum["plastic_springs"] == t_sum["plastic_springs"] > 0
    assert (serial / "energy.csv").read_bytes() == (team / "energy.csv").read_bytes()
    for a, b in zip(frames_of(serial), frames_of(team)):
        assert a.read_bytes() == b.read_bytes(), a.name


def test_resume_after_a_break_is_bit_identical(tmp_path, capsys):
    whole = run_cloth(tmp_path, capsys, "whole", "auto", 0.24, keys=YIELD)
    part = run_cloth(tmp_path, capsys, "part", "auto", 0.18, "--checkpoint-every", "0.06", keys=YIELD)
    summary = json.loads((part / "summary.json").read_text())
    # the checkpoint holds broken springs, and more break after it
    assert 0 < summary["broken_springs"] < json.loads((whole / "summary.json").read_text())["broken_springs"]
    with np.load(part / "checkpoint.npz") as z:
        assert z["damage/spring_broken"].sum() == summary["broken_springs"]
        assert summary["plastic_springs"] > 0 and "damage/spring_rest" in z.files
    scene = tmp_path / "part.toml"
    rc, err = cli(capsys, "run", scene, "--out", part, "--quiet", "--resume", "--set", "simulation.duration=0.24")
    assert rc == 0, err
    assert (part / "energy.csv").read_bytes() == (whole / "energy.csv").read_bytes()
    for a, b in zip(frames_of(whole), frames_of(part), strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


@pytest.mark.parametrize("key, value, message", [
    ("tear_strain", -0.1, "greater than 0"),
    ("yield_strain", 0.1, "go together"),
    ("plastic_rate", "fast", "valid number"),
])
def test_bad_damage_keys_are_one_line_exit_2(tmp_path, capsys, key, value, message):
    scene = tmp_path / "bad.toml"
    text = CLOTH.format(execution="auto", duration=0.1, extra="").replace("tear_strain = 0.15", f"{key} = {value!r}".replace("'", '"'))
    scene.write_text(text)
    rc, err = cli(capsys, "run", scene, "--out", tmp_path / "o", "--quiet")
    assert rc == 2 and len(err) == 1 and key in err[0] and message in err[0], err


def test_family_keys_override_the_body_and_damaged_bodies_stay_off_the_stencils(monkeypatch):
    """A cloth's shear and bend tables set their own family's keys; zero-rest bending springs never tear;
    with the stencil path on, a body that tears keeps its springs on the CSR path."""
    from softbody.builders import SPRING_KINDS, stencil
    from softbody.model import Model

    monkeypatch.setattr(stencil, "ENABLED", True)
    cloth = {"type": "cloth", "size": [1.0, 1.0], "resolution": [5, 5], "tear_strain": 0.2,
             "shear": {"stiffness": 10.0, "tear_strain": 0.4}, "bend": {"stiffness": 5.0, "yield_strain": 0.05,
                                                                     "plastic_rate": 3.0}}
    plain = {"type": "cloth", "size": [1.0, 1.0], "resolution": [5, 5], "origin": [0, 2, 0]}
    model = Model.from_scene(parse_scene({"simulation": {"duration": 0.1}, "body": [cloth, plain]}))
    kind = np.concatenate([b.spring_kind for b in model.bodies])
    table, first = model.spring_damage, slice(0, model.bodies[0].n_springs)
    for name, row in (("structural", [0.2, np.inf, 0.0]), ("shear", [0.4, np.inf, 0.0]), ("bend", [0.2, 0.05, 3.0])):
        rows = table[first][kind[first] == SPRING_KINDS.index(name)]
        assert len(rows) and np.all(rows == row), name
    assert np.all(np.isinf(table[model.bodies[0].n_springs:, 0]))  # the plain cloth neither tears nor yields
    assert model.tears and model.yields
    assert not model.stencils.structured[first].any() and model.stencils.structured[first.stop:].all()
    bent = {"type": "cloth", "size": [1.0, 1.0], "resolution": [5, 5], "tear_strain": 0.2,
            "material": {"areal_density": 0.1, "stretch_modulus": 100.0, "bending_rigidity": 1e-3}}
    model = Model.from_scene(parse_scene({"simulation": {"duration": 0.1}, "body": [bent]}))
    zero = model.spring_rest == 0
    assert zero.any() and np.all(np.isinf(model.spring_damage[zero, 0])) and np.all(model.spring_damage[~zero, 0] == 0.2)


def test_a_broken_spring_takes_out_exactly_the_cells_holding_both_its_nodes():
    """Blocks (hexahedra) and ropes (lines): the cells left out are those with both ends of a broken spring."""
    from softbody.io.writer import TornCells
    from softbody.model import Model

    block = {"type": "block", "size": [1.0, 1.0, 1.0], "resolution": [3, 3, 3], "tear_strain": 0.5}
    rope = {"type": "rope", "start": [0, 0, 0], "end": [1, 0, 0], "nodes": 4, "tear_strain": 0.5}
    model = Model.from_scene(parse_scene({"simulation": {"duration": 0.1}, "body": [block, rope]}))
    torn = TornCells(model)
    hexes = model.bodies[0].cells["hexahedron"]
    rng = np.random.default_rng(1)
    for s in rng.choice(model.bodies[0].n_springs, 20, replace=False):
        broken = np.zeros(model.n_springs, bool)
        broken[s] = True
        a, b = model.spring_ij[s]
        holds = np.isin(hexes, a).any(1) & np.isin(hexes, b).any(1)
        kept = torn.cells(0, broken)
        assert holds.any() and len(kept["hexahedron"]) == len(hexes) - holds.sum()
        assert not (np.isin(kept["hexahedron"], a).any(1) & np.isin(kept["hexahedron"], b).any(1)).any()
        assert np.array_equal(torn.cells(1, broken)["line"], model.bodies[1].cells["line"])  # the rope is whole
    broken = np.zeros(model.n_springs, bool)
    broken[-2] = True  # the rope's middle spring: its line goes, the two others stay
    lines = torn.cells(1, broken)["line"]
    assert lines.tolist() == [[0, 1], [2, 3]]
    broken[model.bodies[0].n_springs:] = True  # every rope spring: the nodes as vertices
    left = torn.cells(1, broken)
    assert list(left) == ["vertex"] and left["vertex"].ravel().tolist() == [0, 1, 2, 3]
