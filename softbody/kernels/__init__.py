"""Taichi kernels and functions, one file per concern.

``fields`` puts a :class:`~softbody.model.Model` into Taichi fields; ``springs`` and
``contact`` build the per-node force functions (gather, no atomics) specialised at compile
time for what the scene uses; ``energy`` evaluates the energy terms for output.
"""

from .. import runtime  # noqa: F401,E402  (imports Taichi without its banner)
