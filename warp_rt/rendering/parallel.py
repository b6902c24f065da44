"""Row-range and item-range parallelism for Warp's CPU backend: the one launcher of every kernel
that runs over pixels (``launch_rows``), rays or lidar beams (``launch_ranges``).

Warp runs a CPU kernel as one serial loop but releases the GIL during
``wp.launch``, so launching disjoint row ranges of one kernel from a thread pool
uses every core.  Each pixel's result depends only on its own index and the
seed, never on which thread or in which order it ran: the image is identical for
any thread count.
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable

import warp as wp

from ..core.startup import end_startup

#: Rows per launch: small enough to balance two cores, large enough that the
#: per-launch overhead (~20 us) stays negligible.
MAX_ROWS_PER_CHUNK = 16

#: Pixel samples a row launch should hold at most (``launch_rows``' ``samples``): a pass of many samples
#: per pixel gets rows of fewer rows each, so the thread that finishes first waits at most one such chunk
#: (~10-20 ms on this project's CPUs) for the other, not 16 rows of 32 spp (the README render lost ~5-10%
#: of its wall time to that tail on 2 cores, docs/performance.md).
MAX_SAMPLES_PER_CHUNK = 8192
#: The same bound for one thread, where no other thread waits on a chunk: it only keeps progress reports and
#: interruption (a signal is handled between launches) within ~0.05-0.5 s, while the launches' own cost (~0.1 ms
#: each: the kernel's arguments packed) stays below 1% (a 1024 x 1024 raycast render took 128 launches of 8,192
#: samples, ~4% of its time).
MAX_SAMPLES_PER_CHUNK_ONE_THREAD = 65536

#: 1D launches (rays, beams): about this many chunks per thread, so a slow chunk does not idle the others.
CHUNKS_PER_THREAD = 4

#: Serialises the first launch of a kernel (which compiles or loads its module) across
#: threads that render at the same time: Warp's module loading is not meant to race.
_MODULE_LOAD_LOCK = threading.RLock()


def default_threads() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


def row_chunks(height: int, threads: int, row_samples: int = 0) -> list[tuple[int, int]]:
    """(row0, rows) pairs covering [0, height).

    Args:
        row_samples: pixel samples one row of the launch takes (width x samples per pixel; 0: unknown):
            chunks then hold at most ``MAX_SAMPLES_PER_CHUNK`` of them (``MAX_SAMPLES_PER_CHUNK_ONE_THREAD`` for one
            thread), one row at least.
    """
    rows = max(1, min(MAX_ROWS_PER_CHUNK, height // max(1, 4 * threads)))
    if row_samples > 0:
        cap = MAX_SAMPLES_PER_CHUNK_ONE_THREAD if threads == 1 else MAX_SAMPLES_PER_CHUNK
        rows = max(1, min(rows, cap // row_samples))
    return [(r, min(rows, height - r)) for r in range(0, height, rows)]


def range_chunks(count: int, threads: int, min_size: int, max_size: int) -> list[tuple[int, int]]:
    """(start, size) pairs covering [0, count): about CHUNKS_PER_THREAD chunks per thread (load balance),
    each of min_size to max_size items (the launch overhead stays negligible)."""
    size = min(max_size, max(min_size, -(-count // (CHUNKS_PER_THREAD * max(1, threads)))))
    return [(s, min(size, count - s)) for s in range(0, count, size)]


def launch_rows(
    kernel: wp.Kernel,
    width: int,
    height: int,
    inputs: Callable[[int], list],
    device: str,
    threads: int | None = None,
    on_rows: Callable[[int], None] | None = None,
    samples: int = 0,
) -> None:
    """Launch ``kernel`` with dim=(rows, width) over all rows.

    Args:
        inputs: row0 -> the kernel's argument list for the chunk starting at row0.
        threads: CPU worker threads (None: one per core).  Ignored on CUDA, where
            one launch covers the image.
        on_rows: called with the number of rows finished (for progress bars).
        samples: samples each pixel takes in this launch (0: unknown): bounds the work per chunk
            (``row_chunks``); which thread runs which rows never changes a pixel.
    """
    end_startup()  # the work has begun (warp_rt.core.startup)
    if not str(device).startswith("cpu"):
        wp.launch(kernel, dim=(height, width), inputs=inputs(0), device=device)
        wp.synchronize_device(device)
        if on_rows:
            on_rows(height)
        return
    threads = threads or default_threads()
    _launch_chunks(kernel, row_chunks(height, threads, width * max(0, samples)), lambda rows: (rows, width), inputs,
                   device, threads, on_rows)


def launch_ranges(
    kernel: wp.Kernel,
    count: int,
    inputs: Callable[[int], list],
    device: str,
    threads: int | None = None,
    min_size: int = 4096,
    max_size: int = 65536,
) -> None:
    """Launch ``kernel`` with dim=(items in the chunk,) over [0, count) (rays, lidar beams).

    Args:
        inputs: start -> the kernel's argument list for the chunk starting at item ``start``
            (the kernel adds ``start`` to its thread index).
        threads: CPU worker threads (None: one per core).  Ignored on CUDA, where one
            launch covers every item.
        min_size, max_size: bounds on the items per CPU launch (see range_chunks).
    """
    if count <= 0:
        return
    end_startup()  # the work has begun (warp_rt.core.startup)
    if not str(device).startswith("cpu"):
        wp.launch(kernel, dim=count, inputs=inputs(0), device=device)
        wp.synchronize_device(device)
        return
    threads = threads or default_threads()
    _launch_chunks(kernel, range_chunks(count, threads, min_size, max_size), lambda n: n, inputs, device, threads)


def _launch_chunks(
    kernel: wp.Kernel,
    chunks: list[tuple[int, int]],
    dim: Callable[[int], int | tuple[int, int]],
    inputs: Callable[[int], list],
    device: str,
    threads: int,
    on_done: Callable[[int], None] | None = None,
) -> None:
    """Launch ``kernel`` once per (start, size) chunk with dim=dim(size) on the CPU, from ``threads`` threads.

    The first item (one ray, one row) runs here: it compiles/loads the module before threads race for
    it; the rest of its chunk goes to the pool with the others, so no thread waits on a whole chunk.
    """
    start, size = chunks[0]
    with _MODULE_LOAD_LOCK:
        wp.launch(kernel, dim=dim(1), inputs=inputs(start), device=device)
    if on_done:
        on_done(1)
    chunks = ([(start + 1, size - 1)] if size > 1 else []) + list(chunks[1:])
    if not chunks:
        return
    if threads == 1:
        for start, size in chunks:
            wp.launch(kernel, dim=dim(size), inputs=inputs(start), device=device)
            if on_done:
                on_done(size)
        return

    def run(chunk: tuple[int, int]) -> int:
        s, n = chunk
        wp.launch(kernel, dim=dim(n), inputs=inputs(s), device=device)
        return n

    for n in _run_chunks(run, chunks, threads):
        if on_done:
            on_done(n)


def _run_chunks(run: Callable[[tuple[int, int]], int], chunks: list[tuple[int, int]], threads: int):
    """Yield ``run(chunk)`` for every chunk (in completion order), computed by ``threads`` daemon threads.

    Not a ThreadPoolExecutor: its workers are joined when the interpreter exits, so an
    interrupted render (warp_rt.rendering.interrupt) would wait for the launches already running.
    These workers are daemons and stop taking chunks as soon as the caller stops
    iterating (an exception in the caller, e.g. SIGINT / SIGTERM); a launch that is
    running finishes on its own (the film buffers it writes stay referenced by it).
    """
    todo = queue.SimpleQueue()
    for chunk in chunks:
        todo.put(chunk)
    done: queue.SimpleQueue = queue.SimpleQueue()
    stop = threading.Event()

    def worker() -> None:
        while not stop.is_set():
            try:
                chunk = todo.get_nowait()
            except queue.Empty:
                return
            try:
                done.put(run(chunk))
            except BaseException as exc:  # reported to the caller
                done.put(exc)
                return

    workers = [threading.Thread(target=worker, name=f"warp-rt-rows-{i}", daemon=True)
               for i in range(min(threads, len(chunks)))]
    for t in workers:
        t.start()
    try:
        for _ in range(len(chunks)):
            result = done.get()
            if isinstance(result, BaseException):
                raise result
            yield result
    finally:
        stop.set()
