"""The impulse path: rigid bodies, contact generation and a sequential-impulse solver.

- :mod:`.bodies` turns ``[[rigid]]`` specs into NumPy arrays (mass, principal inertia, pose);
- :mod:`.contacts` finds contacts (point, normal, depth) between bodies and against colliders,
  in NumPy: the body counts here are small and the pair tests branch a lot;
- :mod:`.world` keeps the state in Taichi fields and runs one serialized kernel a step:
  external forces, the sequential-impulse solve of contacts and ``[[joint]]`` constraints,
  position correction and quaternion integration.

Nothing here imports ``io``.
"""
