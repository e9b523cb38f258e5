"""Less repeated work in Taichi's Python front end, which runs at every start even when kernels come
from the offline cache.

Taichi 1.7.4 (pinned, the last release) turns each kernel's Python source into its IR on the first
launch in a process, and only then finds the compiled kernel in its cache.  Every ``ti.func`` is
inlined, so a helper called from 100 places is walked 100 times, and at every statement and
expression the walker formats a source-position message (file, line, the line itself, a caret
underline, wrapped to 80 columns with :mod:`textwrap`) in case that node fails to compile.  For the
same source position the message is always the same, so :func:`install` keeps each one the first
time it is made.  Measured on ``examples/snooker_break.toml`` (16 kernels, 34,980 such
messages, 5,099 distinct): see ``docs/benchmark.md``.

The front end also looks up each kernel's and each inlined ``ti.func``'s source file and lines
(``inspect``) at every use; :func:`install` keeps them by code object, since a closure made again
for another Simulation has the same code and so the same source.

Nothing that reaches the compiler changes, so kernels hash to the same offline-cache entries; a
Taichi other than 1.7.4 is left as it is.

:data:`LEDGER` counts the kernels whose first launch in this process compiled them and those it
loaded from Taichi's offline cache, with the seconds each took (front end included), so that a
run can say where its set-up went (``summary.json``: ``compile_s``, ``cache_load_s``) and tell the
user while kernels are compiling.
"""
from __future__ import annotations

import os
import sys
import tempfile
import time

#: the Taichi release whose front end this module knows
TAICHI_VERSION = (1, 7, 4)


def install(ti) -> bool:
    """Memoise the front end's source-position messages; True when installed (Taichi 1.7.4 only)."""
    if tuple(ti.__version__) != TAICHI_VERSION:
        return False
    from taichi.lang.ast import ast_transformer_utils as utils

    ctx_type = utils.ASTTransformerContext
    if getattr(ctx_type.get_pos_info, "softbody_memo", False):
        return True
    made = ctx_type.get_pos_info
    memo: dict = {}

    def get_pos_info(self, node):
        # the message depends on the function's source (file, where it starts, its indent and name)
        # and on the node's span and kind (a multi-line For/While/If/def stops at its body's first line)
        key = (self.file, self.lineno_offset, self.indent, self.func.func.__qualname__, type(node),
               node.lineno, node.end_lineno, node.col_offset, node.end_col_offset, self.src[node.lineno - 1])
        msg = memo.get(key)
        if msg is None:
            msg = memo[key] = made(self, node)
        return msg

    get_pos_info.softbody_memo = True
    get_pos_info.made = made  # Taichi's own, for tests
    ctx_type.get_pos_info = get_pos_info
    _memo_sources()
    _memo_inside_class()
    LEDGER.install(ti)
    return True


def _memo_inside_class() -> None:
    """Taichi asks at every ``@ti.kernel`` and ``@ti.func`` whether the decorator runs in a class body,
    by reading the calling frame's source line through ``inspect.getframeinfo`` (a scan of every
    loaded module each time: 1.3 of the 6.2 s of a warm hanging_rope set-up under cProfile).  The
    answer is the same for the same line of the same code, so it is kept by (code, line)."""
    from taichi.lang import kernel_impl

    made = kernel_impl._inside_class
    if getattr(made, "softbody_memo", False):
        return
    memo: dict = {}

    def inside_class(level_of_class_stackframe):
        # the frame Taichi's own would read: as many up from this one; it is one further from Taichi's,
        # called from here
        try:
            frame = sys._getframe(level_of_class_stackframe)
        except ValueError:
            return made(level_of_class_stackframe + 1)
        key = (frame.f_code, frame.f_lineno)
        hit = memo.get(key)
        if hit is None:
            hit = memo[key] = made(level_of_class_stackframe + 1)
        return hit

    inside_class.softbody_memo = True
    inside_class.made = made
    kernel_impl._inside_class = inside_class


def _memo_sources() -> None:
    """``getsourcefile`` and ``getsourcelines`` of the front end, kept by code object (a kernel's or
    ``ti.func``'s closure made again has the same code, so the same file and lines)."""
    from taichi.lang import kernel_impl
    from taichi.lang.ast import checkers

    files: dict = {}
    lines: dict = {}

    def memo(table, made):
        def lookup(obj):
            code = getattr(obj, "__code__", None)
            if code is None:
                return made(obj)
            hit = table.get(code)
            if hit is None:
                hit = table[code] = made(obj)
            return hit

        lookup.softbody_memo = True
        return lookup

    for module in (kernel_impl, checkers):
        module.getsourcefile = memo(files, module.getsourcefile)
        module.getsourcelines = _fresh_list(memo(lines, module.getsourcelines))


def _fresh_list(lookup):
    """``lookup`` (source lines, first line) with a new list each time: the caller may change it."""
    def getsourcelines(obj):
        src, start = lookup(obj)
        return list(src), start

    getsourcelines.softbody_memo = True
    return getsourcelines


#: Taichi's log levels, lowest first
_LEVELS = ("trace", "debug", "info", "warn", "error", "critical")
#: what Taichi 1.7.4 logs (at level debug) when a kernel comes from its offline cache, and when it compiled one
_FROM_CACHE, _COMPILED = "from cache (key=", "Cache kernel '"


class Ledger:
    """The first launch of each kernel in this process: compiled, or loaded from the offline cache.

    Taichi compiles (or loads) a kernel at its first launch and says which at log level debug;
    the first launch runs with that level on and stderr in a file, whose other lines go back to
    stderr afterwards.  ``on_compile`` (set by a caller, e.g. the run's progress line) is called
    with the ledger after each first launch that compiled.

    Attributes
    ----------
    compiled, loaded : int, kernels compiled / loaded so far
    compile_s, load_s : float, seconds of those first launches (front end, compile or load, the launch)
    """

    def __init__(self):
        self.compiled = self.loaded = 0
        self.compile_s = self.load_s = 0.0
        #: (kernel's qualified name, seconds, compiled) of every first launch, in order
        self.launches = []
        self.on_compile = None
        self._ti = None

    def counts(self) -> tuple:
        """(compiled, loaded, compile_s, load_s) now, for :meth:`since`."""
        return self.compiled, self.loaded, self.compile_s, self.load_s

    def since(self, before: tuple) -> dict:
        """What happened since ``counts()`` returned ``before``: kernels_compiled, kernels_loaded,
        compile_s, cache_load_s."""
        now = self.counts()
        return {"kernels_compiled": now[0] - before[0], "kernels_loaded": now[1] - before[1],
                "compile_s": now[2] - before[2], "cache_load_s": now[3] - before[3]}

    def install(self, ti) -> None:
        from taichi.lang import kernel_impl

        kernel = kernel_impl.Kernel
        if getattr(kernel.launch_kernel, "softbody_ledger", False):
            return
        self._ti = ti
        materialize, launch = kernel.materialize, kernel.launch_kernel
        ledger = self

        def timed_materialize(self, key=None, args=None, arg_features=None):
            if key is not None and key in self.compiled_kernels:
                return materialize(self, key, args, arg_features)
            before, t0 = set(self.compiled_kernels), time.perf_counter()
            out = materialize(self, key, args, arg_features)
            fronts = self.__dict__.setdefault("_softbody_front", {})
            for k in set(self.compiled_kernels) - before:  # the front end's time, added at the first launch
                fronts[id(self.compiled_kernels[k])] = time.perf_counter() - t0
            return out

        def first_launch(self, t_kernel, *args):
            seen = self.__dict__.setdefault("_softbody_launched", set())
            if id(t_kernel) in seen:
                return launch(self, t_kernel, *args)
            seen.add(id(t_kernel))
            front = self.__dict__.get("_softbody_front", {}).pop(id(t_kernel), 0.0)
            return ledger._first(launch, self, t_kernel, args, front)

        reset = kernel.reset

        def reset_launched(self):  # a new runtime: every kernel launches for the first time again
            self.__dict__.pop("_softbody_launched", None)
            self.__dict__.pop("_softbody_front", None)
            return reset(self)

        timed_materialize.softbody_ledger = first_launch.softbody_ledger = True
        kernel.materialize, kernel.launch_kernel, kernel.reset = timed_materialize, first_launch, reset_launched

    def _first(self, launch, kernel, t_kernel, args, front: float):
        t0 = time.perf_counter()
        level = next((lv for lv in _LEVELS if self._ti._logging.is_logging_effective(lv)), "critical")
        log = tempfile.TemporaryFile(mode="w+b")
        saved = os.dup(2)
        try:
            sys.stderr.flush()
            os.dup2(log.fileno(), 2)
            self._ti._logging.set_logging_level("debug")
            try:
                return launch(kernel, t_kernel, *args)
            finally:
                self._ti._logging.set_logging_level(level)
                os.dup2(saved, 2)
                self._account(log, front + time.perf_counter() - t0, kernel.func.__qualname__)
        finally:
            os.close(saved)
            log.close()

    def _account(self, log, seconds: float, name: str) -> None:
        """Count one first launch from its captured log; lines that were not Taichi's debug lines go back to stderr."""
        log.seek(0)
        text = log.read().decode(errors="replace")
        compiled = _COMPILED in text and _FROM_CACHE not in text
        self.launches.append((name, seconds, compiled))
        if compiled:
            self.compiled += 1
            self.compile_s += seconds
        else:
            self.loaded += 1
            self.load_s += seconds
        rest = [line for line in text.splitlines(keepends=True) if not line.startswith(("[D ", "[T "))]
        if rest:
            os.write(2, "".join(rest).encode())
        if compiled and self.on_compile is not None:
            self.on_compile(self)


#: the kernels' first launches in this process
LEDGER = Ledger()

