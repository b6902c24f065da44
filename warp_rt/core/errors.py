"""Exception types raised for user mistakes.

Every error a user can cause (a bad file, a bad option, bad scene content) is a
``WarpRtError``.  The command line turns it into one line on stderr and exit
code 2; the Python API lets it propagate.  Anything else is a bug.
"""

from __future__ import annotations


class WarpRtError(Exception):
    """Base class of all user-facing errors.  ``str(err)`` is a one-line message."""


class StageError(WarpRtError):
    """The USD stage cannot be opened or its content is invalid (names file or prim)."""


class SettingsError(WarpRtError):
    """A render setting or command-line option is out of range (names the option)."""


class ResourceError(WarpRtError, MemoryError):
    """A render needs more memory (or another resource) than there is (names the size and what is available)."""
