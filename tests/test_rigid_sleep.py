"""The rigid broad phase's grid and its pair plan, and sleeping islands (issue 14 items 1 and 5)."""
import numpy as np
import pytest
from softbody.scene import SceneError, parse_scene
from test_rigid import G, box, scene, sphere


# ----------------------------------------------------------------------------- pair plan and grid

def _all_pairs(b_kinds, dynamic, e, c_kinds):
    """What the plan counts, by listing every pair as the old all-pairs broad phase did."""
    from softbody.rigid.contacts import max_contacts

    I, J = np.triu_indices(len(b_kinds), 1)
    keep = dynamic[I] | dynamic[J]
    I, J = I[keep], J[keep]
    dyn = np.flatnonzero(dynamic)
    ka = [int(c) for c in c_kinds for _ in dyn] + list(b_kinds[I])
    kb = [int(b_kinds[b]) for _ in c_kinds for b in dyn] + list(b_kinds[J])
    pe = [e[b] for _ in c_kinds for b in dyn] + list(np.maximum(e[I], e[J]))
    return ({(min(a, b), max(a, b)) for a, b in zip(ka, kb)}, sum(max_contacts(a, b) for a, b in zip(ka, kb)),
            any(x > 0 for x in pe), len(I))


def test_pair_plan_counts_what_all_pairs_list():
    from softbody.rigid.pairs import plan_pairs

    rng = np.random.default_rng(1)
    for _ in range(200):
        nb, nc = int(rng.integers(0, 7)), int(rng.integers(0, 3))
        b_kinds, c_kinds = rng.integers(1, 4, nb).astype(np.int32), rng.integers(0, 5, nc).astype(np.int32)
        dynamic, e = rng.random(nb) < 0.7, np.where(rng.random(nb) < 0.3, 0.5, 0.0)
        plan = plan_pairs(b_kinds, dynamic, e, c_kinds)
        kinds, most, bounce, n_body = _all_pairs(b_kinds, dynamic, e, c_kinds)
        assert (plan.kind_pairs, plan.most, plan.restitution, plan.n_body_pairs) == (kinds, most, bounce, n_body)
        assert len(plan.col_a) == nc * dynamic.sum()


def test_grid_finds_the_contacts_of_all_pairs():
    """Bodies strewn over cells on both sides of the origin, some touching, one fast (a wide margin and so wide
    cells): the grid's contacts are the NumPy all-pairs reference's, in its order, step after step."""
    from softbody.simulation import Simulation

    rng = np.random.default_rng(7)
    rigid = []
    for k in range(24):
        x = list(rng.uniform(-3, 3, 3))
        if k % 3 == 0:
            rigid.append(box(f"b{k}", x, [0.3, 0.2, 0.25], q=list(rng.normal(size=4)), fixed=k == 9))
        else:
            rigid.append(sphere(f"s{k}", x, v=list(rng.normal(size=3)), r=0.35))
        if k % 4 == 1:  # a neighbour that touches it
            rigid.append(sphere(f"t{k}", [x[0] + 0.5, x[1], x[2]], r=0.3))
    rigid.append(sphere("fast", [0, 0, 0], v=[40.0, 0, 0], r=0.2))
    sim = Simulation(parse_scene(scene(rigid, 0.1, 1 / 240, collider=[{"shape": "plane", "point": [0, -3.5, 0]}])))
    h, pairs_met = sim.timing.dt, 0
    for _ in range(3):
        t = sim.steps_done * h
        got, want = sim.rigid.contacts(t, h), sim.rigid.reference_contacts(t, h)
        assert [g[:2] for g in got] == [w[:2] for w in want]
        for g, w in zip(got, want):
            for a, b in zip(g[2:], w[2:]):
                np.testing.assert_allclose(a, b, atol=1e-9)
        pairs_met += len({g[:2] for g in got if g[0] >= 0})
        sim.step(4)
    assert pairs_met >= 12


# ----------------------------------------------------------------------------- sleeping

def _sleepy(rigid, duration, collider=({"shape": "plane"},), **impulse):
    return scene(rigid, duration, 1 / 240, gravity=(0, -G, 0), collider=list(collider),
                 impulse={"sleep": True, "sleep_time": 0.2, **impulse})


def test_resting_box_sleeps_and_a_falling_ball_wakes_it():
    """A box settles on the floor and sleeps (no contacts, it stays put); a ball dropped on it wakes it, lands
    on it (no tunnelling through the asleep box) and both sleep again."""
    from softbody.simulation import Simulation

    ball_y0 = 3.0
    sim = Simulation(parse_scene(_sleepy([box("box", [0, 0.25, 0], [0.5, 0.25, 0.5], m=2.0, mu=0.6),
                                          sphere("ball", [0, ball_y0, 0], r=0.1, m=0.5, mu=0.5)], 2.0)))
    rigid = sim.rigid
    sim.step(int(0.35 * 240))  # the ball falls 0.6 m meanwhile: apart from the box
    assert list(rigid.asleep()) == [True, False]
    x_box = rigid.state()[0][0].copy()
    rigid.reset_counters()
    sim.step(12)
    assert rigid.stats()["rigid_contacts_max"] == 0  # an asleep box on a still floor: no pair is tested
    fall = np.sqrt(2 * (ball_y0 - 0.6) / G)  # the ball reaches the box's top (y = 0.5) then
    sim.step(int(fall * 240) - sim.steps_done + 3)
    assert not rigid.asleep()[0]  # woken by the ball
    sim.step(int(1.5 * 240) - sim.steps_done)
    x, _, v, _ = rigid.state()
    assert x[1, 1] == pytest.approx(0.6, abs=2e-3)  # resting on the box's top
    assert np.linalg.norm(x[0] - x_box) < 2e-3
    sim.step(int(2.0 * 240) - sim.steps_done)
    assert list(rigid.asleep()) == [True, True]


def test_asleep_pyramid_stays_put_and_resumes_bit_for_bit():
    """A 4-row pyramid sleeps as one island and does not move; a run stopped at a snapshot and resumed gives
    the straight run's bits, the sleep state included."""
    from softbody import bench
    from softbody.simulation import Simulation

    boxes = [box(f"b{k}", list(p), [0.25] * 3, mu=0.6) for k, p in enumerate(bench.pyramid_positions(4))]
    data = _sleepy(boxes, 0.6, collider=[{"shape": "plane", "friction": 0.6}])
    straight = Simulation(parse_scene(data))
    x0 = straight.rigid.state()[0].copy()
    straight.step(72)
    snap = straight.snapshot()
    straight.step(72)
    assert straight.rigid.asleep().all()
    assert np.abs(straight.rigid.state()[0] - x0).max() < 1e-3
    resumed = Simulation(parse_scene(data))
    resumed.load_snapshot(snap)
    resumed.step(72)
    for a, b in zip(straight.rigid.state(), resumed.rigid.state()):
        assert a.tobytes() == b.tobytes()
    assert (straight.rigid.asleep() == resumed.rigid.asleep()).all()


def test_sleep_with_a_joint_is_a_scene_error():
    from softbody.simulation import Simulation

    data = _sleepy([sphere("a", [0, 1, 0]), sphere("b", [0, 3, 0])], 0.1)
    data["joint"] = [{"type": "distance", "a": {"rigid": "a"}, "b": {"rigid": "b"}}]
    with pytest.raises(SceneError, match="impulse.sleep"):
        Simulation(parse_scene(data))
