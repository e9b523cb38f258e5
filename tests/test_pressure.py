"""Gas pressure in closed shells: the inflated icosphere's radius against the lattice's membrane
balance (gauge and ideal gas, either winding), the volume reduction, open bodies refused."""
import math

import numpy as np
import pytest
from conftest import ROOT

from softbody.builders.surface import signed_volume
from softbody.errors import SceneError
from softbody.scene import parse_scene

SPHERE = ROOT / "meshes" / "icosphere.stl"  # 162 nodes, 320 faces, 480 edge springs


def ball(pressure, file=SPHERE, **extra):
    body = {"type": "mesh", "name": "ball", "file": str(file), "scale": 0.5, "stiffness": 100.0, "damping": 0.3,
            "mass": 0.1, "pressure": pressure, **extra}
    return {"simulation": {"duration": 1.0, "precision": "f64", "execution": "serial", "gravity": [0, 0, 0]},
            "body": [body]}


def settle(data, seconds=0.75):
    """The ball after ``seconds`` (its breathing mode is damped out by then): (sim, positions)."""
    from softbody.simulation import Simulation

    sim = Simulation(parse_scene(data))
    state = sim.step(int(round(seconds / sim.timing.dt)))
    assert np.abs(state.node_v).max() < 1e-5  # at rest
    return sim, sim.fields.state(sim.integrator.src)[0]


def lattice(data):
    """(S, V0): the lattice's sum of k l0^2 over the springs and the rest volume (docs/validation.md)."""
    from softbody.model import Model

    m = Model.from_scene(parse_scene(data))
    return float((m.spring_k * m.spring_rest ** 2).sum()), m.surface_loads.gases[0].rest_volume


def dilation(sim, x):
    x0 = sim.model.node_x
    return np.linalg.norm(x - x.mean(0), axis=1).mean() / np.linalg.norm(x0 - x0.mean(0), axis=1).mean()


def membrane_pressure(lam, S, V0):
    """The pressure a lattice dilated by lam holds: p = 2 T / R = (lam - 1) / lam^2 S / (3 V0)."""
    return (lam - 1) / lam ** 2 * S / (3 * V0)


def flipped(tmp_path):
    """The icosphere with every face wound inward."""
    import meshio

    mesh = meshio.read(SPHERE)
    path = tmp_path / "inward.obj"
    meshio.write(path, meshio.Mesh(mesh.points, [("triangle", mesh.cells_dict["triangle"][:, ::-1])]))
    return path


@pytest.mark.parametrize("winding", ["outward", "inward"])
def test_an_inflated_sphere_matches_the_membrane_balance(winding, tmp_path):
    """Gauge p: a lam^2 - lam + 1 = 0 with a = 3 p V0 / S, within 3 % in radius."""
    file = SPHERE if winding == "outward" else flipped(tmp_path)
    S, V0 = lattice(ball({"gauge": 1.0}, file))
    a = 0.1
    sim, x = settle(ball({"gauge": a * S / (3 * V0)}, file))
    assert sim.model.surface_loads.gases[0].sign == (1.0 if winding == "outward" else -1.0)
    lam = (1 - math.sqrt(1 - 4 * a)) / (2 * a)
    assert dilation(sim, x) == pytest.approx(lam, rel=0.03)
    assert virial_pressure(sim, x) == pytest.approx(a * S / (3 * V0), rel=0.01)
    volume, p = sim.integrator.forces.faces.gas.state.to_numpy()[0]
    assert volume == pytest.approx(abs(signed_volume(x, sim.model.surface_loads.tri)), rel=1e-8)  # a step before
    assert p == pytest.approx(a * S / (3 * V0), rel=1e-15)
    assert sim.integrator.forces.faces.stats()["gas"]["ball"] == {"volume": volume, "rest_volume": V0, "pressure": p}


def virial_pressure(sim, x):
    """The net pressure the shell's springs hold at rest at ``x``, from the virial: with no other
    force, sum_i x_i . F_i = 0 gives 3 p V = sum over springs k (l - l0) l (exact for any lattice:
    the pressure term is p sum over faces of centroid . n A = p * integral of x . n dA = 3 p V)."""
    m = sim.model
    l = np.linalg.norm(x[m.spring_ij[:, 0]] - x[m.spring_ij[:, 1]], axis=1)
    return float((m.spring_k * (l - m.spring_rest) * l).sum()) / (3 * abs(signed_volume(x, m.surface_loads.tri)))


@pytest.mark.parametrize("ambient", [0.0, 0.3])
def test_an_ideal_gas_ball_keeps_p_v(ambient):
    """Ideal gas of pressure p0 at the rest volume V0, outside pressure p_a: at rest the gas
    pressure the lattice holds (virial pressure + p_a) times the volume it encloses is p0 V0,
    within 1 %, at the two volumes the two outside pressures give; without p_a the radius is the
    membrane balance's, p0 / lam^3 = (lam - 1) / lam^2 S / (3 V0), within 3 %."""
    S, V0 = lattice(ball({"gauge": 1.0}))
    b = 0.1
    p0 = b * S / (3 * V0)
    sim, x = settle(ball({"model": "ideal_gas", "initial": p0, "ambient": ambient * p0}))
    volume = abs(signed_volume(x, sim.model.surface_loads.tri))
    assert volume / V0 > 1.1
    assert (virial_pressure(sim, x) + ambient * p0) * volume == pytest.approx(p0 * V0, rel=0.01)
    if ambient == 0:
        assert dilation(sim, x) == pytest.approx((1 + math.sqrt(1 + 4 * b)) / 2, rel=0.03)
        assert membrane_pressure(dilation(sim, x), S, V0) == pytest.approx(virial_pressure(sim, x), rel=0.03)
    v_gas, p_net = sim.integrator.forces.faces.gas.state.to_numpy()[0]
    assert v_gas == pytest.approx(volume, rel=1e-8)  # a step before
    assert (p_net + ambient * p0) * v_gas == pytest.approx(p0 * V0, rel=1e-12)


def test_pressure_needs_a_closed_surface():
    cloth = {"simulation": {"duration": 0.1},
             "body": [{"type": "cloth", "size": [1, 1], "resolution": [3, 3], "pressure": {"gauge": 10.0}}]}
    from softbody.simulation import Simulation

    with pytest.raises(SceneError, match=r"body\[0\]\.pressure: needs a closed surface.*8 open and 0 non-manifold "
                                         r"edges \(a cloth sheet always has an open border\)"):
        Simulation(parse_scene(cloth))
    with pytest.raises(SceneError, match=r'body\[0\]\.pressure: model = "ideal_gas" takes initial'):
        parse_scene(ball({"model": "ideal_gas", "gauge": 3.0}))


def test_a_gusty_inflated_ball_continues_from_a_snapshot_bit_for_bit():
    """Nothing of the face loads carries between steps (the volume is summed afresh, the gusts are a
    function of time), so a run stopped at a frame and continued from its snapshot repeats the bits."""
    from softbody.simulation import Simulation

    data = ball({"model": "ideal_gas", "initial": 40.0}, air={"drag": 0.5, "lift": 0.2})
    data["simulation"].update(duration=0.2, gravity=[0, -9.81, 0], frame_rate=50)
    data["air"] = {"wind": [2.0, 0.0, 0.0], "gust": {"amplitude": 1.0, "period": 0.1, "seed": 5}}
    sim = Simulation(parse_scene(data))
    assert sim.run(should_stop=lambda: sim.frame >= 4).status == "interrupted"
    snap = sim.snapshot()
    first = sim.run()
    end = sim.snapshot()
    sim.load_snapshot(snap)
    again = sim.run()
    assert first.status == again.status == "ok"
    assert all(np.array_equal(v, sim.snapshot()[k]) for k, v in end.items())
    assert first.summary["gas"] == again.summary["gas"]
    assert np.abs(end["node_x"] - snap["node_x"]).max() > 1e-3
