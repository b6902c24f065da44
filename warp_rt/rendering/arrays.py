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


def struct_array(values: list, dtype, device: str) -> wp.array:
    """A device array of Warp struct instances ``values`` (each copied by value, as ``wp.array(values)``
    copies them), built by one memory copy per struct instead of numpy's ctypes-dtype conversion (which
    costs ~1.5 ms for the 3 KB SceneData on the CPU, at every render)."""
    import ctypes

    host = wp.empty(len(values), dtype=dtype, device="cpu")
    size = ctypes.sizeof(dtype.ctype)
    for i, v in enumerate(values):
        ctypes.memmove(host.ptr + i * size, ctypes.addressof(v._ctype), size)
    return host if wp.get_device(device).is_cpu else host.to(device)
