"""softbody: soft-body and cloth simulation with node-spring meshes on Taichi kernels.

The public face:

- :func:`load_scene` reads and validates a TOML scene, :func:`make_scene` builds one in Python
  (the same tables and validation; no Taichi needed);
- :class:`Simulation` builds the model and kernels; ``step(n)``, ``state()``, ``set_state()``
  drive it from a script and ``run()`` runs it to the end;
- :class:`State` is what changes (node and rigid-body positions and velocities, as NumPy arrays);
- :func:`run` does both and writes the output folder (``.pvd`` series, CSVs, summary.json);
- :func:`sweep` runs a sweep file's runs, or a scene function over a grid, one process each, into a
  pandas DataFrame.
"""
from .errors import SceneError
from .scene import SceneSpec, load_scene, make_scene
from .state import State

__version__ = "0.1.0"


def __getattr__(name):  # Taichi loads only when a simulation is asked for
    if name in ("Simulation", "Diverged"):
        from . import batch, simulation  # noqa: F401  (batch: Simulation([scenes]) makes a BatchSimulation)
        return getattr(simulation, name)
    if name == "run":
        from .runner import run
        return run
    if name == "sweep":
        from .sweeps import sweep
        return sweep
    raise AttributeError(name)


__all__ = ["Diverged", "SceneError", "SceneSpec", "Simulation", "State", "load_scene", "make_scene", "run", "sweep"]
