"""`points` bodies: nodes and springs listed one by one."""
import numpy as np

from . import SPRING_KINDS, Built, Springs, register


@register("points")
def build_points(spec, scene, where):
    x = np.asarray(spec.positions, dtype=np.float64)
    ij = np.array([s[:2] for s in spec.springs], dtype=np.int64).reshape(-1, 2)
    full = [s if len(s) == 5 else [*s, spec.stiffness, spec.damping, np.nan] for s in spec.springs]
    params = np.array([s[2:] for s in full], dtype=np.float64).reshape(-1, 3)
    springs = Springs(ij=[ij], k=[params[:, 0]], c=[params[:, 1]], rest=[params[:, 2]],
                      kind=[np.full(len(ij), SPRING_KINDS.index("user"), dtype=np.int8)])
    return Built(x=x, springs=springs, masses=spec.masses, velocities=spec.velocities,
                 cells={"vertex": np.arange(len(x)).reshape(-1, 1), "line": ij})
