"""The soft step (``[impulse] schedule = "soft_step"``, softbody/rigid/soft.py) against the known answers the default
schedule meets (tests/test_rigid.py, tests/test_impact.py; docs/validation.md sections 4 and 5): the same
tests, run with every scene they build switched to the soft step, and a check that each run used it."""
import numpy as np
import pytest
import test_impact
import test_rigid
from test_rigid import G, box, columns, sphere

from softbody.scene import SceneError, parse_scene

SOFT = {"schedule": "soft_step"}


@pytest.fixture
def soft(monkeypatch):
    """Every scene test_rigid and test_impact build takes the soft step; every run they make is checked to."""
    made, run, runs = test_rigid.scene, test_rigid.simulate, []

    def scene(*args, impulse=None, **kw):
        return made(*args, impulse={**SOFT, **(impulse or {})}, **kw)

    def simulate(data):
        res = run(data)
        runs.append(res.summary["rigid_schedule"])
        return res

    for module in (test_rigid, test_impact):
        monkeypatch.setattr(module, "scene", scene)
        monkeypatch.setattr(module, "simulate", simulate)
    yield
    assert runs and set(runs) == {"soft_step"}, runs


@pytest.mark.parametrize("e", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("direction", ["head_on", "oblique"])
def test_two_spheres(soft, e, direction):  # velocities to 1e-6, momentum to 1e-13, energy to 1e-13 at e = 1
    test_rigid.test_two_spheres_match_impulse_formulas(e, direction)


def test_off_centre_box_hit(soft):
    test_rigid.test_off_centre_impact_on_box_matches_hand_impulse()


def test_bounce_heights(soft):  # e^2n to 1 %
    test_rigid.test_bounce_heights_follow_e_to_the_2n()


def test_resting_box_below_slop(soft):
    test_rigid.test_resting_box_settles_below_slop()


def test_stack_of_five_boxes(soft):
    test_rigid.test_stack_of_five_boxes_stands_for_ten_seconds()


@pytest.mark.parametrize("mu", [0.55, 0.45])
def test_incline(soft, mu):  # sticks, or slides at g (sin - mu cos) to 2 % (docs/validation.md: 0.5 % at dt = 1 ms)
    test_rigid.test_box_on_incline_sticks_or_slides(mu)


def test_twist_friction(soft):
    test_rigid.test_box_spinning_on_the_floor_stops_by_twist_friction()


@pytest.mark.parametrize("reverse", [False, True])
def test_cradle(soft, reverse):  # only the last ball leaves, at V
    test_impact.test_cradle_one_in_one_out(reverse)


def test_cradle_two_in(soft):
    test_impact.test_cradle_two_in_two_out()


def test_cradle_at_e_half(soft):
    test_impact.test_cradle_with_e_half_matches_the_pairwise_sequence()


def test_elastic_ball_resting_without_a_bounce(soft):
    test_impact.test_elastic_ball_resting_on_the_floor_does_not_jitter()


@pytest.mark.parametrize("speed", [10.0, 100.0, 1000.0])
def test_no_tunnelling_through_a_plate(soft, speed):
    test_impact.test_fast_small_sphere_stops_at_a_thin_plate(speed)


def test_no_tunnelling_between_two_bodies(soft):
    test_impact.test_fast_sphere_does_not_pass_between_two_close_bodies()


def test_a_tower_of_ten_boxes_stands_awake_where_the_default_schedule_leans():
    """Ten 0.2 m boxes stacked (1 kg, mu 0.5, dt 1/240 s), awake for 20 s: the soft step holds every box within
    3 mm sideways (1.6 mm measured), where the default schedule lets the top lean 7.9 mm."""
    from conftest import simulate

    def sideways(impulse):
        rigid = [box(f"b{k}", [0, 0.1 + 0.2 * k, 0], [0.1, 0.1, 0.1], mu=0.5) for k in range(10)]
        data = test_rigid.scene(rigid, 20.0, 1 / 240, gravity=(0, -G, 0), collider=[{"shape": "plane", "friction": 0.5}],
                                impulse={"sleep": False, **impulse})
        data["simulation"].update(precision="f32", probe_rate=1.0)
        res = simulate(data)
        return max(float(np.hypot(*(columns(r)[1][-1] - columns(r)[1][0])[[0, 2]])) for r in res.rigids.values())

    soft_drift, pgs_drift = sideways(SOFT), sideways({})
    assert soft_drift < 3e-3 < pgs_drift, (soft_drift, pgs_drift)


def test_soft_step_resumes_bit_for_bit():
    """A 4-row pyramid on the soft step, awake: a run stopped at a snapshot and resumed gives the straight run's
    bits (the warm start's impulses are a substep's: they carry over like the default schedule's)."""
    from softbody.bench import pyramid_scene
    from softbody.simulation import Simulation

    scene = pyramid_scene(4, 0.6, impulse={**SOFT, "sleep": False})
    straight = Simulation(scene)
    straight.step(72)
    snap = straight.snapshot()
    straight.step(72)
    resumed = Simulation(scene)
    resumed.load_snapshot(snap)
    resumed.step(72)
    assert straight.rigid.stats()["rigid_schedule"] == "soft_step"
    for a, b in zip(straight.rigid.state(), resumed.rigid.state()):
        assert a.tobytes() == b.tobytes()


def test_soft_step_with_a_joint_is_a_scene_error():
    from softbody.simulation import Simulation

    data = test_rigid.scene([sphere("a", [0, 1, 0]), sphere("b", [0, 3, 0])], 0.1, 1e-3, impulse=SOFT,
                            joint=[{"type": "distance", "a": {"rigid": "a"}, "b": {"rigid": "b"}}])
    with pytest.raises(SceneError, match="impulse.schedule"):
        Simulation(parse_scene(data))
