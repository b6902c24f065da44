"""Random streams: decorrelated per pixel and per sample, independent of thread count."""

from __future__ import annotations

import warp as wp


@wp.func
def pixel_rng(seed: int, pixel: int, sample: int) -> wp.uint32:
    """A PCG state for (seed, pixel, sample).

    Warp's generator is a PCG hash with a period under 2**32, so one long stream
    per image would wrap.  Instead, each (pixel, sample) pair gets its own state,
    obtained by hashing the pixel into a per-pixel seed and the sample into the
    offset: streams never overlap in practice and do not depend on which thread
    ran the pixel.
    """
    pixel_seed = wp.rand_init(seed, pixel)
    return wp.rand_init(int(pixel_seed), sample)
