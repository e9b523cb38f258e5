"""The Taichi runtime of this process: one object owns ``ti.init``, the precision and the field trees.

Taichi has one runtime per process.  Re-initialising it (for another precision or back end, or to
start afresh) frees every field made before, and a CPU runtime holds at most 512 field trees (each
batch of fields made between kernel launches is a tree; a small Simulation makes a handful).
:data:`RUNTIME` keeps both limits away from the user:

- it re-initialises only when no :class:`~softbody.Simulation` that holds fields is alive; a
  Simulation of another precision or back end while one is alive is refused with one line, never
  built by freeing the live one's fields;
- when the field trees run low and nothing is alive, it starts afresh by itself, so a script may
  build and drop Simulations in a loop for as long as it likes; with too many alive at once it
  refuses with one line instead of crashing.

On a CPU the runtime starts :func:`cpu_threads` threads: the environment variable
``SOFTBODY_THREADS`` when it is set (a whole number, at least 1), else Taichi's default (every
core).  A sweep sets it in each run's process to max(1, cores // workers), so that N runs side by
side do not start N times as many threads as there are cores.
"""
from __future__ import annotations

import contextlib
import gc
import io
import os
import weakref

from . import taichi_front
from .rows import BUCKET_MAX, MIN_BUCKET, bucket  # noqa: F401  (Taichi-free: the memory estimate uses it)


def _import_taichi():
    """Taichi without its banner (stdout) and info lines (its logger, read from TI_LOG_LEVEL at import).

    TI_LOG_LEVEL is set for the import only, then the environment is as it was.
    """
    had = "TI_LOG_LEVEL" in os.environ
    os.environ.setdefault("TI_LOG_LEVEL", "warn")
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            import taichi
    finally:
        if not had:
            del os.environ["TI_LOG_LEVEL"]
    return taichi


ti = _import_taichi()
taichi_front.install(ti)

ARCHS = ("cpu", "cuda", "vulkan")
#: field trees a CPU runtime holds (Taichi 1.7.4); past it, a segmentation fault
MAX_TREES = 512
#: trees kept free for one more Simulation: a scene with every feature makes about 12
TREES_PER_SIMULATION = 32


#: the most Taichi's offline kernel cache (~/.cache/taichi) may hold before it deletes its least recently used
#: quarter.  Taichi's own default, 100 MB, is less than softbody's kernels take (a rigid world's step kernel
#: is up to 1.2 MB; this machine's cache sat at the limit, 73 to 97 MB in 1300 kernels, after a test run),
#: so kernels were deleted and compiled again: a minute or more for each rigid scene
KERNEL_CACHE_BYTES = 1024 ** 3  # Taichi keeps it in a 32-bit int

#: Taichi's compile options softbody sets, each unless its ``TI_<NAME>`` environment variable is set (then
#: Taichi reads that).  ``cfg_optimization`` is the pass of Taichi's optimiser that forwards stores to loads
#: and removes dead stores over the control-flow graph of a whole kernel; on the fused step kernels it took
#: most of a first run (a rigid scene: minutes of CPU and over 1 GB of memory) and bought nothing measurable
#: at run time.  ``opt_level`` 0 (Taichi's default is 1) leaves out the one more pass it gates in 1.7.4, the
#: common-subexpression elimination over a whole kernel: it halved a rigid scene's first compile again, left
#: every output the same and cost the pyramids' steps 1.5 to 4 % (docs/benchmark.md, Start-up)
COMPILE_OPTIONS = {"cfg_optimization": False, "opt_level": 0}

#: environment variable: threads of the CPU runtime (unset: one a core)
THREADS_ENV = "SOFTBODY_THREADS"


def cpu_threads():
    """Threads the CPU runtime starts: ``SOFTBODY_THREADS`` when set, else None (Taichi's default, one
    a core).  A value that is not a whole number of at least 1 is a ValueError naming the variable."""
    text = os.environ.get(THREADS_ENV, "").strip()
    if not text:
        return None
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"{THREADS_ENV}: give a whole number of threads, at least 1; got {text!r}")
    return n


class RuntimeBusy(RuntimeError):
    """The runtime cannot host another Simulation while the live ones hold it."""


class Runtime:
    """Owns Taichi's initialisation for this process (use the module's :data:`RUNTIME`).

    Attributes
    ----------
    config : (precision, arch) or None
        How Taichi was last initialised by softbody ("f32" | "f64", "cpu" | "cuda" | "vulkan").
    inits : int
        Initialisations so far (each freed every field made before it).
    """

    def __init__(self):
        self.config = None
        self.inits = 0
        self._live: "weakref.WeakSet" = weakref.WeakSet()

    # ------------------------------------------------------------------ queries
    @property
    def live(self) -> list:
        """The objects (Simulations) whose fields live in the runtime now."""
        return list(self._live)

    def trees(self) -> int:
        """Field trees the runtime holds now (0 before the first init)."""
        if self.config is None:
            return 0
        from taichi.lang import impl

        return int(impl.get_runtime().prog.get_snode_tree_size())

    def real(self):
        """The float type of the current runtime."""
        return ti.f64 if self.config and self.config[0] == "f64" else ti.f32

    def np_real(self):
        """The NumPy float type matching :meth:`real`."""
        import numpy as np

        return np.float64 if self.config and self.config[0] == "f64" else np.float32

    # ------------------------------------------------------------------ use
    def acquire(self, owner=None, precision: str = "f32", arch: str = "cpu", fresh: bool = False) -> None:
        """Make the runtime ready for ``owner`` (a Simulation about to make its fields) and hold it for it.

        ``fresh`` starts a new runtime when nothing is alive (what a new process would have: the
        same field numbering, so kernels come from Taichi's offline cache).  Raises
        :class:`RuntimeBusy` when the live Simulations rule out what is asked.
        """
        want = (precision, arch)
        low = self.trees() + TREES_PER_SIMULATION > MAX_TREES
        if self.config != want or low or fresh:
            if self._live:
                gc.collect()  # Simulations dropped by the caller but held in reference cycles
        if self.config != want:
            if self._live:
                raise RuntimeBusy(f"cannot build a {precision} Simulation on {arch} while {len(self._live)} "
                                  f"{self.config[0]} Simulation(s) on {self.config[1]} are alive in this process "
                                  "(Taichi has one precision a process): drop them first, or run it in its own "
                                  "process (softbody.run from a new process, or softbody.sweep)")
            self._init(precision, arch)
        elif low:
            if self._live:
                raise RuntimeBusy(f"the Taichi runtime holds {self.trees()} of its {MAX_TREES} field trees for "
                                  f"{len(self._live)} live Simulation(s); drop some before building another")
            self._init(precision, arch)
        elif fresh and not self._live:
            self._init(precision, arch)
        if owner is not None:
            self._live.add(owner)

    def release(self, owner) -> None:
        """``owner`` no longer needs its fields (they are freed at the next fresh start)."""
        self._live.discard(owner)

    def _init(self, precision: str, arch: str) -> None:
        if arch not in ARCHS:
            raise ValueError(f"arch must be one of {', '.join(ARCHS)}, got {arch!r}")
        fp = ti.f64 if precision == "f64" else ti.f32
        # fast_math off: with it LLVM may fuse a * b - c * d into an FMA one way in the serialized kernel
        # and the other way in the parallel one (seen in node-triangle contact), so the two would not
        # agree bit for bit; IEEE arithmetic costs nothing measurable on the benchmark cloth
        threads = cpu_threads()  # read before ti.init, so a bad value leaves the runtime as it was
        extra = {"cpu_max_num_threads": threads} if threads else {}
        extra.update({k: v for k, v in COMPILE_OPTIONS.items() if f"TI_{k.upper()}" not in os.environ})
        with contextlib.redirect_stdout(io.StringIO()):
            ti.init(arch=getattr(ti, arch), default_fp=fp, default_ip=ti.i32, offline_cache=True, random_seed=0,
                    fast_math=False, log_level=ti.WARN, offline_cache_max_size_of_files=KERNEL_CACHE_BYTES, **extra)
        self.config = (precision, arch)
        self.inits += 1


#: the runtime of this process
RUNTIME = Runtime()


def ensure(precision: str = "f32", arch: str = "cpu", fresh: bool = False) -> None:
    """Initialise Taichi for ``precision`` and ``arch`` unless it already is (for code outside a Simulation).

    Refuses (:class:`RuntimeBusy`) to re-initialise under a live Simulation.
    """
    RUNTIME.acquire(None, precision, arch, fresh)


def real():
    """The float type of the current runtime."""
    return RUNTIME.real()


def np_real():
    """The NumPy float type matching :func:`real`."""
    return RUNTIME.np_real()
