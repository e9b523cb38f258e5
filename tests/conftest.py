import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
ROOT = Path(__file__).resolve().parents[1]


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
