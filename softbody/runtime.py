"""Taichi runtime set-up: initialised once per process for a given precision and arch."""
from __future__ import annotations

import contextlib
import io
import os

os.environ.setdefault("TI_LOG_LEVEL", "warn")  # no info lines from Taichi's logger
with contextlib.redirect_stdout(io.StringIO()):  # taichi prints a banner on import
    import taichi as ti

ARCHS = ("cpu", "cuda", "vulkan")
_current = None


def ensure(precision: str = "f32", arch: str = "cpu", fresh: bool = False) -> None:
    """Initialise Taichi for ``precision`` ("f32" | "f64") and ``arch``, re-initialising on change.

    ``fresh`` re-initialises even without a change: the runtime a new process would start with.
    Re-initialising frees every field made before, so run one simulation at a time per process.
    """
    global _current
    if _current == (precision, arch) and not fresh:
        return
    fp = ti.f64 if precision == "f64" else ti.f32
    # fast_math off: with it LLVM may fuse a * b - c * d into an FMA one way in the serialized kernel
    # and the other way in the parallel one (seen in node-triangle contact), so the two would not
    # agree bit for bit; IEEE arithmetic costs nothing measurable on the benchmark cloth
    with contextlib.redirect_stdout(io.StringIO()):
        ti.init(arch=getattr(ti, arch), default_fp=fp, default_ip=ti.i32,
                offline_cache=True, random_seed=0, fast_math=False)
    _current = (precision, arch)


def real():
    """The float type of the current runtime."""
    return ti.f64 if _current and _current[0] == "f64" else ti.f32


def np_real():
    """The NumPy float type matching :func:`real`."""
    import numpy as np
    return np.float64 if _current and _current[0] == "f64" else np.float32
