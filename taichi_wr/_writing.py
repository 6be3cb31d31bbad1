"""Result files that are never seen half-written, whatever stops the writer (a full disk, Ctrl-C, kill -9).

Every result file is written under a temporary name in its own folder (``.tmp-`` + random +
the file's suffix, so writers that choose the format from the suffix still work; readers and the
sweep's resume ignore names starting with a dot), flushed to the disk with ``fsync`` (on Linux a
full disk or quota may only show there, when the delayed blocks are allocated) and renamed into
place. If anything fails, the temporary file is removed and an :class:`~taichi_wr.errors.OutputError`
names the file: the file of that name, if there was one, is unchanged.

:func:`atomic_output` does that for one file; :class:`OutputSet` for the files of one run, all
written first and renamed together at the end, so that a folder never mixes a new
``timeseries.parquet`` with an old ``summary.json`` (docs/failure_modes.md).
"""

from __future__ import annotations

import contextlib
import errno as _errno
import os
import shutil
import tempfile
from pathlib import Path

from taichi_wr.errors import ConfigError, OutputError, TaichiWRError

__all__ = ["MIN_FREE_BYTES", "TMP_PREFIX", "OutputSet", "atomic_output", "check_free_space", "free_space_note",
           "output_error", "staged_outputs"]

#: Prefix of the temporary files (dot files: pyarrow datasets and the sweep's chunk glob skip them).
TMP_PREFIX = ".tmp-"

_FULL = {_errno.ENOSPC, _errno.EFBIG, getattr(_errno, "EDQUOT", _errno.ENOSPC)}


#: Errors of the name or place asked for (input, exit 2), not of the disk (exit 4).
_BAD_NAME = {_errno.ENAMETOOLONG, _errno.ENOTDIR, _errno.EISDIR, _errno.EINVAL, _errno.ENOENT, _errno.EEXIST}


def output_error(path, exc: BaseException) -> TaichiWRError:
    """The error to raise for ``path`` from the OSError (or a library's wrapper of one) that stopped its
    writing: a ConfigError where the name or folder is the problem (a name too long, a file where a
    folder should be), else an OutputError (a full disk or quota, no permission, an I/O error)."""
    code = getattr(exc, "errno", None)
    text = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
    if code is None and "No space left" in text:  # pyarrow's and rerun's wrappers keep only the text
        code = _errno.ENOSPC
    if code in _BAD_NAME:
        return ConfigError(f"{path}: cannot write ({text})")
    if code in _FULL:
        text += free_space_note(path) + ": the disk or quota is full"
    return OutputError(path, text, code)


#: A run or sweep does not start with less than this free in its output folder: it could not
#: write its results, and rerun (0.46) can hang for good when its file writer fails on the
#: recording's first bytes (seen on a full 64 kB tmpfs; a later failure only makes its flush raise).
MIN_FREE_BYTES = 1 << 20


def check_free_space(folder, what: str) -> None:
    """OutputError naming ``what`` (the file or folder to be written) where the file system of
    ``folder`` (or of its nearest existing parent) has less than MIN_FREE_BYTES free."""
    place = Path(folder).absolute()
    while not place.exists() and place.parent != place:
        place = place.parent
    try:
        free = shutil.disk_usage(place).free
    except OSError:
        return  # cannot tell: the writes themselves will say
    if free < MIN_FREE_BYTES:
        raise OutputError(what, f"only {free / 1e6:.2f} MB free there (at least {MIN_FREE_BYTES / 1e6:.1f} MB "
                          "needed to start): the disk or quota is full; nothing was run", _errno.ENOSPC)


def free_space_note(path) -> str:
    """``"; 0.3 MB free there"`` for the file system of ``path``'s folder, or ``""``."""
    try:
        free = shutil.disk_usage(Path(path).parent).free
    except OSError:
        return ""
    return f"; {free / 1e6:.1f} MB free there"


def _sync(path) -> None:
    """fsync a written file (its data on the disk before the rename makes it visible). Tests
    replace this to simulate a full disk (tests/test_reliability_faults.py)."""
    fd = os.open(path, os.O_RDWR)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _temp_beside(path: Path) -> Path:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            name_max = os.pathconf(path.parent, "PC_NAME_MAX")
        except (OSError, ValueError, AttributeError):  # not POSIX, or not told
            name_max = 255
        if len(os.fsencode(path.name)) > name_max:  # the rename would fail, after the writing
            raise ConfigError(f"{path}: cannot write (File name too long: {len(os.fsencode(path.name))} bytes, the "
                              f"file system takes {name_max})")
        fd, tmp = tempfile.mkstemp(prefix=TMP_PREFIX, suffix=path.suffix, dir=path.parent)
        os.close(fd)
    except OSError as exc:
        raise output_error(path, exc) from None
    return Path(tmp)


def _discard(tmp) -> None:
    with contextlib.suppress(OSError):
        os.unlink(tmp)


@contextlib.contextmanager
def _written(path: Path):
    """Yield a temporary path beside ``path``; when the block ends, fsync it. Any failure removes it."""
    tmp = _temp_beside(path)
    try:
        yield tmp
        _sync(tmp)
        os.chmod(tmp, 0o644)
    except TaichiWRError:
        _discard(tmp)
        raise
    except OSError as exc:
        _discard(tmp)
        raise output_error(path, exc) from None
    except BaseException:
        _discard(tmp)
        raise


@contextlib.contextmanager
def atomic_output(path):
    """``with atomic_output(path) as tmp: write(tmp)``: the file appears at ``path`` complete, or not at all.

    Raises OutputError (naming ``path``) when the folder cannot be written or the disk is full."""
    path = Path(path)
    with _written(path) as tmp:
        yield tmp
    try:
        os.replace(tmp, path)
    except OSError as exc:
        _discard(tmp)
        raise output_error(path, exc) from None


class OutputSet:
    """The files of one run: each written and fsynced under a temporary name, all renamed into place
    by :meth:`commit` in the order they were added (put the summary last), or all removed by
    :meth:`abort`. A failure while writing leaves the folder as it was before the run."""

    def __init__(self):
        self._staged: list[tuple[Path, Path, bool]] = []  # (temporary, final, owned: remove on abort)

    @contextlib.contextmanager
    def file(self, path):
        """``with outputs.file(path) as tmp: write(tmp)``; renamed to ``path`` at commit."""
        path = Path(path)
        with _written(path) as tmp:
            yield tmp
        self._staged.append((tmp, path, True))

    def adopt(self, written, path) -> None:
        """Rename an already complete file (the rerun recording's ``.partial``) with the others at commit;
        abort leaves it where it is."""
        self._staged.append((Path(written), Path(path), False))

    @property
    def paths(self) -> list[Path]:
        return [final for _tmp, final, _owned in self._staged]

    def commit(self) -> None:
        for i, (tmp, path, _owned) in enumerate(self._staged):
            try:
                os.replace(tmp, path)  # a rename: needs no space, fails only on a broken folder
            except OSError as exc:  # the ones before are in place; this one and the rest are removed
                self._staged = self._staged[i:]
                self.abort()
                raise output_error(path, exc) from None
        self._staged = []

    def abort(self) -> None:
        for tmp, _path, owned in self._staged:
            if owned:
                _discard(tmp)
        self._staged = []


@contextlib.contextmanager
def staged_outputs(folder):
    """``with staged_outputs(out) as files: ...files.file(path)...``: commit when the block ends
    well, else remove every file written so far. An OutputError then says that ``folder`` holds what
    it held before (and where an adopted file, the recording, was left)."""
    staged = OutputSet()
    try:
        yield staged
        staged.commit()
    except OutputError as exc:
        kept = [str(tmp) for tmp, _final, owned in staged._staged if not owned]  # noqa: SLF001
        staged.abort()
        note = f"; none of this run's results was written, {folder} holds what it held before"
        if kept:
            note += f"; the recording is left in {', '.join(kept)}"
        raise OutputError(exc.path, exc.reason + note, exc.errno) from None
    except BaseException:
        staged.abort()
        raise
