"""Interruption: SIGINT (Ctrl-C) and SIGTERM end every command the same way.

The ``warp-rt`` command installs :func:`signals_as_interrupts` once around whatever
command runs, so every command (render, cost, rays, info and those added later) gets
the same behaviour without code of its own:

* SIGINT and SIGTERM raise :class:`Interrupted` (a ``KeyboardInterrupt``) in the main
  thread.  Output goes through ``warp_rt.output.atomic``, whose temporaries are removed while
  the exception unwinds, so no partial file is left; the command line prints one line
  ``warp-rt: terminated after N of M samples (no output written)`` and exits with
  128 + the signal number (130 for SIGINT, 143 for SIGTERM).
* Python runs signal handlers only between bytecodes of the main thread, so a main
  thread stuck in native code (a kernel compile, a long launch) would not react.  A
  watcher thread is woken by the signal itself (``signal.set_wakeup_fd``); when the
  main thread has not acknowledged the interruption within :data:`GRACE_SECONDS` it
  prints the same line, removes the pending atomic temporaries and ends the process
  with ``os._exit``.
* A second signal while the command winds down (e.g. while ``--keep-partial``
  writes the partial image) ends the process at once the same way.

Work loops report how far they are with :func:`report_progress` (samples of a
progressive render, rows of a one-pass render, configurations of a study); the last
report of the main thread is what the message names.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator

#: Seconds the main thread has, after a signal, to unwind before the process is ended.
GRACE_SECONDS = 1.0

#: Signals handled; the exit code is 128 + the signal number (the shell's convention).
HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: Word used in the message for each signal.
SIGNAL_VERBS = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}


class Interrupted(KeyboardInterrupt):
    """A render or command stopped by SIGINT or SIGTERM.

    Attributes:
        signum: the signal (``signal.SIGINT`` also for a plain KeyboardInterrupt).
        partial: a :class:`warp_rt.core.film.Film` of the samples finished so far, when the
            render was asked to keep them (``RenderSettings.keep_partial``), else None.
    """

    def __init__(self, signum: int = signal.SIGINT, partial=None):
        super().__init__(SIGNAL_VERBS.get(signum, "interrupted"))
        self.signum = int(signum)
        self.partial = partial

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    @property
    def verb(self) -> str:
        return SIGNAL_VERBS.get(self.signum, "interrupted")

    @classmethod
    def from_exception(cls, exc: BaseException, partial=None) -> "Interrupted":
        """An Interrupted for ``exc`` (itself when it is one), with ``partial`` attached."""
        out = exc if isinstance(exc, Interrupted) else cls(signal.SIGINT)
        if partial is not None:
            out.partial = partial
        return out


# --- progress of the main thread's work ---------------------------------------------------

_progress: dict[int, tuple[int, int, str]] = {}
_task: dict[int, tuple[int, int, str]] = {}
_progress_printer: list = []  # [stream] when progress lines are asked for (--log-progress)
_lock = threading.Lock()


def report_progress(done: int, total: int, unit: str) -> None:
    """Record that ``done`` of ``total`` ``unit`` (e.g. "samples", "rows") are finished.

    Called by the calling thread of a render; the message of an interruption names
    the main thread's last report.  Prints a line when :func:`log_progress` is on.
    """
    _progress[threading.get_ident()] = (int(done), int(total), unit)
    if _progress_printer and threading.current_thread() is threading.main_thread():
        print(f"warp-rt: progress: {int(done)} of {int(total)} {unit}", file=_progress_printer[0], flush=True)


def report_task(done: int, total: int, unit: str) -> None:
    """Record the progress of a command made of several renders (e.g. "configurations" of a cost study).

    While a task is reported, the interruption message names it rather than the
    rows or samples of the render inside it.  ``done == total`` ends the task.
    """
    key = threading.get_ident()
    if done >= total:
        _task.pop(key, None)
    else:
        _task[key] = (int(done), int(total), unit)


def clear_progress() -> None:
    """Forget the calling thread's progress (a new piece of work starts)."""
    _progress.pop(threading.get_ident(), None)


def progress_text() -> str:
    """``" after N of M unit"`` for the main thread's last report, or ``""``."""
    main = threading.main_thread().ident
    entry = _task.get(main) or _progress.get(main)
    if entry is None:
        return ""
    done, total, unit = entry
    return f" after {done} of {total} {unit}"


@contextlib.contextmanager
def log_progress(stream=None) -> Iterator[None]:
    """Print one line per :func:`report_progress` of the main thread to ``stream`` (default stderr)."""
    _progress_printer.append(stream or sys.stderr)
    try:
        yield
    finally:
        _progress_printer.pop()


def progress_callback(total: int, unit: str, bar=None) -> Callable[[int], None]:
    """An ``on_rows``-style callback (increments) that updates ``bar`` (tqdm or None) and reports progress."""
    done = [0]
    clear_progress()
    step = max(1, total // 10)  # a printed line every 10 % at most
    last = [-step]

    def on_step(n: int) -> None:
        done[0] += n
        if bar is not None:
            bar.update(n)
        if done[0] - last[0] >= step or done[0] >= total:
            last[0] = done[0]
            report_progress(done[0], total, unit)

    return on_step


_kept: dict[int, str] = {}


def note_kept(text: str | None) -> None:
    """Say what an interruption of the main thread's work keeps (e.g. a dataset's finished items and manifest);
    the line then ends with it instead of "(no output written)".  None: nothing is kept."""
    if text is None:
        _kept.pop(threading.get_ident(), None)
    else:
        _kept[threading.get_ident()] = text


def message(exc: Interrupted, wrote: str | None = None) -> str:
    """The one line printed for an interruption."""
    wrote = wrote or _kept.get(threading.main_thread().ident)
    if wrote is None:
        return f"warp-rt: {exc.verb}{progress_text()} (no output written)"
    return f"warp-rt: {exc.verb}{progress_text()}: {wrote}"


# --- signal handling ------------------------------------------------------------------------

_acknowledged = threading.Event()
_exiting = threading.Lock()
#: The signal ``_handler`` raised Interrupted for in this command (cleared by ``signals_as_interrupts``).
_raised: list[int] = []


def acknowledge() -> None:
    """The main thread has caught the interruption: the watcher lets it finish on its own."""
    _acknowledged.set()


def hard_exit(signum: int) -> None:
    """Print the interruption line, remove pending atomic temporaries, end the process now."""
    if not _exiting.acquire(blocking=False):
        return
    from ..output.atomic import remove_pending

    remove_pending()
    line = message(Interrupted(signum)) + "\n"
    with contextlib.suppress(OSError):
        os.write(2, line.encode())
    os._exit(128 + signum)


def _handler(signum: int, frame) -> None:
    if _acknowledged.is_set():  # a second signal while winding down: stop at once
        hard_exit(signum)
    _raised.append(signum)
    raise Interrupted(signum)


def interruption_behind(exc: BaseException) -> Interrupted | None:
    """The interruption ``exc`` stands for: itself when it is a KeyboardInterrupt, else the signal's
    Interrupted when one was raised in this command; None for an exception of its own.

    The handler raises Interrupted wherever the main thread is, and some library code turns any
    exception into one of its own: numpy, converting a ctypes struct to a dtype (``wp.array`` of a
    Warp struct), clears it and raises ``ValueError: cannot create an OBJECT array``.  Such an
    exception is the interruption all the same (it was a traceback and exit code 1, one SIGTERM in
    about ten in tests/stability/test_interruption.py).
    """
    if isinstance(exc, KeyboardInterrupt):
        return Interrupted.from_exception(exc)
    if _raised:
        return Interrupted(_raised[-1])
    return None


def _watch(sock: socket.socket, grace: float) -> None:
    """Wait for signal bytes on ``sock``; end the process when the main thread does not react in ``grace``."""
    while True:
        try:
            data = sock.recv(16)
        except OSError:
            return
        if not data:  # closed: the command ended
            return
        signum = data[-1]
        if _acknowledged.is_set():
            continue  # the Python handler ends the process for a second signal
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline:
            if _acknowledged.wait(0.02):
                break
        else:
            hard_exit(signum)


#: Filter for the child processes' interpreters (multiprocessing's resource tracker): after an interrupted
#: process pool it reports the pool's semaphores as "leaked" while it removes them itself, a raw warning.
RESOURCE_TRACKER_FILTER = "ignore:resource_tracker:UserWarning"


def _quiet_resource_tracker() -> None:
    """Add RESOURCE_TRACKER_FILTER to PYTHONWARNINGS, inherited by processes started from now on."""
    current = os.environ.get("PYTHONWARNINGS", "")
    if RESOURCE_TRACKER_FILTER not in current:
        os.environ["PYTHONWARNINGS"] = f"{current},{RESOURCE_TRACKER_FILTER}" if current else RESOURCE_TRACKER_FILTER


@contextlib.contextmanager
def signals_as_interrupts(grace: float = GRACE_SECONDS) -> Iterator[None]:
    """Make SIGINT and SIGTERM raise :class:`Interrupted` in the main thread, with a watchdog.

    Outside the main thread (where Python cannot install handlers) this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _acknowledged.clear()
    _raised.clear()
    _quiet_resource_tracker()
    previous = {s: signal.getsignal(s) for s in HANDLED_SIGNALS}
    reader, writer = socket.socketpair()
    writer.setblocking(False)
    old_fd = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
    watcher = threading.Thread(target=_watch, args=(reader, grace), name="warp-rt-signal-watch", daemon=True)
    watcher.start()
    for s in HANDLED_SIGNALS:
        signal.signal(s, _handler)
    try:
        yield
    finally:
        _raised.clear()
        for s, h in previous.items():
            signal.signal(s, h)
        signal.set_wakeup_fd(old_fd)
        with contextlib.suppress(OSError):
            reader.shutdown(socket.SHUT_RDWR)
        writer.close()
        watcher.join(1.0)
        reader.close()
