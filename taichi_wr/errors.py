"""Exceptions with messages a user can act on.

Every error that reaches the command line is one of these; the CLI prints ``str(exc)`` as one
line (``taichi-wr: error: ...``) and exits with status 2 (4 for an :class:`OutputError`), never
with a traceback (docs/failure_modes.md lists the exit statuses).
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


class OutputError(TaichiWRError, OSError):
    """A result file that could not be written (a full disk or quota, no permission). The message
    names the file; ``.path`` is it and ``.errno`` the system's error number (None if unknown).

    Raised by :mod:`taichi_wr._writing` after it removed its temporary file: the file of that name,
    if there was one, is unchanged. An ``OSError`` too, so code that catches those still does."""

    def __init__(self, path: object, reason: str, errno: int | None = None):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: cannot write ({reason})")
        self.message = f"{self.path}: cannot write ({reason})"
        self.errno = errno
        self.filename = self.path

    def __str__(self) -> str:  # OSError's would be "[Errno N] None: 'path'" once errno is set
        return self.message


class RunInterrupted(KeyboardInterrupt):
    """A run or sweep stopped by Ctrl-C (SIGINT); the message says where it stopped and what was
    saved. A KeyboardInterrupt, so code that catches those still does."""


def did_you_mean(name: object, choices) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices`` to an unknown ``name``, or ``""``."""
    import difflib  # noqa: PLC0415 - only on the error path

    close = difflib.get_close_matches(str(name), [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""
