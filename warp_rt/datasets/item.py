"""One item: (job, index) -> files and a manifest record.  A pure function of its inputs.

The executors (local process pool, Ray actors) call ``run_item`` in long-lived
worker processes; the module-level caches below keep each worker's opened stages
and unrandomized Scenes (and so their device scenes) across items, and Warp keeps
the compiled kernels.  Caches hold only what the inputs determine, so they never
change a result.
"""

from __future__ import annotations

import functools
import os
import signal
import socket
import time
import traceback

from ..core import __version__
from ..core.errors import WarpRtError
from .job import Item, Job

#: Test hook: ``"INDEX:MARKER"`` makes the worker running item INDEX kill itself (SIGKILL)
#: the first time (when MARKER does not exist yet; it is created), as a crash would.
KILL_ONCE_ENV = "WARP_RT_DATASET_KILL_ONCE"

@functools.lru_cache(maxsize=1)  # one stage at a time per worker keeps memory flat
def _static_scene(stage: str, time_code):
    """The Scene of ``stage`` at ``time_code``, for items without randomizers."""
    from ..usd import load_stage

    return load_stage(stage, time=time_code)


@functools.lru_cache(maxsize=1)
def _authored_stage(stage: str):
    """``stage`` as authored (a Usd.Stage), for drawing randomized values."""
    from pxr import Usd

    return Usd.Stage.Open(stage, Usd.Stage.LoadAll)


def frame_name(index: int, padding: int) -> str:
    return f"{index:0{padding}d}"


def frame_padding(job: Job) -> int:
    """Digits of the item index in file names: 4 (as Replicator) or more for big jobs."""
    return max(4, len(str(max(len(job) - 1, 0))))


def _settings_record(settings) -> dict:
    """RenderSettings as JSON (enums by value); per-process knobs left out (they never change output)."""
    import dataclasses
    from enum import Enum

    out = {}
    for f in dataclasses.fields(settings):
        if f.name in ("threads", "progress", "device"):
            continue
        v = getattr(settings, f.name)
        out[f.name] = v.value if isinstance(v, Enum) else list(v) if isinstance(v, tuple) else v
    return out


def build_scene(job: Job, item: Item, values: dict | None = None):
    """The item's Scene and the randomized values applied (None: drawn from the item seed)."""
    from ..usd import load_stage

    if not job.randomizers and not job.camera_randomizer:
        return _static_scene(item.stage, item.time_code), {"camera": None, "edits": []}
    from pxr import Sdf, Usd

    from .randomizers import apply_values, draw_values

    base = _authored_stage(item.stage)
    layer = Sdf.Layer.CreateAnonymous("warp_rt_randomization.usda")
    stage = Usd.Stage.Open(base.GetRootLayer(), layer, Usd.Stage.LoadAll)
    if values is None:
        values = draw_values(job, item, stage)
    apply_values(stage, layer, values, item.time_code)
    scene = load_stage(item.stage, time=item.time_code, session_layer=layer)
    return scene, values


def render_item(job: Job, index: int, out_dir: str, values: dict | None = None, threads: int | None = None) -> dict:
    """Render item ``index`` of ``job``, write its files into ``out_dir``, return its manifest record.

    Args:
        values: randomized values to apply instead of drawing them (a manifest line's
            ``randomized``); the same item seed draws the same values anyway.
        threads: CPU threads for this render (never changes the output).

    Returns:
        ``{"index", "status": "done", "item", "randomized", "settings", "files": {rel: sha256}, "version"}``.
    """
    from ..sensors.camera_sensor import render_with_sensor as render
    from .annotations import annotate
    from .writers import WRITERS, ItemContext, sha256

    item = job.item(index)
    settings = job.render_settings(item)
    scene, values = build_scene(job, item, values)
    run_settings = settings.replace(threads=threads) if threads and "threads" not in job.render else settings
    film = render(scene, run_settings)
    model, camera = film.plan.model, film.plan.camera  # resolved once by the render (rendering.plan)
    annotations = annotate(scene, film, model, run_settings)
    ctx = ItemContext(out_dir, frame_name(index, frame_padding(job)), item, film, scene, model, camera, annotations)
    if job.lidar:
        result = scan_lidar(job, item, scene, threads)
        ctx.sensors["lidar"] = result.points
        ctx.sensors["lidar_scan"] = result  # the ScanResult (pose, stamp) for the mcap and kitti writers
        ctx.sensors["lidar_config"] = job.lidar  # its [lidar] table (sensor prim, frame)
    files: list[str] = []
    for name in job.output.writers:
        files.extend(WRITERS[name].write_item(ctx))
    files = sorted(dict.fromkeys(files))
    return {
        "index": index,
        "status": "done",
        "item": item.to_dict(),
        "randomized": values,
        "settings": _settings_record(settings),
        "files": {rel: sha256(os.path.join(out_dir, rel)) for rel in files},
        "instances": len(annotations),
        "version": __version__,
    }


def scan_lidar(job: Job, item, scene, threads: int | None = None):
    """The item's lidar scan (a ScanResult): the job's [lidar] sensor at the item's time, item seed."""
    from ..sensors.lidar import LidarSettings, scan_frame

    cfg = job.lidar
    settings = LidarSettings(preset=cfg.get("preset"), returns=cfg["returns"], noise=cfg["noise"],
                             intensity=cfg["intensity"], seed=item.item_seed, frame=cfg["frame"],
                             time=item.time_code, threads=threads)
    return scan_frame(scene, cfg["sensor"], settings)


def one_line(err: BaseException) -> str:
    """A one-line message: a WarpRtError's text, else the exception type and its first line."""
    text = str(err).strip().splitlines()[0] if str(err).strip() else ""
    if isinstance(err, WarpRtError):
        return text
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def run_item(job_dict: dict, index: int, out_dir: str, threads: int | None = None) -> dict:
    """Executor entry point (picklable arguments): a record, ``status`` "done" or "error" with
    ``error`` (one line); ``timing`` holds wall time, host and process id."""
    _maybe_kill(index)
    job = Job.from_dict(job_dict)
    start = time.perf_counter()
    failure = None
    try:
        record = render_item(job, index, out_dir, threads=threads)
    except Exception as err:  # noqa: BLE001 - recorded, the job goes on
        failure = err
        trace = traceback.format_exc(limit=-3)
        record = {"index": index, "status": "error", "item": job.item(index).to_dict(), "error": one_line(err),
                  "version": __version__}
    record["timing"] = {
        "wall_s": round(time.perf_counter() - start, 4), "host": socket.gethostname(), "pid": os.getpid()
    }
    if failure is not None and not isinstance(failure, WarpRtError):
        record["timing"]["traceback"] = trace
    return record


def _maybe_kill(index: int) -> None:
    spec = os.environ.get(KILL_ONCE_ENV)
    if not spec:
        return
    target, _, marker = spec.partition(":")
    if int(target) == index and marker and not os.path.exists(marker):
        open(marker, "w").close()
        os.kill(os.getpid(), signal.SIGKILL)
