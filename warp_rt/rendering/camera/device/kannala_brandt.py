"""Kannala-Brandt K3 ray directions on the device: the copy of ``warp_rt.core.kannala_brandt.unproject``.

Arguments are plain values (not CameraData fields) so the lens seam can pass whatever fields it
stores the coefficients in.
"""

from __future__ import annotations

import warp as wp

from .radial import dir_from_angle, odd_poly, odd_poly_inverse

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
    converged = wp.where(wp.abs(kb3_radius(k, theta) - r) < KB3_TOLERANCE_PX, 1.0, 0.0)
    return dir_from_angle(a, b, r, theta, max_theta, converged)
