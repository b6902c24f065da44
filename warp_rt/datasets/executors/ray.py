"""The ``ray`` backend: the same item function on long-lived Ray actors (``pip install warp_rt[ray]``).

One actor per worker (``--workers``, default: the cluster's CPUs), each a process
that keeps its stages and kernels across items.  An actor that dies is restarted
by Ray and its task retried (``max_restarts=-1``, ``max_task_retries=retries``);
an item that still fails is retried by the driver and finally recorded as failed.
Without ``--ray-address`` a local Ray instance is started (and shut down at the end);
with one, ``ray.init(address=...)`` joins that cluster.  Workers write item files
into ``out_dir``, which must be storage every node sees (NFS, a shared volume).
"""

from __future__ import annotations

from collections import deque

from . import Attempts


class _ItemActor:
    def run(self, job_dict: dict, index: int, out_dir: str, threads):
        from ..item import run_item

        return run_item(job_dict, index, out_dir, threads)


def run(job_dict: dict, indices: list[int], out_dir: str, workers: int | None, threads: int | None, retries: int,
        on_record, ray_address: str | None = None, **_options) -> None:
    try:
        import ray
    except ImportError:
        from ...core.errors import SettingsError

        raise SettingsError("--backend ray needs Ray: pip install 'warp_rt[ray]'") from None
    started = False
    if not ray.is_initialized():
        ray.init(address=ray_address, log_to_driver=False) if ray_address else ray.init(log_to_driver=False)
        started = True
    try:
        actor_class = ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=retries)(_ItemActor)
        n = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        actors = [actor_class.remote() for _ in range(min(n, max(len(indices), 1)))]
        attempts = Attempts(retries, on_record, job_dict)
        queue = deque(indices)
        idle = list(actors)
        inflight: dict = {}
        while queue or inflight:
            while queue and idle:
                actor = idle.pop()
                index = queue.popleft()
                inflight[actor.run.remote(job_dict, index, out_dir, threads)] = (index, actor)
            ready, _ = ray.wait(list(inflight), num_returns=1)
            index, actor = inflight.pop(ready[0])
            idle.append(actor)
            try:
                record, error = ray.get(ready[0]), None
            except ray.exceptions.RayError as err:
                from ..item import one_line

                record, error = None, f"ray: {one_line(err)}"
            if attempts.finished(index, record, error):
                queue.appendleft(index)
        for actor in actors:
            ray.kill(actor)
    finally:
        if started:
            ray.shutdown()
