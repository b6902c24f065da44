"""Atomic file output: write to a temporary sibling, then rename over the target.

A reader never sees a half-written image: either the old file (or none) is at
``path``, or the complete new one.  ``os.replace`` is atomic on POSIX and on
Windows when source and target are on the same volume, which is why the
temporary file lives in the target's own directory.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import threading
from collections.abc import Iterator

from ..core.errors import SettingsError

#: Permission bits a newly created file gets before the umask (what ``open()`` uses).
_DEFAULT_FILE_MODE = 0o666

#: Temporaries of the atomic writes in progress (so a forced exit can remove them).
_PENDING: set[str] = set()
_PENDING_LOCK = threading.Lock()


def remove_pending() -> None:
    """Delete the temporaries of every atomic write and temporary folder in progress
    (used by warp_rt.rendering.interrupt.hard_exit, which ends the process without unwinding)."""
    with _PENDING_LOCK:
        pending = list(_PENDING)
        _PENDING.clear()
    for tmp in pending:
        if os.path.isdir(tmp):
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                os.remove(tmp)


@contextlib.contextmanager
def temporary_directory(directory: str, prefix: str) -> Iterator[str]:
    """A temporary folder inside ``directory`` (hidden ``prefix`` name), removed on exit whatever happens.

    Raises:
        SettingsError: ``directory`` is missing or not writable.
    """
    try:
        tmp = tempfile.mkdtemp(dir=directory, prefix=prefix)
    except OSError as err:
        raise SettingsError(f"cannot write in {directory}: {err.strerror or err}") from None
    with _PENDING_LOCK:
        _PENDING.add(tmp)
    try:
        yield tmp
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        with _PENDING_LOCK:
            _PENDING.discard(tmp)


def _current_umask() -> int:
    """Return the process umask (os has no getter: set it and put it back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike) -> Iterator[str]:
    """Yield a temporary path next to ``path``; move it onto ``path`` on success.

    The caller writes the complete file to the yielded path.  When the ``with``
    body finishes without an exception the temporary file is renamed onto
    ``path`` (replacing any old file); on any exception it is deleted and the
    exception propagates, so neither a partial file nor a stray temporary is
    left behind and an existing ``path`` is untouched.

    Args:
        path: destination file.

    Yields:
        The temporary file's path (same directory, hidden name, already created empty).

    Raises:
        SettingsError: the directory is missing or not writable, or ``path`` is a directory.
    """
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise SettingsError(f"cannot write {path}: it is a directory")
    if not os.path.isdir(directory):
        raise SettingsError(f"cannot write {path}: directory {directory} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{os.path.basename(path)}.", suffix=".tmp")
    except OSError as err:
        raise SettingsError(f"cannot write {path}: {err.strerror or err}") from None
    os.close(fd)
    with _PENDING_LOCK:
        _PENDING.add(tmp)
    try:
        # mkstemp creates the file private (0600); give it the mode a plain open() would.
        os.chmod(tmp, _DEFAULT_FILE_MODE & ~_current_umask())
        yield tmp
        try:
            os.replace(tmp, path)
        except OSError as err:
            raise SettingsError(f"cannot write {path}: {err.strerror or err}") from None
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise
    finally:
        with _PENDING_LOCK:
            _PENDING.discard(tmp)
