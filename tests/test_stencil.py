"""Stencil springs of grid bodies (build/stencil.py, kernels/stencil.py) against the CSR path.

The same body run with its springs on stencils and with every spring on the CSR path must give the
same trajectory: the per-spring expressions are the same and a node sums its springs in the same
order (its neighbours' indices), so the two agree to rounding (asserted to 1e-12 in f64 and 1e-5
in f32, relative to the motion; 1e-4 for a body mixing both paths in f32); and the stencil path
repeats bit for bit serial or on a team.
"""
import numpy as np
import pytest

from softbody.builders import stencil
from softbody.scene import parse_scene
from conftest import Frames


@pytest.fixture(autouse=True)
def stencils_on(monkeypatch):
    """The stencil path is off by default (build/stencil.py ENABLED): these tests turn it on."""
    monkeypatch.setattr(stencil, "ENABLED", True)


def sim_of(data, stencils=True):
    from softbody.simulation import Simulation

    old = stencil.ENABLED
    stencil.ENABLED = stencils
    try:
        return Simulation(parse_scene(data))
    finally:
        stencil.ENABLED = old


def run(data, stencils=True):
    sim = sim_of(data, stencils)
    frames = Frames()
    result = sim.run(observer=frames)
    assert result.status == "ok", result.message
    return sim, frames


def scene(body, precision="f64", integrator="symplectic_euler", execution="auto", duration=0.2, **sim):
    return {"simulation": {"duration": duration, "dt": "auto", "frame_rate": 20, "precision": precision,
                           "integrator": integrator, "execution": execution, **sim},
            "body": [body]}


CLOTH = {"type": "cloth", "name": "c", "origin": [0, 0, 0], "size": [1.1, 1.3], "resolution": [12, 14],
         "node_mass": 0.01, "stiffness": 400.0, "damping": 0.05, "shear": {"stiffness": 100.0, "damping": 0.02},
         "bend": {"stiffness": 5.0}, "pin": ["corner_top_left", "corner_top_right"], "plane": "xz"}
BLOCK = {"type": "block", "name": "b", "origin": [0, 0.2, 0], "size": [0.3, 0.2, 0.25], "resolution": [5, 4, 6],
         "mass": 1.0, "stiffness": 2000.0, "damping": 0.5, "velocity": [0.3, -1.0, 0.2]}
ROPE = {"type": "rope", "name": "r", "start": [0, 0, 0], "end": [1, 0, 0.5], "nodes": 30, "mass": 0.3,
        "stiffness": 800.0, "damping": 0.1, "pin": ["start"]}
MATERIAL = {"type": "cloth", "name": "m", "origin": [0, 0, 0], "size": [1.0, 1.0], "resolution": [10, 10],
            "plane": "xz", "material": {"areal_density": 0.2, "stretch_modulus": 200.0, "damping_time": 1e-3},
            "pin": ["edge_bottom"]}


def test_benchmark_cloth_is_all_stencil():
    """Every spring of the benchmark cloth is on the stencil; a node's mask bits are its springs."""
    from softbody.bench import load_bench_scene, scene_overrides
    from softbody.model import Model

    model = Model.from_scene(load_bench_scene(scene_overrides(16)))
    st = model.stencils
    assert st.structured.all() and len(model.csr(True).spring) == 0
    assert len(st.groups) == 1 and [d[0] for d in st.groups[0]] == [-32, -17, -16, -15, -2, -1, 1, 2, 15, 16, 17, 32]
    bits = np.array([bin(m & ((1 << stencil.GROUP_SHIFT) - 1)).count("1") for m in st.node_mask])
    assert np.array_equal(bits, np.bincount(model.spring_ij.ravel(), minlength=model.n_nodes))
    assert (st.node_mask >> stencil.GROUP_SHIFT == 1).all()


def test_material_cloth_mixes_stencil_and_csr():
    """The sheet's border springs stand for one cell (half k): they stay on the CSR path, the rest are stencils."""
    from softbody.model import Model

    model = Model.from_scene(parse_scene(scene(MATERIAL)))
    csr = model.csr(True)
    k_inner = model.spring_k[model.stencils.structured]
    assert len(csr.spring) == 2 * 2 * 9  # the x springs of the first and last row, the y springs of the columns
    assert np.allclose(model.spring_k[csr.spring], 0.5 * model.spring_k[model.stencils.structured].max())
    assert len(np.unique(k_inner)) == 2  # edge and diagonal k
    assert len(model.csr(False).spring) == model.n_springs


def _compare(data, tol):
    _, on = run(data, True)
    _, off = run(data, False)
    scale = max(np.abs(on.x[-1] - on.x[0]).max(), 1e-9)
    for a, b in zip(on.x, off.x):
        assert np.abs(a - b).max() <= tol * scale
    vscale = max(np.abs(np.array(on.v)).max(), 1e-9)
    for a, b in zip(on.v, off.v):
        assert np.abs(a - b).max() <= tol * vscale
    e_on, e_off = np.array(on.energy), np.array(off.energy)
    assert np.allclose(e_on, e_off, rtol=tol, atol=tol * np.abs(e_off).max())
    return on, off


@pytest.mark.parametrize("body", [CLOTH, BLOCK, ROPE, MATERIAL], ids=["cloth", "block", "rope", "material"])
@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_stencil_path_equals_csr_path(body, precision):
    # a mixed body sums its stencil springs, then its CSR ones: in f32 that order's rounding grows
    # to ~2e-5 of the speeds in 200 steps (the others sum in the CSR path's order)
    tol = 1e-12 if precision == "f64" else 1e-4 if body is MATERIAL else 1e-5
    on, off = _compare(scene(body, precision), tol)
    assert np.abs(on.x[-1] - on.x[0]).max() > 1e-3  # it moved


@pytest.mark.parametrize("integrator", ["rk4", "verlet", "explicit_euler", "implicit_euler"])
def test_stencil_path_equals_csr_path_for_every_integrator(integrator):
    _compare(scene(CLOTH, "f64", integrator, duration=0.1), 1e-12)


def test_stencil_path_equals_csr_path_with_self_contact_and_a_collider():
    """Node-node contact skips pairs joined by a spring, stencil or CSR alike."""
    body = dict(CLOTH, self_collision=True, radius=0.03)
    data = scene(body, "f64", duration=0.3, node_contact_stiffness=500.0)
    data["collider"] = [{"shape": "sphere", "center": [0.5, -0.3, 0.6], "radius": 0.3, "stiffness": 1e3,
                         "friction": 0.2}]
    _compare(data, 1e-12)


@pytest.mark.parametrize("threads", [2, 5])
def test_stencil_path_repeats_bit_for_bit_serial_and_on_a_team(monkeypatch, threads):
    from softbody.integrators import base

    body = dict(CLOTH, resolution=[40, 30])  # blocks away from the borders run the vector code
    _, serial = run(scene(body, "f32", execution="serial", duration=0.1))
    monkeypatch.setattr(base, "team_size", lambda: threads)
    sim, team = run(scene(body, "f32", execution="parallel", duration=0.1))
    assert sim.integrator.team == threads
    for a, b in zip(serial.x, team.x):
        assert np.array_equal(a, b)
    for a, b in zip(serial.v, team.v):
        assert np.array_equal(a, b)


@pytest.mark.filterwarnings("ignore::softbody.simulation.StabilityWarning")  # the benchmark's fixed dt
def test_stencil_fields_fit_in_120_bytes_a_node():
    """The benchmark cloth on stencils holds its state, masses and masks in at most 120 B a node row (377 on CSR;
    its 4096 nodes take 8192 rows, kernels/fields.py "Bucketed fields")."""
    from softbody.bench import load_bench_scene, scene_overrides
    from softbody.simulation import Simulation

    sim = Simulation(load_bench_scene(scene_overrides(64)))
    assert sim.fields.nbytes() / sim.fields.rows <= 120
