"""The impulse path (issue 5): rigid bodies, contacts, the sequential-impulse solver, joints, coupling.

Known answers of docs/validation.md sections 4 and 5, in f64.
"""
import math

import numpy as np
import pytest
from conftest import simulate
from softbody.scene import SceneError, parse_scene

G = 9.81


def scene(rigid, duration, dt, gravity=(0.0, 0.0, 0.0), collider=(), impulse=None, **extra):
    data = {"simulation": {"duration": duration, "dt": dt, "precision": "f64", "gravity": list(gravity),
                           "probe_rate": "step"},
            "rigid": list(rigid), "collider": list(collider), "impulse": impulse or {}}
    data.update(extra)
    return data


def sphere(name, x, v=(0, 0, 0), r=0.5, m=1.0, e=0.0, mu=0.0, **kw):
    return {"name": name, "shape": "sphere", "radius": r, "mass": m, "position": list(x), "velocity": list(v),
            "restitution": e, "friction": mu, **kw}


def box(name, x, h, m=1.0, q=(1, 0, 0, 0), e=0.0, mu=0.5, **kw):
    return {"name": name, "shape": "box", "half_extents": list(h), "mass": m, "position": list(x),
            "orientation": list(q), "restitution": e, "friction": mu, **kw}


def columns(track):
    """(t, x, q, v, w) of a rigids track."""
    return track[:, 0], track[:, 1:4], track[:, 4:8], track[:, 8:11], track[:, 11:14]


# ----------------------------------------------------------------------------- two spheres (section 4)

@pytest.mark.parametrize("e", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("direction", ["head_on", "oblique"])
def test_two_spheres_match_impulse_formulas(e, direction):
    m1, m2, r1, r2 = 1.0, 2.5, 0.5, 0.3
    n = np.array([1.0, 0, 0]) if direction == "head_on" else np.array([math.cos(0.5), math.sin(0.5), 0.2])
    n /= np.linalg.norm(n)
    v1 = np.array([1.5, 0.0, 0.0])
    v2 = np.array([-0.5, 0.0, 0.0]) if direction == "head_on" else np.array([-0.5, 0.3, -0.2])
    x2 = (r1 + r2) * n  # touching, approaching
    data = scene([sphere("a", [0, 0, 0], v1, r1, m1, e), sphere("b", x2, v2, r2, m2, e)], 0.05, 1e-3,
                 impulse={"restitution_threshold": 0.0})
    res = simulate(data)
    va, vb = res.rigids["a"][-1, 8:11], res.rigids["b"][-1, 8:11]
    u = (v1 - v2) @ n
    assert u > 0
    va_ref = v1 - (1 + e) * m2 / (m1 + m2) * u * n
    vb_ref = v2 + (1 + e) * m1 / (m1 + m2) * u * n
    np.testing.assert_allclose(va, va_ref, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(vb, vb_ref, rtol=1e-6, atol=1e-12)
    p0, p1 = m1 * v1 + m2 * v2, m1 * va + m2 * vb
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-13)
    k0, k1 = 0.5 * (m1 * v1 @ v1 + m2 * v2 @ v2), 0.5 * (m1 * va @ va + m2 * vb @ vb)
    m_eff = m1 * m2 / (m1 + m2)
    assert k0 - k1 == pytest.approx(0.5 * m_eff * (1 - e * e) * u * u, rel=1e-6, abs=1e-12)
    if e == 1.0:
        assert k1 == pytest.approx(k0, rel=1e-13)
    for name in ("a", "b"):  # no friction, central impact: no spin
        assert np.abs(res.rigids[name][:, 11:14]).max() < 1e-12


def test_off_centre_impact_on_box_matches_hand_impulse():
    ma, mb, r, e = 0.5, 2.0, 0.1, 0.5
    h = np.array([0.5, 0.25, 0.4])
    y0, z0 = 0.15, 0.05
    va0 = np.array([2.0, 0.0, 0.0])
    data = scene([sphere("ball", [-h[0] - r, y0, z0], va0, r, ma, e),
                  box("box", [0, 0, 0], h, mb, e=e, mu=0.0)], 0.02, 1e-3, impulse={"restitution_threshold": 0.0})
    data["rigid"][0]["friction"] = 0.0
    res = simulate(data)
    n = np.array([1.0, 0, 0])  # from the ball into the box
    rb = np.array([-h[0], y0, z0])  # contact point relative to the box centre; the ball's arm is along n
    Ib_inv = np.diag(3.0 / (mb * np.array([h[1] ** 2 + h[2] ** 2, h[0] ** 2 + h[2] ** 2, h[0] ** 2 + h[1] ** 2])))
    v_ab = va0 - np.zeros(3)
    J = (1 + e) * (v_ab @ n) / (1 / ma + 1 / mb + (np.cross(Ib_inv @ np.cross(rb, n), rb)) @ n)
    _, _, _, vb, wb = columns(res.rigids["box"])
    _, _, _, va, wa = columns(res.rigids["ball"])
    np.testing.assert_allclose(va[-1], va0 - J / ma * n, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(vb[-1], J / mb * n, rtol=1e-6, atol=1e-12)
    w_ref = Ib_inv @ np.cross(rb, J * n)
    # a torque-free box keeps its angular momentum as it turns: compare L in the world frame
    q = res.rigids["box"][-1, 4:8]
    from softbody.builders.rigid import quat_matrix
    R = quat_matrix(q)
    L = R @ np.linalg.inv(Ib_inv) @ R.T @ wb[-1]
    np.testing.assert_allclose(L, np.linalg.inv(Ib_inv) @ w_ref, rtol=1e-6, atol=1e-12)


# ----------------------------------------------------------------------------- against a plane

def test_bounce_heights_follow_e_to_the_2n():
    e, r, h0 = 0.8, 0.1, 1.0
    data = scene([sphere("ball", [0, h0 + r, 0], r=r, e=e)], 2.3, 2e-4, gravity=(0, -G, 0),
                 collider=[{"shape": "plane"}], impulse={"restitution_threshold": 0.0})
    t, x, _, v, _ = columns(simulate(data).rigids["ball"])
    y = x[:, 1]
    apex = [y[k] - r for k in range(1, len(y) - 1) if v[k - 1, 1] > 0 >= v[k, 1]]
    assert len(apex) >= 3
    for n, hn in enumerate(apex[:3], start=1):
        assert hn == pytest.approx(e ** (2 * n) * h0, rel=0.01)


def test_resting_box_settles_below_slop():
    h = [0.5, 0.25, 0.3]
    a = math.radians(4)
    q = [math.cos(a / 2), 0, 0, math.sin(a / 2)]
    slop = 1e-3
    data = scene([box("box", [0, 0.3, 0], h, m=3.0, q=q)], 2.0, 1 / 240, gravity=(0, -G, 0),
                 collider=[{"shape": "plane"}], impulse={"slop": slop})
    t, x, q, v, w = columns(simulate(data).rigids["box"])
    late = t >= 1.0
    speed = np.linalg.norm(v, axis=1) + np.linalg.norm(w, axis=1) * np.linalg.norm(h)
    assert speed[late].max() < 1e-3
    from softbody.builders.rigid import quat_matrix
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    lowest = (corners @ quat_matrix(q[-1]).T + x[-1])[:, 1].min()
    assert 0 <= -lowest < slop


def test_stack_of_five_boxes_stands_for_ten_seconds():
    h = 0.2
    rigid = [box(f"b{k}", [0.01 * (k % 2), h + k * (2 * h + 1e-3), 0], [h, h, h], m=1.0) for k in range(5)]
    res = simulate(scene(rigid, 10.0, 1 / 120, gravity=(0, -G, 0), collider=[{"shape": "plane"}],
                         impulse={"iterations": 30}))
    for k in range(5):
        t, x, q, v, _ = columns(res.rigids[f"b{k}"])
        # it stands: no box drops or tips (without warm starting the upper boxes creep sideways, < 0.5 m in 10 s)
        assert abs(x[-1, 1] - x[0, 1]) < 0.025, k
        assert 2 * math.degrees(math.acos(min(1.0, abs(q[-1, 0])))) < 5.0, k
        assert np.linalg.norm(v[-1]) < 0.1, k


@pytest.mark.parametrize("mu", [0.55, 0.45])
def test_box_on_incline_sticks_or_slides(mu):
    theta = math.atan(0.5)
    n = np.array([-math.sin(theta), math.cos(theta), 0.0])
    down = np.array([-math.cos(theta), -math.sin(theta), 0.0])
    hy = 0.1
    q = [math.cos(theta / 2), 0, 0, math.sin(theta / 2)]
    data = scene([box("box", list(n * hy), [0.2, hy, 0.15], m=2.0, q=q, mu=mu)], 1.5, 1e-3, gravity=(0, -G, 0),
                 collider=[{"shape": "plane", "normal": list(n)}])
    t, x, _, v, _ = columns(simulate(data).rigids["box"])
    s = (x - x[0]) @ down
    if mu > 0.5:
        assert abs(s[-1]) < 1e-3
    else:
        a_ref = G * (math.sin(theta) - mu * math.cos(theta))
        sel = t > 0.2
        a = np.polyfit(t[sel], v[sel] @ down, 1)[0]
        assert a == pytest.approx(a_ref, rel=0.02)


def test_box_spinning_on_the_floor_stops_by_twist_friction():
    """A cube (half edge a) spinning at w0 about the vertical on a plane rests on its four corners, a sqrt 2 from
    its centre: friction at its limit round the centre takes mu m g a sqrt 2 of torque, so w falls linearly at
    mu g a sqrt 2 / (2 a^2 / 3) and stops at w0 / that; its centre stays put (docs/validation.md section 4)."""
    a, m, mu, w0 = 0.2, 1.5, 0.4, 20.0
    data = scene([box("box", [0, a, 0], [a, a, a], m=m, mu=mu, angular_velocity=[0, w0, 0])], 1.0, 1e-3,
                 gravity=(0, -G, 0), collider=[{"shape": "plane"}])
    t, x, _, _, w = columns(simulate(data).rigids["box"])
    alpha = mu * G * a * math.sqrt(2) / (2 * a * a / 3)
    t_stop = w0 / alpha
    sel = (t > 0.05) & (t < 0.9 * t_stop)
    np.testing.assert_allclose(w[sel, 1], w0 - alpha * t[sel], rtol=0, atol=0.01 * w0)
    assert abs(w[-1, 1]) < 1e-6 and t_stop < 0.8  # it stopped and stays stopped
    assert np.abs(x[:, [0, 2]]).max() < 1e-6


# ----------------------------------------------------------------------------- Baumgarte (section 5)

def test_baumgarte_depth_decays_geometrically():
    beta, dt, d0, r = 20.0, 1e-3, 0.01, 0.5
    data = scene([sphere("a", [0, 0, 0], r=r), sphere("b", [2 * r - d0, 0, 0], r=r)], 0.1, dt,
                 impulse={"beta": beta, "slop": 0.0})
    res = simulate(data)
    xa, xb = res.rigids["a"][:, 1:4], res.rigids["b"][:, 1:4]
    depth = 2 * r - np.linalg.norm(xb - xa, axis=1)
    n = np.arange(len(depth))
    np.testing.assert_allclose(depth, d0 * (1 - beta * dt) ** n, rtol=1e-9)
    assert np.abs(res.rigids["a"][:, 8:14]).max() == 0.0  # split correction adds no velocity


def test_beta_above_one_over_dt_is_a_scene_error():
    from softbody.simulation import Simulation

    data = scene([sphere("a", [0, 0, 0])], 0.1, 1e-2, impulse={"beta": 150.0})
    with pytest.raises(SceneError, match="impulse.beta: must be below 1/dt"):
        Simulation(parse_scene(data))


# ----------------------------------------------------------------------------- joints

def test_distance_joint_pendulum_keeps_its_length():
    L = 1.0
    data = scene([sphere("pivot", [0, 0, 0], r=0.05, fixed=True), sphere("bob", [L, 0, 0], r=0.05, m=1.0)],
                 1.0, 1e-3, gravity=(0, -G, 0),
                 joint=[{"type": "distance", "a": {"rigid": "pivot"}, "b": {"rigid": "bob"}}])
    t, x, _, v, _ = columns(simulate(data).rigids["bob"])
    length = np.linalg.norm(x, axis=1)
    assert np.abs(length - L).max() < 1e-3
    energy = 0.5 * (v * v).sum(1) + G * x[:, 1]
    assert np.abs(energy).max() < 0.02 * G * L
    assert x[:, 1].min() < -0.99 * L  # it swung through the bottom


def test_distance_joint_between_soft_nodes():
    data = {"simulation": {"duration": 0.5, "dt": 1e-3, "precision": "f64", "gravity": [0, 0, 0], "probe_rate": "step"},
            "body": [{"type": "points", "name": "p", "positions": [[0, 0, 0], [1, 0, 0]], "masses": [1.0, 1.0],
                      "velocities": [[0, 0, 0], [0, 2.0, 0]]}],
            "joint": [{"type": "distance", "a": {"body": "p", "node": 0}, "b": {"body": "p", "node": 1}}],
            "probe": [{"name": "n0", "body": "p", "node": 0}, {"name": "n1", "body": "p", "node": 1}]}
    res = simulate(data)
    x0, x1 = res.probes["n0"][:, 1:4], res.probes["n1"][:, 1:4]
    assert np.abs(np.linalg.norm(x1 - x0, axis=1) - 1.0).max() < 2e-3
    p = res.probes["n0"][:, 4:7] + res.probes["n1"][:, 4:7]
    np.testing.assert_allclose(p, [[0, 2.0, 0]] * len(p), atol=1e-12)


# ----------------------------------------------------------------------------- scene keys

def test_rigid_keys_are_strict():
    with pytest.raises(SceneError, match=r"rigid\[0\].radius: missing required key"):
        parse_scene(scene([{"shape": "sphere", "position": [0, 0, 0]}], 1.0, 1e-3))
    with pytest.raises(SceneError, match=r"joint\[0\].a.rigid: no rigid body named 'x'"):
        parse_scene(scene([sphere("a", [0, 0, 0])], 1.0, 1e-3,
                          joint=[{"type": "distance", "a": {"rigid": "x"}, "b": {"rigid": "a"}}]))
    with pytest.raises(SceneError, match="give either mass"):
        parse_scene(scene([sphere("a", [0, 0, 0], density=10.0)], 1.0, 1e-3))


def test_restart_counts_contacts_afresh():
    """Simulation.restart(): the rigid world's contact counters start again from zero."""
    from softbody.simulation import Simulation

    data = scene([sphere("ball", [0, 0.3, 0], r=0.1)], 0.3, 1e-3, gravity=(0, -G, 0), collider=[{"shape": "plane"}])
    sim = Simulation(parse_scene(data))
    sim.run()
    first = sim.rigid.stats()
    assert first["rigid_contacts_max"] >= 1
    sim.restart()
    sim.run()
    again = sim.rigid.stats()
    for key in ("rigid_contacts_mean", "rigid_contacts_max"):
        assert again[key] == first[key]
    assert sim.rigid.steps == round(0.3 / 1e-3)


# ----------------------------------------------------------------------------- contacts in kernels (issue 14)

def pile(precision="f64"):
    """Boxes, spheres and capsules over a plane, beside a moving, turning box collider."""
    rng = np.random.default_rng(3)
    rigid = []
    for k in range(12):
        x = [rng.uniform(-0.6, 0.6), 0.35 + 0.45 * k // 3, rng.uniform(-0.6, 0.6)]
        q = rng.normal(size=4)
        kind = k % 3
        if kind == 0:
            rigid.append(box(f"b{k}", x, [0.2, 0.15, 0.25], q=list(q / np.linalg.norm(q)), mu=0.6))
        elif kind == 1:
            rigid.append(sphere(f"s{k}", x, r=0.18, mu=0.4, e=0.3))
        else:
            rigid.append({"name": f"c{k}", "shape": "capsule", "radius": 0.1, "length": 0.4, "mass": 1.0,
                          "position": x, "orientation": list(q / np.linalg.norm(q)), "friction": 0.5})
    data = scene(rigid, 0.25, 1 / 240, gravity=(0, -G, 0),
                 collider=[{"shape": "plane"}, {"shape": "box", "center": [0.9, 0.3, 0], "half_extents": [0.1, 0.3, 1.0],
                                                 "velocity": [-0.5, 0, 0], "angular_velocity": [0, 0.8, 0]}])
    data["simulation"]["precision"] = precision
    return data


def test_kernel_contacts_match_the_numpy_reference_in_a_pile():
    from softbody.simulation import Simulation

    sim = Simulation(parse_scene(pile()))
    h = sim.timing.dt
    seen = set()
    for _ in range(4):
        t = sim.steps_done * h
        got, want = sim.rigid.contacts(t, h), sim.rigid.reference_contacts(t, h)
        assert len(got) == len(want)
        for g, w in zip(got, want):
            assert g[:2] == w[:2]
            for a, b in zip(g[2:], w[2:]):
                np.testing.assert_allclose(a, b, atol=1e-9)
            seen.add((g[0] < 0, g[1]))
        sim.step(15)
    assert len(seen) > 8 and any(a for a, _ in seen)  # collider and body pairs both met


def test_rigid_runs_repeat_bit_for_bit_in_f32():
    from softbody.simulation import Simulation

    runs = []
    sim = Simulation(parse_scene(pile("f32")))  # one set-up (an f32 runtime compiles every kernel anew), two runs
    for _ in range(2):
        sim.restart()
        sim.run()
        runs.append(b"".join(np.ascontiguousarray(a).tobytes() for a in sim.rigid.state()))
        assert sim.rigid.stats()["rigid_contacts_max"] > 10
    assert runs[0] == runs[1]


def test_contact_overflow_stops_with_a_clear_error(monkeypatch):
    from softbody.rigid import world
    from softbody.simulation import Simulation

    monkeypatch.setattr(world, "CONTACTS_BASE", 0)
    monkeypatch.setattr(world, "CONTACTS_PER_BODY", 0)
    data = scene([box("base", [0, 0, 0], [0.5, 0.5, 0.5], fixed=True), box("top", [0, 0.999, 0], [0.5, 0.5, 0.5])],
                 0.01, 1e-3, gravity=(0, -G, 0))
    with pytest.raises(RuntimeError, match=r"4 contacts .* exceed the capacity of 1"):
        Simulation(parse_scene(data)).run()  # set-up's compiling step finds them already


# ----------------------------------------------------------------------------- warm starting (issue 14 item 2)

def test_resting_box_warm_start_converges_to_its_weight():
    """A box on the floor: its four corner contacts persist and start each step from the last step's impulses,
    so their sum settles at m g dt (to round-off) and the box stays put (awake: asleep it has no contacts)."""
    from softbody.simulation import Simulation

    m, dt = 2.0, 1 / 240
    sim = Simulation(parse_scene(scene([box("box", [0, 0.25, 0], [0.4, 0.25, 0.3], m=m, mu=0.6)], 4.0, dt,
                                       gravity=(0, -G, 0), collider=[{"shape": "plane"}], impulse={"sleep": False})))
    rigid = sim.rigid
    x0 = rigid.state()[0][0].copy()
    sums = []
    for _ in range(4):
        sim.step(240)
        n = int(rigid.n_old[None])
        keys, lam = rigid.o_key.to_numpy()[:n], rigid.o_lam.to_numpy()[:n]
        assert n == 4 and len({tuple(k) for k in keys}) == 4  # the four bottom corners, one identity each
        sums.append(lam[:, 0].sum())
    np.testing.assert_allclose(sums, m * G * dt, rtol=1e-6)
    assert np.abs(lam[:, 1:].sum(axis=0)).max() < 1e-9  # no net friction on a level floor
    assert np.linalg.norm(rigid.state()[0][0] - x0) < 1e-3


def _tower_drift(n, duration, impulse=None):
    """max over the boxes of a tower of ``n`` 0.5 m boxes (1 kg, mu 0.6, dt 1/240 s) of |x(end) - x(0)|."""
    rigid = [box(f"b{k}", [0, 0.25 + 0.5 * k, 0], [0.25, 0.25, 0.25], mu=0.6) for k in range(n)]
    res = simulate(scene(rigid, duration, 1 / 240, gravity=(0, -G, 0), collider=[{"shape": "plane"}],
                         impulse=impulse))
    return max(float(np.linalg.norm(columns(r)[1][-1] - columns(r)[1][0])) for r in res.rigids.values())


def test_warm_start_holds_a_tower_that_creeps_without_it():
    assert _tower_drift(6, 4.0) < 2e-3  # about 0.3 mm
    # every step from zero (impulse.warm_start = 0): the same tower creeps apart
    assert _tower_drift(6, 4.0, impulse={"warm_start": 0.0}) > 0.05  # about 0.36 m


def test_contact_identities_are_unique_and_every_contact_of_a_resting_pile_carries_over():
    from softbody.bench import pyramid_scene
    from softbody.simulation import Simulation

    sim = Simulation(pyramid_scene(3, 1.0))
    sim.step(10)
    rigid = sim.rigid
    n = int(rigid.n_old[None])
    before = rigid.o_key.to_numpy()[:n]
    assert n > 0 and len({tuple(k) for k in before}) == n
    assert (np.diff(before[:, 0]) >= 0).all()  # sorted by pair, as the warm start's search needs
    for _ in range(10):
        sim.step(1)
        # every contact took over one of last step's: by its key, or (a point clipped on flush faces, whose
        # lines change as the faces shift by round-off) the pair's nearest; none taken twice
        n = int(rigid.n_old[None])
        src = rigid.c_src.to_numpy()[:n]
        assert (src >= 0).all() and len(set(src)) == n


def test_sweeps_end_at_the_tolerance_and_the_pile_still_rests():
    """``impulse.tolerance``: the sweeps end after one that changed no row's relative velocity by more than it times
    dt. A 4-row pyramid resting for 2 s makes a few sweeps a step at the default (0.05 m/s²) and every one of the 20
    allowed at 0, and moves less than 1 mm either way; its contacts stay within the slop, so one position sweep
    a step finds nothing to correct and ends them."""
    from softbody.bench import pyramid_scene
    from softbody.simulation import Simulation

    out = {}
    for tol in (0.05, 0.0):
        sim = Simulation(pyramid_scene(4, 2.0, frame_rate=2.0, impulse={"tolerance": tol, "sleep": False}),
                         fresh_runtime=True)
        res = sim.run()
        names = list(res.rigids)
        drift = max(float(np.linalg.norm(res.rigids[n][-1, 1:4] - res.rigids[n][0, 1:4])) for n in names)
        out[tol] = (res.summary["rigid_sweeps_mean"], res.summary["rigid_position_sweeps_mean"], drift)
        del sim
    assert out[0.05][0] < 10 and out[0.0][0] > 19, out
    assert out[0.05][1] == out[0.0][1] == 1.0, out
    assert out[0.05][2] < 1e-3 and out[0.0][2] < 1e-3, out


def test_kept_manifolds_match_the_narrow_phase_of_a_resting_pile():
    """A box pair that moved less than ``impulse.reuse_distance`` against itself since its contacts were made keeps
    them (points carried with the two bodies, depth recomputed, feature ids and order as made): in a resting
    3-row pyramid each pair keeps as many contacts as its narrow phase makes, each within the distance of one of
    them, with its normal and depth to 2e-6 (f32 round-off on coordinates of a few m); with the distance 0 the
    narrow phase makes every one (the same bits)."""
    from softbody.bench import pyramid_scene
    from softbody.simulation import Simulation

    for reuse in (1e-4, 0.0):
        sim = Simulation(pyramid_scene(3, 1.0, impulse={"reuse_distance": reuse}), fresh_runtime=True)
        sim.step(60)
        rigid, h = sim.rigid, sim.timing.dt
        t = 60 * h
        old = rigid.o_man.to_numpy()[:int(rigid.n_old[None])]
        full = rigid.contacts(t, h)
        kept = rigid.contacts(t, h, keep=True)
        man = rigid.c_man.to_numpy()[:len(kept)]
        if not reuse:
            assert all((p1 == p0).all() and (n1 == n0).all() and d1 == d0 and (a1, b1) == (a0, b0)
                       for (a0, b0, p0, n0, d0, *_), (a1, b1, p1, n1, d1, *_) in zip(full, kept, strict=True))
            continue
        pairs = sorted({(a, b) for a, b, *_ in full})
        assert pairs == sorted({(a, b) for a, b, *_ in kept}) and len(pairs) > 5
        for pair in pairs:
            made = [c for c in full if c[:2] == pair]
            here = [c for c in kept if c[:2] == pair]
            assert len(here) == len(made)
            for _, _, p1, n1, d1, *_ in here:
                near = min(made, key=lambda c: np.linalg.norm(c[2] - p1))
                assert np.linalg.norm(near[2] - p1) < reuse + 2e-6, (pair, near[2], p1)
                np.testing.assert_allclose(n1, near[3], atol=2e-6)
                assert abs(d1 - near[4]) < 2e-6
        carried = sum(bool((old == row).all(axis=1).any()) for row in man)  # a kept row copies last step's record
        assert carried >= len(kept) // 2, (carried, len(kept))
        del sim


# ----------------------------------------------------------------------------- kernels shared across sizes

SIZED_RUN = """
import sys
import softbody
from softbody.bench import pyramid_scene
softbody.run(pyramid_scene(int(sys.argv[1]), 0.05), out=sys.argv[2])
"""


def test_a_pyramid_of_another_size_loads_every_kernel_from_the_cache(tmp_path):
    """The rigid world's fields are bucketed and its kernels read the true sizes at run time
    (rigid/world.py, "Bucketed fields"): a 12-row pyramid (78 boxes) run after a 10-row one (55) with the
    same offline cache compiles no kernel and adds no cache file."""
    import json
    import os
    import subprocess
    import sys

    cache = tmp_path / "ticache"
    env = {**os.environ, "TI_OFFLINE_CACHE_FILE_PATH": str(cache)}
    tics, summaries = [], []
    for rows in (10, 12):
        out = tmp_path / f"rows{rows}"
        r = subprocess.run([sys.executable, "-c", SIZED_RUN, str(rows), str(out)], capture_output=True, text=True,
                           env=env, timeout=900)
        assert r.returncode == 0, r.stderr
        summaries.append(json.loads((out / "summary.json").read_text()))
        tics.append(sorted(p.name for p in cache.rglob("*.tic")))
    (s10, s12), (t10, t12) = summaries, tics
    assert s10["rigid_bodies"] == 55 and s12["rigid_bodies"] == 78
    assert s10["kernels_compiled"] > 0 and t10
    assert s12["kernels_compiled"] == 0 and s12["kernels_loaded"] == s10["kernels_compiled"] + s10["kernels_loaded"]
    assert t12 == t10
