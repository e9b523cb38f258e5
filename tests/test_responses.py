"""Every integrator honours every collider response (docs/validation.md, contact section).

One free node meets the plane y = 0, once per integrator and response:

- penalty: a clipped spring-dashpot; the rebound speed over the impact speed is the force-ends
  restitution e(zeta) of the linear spring-dashpot;
- impulse: the normal velocity of a node inside is replaced by -e v_n, so the node leaves at
  exactly e V0 (no push-out: the depth stays below the slop);
- projection: the node is moved back onto the surface after every step, so under gravity it
  rests at y = radius (its velocity is left alone).
"""
import math

import pytest
from conftest import one_node, simulate
from softbody.scene import INTEGRATORS
from softbody.validate.oracles import force_ends_restitution

V0 = 1.0


def _fall(integrator, response, dt, duration, radius=0.0, gravity=(0.0, 0.0, 0.0), **collider):
    data = one_node([0, 0.05, 0], [0, -V0, 0], radius=radius, dt=dt, duration=duration, gravity=list(gravity),
                    integrator=integrator)
    data["collider"] = [{"shape": "plane", "response": response, **collider}]
    result = simulate(data)
    assert result.status == "ok", result.message
    return result.probes["p"]


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_penalty_bounce_matches_force_ends_restitution(integrator):
    m, k, zeta = 1.0, 1.0e4, 0.2
    omega = math.sqrt(k / m)
    e_ref, tc = force_ends_restitution(zeta)
    tc /= omega
    p = _fall(integrator, "penalty", dt=tc / 1000, duration=0.05 / V0 + 2 * tc, stiffness=k,
              damping=2 * zeta * math.sqrt(k * m))
    # first-order methods err by O(omega h) over the contact: 1000 steps in contact keep it under 1 %
    assert p[-1, 5] / V0 == pytest.approx(e_ref, rel=0.01)


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("e", [0.0, 0.5, 1.0])
def test_impulse_leaves_at_e_times_impact_speed(integrator, e):
    p = _fall(integrator, "impulse", dt=1e-4, duration=0.1, restitution=e)
    assert p[:, 2].min() > -V0 * 1e-4 - 1e-12  # inside by at most one step of travel
    assert p[-1, 5] == pytest.approx(e * V0, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_projection_rests_at_the_radius(integrator):
    r = 0.02
    p = _fall(integrator, "projection", dt=1e-3, duration=0.3, radius=r, gravity=(0.0, -9.81, 0.0))
    assert p[-1, 2] == pytest.approx(r, abs=1e-9)
    assert p[:, 2].min() > r - V0 * 1e-3 - 9.81 * 0.3 * 1e-3  # never deeper than one step of travel
