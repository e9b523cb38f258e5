"""`rope` bodies: a straight chain of nodes from `start` to `end`.

With ``material`` (linear density, EA) the segments of length h get k = EA / h and each node the
mass of the half segments beside it, so a rope hanging under its own weight stretches by
lambda g L^2 / (2 EA) at any node count (docs/materials.md).  An optional bending rigidity EI adds
the zero-rest-length springs of :func:`~softbody.builders.bending_springs`, kb = EI / h^3.
"""
import numpy as np

from . import Built, Springs, bending_springs, kelvin_voigt, lumped_masses, register


@register("rope")
def build_rope(spec, scene, where):
    n = spec.nodes
    t = np.linspace(0.0, 1.0, n)[:, None]
    x = (1 - t) * np.asarray(spec.start) + t * np.asarray(spec.end)
    pairs = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)
    springs = Springs()
    masses = None
    if spec.material is None:
        springs.add(pairs, spec.stiffness, spec.damping, "structural")
    else:  # k = EA / h for segments of length h; the mass of half a segment either side of a node
        mat, h = spec.material, float(np.linalg.norm(np.subtract(spec.end, spec.start))) / (n - 1)
        k = mat.axial_stiffness / h
        springs.add(pairs, k, kelvin_voigt(k, mat), "structural")
        masses = lumped_masses(mat.linear_density, [h], [n])
        if mat.bending_rigidity is not None:  # EI: 1/2 EI kappa^2 per length, kappa ~ |x_(i-1) - 2 x_i + x_(i+1)| / h^2
            bending_springs(springs, np.arange(n)[None], mat.bending_rigidity / h ** 3)
    return Built(x=x, springs=springs, cells={"line": pairs}, masses=masses,
                 pins={"start": np.array([0]), "end": np.array([n - 1])}, grid=(n, 1, 1))
