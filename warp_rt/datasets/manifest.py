"""DIR/manifest.jsonl: one JSON line per finished item, written by the driver only.

A line holds the item's inputs, randomized values, settings, its files (paths
relative to DIR with SHA-256 checksums), the warp_rt version and its status
("done" or "failed" with a one-line ``error``); wall times, host names, process ids
and attempt counts are under ``timing`` only.  Lines are appended as items finish
(one ``write`` per line on an O_APPEND file, flushed and fsynced, so a killed
driver leaves at most a torn last line, which ``read_manifest`` skips); when the
job ends the file is rewritten in item order through ``warp_rt.output.atomic``, so apart
from ``timing`` it is byte-identical whatever the backend, worker count or resumption.
"""

from __future__ import annotations

import json
import os

from ..output.atomic import atomic_write

MANIFEST = "manifest.jsonl"


def dumps(record: dict) -> str:
    """Canonical one-line JSON (sorted keys, no spaces)."""
    return json.dumps(record, sort_keys=True, separators=(",", ":"))


def read_manifest(out_dir: str) -> dict[int, dict]:
    """index -> the last complete record of each item (torn or invalid lines are skipped)."""
    path = os.path.join(out_dir, MANIFEST)
    records: dict[int, dict] = {}
    if not os.path.isfile(path):
        return records
    with open(path, "rb") as f:
        for raw in f:
            if not raw.endswith(b"\n"):
                continue  # torn last line of a killed driver
            try:
                rec = json.loads(raw)
            except ValueError:
                continue
            if isinstance(rec, dict) and isinstance(rec.get("index"), int):
                records[rec["index"]] = rec
    return records


def complete(record: dict, out_dir: str) -> bool:
    """A done record whose files are all there (a file deleted since is redone)."""
    return record.get("status") == "done" and all(
        os.path.isfile(os.path.join(out_dir, rel)) for rel in record.get("files", {})
    )


class ManifestWriter:
    """Appends records as they arrive; ``finalize`` rewrites the file sorted by item index."""

    def __init__(self, out_dir: str, keep: dict[int, dict]) -> None:
        self.path = os.path.join(out_dir, MANIFEST)
        self.records = dict(keep)
        with atomic_write(self.path) as tmp:  # start from the kept records only (drops torn lines)
            with open(tmp, "w") as f:
                f.writelines(dumps(self.records[i]) + "\n" for i in sorted(self.records))
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)

    def add(self, record: dict) -> None:
        self.records[record["index"]] = record
        os.write(self._fd, (dumps(record) + "\n").encode())
        os.fsync(self._fd)

    def finalize(self) -> None:
        os.close(self._fd)
        self._fd = -1
        with atomic_write(self.path) as tmp:
            with open(tmp, "w") as f:
                f.writelines(dumps(self.records[i]) + "\n" for i in sorted(self.records))

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
