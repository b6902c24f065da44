"""Lens math on the device: inverse projections (pixel -> ray direction) and the thin-lens aperture.

The same algorithms as ``warp_rt.core.lens.unproject`` (the numpy reference; keep the two in
step).  Pixel coordinates (u, v) follow OpenCV (top-left pixel centre = (0, 0)); directions are
in OpenCV camera axes (x right, y down, z forward), returned as vec4 (x, y, z, valid).
Only the functions of the camera's model are referenced by a kernel, so only they are compiled.
"""

from __future__ import annotations

import warp as wp

from .kannala_brandt import kb3_direction
from .radial import dir_from_angle, odd_poly, odd_poly_inverse
from ...device.types import CameraData

#: Newton iterations of the pinhole inverse, and the residual [normalised image units] of a converged one
#: (float32: about 100x the rounding of the normalised coordinates).
LENS_ITERATIONS = wp.constant(20)
LENS_TOLERANCE = wp.constant(1.0e-4)
#: Finite-difference step of the pinhole model's Jacobian [normalised image units].
LENS_JACOBIAN_STEP = wp.constant(1.0e-3)


@wp.func
def pinhole_distort(cam: CameraData, x: float, y: float) -> wp.vec2:
    """OpenCV rational + tangential + thin-prism distortion of normalised coordinates."""
    a = cam.lens_k0  # k1 k2 p1 p2
    b = cam.lens_k1  # k3 k4 k5 k6
    c = cam.lens_k2  # s1 s2 s3 s4
    r2 = x * x + y * y
    r4 = r2 * r2
    r6 = r4 * r2
    radial = (1.0 + a[0] * r2 + a[1] * r4 + b[0] * r6) / (1.0 + b[1] * r2 + b[2] * r4 + b[3] * r6)
    xd = x * radial + 2.0 * a[2] * x * y + a[3] * (r2 + 2.0 * x * x) + c[0] * r2 + c[1] * r4
    yd = y * radial + a[2] * (r2 + 2.0 * y * y) + 2.0 * a[3] * x * y + c[2] * r2 + c[3] * r4
    return wp.vec2(xd, yd)


@wp.func
def lens_dir_opencv_pinhole(cam: CameraData, u: float, v: float) -> wp.vec4:
    """Undistort (u, v) by Newton's method (finite-difference Jacobian): direction (x, y, 1)."""
    fc = cam.lens_fc
    xd = (u - fc[2]) / fc[0]
    yd = (v - fc[3]) / fc[1]
    x = xd
    y = yd
    h = LENS_JACOBIAN_STEP
    for _ in range(LENS_ITERATIONS):
        f0 = pinhole_distort(cam, x, y)
        fa = pinhole_distort(cam, x + h, y)
        fb = pinhole_distort(cam, x, y + h)
        ex = f0[0] - xd
        ey = f0[1] - yd
        j11 = (fa[0] - f0[0]) / h
        j21 = (fa[1] - f0[1]) / h
        j12 = (fb[0] - f0[0]) / h
        j22 = (fb[1] - f0[1]) / h
        det = j11 * j22 - j12 * j21
        if wp.abs(det) < 1.0e-12:
            det = 1.0e-12
        x = x - (j22 * ex - j12 * ey) / det
        y = y - (-j21 * ex + j11 * ey) / det
    f1 = pinhole_distort(cam, x, y)
    valid = float(0.0)
    if wp.length(wp.vec2(f1[0] - xd, f1[1] - yd)) < LENS_TOLERANCE:
        valid = 1.0
    return wp.vec4(x, y, 1.0, valid)


@wp.func
def lens_dir_opencv_fisheye(cam: CameraData, u: float, v: float) -> wp.vec4:
    """Invert theta_d(theta) by Newton's method; angles beyond 90 degrees allowed."""
    fc = cam.lens_fc
    a = (u - fc[2]) / fc[0]
    b = (v - fc[3]) / fc[1]
    td = wp.sqrt(a * a + b * b)
    theta = odd_poly_inverse(1.0, cam.lens_k0, td)
    valid = float(0.0)
    if wp.abs(odd_poly(1.0, cam.lens_k0, theta) - td) < LENS_TOLERANCE * wp.max(1.0, td):
        valid = 1.0
    return dir_from_angle(a, b, td, theta, cam.lens_max_theta, valid)


@wp.func
def lens_dir_ftheta(cam: CameraData, u: float, v: float) -> wp.vec4:
    """theta = k0 + k1 r + ... + k4 r^4 of the pixel radius r [px] (no inversion needed)."""
    fc = cam.lens_fc
    a = u - fc[2]
    b = v - fc[3]
    r = wp.sqrt(a * a + b * b)
    k = cam.lens_k0
    theta = k[0] + r * (k[1] + r * (k[2] + r * (k[3] + r * cam.lens_k1[0])))
    return dir_from_angle(a, b, r, theta, cam.lens_max_theta, 1.0)


@wp.func
def lens_dir_kannala_brandt(cam: CameraData, u: float, v: float) -> wp.vec4:
    """Invert r = k0 theta + k1 theta^3 + k2 theta^5 + k3 theta^7 [px] (lens_k0 = k0..k3, lens_fc = k0, k0, cx, cy)."""
    fc = cam.lens_fc
    return kb3_direction(cam.lens_k0, fc[2], fc[3], cam.lens_max_theta, u, v)


@wp.func
def polygon_aperture(u1: float, u2: float, blades: int) -> wp.vec2:
    """Uniform point in a regular ``blades``-gon inscribed in the unit circle (one vertex on +x):
    pick a triangle (centre, vertex i, vertex i + 1) by u1, then a uniform point in it."""
    n = float(blades)
    scaled = u1 * n
    i = wp.min(int(scaled), blades - 1)
    w = scaled - float(i)  # reused uniform in [0, 1)
    a0 = 2.0 * wp.pi * float(i) / n
    a1 = 2.0 * wp.pi * float(i + 1) / n
    su = wp.sqrt(w)
    b1 = su * (1.0 - u2)
    b2 = su * u2
    return wp.vec2(b1 * wp.cos(a0) + b2 * wp.cos(a1), b1 * wp.sin(a0) + b2 * wp.sin(a1))
