"""A scene built and steered from Python: a cloth falls over a ball that a script moves.

    python examples/python_api.py [OUT]     (default out/python_api)

The scene is made with :func:`softbody.make_scene` (the tables of a scene file, the same
checks), stepped frame by frame with ``Simulation.step``; between frames the script reads the
state, moves the ball (``move_collider``: it rises under the cloth, then slides sideways) and
writes every frame into ``OUT/python_api.pvd`` for ParaView.
"""
import sys
from pathlib import Path

import numpy as np

import softbody
from softbody.io.writer import RunWriter

scene = softbody.make_scene(
    "python_api",
    simulation={"duration": 1.0, "frame_rate": 30, "precision": "f32"},
    body=[{"type": "cloth", "name": "sheet", "origin": [-0.5, 0.6, -0.5], "size": [1.0, 1.0],
           "resolution": [24, 24], "mass": 0.5, "stiffness": 800.0, "damping": 0.05, "radius": 0.01}],
    # a ball moving at 1 mm/s: a collider is compiled still or moving, and a moving one can be scripted
    collider=[{"shape": "sphere", "name": "ball", "center": [0.0, 0.0, 0.0], "radius": 0.25,
               "velocity": [0.0, 1e-3, 0.0], "friction": 0.3},
              {"shape": "plane", "name": "floor", "friction": 0.5}],
    probe=[{"name": "middle", "body": "sheet", "node": 12 * 24 + 12}],
)
out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/python_api")
sim = softbody.Simulation(scene)
per_frame, frames = sim.timing.steps_per_frame, sim.timing.n_frames - 1
writer = RunWriter(out, scene.name, sim.model)
sim.write_frame(writer)  # frame 0
for frame in range(1, frames + 1):
    t = frame / scene.simulation.frame_rate
    if t < 0.5:
        sim.move_collider("ball", velocity=[0.0, 0.6, 0.0])  # rise into the falling sheet
    else:
        sim.move_collider("ball", velocity=[0.8, 0.0, 0.0])  # then slide out from under it
    state = sim.step(per_frame, recorder=writer)
    sim.write_frame(writer)
    lowest = state.x("sheet")[:, 1].min()
    if frame % 10 == 0:
        print(f"t = {state.t:.2f} s: sheet's lowest node at y = {lowest:+.3f} m, "
              f"middle node at y = {state.x('sheet')[12 * 24 + 12, 1]:+.3f} m")
summary = {"scene": scene.name, "steps": sim.steps_done, "frames": frames + 1, "status": "ok"}
writer.close(summary)
print(f"wrote {writer.pvd.path} ({frames + 1} frames); probes: {len(sim.probes['middle'])} samples")
