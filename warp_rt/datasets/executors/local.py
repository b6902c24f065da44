"""The ``local`` backend: a pool of worker processes on this machine.

Workers are started with ``spawn`` (a clean interpreter: no forked Warp or USD
state) and live for the whole job, so each keeps its opened stages and compiled
kernels across items (``warp_rt.datasets.item`` caches).  At most ``workers`` items
are in flight, so when a worker process dies (``BrokenProcessPool``) only the items
that were running are charged an attempt; the pool is restarted and they are retried.  A worker may die
between two submissions (the pool then refuses the next one): the item not yet submitted waits for the new
pool, uncharged.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from . import Attempts


def run(job_dict: dict, indices: list[int], out_dir: str, workers: int, threads: int | None, retries: int,
        on_record, **_options) -> None:
    from ..item import run_item

    attempts = Attempts(retries, on_record, job_dict)
    queue = list(indices)
    ctx = multiprocessing.get_context("spawn")
    while queue:
        broken = False
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            inflight: dict = {}
            while (queue or inflight) and not broken:
                while queue and len(inflight) < workers:
                    try:
                        future = pool.submit(run_item, job_dict, queue[0], out_dir, threads)
                    except BrokenProcessPool:  # a worker died since the last wait: its item's future fails below
                        if not inflight:  # nothing running broke it: not an item's fault
                            raise
                        break
                    inflight[future] = queue.pop(0)
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                for fut in done:
                    index = inflight.pop(fut)
                    try:
                        record, error = fut.result(), None
                    except BrokenProcessPool:
                        broken = True
                        record, error = None, "worker process died during the item"
                    except Exception as err:  # noqa: BLE001 - e.g. an unpicklable result: recorded
                        from ..item import one_line

                        record, error = None, one_line(err)
                    if attempts.finished(index, record, error):
                        queue.insert(0, index)
            if broken:  # the other running items died with the pool: charge and requeue them
                for fut, index in inflight.items():
                    if attempts.finished(index, None, "worker process died during the item"):
                        queue.insert(0, index)
                pool.shutdown(wait=True, cancel_futures=True)
        queue.sort()
