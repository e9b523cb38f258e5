"""dt = "auto" never diverges on the example scenes, with any integrator (first 0.1 s of each)."""
import pytest
from conftest import ROOT

from softbody.scene import SceneError, load_scene

EXAMPLES = sorted(p.stem for p in (ROOT / "examples").glob("*.toml"))
METHODS = ["explicit_euler", "symplectic_euler", "verlet", "rk4", "implicit_euler"]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("example", EXAMPLES)
def test_auto_dt_does_not_diverge(example, method):
    from softbody.simulation import Simulation

    scene = load_scene(ROOT / "examples" / f"{example}.toml",
                       ["simulation.duration=0.1", f"simulation.integrator={method}", "simulation.dt=auto"])
    try:
        sim = Simulation(scene)
    except SceneError as e:  # explicit Euler on undamped springs has no stable dt: refused, not run
        assert method == "explicit_euler" and "no stable step" in str(e)
        return
    result = sim.run()
    assert result.status == "ok", result.message
    assert sim.timing.dt <= sim.scene.simulation.dt_safety * sim.stability.dt_limit * (1 + 1e-9)
