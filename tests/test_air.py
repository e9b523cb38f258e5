"""Air on surface triangles: terminal velocity, the force on a plate held in wind at several angles,
gusts that repeat bit for bit, serial = parallel, nothing compiled without air, bad input refused."""
import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from softbody.builders.surface import gust_modes
from softbody.errors import SceneError
from softbody.scene import parse_scene


def simulation(data):
    from softbody.simulation import Simulation

    return Simulation(parse_scene(data))


def test_a_sheet_falling_flat_reaches_the_terminal_velocity():
    """m g = 1/2 rho C_d A v_t^2: v_t = sqrt(2 m g / (rho C_d A)), within 2 % (f64)."""
    rho, cd, sigma, g, size = 1.2, 1.0, 0.01, 9.81, 1.0
    sim = simulation({
        "simulation": {"duration": 0.4, "precision": "f64", "execution": "serial"},
        "air": {"density": rho},
        "body": [{"type": "cloth", "name": "s", "origin": [0, 1, 0], "size": [size, size], "resolution": [6, 6],
                  "plane": "xz", "air": {"drag": cd},
                  "material": {"areal_density": sigma, "stretch_modulus": 200.0, "bending_rigidity": 0.01}}]})
    m = sim.model.node_m
    state = sim.step(int(round(0.4 / sim.timing.dt)))  # 10 time constants v_t / g
    v = float((state.node_v[:, 1] * m).sum() / m.sum())  # the centre of mass's velocity
    v_t = math.sqrt(2 * m.sum() * g / (rho * cd * size * size))
    assert -v == pytest.approx(v_t, rel=0.02)


def plate_obj(path):
    """A 1 m x 0.5 m plate in the xz plane, one quad (two faces)."""
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 0 0.5\nv 0 0 0.5\nf 1 2 3 4\n")
    return str(path)


ANGLES = [15.0, 30.0, 60.0, 90.0]  # drag only: the normal model
MIXED = [20.0, 45.0]  # drag, lift and tangential drag


def plate_scene(file, gust=None):
    bodies = []
    for k, alpha in enumerate(ANGLES + MIXED):
        air = {"drag": 1.2} if k < len(ANGLES) else {"drag": 1.2, "lift": 0.7, "tangential_drag": 0.05}
        bodies.append({"type": "mesh", "name": f"p{k}", "file": file, "rotate": [0, 0, alpha],
                       "translate": [0, 2.0 * k, 0], "pin": [0, 1, 2, 3], "stiffness": 100.0, "air": air})
    air = {"density": 1.25, "wind": [8.0, 0.0, 0.0]}
    if gust is not None:
        air["gust"] = gust
    return {"simulation": {"duration": 1.0, "dt": 1e-3, "precision": "f64", "execution": "serial",
                           "gravity": [0, 0, 0]}, "air": air, "body": bodies}


def face_forces(sim):
    """Total air force on each body (the negative of its pins' reaction), from the latest face pass."""
    faces = sim.integrator.forces.faces
    f = faces.face_f.to_numpy()[:faces.n_faces]  # the field holds a bucket's rows (kernels/fields.py)
    body = np.searchsorted(sim.model.body_offset, faces.loads.tri[:, 0], side="right") - 1
    return np.array([f[body == b].sum(axis=0) for b in range(len(sim.model.bodies))])


def test_a_plate_held_in_wind_feels_the_drag_of_its_angle_of_attack(tmp_path):
    """Plate at angle alpha to a wind U x: normal force 1/2 rho C_d A U^2 sin(alpha), no force along the
    plate (normal model); with C_l and C_t the lift 1/2 rho C_l A U^2 sin cos across the wind and the
    tangential drag 1/2 rho C_t A (U cos)^2 along the plate's wind-wise direction."""
    sim = simulation(plate_scene(plate_obj(tmp_path / "plate.obj")))
    sim.step(2)
    force = face_forces(sim)
    q, area = 0.5 * 1.25 * 8.0 ** 2, 0.5
    for k, alpha in enumerate(ANGLES + MIXED):
        a = math.radians(alpha)
        n = np.array([-math.sin(a), math.cos(a), 0.0])  # the plate's normal (the y axis turned by alpha)
        along = np.array([math.cos(a), math.sin(a), 0.0])
        normal = -q * 1.2 * area * math.sin(a) * n
        if k < len(ANGLES):
            assert np.allclose(force[k], normal, rtol=1e-9, atol=1e-9), alpha
            assert force[k] @ n == pytest.approx(-q * 1.2 * area * math.sin(a), rel=1e-9)
            continue
        lift = -q * 0.7 * area * math.sin(a) * math.cos(a) * np.array([0.0, 1.0, 0.0])
        tangential = q * 0.05 * area * math.cos(a) ** 2 * along
        assert np.allclose(force[k], normal + lift + tangential, rtol=1e-9, atol=1e-9), alpha


def test_gusts_follow_their_formula_and_repeat_bit_for_bit(tmp_path):
    file = plate_obj(tmp_path / "plate.obj")
    gust = {"amplitude": 3.0, "period": 0.5, "seed": 7, "modes": 3, "wavelength": 4.0}
    sim = simulation(plate_scene(file, gust))
    loads = sim.model.surface_loads
    centres = sim.model.node_x[loads.tri].mean(axis=1)
    for steps in (1, 137):
        sim.step(steps)
        t = (sim.steps_done - 1) * sim.timing.dt  # the last face pass ran at the last step's start
        wind = loads.wind_at(centres, t)
        assert np.abs(wind - loads.wind).max() > 0.1  # the gust blows
        f = sim.integrator.forces.faces.face_f.to_numpy()[:len(loads.tri)]
        x = sim.model.node_x[loads.tri]
        nrm = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
        drag = -(loads.coef[:, :1] * 0.5 * np.linalg.norm(nrm, axis=1)[:, None])  # faces of the normal model
        unit = nrm / np.linalg.norm(nrm, axis=1)[:, None]
        v = -wind
        vn = np.einsum("ij,ij->i", v, unit)[:, None]
        expected = drag * np.linalg.norm(v, axis=1)[:, None] * vn * unit
        plain = np.arange(len(f)) < 2 * len(ANGLES)
        assert np.allclose(f[plain], expected[plain], rtol=1e-9, atol=1e-9)
    # the modes come from the seed alone (the flag below repeats a gusty run bit for bit)
    spec = parse_scene(plate_scene(file, gust)).air
    same, other = gust_modes(spec.gust, loads.wind), gust_modes(spec.gust.model_copy(update={"seed": 8}), loads.wind)
    assert all(np.array_equal(a, b) for a, b in zip(same, (loads.gust_amp, loads.gust_omega, loads.gust_k,
                                                            loads.gust_phase)))
    assert not np.allclose(same[3], other[3])
    rms = np.sqrt(np.mean([np.sum((loads.wind_at(np.zeros(3), t) - loads.wind) ** 2) for t in
                           np.linspace(0, 400, 40001)]))
    assert rms == pytest.approx(gust["amplitude"], rel=0.05)  # amplitude is the gust's RMS speed


def flag_scene(execution):
    return {"simulation": {"duration": 0.15, "execution": execution},
            "air": {"wind": [4.0, 0.0, 1.0], "gust": {"amplitude": 2.0, "period": 0.3, "seed": 3}},
            "body": [{"type": "cloth", "name": "flag", "origin": [0, 0, 0], "size": [1.0, 0.6], "plane": "xy",
                      "resolution": [10, 6], "pin": "edge_left", "mass": 0.1, "stiffness": 300.0,
                      "shear": {"stiffness": 60.0}, "air": {"drag": 1.0, "lift": 0.3, "tangential_drag": 0.02}}]}


def test_air_runs_are_bit_identical_serial_and_parallel():
    from conftest import Frames

    runs = []
    for execution in ("serial", "parallel", "serial"):
        sim, frames = simulation(flag_scene(execution)), Frames()
        assert sim.run(observer=frames).status == "ok"
        runs.append(frames)
    assert np.abs(runs[0].x[-1] - runs[0].x[0]).max() > 0.05  # the wind moves the flag
    for other in runs[1:]:
        assert all(np.array_equal(a, b) for a, b in zip(runs[0].x, other.x))
        assert all(np.array_equal(a, b) for a, b in zip(runs[0].energy, other.energy))


def test_a_scene_without_air_compiles_no_face_pass():
    data = flag_scene("serial")
    del data["air"], data["body"][0]["air"]
    sim = simulation(data)
    forces = sim.integrator.forces
    assert sim.model.surface_loads is None and not forces.faces.enabled and forces.sizes["faces"] == 0
    assert len(forces.passes()) == 1  # the spring pass only, as before faces existed
    assert forces.faces.stats() == {}  # and summary.json gets no new keys


def test_air_needs_surface_triangles():
    data = {"simulation": {"duration": 0.1},
            "body": [{"type": "mesh", "file": str(ROOT / "meshes" / "cube_tets.msh"), "air": {"drag": 1.0}}]}
    with pytest.raises(SceneError, match=r"body\[0\]\.air: needs surface triangles"):
        simulation(data)
    with pytest.raises(SceneError, match=r"body\[0\]\.air\.drag: must be greater than or equal to 0"):
        parse_scene({"simulation": {"duration": 0.1}, "body": [{"type": "cloth", "size": [1, 1],
                                                               "resolution": [2, 2], "air": {"drag": -1.0}}]})


def test_bad_gust_is_one_line_and_exit_2(tmp_path):
    scene = tmp_path / "gust.toml"
    scene.write_text('[simulation]\nduration = 0.1\n[air]\ngust = { amplitude = 1.0, period = -2 }\n'
                     '[[body]]\ntype = "cloth"\nsize = [1, 1]\nresolution = [2, 2]\nair = { drag = 1.0 }\n')
    r = subprocess.run([sys.executable, "-m", "softbody", "run", str(scene), "--out", str(tmp_path / "o"), "--quiet"],
                       capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [f"error: {scene}: air.gust.period: must be greater than 0 (s (mean period "
                                             "of the gust modes)), got -2"]
