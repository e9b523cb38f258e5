"""The impulse path: rigid bodies, contact generation and a sequential-impulse solver.

- :mod:`.bodies` turns ``[[rigid]]`` specs into NumPy arrays (mass, principal inertia, pose);
- :mod:`.narrow` has the pair tests (point, normal, depth) as Taichi funcs and :mod:`.broad`
  the kernel that runs them over the scene's pairs each step; :mod:`.contacts` is the same in
  NumPy, the reference they are tested against;
- :mod:`.world` keeps the state in Taichi fields and runs serialized kernels a step:
  external forces, the sequential-impulse solve of contacts and ``[[joint]]`` constraints,
  position correction and quaternion integration.

Nothing here imports ``io``.
"""
