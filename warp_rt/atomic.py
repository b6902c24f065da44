"""Atomic file output: write to a temporary sibling, then rename over the target.

A reader never sees a half-written image: either the old file (or none) is at
``path``, or the complete new one.  ``os.replace`` is atomic on POSIX and on
Windows when source and target are on the same volume, which is why the
temporary file lives in the target's own directory.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator

from .errors import SettingsError

#: Permission bits a newly created file gets before the umask (what ``open()`` uses).
_DEFAULT_FILE_MODE = 0o666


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
