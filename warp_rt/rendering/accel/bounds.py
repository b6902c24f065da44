"""Float32 bounds rounded outwards and padded so that float32 slab tests stay conservative."""

from __future__ import annotations

import numpy as np

from ..device.constants import BOUNDS_PAD_RELATIVE, FLOAT32_MAX, TOP_BVH_PAD_RELATIVE, TOP_BVH_REACH_CAP


def round_down(x64: np.ndarray) -> np.ndarray:
    """The largest float32 values <= x64."""
    x64 = np.asarray(x64, np.float64)
    x = x64.astype(np.float32)
    return np.where(x.astype(np.float64) > x64, np.nextafter(x, np.float32(-np.inf)), x)


def round_up(x64: np.ndarray) -> np.ndarray:
    """The smallest float32 values >= x64."""
    x64 = np.asarray(x64, np.float64)
    x = x64.astype(np.float32)
    return np.where(x.astype(np.float64) < x64, np.nextafter(x, np.float32(np.inf)), x)


def pad_object_bounds(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """World bounds [N, 3] (float64) of the top-level objects -> (lo32, hi32, scene_lo, scene_hi, scene_size).

    Each box grows by TOP_BVH_PAD_RELATIVE of the scene's diagonal (at most TOP_BVH_REACH_CAP of its
    own diagonals: flat objects meeting at a seam, a tiled floor, then never lose a ray between
    their boxes; see constants) and by BOUNDS_PAD_RELATIVE of its own magnitude (a different
    float32 far from the origin).  The scene's box is the union of the padded boxes; with no
    objects it is empty (lower > upper).
    """
    lo = np.asarray(lo, np.float64).reshape(-1, 3)
    hi = np.asarray(hi, np.float64).reshape(-1, 3)
    if not len(lo):
        return (lo.astype(np.float32), hi.astype(np.float32), np.ones(3, np.float32), -np.ones(3, np.float32), 0.0)
    size = float(np.linalg.norm(hi.max(0) - lo.min(0)))
    own = np.linalg.norm(hi - lo, axis=-1, keepdims=True)
    mag = np.maximum(np.abs(lo), np.abs(hi)).max(axis=-1, keepdims=True)
    reach = np.minimum(size, TOP_BVH_REACH_CAP * own)
    pad = np.maximum(np.maximum(BOUNDS_PAD_RELATIVE * mag, TOP_BVH_PAD_RELATIVE * reach), 1e-30)
    with np.errstate(over="ignore"):
        lo32, hi32 = round_down(lo - pad), round_up(hi + pad)
    lo32 = np.maximum(lo32, np.float32(-FLOAT32_MAX))  # objects at the float32 limit keep finite boxes
    hi32 = np.minimum(hi32, np.float32(FLOAT32_MAX))
    return lo32, hi32, lo32.min(0), hi32.max(0), size
