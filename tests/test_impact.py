"""Impact-ordered restitution and speculative contacts (issue 14 items 3 and 4), in f64.

Newton's cradle has a known answer for equal elastic spheres: the momentum passes pair by pair along
the touching row, so k balls in send k balls out at the same speed and leave the rest at rest.  A
lumped impulse over the row (the solver before the collision phase) sends the whole row off together.
"""
import numpy as np
import pytest
from conftest import simulate
from test_rigid import G, box, columns, scene, sphere

R, M, V = 0.05, 0.2, 1.0


def cradle(n_row, n_in, reverse=False, e=1.0, speed=V, iterations=None):
    """``n_in`` touching balls at ``speed`` hit a row of ``n_row`` touching resting ones (no gravity)."""
    xs = [-0.3 - 2 * R * k for k in range(n_in)] + [2 * R * k for k in range(n_row)]
    vs = [speed] * n_in + [0.0] * n_row
    balls = [sphere(f"b{k}", [x, 0, 0], [v, 0, 0], r=R, m=M, e=e) for k, (x, v) in enumerate(zip(xs, vs))]
    if reverse:  # the sweep meets the row's pairs in the opposite order to the momentum's path
        balls = balls[::-1]
    imp = {"restitution_threshold": 0.01}
    if iterations is not None:
        imp["collision_iterations"] = iterations
    res = simulate(scene(balls, 0.5, 1e-3, impulse=imp))
    return [res.rigids[f"b{k}"][-1, 8:11] for k in range(n_in + n_row)], res


@pytest.mark.parametrize("reverse", [False, True])
def test_cradle_one_in_one_out(reverse):
    v, res = cradle(4, 1, reverse)
    last = v[-1]
    np.testing.assert_allclose(last, [V, 0, 0], rtol=0, atol=1e-9)  # the last ball leaves at V
    for k in range(4):
        assert np.linalg.norm(v[k]) < 1e-9  # the others stay at rest
    p = sum(M * vk for vk in v)
    np.testing.assert_allclose(p, [M * V, 0, 0], rtol=0, atol=1e-12)


def test_cradle_two_in_two_out():
    v, _ = cradle(3, 2)  # b0, b1 come in together (b1 leads); b2..b4 rest
    for k in (3, 4):
        np.testing.assert_allclose(v[k], [V, 0, 0], rtol=0, atol=1e-9)
    for k in (0, 1, 2):
        assert np.linalg.norm(v[k]) < 1e-9
    energy = sum(0.5 * M * vk @ vk for vk in v)
    assert energy == pytest.approx(2 * 0.5 * M * V * V, rel=1e-12)


def test_cradle_with_e_half_matches_the_pairwise_sequence():
    """e = 0.5 over three balls (one in, two touching): pairwise impulses in turn, by hand.

    Pair (0, 1): v0, v1 = V (1 - e) / 2, V (1 + e) / 2 = 0.25, 0.75; then pair (1, 2): v1, v2 = 0.1875,
    0.5625; then (0, 1) meets again (v0 > v1): 0.203125, 0.234375, and no pair approaches any more.  The
    hand sequence below runs the same rule to the end (a lumped impulse would move all three alike).
    """
    e = 0.5
    v, _ = cradle(2, 1, e=e)
    ref = np.array([V, 0.0, 0.0])
    for _ in range(50):
        for i in (0, 1):
            u = ref[i] - ref[i + 1]
            if u > 0.01:  # approaching faster than the threshold
                ref[i] -= (1 + e) * u / 2
                ref[i + 1] += (1 + e) * u / 2
    np.testing.assert_allclose([vk[0] for vk in v], ref, rtol=0, atol=1e-9)


def test_too_few_collision_sweeps_stop_the_rest_inelastically():
    """Reversed order needs one sweep a pair; with one sweep only the first pair bounces and the remaining
    approach is removed inelastically (no energy made, momentum kept)."""
    v, _ = cradle(4, 1, reverse=True, iterations=1)
    p = sum(M * vk for vk in v)
    np.testing.assert_allclose(p, [M * V, 0, 0], rtol=0, atol=1e-12)
    assert sum(0.5 * M * vk @ vk for vk in v) < 0.5 * M * V * V * (1 - 1e-3)


def test_elastic_ball_resting_on_the_floor_does_not_jitter():
    """e = 0.9 balls resting on the floor and on each other under gravity: the collision phase runs before
    gravity, so resting contacts never bounce: a three-ball column stays put."""
    r = 0.1
    balls = [sphere(f"s{k}", [0, r + 2 * r * k, 0], r=r, e=0.9) for k in range(3)]
    res = simulate(scene(balls, 2.0, 1 / 240, gravity=(0, -G, 0), collider=[{"shape": "plane"}]))
    for k in range(3):
        t, x, _, v, _ = columns(res.rigids[f"s{k}"])
        assert np.abs(v[:, 1]).max() < 0.05  # one step of gravity at most (g dt = 0.041 m/s)
        assert np.abs(v[t > 0.5]).max() < 1e-6
        assert abs(x[-1, 1] - (r + 2 * r * k)) < 2e-3


# ----------------------------------------------------------------------------- no tunnelling (item 4)

@pytest.mark.parametrize("speed", [10.0, 100.0, 1000.0])
def test_fast_small_sphere_stops_at_a_thin_plate(speed):
    """A 2 cm sphere at up to 1000 m/s (4.2 m a step at dt = 1/240 s) against a fixed 1 cm plate: the
    speculative contact stops it at the plate's face in the step it would pass (e = 0), or sends it back
    at e V (e = 0.5)."""
    r, half = 0.02, 0.005
    for e in (0.0, 0.5):
        ball = sphere("ball", [-10.0, 0, 0], [speed, 0, 0], r=r, e=e)
        plate = box("plate", [0, 0, 0], [half, 0.5, 0.5], fixed=True, e=e)
        res = simulate(scene([ball, plate], 12.0 / speed + 0.05, 1 / 240,
                             impulse={"restitution_threshold": 0.0}))
        _, x, _, v, _ = columns(res.rigids["ball"])
        assert x[:, 0].max() <= -half - r + 1e-9  # never inside or past the plate
        np.testing.assert_allclose(v[-1], [-e * speed, 0, 0], rtol=1e-9, atol=1e-9)


def test_fast_sphere_does_not_pass_between_two_close_bodies():
    """A 5 cm sphere at 300 m/s aimed at the 6 cm gap between two fixed 10 cm spheres: it stays in front and stops,
    to the speed the sweeps' tolerance may leave a step (impulse.tolerance dt = 0.05 m/s² / 240 Hz, 2.1e-4 m/s)."""
    r = 0.05
    ball = sphere("ball", [-5.0, 0, 0], [300.0, 0, 0], r=r)
    left = sphere("left", [0, 0.13, 0], r=0.1, fixed=True)
    right = sphere("right", [0, -0.13, 0], r=0.1, fixed=True)
    res = simulate(scene([ball, left, right], 0.1, 1 / 240))
    _, x, _, v, _ = columns(res.rigids["ball"])
    assert x[:, 0].max() < 0.0  # its centre never reaches the line between the two
    assert np.linalg.norm(v[-1]) < 0.05 / 240


def test_newtons_cradle_example_passes_the_ball_along():
    """examples/newtons_cradle.toml: ball0 in at 1 m/s, ball4 out at 1 m/s, the three between at rest."""
    from conftest import ROOT

    from softbody.scene import load_scene
    from softbody.simulation import Simulation

    res = Simulation(load_scene(ROOT / "examples" / "newtons_cradle.toml")).run()
    v = {name: track[-1, 8:11] for name, track in res.rigids.items()}
    np.testing.assert_allclose(v["ball4"], [1.0, 0, 0], atol=1e-5)  # f32: to round-off
    for name in ("ball0", "ball1", "ball2", "ball3"):
        assert np.linalg.norm(v[name]) < 1e-5
