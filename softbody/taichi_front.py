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

Nothing that reaches the compiler changes, so kernels hash to the same offline-cache entries; a
Taichi other than 1.7.4 is left as it is.
"""
from __future__ import annotations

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
    return True

