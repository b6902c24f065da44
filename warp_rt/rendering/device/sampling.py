"""Random streams (decorrelated per pixel and per sample, independent of thread count) and the
sample warps shared by the camera and the lights."""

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


@wp.func
def concentric_disk(u1: float, u2: float) -> wp.vec2:
    """Shirley-Chiu concentric map of [0, 1)^2 onto the unit disk (area-preserving, keeps low discrepancy).

    Used by the thin-lens aperture (``device.lens``) and the DiskLight (``lights.disk``).
    """
    ox = 2.0 * u1 - 1.0
    oy = 2.0 * u2 - 1.0
    if ox == 0.0 and oy == 0.0:
        return wp.vec2(0.0, 0.0)
    r = float(0.0)
    phi = float(0.0)
    if wp.abs(ox) > wp.abs(oy):
        r = ox
        phi = (wp.pi / 4.0) * (oy / ox)
    else:
        r = oy
        phi = (wp.pi / 2.0) - (wp.pi / 4.0) * (ox / oy)
    return wp.vec2(r * wp.cos(phi), r * wp.sin(phi))


@wp.func
def power_heuristic(a: float, b: float) -> float:
    """Veach's power heuristic (beta = 2) weight of a strategy with pdf a against one with pdf b.

    Written with the ratio of the smaller pdf to the larger, so that the huge pdfs of tiny
    or far lights (a sphere of solid angle 1e-24 has pdf ~1e23) do not overflow a^2 to
    inf and the weight to inf / inf = NaN.
    """
    if a <= 0.0:
        return 0.0
    if b <= 0.0 or a == b:
        return wp.where(b <= 0.0, 1.0, 0.5)
    if a > b:
        r = b / a
        return 1.0 / (1.0 + r * r)
    r = a / b
    r2 = r * r
    return r2 / (1.0 + r2)
