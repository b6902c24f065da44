"""Start-up of the ``warp-rt`` process: the cyclic garbage collector paused while it loads.

Starting a render creates a few hundred thousand long-lived Python objects (Warp's builtins, the
device functions, USD's bindings, the kernel's code generation) and almost no garbage; CPython's
collector would walk that growing heap again and again (about 10% of a small render's process
time here).  The command pauses it (``pause_collection``) and, once the work begins
(``end_startup``: the kernels loaded in ``compile_notice.load_kernels``, the first launch in
``parallel``, a dataset job handed to its executor, or the command's end), moves everything alive
to the permanent generation (``gc.freeze``) and resumes it: later garbage is collected as usual
and never has to walk the start-up's objects.  Only the command does this (``cli.main`` with
``argv=None`` calls ``begin_command``); ``import warp_rt`` from a program changes nothing.

``is_command`` tells the other start-up policies of the command that they apply (its first module compiled
without a precompiled header: ``rendering.compile_flags.first_compile_without_pch``).
"""

from __future__ import annotations

import gc

_paused = False
_command = False


def begin_command() -> None:
    """This process is the ``warp-rt`` command: its start-up policies apply (``pause_collection`` now)."""
    global _command
    _command = True
    pause_collection()


def is_command() -> bool:
    """Whether ``begin_command`` was called in this process."""
    return _command


def pause_collection() -> None:
    """Pause the cyclic collector until ``end_startup`` (reference counting still frees memory)."""
    global _paused
    if gc.isenabled():
        gc.disable()
        _paused = True


def end_startup() -> None:
    """Freeze the objects alive now and resume the collector paused by ``pause_collection`` (else nothing)."""
    global _paused
    if _paused:
        _paused = False
        gc.freeze()
        gc.enable()
