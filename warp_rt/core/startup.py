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

The end of the process: ``exit_command`` ends the command without Python's interpreter teardown (every
module torn down, every object freed, Warp's JIT modules unloaded: 0.1-0.2 s after a render, nothing
a finished command needs), once its atexit callbacks have run and its output is flushed.
"""

from __future__ import annotations

import atexit
import gc
import os
import sys
import threading
from typing import NoReturn

#: Set (to anything but empty) to end the command with Python's full teardown (profilers, leak checkers).
FULL_EXIT_VARIABLE = "WARP_RT_FULL_EXIT"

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


def exit_command(code: int) -> NoReturn:
    """End the ``warp-rt`` process with exit status ``code``, skipping the interpreter's teardown.

    The atexit callbacks run first (logging's flush, Ray's shutdown, coverage tools), then standard output
    and error are flushed, then ``os._exit``.  The full ``sys.exit`` is kept while a non-daemon thread other
    than the main one is alive (its work must finish; the renderer's row workers are daemons and idle by
    then) and when ``$WARP_RT_FULL_EXIT`` is set.  Files a command writes are closed before it returns
    (warp_rt.atomic), so none waits for the teardown to be flushed.
    """
    others = [t for t in threading.enumerate() if t is not threading.main_thread() and not t.daemon and t.is_alive()]
    if others or os.environ.get(FULL_EXIT_VARIABLE):
        sys.exit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe or stream: nothing left to say
            pass
    os._exit(code)
