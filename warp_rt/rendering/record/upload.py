"""Host side of ray recording: allocate the RayRecord of a render and read it back.

The device side (segment kinds, flags, ``record_segment``) is ``warp_rt.rendering.record.device``.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .device import RayRecord

_FIELDS = {
    "origin": wp.vec3, "end": wp.vec3, "kind": int, "instance_id": wp.uint32, "normal": wp.vec3,
    "weight": wp.vec3, "contribution": wp.vec3, "depth": int, "sample": int, "flags": int,
}


def allocate_record(width: int, height: int, pixels, max_segments: int, miss_length: float, device: str) -> RayRecord:
    """A RayRecord for the (x, y) pixels listed (an empty list gives the inert 1-row record)."""
    rec = RayRecord()
    slots = np.full(max(width * height, 1), -1, np.int32)
    for i, (x, y) in enumerate(pixels):
        slots[int(y) * width + int(x)] = i
    n = max(len(pixels), 1)
    rec.slot_of_pixel = wp.array(slots, dtype=int, device=device)
    rec.count = wp.zeros(n, dtype=int, device=device)
    for name, dtype in _FIELDS.items():
        setattr(rec, name, wp.zeros(n * max_segments, dtype=dtype, device=device))
    rec.max_segments = int(max_segments)
    rec.miss_length = float(miss_length)
    return rec


def inert_record(device: str) -> RayRecord:
    """The record passed when recording is off (its code is not compiled; the arrays are never touched)."""
    return allocate_record(1, 1, [], 1, 1.0, device)


def record_to_numpy(rec: RayRecord, pixels) -> list[dict]:
    """One dict of numpy arrays per recorded pixel (rows in the order they were traced)."""
    counts = rec.count.numpy()
    data = {name: getattr(rec, name).numpy() for name in _FIELDS}
    out = []
    for i, (x, y) in enumerate(pixels):
        n = min(int(counts[i]), rec.max_segments)
        rows = slice(i * rec.max_segments, i * rec.max_segments + n)
        entry = {name: values[rows].copy() for name, values in data.items()}
        entry["pixel"] = (int(x), int(y))
        entry["truncated"] = int(counts[i]) > rec.max_segments
        out.append(entry)
    return out
