import json
import os
import sys
from importlib import metadata
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

sys.path.insert(0, str(Path(__file__).parent))
ROOT = Path(__file__).resolve().parents[1]

# The tests start `python -m softbody ...` with cwd=ROOT; `-m` would put that folder first on the
# child's sys.path, so it would import the checkout, not the installed package.  PYTHONSAFEPATH
# (Python >= 3.11) stops that in every child process the tests start.
os.environ["PYTHONSAFEPATH"] = "1"


def _editable_dir(dist):
    """The folder an editable install points to (its direct_url.json), or None for any other install."""
    text = dist.read_text("direct_url.json")
    info = json.loads(text) if text else {}
    if info.get("dir_info", {}).get("editable") and info.get("url", "").startswith("file:"):
        return Path(unquote(urlparse(info["url"]).path)).resolve()
    return None


def editable_checkouts():
    """Folders that an editable install of the softbody distribution points to (resolved)."""
    return {d for d in map(_editable_dir, metadata.distributions(name="softbody")) if d is not None}


def pytest_configure(config):
    """Fail the session when the tests would test the source tree instead of the installed package."""
    import softbody

    here = Path(softbody.__file__).resolve().parent
    if here != ROOT / "softbody" or ROOT in editable_checkouts():
        return  # the installed package, or an editable install of this very checkout
    installed = []
    for dist in metadata.distributions(name="softbody"):
        init = Path(dist.locate_file("softbody/__init__.py"))
        if _editable_dir(dist) is not None:
            installed.append(f"an editable install of {_editable_dir(dist)}")
        elif init.is_file() and init.resolve().parent != here:
            installed.append(str(init.parent))
    raise pytest.UsageError(
        f"softbody was imported from the checkout ({here}), not from the installed package "
        f"({'; '.join(installed) or 'softbody is not installed'}), so the tests would not test what pip installs. "
        "Run the environment's pytest from any folder (`.venv/bin/pytest`, as .ci/run does; `python -m pytest` "
        "puts the current folder first on sys.path), or install this checkout editable (`pip install -e .`).")


def oscillator_toml(damping=None, **simulation) -> str:
    """The sweep tests' small scene as TOML: node 1 of body ``osc`` on a spring (k = 100 N/m, 1 kg) to a
    pinned node, leaving it at 1 m/s along the spring, no gravity, probed (``tip``) every step;
    ``damping`` (N s/m) and ``simulation`` keys (TOML values as text) are added where given."""
    sim = "".join(f"{k} = {v}\n" for k, v in simulation.items())
    body = f"damping = {damping}\n" if damping is not None else ""
    return f"""
[simulation]
duration = 0.2
gravity = [0.0, 0.0, 0.0]
probe_rate = "step"
{sim}
[[body]]
name = "osc"
type = "points"
positions = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
velocities = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
springs = [[0, 1]]
stiffness = 100.0
{body}node_mass = 1.0
pin = [0]

[[probe]]
name = "tip"
body = "osc"
node = 1
"""


class Frames:
    """A recorder that keeps every frame's x, v and energy (copies)."""

    def __init__(self):
        self.x, self.v, self.energy = [], [], []

    def frame(self, index, t, x, v, energy):
        self.x.append(x.copy())
        self.v.append(v.copy())
        self.energy.append(energy.copy())

    def probe_rows(self, rows):
        pass


def simulate(data: dict):
    """Validate a scene dict and run it in memory; returns the RunResult."""
    from softbody.scene import parse_scene
    from softbody.simulation import Simulation

    return Simulation(parse_scene(data)).run()


def one_node(x, v=(0.0, 0.0, 0.0), mass=1.0, radius=0.0, **sim):
    """A scene of a single free node (probed as "p"), for contact and friction cases."""
    return {"simulation": {"precision": "f64", "probe_rate": "step", **sim},
            "body": [{"type": "points", "name": "n", "positions": [list(x)], "masses": [mass],
                      "velocities": [list(v)], "radius": radius}],
            "probe": [{"name": "p", "body": "n", "node": 0}]}


@pytest.fixture
def root():
    return ROOT


@pytest.fixture(autouse=True)
def fresh_taichi_runtime():
    """Each test starts on a fresh Taichi runtime when no Simulation is alive, as a new process would.

    Taichi's offline cache keys a kernel by the numbers of the field trees it reads, and those count
    up through a process; from a fresh runtime a test numbers its fields the same way whatever ran
    before it, so a kernel compiled once (by another test, another worker or an earlier run) is
    loaded from the cache instead of compiled again."""
    if os.environ.get("SOFTBODY_TEST_FRESH", "1") != "0":
        from softbody import runtime

        if runtime.RUNTIME.config is not None:
            runtime.RUNTIME.acquire(None, *runtime.RUNTIME.config, fresh=True)
    yield
