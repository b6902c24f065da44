"""The driver: expand a job, skip what a resumed manifest holds, run the rest, write the manifest,
the writers' job-level files and the preview."""

from __future__ import annotations

import os
from dataclasses import dataclass

from ..core.errors import SettingsError
from .item import frame_padding
from .job import Job
from .manifest import MANIFEST, ManifestWriter, complete, read_manifest

#: Attempts after the first for an item that fails or whose worker dies.
DEFAULT_RETRIES = 2


@dataclass(frozen=True)
class JobResult:
    total: int  # items in the job
    rendered: int  # items rendered by this run
    skipped: int  # items a resumed manifest already held complete
    failed: tuple[int, ...]  # indices recorded as failed


def run_job(job: Job, out_dir: str, backend: str = "local", workers: int | None = None, resume: bool = False,
            ray_address: str | None = None, retries: int = DEFAULT_RETRIES, progress: bool = False) -> JobResult:
    """Render every item of ``job`` into ``out_dir`` (see the module docstring).

    Raises:
        SettingsError: bad backend/worker options; ``out_dir`` already holds a manifest
            and ``resume`` is off.
    """
    from .executors import get_executor

    if workers is not None and (not isinstance(workers, int) or workers <= 0):
        raise SettingsError(f"--workers must be a positive integer, got {workers!r}")
    if not isinstance(retries, int) or retries < 0:
        raise SettingsError(f"retries must be a non-negative integer, got {retries!r}")
    execute = get_executor(backend)
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise SettingsError(f"--out {out_dir}: not a directory")
    os.makedirs(out_dir, exist_ok=True)
    existing = read_manifest(out_dir)
    if existing and not resume:
        raise SettingsError(f"--out {out_dir}: already holds {MANIFEST} of a job (use --resume, or another folder)")
    keep = {i: r for i, r in existing.items() if i < len(job) and complete(r, out_dir)}
    todo = [i for i in range(len(job)) if i not in keep]
    cores = os.cpu_count() or 1
    if backend == "local":
        workers = workers or cores
    # one thread per Ray actor (each holds one CPU); local workers share this machine's cores
    threads = 1 if backend == "ray" else max(1, cores // workers)
    manifest = ManifestWriter(out_dir, keep)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(job), initial=len(keep), unit="item", desc="warp-rt dataset", leave=False)

    from ..rendering.interrupt import report_task

    from ..rendering.interrupt import note_kept

    report_task(len(keep), len(job), "items")  # named by the line of an interrupted job (warp_rt.rendering.interrupt)
    note_kept(f"finished items and manifest.jsonl kept in {out_dir} (--resume continues)")

    def on_record(record: dict) -> None:
        manifest.add(record)
        report_task(len(manifest.records), len(job), "items")
        if bar:
            bar.update(1)

    try:
        if todo:
            execute(job.to_dict(), todo, out_dir, workers, threads, retries, on_record, ray_address=ray_address)
        manifest.finalize()
    except BaseException as exc:
        from ..rendering.interrupt import interruption_behind

        if interruption_behind(exc) is None:  # an error, not a signal: a later interruption names nothing of this job
            report_task(len(job), len(job), "items")
            note_kept(None)
        raise
    finally:
        manifest.close()
        if bar:
            bar.close()
    note_kept(None)
    records = [manifest.records[i] for i in sorted(manifest.records)]
    remove_stray_temporaries(out_dir)
    finish_job(job, out_dir, records)
    failed = tuple(r["index"] for r in records if r.get("status") != "done")
    return JobResult(total=len(job), rendered=len(todo), skipped=len(keep), failed=failed)


def remove_stray_temporaries(out_dir: str) -> int:
    """Delete the temporaries of ``warp_rt.output.atomic`` writes that a killed worker left (``.NAME.XXXX.tmp``):
    never an output, and their names would make two runs' folders differ.  Returns how many."""
    removed = 0
    for root, _, names in os.walk(out_dir):
        for name in names:
            if name.startswith(".") and name.endswith(".tmp"):
                os.remove(os.path.join(root, name))
                removed += 1
    return removed


def finish_job(job: Job, out_dir: str, records: list[dict]) -> list[str]:
    """Job-level files from the finished items: the writers' (COCO) and DIR/preview.png."""
    from .preview import write_preview
    from .writers import WRITERS

    written = []
    for name in job.output.writers:
        written.extend(WRITERS[name].finish(out_dir, records, frame_padding(job)))
    if job.output.preview_items:
        done = [r["index"] for r in records if r.get("status") == "done"][: job.output.preview_items]
        if done:
            written.append(write_preview(out_dir, done, frame_padding(job)))
    return written
