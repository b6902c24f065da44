"""Warnings of the libraries warp_rt runs on (numpy, Warp, pxr's Python side) never reach the terminal raw.

The ``warp-rt`` command runs every command inside :func:`captured_library_warnings`:
each Python warning raised meanwhile (``RuntimeWarning: overflow encountered in
cast``, a Warp ``UserWarning``) becomes one entry of a warning summary, grouped by
message, naming the stage (or the prim or option set with :func:`warning_context`)
it was raised for and the code that raised it, printed once after the command as
warp_rt's own warnings are (``warp-rt: warning: ...``).  ``--verbose`` also shows
the originals, and the deprecation warnings of dependencies, which are otherwise
dropped as Python drops them by default.  Text that native code writes straight to
file descriptor 2 is handled where it arises (``warp_rt.usd.stage.captured_stderr``
for pxr, ``warp_rt.rendering.device.init_warp`` for Warp's driver probe).

Known causes are prevented at their source (the renderer checks float32 ranges
before casting); this is the net for the rest.
"""

from __future__ import annotations

import contextlib
import os
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field


_context: list[str] = []

#: Categories Python itself hides by default: about a dependency's code, not the user's render.
DEVELOPER_WARNINGS = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)


@contextlib.contextmanager
def warning_context(name: str) -> Iterator[None]:
    """Name what is being worked on (a stage file, a prim, an option) for warnings raised inside."""
    _context.append(name)
    try:
        yield
    finally:
        _context.pop()


#: The warp_rt package folder (this file is warp_rt/core/library_warnings.py).
_PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _origin(filename: str) -> str:
    """A short name of the code that raised a warning: ``warp_rt/renderer.py``, ``numpy/...``, a file name."""
    path = os.path.normpath(os.path.abspath(filename))
    if path.startswith(_PACKAGE_DIR + os.sep):  # this package, wherever it is (a checkout named warp_rt too)
        return "/".join(["warp_rt", *os.path.relpath(path, _PACKAGE_DIR).split(os.sep)])
    parts = path.split(os.sep)
    for package in ("warp", "numpy", "pxr", "scipy", "OpenEXR"):
        if package in parts:
            i = len(parts) - 1 - parts[::-1].index(package)
            return "/".join(parts[i:])
    return os.path.basename(filename)


@dataclass
class LibraryWarnings:
    """Python warnings raised during a command, grouped by (category, message).

    ``entries`` maps ``"RuntimeWarning: overflow encountered in cast"`` to the contexts
    it was raised in (stage, prim or option), the first place that raised it, and a count.
    """

    entries: dict[str, dict] = field(default_factory=dict)

    def add(self, reason: str, context: str, origin: str) -> None:
        entry = self.entries.setdefault(reason, {"contexts": [], "origin": origin, "count": 0})
        if context not in entry["contexts"]:
            entry["contexts"].append(context)
        entry["count"] += 1

    def summary(self) -> list[str]:
        """One line per warning: ``RuntimeWarning: overflow encountered in cast (for stage.usda; raised at
        warp_rt/renderer.py:93, 2 times)``."""
        lines = []
        for reason, e in sorted(self.entries.items()):
            times = f", {e['count']} times" if e["count"] > 1 else ""
            lines.append(f"{reason} (for {', '.join(e['contexts'])}; raised at {e['origin']}{times})")
        return lines

    def __bool__(self) -> bool:
        return bool(self.entries)


@contextlib.contextmanager
def captured_library_warnings(verbose: bool = False) -> Iterator[LibraryWarnings]:
    """Collect the Python warnings raised inside (see :class:`LibraryWarnings`).

    Args:
        verbose: also show each original warning as Python would.
    """
    log = LibraryWarnings()
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        if not verbose:  # warnings for developers of a dependency, not for the user (Python hides them too)
            for category in DEVELOPER_WARNINGS:
                warnings.simplefilter("ignore", category)
        original = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None) -> None:
            text = " ".join(str(message).split())
            log.add(f"{category.__name__}: {text}", _context[-1] if _context else "warp-rt",
                    f"{_origin(filename)}:{lineno}")
            if verbose:
                original(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        yield log
