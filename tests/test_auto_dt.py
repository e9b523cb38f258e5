"""dt = "auto" never diverges on the example scenes (first 0.1 s of each).

Every example runs with its own integrator; every integrator runs on three small examples that
cover springs, contact and a lattice (all 55 combinations pass too, in about 4 minutes).
"""
import pytest
from conftest import ROOT

from softbody.scene import SceneError, load_scene

EXAMPLES = sorted(p.stem for p in (ROOT / "examples").glob("*.toml"))
METHODS = ["explicit_euler", "symplectic_euler", "verlet", "rk4", "implicit_euler"]


CASES = [(e, None) for e in EXAMPLES] + [(e, m) for m in METHODS for e in ("hanging_rope", "jelly_block", "flag")]


@pytest.mark.parametrize("example,method", CASES, ids=[f"{e}-{m or 'own'}" for e, m in CASES])
def test_auto_dt_does_not_diverge(example, method):
    from softbody.simulation import Simulation

    overrides = ["simulation.duration=0.1", "simulation.dt=auto"] + ([f"simulation.integrator={method}"] if method else [])
    scene = load_scene(ROOT / "examples" / f"{example}.toml", overrides)
    try:
        sim = Simulation(scene)
    except SceneError as e:  # explicit Euler on undamped springs has no stable dt: refused, not run
        assert method == "explicit_euler" and "no stable step" in str(e)
        return
    result = sim.run()
    assert result.status == "ok", result.message
    assert sim.timing.dt <= sim.scene.simulation.dt_safety * sim.stability.dt_limit * (1 + 1e-9)
