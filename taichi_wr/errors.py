"""Exceptions with messages a user can act on.

Every error that reaches the command line is one of these; the CLI prints ``str(exc)`` as one
line (``taichi-wr: error: ...``) and exits with status 2, never with a traceback.
"""

from __future__ import annotations


class TaichiWRError(Exception):
    """Base class of all errors this package raises on bad input."""


class ConfigError(TaichiWRError, ValueError):
    """A bad option, scene key or parameter value. The message names the key and what was expected."""


class ProfileError(TaichiWRError, ValueError):
    """A profile file that cannot be used. The message names the file, the line and the reason."""

    def __init__(self, path: object, reason: str, line: int | None = None):
        self.path = str(path)
        self.line = line
        self.reason = reason
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {reason}")


class SolverError(TaichiWRError, RuntimeError):
    """A numerical procedure that could not do its job (e.g. no bracket for the roll iteration)."""


def did_you_mean(name: object, choices) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices`` to an unknown ``name``, or ``""``."""
    import difflib  # noqa: PLC0415 - only on the error path

    close = difflib.get_close_matches(str(name), [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""
