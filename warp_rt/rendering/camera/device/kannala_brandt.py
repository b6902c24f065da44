"""Kannala-Brandt K3 ray directions on the device: the copy of ``warp_rt.core.kannala_brandt.unproject``.

Arguments are plain values (not CameraData fields) so the lens seam can pass whatever fields it
stores the coefficients in.
"""

from __future__ import annotations

import warp as wp

from .odd_polynomial import odd_poly, odd_poly_inverse

KB3_TOLERANCE_PX = wp.constant(1.0e-2)  # float32: px residual of a converged inverse


@wp.func
def kb3_radius(k: wp.vec4, theta: float) -> float:
    """r(theta) [px] for ``k = (k0, k1, k2, k3)``: the odd polynomial with c0 = k0."""
    return odd_poly(k[0], wp.vec4(k[1], k[2], k[3], 0.0), theta)


@wp.func
def kb3_direction(k: wp.vec4, cx: float, cy: float, max_theta: float, u: float, v: float) -> wp.vec4:
    """Pixel (u, v) (OpenCV convention) -> (x, y, z, valid): unit direction in OpenCV camera axes."""
    a = u - cx
    b = v - cy
    r = wp.sqrt(a * a + b * b)
    theta = odd_poly_inverse(k[0], wp.vec4(k[1], k[2], k[3], 0.0), r)
    ok = wp.abs(kb3_radius(k, theta) - r) < KB3_TOLERANCE_PX and theta >= 0.0 and theta <= max_theta
    s = wp.sin(theta)
    x = float(0.0)
    y = float(0.0)
    if r > 0.0:
        x = s * a / r
        y = s * b / r
    return wp.vec4(x, y, wp.cos(theta), wp.where(ok, 1.0, 0.0))
