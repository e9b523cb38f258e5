"""Materials in physical units give the same body at every resolution (docs/materials.md).

Each case hangs a body under its own weight, pinned at the top (or stands it on its pinned base),
and lets implicit Euler settle it; the static answer of the continuum is known:

- rope of linear density lambda and axial stiffness EA: the tip drops lambda g L^2 / (2 EA);
- a narrow strip of areal density rho_A and stretch modulus Y: the bottom edge drops
  rho_A g L^2 / (2 Y) (uniaxial stress; the clamped top edge stiffens it slightly);
- a column of density rho and Young's modulus E on its pinned base: the top sinks
  rho g H^2 / (2 E) (uniaxial stress; the pinned base stiffens it slightly).
"""
from pathlib import Path

import numpy as np
import pytest

import softbody
from softbody.model import Model
from softbody.scene import SceneError

G = 9.81
ROOT = Path(__file__).resolve().parent.parent
SETTLE = {"duration": 3.0, "integrator": "implicit_euler", "dt": 0.01, "precision": "f64"}


def settled(body, rest=1e-9):
    """(initial, final) node positions in the user's numbering once the body has come to rest."""
    sim = softbody.Simulation(softbody.make_scene("m", simulation=SETTLE, body=[body]))
    sim.run()
    state = sim.state()
    assert np.abs(state.node_v).max() < rest  # at rest
    return sim.model.to_user(sim.model.node_x), state.node_x


def rope(nodes, **keys):
    return {"type": "rope", "name": "r", "start": [0, 0, 0], "end": [0, -1.0, 0], "nodes": nodes, "pin": "start",
            **keys}


@pytest.mark.parametrize("nodes", [5, 11, 41])
def test_rope_stretch_is_the_same_at_every_node_count(nodes):
    lam, EA = 0.1, 50.0
    x0, x = settled(rope(nodes, material={"linear_density": lam, "axial_stiffness": EA, "damping_time": 0.05}))
    drop = x0[-1, 1] - x[-1, 1]
    assert drop == pytest.approx(lam * G * 1.0 / (2 * EA), rel=0.01)


def test_rope_at_equal_spring_stiffness_changes_with_the_node_count():
    """What a material fixes: the same per-spring k is a softer rope the more segments it has."""
    drops = []
    for nodes in (5, 41):
        x0, x = settled(rope(nodes, stiffness=200.0, damping=0.5, mass=0.1), rest=0.5)  # nearly: the soft one still sways a little
        drops.append(x0[-1, 1] - x[-1, 1])
    assert drops[1] > 5 * drops[0]


@pytest.mark.parametrize("rows,cols", [(11, 2), (21, 3), (41, 5)])
def test_strip_stretch_matches_the_stretch_modulus(rows, cols):
    rho_a, Y, L = 0.1, 100.0, 1.0
    x0, x = settled({"type": "cloth", "name": "s", "origin": [0, -L, 0], "size": [0.1, L], "resolution": [cols, rows],
                     "plane": "xy", "pin": "edge_top",
                     "material": {"areal_density": rho_a, "stretch_modulus": Y, "damping_time": 0.05}})
    drop = (x0[:cols, 1] - x[:cols, 1]).mean()  # the bottom edge is the first row
    assert drop == pytest.approx(rho_a * G * L * L / (2 * Y), rel=0.015)


@pytest.mark.parametrize("across", [3, 5])
def test_column_sinks_by_its_youngs_modulus(across):
    rho, E, H, a = 100.0, 1e5, 1.0, 0.2
    up = int(round((across - 1) * H / a)) + 1  # cubic cells
    base = [(l * up) * across + i for l in range(across) for i in range(across)]
    x0, x = settled({"type": "block", "name": "b", "size": [a, H, a], "resolution": [across, up, across], "pin": base,
                     "material": {"density": rho, "young_modulus": E, "damping_time": 0.002}})
    top = x0[:, 1] > H - 1e-9
    assert (x0[top, 1] - x[top, 1]).mean() == pytest.approx(rho * G * H * H / (2 * E), rel=0.04)


def test_material_masses_add_up_and_raw_keys_are_refused():
    scene = softbody.make_scene("m", simulation={"duration": 1.0}, body=[
        rope(7, material={"linear_density": 0.3, "axial_stiffness": 10.0}),
        {"type": "cloth", "size": [1.0, 2.0], "resolution": [4, 6], "material": {"areal_density": 0.2,
                                                                                 "stretch_modulus": 10.0}},
        {"type": "block", "size": [0.5, 0.2, 0.1], "resolution": [3, 3, 2], "material": {"density": 500.0,
                                                                                        "young_modulus": 1e4}}])
    model = Model.from_scene(scene)
    masses = [b.node_m.sum() for b in model.bodies]
    assert masses == pytest.approx([0.3, 0.4, 500.0 * 0.01])
    with pytest.raises(SceneError, match=r"body\[0\]: material sets the springs and masses; remove stiffness, mass"):
        softbody.make_scene("m", simulation={"duration": 1.0},
                            body=[rope(5, stiffness=3.0, mass=1.0, material={"linear_density": 0.1,
                                                                             "axial_stiffness": 5.0})])
    with pytest.raises(SceneError, match=r"body\[0\]\.material\.young_modulus: unknown key"):
        softbody.make_scene("m", simulation={"duration": 1.0},
                            body=[rope(5, material={"linear_density": 0.1, "young_modulus": 5.0})])


def test_hanging_rope_swings_at_the_chain_frequency_converging_at_second_order():
    """Lowest mode of a rope hanging from its top: omega_1 = (j_0,1 / 2) sqrt(g / L) (validate/materials.rope_swing)."""
    from softbody.validate import materials, oracles

    res = materials.study("rope swing", materials.rope_swing, [5, 9, 17], lambda n: 1.0 / (n - 1),
                          oracles.hanging_chain_omega(G, 1.0))
    err = np.abs(res.error)
    assert (np.diff(err) < 0).all(), res
    assert err[-1] < 0.003  # measured 0.12 % at 17 nodes (0.04 % at 33)
    assert 1.6 < res.order < 2.3, res  # measured 1.85


@pytest.mark.parametrize("n", [2, 3, 8])
def test_block_lattice_has_the_documented_youngs_modulus_and_poisson_ratio(n):
    """A pressure on the top face of the block's spring lattice (static, linear, on rollers) strains it
    by stress / E and sideways by -0.35 stress / E at every resolution."""
    from softbody.validate import materials

    vertical, sideways = materials.block_under_load(n, E=2e5, stress=100.0)
    assert vertical == pytest.approx(-100.0 / 2e5, rel=1e-9)
    assert -sideways / vertical == pytest.approx(0.35, rel=1e-9)


def test_block_on_a_frictionless_floor_shrinks_by_its_weight():
    """8 x 8 x 8 nodes settled on a frictionless floor: the height shrinks by rho g H^2 / (2 E) within 5 %
    (measured -0.75 %; the flat floor holds the foot flat, which a uniaxial column's foot is not quite)."""
    from softbody.validate import materials

    shrink, _, speed = materials.block_on_floor(8)
    assert speed < 1e-6
    assert shrink == pytest.approx(1000.0 * G * 0.2 ** 2 / (2 * 2e5), rel=0.05)


def test_tetrahedral_mesh_material_from_element_volumes():
    """Masses rho V / 4 per corner (they add up to rho V); edge springs E V / l^2: on the structured
    cube mesh a top pressure strains it within 5 % of stress / E (measured 2.7 %; its Poisson ratio is
    only 0.04: docs/materials.md); the material is refused on a shell."""
    from softbody.validate import materials

    cube = str(ROOT / "meshes" / "cube_tets.msh")
    scene = softbody.make_scene("t", simulation={"duration": 1.0}, body=[
        {"type": "mesh", "file": cube, "scale": 0.5, "material": {"density": 800.0, "young_modulus": 1e5}}])
    assert Model.from_scene(scene).bodies[0].node_m.sum() == pytest.approx(800.0 * 0.125)
    vertical, sideways = materials.tets_under_load(cube, E=2e5, stress=100.0)
    assert vertical == pytest.approx(-100.0 / 2e5, rel=0.05)
    assert 0 < -sideways / vertical < 0.25
    with pytest.raises(SceneError, match=r"body\[0\]\.file: .*icosphere.stl: material needs a tetrahedral mesh"):
        Model.from_scene(softbody.make_scene("t", simulation={"duration": 1.0}, body=[
            {"type": "mesh", "file": str(ROOT / "meshes" / "icosphere.stl"),
             "material": {"density": 800.0, "young_modulus": 1e5}}]))


@pytest.mark.parametrize("shear", [None, 1.0, 6.0])
def test_sheet_lattice_has_the_stretch_and_shear_moduli_it_was_given(shear):
    """Uniform strains of the built sheet (affine, so exact for a lattice of springs) store the
    continuum's energy: 1/2 Y e^2 a unit area under uniaxial stress (strain -nu e across, nu = G / C11,
    C11 = (Y + sqrt(Y^2 + 4 G^2)) / 2) and 2 G e_xy^2 under pure shear; without ``shear_modulus``
    G = 3 Y / 8 and nu = 1/3.  Square cells (on others the moduli are approximate: build/cloth.py), the
    half-weighted border springs included."""
    Y, e = 10.0, 1e-6
    mat = {"areal_density": 0.1, "stretch_modulus": Y, **({} if shear is None else {"shear_modulus": shear})}
    spec = softbody.make_scene("s", simulation={"duration": 0.1}, body=[{"type": "cloth", "name": "c", "size": [1.0, 0.3],
                                                                         "resolution": [11, 4], "material": mat}])
    model = Model.from_scene(spec)
    x0 = model.node_x
    axes = np.flatnonzero(np.ptp(x0, axis=0) > 0)  # the sheet's two in-plane axes
    area = float(np.prod(np.ptp(x0[:, axes], axis=0)))
    i, j = model.spring_ij.T

    def energy(strain):
        x = x0.copy()
        x[:, axes] += x0[:, axes] @ np.asarray(strain).T
        stretch = np.linalg.norm(x[i] - x[j], axis=1) - model.spring_rest
        return 0.5 * float(np.sum(model.spring_k * stretch ** 2)) / area

    G = 0.375 * Y if shear is None else shear
    C11 = 0.5 * (Y + np.sqrt(Y * Y + 4 * G * G))
    nu = G / C11
    if shear is None:
        assert nu == pytest.approx(1 / 3, rel=1e-12)
    assert energy([[e, 0], [0, -nu * e]]) == pytest.approx(0.5 * Y * e * e, rel=1e-5, abs=0)
    assert energy([[0, e], [e, 0]]) == pytest.approx(2 * G * e * e, rel=1e-5, abs=0)
    assert energy([[e, 0], [0, 0]]) != pytest.approx(0.5 * Y * e * e, rel=1e-3, abs=0)  # the check can fail: no lateral strain
