"""The errors a user sees: one line each (file, key path, what is allowed), exit code 2 on the command line.

Kept apart from the scene schema so that every stage (model, solver, output) can raise them
without importing pydantic or the schema.
"""


class SceneError(ValueError):
    """Bad input: the message is one line naming file, key path and what is allowed."""


def located(source: str, path: str, message: str) -> SceneError:
    """A :class:`SceneError` at key ``path`` of the scene read from ``source``."""
    return SceneError(f"{source}: {path}: {message}")
