"""The one helper every builder uses to put a numpy table on the device."""

from __future__ import annotations

import numpy as np
import warp as wp


def device_array(values: np.ndarray, dtype, device: str, keep: list, min_rows: int = 1) -> wp.array:
    """A device array of ``values`` (appended to ``keep``); empty tables get one zero row so kernels never
    see a null array."""
    values = np.asarray(values)
    if values.shape[0] < min_rows:
        values = np.zeros((min_rows,) + values.shape[1:], dtype=values.dtype)
    arr = wp.array(values, dtype=dtype, device=device)
    keep.append(arr)
    return arr
