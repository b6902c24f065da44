"""Timing: time_it, once, interleaved (A, B, A, B, optionally pinned to CPUs), timed_run, the load line."""

from __future__ import annotations

import contextlib
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any


@dataclass
class Timing:
    """Seconds of the timed calls of one variant (by the chosen clock; ``wall_times`` always by the wall
    clock), and what its last call returned."""

    times: list[float]
    result: Any = None
    wall_times: list[float] = field(default_factory=list)

    @property
    def min(self) -> float:
        return min(self.times)

    @property
    def median(self) -> float:
        return statistics.median(self.times)

    @property
    def wall_median(self) -> float:
        return statistics.median(self.wall_times or self.times)

    def as_dict(self) -> dict:
        return {"min_s": self.min, "median_s": self.median, "times_s": list(self.times)}


def time_it(fn: Callable[[], Any], repeats: int = 5, warmup: int = 1, *, clock: Callable[[], float] = time.perf_counter,
            sync: Callable[[], Any] | None = None) -> Timing:
    """Time ``repeats`` calls of ``fn`` after ``warmup`` untimed ones (which compile kernels, fill caches).

    Args:
        fn: the work; its last result is kept in ``Timing.result``.
        repeats: timed calls (at least 1).
        warmup: untimed calls first.
        clock: seconds now (``time.perf_counter``; ``time.process_time`` for CPU seconds).
        sync: called after each call and inside the timing (e.g. ``wp.synchronize``).
    """
    return interleaved({"": fn}, repeats, warmup, clock=clock, sync=sync)[""]


def once(fn: Callable[[], Any]) -> tuple[float, Any]:
    """Wall seconds of one call of ``fn`` (no warm-up) and its result: for a build or a first render."""
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def interleaved(variants: Mapping[str, Callable[[], Any]], repeats: int = 5, warmup: int = 1, *,
                clock: Callable[[], float] = time.perf_counter, sync: Callable[[], Any] | None = None,
                pin: Iterable[int] | None = None) -> dict[str, Timing]:
    """Time variants in turn, A, B, A, B, ..., so slow spells of a shared machine hit every one alike.

    Each variant first runs ``warmup`` untimed times (all of A's, then all of B's), then ``repeats``
    rounds time one call of each in order.  ``pin`` runs it all on those CPUs (os.sched_setaffinity).
    """
    results: dict[str, Any] = {}
    times: dict[str, list[float]] = {name: [] for name in variants}
    walls: dict[str, list[float]] = {name: [] for name in variants}
    with pinned(pin):
        for name, fn in variants.items():
            for _ in range(warmup):
                results[name] = fn()
                if sync:
                    sync()
        for _ in range(max(1, repeats)):
            for name, fn in variants.items():
                w0, t0 = time.perf_counter(), clock()
                results[name] = fn()
                if sync:
                    sync()
                times[name].append(clock() - t0)
                walls[name].append(time.perf_counter() - w0)
    return {name: Timing(times[name], results.get(name), walls[name]) for name in variants}


def parse_cpus(text: str) -> set[int]:
    """CPU numbers of a list such as ``"0"``, ``"0,2"`` or ``"0-3"``."""
    cpus: set[int] = set()
    for part in (p.strip() for p in text.split(",") if p.strip()):
        lo, _, hi = part.partition("-")
        cpus.update(range(int(lo), int(hi or lo) + 1))
    return cpus


@contextlib.contextmanager
def pinned(cpus: Iterable[int] | None) -> Iterator[None]:
    """Run the body on ``cpus`` only (this process's affinity, restored after; child processes started
    inside inherit it).  None: no change."""
    if cpus is None or not hasattr(os, "sched_setaffinity"):
        yield
        return
    saved = os.sched_getaffinity(0)
    os.sched_setaffinity(0, set(cpus))
    try:
        yield
    finally:
        os.sched_setaffinity(0, saved)


def timed_run(cmd: Sequence[str], **kwargs: Any) -> tuple[float, subprocess.CompletedProcess]:
    """Wall seconds of one child process (``subprocess.run(cmd, **kwargs)``) and its result."""
    t0 = time.perf_counter()
    proc = subprocess.run(list(cmd), check=kwargs.pop("check", False), **kwargs)
    return time.perf_counter() - t0, proc


def cpu_count() -> int:
    """CPUs this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def load_line() -> str:
    """``load average 1.02 0.97 0.88, 2 CPUs``: printed at the start and end of every benchmark."""
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f}, {cpu_count()} CPUs"


def machine() -> dict:
    """What a JSON result records about the machine."""
    import platform

    return {"python": platform.python_version(), "platform": platform.platform(), "cpus": cpu_count(),
            "load_average": list(os.getloadavg())}


def rss_bytes() -> int | None:
    """Resident set size now [bytes] (Linux /proc), or None where unavailable."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return None


def peak_rss_bytes() -> int:
    """High-water mark of this process's resident set [bytes] (ru_maxrss: KiB on Linux, bytes on macOS)."""
    import resource

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak if sys.platform == "darwin" else peak * 1024)
