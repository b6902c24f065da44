"""The radially symmetric lens models on the device: odd polynomials in the angle theta, their Newton
inverse, and the ray at an angle.

The radially symmetric lens models write the image radius as an odd polynomial of the angle to the
optical axis: OpenCV's fisheye ``theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8)`` and
Kannala-Brandt's ``r = k0 theta + k1 theta^3 + k2 theta^5 + k3 theta^7`` [px]. Both are
``theta (c0 + c[0] theta^2 + c[1] theta^4 + c[2] theta^6 + c[3] theta^8)``; their inverse (pixel ->
ray) is the one Newton iteration here, and ``dir_from_angle`` turns the angle into the ray (also for
the ftheta model, whose angle needs no inversion). ``warp_rt.core.kannala_brandt.invert_odd_polynomial`` is the
numpy reference.
"""

from __future__ import annotations

import warp as wp

#: Newton iterations of the inverse (from the paraxial guess ``target / c0``).
ODD_POLY_ITERATIONS = wp.constant(20)


@wp.func
def odd_poly(c0: float, c: wp.vec4, theta: float) -> float:
    """``theta (c0 + c[0] theta^2 + c[1] theta^4 + c[2] theta^6 + c[3] theta^8)`` (Horner)."""
    t2 = theta * theta
    return theta * (c0 + t2 * (c[0] + t2 * (c[1] + t2 * (c[2] + t2 * c[3]))))


@wp.func
def odd_poly_inverse(c0: float, c: wp.vec4, target: float) -> float:
    """theta with ``odd_poly(c0, c, theta) = target``: Newton's method from ``target / c0``.

    Not checked here: the caller compares ``odd_poly`` at the result with its target (its own
    tolerance and units) and the angle with its field of view.
    """
    theta = target / c0
    for _ in range(ODD_POLY_ITERATIONS):
        t2 = theta * theta
        f = odd_poly(c0, c, theta) - target
        df = c0 + t2 * (3.0 * c[0] + t2 * (5.0 * c[1] + t2 * (7.0 * c[2] + t2 * 9.0 * c[3])))
        theta = theta - f / wp.where(wp.abs(df) > 1.0e-12, df, 1.0e-12)
    return theta


@wp.func
def dir_from_angle(a: float, b: float, r: float, theta: float, max_theta: float, valid_in: float) -> wp.vec4:
    """(x, y, z, valid): the unit direction at angle ``theta`` [rad] from +z towards the image-plane offset
    (a, b) of length ``r`` (any units); ``valid_in`` (1 or 0) is kept only while 0 <= theta <= ``max_theta``."""
    valid = valid_in
    if theta < 0.0 or theta > max_theta:
        valid = 0.0
    s = wp.sin(theta)
    dx = float(0.0)
    dy = float(0.0)
    if r > 0.0:
        dx = s * a / r
        dy = s * b / r
    return wp.vec4(dx, dy, wp.cos(theta), valid)
