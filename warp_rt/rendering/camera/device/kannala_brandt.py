"""Kannala-Brandt K3 ray directions on the device: the copy of ``warp_rt.core.kannala_brandt.unproject``.

Arguments are plain values (not CameraData fields) so the lens seam can pass whatever fields it
stores the coefficients in.
"""

from __future__ import annotations

import warp as wp

KB3_ITERATIONS = wp.constant(20)
KB3_TOLERANCE_PX = wp.constant(1.0e-2)  # float32: px residual of a converged inverse


@wp.func
def kb3_radius(k: wp.vec4, theta: float) -> float:
    t2 = theta * theta
    return theta * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])))


@wp.func
def kb3_direction(k: wp.vec4, cx: float, cy: float, max_theta: float, u: float, v: float) -> wp.vec4:
    """Pixel (u, v) (OpenCV convention) -> (x, y, z, valid): unit direction in OpenCV camera axes."""
    a = u - cx
    b = v - cy
    r = wp.sqrt(a * a + b * b)
    theta = r / k[0]
    for _ in range(KB3_ITERATIONS):
        t2 = theta * theta
        f = kb3_radius(k, theta) - r
        df = k[0] + t2 * (3.0 * k[1] + t2 * (5.0 * k[2] + t2 * 7.0 * k[3]))
        theta = theta - f / wp.where(wp.abs(df) > 1.0e-12, df, 1.0e-12)
    ok = wp.abs(kb3_radius(k, theta) - r) < KB3_TOLERANCE_PX and theta >= 0.0 and theta <= max_theta
    s = wp.sin(theta)
    x = float(0.0)
    y = float(0.0)
    if r > 0.0:
        x = s * a / r
        y = s * b / r
    return wp.vec4(x, y, wp.cos(theta), wp.where(ok, 1.0, 0.0))
