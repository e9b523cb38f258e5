"""The one-line progress bar on stderr shared by runs, renders and sweeps."""
from __future__ import annotations

import sys
import time


class Progress:
    """A one-line progress bar on stderr: simulated time, ETA and node-steps/s (simulated s/s
    for a scene of rigid bodies only).

    Shown only for runs that last longer than ``after`` seconds of wall time.  ``show`` draws
    any task's bar (used by the renderer); calling the object reports a simulation's.
    """

    def __init__(self, stream=None, after: float = 1.0):
        # sys.stderr as it is now, not as it was at import (a test harness swaps it per test)
        self.stream, self.after = (stream if stream is not None else sys.stderr), after
        self.start = time.perf_counter()
        self.last = 0.0
        self.shown = False
        self.tty = getattr(stream, "isatty", lambda: False)()

    def __call__(self, t: float, duration: float, node_steps: int) -> None:
        done = min(t / duration, 1.0) if duration > 0 else 1.0
        if node_steps:
            self.show(done, f"t = {t:.3f}/{duration:g} s", node_steps, "node-steps")
        else:  # rigid bodies only: no soft nodes to count
            self.show(done, f"t = {t:.3f}/{duration:g} s", t, "simulated s")

    def show(self, done: float, what: str, count: float, unit: str, eta=...) -> None:
        """Draw the bar at fraction ``done`` with the text ``what`` and the rate ``count`` ``unit``/s; ``eta``
        (s) if the caller knows better than the time so far scaled by what is left (None: not known yet)."""
        now = time.perf_counter()
        elapsed = now - self.start
        if elapsed < self.after or (now - self.last < (0.2 if self.tty else 5.0) and done < 1.0):
            return
        self.last = now
        if eta is ...:
            eta = elapsed * (1 - done) / done if done > 0 else float("inf")
        bar = "#" * int(30 * done)
        left = "ETA     ? s" if eta is None else f"ETA {eta:5.1f} s"
        line = f"[{bar:<30}] {what}  {left}  {count / elapsed:.3g} {unit}/s"
        self.stream.write(("\r" + line) if self.tty else line + "\n")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown and self.tty:
            self.stream.write("\n")


#: how long a first run's kernels usually take to compile here (an empty kernel cache; docs/benchmark.md, Start-up)
FIRST_COMPILE = "up to 20 s"


class CompileNotice:
    """Says once on stderr that the scene's kernels are compiling (the first run of its layout on this
    machine); a callable for :attr:`softbody.taichi_front.Ledger.on_compile`."""

    def __init__(self, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.told = False

    def __call__(self, ledger) -> None:
        if self.told:
            return
        self.told = True
        self.stream.write(f"compiling kernels: the first run of this scene's layout takes {FIRST_COMPILE} more; "
                          "later runs load them from Taichi's kernel cache\n")
        self.stream.flush()
