"""Kernels keyed by code, not by scene (issue 31): the soft bodies' fields hold a bucket's rows and every
kernel reads the true counts at run time (kernels/fields.py, "Bucketed fields"), so a scene of another size
and a batch of another size, in the same buckets, compile no kernel: every one comes from the offline cache."""
import numpy as np

import softbody
from softbody.runtime import bucket


def test_a_bucket_is_the_least_power_of_two_of_at_least_16_holding_half_as_much_again():
    assert [bucket(n) for n in (0, 1, 10, 11, 21, 22, 144, 169, 171, 683)] == [16, 16, 16, 32, 32, 64, 256, 256,
                                                                                 512, 2048]


def sheet(resolution: int, stiffness: float = 400.0):
    """A self-colliding cloth (node-node and node-triangle contact) folding over a ball onto the floor."""
    return softbody.make_scene(
        "sheet", simulation={"duration": 0.1, "dt": 1e-3, "frame_rate": 20, "precision": "f64"},
        body=[{"type": "cloth", "name": "sheet", "origin": [-0.5, 0.45, -0.5], "size": [1.0, 1.0],
               "resolution": [resolution, resolution], "stiffness": stiffness, "damping": 0.05, "radius": 0.01,
               "self_collision": True}],
        collider=[{"shape": "sphere", "name": "ball", "center": [0.0, 0.2, 0.0], "radius": 0.25, "friction": 0.3},
                  {"shape": "plane", "name": "floor", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0]}],
        probe=[{"name": "corner", "body": "sheet", "node": 0}])


def run_sheet(resolution: int):
    """(result, node rows, node-triangle contact on, the state's shape) of a fresh run of :func:`sheet`."""
    sim = softbody.Simulation(sheet(resolution), fresh_runtime=True)
    result = sim.run()
    return result, sim.fields.rows, sim.integrator.forces.tris.enabled, sim.state().node_x.shape


def test_a_cloth_of_another_resolution_in_the_bucket_compiles_no_kernel():
    """12 x 12 and 13 x 13 nodes (144 and 169) both take 256 rows: the second run loads every kernel."""
    a, rows_a, _, _ = run_sheet(12)
    b, rows_b, tris, shape = run_sheet(13)
    assert rows_a == rows_b == 256 and tris and shape == (169, 3)
    assert a.status == b.status == "ok" and b.summary["nodes"] == 169
    assert b.summary["kernels_compiled"] == 0 and b.summary["kernels_loaded"] > 0


def jelly(stiffness: float):
    return softbody.make_scene(
        "jelly", simulation={"duration": 0.1, "frame_rate": 20, "probe_rate": "step", "precision": "f64"},
        body=[{"type": "block", "name": "jelly", "origin": [-0.1, 0.12, -0.1], "size": [0.2, 0.2, 0.2],
               "resolution": [3, 3, 3], "mass": 1.0, "stiffness": stiffness, "damping": 0.5, "radius": 0.005}],
        collider=[{"shape": "plane", "name": "floor", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0],
                   "stiffness": 3000.0, "damping": 1.0, "friction": 0.5}],
        probe=[{"name": "top", "body": "jelly", "node": 26}])


def test_a_batch_of_another_size_compiles_no_kernel_and_each_copy_is_its_run_alone():
    """Batches of 5 and then 6 copies, the stiffest the same: 135 and 162 nodes take 256 rows, 790 and 948
    springs 2048, the copies 16 rows, and the probe buffer a bucket of the largest steps a frame
    (kernels/fields.py), so the second batch loads every kernel.  (2 and 3 copies would not do: 316 and 474
    springs take 512 and 1024 rows.)"""
    two = softbody.Simulation([jelly(k) for k in (300.0, 450.0, 600.0, 900.0, 1200.0)], fresh_runtime=True).run()
    from softbody.taichi_front import LEDGER

    before = LEDGER.counts()
    three = softbody.Simulation([jelly(k) for k in (300.0, 450.0, 600.0, 750.0, 900.0, 1200.0)],
                                fresh_runtime=True).run()
    assert all(r.status == "ok" for r in two + three)
    assert three[0].summary["kernels_compiled"] == 0 and three[0].summary["kernels_loaded"] > 0
    assert LEDGER.since(before)["kernels_compiled"] == 0  # nor while it ran (the energy and step kernels)
    for name, rows in two[0].probes.items():  # the same scene, in a batch of 5 and of 6
        assert np.array_equal(rows, three[0].probes[name])
