"""Device half of the padded prototype meshes: the kernel that writes padded and exact corners.

The host builder and the reason for the padding are in :mod:`warp_rt.rendering.accel.padded_mesh`.
"""

from __future__ import annotations

import warp as wp

from ...device.constants import FLOAT32_MAX

_FLOAT32_MAX = wp.constant(FLOAT32_MAX)


@wp.func
def _outward(x: float, pad: float, up: float) -> float:
    """x + up * pad rounded outwards: the extra 2^-20 pad + 2^-21 |x| exceed both roundings (<= 2^-24 each of
    |x| + pad); clipped to the finite float32 range."""
    y = x + up * (pad * (1.0 + 9.5367431640625e-07) + wp.abs(x) * 4.76837158203125e-07)
    return wp.clamp(y, -_FLOAT32_MAX, _FLOAT32_MAX)


@wp.kernel(enable_backward=False)
def pad_corners_kernel(points: wp.array(dtype=wp.vec3), tris: wp.array(dtype=int), pad: float,
                        build: wp.array(dtype=wp.vec3), exact: wp.array(dtype=wp.vec3)):
    """One triangle per thread: its three exact corners, and the build corners of padded_corners."""
    t = wp.tid()
    p0 = points[tris[3 * t]]
    p1 = points[tris[3 * t + 1]]
    p2 = points[tris[3 * t + 2]]
    exact[3 * t] = p0
    exact[3 * t + 1] = p1
    exact[3 * t + 2] = p2
    b0 = p0
    b1 = p1
    b2 = p2
    for a in range(3):
        c0 = p0[a]
        c1 = p1[a]
        c2 = p2[a]
        i_max = int(0)  # first corner holding the maximum, as numpy's argmax
        if c1 > c0 and c1 >= c2:
            i_max = 1
        elif c2 > c0 and c2 > c1:
            i_max = 2
        i_min = int(0)
        if c1 < c0 and c1 <= c2:
            i_min = 1
        elif c2 < c0 and c2 < c1:
            i_min = 2
        if i_min == i_max:
            i_min = (i_max + 1) % 3
        hi = _outward(wp.max(wp.max(c0, c1), c2), pad, 1.0)
        lo = _outward(wp.min(wp.min(c0, c1), c2), pad, -1.0)
        b0[a] = wp.where(i_max == 0, hi, wp.where(i_min == 0, lo, c0))
        b1[a] = wp.where(i_max == 1, hi, wp.where(i_min == 1, lo, c1))
        b2[a] = wp.where(i_max == 2, hi, wp.where(i_min == 2, lo, c2))
    build[3 * t] = b0
    build[3 * t + 1] = b1
    build[3 * t + 2] = b2
