"""Time integrators, one module each, registered by the name used in ``simulation.integrator``.

Every integrator is a class with ``name``, ``omega_h_limit(zeta)`` (the stable omega h of the
damped test oscillator, used by the stability estimate) and ``advance(n, step0, h)``.  Adding
one means adding a module and importing it below; nothing else changes.
"""
from typing import Dict, Type

from .. import runtime  # noqa: F401  (imports Taichi without its banner)

from .base import Integrator

REGISTRY: Dict[str, Type[Integrator]] = {}


def register(cls):
    REGISTRY[cls.name] = cls
    return cls


def get(name: str) -> Type[Integrator]:
    return REGISTRY[name]


from . import explicit_euler, implicit_euler, rk4, symplectic_euler, verlet  # noqa: E402,F401
