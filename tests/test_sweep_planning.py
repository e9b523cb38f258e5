"""The pieces a sweep runs once a run while it plans (scene copies, collider frames): the same results as
the general tools they stand in for."""
import datetime

import numpy as np

from softbody.colliders import cross3, frame_from_y
from softbody.scene import _copy_toml


def test_cross3_is_np_cross_bit_for_bit():
    rng = np.random.default_rng(3)
    special = np.array([0.0, -0.0, 1.0, -1.0, 1e-300, 1e300, np.inf, np.nan, 0.9, 1 / 3])
    pairs = [(rng.normal(size=3) * 10.0 ** rng.integers(-5, 5, 3), rng.normal(size=3)) for _ in range(2000)]
    pairs += [(rng.choice(special, 3), rng.choice(special, 3)) for _ in range(2000)]
    with np.errstate(all="ignore"):
        for a, b in pairs:
            assert cross3(a, b).tobytes() == np.cross(a, b).tobytes(), (a, b)


def test_frame_from_y_is_a_rotation_onto_the_axis():
    for axis in ([0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.3, -2.0, 0.5]):
        R = frame_from_y(axis)
        assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
        assert np.allclose(R[:, 1], np.asarray(axis) / np.linalg.norm(axis))


def test_copy_toml_is_a_deep_copy():
    data = {"a": [1, {"b": [2.0, "x"]}], "when": datetime.date(2024, 1, 2), "t": {"u": True}}
    copy = _copy_toml(data)
    assert copy == data
    copy["a"][1]["b"].append(3)
    copy["t"]["u"] = False
    assert data == {"a": [1, {"b": [2.0, "x"]}], "when": datetime.date(2024, 1, 2), "t": {"u": True}}
