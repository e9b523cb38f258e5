"""softbody: soft-body and cloth simulation with node-spring meshes on Taichi kernels.

The public face:

- :func:`load_scene` reads and validates a TOML scene (no Taichi needed);
- :class:`Simulation` builds the model and kernels and runs it;
- :func:`run` does both and writes the output folder (``.pvd`` series, CSVs, summary.json);
- :func:`sweep` runs a sweep file's runs, one process each, into a pandas DataFrame.
"""
from .scene import SceneError, SceneSpec, load_scene

__version__ = "0.1.0"


def __getattr__(name):  # Taichi loads only when a simulation is asked for
    if name == "Simulation":
        from .simulation import Simulation
        return Simulation
    if name == "run":
        from .runner import run
        return run
    if name == "sweep":
        from .sweeps import sweep
        return sweep
    raise AttributeError(name)


__all__ = ["SceneError", "SceneSpec", "Simulation", "load_scene", "run", "sweep"]
