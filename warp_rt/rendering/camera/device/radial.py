"""Odd polynomials in the angle theta and their Newton inverse, on the device.

The radially symmetric lens models write the image radius as an odd polynomial of the angle to the
optical axis: OpenCV's fisheye ``theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8)`` and
Kannala-Brandt's ``r = k0 theta + k1 theta^3 + k2 theta^5 + k3 theta^7`` [px]. Both are
``theta (c0 + c[0] theta^2 + c[1] theta^4 + c[2] theta^6 + c[3] theta^8)``; their inverse (pixel ->
ray) is the one Newton iteration here. ``warp_rt.core.kannala_brandt.invert_odd_polynomial`` is the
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
