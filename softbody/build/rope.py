"""`rope` bodies: a straight chain of nodes from `start` to `end`."""
import numpy as np

from . import Built, Springs, register


@register("rope")
def build_rope(spec, scene, where):
    n = spec.nodes
    t = np.linspace(0.0, 1.0, n)[:, None]
    x = (1 - t) * np.asarray(spec.start) + t * np.asarray(spec.end)
    pairs = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)
    springs = Springs()
    springs.add(pairs, spec.stiffness, spec.damping, "structural")
    return Built(x=x, springs=springs, cells={"line": pairs},
                 pins={"start": np.array([0]), "end": np.array([n - 1])})
