"""Bending rigidity in physical units (docs/materials.md): a strip clamped at one end sags under its
own weight as a beam of rigidity B does, at every resolution, and closer the finer the strip.

The strip (areal density rho_a, length L) carries q = rho_a g per width; with load = q L^3 / B:
- small loads: Euler-Bernoulli, tip drop q L^4 / (8 B) = load L / 8;
- large loads: the elastica (validate/oracles.cantilever_tip, shooting on B theta'' = -q (L - s) cos theta).
The discrete curvature is second-order accurate, so the error should fall as h^2.
"""
import numpy as np
import pytest

import softbody
from softbody.model import Model
from softbody.scene import SceneError
from softbody.validate import materials, oracles

L = 0.2


def test_small_deflection_converges_to_euler_bernoulli_at_second_order():
    load = 0.04  # tip drop L / 200
    res = materials.study("cantilever", lambda n: materials.cantilever(n, load), [4, 8, 16, 32],
                          lambda n: L / (n + 0.5), load * L / 8)
    err = np.abs(res.error)
    assert (np.diff(err) < 0).all(), res  # falls at every refinement
    assert err[-1] < 0.01  # the issue asks 5 %: 0.05 % measured at 32 cells
    assert 1.7 < res.order < 2.3, res  # measured 1.9


def test_large_deflection_follows_the_elastica():
    load = 5.0  # tip drop about L / 2: Euler-Bernoulli is 26 % off here
    drop, reach = oracles.cantilever_tip(load, L)
    assert load * L / 8 > 1.2 * drop
    res = materials.study("elastica", lambda n: materials.cantilever(n, load), [4, 8, 16], lambda n: L / (n + 0.5), drop)
    err = np.abs(res.error)
    assert (np.diff(err) < 0).all(), res
    assert err[-1] < 0.005  # measured 0.11 % at 16 cells
    assert 1.7 < res.order < 2.3, res  # measured 1.9


def test_equal_per_spring_bending_k_is_a_softer_strip_at_every_refinement():
    """What the material fixes: the coarse run's bending springs kept at every resolution give B ~ h^2,
    so the tip drops about 4x more at each halving instead of converging."""
    drops = [materials.cantilever(n, 0.04 * ((n + 0.5) / 4.5) ** 2)[0] for n in (4, 8, 16)]
    assert drops[1] > 3 * drops[0] and drops[2] > 3 * drops[1]  # measured 3.6x, 3.8x


def test_elastica_reference_is_euler_bernoulli_for_small_loads():
    drop, reach = oracles.cantilever_tip(1e-3, 1.0)
    assert drop == pytest.approx(1e-3 / 8, rel=1e-5)
    assert reach == pytest.approx(1.0, abs=1e-6)


def test_rope_bending_rigidity_holds_a_horizontal_rope_like_the_strip():
    """A rope with EI = B x width bends as the strip does: the same springs, one line of nodes."""
    load, n, rho_l = 5.0, 16, 0.2 * 0.02
    h = L / (n + 0.5)
    EI = rho_l * materials.G * L ** 3 / load
    body = {"type": "rope", "name": "r", "start": [-h / 2, 0, 0], "end": [L, 0, 0], "nodes": n + 2, "pin": [0, 1],
            "material": {"linear_density": rho_l, "axial_stiffness": 400.0, "bending_rigidity": EI}}
    sim = materials.simulate(body, {**materials.SETTLE, "duration": 6.0, "dt": 0.02})
    sim.run()
    drop = -sim.state().node_x[-1, 1]
    assert drop == pytest.approx(oracles.cantilever_tip(load, L)[0], rel=0.005)


def test_bending_springs_sum_to_the_curvature_energy():
    """The zero-rest-length springs of one row store 1/2 kb sum |x_(i-1) - 2 x_i + x_(i+1)|^2 exactly, B = kb h^3 / w."""
    B, n, a, b = 0.3, 6, 1.0, 0.4
    scene = softbody.make_scene("b", simulation={"duration": 1.0}, body=[
        {"type": "cloth", "size": [a, b], "resolution": [n, 2], "plane": "xz",
         "material": {"areal_density": 1.0, "stretch_modulus": 10.0, "bending_rigidity": B}}])
    body = Model.from_scene(scene).bodies[0]
    bend = body.spring_kind == 2
    assert (body.spring_rest[bend] == 0).all() and (body.spring_c[bend] == 0).all()
    rng = np.random.default_rng(1)
    x = body.node_x + rng.normal(scale=0.05, size=body.node_x.shape)
    ij, k = body.spring_ij[bend], body.spring_k[bend]
    springs = 0.5 * np.sum(k * np.sum((x[ij[:, 0]] - x[ij[:, 1]]) ** 2, axis=1))
    h = a / (n - 1)
    rows = x.reshape(2, n, 3)  # two rows (each stands for half the width) and n columns (each a beam of width h or h/2)
    kb_row, kb_col = B * (b / 2) / h ** 3, B * h / b ** 3
    want = 0.5 * kb_row * np.sum((rows[:, :-2] - 2 * rows[:, 1:-1] + rows[:, 2:]) ** 2)
    assert kb_col > 0 and springs == pytest.approx(want, rel=1e-12)  # two nodes across: no column has an inner node


def test_raw_bend_beside_bending_rigidity_is_refused():
    with pytest.raises(SceneError, match=r"body\[0\]: material.bending_rigidity sets the bending springs; remove bend"):
        softbody.make_scene("m", simulation={"duration": 1.0}, body=[
            {"type": "cloth", "size": [1.0, 1.0], "resolution": [4, 4], "bend": {"stiffness": 5.0},
             "material": {"areal_density": 0.1, "stretch_modulus": 5.0, "bending_rigidity": 1e-3}}])
