"""Executors schedule items and hand their records to the driver; they never write the manifest.

``run(job_dict, indices, out_dir, workers, threads, retries, on_record, **options)``:
every index in ``indices`` ends in exactly one ``on_record(record)`` call (in the
driver process): a "done" record, or after ``retries`` more attempts a "failed"
one with its one-line error.  ``Attempts`` holds that retry policy for both.
"""

from __future__ import annotations

from collections.abc import Callable


class Attempts:
    """Counts attempts per item and turns a result into a final record or a retry."""

    def __init__(self, retries: int, on_record: Callable[[dict], None], job_dict: dict) -> None:
        self.retries = retries
        self.on_record = on_record
        self.job_dict = job_dict
        self.count: dict[int, int] = {}

    def finished(self, index: int, record: dict | None, error: str | None = None) -> bool:
        """Record the outcome of one attempt; returns True when the item must be tried again."""
        self.count[index] = self.count.get(index, 0) + 1
        if record is not None and record.get("status") == "done":
            record.setdefault("timing", {})["attempts"] = self.count[index]
            self.on_record(record)
            return False
        if record is not None:
            error = record.get("error", "unknown error")
        if self.count[index] <= self.retries:
            return True
        from ...core import __version__
        from ..job import Job

        timing = dict(record.get("timing", {})) if record else {}
        timing["attempts"] = self.count[index]
        self.on_record({
            "index": index, "status": "failed", "error": error, "version": __version__,
            "item": Job.from_dict(self.job_dict).item(index).to_dict(), "timing": timing,
        })
        return False


BACKENDS = ("local", "ray")


def get_executor(name: str):
    if name == "local":
        from .local import run
    elif name == "ray":
        from .ray import run
    else:
        from ...core.errors import SettingsError

        raise SettingsError(f"--backend must be one of {', '.join(BACKENDS)}, got {name!r}")
    return run
